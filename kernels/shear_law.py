"""Incremental shear force and its caps (MODEL.md §4, thesis eq. 3.3-3.9).

F_s is the shear force acting on b (on a: -F_s); dF_s = -K_s dt V_s.
"""
import warp as wp


@wp.func
def rotate_shear(shear: wp.vec3, n_old: wp.vec3, n_new: wp.vec3, w_a: wp.vec3, w_b: wp.vec3, dt: float):
    """Carry F_s with the pair: change of normal, then the mean spin about the new normal.

    Both corrections are first-order rotations; the result is projected on the new tangent
    plane and rescaled to the old magnitude, because a rotation must not change |F_s|.
    """
    magnitude = wp.length(shear)
    if magnitude == 0.0:
        return shear
    s = shear - wp.cross(shear, wp.cross(n_old, n_new))
    spin = 0.5 * wp.dot(w_a + w_b, n_new) * n_new
    s = s - wp.cross(s, dt * spin)
    s = s - wp.dot(s, n_new) * n_new
    length = wp.length(s)
    if length == 0.0:
        return s
    return s * (magnitude / length)


@wp.func
def shear_increment(shear: wp.vec3, k_s: float, dt: float, v_rel: wp.vec3, n: wp.vec3):
    """F_s - K_s dt V_s, V_s the tangential part of the relative velocity at P_c (eq. 3.7-3.8)."""
    v_s = v_rel - wp.dot(v_rel, n) * n
    return shear - k_s * dt * v_s


@wp.func
def cap_shear(shear: wp.vec3, limit: float):
    """Scale F_s back onto |F_s| <= limit (no shear force when the limit is not positive)."""
    if limit <= 0.0:
        return wp.vec3(0.0)
    magnitude = wp.length(shear)
    if magnitude > limit:
        return shear * (limit / magnitude)
    return shear


@wp.func
def cohesive_shear_limit(s_int: float, cohesion: float, tan_internal_friction: float, f_n: float):
    """Mohr-Coulomb: |F_s| <= S_int C0 - tan(phi_i) f_n (f_n < 0 in compression raises it)."""
    return s_int * cohesion - tan_internal_friction * f_n


@wp.func
def contact_shear_limit(tan_contact_friction: float, f_n: float):
    """Coulomb friction of a contact: |F_s| <= -tan(phi_c) f_n."""
    return -tan_contact_friction * f_n


@wp.func
def slip_work(trial: wp.vec3, limit: float, k_s: float):
    """Energy dissipated when the trial F_s is scaled back onto the limit, J: the limit times
    the plastic slip (|F_trial| - limit) / K_s of that step."""
    if k_s <= 0.0:
        return 0.0
    magnitude = wp.length(trial)
    bound = wp.max(limit, 0.0)
    if magnitude <= bound:
        return 0.0
    return bound * (magnitude - bound) / k_s
