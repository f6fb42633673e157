"""The Verlet skin test and a batch's host checks in one launch.

The Verlet skin test after a chunk (MODEL.md §3; dem_warp.core.contact_rows): how far spheres moved
since the last rebuild and in the last chunk, and the least-squares affine fit of that motion; and
a batch's host checks of every scene in one launch. Made per precision by :func:`skin_kernels`.
"""
import functools
from types import SimpleNamespace

import warp as wp

from . import kernel
from .energy import sphere_kinetic_energy
from .precision import name_of, vec3_of
from .reductions import block_add, block_max


@functools.cache
def skin_kernels(real=wp.float32):
    """The skin-test kernels for state arrays of precision ``real``, as a namespace."""
    vec3 = vec3_of(real)
    module = f"kernels.skin.{name_of(real)}"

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

    return SimpleNamespace(max_displacements=max_displacements, scene_checks=scene_checks,
                           motion_moments=motion_moments, nonaffine_motion=nonaffine_motion)
