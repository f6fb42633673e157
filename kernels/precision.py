"""Floating-point precision of a run (scene key ``solver.precision``, MODEL.md §1).

Every kernel is compiled for one scalar type ``real`` (float32 or float64) and its vector
``vec3_of(real)``; the laws (``@wp.func``) are generic and take the type of their arguments,
so both precisions run the same code. Literals inside laws are written ``type(x)(c)``: Warp
reads a bare ``2.0`` as float32 and refuses to mix it with float64.
"""
import numpy as np
import warp as wp

PRECISIONS = {"float32": wp.float32, "float64": wp.float64}


def real_of(precision: str):
    """The Warp scalar type of a precision name."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision {precision!r} must be one of {sorted(PRECISIONS)}.")
    return PRECISIONS[precision]


def vec3_of(real):
    return wp.vec3d if real is wp.float64 else wp.vec3f


def numpy_of(real):
    return np.float64 if real is wp.float64 else np.float32


def name_of(real) -> str:
    return "float64" if real is wp.float64 else "float32"
