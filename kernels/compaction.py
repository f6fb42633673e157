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
"""
import warp as wp


@wp.struct
class CompactionLaw:
    eps_max: float     # compressive link strain where the slider starts to slip
    eps_jeu: float     # compressive link strain where the nonlinear spring engages
    a: float           # stiffening amplitude (slope a + c at the end of compaction)
    b: float           # curvature of the stiffening
    c: float           # slope at the start of compaction, in units of K_n
    shear_cap: float   # C1, Pa: |F_s| <= S_int C1


@wp.func
def compaction_slider(u_n: float, slip: float, d_eq: float, law: CompactionLaw):
    """Stretch of the series spring and the new slip: u_n + s, held at >= -eps_max D_eq."""
    u_spring = u_n + slip
    limit = -law.eps_max * d_eq
    if u_spring < limit:
        return limit, limit - u_n
    return u_spring, slip


@wp.func
def compaction_spring_force(u_n: float, d_eq: float, k_n: float, law: CompactionLaw):
    """Compressive force of the parallel spring (>= 0, N) at stretch u_n."""
    x = -u_n / d_eq - law.eps_jeu
    if x <= 0.0:
        return 0.0
    return k_n * d_eq * (law.a * (x - (1.0 - wp.exp(-law.b * x)) / law.b) + law.c * x)


@wp.func
def compaction_tangent_factor(law: CompactionLaw):
    """Largest tangent stiffness over K_n (series spring plus a + c): bounds the time step."""
    return 1.0 + law.a + law.c
