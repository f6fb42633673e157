"""Micro-macro stiffness relation of Hentz (2003), MODEL.md §4 (thesis eq. 3.15).

Generic: runs in the precision of the arguments (kernels.precision); :func:`micro_macro_kernel`
gives every link its K_n, K_s and S_int from them."""
import functools

import warp as wp

from . import kernel
from .laws import interaction_law
from .precision import name_of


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


@functools.cache
def micro_macro_kernel(real=wp.float32):
    """The kernel that sets K_n, K_s and S_int of every link (precision ``real``)."""
    InteractionLaw = interaction_law(real)
    module = f"kernels.stiffness.{name_of(real)}"

    @kernel(module=module)
    def link_pair_stiffness(link_a: wp.array(dtype=wp.int32), link_b: wp.array(dtype=wp.int32),
                            link_d_eq: wp.array(dtype=real), link_law: wp.array(dtype=wp.int32),
                            laws: wp.array(dtype=InteractionLaw), radius: wp.array(dtype=real),
                            alpha: real, beta: real, gamma: real,
                            k_n: wp.array(dtype=real), k_s: wp.array(dtype=real), s_int: wp.array(dtype=real)):
        """K_n, K_s and S_int of every link from its law's E and nu (MODEL.md §4)."""
        l = wp.tid()
        law = laws[link_law[l]]
        area = interaction_area(radius[link_a[l]], radius[link_b[l]])
        kn = normal_stiffness(law.young, law.poisson, area, link_d_eq[l], alpha, beta, gamma)
        s_int[l] = area
        k_n[l] = kn
        k_s[l] = shear_stiffness(kn, law.poisson, alpha)

    return link_pair_stiffness
