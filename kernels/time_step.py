"""Each sphere's equivalent stiffness and the critical time step.

The equivalent stiffness of every sphere and the critical time step (MODEL.md §5, thesis eq.
3.11): for each sphere and each of its six directions K_eq summed from what carries load on it
(unbroken links, touching contacts, revived links while they touch; the loading devices add
theirs), dt_crit = min sqrt(m / K_eq). Made per precision by :func:`time_step_kernels`.
"""
import functools
from types import SimpleNamespace
from typing import Any

import warp as wp

from . import kernel
from .constants import BROKEN, CONTACT
from .contacts import contact_types
from .geometry import contact_arms, stretch
from .moment_law import moment_stiffness
from .precision import name_of, vec3_of
from .reductions import block_min
from .stiffness import interaction_area, normal_stiffness, shear_stiffness


@wp.func
def pair_stiffness(n: Any, arm: Any, k_n: wp.Float, k_s: wp.Float):
    """Equivalent stiffness of a pair projected on the three axes, for translation and rotation."""
    nn = wp.cw_mul(n, n)
    ones = type(n)(type(k_n)(1.0))
    return k_n * nn + k_s * (ones - nn), k_s * wp.dot(arm, arm) * (ones - nn)


@wp.func
def add_pair_stiffness(k_t: Any, k_r: Any, i: int, n: Any, arm: Any, k_n: wp.Float, k_s: wp.Float):
    """Adds :func:`pair_stiffness` to sphere i."""
    t, r = pair_stiffness(n, arm, k_n, k_s)
    wp.atomic_add(k_t, i, t)
    wp.atomic_add(k_r, i, r)


@wp.func
def link_is_stiff(state: wp.int32, d0: Any, d_eq: wp.Float, du: Any):
    """1 if a link carries load at this configuration: not broken, and a revived contact only
    while it touches (D_ab < D_eq). A contact that has come apart carries no force (kernels.links),
    and its lever arms grow with D_ab: counted, a fragment flying off would shrink dt for nothing."""
    if state == BROKEN:
        return 0
    if state == CONTACT:
        if stretch(d0, d_eq, du, d0 + du) >= type(d_eq)(0.0):
            return 0
    return 1


@functools.cache
def time_step_kernels(real=wp.float32):
    """The stiffness and time-step kernels for state arrays of precision ``real``, as a namespace."""
    vec3 = vec3_of(real)
    types = contact_types(real)
    ContactRows, PairLaw, pair_law_of = types.ContactRows, types.PairLaw, types.law_of
    module = f"kernels.time_step.{name_of(real)}"

    @kernel(module=module)
    def link_stiffness(first: wp.array(dtype=wp.int32), link_b: wp.array(dtype=wp.int32),
                       link_d0: wp.array(dtype=vec3), link_d_eq: wp.array(dtype=real),
                       link_k_n: wp.array(dtype=real), link_k_s: wp.array(dtype=real),
                       link_state: wp.array(dtype=wp.int32),
                       radius: wp.array(dtype=real), u: wp.array(dtype=vec3), normal_factor: real,
                       link_s_int: wp.array(dtype=real), rolling: real, twisting: real,
                       k_t: wp.array(dtype=vec3), k_r: wp.array(dtype=vec3)):
        """Equivalent stiffness of the links that carry load (:func:`link_is_stiff`), one thread
        per sphere a over its links (a, b > a), a's share summed in registers; K_n is scaled by
        normal_factor (the largest tangent stiffness of the normal law over K_n, e.g. with
        compaction); with the moment law (``rolling``, ``twisting``: its beta_r, beta_t, else 0) the
        rotational stiffness of its springs too."""
        ia = wp.tid()
        kt_a = vec3()
        kr_a = vec3()
        for l in range(first[ia], first[ia + 1]):
            ib = link_b[l]
            du = u[ib] - u[ia]
            if link_is_stiff(link_state[l], link_d0[l], link_d_eq[l], du) == 0:
                continue
            d = link_d0[l] + du
            n, arm_a, arm_b = contact_arms(d, radius[ia], radius[ib])
            k_n = normal_factor * link_k_n[l]
            k_s = link_k_s[l]
            ta, ra = pair_stiffness(n, arm_a, k_n, k_s)
            tb, rb = pair_stiffness(n, arm_b, k_n, k_s)
            if rolling + twisting > real(0.0):
                spring = moment_stiffness(n, k_s, link_s_int[l], rolling, twisting)
                ra += spring
                rb += spring
            kt_a += ta
            kr_a += ra
            wp.atomic_add(k_t, ib, tb)
            wp.atomic_add(k_r, ib, rb)
        wp.atomic_add(k_t, ia, kt_a)
        wp.atomic_add(k_r, ia, kr_a)

    @kernel(module=module)
    def link_stiffness_shares(link_a: wp.array(dtype=wp.int32), link_b: wp.array(dtype=wp.int32),
                              link_d0: wp.array(dtype=vec3), link_d_eq: wp.array(dtype=real),
                              link_k_n: wp.array(dtype=real),
                              link_k_s: wp.array(dtype=real), link_state: wp.array(dtype=wp.int32),
                              radius: wp.array(dtype=real), u: wp.array(dtype=vec3), normal_factor: real,
                              link_s_int: wp.array(dtype=real), rolling: real, twisting: real,
                              share_t: wp.array(dtype=vec3), share_ra: wp.array(dtype=vec3),
                              share_rb: wp.array(dtype=vec3)):
        """One thread per link: the translational stiffness (the same at both ends) and the
        rotational one at each end, stored for :func:`link_stiffness_gather` (zero for a link that
        carries no load, :func:`link_is_stiff`)."""
        l = wp.tid()
        t = vec3()
        ra = vec3()
        rb = vec3()
        ia = link_a[l]
        ib = link_b[l]
        du = u[ib] - u[ia]
        if link_is_stiff(link_state[l], link_d0[l], link_d_eq[l], du) == 1:
            n, arm_a, arm_b = contact_arms(link_d0[l] + du, radius[ia], radius[ib])
            k_n = normal_factor * link_k_n[l]
            k_s = link_k_s[l]
            t, ra = pair_stiffness(n, arm_a, k_n, k_s)
            t, rb = pair_stiffness(n, arm_b, k_n, k_s)
            if rolling + twisting > real(0.0):
                spring = moment_stiffness(n, k_s, link_s_int[l], rolling, twisting)
                ra += spring
                rb += spring
        share_t[l] = t
        share_ra[l] = ra
        share_rb[l] = rb

    @kernel(module=module)
    def link_stiffness_gather(first: wp.array(dtype=wp.int32), incoming_first: wp.array(dtype=wp.int32),
                              incoming: wp.array(dtype=wp.int32), share_t: wp.array(dtype=vec3),
                              share_ra: wp.array(dtype=vec3), share_rb: wp.array(dtype=vec3),
                              k_t: wp.array(dtype=vec3), k_r: wp.array(dtype=vec3)):
        """One thread per sphere: writes the sum of its links' stiffness shares, as the a end then
        as the b end, in link order: no atomics, the same sum on every run."""
        i = wp.tid()
        t = vec3()
        r = vec3()
        for l in range(first[i], first[i + 1]):
            t += share_t[l]
            r += share_ra[l]
        for k in range(incoming_first[i], incoming_first[i + 1]):
            l = incoming[k]
            t += share_t[l]
            r += share_rb[l]
        k_t[i] = t
        k_r[i] = r

    @kernel(module=module)
    def contact_stiffness(rows: ContactRows, pairs: PairLaw, x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                          k_t: wp.array(dtype=vec3), k_r: wp.array(dtype=vec3)):
        """Stiffness of the contacts that touch now (same law as kernels.contacts)."""
        a = wp.tid()
        for k in range(rows.count[a]):
            b = rows.other[a * rows.capacity + k]
            d = (x0[b] - x0[a]) + (u[b] - u[a])
            d_c = pairs.contact_radius * (pairs.radius[a] + pairs.radius[b])
            if wp.length(d) < d_c:
                law = pair_law_of(pairs, a, b)
                k_n = normal_stiffness(law.young, law.poisson, interaction_area(pairs.radius[a], pairs.radius[b]), d_c,
                                       pairs.alpha, pairs.beta, pairs.gamma)
                k_s = shear_stiffness(k_n, law.poisson, pairs.alpha)
                n, arm_a, arm_b = contact_arms(d, pairs.radius[a], pairs.radius[b])
                add_pair_stiffness(k_t, k_r, a, n, arm_a, k_n, k_s)
                add_pair_stiffness(k_t, k_r, b, n, arm_b, k_n, k_s)

    @kernel(module=module)
    def critical_time_step(mass: wp.array(dtype=real), inertia: wp.array(dtype=real),
                           k_t: wp.array(dtype=vec3), k_r: wp.array(dtype=vec3), out: wp.array(dtype=real),
                           stride: int):
        """min over spheres and six directions of sqrt(m / K_eq) (thesis eq. 3.11 with p = 1; a
        reduction: :func:`reduction_launch`)."""
        t = wp.tid()
        dt = real(1.0e30)
        for i in range(t, mass.shape[0], stride):
            for k in range(3):
                if k_t[i][k] > real(0.0):
                    dt = wp.min(dt, wp.sqrt(mass[i] / k_t[i][k]))
                if k_r[i][k] > real(0.0):
                    dt = wp.min(dt, wp.sqrt(inertia[i] / k_r[i][k]))
        block_min(out, 0, dt, t)

    return SimpleNamespace(link_stiffness=link_stiffness, link_stiffness_shares=link_stiffness_shares,
                           link_stiffness_gather=link_stiffness_gather, contact_stiffness=contact_stiffness,
                           critical_time_step=critical_time_step)
