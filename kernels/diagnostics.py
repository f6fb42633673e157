"""Energies, the critical time step (MODEL.md §5) and small reductions.

The kernels are made per precision by :func:`diagnostic_kernels` (kernels.precision).
"""
import functools
from types import SimpleNamespace
from typing import Any

import warp as wp

from . import kernel
from .constants import BROKEN, CONTACT, DRIVEN_ROT, DRIVEN_X
from .geometry import contact_arms, stretch
from .laws import interaction_law
from .precision import name_of, vec3_of
from .stiffness import interaction_area, normal_stiffness, shear_stiffness


# Reductions onto one address: thread t folds items t, t + stride, ... (coalesced reads), then
# each block of BLOCK threads folds its threads' values in shared memory and makes one atomic.
# On CUDA at most MAX_BLOCKS blocks (a few per multiprocessor), so a million spheres make ~1k
# atomics and 1k block folds; on the CPU one thread does it all. Launch with reduction_launch,
# which passes the stride as the kernel's last argument; every thread must reach the block call.
BLOCK = 256
MAX_BLOCKS = 1024


def reduction_threads(n: int, device) -> int:
    """Threads of a reduction over n items: whole blocks on CUDA, one thread on the CPU."""
    if not wp.get_device(device).is_cuda:
        return 1
    return max(1, min((n + BLOCK - 1) // BLOCK, MAX_BLOCKS)) * BLOCK


def reduction_launch(kernel, n: int, inputs: list, device) -> None:
    """Launches a reduction kernel over n items (kernels.diagnostics: the stride is appended)."""
    threads = reduction_threads(n, device)
    wp.launch(kernel, threads, inputs=[*inputs, threads], device=device, block_dim=BLOCK)


@wp.func
def block_add(out: wp.array(dtype=Any), index: int, value: Any):
    """out[index] += the sum of value over the thread block (one atomic per block)."""
    wp.tile_atomic_add(out, wp.tile_sum(wp.tile(value, preserve_type=True)), offset=(index,))


@wp.func
def block_max(out: wp.array(dtype=Any), index: int, value: Any, thread: int):
    """out[index] = max(out[index], the largest value over the thread block)."""
    largest = wp.tile_max(wp.tile(value))
    if thread % wp.block_dim() == 0:
        wp.atomic_max(out, index, largest[0])


@wp.func
def block_min(out: wp.array(dtype=Any), index: int, value: Any, thread: int):
    """out[index] = min(out[index], the smallest value over the thread block)."""
    smallest = wp.tile_min(wp.tile(value))
    if thread % wp.block_dim() == 0:
        wp.atomic_min(out, index, smallest[0])


@wp.func
def shear_energy(shear: Any, k_s: wp.Float):
    """1/2 |F_s|^2 / K_s, J (0 without shear stiffness)."""
    if k_s > type(k_s)(0.0):
        return type(k_s)(0.5) * wp.dot(shear, shear) / k_s
    return type(k_s)(0.0)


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
def diagnostic_kernels(real=wp.float32):
    """The diagnostic kernels for state arrays of precision ``real``, as a namespace."""
    vec3 = vec3_of(real)
    InteractionLaw = interaction_law(real)
    module = f"kernels.diagnostics.{name_of(real)}"     # one module (one compile) per precision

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
    def link_stiffness(first: wp.array(dtype=wp.int32), link_b: wp.array(dtype=wp.int32),
                       link_d0: wp.array(dtype=vec3), link_d_eq: wp.array(dtype=real),
                       link_k_n: wp.array(dtype=real), link_k_s: wp.array(dtype=real),
                       link_state: wp.array(dtype=wp.int32),
                       radius: wp.array(dtype=real), u: wp.array(dtype=vec3), normal_factor: real,
                       k_t: wp.array(dtype=vec3), k_r: wp.array(dtype=vec3)):
        """Equivalent stiffness of the links that carry load (:func:`link_is_stiff`), one thread
        per sphere a over its links (a, b > a), a's share summed in registers; K_n is scaled by
        normal_factor (the largest tangent stiffness of the normal law over K_n, e.g. with
        compaction)."""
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
            kt_a += ta
            kr_a += ra
            tb, rb = pair_stiffness(n, arm_b, k_n, k_s)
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
    def contact_stiffness(capacity: int, contact_other: wp.array(dtype=wp.int32),
                          contact_count: wp.array(dtype=wp.int32), x0: wp.array(dtype=vec3),
                          u: wp.array(dtype=vec3), radius: wp.array(dtype=real),
                          phase: wp.array(dtype=wp.int32), n_phases: int, pair_law: wp.array(dtype=wp.int32),
                          laws: wp.array(dtype=InteractionLaw), contact_radius: real,
                          alpha: real, beta: real, gamma: real,
                          k_t: wp.array(dtype=vec3), k_r: wp.array(dtype=vec3)):
        """Stiffness of the contacts that touch now (same law as kernels.contacts)."""
        a = wp.tid()
        for k in range(contact_count[a]):
            b = contact_other[a * capacity + k]
            d = (x0[b] - x0[a]) + (u[b] - u[a])
            d_c = contact_radius * (radius[a] + radius[b])
            if wp.length(d) < d_c:
                law = laws[pair_law[phase[a] * n_phases + phase[b]]]
                k_n = normal_stiffness(law.young, law.poisson, interaction_area(radius[a], radius[b]), d_c,
                                       alpha, beta, gamma)
                k_s = shear_stiffness(k_n, law.poisson, alpha)
                n, arm_a, arm_b = contact_arms(d, radius[a], radius[b])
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

    @kernel(module=module)
    def max_displacements(u: wp.array(dtype=vec3), u_build: wp.array(dtype=vec3),
                          u_chunk: wp.array(dtype=vec3), out: wp.array(dtype=wp.float64), stride: int):
        """out[0] = max |u - u_build| (Verlet skin test), out[1] = max |u - u_chunk| (one chunk's
        motion); a reduction (:func:`reduction_launch`)."""
        t = wp.tid()
        since_build = real(0.0)
        this_chunk = real(0.0)
        for i in range(t, u.shape[0], stride):
            since_build = wp.max(since_build, wp.length(u[i] - u_build[i]))
            this_chunk = wp.max(this_chunk, wp.length(u[i] - u_chunk[i]))
        block_max(out, 0, wp.float64(since_build), t)
        block_max(out, 1, wp.float64(this_chunk), t)

    @kernel(module=module)
    def scene_checks(first: wp.array(dtype=wp.int32), last: wp.array(dtype=wp.int32), mass: wp.array(dtype=real),
                     inertia: wp.array(dtype=real), v: wp.array(dtype=vec3), w: wp.array(dtype=vec3),
                     flags: wp.array(dtype=wp.int32), u: wp.array(dtype=vec3), u_build: wp.array(dtype=vec3),
                     u_chunk: wp.array(dtype=vec3), energy: wp.array(dtype=wp.float64),
                     motion: wp.array(dtype=wp.float64), stride: int):
        """The reductions of every scene's host check in a batch (dem_warp.apps.batch) in one launch:
        scene s (spheres first[s] to last[s]) gets the kinetic energy of its free degrees of
        freedom in energy[s] (kinetic_energy with free_only) and max |u - u_build|, max
        |u - u_chunk| in motion[2s], motion[2s + 1] (max_displacements). Thread t works for
        scene t // stride; the stride is whole blocks, so no block spans two scenes (on the CPU
        one thread a scene: the same sums in the same order as the scene's own launches)."""
        t = wp.tid()
        s = t // stride
        total = wp.float64(0.0)
        since_build = real(0.0)
        this_chunk = real(0.0)
        for i in range(first[s] + t % stride, last[s], stride):
            total += wp.float64(sphere_kinetic_energy(mass[i], inertia[i], v[i], w[i], flags[i]))
            since_build = wp.max(since_build, wp.length(u[i] - u_build[i]))
            this_chunk = wp.max(this_chunk, wp.length(u[i] - u_chunk[i]))
        block_add(energy, s, total)
        block_max(motion, 2 * s, wp.float64(since_build), t)
        block_max(motion, 2 * s + 1, wp.float64(this_chunk), t)

    @kernel(module=module)
    def motion_moments(x: wp.array(dtype=wp.vec3f), u: wp.array(dtype=vec3), u_build: wp.array(dtype=vec3),
                       out: wp.array(dtype=wp.float64), stride: int):
        """Sums of the least-squares affine fit of u - u_build over the positions x at the last
        rebuild (relative to Model.origin, so near 0), in float64: out[0:3] sum x, out[3:12] sum x x^T,
        out[12:15] sum (u - u_build), out[15:24] sum x (u - u_build)^T, matrices row by row
        (a reduction: :func:`reduction_launch`)."""
        t = wp.tid()
        sy = wp.vec3d()
        sd = wp.vec3d()
        yy = wp.mat33d()
        yd = wp.mat33d()
        for i in range(t, u.shape[0], stride):
            y = wp.vec3d(x[i])
            d = wp.vec3d(u[i] - u_build[i])
            sy += y
            sd += d
            yy += wp.outer(y, y)
            yd += wp.outer(y, d)
        for r in range(3):
            block_add(out, r, sy[r])
            block_add(out, 12 + r, sd[r])
            for c in range(3):
                block_add(out, 3 + 3 * r + c, yy[r, c])
                block_add(out, 15 + 3 * r + c, yd[r, c])

    @kernel(module=module)
    def nonaffine_motion(x: wp.array(dtype=wp.vec3f), u: wp.array(dtype=vec3), u_build: wp.array(dtype=vec3),
                         A: wp.mat33d, shift: wp.vec3d, out: wp.array(dtype=wp.float64), stride: int):
        """out[0] = max |u - u_build - (A x + shift)|: the motion since the last rebuild that the
        affine field A x + shift does not explain (a reduction: :func:`reduction_launch`)."""
        t = wp.tid()
        residual = wp.float64(0.0)
        for i in range(t, u.shape[0], stride):
            residual = wp.max(residual, wp.length(wp.vec3d(u[i] - u_build[i]) - (A * wp.vec3d(x[i]) + shift)))
        block_max(out, 0, residual, t)

    @kernel(module=module)
    def largest_length(u: wp.array(dtype=vec3), out: wp.array(dtype=real), stride: int):
        """out[0] = max |u| (a reduction: :func:`reduction_launch`)."""
        t = wp.tid()
        length = real(0.0)
        for i in range(t, u.shape[0], stride):
            length = wp.max(length, wp.length(u[i]))
        block_max(out, 0, length, t)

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

    return SimpleNamespace(kinetic_energy=kinetic_energy, scene_checks=scene_checks, momentum=momentum,
                           link_elastic_energy=link_elastic_energy,
                           link_stiffness=link_stiffness, link_stiffness_shares=link_stiffness_shares,
                           link_stiffness_gather=link_stiffness_gather, contact_stiffness=contact_stiffness,
                           critical_time_step=critical_time_step, link_pair_stiffness=link_pair_stiffness,
                           max_displacements=max_displacements, largest_length=largest_length,
                           motion_moments=motion_moments, nonaffine_motion=nonaffine_motion,
                           group_force=group_force, link_strain=link_strain)
