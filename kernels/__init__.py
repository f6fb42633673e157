"""Warp kernels and the interaction laws of MODEL.md as pure ``@wp.func``s.

One file per law, so that each reads next to its equation:

- :mod:`kernels.geometry`     branch vectors and the cancellation-free stretch (MODEL.md §1)
- :mod:`kernels.stiffness`    Hentz micro-macro relation (MODEL.md §4)
- :mod:`kernels.normal_law`   tension, softening, secant unloading, rupture (MODEL.md §4)
- :mod:`kernels.shear_law`    incremental shear force and Mohr-Coulomb caps (MODEL.md §4)
- :mod:`kernels.links`        cohesive-link kernels: pair search and link forces
- :mod:`kernels.contacts`     Verlet contact rows and contact forces (MODEL.md §3)
- :mod:`kernels.integrate`    leapfrog 6-DOF motion with Cundall damping (MODEL.md §5)
- :mod:`kernels.diagnostics`  energies, critical time step, reductions
- :mod:`kernels.precision`    float32 / float64: the type every kernel is made for (MODEL.md §1)

The laws are generic ``@wp.func``s; kernels are made per precision (and per physics switch)
by cached factories, e.g. ``link_kernels(compaction, track_work, real)``.
"""
import functools

import warp as wp

# Nothing here is differentiated: compiling kernels without their backward (adjoint) pass
# halves the compile time of a first run and leaves the forward code as it is.
kernel = functools.partial(wp.kernel, enable_backward=False)
