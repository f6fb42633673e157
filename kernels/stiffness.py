"""Micro-macro stiffness relation of Hentz (2003), MODEL.md §4 (thesis eq. 3.15).

Generic: runs in the precision of the arguments (kernels.precision)."""
import warp as wp


@wp.func
def normal_stiffness(young: wp.Float, poisson: wp.Float, s_int: wp.Float, d_eq: wp.Float,
                     alpha: wp.Float, beta: wp.Float, gamma: wp.Float):
    """K_n = E S_int / D_eq (1 + alpha) / (beta (1 + nu) + gamma (1 - alpha nu))."""
    one = type(young)(1.0)
    return young * s_int / d_eq * (one + alpha) / (beta * (one + poisson) + gamma * (one - alpha * poisson))


@wp.func
def shear_stiffness(k_n: wp.Float, poisson: wp.Float, alpha: wp.Float):
    """K_s = K_n (1 - alpha nu) / (1 + nu); needs nu <= 1/alpha."""
    one = type(k_n)(1.0)
    return k_n * (one - alpha * poisson) / (one + poisson)


@wp.func
def interaction_area(radius_a: wp.Float, radius_b: wp.Float):
    """S_int = min(pi R_a^2, pi R_b^2)."""
    r = wp.min(radius_a, radius_b)
    return type(r)(wp.pi) * r * r
