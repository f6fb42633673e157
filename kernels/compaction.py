"""Compaction of a link under high confinement (MODEL.md §4, thesis §3.2.3).

In compression the normal response is a spring K_n in series with a slider, in parallel with
a nonlinear spring. With eps = -u_n / D_eq the link's compressive strain:

  * series slider: once eps passes eps_max the slider slips, so the spring force stays at
    K_n eps_max D_eq. The slip s (m) is kept: it shortens the rest length, and unloading
    (or tension) is measured from D_eq - s.
  * parallel spring, active beyond eps_jeu, tangent stiffness
        K_n2(eps) = K_n [a (1 - exp(-b (eps - eps_jeu))) + c],
    so its force is the integral
        f_2 = K_n D_eq [a (x - (1 - exp(-b x)) / b) + c x],  x = eps - eps_jeu > 0.
    It is elastic: it unloads on the same curve.

The shear force is further capped at S_int C1. The five constants are not in the thesis; the
defaults are documented with the scene keys (README) and identified on a hydrostatic test.
The functions are generic: they run in the precision of their arguments (kernels.precision).
"""
import functools
from typing import Any

import warp as wp


@functools.cache
def compaction_law(real=wp.float32):
    """The five constants and C1 as a Warp struct of scalars of type ``real``."""

    @wp.struct
    class CompactionLaw:
        eps_max: real     # compressive link strain where the slider starts to slip
        eps_jeu: real     # compressive link strain where the nonlinear spring engages
        a: real           # stiffening amplitude (slope a + c at the end of compaction)
        b: real           # curvature of the stiffening
        c: real           # slope at the start of compaction, in units of K_n
        shear_cap: real   # C1, Pa: |F_s| <= S_int C1

    return CompactionLaw


def compaction_inputs(real, constants=None):
    """The CompactionLaw struct of ``constants`` (a dem_warp Compaction; None: zeros, the law off)."""
    law = compaction_law(real)()
    if constants is not None:
        law.eps_max, law.eps_jeu, law.a, law.b, law.c = (constants.eps_max, constants.eps_jeu, constants.a,
                                                         constants.b, constants.c)
        law.shear_cap = constants.shear_cap
    return law


@wp.func
def compaction_slider(u_n: wp.Float, slip: wp.Float, d_eq: wp.Float, law: Any):
    """Stretch of the series spring and the new slip: u_n + s, held at >= -eps_max D_eq."""
    u_spring = u_n + slip
    limit = -law.eps_max * d_eq
    if u_spring < limit:
        return limit, limit - u_n
    return u_spring, slip


@wp.func
def compaction_spring_force(u_n: wp.Float, d_eq: wp.Float, k_n: wp.Float, law: Any):
    """Compressive force of the parallel spring (>= 0, N) at stretch u_n."""
    x = -u_n / d_eq - law.eps_jeu
    if x <= type(x)(0.0):
        return type(x)(0.0)
    return k_n * d_eq * (law.a * (x - (type(x)(1.0) - wp.exp(-law.b * x)) / law.b) + law.c * x)
