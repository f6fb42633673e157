"""Warp kernels and the interaction laws of MODEL.md as pure ``@wp.func``s.

One file per law, so that each reads next to its equation:

- :mod:`kernels.geometry`     branch vectors and the cancellation-free stretch (MODEL.md §1)
- :mod:`kernels.stiffness`    Hentz micro-macro relation (MODEL.md §4), and the kernel that applies it
- :mod:`kernels.normal_law`   tension, softening, secant unloading, rupture (MODEL.md §4)
- :mod:`kernels.shear_law`    incremental shear force and Mohr-Coulomb caps (MODEL.md §4)
- :mod:`kernels.compaction`   the compaction slider and spring (MODEL.md §4)
- :mod:`kernels.laws`         the law table's row (one per link type)
- :mod:`kernels.links`        cohesive links: pair search at t = 0 and the link force kernels
- :mod:`kernels.contacts`     Verlet contact rows and contact forces (MODEL.md §3)
- :mod:`kernels.integrate`    leapfrog 6-DOF motion with Cundall damping (MODEL.md §5)
- :mod:`kernels.walls`        walls, platens, membrane and their servo (MODEL.md §6)
- :mod:`kernels.time_step`    each sphere's equivalent stiffness, the critical time step (MODEL.md §5)
- :mod:`kernels.skin`         the Verlet skin test and a batch's host checks
- :mod:`kernels.energy`       kinetic, stored and dissipated energies
- :mod:`kernels.measurement`  strain gauges, damage counts, reactions, link strains (MODEL.md §6)
- :mod:`kernels.reductions`   block reductions onto a few addresses
- :mod:`kernels.precision`    float32 / float64: the type every kernel is made for (MODEL.md §1)

Where a kernel takes many arrays, they travel as a struct made beside it (``links.link_inputs``,
``contacts.contact_rows``, ``contacts.pair_law``), not as positional lists at each call site.
The laws are generic ``@wp.func``s; kernels are made per precision (and per physics switch)
by cached factories, e.g. ``link_kernels(compaction, track_energy, real, softening_shear, shear_rupture)``.
Installed, this folder is the package ``dem_warp.kernels``.
"""
import ctypes.util
import functools
import os
import sys

import warp as wp

wp.config.log_level = wp.LOG_WARNING  # no banner or module-load lines in users' output


def _init_quietly() -> None:
    """Start Warp. On a host without the CUDA driver library its native start-up writes a
    warning to stderr, in the middle of every command's output; dem-warp says itself that no
    CUDA device is visible where one is asked for (dem_warp.apps.job.resolve_device), so that
    warning is silenced there. A host with a driver starts as usual, messages included."""
    if ctypes.util.find_library("cuda") is not None or os.environ.get("DEM_WARP_CUDA_WARNINGS"):
        wp.init()
        return
    sys.stderr.flush()
    try:
        saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    except OSError:
        wp.init()
        return
    os.dup2(devnull, 2)
    try:
        wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


_init_quietly()

# Nothing here is differentiated: compiling kernels without their backward (adjoint) pass
# halves the compile time of a first run and leaves the forward code as it is.
kernel = functools.partial(wp.kernel, enable_backward=False)


def recorded_launch(kernel, threads: int, inputs: list, device):
    """A step kernel's launch recorded once (Warp ``record_cmd``): the callable that replays it
    with no argument packing, which is most of a small CPU step. (Smaller CUDA blocks for small
    launches were measured and gained nothing: benchmarks/HISTORY.md, "Every scene running".)"""
    return wp.launch(kernel, threads, inputs=inputs, device=device, record_cmd=True).launch
