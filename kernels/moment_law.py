"""The moment law of a link: rolling and twisting resistance (MODEL.md §4, "Moment law").

A link carries a moment M (on sphere a; -M on b). Each step the relative rotation of its
spheres, dtheta = (w_b - w_a) dt, splits into twisting (along the normal n) and rolling
(across it), and

    M  +=  k_r dtheta_roll + k_t dtheta_twist,      k_r = beta_r K_s R^2, k_t = beta_t K_s R^2,

with R = sqrt(S_int / pi), the link's section radius; M first turns with the pair as the shear
force does. Each part is capped: |M_roll| <= eta_r R N, |M_twist| <= eta_t R N, with
N = S_int T + max(-f_n, 0) for a cohesive link (its bond and its compression) and max(-f_n, 0)
for a revived contact. The functions are generic: they run in the precision of their arguments.
"""
import functools
from typing import Any

import warp as wp

from .shear_law import rotate_shear


@functools.cache
def moment_law(real=wp.float32):
    """The four constants as a Warp struct of scalars of type ``real``."""

    @wp.struct
    class MomentLaw:
        rolling_stiffness: real    # beta_r
        twisting_stiffness: real   # beta_t
        rolling_limit: real        # eta_r
        twisting_limit: real       # eta_t

    return MomentLaw


def moment_inputs(real, law=None):
    """The MomentLaw struct of ``law`` (dem_warp.scene.materials.MomentLaw; None: zeros, unused)."""
    s = moment_law(real)()
    if law is not None:
        s.rolling_stiffness, s.twisting_stiffness = law.rolling_stiffness, law.twisting_stiffness
        s.rolling_limit, s.twisting_limit = law.rolling_limit, law.twisting_limit
    return s


@wp.func
def cap_vector(m: Any, limit: wp.Float):
    """m scaled down to length ``limit`` if longer."""
    size = wp.length(m)
    if size > limit:
        if size > type(limit)(0.0):
            return m * (limit / size)
    return m


@wp.func
def link_moment(m: Any, n: Any, rotation: Any, k_r: wp.Float, k_t: wp.Float, limit_r: wp.Float,
                limit_t: wp.Float):
    """The link's new moment on a from its old one ``m`` (already turned with the pair), the
    normal ``n`` and the relative rotation ``rotation`` = (w_b - w_a) dt of this step."""
    twist = wp.dot(rotation, n)
    roll = rotation - twist * n
    m = m + k_r * roll + (k_t * twist) * n
    m_twist = wp.dot(m, n)
    m_roll = cap_vector(m - m_twist * n, limit_r)
    m_twist = wp.clamp(m_twist, -limit_t, limit_t)
    return m_roll + m_twist * n


@wp.func
def moment_stiffness(n: Any, k_s: wp.Float, s_int: wp.Float, rolling: wp.Float, twisting: wp.Float):
    """The rotational stiffness the moment springs add on the three axes (the time step)."""
    nn = wp.cw_mul(n, n)
    ones = type(n)(type(k_s)(1.0))
    r2 = s_int / type(k_s)(wp.pi)
    return k_s * r2 * (rolling * (ones - nn) + twisting * nn)


@wp.func
def turn_moment(m: Any, n_old: Any, n_new: Any, w_a: Any, w_b: Any, dt: wp.Float):
    """Carry the moment with the pair: its rolling part as the shear force turns
    (kernels.shear_law.rotate_shear), its twisting part along the new normal."""
    twist = wp.dot(m, n_old)
    return rotate_shear(m - twist * n_old, n_old, n_new, w_a, w_b, dt) + twist * n_new
