"""Measurement kernels (MODEL.md §6): strain gauges, damage counts, stored and dissipated energy.

Sums are float64 in either precision; the kernels that read state arrays are made per
precision by :func:`measurement_kernels` (kernels.precision).
"""
import functools
from types import SimpleNamespace

import warp as wp

from . import kernel
from .compaction import compaction_law, compaction_spring_force
from .constants import BROKEN, CONTACT
from .diagnostics import block_add, shear_energy
from .geometry import stretch
from .laws import interaction_law
from .normal_law import softening_envelope
from .precision import name_of, vec3_of
from .stiffness import interaction_area, normal_stiffness, shear_stiffness

GAUGE_X = wp.constant(1)
GAUGE_Y = wp.constant(2)
GAUGE_RADIAL = wp.constant(4)
GAUGE_AXIAL = wp.constant(8)
GAUGE_SUMS = 22


GaugeSums = wp.types.vector(22, wp.float64)


@wp.func
def add_line_fit(s: GaugeSums, k: int, x: wp.float64, u: wp.float64):
    """Adds one point to the sums n, sum x, sum u, sum x u, sum x^2 at s[k:k+5]."""
    out = s
    out[k] += wp.float64(1.0)
    out[k + 1] += x
    out[k + 2] += u
    out[k + 3] += x * u
    out[k + 4] += x * x
    return out


@kernel
def broken_by_law(state: wp.array(dtype=wp.int32), law: wp.array(dtype=wp.int32),
                  broken: wp.array(dtype=wp.int32), total: wp.array(dtype=wp.int32)):
    """Links per law row, and how many are broken (revived contacts count as broken)."""
    l = wp.tid()
    row = law[l]
    wp.atomic_add(total, row, 1)
    s = state[l]
    if s == BROKEN or s == CONTACT:
        wp.atomic_add(broken, row, 1)


@kernel
def sum_float64(values: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64), stride: int):
    """out[0] += sum of values (a reduction: kernels.diagnostics.reduction_launch)."""
    t = wp.tid()
    total = wp.float64(0.0)
    for i in range(t, values.shape[0], stride):
        total += values[i]
    block_add(out, 0, total)


@functools.cache
def measurement_kernels(real=wp.float32):
    """The gauge and energy kernels for state arrays of precision ``real``, as a namespace."""
    vec3 = vec3_of(real)
    InteractionLaw = interaction_law(real)
    CompactionLaw = compaction_law(real)
    module = f"kernels.measurement.{name_of(real)}"

    @kernel(module=module)
    def gauge_sums(mask: wp.array(dtype=wp.int32), x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                   out: wp.array(dtype=wp.float64), stride: int):
        """Sums for least-squares strains u_k = t + e x_k over gauge spheres (a reduction:
        kernels.diagnostics.reduction_launch).

        out[0:5] x gauge: n, sum x, sum u_x, sum x u_x, sum x^2; out[5:10] the same for y;
        out[10:17] radial: n, sum h.u_h, sum |h|^2, sum h_x, sum h_y, sum u_x, sum u_y;
        out[17:22] axial (z): n, sum z, sum u_z, sum z u_z, sum z^2.
        """
        t = wp.tid()
        s = GaugeSums()
        for i in range(t, mask.shape[0], stride):
            m = mask[i]
            if m == 0:
                continue
            x = wp.vec3d(wp.float64(x0[i][0]), wp.float64(x0[i][1]), wp.float64(x0[i][2]))
            d = wp.vec3d(wp.float64(u[i][0]), wp.float64(u[i][1]), wp.float64(u[i][2]))
            one = wp.float64(1.0)
            if (m & GAUGE_X) != 0:
                s = add_line_fit(s, 0, x[0], d[0])
            if (m & GAUGE_Y) != 0:
                s = add_line_fit(s, 5, x[1], d[1])
            if (m & GAUGE_RADIAL) != 0:
                s[10] += one
                s[11] += x[0] * d[0] + x[1] * d[1]
                s[12] += x[0] * x[0] + x[1] * x[1]
                s[13] += x[0]
                s[14] += x[1]
                s[15] += d[0]
                s[16] += d[1]
            if (m & GAUGE_AXIAL) != 0:
                s = add_line_fit(s, 17, x[2], d[2])
        for k in range(22):
            block_add(out, k, s[k])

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
    def contact_energy(capacity: int, contact_other: wp.array(dtype=wp.int32), contact_count: wp.array(dtype=wp.int32),
                       contact_shear: wp.array(dtype=vec3), x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                       radius: wp.array(dtype=real), phase: wp.array(dtype=wp.int32), n_phases: int,
                       pair_law: wp.array(dtype=wp.int32), laws: wp.array(dtype=InteractionLaw), contact_radius: real,
                       alpha: real, beta: real, gamma: real, out: wp.array(dtype=wp.float64)):
        """Elastic energy stored in the contacts that touch (same law as kernels.contacts), J."""
        a = wp.tid()
        half = real(0.5)
        e = real(0.0)
        for k in range(contact_count[a]):
            s = a * capacity + k
            b = contact_other[s]
            d = (x0[b] - x0[a]) + (u[b] - u[a])
            d_c = contact_radius * (radius[a] + radius[b])
            overlap = d_c - wp.length(d)
            if overlap > real(0.0):
                law = laws[pair_law[phase[a] * n_phases + phase[b]]]
                k_n = normal_stiffness(law.young, law.poisson, interaction_area(radius[a], radius[b]), d_c,
                                       alpha, beta, gamma)
                e += half * k_n * overlap * overlap + shear_energy(contact_shear[s], shear_stiffness(k_n, law.poisson, alpha))
        if e > real(0.0):
            wp.atomic_add(out, 0, wp.float64(e))

    return SimpleNamespace(gauge_sums=gauge_sums, link_energies=link_energies, contact_energy=contact_energy)
