"""What the tests share: small models and scenes, kinematics setters, the run of a protocol."""
import numpy as np

import dem_warp as dw
from dem_warp.kernels.constants import DRIVEN_ROT, DRIVEN_X, DRIVEN_Y, DRIVEN_Z
from dem_warp.loading.run import make_run

ALL_DRIVEN = DRIVEN_X | DRIVEN_Y | DRIVEN_Z | DRIVEN_ROT
R = 1.0e-3


class NoCurve:
    """The part of a protocol runner a checkpoint stores: nothing here."""
    curve: dict = {}

    def runner_state(self):
        return {}

    def restore(self, curve, state):
        pass


def pair_model(material=dw.MORTAR, gap=0.0, radii=(R, R), linked=True, **kw):
    """Two spheres along x, centre distance R_a + R_b + gap, both fully driven; ``kw`` go to
    Model.from_spheres (micro_macro, precision)."""
    ra, rb = radii
    centers = np.array([[0.0, 0.0, 0.0], [ra + rb + gap, 0.0, 0.0]])
    lam = 1.01 if linked else 0.5
    model = dw.Model.from_spheres(centers, np.array(radii), [material], interaction_radius=lam, sort=False,
                                  compactness=1.0, **kw)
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


def run_protocol(model, protocol, record_every=200, **sim_kw):
    """Runs ``protocol`` on ``model`` (damping 0.4 unless given): (curve arrays, summary, simulator)."""
    run = make_run(model, protocol, record_every=record_every, **{"damping": 0.4, **sim_kw})
    summary = run.runner.run()
    return {k: np.asarray(v) for k, v in run.runner.curve.items()}, summary, run.sim
