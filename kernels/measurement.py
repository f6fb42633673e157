"""Strain gauges, damage counts, reactions, link strains.

Measurement kernels (MODEL.md §6): strain gauges, damage counts, the reaction on a driven group,
link strains. Sums are float64 in either precision; the kernels that read state arrays are made
per precision by :func:`measurement_kernels` (kernels.precision). Energies: kernels.energy.
"""
import functools
from types import SimpleNamespace

import warp as wp

from . import kernel
from .constants import BROKEN, CONTACT
from .geometry import stretch
from .precision import name_of, vec3_of
from .reductions import block_add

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


@functools.cache
def measurement_kernels(real=wp.float32):
    """The measurement kernels for state arrays of precision ``real``, as a namespace."""
    vec3 = vec3_of(real)
    module = f"kernels.measurement.{name_of(real)}"

    @kernel(module=module)
    def gauge_sums(mask: wp.array(dtype=wp.int32), x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                   out: wp.array(dtype=wp.float64), stride: int):
        """Sums for least-squares strains u_k = t + e x_k over gauge spheres (a reduction:
        kernels.reductions.reduction_launch).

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
    def group_force(group: wp.array(dtype=wp.int32), force: wp.array(dtype=vec3), out: wp.array(dtype=wp.float64)):
        """Sum of the forces on a group of spheres (float64): the reaction on a driven group."""
        k = wp.tid()
        f = force[group[k]]
        for c in range(3):
            wp.atomic_add(out, c, wp.float64(f[c]))

    @kernel(module=module)
    def link_strain(link_a: wp.array(dtype=wp.int32), link_b: wp.array(dtype=wp.int32),
                    link_d0: wp.array(dtype=vec3), link_d_eq: wp.array(dtype=real),
                    u: wp.array(dtype=vec3), out: wp.array(dtype=real)):
        """(D_ab - D_eq) / D_eq of every link, positive in extension."""
        l = wp.tid()
        du = u[link_b[l]] - u[link_a[l]]
        out[l] = stretch(link_d0[l], link_d_eq[l], du, link_d0[l] + du) / link_d_eq[l]

    return SimpleNamespace(gauge_sums=gauge_sums, group_force=group_force, link_strain=link_strain)
