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


@wp.func
def contact_shear_limit(tan_contact_friction: wp.Float, f_n: wp.Float):
    """Coulomb friction of a contact: |F_s| <= -tan(phi_c) f_n."""
    return -tan_contact_friction * f_n


@wp.func
def slip_work(trial: Any, limit: wp.Float, k_s: wp.Float):
    """Energy dissipated when the trial F_s is scaled back onto the limit, J: the limit times
    the plastic slip (|F_trial| - limit) / K_s of that step."""
    zero = type(limit)(0.0)
    if k_s <= zero:
        return zero
    magnitude = wp.length(trial)
    bound = wp.max(limit, zero)
    if magnitude <= bound:
        return zero
    return bound * (magnitude - bound) / k_s
