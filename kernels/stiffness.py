"""Micro-macro stiffness relation of Hentz (2003), MODEL.md §4 (thesis eq. 3.15)."""
import warp as wp


@wp.func
def normal_stiffness(young: float, poisson: float, s_int: float, d_eq: float,
                     alpha: float, beta: float, gamma: float):
    """K_n = E S_int / D_eq (1 + alpha) / (beta (1 + nu) + gamma (1 - alpha nu))."""
    return young * s_int / d_eq * (1.0 + alpha) / (beta * (1.0 + poisson) + gamma * (1.0 - alpha * poisson))


@wp.func
def shear_stiffness(k_n: float, poisson: float, alpha: float):
    """K_s = K_n (1 - alpha nu) / (1 + nu); needs nu <= 1/alpha."""
    return k_n * (1.0 - alpha * poisson) / (1.0 + poisson)


@wp.func
def interaction_area(radius_a: float, radius_b: float):
    """S_int = min(pi R_a^2, pi R_b^2)."""
    r = wp.min(radius_a, radius_b)
    return wp.pi * r * r
