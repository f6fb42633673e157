"""Reductions onto a few addresses (sums, maxima, minima), the machinery every host check uses.

Thread t folds items t, t + stride, ... (coalesced reads), then each block of BLOCK threads folds
its threads' values in shared memory and makes one atomic. On CUDA at most MAX_BLOCKS blocks (a
few per multiprocessor), so a million spheres make ~1k atomics and 1k block folds; on the CPU one
thread does it all. Launch with :func:`reduction_launch`, which passes the stride as the kernel's
last argument; every thread must reach the block call.
"""
import functools
from types import SimpleNamespace
from typing import Any

import warp as wp

from . import kernel
from .precision import name_of, vec3_of

BLOCK = 256
MAX_BLOCKS = 1024


def reduction_threads(n: int, device) -> int:
    """Threads of a reduction over n items: whole blocks on CUDA, one thread on the CPU."""
    if not wp.get_device(device).is_cuda:
        return 1
    return max(1, min((n + BLOCK - 1) // BLOCK, MAX_BLOCKS)) * BLOCK


def reduction_launch(kernel, n: int, inputs: list, device) -> None:
    """Launches a reduction kernel over n items (the stride is appended to ``inputs``)."""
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


@kernel
def sum_float64(values: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.float64), stride: int):
    """out[0] += sum of values (a reduction: :func:`reduction_launch`)."""
    t = wp.tid()
    total = wp.float64(0.0)
    for i in range(t, values.shape[0], stride):
        total += values[i]
    block_add(out, 0, total)


@functools.cache
def reduction_kernels(real=wp.float32):
    """The reductions over state arrays of precision ``real``, as a namespace."""
    vec3 = vec3_of(real)
    module = f"kernels.reductions.{name_of(real)}"

    @kernel(module=module)
    def largest_length(u: wp.array(dtype=vec3), out: wp.array(dtype=real), stride: int):
        """out[0] = max |u| (a reduction: :func:`reduction_launch`)."""
        t = wp.tid()
        length = real(0.0)
        for i in range(t, u.shape[0], stride):
            length = wp.max(length, wp.length(u[i]))
        block_max(out, 0, length, t)

    return SimpleNamespace(largest_length=largest_length)
