"""Integer codes shared by the kernels and the Python layer."""
import warp as wp

# Link states (MODEL.md §3)
COHESIVE = wp.constant(0)   # elastic cohesive link
SOFTENING = wp.constant(1)  # cohesive link on (or unloaded from) the softening branch
BROKEN = wp.constant(2)     # ruptured; inactive until D_ab <= D_eq
CONTACT = wp.constant(3)    # revived as a frictional contact measured from the old D_eq

# Sphere flags: a driven degree of freedom keeps the velocity a protocol gives it.
DRIVEN_X = wp.constant(1)
DRIVEN_Y = wp.constant(2)
DRIVEN_Z = wp.constant(4)
DRIVEN_ROT = wp.constant(8)
# held: a scene of a batch that ended; its spheres, links and contacts are left as they are
HELD = wp.constant(16)

# Slots of the status array read back once per chunk
STATUS_NONFINITE = wp.constant(0)
STATUS_CONTACT_OVERFLOW = wp.constant(1)
STATUS_PAIR_ERROR = wp.constant(2)
STATUS_SIZE = 3
