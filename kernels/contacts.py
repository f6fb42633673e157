"""New contacts between spheres that share no link (MODEL.md §3-§4).

Candidates are kept in fixed-capacity rows, one row per sphere a holding partners b > a, and
are rebuilt with a hash grid only when some sphere has moved more than the Verlet skin allows.
A rebuild carries the shear force of every pair that stays in the row.
"""
import functools
from types import SimpleNamespace

import warp as wp

from . import kernel
from .constants import HELD, STATUS_CONTACT_OVERFLOW
from .geometry import arms_at, relative_velocity, step_geometry
from .laws import interaction_law
from .normal_law import contact_normal_force
from .precision import name_of, vec3_of
from .shear_law import cap_shear, contact_shear_limit, rotate_shear, shear_increment, slip_work
from .stiffness import interaction_area, normal_stiffness, shear_stiffness


@wp.func
def is_linked(adj_offsets: wp.array(dtype=wp.int32), adj_other: wp.array(dtype=wp.int32), a: int, b: int):
    for k in range(adj_offsets[a], adj_offsets[a + 1]):
        if adj_other[k] == b:
            return 1
    return 0


@functools.cache
def contact_types(real=wp.float32):
    """The inputs every contact kernel shares, as two structs of precision ``real`` (one launch
    argument each, built once per launch by :func:`contact_rows` and :func:`pair_law`), and the
    law of a pair (``law_of(pairs, a, b)``: the row of the phases' pair) and a touching pair's
    normal force (``contact_normal``).

    ContactRows: ``capacity`` slots per sphere, each row's partners ``other`` (relative to the
    scene's first sphere), ``count`` and shear force ``shear``. PairLaw: what the law of a contact
    needs (MODEL.md §3-§4): radii, phases, the phase-pair table into the law rows, lambda_c and the
    micro-macro constants."""
    vec3 = vec3_of(real)
    InteractionLaw = interaction_law(real)

    @wp.struct
    class ContactRows:
        capacity: int
        other: wp.array(dtype=wp.int32)
        count: wp.array(dtype=wp.int32)
        shear: wp.array(dtype=vec3)

    @wp.struct
    class PairLaw:
        radius: wp.array(dtype=real)
        phase: wp.array(dtype=wp.int32)
        n_phases: int
        pair_law: wp.array(dtype=wp.int32)
        laws: wp.array(dtype=InteractionLaw)
        contact_radius: real
        alpha: real
        beta: real
        gamma: real

    @wp.func
    def law_of(pairs: PairLaw, a: int, b: int):
        return pairs.laws[pairs.pair_law[pairs.phase[a] * pairs.n_phases + pairs.phase[b]]]

    @wp.func
    def contact_normal(pairs: PairLaw, a: int, b: int, ra: real, rb: real, d_c: real, dist: real):
        """The law of the touching pair a-b, its K_n (D_eq = lambda_c (R_a + R_b)) and f_n at
        centre distance ``dist`` (MODEL.md §4)."""
        law = law_of(pairs, a, b)
        k_n = normal_stiffness(law.young, law.poisson, interaction_area(ra, rb), d_c, pairs.alpha, pairs.beta,
                               pairs.gamma)
        return law, k_n, contact_normal_force(dist - d_c, k_n)

    return SimpleNamespace(ContactRows=ContactRows, PairLaw=PairLaw, law_of=law_of, contact_normal=contact_normal)


def contact_rows(state, real):
    """The ContactRows struct of a State's rows, precision ``real`` (make it again after the rows
    are widened: they are new arrays)."""
    rows = contact_types(real).ContactRows()
    rows.capacity = state.contact_capacity
    rows.other, rows.count, rows.shear = state.contact_other, state.contact_count, state.contact_shear
    return rows


def pair_law(model, contact_radius: float):
    """The PairLaw struct of a Model, with lambda_c = ``contact_radius``."""
    pairs = contact_types(model.real).PairLaw()
    mm = model.micro_macro
    pairs.radius, pairs.phase, pairs.n_phases = model.radius, model.phase, model.n_phases
    pairs.pair_law, pairs.laws = model.pair_law, model.laws
    pairs.contact_radius, pairs.alpha, pairs.beta, pairs.gamma = contact_radius, mm.alpha, mm.beta, mm.gamma
    return pairs


@functools.cache
def search_kernels(real=wp.float32):
    """The contact search for state arrays of precision ``real``: current positions as float32
    (the type of wp.HashGrid; the skin covers their round-off) and the rebuild of the rows."""
    vec3 = vec3_of(real)
    module = f"kernels.contact_search.{name_of(real)}"

    @kernel(module=module)
    def current_positions(x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3), x: wp.array(dtype=wp.vec3f)):
        i = wp.tid()
        x[i] = wp.vec3f(x0[i] + u[i])

    @kernel(module=module)
    def build_contact_rows(
        grid: wp.uint64, x: wp.array(dtype=wp.vec3f), radius: wp.array(dtype=real), r_max: float,
        contact_radius: float, skin: float,
        adj_offsets: wp.array(dtype=wp.int32), adj_other: wp.array(dtype=wp.int32), capacity: int,
        old_other: wp.array(dtype=wp.int32), old_shear: wp.array(dtype=vec3), old_count: wp.array(dtype=wp.int32),
        new_other: wp.array(dtype=wp.int32), new_shear: wp.array(dtype=vec3), new_count: wp.array(dtype=wp.int32),
        status: wp.array(dtype=float),
    ):
        """Row a: unlinked b > a with D_ab <= lambda_c (R_a + R_b) + skin."""
        a = wp.tid()
        xa = x[a]
        ra = float(radius[a])
        query = wp.hash_grid_query(grid, xa, contact_radius * (ra + r_max) + skin)
        b = int(0)
        count = int(0)
        base = a * capacity
        while wp.hash_grid_query_next(query, b):
            if b > a:
                if wp.length(x[b] - xa) <= contact_radius * (ra + float(radius[b])) + skin:
                    if is_linked(adj_offsets, adj_other, a, b) == 0:
                        if count < capacity:
                            shear = vec3()
                            for k in range(old_count[a]):
                                if old_other[base + k] == b:
                                    shear = old_shear[base + k]
                            new_other[base + count] = b
                            new_shear[base + count] = shear
                        count += 1
        if count > capacity:
            wp.atomic_max(status, STATUS_CONTACT_OVERFLOW, float(count))
            count = capacity
        new_count[a] = count

    return current_positions, build_contact_rows


@functools.cache
def contact_kernel(track_energy: bool = False, real=wp.float32):
    """The contact force kernel in precision ``real``; ``track_energy`` (compile-time) adds the
    friction dissipation of each sphere a's row to ``friction_work[a]``."""
    vec3 = vec3_of(real)
    types = contact_types(real)
    ContactRows, PairLaw, contact_normal = types.ContactRows, types.PairLaw, types.contact_normal

    @kernel(module="unique")
    def contact_forces(rows: ContactRows, pairs: PairLaw, base: wp.array(dtype=wp.int32), flags: wp.array(dtype=wp.int32),
                       x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3), v: wp.array(dtype=vec3),
                       w: wp.array(dtype=vec3), dt_value: wp.array(dtype=real), rotations: int,
                       force: wp.array(dtype=vec3), torque: wp.array(dtype=vec3),
                       friction_work: wp.array(dtype=wp.float64)):
        """Frictional contacts: f_n = K_n (D - lambda_c (R_a + R_b)) <= 0, |F_s| <= -tan(phi_c) f_n.

        K_n, K_s follow the micro-macro relation with D_eq = lambda_c (R_a + R_b) and the E, nu of
        the pair's law (MODEL.md §4).
        """
        a = wp.tid()
        count = rows.count[a]
        if count == 0 or (flags[a] & HELD) != 0:
            return
        dt = dt_value[a]
        ra = pairs.radius[a]
        xa = x0[a]
        ua = u[a]
        va = v[a]
        wa = vec3()
        if rotations != 0:
            wa = w[a]
        fa_total = vec3()
        ta_total = vec3()
        dissipated = real(0.0)
        for k in range(count):
            s = a * rows.capacity + k
            b = base[a] + rows.other[s]      # rows hold partners within the sphere's scene
            rb = pairs.radius[b]
            d = (x0[b] - xa) + (u[b] - ua)
            d_c = pairs.contact_radius * (ra + rb)
            dist = wp.length(d)
            if dist >= d_c:
                rows.shear[s] = vec3()
                continue
            law, k_n, f_n = contact_normal(pairs, a, b, ra, rb, d_c, dist)
            n, arm_a, arm_b = arms_at(d, dist, ra, rb)
            vb = v[b]
            wb = vec3()
            if rotations != 0:
                wb = w[b]
            n_old, mid_a, mid_b = step_geometry(d, vb - va, dt, ra, rb)
            shear = rotate_shear(rows.shear[s], n_old, n, wa, wb, dt)
            old_shear = real(0.0)
            if wp.static(track_energy):
                old_shear = wp.length(shear)
            shear = shear_increment(shear, shear_stiffness(k_n, law.poisson, pairs.alpha), dt,
                                    relative_velocity(va, wa, mid_a, vb, wb, mid_b), n)
            limit = contact_shear_limit(law.tan_contact_friction, f_n)
            if wp.static(track_energy):
                dissipated += slip_work(shear, limit, shear_stiffness(k_n, law.poisson, pairs.alpha), old_shear)
            shear = cap_shear(shear, limit)
            rows.shear[s] = shear
            f = f_n * n - shear
            fa_total += f
            wp.atomic_sub(force, b, f)
            if rotations != 0:
                ta_total -= wp.cross(arm_a, shear)
                wp.atomic_add(torque, b, wp.cross(arm_b, shear))
        wp.atomic_add(force, a, fa_total)
        if rotations != 0:
            wp.atomic_add(torque, a, ta_total)
        if wp.static(track_energy):
            friction_work[a] = friction_work[a] + wp.float64(dissipated)

    return contact_forces
