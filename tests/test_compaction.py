"""Compaction (MODEL.md §4): the slider, the nonlinear spring, the shear cap, and its cost."""
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.scene.materials import Compaction
from dem_warp.loading.runner import Protocol
from helpers import pair_model, set_kinematics
from helpers import run_protocol


def pair_force(sim, u_b):
    set_kinematics(sim.state, u=[[0, 0, 0], [u_b, 0, 0]], v=np.zeros((2, 3)))
    sim.evaluate_forces()
    f_n = float(sim.state.link_f_n.numpy()[0])
    force = sim.state.force.numpy()        # b lies along +x from a: f_n pulls a to +x, b to -x
    assert force[0, 0] == pytest.approx(f_n, rel=1e-6) and force[1, 0] == pytest.approx(-f_n, rel=1e-6)
    return f_n, float(sim.state.link_slip.numpy()[0])


@pytest.mark.parametrize("link_kernel", ["per_sphere", "per_link_gather"])
def test_slider_and_nonlinear_spring_follow_the_law(link_kernel):
    law = Compaction(eps_max=0.005, eps_jeu=0.02, a=3.0, b=50.0, c=0.1)
    model = pair_model()
    sim = dw.Simulator(model, compaction=law, contacts=False, time_step=1e-9, link_kernel=link_kernel)
    k_n = float(model.links.k_n.numpy()[0])
    d_eq = float(model.links.d_eq.numpy()[0])
    # elastic below eps_max
    f, slip = pair_force(sim, -0.003 * d_eq)
    assert f == pytest.approx(-k_n * 0.003 * d_eq, rel=1e-4) and slip == 0.0
    # the slider caps the series spring at K_n eps_max D_eq and keeps the slip
    f, slip = pair_force(sim, -0.015 * d_eq)
    assert f == pytest.approx(-k_n * 0.005 * d_eq, rel=1e-4)
    assert slip == pytest.approx(0.010 * d_eq, rel=1e-4)
    # past eps_jeu the parallel spring adds K_n D_eq [a (x - (1 - e^{-bx}) / b) + c x]
    x = 0.01
    f, slip = pair_force(sim, -(0.02 + x) * d_eq)
    f2 = k_n * d_eq * (3.0 * (x - (1 - np.exp(-50.0 * x)) / 50.0) + 0.1 * x)
    assert f == pytest.approx(-k_n * 0.005 * d_eq - f2, rel=1e-4)
    assert slip == pytest.approx(0.025 * d_eq, rel=1e-4)
    # unloading: the series spring measures from the shortened rest length, no slip back
    f, slip2 = pair_force(sim, -0.027 * d_eq)
    assert slip2 == pytest.approx(slip)
    f2 = k_n * d_eq * (3.0 * (0.007 - (1 - np.exp(-50.0 * 0.007)) / 50.0) + 0.1 * 0.007)
    assert f == pytest.approx(k_n * (-0.027 * d_eq + slip) - f2, rel=1e-3)


def test_shear_cap_c1_limits_the_shear_force():
    law = Compaction(shear_cap=1e6)
    model = pair_model()
    sim = dw.Simulator(model, compaction=law, contacts=False, time_step=1e-9)
    s_int = float(model.links.s_int.numpy()[0])
    set_kinematics(sim.state, u=np.zeros((2, 3)), v=[[0, 0, 0], [0, 100.0, 0]])
    for _ in range(50):
        sim.evaluate_forces()
    shear = np.linalg.norm(sim.state.link_shear.numpy()[0])
    assert shear == pytest.approx(s_int * 1e6, rel=1e-5)     # below Mohr-Coulomb's S_int C0 = S_int 5.5 MPa


@pytest.mark.parametrize("bad, message", [
    (dict(eps_jeu=-0.01), "eps_jeu"), (dict(a=-1.0), "a \\+ c"), (dict(eps_max=0.0), "eps_max"),
    (dict(b=0.0), "curvature"), (dict(shear_cap=-1.0), "C1")])
def test_bad_compaction_constants_are_refused(bad, message):
    with pytest.raises(ValueError, match=message):
        dw.Simulator(pair_model(), compaction=Compaction(**bad), contacts=False, time_step=1e-9)


def test_compaction_off_costs_nothing_and_unused_leaves_the_curve_unchanged(cube):
    """An elastic test far below eps_max: the curve with compaction on equals the one with it
    off bit for bit (same dt), and the kernel without compaction has no slip array to read."""
    p = Protocol(strain_rate=20.0, max_strain=5e-4, peak_drop=0.0)
    dt = 1.5e-8
    from dem_warp.specimen.concrete import concrete_model
    off, _, sim_off = run_protocol(concrete_model(cube), p, time_step=dt)
    on, _, sim_on = run_protocol(concrete_model(cube), p, time_step=dt, compaction=Compaction())
    assert np.array_equal(off["axial_stress"], on["axial_stress"])
    assert np.array_equal(off["lateral_strain"], on["lateral_strain"])
    assert sim_off.state.link_slip.shape[0] == 1 and sim_on.state.link_slip.shape[0] == sim_on.model.links.count


def test_hydrostatic_compaction_shows_three_stages(cube):
    """Elastic, then a stiffness loss (slider), then stiffening as the pores close."""
    from dem_warp.specimen.concrete import concrete_model
    p = Protocol(kind="hydrostatic", pressure=1e9, stress_rate=2e12)
    curve, summary, _ = run_protocol(concrete_model(cube), p, compaction=Compaction())
    mean = (curve["axial_stress"] + curve["lateral_stress_x"] + curve["lateral_stress_y"]) / 3
    ev = curve["volumetric_strain"]
    assert summary["stops"][0].startswith("hydrostatic")
    k = np.diff(mean) / np.diff(ev)                     # tangent bulk modulus
    pts = mean[1:]
    initial = np.median(k[pts < 50e6])
    softest = np.min(k[(pts > 50e6) & (pts < 600e6)])
    final = np.median(k[pts > 800e6])
    assert softest < 0.6 * initial
    assert final > 2.0 * softest and final > initial
