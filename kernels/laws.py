"""Table of interaction laws, one row per link type (MODEL.md §2, §4, §7)."""
import functools

import warp as wp


@functools.cache
def interaction_law(real=wp.float32):
    """The law row as a Warp struct of scalars of type ``real`` (kernels.precision)."""

    @wp.struct
    class InteractionLaw:
        young: real                   # E used in the micro-macro relation, Pa
        poisson: real                 # nu used in the micro-macro relation
        cohesion: real                # C0, Pa
        tensile_strength: real        # T, Pa
        softening: real               # zeta (0: brittle)
        tan_internal_friction: real   # tan(phi_i)
        tan_contact_friction: real    # tan(phi_c)

    return InteractionLaw
