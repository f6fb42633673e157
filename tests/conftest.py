import numpy as np
import pytest
import warp as wp

import dem_warp as dw
from kernels.constants import DRIVEN_ROT, DRIVEN_X, DRIVEN_Y, DRIVEN_Z

ALL_DRIVEN = DRIVEN_X | DRIVEN_Y | DRIVEN_Z | DRIVEN_ROT
R = 1.0e-3


def cuda_available() -> bool:
    return wp.get_cuda_device_count() > 0


def pytest_collection_modifyitems(config, items):
    if cuda_available():
        return
    skip = pytest.mark.skip(reason="no CUDA device")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


class NoCurve:
    """The part of a protocol runner a checkpoint stores: nothing here."""
    curve: dict = {}

    def runner_state(self):
        return {}

    def restore(self, curve, state):
        pass


def pair_model(material=dw.MORTAR, gap=0.0, radii=(R, R), linked=True, **kw):
    """Two spheres along x, centre distance R_a + R_b + gap, both fully driven."""
    ra, rb = radii
    centers = np.array([[0.0, 0.0, 0.0], [ra + rb + gap, 0.0, 0.0]])
    lam = 1.01 if linked else 0.5
    model = dw.Model.from_spheres(centers, np.array(radii), [material], interaction_radius=lam, sort=False,
                                  compactness=1.0)
    model.flags.assign(np.full(2, ALL_DRIVEN, dtype=np.int32))
    return model


def set_kinematics(state, u=None, v=None, w=None):
    for name, value in (("u", u), ("v", v), ("w", w)):
        if value is not None:
            getattr(state, name).assign(np.asarray(value, dtype=np.float32).reshape(-1, 3))


# a scene that runs in seconds: the 6 mm Jerier cube in simple compression
SMALL_SCENE = """
[specimen]
size = 0.006
r_min = 0.25e-3
r_max = 0.75e-3

[protocol]
kind = "uniaxial_compression"
strain_rate = 20.0
max_strain = 0.004

[output]
record_every = 200
checkpoint_every = 2
"""
