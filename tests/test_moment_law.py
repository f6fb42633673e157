"""The moment law (MODEL.md §4, "Moment law"; kernels.moment_law) on two linked spheres:
elastic slopes of rolling and twisting, the limits, an internal couple, the oscillation it
makes, and nothing at all when it is off."""
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.scene.materials import MomentLaw
from helpers import R, pair_model, set_kinematics

LAW = MomentLaw(rolling_stiffness=0.8, twisting_stiffness=0.3, rolling_limit=0.5, twisting_limit=0.2)


def pair(law=LAW, **kw):
    model = pair_model(**kw)
    sim = dw.Simulator(model, damping=0.0, contacts=False, moment_law=law)
    return model, sim


def section(model):
    """(K_s, S_int, R_section) of the pair's link."""
    k_s, s_int = float(model.links.k_s.numpy()[0]), float(model.links.s_int.numpy()[0])
    return k_s, s_int, np.sqrt(s_int / np.pi)


@pytest.mark.parametrize("axis, beta", [(2, LAW.rolling_stiffness), (0, LAW.twisting_stiffness)])
def test_a_relative_rotation_gives_the_elastic_moment_as_a_couple(axis, beta):
    """Spheres turning the opposite ways by theta / 2 about z (rolling: no slip at the contact
    point, so no shear) or about the link's axis x (twisting): M = beta K_s R^2 theta on a, -M on b,
    no force."""
    model, sim = pair()
    k_s, _, r = section(model)
    theta = 1e-6
    w = np.zeros((2, 3))
    w[0, axis], w[1, axis] = -0.5 * theta / sim.dt, 0.5 * theta / sim.dt
    set_kinematics(sim.state, w=w)
    sim.evaluate_forces()
    torque, force = sim.state.torque.numpy().astype(float), sim.state.force.numpy().astype(float)
    expected = beta * k_s * r ** 2 * theta
    assert torque[0, axis] == pytest.approx(expected, rel=1e-4) and torque[1, axis] == pytest.approx(-expected, rel=1e-4)
    assert np.abs(np.delete(torque, axis, axis=1)).max() < 1e-6 * expected
    assert np.abs(force).max() < 1e-9 * k_s * R


@pytest.mark.parametrize("axis, eta", [(2, LAW.rolling_limit), (0, LAW.twisting_limit)])
def test_the_moment_stops_at_eta_r_times_the_force_that_holds_the_link(axis, eta):
    """|M| <= eta R (S_int T + compression): at no normal force the bond alone holds it; pressed
    together by du, its compression K_n du adds."""
    for gap, du in ((0.0, 0.0), (0.0, -2e-8)):
        model, sim = pair()
        k_s, s_int, r = section(model)
        k_n = float(model.links.k_n.numpy()[0])
        theta = 1e-4          # a thousand such steps go far past the limit
        w = np.zeros((2, 3))
        w[0, axis], w[1, axis] = -0.5 * theta / sim.dt, 0.5 * theta / sim.dt
        set_kinematics(sim.state, u=[[0, 0, 0], [du, 0, 0]], w=w)
        for _ in range(1000):
            sim.evaluate_forces()
        hold = s_int * dw.MORTAR.tensile_strength + k_n * abs(du)
        assert float(sim.state.torque.numpy()[0, axis]) == pytest.approx(eta * r * hold, rel=1e-3)


def test_two_free_spheres_counter_rotating_oscillate_at_the_moment_springs_frequency():
    """I theta'' = -2 k_r theta for the relative angle of two equal free spheres: period
    2 pi sqrt(I / (2 k_r)); their total angular momentum stays zero (the moment is a couple)."""
    law = MomentLaw(rolling_stiffness=1.0, twisting_stiffness=1.0, rolling_limit=1e6, twisting_limit=1e6)
    model = pair_model()
    k_s, _, r = section(model)
    inertia = float(model.inertia.numpy()[0])
    period = 2 * np.pi * np.sqrt(inertia / (2 * k_s * r ** 2))
    sim = dw.Simulator(model, damping=0.0, contacts=False, moment_law=law, time_step=period / 400)
    model.flags.zero_()
    sim.invalidate()
    w0 = 1e-3 / period
    set_kinematics(sim.state, w=[[0, 0, -w0], [0, 0, w0]])
    omega = []
    for _ in range(1200):            # three periods
        sim.run(1)
        omega.append(sim.state.w.numpy().astype(float))
    omega = np.array(omega)
    assert np.abs(omega[:, 0, 2] + omega[:, 1, 2]).max() < 1e-5 * w0        # L_z = I (w_a + w_b) = 0
    b = omega[:, 1, 2]
    k = np.flatnonzero(np.diff(np.sign(b)) != 0)
    t = (k + b[k] / (b[k] - b[k + 1])) * sim.dt            # the zero crossings, interpolated
    assert len(t) >= 5
    assert 2 * np.mean(np.diff(t)) == pytest.approx(period, rel=1e-3)


def test_off_the_law_leaves_rolling_unresisted_and_the_state_without_moments():
    model = pair_model()
    sim = dw.Simulator(model, damping=0.0, contacts=False)
    assert sim.state.link_moment.shape == (1,)
    theta = 1e-6
    set_kinematics(sim.state, w=[[0, 0, -0.5 * theta / sim.dt], [0, 0, 0.5 * theta / sim.dt]])
    sim.evaluate_forces()
    assert np.abs(sim.state.torque.numpy()).max() == 0.0


def test_the_moment_law_is_a_scene_section_and_refuses_energy_tracking():
    scene = dw.scene_from_dict({"physics": {"moment_law": True}, "moment_law": {"rolling_stiffness": 2.0}})
    from dem_warp.scene.schema import scene_hash, simulator_options
    assert simulator_options(scene)["moment_law"] == MomentLaw(rolling_stiffness=2.0)
    off = dw.scene_from_dict({"moment_law": {"rolling_stiffness": 2.0}})
    assert scene_hash(off) == scene_hash(dw.scene_from_dict({}))          # its constants change nothing while off
    with pytest.raises(ValueError, match="track_energy"):
        dw.Simulator(pair_model(), moment_law=True, track_energy=True)


def test_a_run_with_the_moment_law_resumes_bit_for_bit_and_batches_as_alone(tmp_path):
    """The link moments are state: a checkpoint keeps them, a batch steps them in its own arrays."""
    from dem_warp.apps.job import run_scene, run_scenes_batched
    from dem_warp.output.results import read_result
    raw = {"specimen": {"size": 0.006, "r_min": 0.25e-3, "r_max": 0.75e-3},
           "physics": {"moment_law": True}, "moment_law": {"rolling_stiffness": 2.0},
           "protocol": {"kind": "uniaxial_compression", "strain_rate": 20.0, "max_strain": 0.003},
           "output": {"record_every": 200, "checkpoint_every": 1, "plots": False}}
    scene = dw.scene_from_dict(raw)
    run_scene(scene, tmp_path / "alone", progress=False)
    assert run_scene(scene, tmp_path / "resumed", progress=False, stop_after_points=3)["stopped_early"]
    run_scene(scene, tmp_path / "resumed", progress=False, resume=True)
    free = dw.scene_from_dict({**raw, "physics": {"moment_law": False}})
    run_scenes_batched([(scene, tmp_path / "batched", ""), (free, tmp_path / "batched_free", "")], device="cpu")
    run_scene(free, tmp_path / "free", progress=False)
    a = read_result(tmp_path / "alone" / "result.h5")["curve"]
    for other in ("resumed", "batched"):
        b = read_result(tmp_path / other / "result.h5")["curve"]
        assert all(np.array_equal(a[k], b[k]) for k in ("step", "axial_stress", "lateral_strain")), other
    f = read_result(tmp_path / "free" / "result.h5")["curve"]
    assert not np.array_equal(a["axial_stress"], f["axial_stress"])       # the law did something
