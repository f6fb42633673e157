"""Table of interaction laws, one row per link type (MODEL.md §2, §4, §7)."""
import warp as wp


@wp.struct
class InteractionLaw:
    young: float                   # E used in the micro-macro relation, Pa
    poisson: float                 # nu used in the micro-macro relation
    cohesion: float                # C0, Pa
    tensile_strength: float        # T, Pa
    softening: float               # zeta (0: brittle)
    tan_internal_friction: float   # tan(phi_i)
    tan_contact_friction: float    # tan(phi_c)
