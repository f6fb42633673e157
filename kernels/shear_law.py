"""Incremental shear force and its caps (MODEL.md §4, thesis eq. 3.3-3.9).

F_s is the shear force acting on b (on a: -F_s); dF_s = -K_s dt V_s. The functions are
generic: they run in the precision of their arguments (kernels.precision).
"""
from typing import Any

import warp as wp


@wp.func
def rotate_shear(shear: Any, n_old: Any, n_new: Any, w_a: Any, w_b: Any, dt: wp.Float):
    """Carry F_s with the pair: change of normal, then the mean spin about the new normal.

    Both corrections are first-order rotations; the result is projected on the new tangent
    plane and rescaled to the old magnitude, because a rotation must not change |F_s|.
    """
    zero = type(dt)(0.0)
    magnitude = wp.length(shear)
    if magnitude == zero:
        return shear
    s = shear - wp.cross(shear, wp.cross(n_old, n_new))
    spin = type(dt)(0.5) * wp.dot(w_a + w_b, n_new) * n_new
    s = s - wp.cross(s, dt * spin)
    s = s - wp.dot(s, n_new) * n_new
    length = wp.length(s)
    if length == zero:
        return s
    return s * (magnitude / length)


@wp.func
def shear_increment(shear: Any, k_s: wp.Float, dt: wp.Float, v_rel: Any, n: Any):
    """F_s - K_s dt V_s, V_s the tangential part of the relative velocity at P_c (eq. 3.7-3.8)."""
    v_s = v_rel - wp.dot(v_rel, n) * n
    return shear - k_s * dt * v_s


@wp.func
def cap_shear(shear: Any, limit: wp.Float):
    """Scale F_s back onto |F_s| <= limit (no shear force when the limit is not positive)."""
    if limit <= type(limit)(0.0):
        return type(shear)()
    magnitude = wp.length(shear)
    if magnitude > limit:
        return shear * (limit / magnitude)
    return shear


@wp.func
def cohesive_shear_limit(s_int: wp.Float, cohesion: wp.Float, tan_internal_friction: wp.Float, f_n: wp.Float):
    """Mohr-Coulomb: |F_s| <= S_int C0 - tan(phi_i) f_n (f_n < 0 in compression raises it)."""
    return s_int * cohesion - tan_internal_friction * f_n


# How a softening link's shear behaves (MODEL.md §4, "Shear of a softening link"): the thesis'
# eq. 3.20-3.21 give only F_n, so each reading is a compile-time switch of the link kernels.
SHEAR_KEPT = 0              # full K_s and C0 while the link softens (the law as written)
SHEAR_COHESION_SCALED = 1   # C0 times the remaining normal capacity
SHEAR_SCALED = 2            # C0 and K_s times the remaining normal capacity
SHEAR_COHESION_LOST = 3     # C0 = 0 once the link softens
# by name, in the order of dem_warp.scene.params.SOFTENING_SHEAR (a test checks they agree)
SOFTENING_SHEAR = {"kept": SHEAR_KEPT, "cohesion_scaled": SHEAR_COHESION_SCALED, "scaled": SHEAR_SCALED,
                   "cohesion_lost": SHEAR_COHESION_LOST}


@wp.func
def softened_cohesion(cohesion: wp.Float, capacity: wp.Float, lost: int):
    """C0 of a softening link: times its remaining normal capacity, or 0 when ``lost``."""
    if lost != 0:
        return type(cohesion)(0.0)
    return cohesion * capacity


@wp.func
def contact_shear_limit(tan_contact_friction: wp.Float, f_n: wp.Float):
    """Coulomb friction of a contact: |F_s| <= -tan(phi_c) f_n."""
    return -tan_contact_friction * f_n


@wp.func
def slip_work(trial: Any, limit: wp.Float, k_s: wp.Float, old: wp.Float):
    """Energy dissipated when the trial F_s is scaled back onto the limit, J. ``old`` is |F_s| at
    the start of the step: where the limit dropped below it (a link that loses its cohesion as
    it softens) the elastic energy above the new limit is released at once, (old^2 - limit^2) /
    (2 K_s); then the limit times the plastic slip of the step. With the old force within the
    limit this is the limit times the plastic slip (|F_trial| - limit) / K_s."""
    zero = type(limit)(0.0)
    if k_s <= zero:
        return zero
    bound = wp.max(limit, zero)
    drop = zero
    excess = zero
    if old > bound:
        drop = (old - bound) * (old + bound) / (type(limit)(2.0) * k_s)
        excess = old - bound
    magnitude = wp.length(trial) - excess
    if magnitude <= bound:
        return drop
    return drop + bound * (magnitude - bound) / k_s
