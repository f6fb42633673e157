"""The readings of the cohesive law that the thesis leaves open (MODEL.md §4, §9), each against
an analytic two-sphere reference: the shear of a softening link and rupture in shear."""
import numpy as np
import pytest

from pathlib import Path

import dem_warp as dw
from dem_warp.scene import params
from dem_warp.kernels.constants import BROKEN, CONTACT, SOFTENING
from dem_warp.kernels.shear_law import SOFTENING_SHEAR
from dem_warp.scene.materials import THESIS_MICRO_MACRO, WRITTEN_LAW, LinkLaw
from helpers import R, pair_model, set_kinematics

ZETA = 2.0
MAT = dw.MORTAR.with_(softening=ZETA)
TAN_PHI = np.tan(np.radians(MAT.internal_friction_angle))


def slide(sim, normal_stretch, speed, steps):
    """Hold a normal stretch, slide b along y at ``speed``; the |F_s| and f_n history."""
    set_kinematics(sim.state, u=[[0, 0, 0], [normal_stretch, 0, 0]], v=[[0, 0, 0], [0, speed, 0]])
    shear, normal = [], []
    sim.chunk = 1
    for _ in range(steps):
        sim.run(1)
        shear.append(np.linalg.norm(sim.state.link_shear.numpy()[0]))
        normal.append(float(sim.state.link_f_n.numpy()[0]))
    return np.array(shear), np.array(normal)


def pair(law: LinkLaw):
    model = pair_model(MAT)
    sim = dw.Simulator(model, contacts=False, damping=0.0, law=law)
    k_n = float(model.links.k_n.numpy()[0])
    k_s = float(model.links.k_s.numpy()[0])
    s_int = np.pi * R ** 2
    return sim, k_n, k_s, s_int, s_int * MAT.tensile_strength / k_n


# (softening_shear, cohesion factor, K_s factor) at a remaining normal capacity c
READINGS = [("kept", lambda c: 1.0, lambda c: 1.0), ("cohesion_scaled", lambda c: c, lambda c: 1.0),
            ("scaled", lambda c: c, lambda c: c), ("cohesion_lost", lambda c: 0.0, lambda c: 1.0)]


@pytest.mark.parametrize("reading, cohesion_factor, stiffness_factor", READINGS)
def test_shear_of_a_softening_link(reading, cohesion_factor, stiffness_factor):
    sim, k_n, k_s, s_int, u_e = pair(LinkLaw(softening_shear=reading))
    stretch = 1.5 * u_e        # on the softening branch: f_n = K_n / zeta (u_r - u_n) = 0.75 S_int T
    capacity = (1 + ZETA - 1.5) / ZETA
    speed = 1e-3
    limit = s_int * MAT.cohesion - TAN_PHI * capacity * s_int * MAT.tensile_strength
    steps = int(1.5 * limit / (k_s * speed * sim.dt)) + 5
    fs, fn = slide(sim, stretch, speed, steps)
    assert sim.state.link_state.numpy()[0] == SOFTENING
    # sliding stretches the link a little: the envelope gives the normal force of every step
    assert fn[0] == pytest.approx(capacity * s_int * MAT.tensile_strength, rel=1e-4)
    c_now = fn[-1] / (s_int * MAT.tensile_strength)
    expected = s_int * MAT.cohesion * cohesion_factor(c_now) - TAN_PHI * fn[-1]
    if expected <= 0:
        assert np.all(fs == 0.0)
        return
    assert fs[-1] == pytest.approx(expected, rel=1e-4)
    # the elastic slope: K_s, times the capacity where the reading scales it
    disp = speed * sim.dt * np.arange(1, steps + 1)
    slope = k_s * stiffness_factor(capacity)
    elastic = slope * disp < 0.5 * expected
    np.testing.assert_allclose(fs[elastic], slope * disp[elastic], rtol=2e-3, atol=1e-6 * expected)


def test_the_readings_and_their_codes():
    """The default is the reading docs/THESIS.md chose, the law as written stays selectable, and
    the names of the scene keys are the codes the kernels are compiled for."""
    assert LinkLaw() == LinkLaw(softening_shear="cohesion_lost", shear_rupture=False)
    assert WRITTEN_LAW == LinkLaw(softening_shear="kept", shear_rupture=False)
    assert list(SOFTENING_SHEAR) == list(params.SOFTENING_SHEAR)
    assert [SOFTENING_SHEAR[name] for name in params.SOFTENING_SHEAR] == list(range(len(SOFTENING_SHEAR)))
    with pytest.raises(ValueError, match="softening_shear"):
        LinkLaw(softening_shear="halved").check()


def test_the_written_law_gives_the_curves_it_gave_before_the_readings_existed():
    """Selected, the law as the thesis writes it (thesis micro-macro constants, full shear of a
    softening link) gives the curves of the code before the law switches and the new defaults
    (tests/data/thesis_law_reference.npz, made with that code on this CPU backend), bit for bit.
    That code stopped on the first record at or past the strain limit; the runs now stop on the
    crossing step itself, so each run here is ended on the reference's last step instead."""
    from dem_warp.specimen.build import small_cube
    from dem_warp.specimen.concrete import concrete_model
    from dem_warp.scene.protocol import Protocol
    from dem_warp.loading.run import make_run
    ref = np.load(Path(__file__).parent / "data" / "thesis_law_reference.npz")
    cube = small_cube()
    last = {name: int(ref[f"{name}/step"][-1]) for name in ("compression", "tension")}
    for name, p in (("compression", Protocol(strain_rate=20.0, max_strain=1.0, peak_drop=0.0,
                                             max_steps=last["compression"])),
                    ("tension", Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=1.0, peak_drop=0.0,
                                         max_steps=last["tension"]))):
        run = make_run(concrete_model(cube, micro_macro=THESIS_MICRO_MACRO), p, record_every=100, record_energy=False,
                       damping=0.4, law=WRITTEN_LAW)
        run.runner.run()
        for k in ("step", "axial_strain", "axial_stress", "lateral_strain", "broken_link_fraction"):
            assert np.array_equal(np.asarray(run.runner.curve[k]), ref[f"{name}/{k}"]), (name, k)
        assert np.array_equal(run.sim.state.u.numpy(), ref[f"{name}/u"]), name


@pytest.mark.parametrize("rupture", [False, True])
def test_rupture_in_shear(rupture):
    sim, k_n, k_s, s_int, u_e = pair(LinkLaw(shear_rupture=rupture))
    compression = -0.5 * u_e
    f_n = k_n * compression
    limit = s_int * MAT.cohesion - TAN_PHI * f_n
    speed = 1e-3
    steps = int(1.5 * limit / (k_s * speed * sim.dt)) + 5
    fs, fn = slide(sim, compression, speed, steps)
    state = sim.state.link_state.numpy()[0]
    if not rupture:       # plastic sliding on the Mohr-Coulomb limit (eq. 3.19 as MODEL.md reads it)
        assert state == SOFTENING or fs[-1] == pytest.approx(s_int * MAT.cohesion - TAN_PHI * fn[-1], rel=1e-4)
        assert np.max(fs) <= limit * (1 + 1e-4)
        return
    # the step whose trial shear passes the limit breaks the link; in compression it goes on as
    # a frictional contact from the old D_eq: |F_s| <= -tan(phi_c) f_n, no cohesion
    i = int(np.argmax(fs == 0.0)) if np.any(fs == 0.0) else len(fs)
    assert i < len(fs)
    assert k_s * speed * sim.dt * (i + 1) == pytest.approx(limit, rel=2e-3, abs=k_s * speed * sim.dt)
    assert state == CONTACT
    assert sim.state.link_u_max.numpy()[0] < 0.0         # marked as a rupture in shear
    assert fs[-1] == pytest.approx(-np.tan(np.radians(MAT.contact_friction_angle)) * fn[-1], rel=1e-4)
    assert fs[-1] < 0.5 * limit


def test_rupture_in_shear_in_tension_leaves_the_pair_apart():
    sim, k_n, k_s, s_int, u_e = pair(LinkLaw(shear_rupture=True))
    speed = 1e-3
    steps = int(2.0 * s_int * MAT.cohesion / (k_s * speed * sim.dt)) + 5
    fs, fn = slide(sim, 0.5 * u_e, speed, steps)
    assert sim.state.link_state.numpy()[0] == BROKEN
    assert fs[-1] == 0.0 and fn[-1] == 0.0
    assert np.all(sim.state.force.numpy() == 0.0)
