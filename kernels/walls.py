"""Rigid walls, platens, the membrane and their servo control (MODEL.md §6).

A wall is a plane normal to one axis. Sphere-wall contacts follow the contact law with the
wall acting as a mirror sphere: D_eq = 2R, S_int = pi R^2, and the overlap counts twice, so
K_w = 2 K_n(E, nu, pi R^2, 2R). On a simple cubic lattice this makes the last layer exactly as
stiff as the bulk. Walls are frictionless (lubricated platens). A membrane (cylinders) is a
pressure on a fixed set of lateral spheres, shared in proportion to R^2.

Everything a step needs stays on the device: the wall positions, the servo and the stress
ramps advance in ``update_walls`` (one thread), so a chunk runs with no host synchronisation.
Wall quantities are float64 in either precision; the kernels that touch sphere arrays are made
per precision by :func:`wall_kernels` (kernels.precision).
"""
import functools
from types import SimpleNamespace
from typing import Any

import warp as wp

from . import kernel
from .constants import HELD
from .precision import name_of, vec3_of

WALL_OFF = wp.constant(0)        # not touching spheres; the host keeps its position on the specimen's face
WALL_VELOCITY = wp.constant(1)   # strain-controlled: moves at a given velocity
WALL_STRESS = wp.constant(2)     # stress-controlled by the servo
WALL_PRESSURE = wp.constant(3)   # membrane: the target stress is applied as a pressure

WALLS_MAX = 6                    # a box's; a cylinder has 3
wall_positions = wp.types.vector(length=WALLS_MAX, dtype=wp.float64)   # a kernel argument: no copy

SHAPE_BOX = wp.constant(0)
SHAPE_CYLINDER = wp.constant(1)
RADIAL = wp.constant(3)          # axis code of a membrane


@wp.struct
class WallSet:
    axis: wp.array(dtype=wp.int32)          # 0, 1, 2 or RADIAL
    side: wp.array(dtype=wp.int32)          # +1: low wall (pushes towards +axis), -1: high wall
    mode: wp.array(dtype=wp.int32)
    pos0: wp.array(dtype=wp.float64)        # initial position along the axis, m (model origin)
    disp: wp.array(dtype=wp.float64)        # displacement along the axis, m
    vel: wp.array(dtype=wp.float64)         # velocity along the axis, m/s
    target: wp.array(dtype=wp.float64)      # base target stress, Pa, compression positive
    target_rate: wp.array(dtype=wp.float64)  # ramp of the base target, Pa/s
    target_final: wp.array(dtype=wp.float64)  # the ramp stops here
    ratio: wp.array(dtype=wp.float64)       # target += ratio * stress[source] (proportional paths)
    source: wp.array(dtype=wp.int32)        # -1: none
    gain: wp.array(dtype=wp.float64)
    max_speed: wp.array(dtype=wp.float64)   # servo speed cap, m/s
    force: wp.array(dtype=wp.float64)       # normal force summed during the step, N (compressive)
    stiffness: wp.array(dtype=wp.float64)   # sum of K_w of touching spheres, N/m
    reaction: wp.array(dtype=wp.float64)    # force of the last finished step, N
    stress: wp.array(dtype=wp.float64)      # reaction / current area, Pa
    target_now: wp.array(dtype=wp.float64)  # effective target, Pa
    area: wp.array(dtype=wp.float64)        # current area, m2
    work: wp.array(dtype=wp.float64)        # work done on the specimen, J
    radius: wp.array(dtype=wp.float64)      # [0]: current cylinder radius, m (host-updated)
    shape: int


@wp.func
def span(W: WallSet, axis: int, lo: int, hi: int):
    """Distance between the high and the low wall of an axis, among walls lo .. hi-1 (one
    specimen's: a batch packs the walls of several)."""
    low = wp.float64(0.0)
    high = wp.float64(0.0)
    for w in range(lo, hi):
        if W.axis[w] == axis:
            if W.side[w] > 0:
                low = W.pos0[w] + W.disp[w]
            else:
                high = W.pos0[w] + W.disp[w]
    return high - low


@wp.func
def spans(W: WallSet, lo: int, hi: int):
    """The distances between the walls of each axis (x, y, z) of the specimen whose walls are
    lo .. hi-1, computed once for all its walls' areas."""
    return wp.vec3d(span(W, 0, lo, hi), span(W, 1, lo, hi), span(W, 2, lo, hi))


@wp.func
def current_area(W: WallSet, w: int, between: wp.vec3d, group: int):
    """Area of wall w of a specimen with spans ``between`` (:func:`spans`; cylinder radius:
    radius[group])."""
    axis = W.axis[w]
    r = W.radius[group]
    pi = wp.float64(3.141592653589793)
    if axis == RADIAL:
        return wp.float64(2.0) * pi * r * between[2]
    if W.shape == SHAPE_CYLINDER:
        return pi * r * r
    return between[(axis + 1) % 3] * between[(axis + 2) % 3]


@wp.func
def wall_gap(W: WallSet, w: int, x0: Any, u: Any, i: int, r: wp.float64):
    """Gap between sphere i and wall w, m, in float64 (negative: overlap); +1 for walls that are off."""
    mode = W.mode[w]
    if mode != WALL_VELOCITY and mode != WALL_STRESS:
        return wp.float64(1.0)
    k = W.axis[w]
    x = wp.float64(x0[i][k]) + wp.float64(u[i][k])
    return wp.float64(float(W.side[w])) * (x - (W.pos0[w] + W.disp[w])) - r


@wp.func
def wall_normal_force(k_w: Any, gap: wp.float64):
    """The wall's push on an overlapping sphere, N: K_w times the overlap (gap < 0)."""
    return -wp.float64(k_w) * gap


@wp.func
def membrane_force(W: WallSet, membrane: int, weight: Any, h: Any):
    """The membrane's force on a sphere of share ``weight`` whose centre is at ``h`` from the
    axis (horizontal): radially inwards, the pressure times the lateral area times the share."""
    total = type(weight)(W.target_now[membrane] * W.area[membrane])
    return -(total * weight / wp.length(h)) * h


@functools.cache
def wall_kernels(real=wp.float32, batched: bool = False):
    """The sphere-wall, membrane and wall-update kernels for a run of precision ``real``, as a
    namespace. ``batched`` (compile-time): the WallSet holds the walls of several specimens
    (dem_warp.apps.batch), group g's walls are first[g] .. first[g+1]-1, sphere i meets those of
    group[i] only (-1: none) and a held sphere none, and update_walls runs a thread per group,
    over the groups whose ``active`` is 1; otherwise one specimen's walls, and one thread."""
    vec3 = vec3_of(real)
    module = f"kernels.walls.{name_of(real)}{'.batched' if batched else ''}"

    @kernel(module=module)
    def wall_contacts(W: WallSet, x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                      radius: wp.array(dtype=real), wall_k: wp.array(dtype=real), force: wp.array(dtype=vec3),
                      group: wp.array(dtype=wp.int32), first: wp.array(dtype=wp.int32),
                      flags: wp.array(dtype=wp.int32), active: wp.array(dtype=wp.int32)):
        """Frictionless sphere-wall contacts, f = K_w overlap; the gap is formed in float64."""
        i = wp.tid()
        lo = int(0)
        hi = W.axis.shape[0]
        if wp.static(batched):
            g = group[i]
            if g < 0 or (flags[i] & HELD) != 0:
                return
            if active[g] == 0:
                return
            lo = first[g]
            hi = first[g + 1]
        r = wp.float64(radius[i])
        f = vec3()
        touched = int(0)
        for w in range(lo, hi):
            gap = wall_gap(W, w, x0, u, i, r)
            if gap < wp.float64(0.0):
                kw = wall_k[i]
                fn = wall_normal_force(kw, gap)
                k = W.axis[w]
                f[k] = f[k] + real(W.side[w]) * real(fn)
                wp.atomic_add(W.force, w, fn)
                wp.atomic_add(W.stiffness, w, wp.float64(kw))
                touched = 1
        if touched != 0:
            force[i] = force[i] + f

    @kernel(module=module)
    def membrane_forces(W: WallSet, membrane: int, ids: wp.array(dtype=wp.int32), weight: wp.array(dtype=real),
                        x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3), v: wp.array(dtype=vec3),
                        dt_value: wp.array(dtype=real), track_energy: int, force: wp.array(dtype=vec3),
                        driver_work: wp.array(dtype=wp.float64)):
        """Pressure of the membrane on its spheres, radially inwards, total = p x lateral area."""
        k = wp.tid()
        i = ids[k]
        x = x0[i] + u[i]
        h = vec3(x[0], x[1], real(0.0))
        if wp.length(h) == real(0.0):
            return
        f = membrane_force(W, membrane, weight[k], h)
        force[i] = force[i] + f
        if track_energy != 0:
            driver_work[i] = driver_work[i] + wp.float64(wp.dot(f, v[i]) * dt_value[i])

    @kernel(module=module)
    def wall_moments(W: WallSet, x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                     radius: wp.array(dtype=real), wall_k: wp.array(dtype=real),
                     moment: wp.array(dtype=wp.mat33d)):
        """Adds (P_c - G_i) (x) f of each sphere-wall contact to ``moment`` (kernels.stress),
        the contact point on the wall's plane."""
        i = wp.tid()
        r = wp.float64(radius[i])
        m = wp.mat33d()
        for w in range(W.axis.shape[0]):
            gap = wall_gap(W, w, x0, u, i, r)
            if gap < wp.float64(0.0):
                k = W.axis[w]
                side = wp.float64(float(W.side[w]))
                arm = wp.vec3d()
                arm[k] = -side * (r + gap)
                f = wp.vec3d()
                f[k] = side * wall_normal_force(wall_k[i], gap)
                m += wp.outer(arm, f)
        moment[i] = moment[i] + m

    @kernel(module=module)
    def membrane_moments(W: WallSet, membrane: int, ids: wp.array(dtype=wp.int32), weight: wp.array(dtype=real),
                         x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3), radius: wp.array(dtype=real),
                         moment: wp.array(dtype=wp.mat33d)):
        """Adds (P_c - G_i) (x) f of the membrane's push on each of its spheres, at the sphere's
        outer point."""
        k = wp.tid()
        i = ids[k]
        x = x0[i] + u[i]
        h = vec3(x[0], x[1], real(0.0))
        rr = wp.length(h)
        if rr == real(0.0):
            return
        f = wp.vec3d(membrane_force(W, membrane, weight[k], h))
        arm = wp.vec3d((radius[i] / rr) * h)
        moment[i] = moment[i] + wp.outer(arm, f)

    @kernel(module=module)
    def wall_energy(W: WallSet, x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                    radius: wp.array(dtype=real), wall_k: wp.array(dtype=real), out: wp.array(dtype=wp.float64)):
        """Elastic energy of the sphere-wall contacts, 1/2 K_w overlap^2 (J)."""
        i = wp.tid()
        r = wp.float64(radius[i])
        e = wp.float64(0.0)
        for w in range(W.axis.shape[0]):
            gap = wall_gap(W, w, x0, u, i, r)
            if gap < wp.float64(0.0):
                e += wp.float64(0.5) * wp.float64(wall_k[i]) * gap * gap
        if e > wp.float64(0.0):
            wp.atomic_add(out, 0, e)

    @kernel(module=module)
    def update_walls(W: WallSet, dt_value: wp.array(dtype=real), first: wp.array(dtype=wp.int32),
                     dt_index: wp.array(dtype=wp.int32), active: wp.array(dtype=wp.int32)):
        """A thread per specimen: stresses, ramps, servo, then the walls move for the next step.

        Servo (WALL_STRESS): per step the wall moves inwards by gain x (target - stress) x area / sum K_w,
        a fraction ``gain`` of the move that would cancel the error if only the wall contacts
        deformed, capped at max_speed dt. A wall that touches nothing approaches at max_speed.
        """
        g = wp.tid()
        lo = int(0)
        n = W.axis.shape[0]
        dt = wp.float64(dt_value[0])
        if wp.static(batched):
            if active[g] == 0:
                return
            lo = first[g]
            n = first[g + 1]
            dt = wp.float64(dt_value[dt_index[g]])      # the group's specimen's time step
        between = spans(W, lo, n)      # once: the areas of all the walls are made of them
        for w in range(lo, n):
            area = current_area(W, w, between, g)
            W.area[w] = area
            W.reaction[w] = W.force[w]
            if W.mode[w] == WALL_PRESSURE:
                W.stress[w] = W.target_now[w]
            elif area > wp.float64(0.0):
                W.stress[w] = W.force[w] / area
        for w in range(lo, n):
            rate = W.target_rate[w]
            if rate != wp.float64(0.0):
                t = W.target[w] + rate * dt
                if (rate > wp.float64(0.0) and t > W.target_final[w]) or (rate < wp.float64(0.0) and t < W.target_final[w]):
                    t = W.target_final[w]
                W.target[w] = t
            target = W.target[w]
            src = W.source[w]
            if src >= 0:            # a wall of the same specimen, numbered from its first
                target = target + W.ratio[w] * W.stress[lo + src]
            W.target_now[w] = target
            mode = W.mode[w]
            side = wp.float64(float(W.side[w]))
            if mode == WALL_STRESS:
                cap = W.max_speed[w]
                inward = cap
                k = W.stiffness[w]
                if k > wp.float64(0.0):
                    inward = W.gain[w] * (target - W.stress[w]) * W.area[w] / (k * dt)
                    inward = wp.max(-cap, wp.min(cap, inward))
                W.vel[w] = side * inward
            if mode == WALL_VELOCITY or mode == WALL_STRESS:
                W.work[w] = W.work[w] + W.force[w] * side * W.vel[w] * dt
                W.disp[w] = W.disp[w] + W.vel[w] * dt
            W.force[w] = wp.float64(0.0)
            W.stiffness[w] = wp.float64(0.0)

    @kernel(module=module)
    def wall_stiffness(W: WallSet, positions: wall_positions, x0: wp.array(dtype=wp.vec3d),
                       u: wp.array(dtype=vec3), radius: wp.array(dtype=wp.float64),
                       mirror: wp.array(dtype=wp.float64), r_max: wp.float64, k_t: wp.array(dtype=vec3)):
        """The critical time step's share of the walls (MODEL.md §5): K_w (``mirror``) added on a
        wall's axis to every sphere of the layer next to it (closer than R_max), at the wall
        ``positions`` the host knows; float64 geometry, the sum rounded once to the run's precision."""
        i = wp.tid()
        k = k_t[i]
        for w in range(W.axis.shape[0]):
            a = W.axis[w]
            if a == RADIAL:
                continue
            x = x0[i][a] + wp.float64(u[i][a])
            if wp.float64(float(W.side[w])) * (x - positions[w]) - radius[i] < r_max:
                k[a] = real(wp.float64(k[a]) + mirror[i])
        k_t[i] = k

    @kernel(module=module)
    def gather_walls(W: WallSet, out: wp.array2d(dtype=wp.float64)):
        """The fields the step writes (dem_warp.loading.devices.DEVICE_FIELDS, in that order), packed for
        one copy to the host: the host reads walls at every chunk end."""
        w = wp.tid()
        out[0, w] = W.disp[w]
        out[1, w] = W.vel[w]
        out[2, w] = W.target[w]
        out[3, w] = W.target_now[w]
        out[4, w] = W.force[w]
        out[5, w] = W.stiffness[w]
        out[6, w] = W.reaction[w]
        out[7, w] = W.stress[w]
        out[8, w] = W.area[w]
        out[9, w] = W.work[w]

    return SimpleNamespace(wall_contacts=wall_contacts, membrane_forces=membrane_forces, wall_energy=wall_energy,
                           update_walls=update_walls, gather_walls=gather_walls,
                           wall_stiffness=wall_stiffness, wall_moments=wall_moments,
                           membrane_moments=membrane_moments)
