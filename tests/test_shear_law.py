"""Shear: elastic increment, Mohr-Coulomb sliding of a link, Coulomb friction of a contact."""
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.scene.materials import THESIS_MICRO_MACRO
from helpers import R, pair_model, set_kinematics
from dem_warp.kernels.constants import BROKEN, CONTACT


def slide(sim, normal_stretch, speed, steps):
    """Hold a normal stretch, slide b along y at ``speed``; return the |F_s| history."""
    set_kinematics(sim.state, u=[[0, 0, 0], [normal_stretch, 0, 0]], v=[[0, 0, 0], [0, speed, 0]])
    out = []
    sim.chunk = 1
    for _ in range(steps):
        sim.run(1)
        out.append(np.linalg.norm(sim.state.link_shear.numpy()[0]))
    return np.array(out)


def test_link_slides_exactly_at_mohr_coulomb_limit():
    mat = dw.MORTAR
    model = pair_model(mat)
    sim = dw.Simulator(model, contacts=False, damping=0.0)
    k_n = float(model.links.k_n.numpy()[0])
    k_s = float(model.links.k_s.numpy()[0])
    s_int = np.pi * R ** 2
    compression = -2.0 * s_int * mat.cohesion / k_n            # u_n < 0
    f_n = k_n * compression
    limit = s_int * mat.cohesion - np.tan(np.radians(mat.internal_friction_angle)) * f_n
    speed = 1e-3
    steps = int(1.5 * limit / (k_s * speed * sim.dt)) + 5
    fs = slide(sim, compression, speed, steps)
    # elastic part: F_s = K_s * tangential displacement; the velocity set before step 1 is the
    # mid-step velocity that brought b to its position, so step k has slid (k + 1) v dt
    disp = speed * sim.dt * np.arange(1, steps + 1)
    elastic = k_s * disp < 0.9 * limit
    np.testing.assert_allclose(fs[elastic], k_s * disp[elastic], rtol=2e-4, atol=1e-6 * limit)
    # plastic part: exactly on the limit of the current normal force (sliding lengthens D a little)
    f_n_now = float(sim.state.link_f_n.numpy()[0])
    assert f_n_now == pytest.approx(f_n, rel=2e-3)
    tan_phi = np.tan(np.radians(mat.internal_friction_angle))
    assert fs[-1] == pytest.approx(s_int * mat.cohesion - tan_phi * f_n_now, rel=1e-5)
    assert np.max(fs) <= limit * (1 + 1e-5)


def test_contact_friction_after_rupture():
    mat = dw.MORTAR.with_(contact_friction_angle=30.0)
    model = pair_model(mat)
    sim = dw.Simulator(model, contacts=False, damping=0.0)
    k_n = float(model.links.k_n.numpy()[0])
    u_e = np.pi * R ** 2 * mat.tensile_strength / k_n
    set_kinematics(sim.state, u=[[0, 0, 0], [(2 + mat.softening) * u_e, 0, 0]])
    sim.evaluate_forces()
    assert sim.state.link_state.numpy()[0] == BROKEN
    compression = -0.5 * u_e
    speed = 1e-3
    k_s = float(model.links.k_s.numpy()[0])
    limit = np.tan(np.radians(30.0)) * k_n * 0.5 * u_e
    steps = int(2 * limit / (k_s * speed * sim.dt)) + 5
    fs = slide(sim, compression, speed, steps)
    assert sim.state.link_state.numpy()[0] == CONTACT
    f_n_now = float(sim.state.link_f_n.numpy()[0])
    assert f_n_now == pytest.approx(-0.5 * k_n * u_e, rel=1e-2)
    assert fs[-1] == pytest.approx(-np.tan(np.radians(30.0)) * f_n_now, rel=1e-5)
    assert limit > 0
    # pulled apart again: a contact carries no tension and forgets its shear
    set_kinematics(sim.state, u=[[0, 0, 0], [0.1 * u_e, 0, 0]], v=np.zeros((2, 3)))
    sim.evaluate_forces()
    assert np.all(sim.state.force.numpy() == 0.0)


def test_new_contact_between_unlinked_spheres():
    mat = dw.MORTAR.with_(contact_friction_angle=20.0)
    model = pair_model(mat, gap=0.2 * R, linked=False, micro_macro=THESIS_MICRO_MACRO)
    assert model.links.count == 0
    sim = dw.Simulator(model, contacts=True, damping=0.0, time_step=1e-8)
    assert sim.state.contact_count.numpy().sum() == 1  # within the Verlet skin
    a, b, g = 3.7, 2.198, 3.79
    nu = mat.poisson
    k_n = mat.young * np.pi * R ** 2 / (2 * R) * (1 + a) / (b * (1 + nu) + g * (1 - a * nu))
    for gap in (0.1 * R, 0.0):
        set_kinematics(sim.state, u=[[0, 0, 0], [gap - 0.2 * R, 0, 0]])
        sim.evaluate_forces()
        assert np.all(sim.state.force.numpy() == 0.0)
    overlap = 1e-3 * R
    set_kinematics(sim.state, u=[[0, 0, 0], [-0.2 * R - overlap, 0, 0]])
    sim.evaluate_forces()
    assert sim.state.force.numpy()[1, 0] == pytest.approx(k_n * overlap, rel=1e-4)
    assert sim.state.force.numpy()[0, 0] == pytest.approx(-k_n * overlap, rel=1e-4)
