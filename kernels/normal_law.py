"""Normal force of a cohesive link: tension, softening, secant unloading, rupture (MODEL.md §4).

f_n is positive in tension. With u_e = S_int T / K_n the elastic limit and
u_r = (1 + zeta) u_e the rupture stretch (D_max - D_eq), the envelope is

    f_n = K_n u_n                      for u_n <= u_e
    f_n = (K_n / zeta) (u_r - u_n)     for u_e < u_n < u_r   (linear softening)

The softening memory is the largest stretch reached, u_max. Below it the link unloads and
reloads on the secant f_n = f_env(u_max) / u_max * u_n, back to the origin with no residual
strain. Compression (u_n <= 0) is elastic with K_n. The functions are generic: they run in the
precision of their arguments (kernels.precision).
"""
import warp as wp


@wp.func
def softening_envelope(u_n: wp.Float, k_n: wp.Float, u_e: wp.Float, softening: wp.Float):
    """Tension envelope: elastic up to u_e, then linear softening to zero at (1 + zeta) u_e."""
    if u_n <= u_e:
        return k_n * u_n
    return k_n / softening * ((type(u_n)(1.0) + softening) * u_e - u_n)


@wp.func
def cohesive_normal_force(u_n: wp.Float, k_n: wp.Float, s_int: wp.Float, tensile_strength: wp.Float,
                          softening: wp.Float, u_max: wp.Float):
    """Returns (f_n, new u_max, broken) for stretch u_n; broken is 1 at D_ab >= D_max.

    softening <= 0 is the brittle limit (zeta -> 0): rupture as soon as f_n would exceed S_int T.
    """
    zero = type(u_n)(0.0)
    u_e = s_int * tensile_strength / k_n
    if u_n <= zero:
        return k_n * u_n, u_max, 0
    if softening <= zero:
        if u_n > u_e:
            return zero, u_max, 1
        return k_n * u_n, wp.max(u_max, u_n), 0
    if u_n >= (type(u_n)(1.0) + softening) * u_e:
        return zero, u_max, 1
    if u_n >= u_max:
        return softening_envelope(u_n, k_n, u_e, softening), u_n, 0
    # below the memory: secant through the origin (equals K_n while u_max <= u_e)
    return softening_envelope(u_max, k_n, u_e, softening) / u_max * u_n, u_max, 0


@wp.func
def remaining_capacity(u_max: wp.Float, k_n: wp.Float, u_e: wp.Float, softening: wp.Float):
    """Share of its tensile strength a link can still carry, f_env(u_max) / (S_int T): 1 on the
    elastic branch, falling to 0 at rupture (MODEL.md §4, "Shear of a softening link")."""
    one = type(u_max)(1.0)
    if u_max <= u_e or softening <= type(u_max)(0.0):
        return one
    return wp.max(softening_envelope(u_max, k_n, u_e, softening) / (k_n * u_e), type(u_max)(0.0))


@wp.func
def contact_normal_force(u_n: wp.Float, k_n: wp.Float):
    """Frictional contact: no tension, f_n = K_n u_n for u_n < 0 (MODEL.md §4)."""
    if u_n >= type(u_n)(0.0):
        return type(u_n)(0.0)
    return k_n * u_n
