"""Energies: kinetic, stored, dissipated; momenta.

Energies (MODEL.md §6): kinetic, stored in links and contacts, dissipated by softening and the
compaction slider; the momenta. Sums are float64 in either precision; the kernels are made per
precision by :func:`energy_kernels` (kernels.precision).
"""
import functools
from types import SimpleNamespace
from typing import Any

import warp as wp

from . import kernel
from .compaction import compaction_law, compaction_spring_force
from .constants import BROKEN, CONTACT, DRIVEN_ROT, DRIVEN_X
from .contacts import contact_types
from .geometry import stretch
from .laws import interaction_law
from .normal_law import softening_envelope
from .precision import name_of, vec3_of
from .reductions import block_add
from .stiffness import interaction_area, normal_stiffness, shear_stiffness


@wp.func
def shear_energy(shear: Any, k_s: wp.Float):
    """1/2 |F_s|^2 / K_s, J (0 without shear stiffness)."""
    if k_s > type(k_s)(0.0):
        return type(k_s)(0.5) * wp.dot(shear, shear) / k_s
    return type(k_s)(0.0)


@wp.func
def sphere_kinetic_energy(mass: Any, inertia: Any, v: Any, w: Any, mask: wp.int32):
    """One sphere's kinetic energy, less the degrees of freedom that ``mask`` marks driven."""
    e = type(mass)(0.0)
    for k in range(3):
        if (mask & (DRIVEN_X << k)) == 0:
            e += type(mass)(0.5) * mass * v[k] * v[k]
    if (mask & DRIVEN_ROT) == 0:
        e += type(mass)(0.5) * inertia * wp.dot(w, w)
    return e


@functools.cache
def energy_kernels(real=wp.float32):
    """The energy kernels for state arrays of precision ``real``, as a namespace."""
    vec3 = vec3_of(real)
    InteractionLaw = interaction_law(real)
    CompactionLaw = compaction_law(real)
    types = contact_types(real)
    ContactRows, PairLaw, pair_law_of = types.ContactRows, types.PairLaw, types.law_of
    module = f"kernels.energy.{name_of(real)}"

    @kernel(module=module)
    def kinetic_energy(mass: wp.array(dtype=real), inertia: wp.array(dtype=real), v: wp.array(dtype=vec3),
                       w: wp.array(dtype=vec3), flags: wp.array(dtype=wp.int32), free_only: int,
                       out: wp.array(dtype=wp.float64), stride: int):
        """Kinetic energy (a reduction: :func:`reduction_launch`); with free_only, degrees of
        freedom driven by a protocol are left out."""
        t = wp.tid()
        total = wp.float64(0.0)
        for i in range(t, mass.shape[0], stride):
            total += wp.float64(sphere_kinetic_energy(mass[i], inertia[i], v[i], w[i], flags[i] * free_only))
        block_add(out, 0, total)

    @kernel(module=module)
    def momentum(mass: wp.array(dtype=real), inertia: wp.array(dtype=real), x0: wp.array(dtype=vec3),
                 u: wp.array(dtype=vec3), v: wp.array(dtype=vec3), w: wp.array(dtype=vec3),
                 out: wp.array(dtype=wp.float64, ndim=2)):
        """Linear momentum (row 0) and angular momentum about the origin (row 1), float64 sums."""
        i = wp.tid()
        p = mass[i] * v[i]
        x = x0[i] + u[i]
        h = wp.cross(x, p) + inertia[i] * w[i]
        for k in range(3):
            wp.atomic_add(out, 0, k, wp.float64(p[k]))
            wp.atomic_add(out, 1, k, wp.float64(h[k]))

    @kernel(module=module)
    def link_elastic_energy(link_a: wp.array(dtype=wp.int32), link_b: wp.array(dtype=wp.int32),
                            link_d0: wp.array(dtype=vec3), link_d_eq: wp.array(dtype=real),
                            link_k_s: wp.array(dtype=real), link_state: wp.array(dtype=wp.int32),
                            link_shear: wp.array(dtype=vec3), link_f_n: wp.array(dtype=real),
                            u: wp.array(dtype=vec3), out: wp.array(dtype=wp.float64)):
        """Recoverable energy 1/2 f_n u_n + 1/2 |F_s|^2 / K_s (secant branches are linear)."""
        l = wp.tid()
        if link_state[l] == BROKEN:
            return
        du = u[link_b[l]] - u[link_a[l]]
        u_n = stretch(link_d0[l], link_d_eq[l], du, link_d0[l] + du)
        e = real(0.5) * link_f_n[l] * u_n + shear_energy(link_shear[l], link_k_s[l])
        wp.atomic_add(out, 0, wp.float64(e))

    @kernel(module=module)
    def link_energies(link_a: wp.array(dtype=wp.int32), link_b: wp.array(dtype=wp.int32),
                      link_d0: wp.array(dtype=vec3), link_d_eq: wp.array(dtype=real),
                      link_k_n: wp.array(dtype=real), link_k_s: wp.array(dtype=real),
                      link_s_int: wp.array(dtype=real), link_law: wp.array(dtype=wp.int32),
                      laws: wp.array(dtype=InteractionLaw), link_state: wp.array(dtype=wp.int32),
                      link_shear: wp.array(dtype=vec3), link_f_n: wp.array(dtype=real),
                      link_u_max: wp.array(dtype=real), link_slip: wp.array(dtype=real), compaction: int,
                      compaction_law: CompactionLaw, u: wp.array(dtype=vec3), out: wp.array(dtype=wp.float64)):
        """out[0] stored elastic energy, out[1] energy dissipated by softening and rupture,
        out[2] energy dissipated by the compaction slider (J).

        Softening: a link with memory u_max above the elastic limit has dissipated the area under
        the envelope up to u_max minus what secant unloading gives back, 1/2 f_env(u_max) u_max; a
        broken one the whole envelope, 1/2 S_int T u_e (1 + zeta).
        """
        l = wp.tid()
        half = real(0.5)
        one = real(1.0)
        state = link_state[l]
        k_n = link_k_n[l]
        law = laws[link_law[l]]
        u_e = link_s_int[l] * law.tensile_strength / k_n
        zeta = law.softening
        if state == BROKEN or state == CONTACT:
            wp.atomic_add(out, 1, wp.float64(half * k_n * u_e * u_e * (one + zeta)))
        else:
            u_max = link_u_max[l]
            if u_max > u_e:
                f_max = softening_envelope(u_max, k_n, u_e, zeta)
                area = half * k_n * u_e * u_e + half * (k_n * u_e + f_max) * (u_max - u_e)
                wp.atomic_add(out, 1, wp.float64(area - half * f_max * u_max))
        if state == BROKEN:
            return
        du = u[link_b[l]] - u[link_a[l]]
        d_eq = link_d_eq[l]
        u_n = stretch(link_d0[l], d_eq, du, link_d0[l] + du)
        slip = real(0.0)
        if compaction != 0:
            slip = link_slip[l]
        # the normal force without the parallel spring is linear in the spring's stretch u_n + slip
        f_spring = link_f_n[l]
        e = real(0.0)
        if compaction != 0:
            f_par = compaction_spring_force(u_n, d_eq, k_n, compaction_law)
            f_spring = f_spring + f_par
            x = -u_n / d_eq - compaction_law.eps_jeu
            if x > real(0.0):
                b = compaction_law.b
                # integral of f_2 over the stretch: K_n D_eq^2 [a (x^2/2 - x/b + (1 - exp(-b x))/b^2) + c x^2/2]
                e += k_n * d_eq * d_eq * (compaction_law.a * (half * x * x - x / b + (one - wp.exp(-b * x)) / (b * b))
                                          + half * compaction_law.c * x * x)
            wp.atomic_add(out, 2, wp.float64(compaction_law.eps_max * d_eq * k_n * slip))
        e += half * f_spring * (u_n + slip) + shear_energy(link_shear[l], link_k_s[l])
        wp.atomic_add(out, 0, wp.float64(e))

    @kernel(module=module)
    def contact_energy(rows: ContactRows, pairs: PairLaw, x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                       out: wp.array(dtype=wp.float64)):
        """Elastic energy stored in the contacts that touch (same law as kernels.contacts), J."""
        a = wp.tid()
        half = real(0.5)
        e = real(0.0)
        for k in range(rows.count[a]):
            s = a * rows.capacity + k
            b = rows.other[s]
            d = (x0[b] - x0[a]) + (u[b] - u[a])
            d_c = pairs.contact_radius * (pairs.radius[a] + pairs.radius[b])
            overlap = d_c - wp.length(d)
            if overlap > real(0.0):
                law = pair_law_of(pairs, a, b)
                k_n = normal_stiffness(law.young, law.poisson, interaction_area(pairs.radius[a], pairs.radius[b]), d_c,
                                       pairs.alpha, pairs.beta, pairs.gamma)
                e += half * k_n * overlap * overlap + shear_energy(rows.shear[s], shear_stiffness(k_n, law.poisson,
                                                                                                   pairs.alpha))
        if e > real(0.0):
            wp.atomic_add(out, 0, wp.float64(e))

    return SimpleNamespace(kinetic_energy=kinetic_energy, momentum=momentum, link_elastic_energy=link_elastic_energy,
                           link_energies=link_energies, contact_energy=contact_energy)
