"""Cohesive links: pair search at t = 0 and the link force kernels.

Cohesive links: pair search at t = 0 and the link force kernels (MODEL.md §3-§4), with the
struct of their inputs and the share buffers of the gathered kernels beside them.
"""
import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from . import kernel
from .compaction import compaction_law, compaction_slider, compaction_spring_force
from .constants import BROKEN, CONTACT, HELD, SOFTENING, STATUS_PAIR_ERROR
from .geometry import arms_at, relative_velocity, step_geometry, stretch_at
from .laws import interaction_law
from .moment_law import link_moment, moment_law, turn_moment
from .normal_law import cohesive_normal_force, contact_normal_force, remaining_capacity
from .precision import vec3_of
from .shear_law import (SHEAR_COHESION_LOST, SHEAR_KEPT, SHEAR_SCALED, cap_shear, cohesive_shear_limit,
                               contact_shear_limit, rotate_shear, shear_increment, slip_work, softened_cohesion)


# the pair search at t = 0 runs on float32 positions (wp.HashGrid's type) in either precision

@kernel
def count_candidate_pairs(grid: wp.uint64, x: wp.array(dtype=wp.vec3), radius: wp.array(dtype=float),
                          r_max: float, interaction_radius: float, counts: wp.array(dtype=wp.int32),
                          status: wp.array(dtype=float)):
    """Number of spheres j > i with D_ij <= lambda (R_i + R_j); flags coincident centres."""
    i = wp.tid()
    xi = x[i]
    ri = radius[i]
    query = wp.hash_grid_query(grid, xi, interaction_radius * (ri + r_max))
    j = int(0)
    n = int(0)
    while wp.hash_grid_query_next(query, j):
        if j != i:
            dist = wp.length(x[j] - xi)
            reach = ri + radius[j]
            if dist < 1.0e-6 * reach:
                wp.atomic_max(status, STATUS_PAIR_ERROR, 1.0)
            if j > i and dist <= interaction_radius * reach:
                n += 1
    counts[i] = n


@kernel
def write_candidate_pairs(grid: wp.uint64, x: wp.array(dtype=wp.vec3), radius: wp.array(dtype=float),
                          r_max: float, interaction_radius: float, offsets: wp.array(dtype=wp.int32),
                          pair_a: wp.array(dtype=wp.int32), pair_b: wp.array(dtype=wp.int32)):
    """Writes the pairs counted by :func:`count_candidate_pairs` (offsets: exclusive scan)."""
    i = wp.tid()
    xi = x[i]
    ri = radius[i]
    query = wp.hash_grid_query(grid, xi, interaction_radius * (ri + r_max))
    j = int(0)
    k = offsets[i]
    while wp.hash_grid_query_next(query, j):
        if j > i:
            if wp.length(x[j] - xi) <= interaction_radius * (ri + radius[j]):
                pair_a[k] = i
                pair_b[k] = j
                k += 1


@functools.cache
def link_arrays(real=wp.float32):
    """The struct of link arrays a kernel needs (static ones of the Model, history of the State)."""
    vec3 = vec3_of(real)

    @wp.struct
    class LinkArrays:
        a: wp.array(dtype=wp.int32)
        b: wp.array(dtype=wp.int32)
        first: wp.array(dtype=wp.int32)     # links of sphere a are first[a] .. first[a+1]-1
        d0: wp.array(dtype=vec3)
        d_eq: wp.array(dtype=real)
        k_n: wp.array(dtype=real)
        k_s: wp.array(dtype=real)
        s_int: wp.array(dtype=real)
        law: wp.array(dtype=wp.int32)
        state: wp.array(dtype=wp.int32)
        shear: wp.array(dtype=vec3)
        u_max: wp.array(dtype=real)
        f_n: wp.array(dtype=real)
        slip: wp.array(dtype=real)          # compaction slider slip, m (read only with compaction on)
        broken_step: wp.array(dtype=wp.int32)   # the step at which the link broke (0: never)
        clock: wp.array(dtype=wp.int32)         # steps done, per sphere (counted by the leapfrog; one per scene of a batch)
        flags: wp.array(dtype=wp.int32)         # sphere flags: links of HELD spheres are skipped
        moment: wp.array(dtype=vec3)            # moment on a, N m (read only with the moment law)

    return LinkArrays


def link_inputs(model, state):
    """The LinkArrays struct of a Model's links and a State's link history (make it again when
    either gets new arrays)."""
    s, L = state, model.links
    arrays = link_arrays(model.real)()
    arrays.a, arrays.b, arrays.first, arrays.d0, arrays.d_eq = L.a, L.b, L.first, L.d0, L.d_eq
    arrays.k_n, arrays.k_s, arrays.s_int, arrays.law = L.k_n, L.k_s, L.s_int, L.law
    arrays.state, arrays.shear, arrays.u_max, arrays.f_n = s.link_state, s.link_shear, s.link_u_max, s.link_f_n
    arrays.slip = s.link_slip
    arrays.broken_step, arrays.clock, arrays.flags = s.link_broken_step, s.clock, model.flags
    arrays.moment = s.link_moment
    return arrays


GATHERED = ("gather", "per_link_gather")


@dataclass
class LinkShares:
    """What the gathered link kernels add to the step (``GATHERED``): the links of each sphere as
    the b end (``incoming_first``, ``incoming``: a CSR in link order) and per-link buffers of the
    shares the atomics would add (force, torque at a, torque at b; 24-36 B per link in float32).
    One-element placeholders for the other kernels."""
    incoming_first: wp.array
    incoming: wp.array
    force: wp.array
    torque_a: wp.array
    torque_b: wp.array


def link_shares(model, link_kernel: str) -> LinkShares:
    """The share buffers of ``link_kernel`` for ``model`` (see :class:`LinkShares`)."""
    L, dev = model.links, model.device
    gather = link_kernel in GATHERED
    n = max(L.count, 1) if gather else 1
    if gather:
        b = L.b.numpy()
        order = np.argsort(b, kind="stable").astype(np.int32)
        first = np.searchsorted(b[order], np.arange(model.n_spheres + 1)).astype(np.int32)
    else:
        order = first = np.zeros(1, np.int32)
    at_a = n if link_kernel == "per_link_gather" else 1
    return LinkShares(wp.array(first, dtype=wp.int32, device=dev), wp.array(order, dtype=wp.int32, device=dev),
                      wp.zeros(n, dtype=model.vec3, device=dev), wp.zeros(at_a, dtype=model.vec3, device=dev),
                      wp.zeros(n, dtype=model.vec3, device=dev))


@functools.cache
def link_kernels(compaction: bool = False, track_energy: bool = False, real=wp.float32,
                 softening_shear: int = SHEAR_KEPT, shear_rupture: bool = False, moments: bool = False):
    """The link kernels for one set of physics switches, in precision ``real``
    (kernels.precision), by the Simulator's ``link_kernel`` name: a thread per sphere or per link,
    adding to the spheres with atomics, or storing each link's shares for a gather kernel that
    sums them per sphere in link order (deterministic).

    The switches are compile-time (``wp.static``): a scene without compaction or energy
    tracking runs code that has neither, so it pays nothing for them. ``softening_shear``
    (kernels.shear_law.SOFTENING_SHEAR) and ``shear_rupture`` are the readings of the cohesive
    law that MODEL.md §4 leaves open; their defaults are the law as the thesis writes it.
    ``moments`` (compile-time) adds the moment law (kernels.moment_law) to every link.
    """
    scale_stiffness = softening_shear == SHEAR_SCALED
    cohesion_lost = 1 if softening_shear == SHEAR_COHESION_LOST else 0
    vec3 = vec3_of(real)
    LinkArrays = link_arrays(real)
    InteractionLaw = interaction_law(real)
    CompactionLaw = compaction_law(real)
    MomentLaw = moment_law(real)

    @wp.func
    def link_force(l: int, ia: int, ib: int, L: LinkArrays, laws: wp.array(dtype=InteractionLaw),
                   compaction_law: CompactionLaw, moments_law: MomentLaw, radius: wp.array(dtype=real),
                   u: wp.array(dtype=vec3), v: wp.array(dtype=vec3), w: wp.array(dtype=vec3), dt: real,
                   rotations: int):
        """Law of link l (MODEL.md §4); updates its history and returns (force on a, torque on a,
        torque on b, energy dissipated by sliding). The force on b is the opposite of a's."""
        zero = vec3()
        old_state = L.state[l]
        state = old_state
        du = u[ib] - u[ia]
        d0 = L.d0[l]
        d = d0 + du
        dist = wp.length(d)     # one square root for the stretch and the arms
        d_eq = L.d_eq[l]
        if state == BROKEN:
            if dist > d_eq:
                return zero, zero, zero, real(0.0)
            state = CONTACT  # the broken pair touches again: revived as a contact from the old D_eq
            L.shear[l] = zero
        u_n = stretch_at(d0, d_eq, du, dist)
        u_spring = u_n
        if wp.static(compaction):
            slip = L.slip[l]
            u_spring, new_slip = compaction_slider(u_n, slip, d_eq, compaction_law)
            if new_slip != slip:
                L.slip[l] = new_slip
        va = v[ia]
        vb = v[ib]
        wa = zero
        wb = zero
        if rotations != 0:
            wa = w[ia]
            wb = w[ib]
        n, arm_a, arm_b = arms_at(d, dist, radius[ia], radius[ib])
        n_old, mid_a, mid_b = step_geometry(d, vb - va, dt, radius[ia], radius[ib])
        k_n = L.k_n[l]
        law = laws[L.law[l]]
        s_int = L.s_int[l]
        k_s = L.k_s[l]
        if wp.static(scale_stiffness):
            if state != CONTACT:       # the capacity left at this step's softening memory
                k_s = k_s * remaining_capacity(wp.max(L.u_max[l], u_spring), k_n, s_int * law.tensile_strength / k_n,
                                               law.softening)
        shear = rotate_shear(L.shear[l], n_old, n, wa, wb, dt)
        old_shear = real(0.0)
        if wp.static(track_energy):
            old_shear = wp.length(shear)
        shear = shear_increment(shear, k_s, dt, relative_velocity(va, wa, mid_a, vb, wb, mid_b), n)
        f_n = real(0.0)
        limit = real(0.0)
        if state == CONTACT:
            f_n = contact_normal_force(u_spring, k_n)
            limit = contact_shear_limit(law.tan_contact_friction, f_n)
        else:
            u_max = L.u_max[l]
            f, memory, broken = cohesive_normal_force(u_spring, k_n, s_int, law.tensile_strength, law.softening,
                                                      u_max)
            if broken == 1:
                state = BROKEN
                shear = zero
                L.broken_step[l] = L.clock[L.a[l]] + 1
            else:
                f_n = f
                if memory != u_max:
                    L.u_max[l] = memory
                cohesion = law.cohesion
                if memory * k_n > s_int * law.tensile_strength:
                    state = SOFTENING
                    if wp.static(softening_shear != SHEAR_KEPT):
                        cohesion = softened_cohesion(cohesion, remaining_capacity(
                            memory, k_n, s_int * law.tensile_strength / k_n, law.softening), cohesion_lost)
                limit = cohesive_shear_limit(s_int, cohesion, law.tan_internal_friction, f_n)
                if wp.static(shear_rupture):
                    # the link breaks when its shear reaches the Mohr-Coulomb limit and goes on as
                    # a frictional contact if it touches (MODEL.md §4, "What ends a link");
                    # u_max < 0 marks the rupture as one in shear
                    if wp.length(shear) > limit:
                        state = BROKEN
                        shear = zero
                        f_n = real(0.0)
                        L.u_max[l] = -wp.max(memory, real(1.0e-30))
                        L.broken_step[l] = L.clock[L.a[l]] + 1
        if wp.static(compaction):
            if state != BROKEN:
                f_n -= compaction_spring_force(u_n, d_eq, k_n, compaction_law)
                limit = wp.min(limit, s_int * compaction_law.shear_cap)
        work = real(0.0)
        if state != BROKEN:
            if wp.static(track_energy):
                work = slip_work(shear, limit, k_s, old_shear)
            shear = cap_shear(shear, limit)
        if state != old_state:
            L.state[l] = state
        L.shear[l] = shear
        L.f_n[l] = f_n
        torque_a = -wp.cross(arm_a, shear)
        torque_b = wp.cross(arm_b, shear)
        if wp.static(moments):
            # rolling and twisting resistance (MODEL.md §4, "Moment law"): a couple, M on a, -M on b
            m = zero
            if state != BROKEN and rotations != 0:
                r2 = s_int / real(wp.pi)
                hold = wp.max(-f_n, real(0.0))
                if state != CONTACT:
                    hold += s_int * law.tensile_strength
                k_base = L.k_s[l] * r2
                reach = wp.sqrt(r2) * hold
                m = link_moment(turn_moment(L.moment[l], n_old, n, wa, wb, dt), n, (wb - wa) * dt,
                                moments_law.rolling_stiffness * k_base, moments_law.twisting_stiffness * k_base,
                                moments_law.rolling_limit * reach, moments_law.twisting_limit * reach)
            L.moment[l] = m
            torque_a += m
            torque_b -= m
        return f_n * n - shear, torque_a, torque_b, work

    def per_link(store: bool):
        @kernel(module="unique")
        def link_forces(L: LinkArrays, laws: wp.array(dtype=InteractionLaw), compaction_law: CompactionLaw,
                        moments_law: MomentLaw, radius: wp.array(dtype=real), u: wp.array(dtype=vec3),
                        v: wp.array(dtype=vec3), w: wp.array(dtype=vec3), dt_value: wp.array(dtype=real), rotations: int,
                        force: wp.array(dtype=vec3), torque: wp.array(dtype=vec3),
                        friction_work: wp.array(dtype=wp.float64), share_f: wp.array(dtype=vec3),
                        share_ta: wp.array(dtype=vec3), share_tb: wp.array(dtype=vec3)):
            """One thread per link: adds +f_n n - F_s to a and -f_n n + F_s to b (MODEL.md §1, §4)
            with atomics or, with ``store`` (compile-time), stores them per link for the gather."""
            l = wp.tid()
            ia = L.a[l]
            ib = L.b[l]
            if (L.flags[ia] & HELD) != 0:
                return
            fa, ta, tb, work = link_force(l, ia, ib, L, laws, compaction_law, moments_law, radius, u, v, w,
                                          dt_value[ia], rotations)
            if wp.static(store):
                share_f[l] = fa
                if rotations != 0:
                    share_ta[l] = ta
                    share_tb[l] = tb
            else:
                wp.atomic_add(force, ia, fa)
                wp.atomic_sub(force, ib, fa)
                if rotations != 0:
                    wp.atomic_add(torque, ia, ta)
                    wp.atomic_add(torque, ib, tb)
            if wp.static(track_energy):
                wp.atomic_add(friction_work, ia, wp.float64(work))

        return link_forces

    def by_sphere(store: bool):
        @kernel(module="unique")
        def link_forces_by_sphere(L: LinkArrays, laws: wp.array(dtype=InteractionLaw),
                                  compaction_law: CompactionLaw, moments_law: MomentLaw,
                                  radius: wp.array(dtype=real),
                                  u: wp.array(dtype=vec3), v: wp.array(dtype=vec3), w: wp.array(dtype=vec3),
                                  dt_value: wp.array(dtype=real), rotations: int,
                                  force: wp.array(dtype=vec3), torque: wp.array(dtype=vec3),
                                  friction_work: wp.array(dtype=wp.float64), share_f: wp.array(dtype=vec3),
                                  share_ta: wp.array(dtype=vec3), share_tb: wp.array(dtype=vec3)):
            """One thread per sphere a over its links (a, b > a), which are contiguous since links
            are sorted by a: a's force is summed in registers. b's share goes through atomics or,
            with ``store`` (compile-time), is stored per link for the gather, and a's sum is
            written, not added: the step's forces start from it."""
            ia = wp.tid()
            if (L.flags[ia] & HELD) != 0:
                return
            start = L.first[ia]
            end = L.first[ia + 1]
            if not wp.static(store):
                if start == end:
                    return
            dt = dt_value[ia]
            f_sum = vec3()
            t_sum = vec3()
            dissipated = real(0.0)
            for l in range(start, end):
                ib = L.b[l]
                fa, ta, tb, work = link_force(l, ia, ib, L, laws, compaction_law, moments_law, radius, u, v, w, dt,
                                              rotations)
                f_sum += fa
                dissipated += work
                if rotations != 0:
                    t_sum += ta
                if wp.static(store):
                    share_f[l] = fa
                    if rotations != 0:
                        share_tb[l] = tb
                else:
                    wp.atomic_sub(force, ib, fa)
                    if rotations != 0:
                        wp.atomic_add(torque, ib, tb)
            if wp.static(store):     # the first force of the step on every sphere: no memset before
                force[ia] = f_sum
                if rotations != 0:
                    torque[ia] = t_sum
            else:
                wp.atomic_add(force, ia, f_sum)
                if rotations != 0:
                    wp.atomic_add(torque, ia, t_sum)
            if wp.static(track_energy):
                friction_work[ia] = friction_work[ia] + wp.float64(dissipated)

        return link_forces_by_sphere

    def gather(a_ends: bool):
        @kernel(module="unique")
        def gather_link_forces(first: wp.array(dtype=wp.int32), incoming_first: wp.array(dtype=wp.int32),
                               incoming: wp.array(dtype=wp.int32), share_f: wp.array(dtype=vec3),
                               share_ta: wp.array(dtype=vec3), share_tb: wp.array(dtype=vec3), rotations: int,
                               force: wp.array(dtype=vec3), torque: wp.array(dtype=vec3)):
            """One thread per sphere: sums the stored shares of its links in link order, without
            atomics: with ``a_ends`` (compile-time) those it is the a end of (first[i] ..
            first[i+1]-1), and those it is the b end of (incoming[incoming_first[i] ..
            incoming_first[i+1]-1]). With ``a_ends`` the sum is the step's first force on the
            sphere and is written; without, it is added to a's sum from the per-sphere kernel."""
            i = wp.tid()
            f = vec3()
            t = vec3()
            if wp.static(a_ends):
                for l in range(first[i], first[i + 1]):
                    f += share_f[l]
                    if rotations != 0:
                        t += share_ta[l]
            for k in range(incoming_first[i], incoming_first[i + 1]):
                l = incoming[k]
                f -= share_f[l]
                if rotations != 0:
                    t += share_tb[l]
            if wp.static(a_ends):
                force[i] = f
                if rotations != 0:
                    torque[i] = t
            else:
                force[i] = force[i] + f
                if rotations != 0:
                    torque[i] = torque[i] + t

        return gather_link_forces

    # name: (force kernel, one thread per link (else per sphere), the gather kernel or None)
    return {"per_sphere": (by_sphere(False), False, None),
            "gather": (by_sphere(True), False, gather(False)),
            "per_link": (per_link(False), True, None),
            "per_link_gather": (per_link(True), True, gather(True))}
