"""Walls, servo, protocols and measurement (MODEL.md §6) on small specimens."""
import numpy as np
import pytest
import warp as wp

import dem_warp as dw
from dem_warp.specimen.build import build_specimen
from dem_warp.loading.walls import Walls, mirror_stiffness
from dem_warp.loading.measure import Gauge
from dem_warp.scene.protocol import Protocol
from dem_warp.loading.runner import RunnerState, loading_stop
from dem_warp.specimen.concrete import concrete_model
from helpers import run_protocol




def simple_cubic(n=6, radius=0.5e-3):
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return idx * 2.0 * radius, np.full(len(idx), radius)


def test_uniaxial_modulus_of_simple_cubic_lattice_by_hand():
    """Six links per sphere along the axes: a column of n spheres has n - 1 links and two wall
    contacts of K_w = 2 K_n in series, compliance n / K_n over height 2 R n, area (2 R n)^2, so
    E = K_n / (2 R) exactly, and nu = 0."""
    radius = 0.5e-3
    centers, radii = simple_cubic(6, radius)
    model = dw.Model.from_spheres(centers, radii, [dw.MORTAR], interaction_radius=1.01)
    assert model.links_per_sphere == pytest.approx(2 * 3 * 5 * 36 / 216)
    mat, mm = dw.MORTAR, model.micro_macro
    k_n = mat.young * np.pi * radius ** 2 / (2 * radius) * (1 + mm.alpha) / (
        mm.beta * (1 + mat.poisson) + mm.gamma * (1 - mm.alpha * mat.poisson))
    assert mirror_stiffness(model) == pytest.approx(np.full(model.n_spheres, 2 * k_n), rel=1e-12)
    expected = k_n / (2 * radius)
    curve, _, _ = run_protocol(model, Protocol(strain_rate=2.0, max_strain=3e-4, peak_drop=0.0,
                                               seating_stress=0.2e6), record_every=100)
    load = (curve["phase"] == 1) & (curve["axial_strain"] > 1e-4)
    slope = np.polyfit(curve["axial_strain"][load], curve["axial_stress"][load], 1)[0]
    assert slope == pytest.approx(expected, rel=0.01)
    assert np.max(np.abs(curve["lateral_strain"][load])) < 1e-3 * np.max(curve["axial_strain"])
    # the mirror wall contacts make the faces as stiff as the bulk: the gauge inside agrees
    gauge = np.polyfit(curve["gauge_axial_strain"][load], curve["axial_stress"][load], 1)[0]
    assert gauge == pytest.approx(expected, rel=0.01)


def test_servo_holds_the_confinement_within_one_percent(cube):
    """Triaxial compression at 20 MPa: once reached, every lateral wall stays within 1 % of
    the target while the axial strain runs (the stated servo tolerance)."""
    p = Protocol(kind="triaxial_compression", confinement=20e6, stress_rate=1e12, strain_rate=20.0, max_strain=0.004)
    curve, summary, _ = run_protocol(concrete_model(cube), p)
    assert summary["stops"][0].startswith("confinement")
    loading = curve["phase"] == 1
    assert loading.sum() > 20
    lateral = np.concatenate([curve["lateral_stress_x"][loading], curve["lateral_stress_y"][loading]])
    assert np.max(np.abs(lateral - 20e6)) <= 0.01 * 20e6
    deviator = curve["axial_stress"][loading] - curve["lateral_stress"][loading]
    assert deviator.max() > 20e6      # the axial platens really loaded the specimen


def test_hydrostatic_strains_equal_on_three_axes(cube):
    """Hydrostatic 50 MPa on the (near-isotropic) Jerier cube: the strains between opposite
    walls agree within 3 % on the three axes, and the stresses within the tolerance."""
    curve, summary, _ = run_protocol(concrete_model(cube), Protocol(kind="hydrostatic", pressure=50e6,
                                                                    stress_rate=1e12))
    e = np.array([curve["wall_strain_x"][-1], curve["wall_strain_y"][-1], curve["axial_strain"][-1]])
    assert e.min() > 0
    assert (e.max() - e.min()) / e.mean() < 0.03
    s = np.array([curve["lateral_stress_x"][-1], curve["lateral_stress_y"][-1], curve["axial_stress"][-1]])
    assert np.all(np.abs(s - 50e6) <= 0.02 * 50e6)


def affine(model, strain):
    """Displacement field u = strain . (x - centre) (strain a 3x3 matrix)."""
    x = model.centers - model.origin
    return (x - 0.5 * ((x - model.radii[:, None]).min(0) + (x + model.radii[:, None]).max(0))) @ np.asarray(strain).T


def test_lateral_and_axial_gauges_return_an_imposed_affine_strain(cube):
    model = concrete_model(cube)
    gauge = Gauge(model, "box")
    u = affine(model, np.diag([2e-4, -3e-5, 7e-4])) + np.array([1e-5, -2e-6, 3e-6])   # plus a rigid shift
    ext = gauge.extensions(wp.array(u.astype(np.float32), dtype=wp.vec3, device="cpu"))
    assert ext[0] == pytest.approx(2e-4, rel=1e-4)
    assert ext[1] == pytest.approx(-3e-5, rel=1e-3)
    assert ext[2] == pytest.approx(7e-4, rel=1e-4)        # the axial gauge


def test_radial_gauge_of_a_cylinder_returns_the_imposed_strain():
    rng = np.random.default_rng(1)
    from dem_warp.specimen.packings import random_packing
    centers, radii = random_packing(3000, 0.01, polydispersity=0.3, seed=2)
    mid = centers.mean(0)
    keep = np.hypot(centers[:, 0] - mid[0], centers[:, 1] - mid[1]) + radii <= 0.005
    model = dw.Model.from_spheres(centers[keep], radii[keep], [dw.MORTAR])
    gauge = Gauge(model, "cylinder")
    eps_r = -1.5e-4 + 1e-5 * rng.random()
    u = affine(model, np.diag([eps_r, eps_r, 3e-4]))
    ext = gauge.extensions(wp.array(u.astype(np.float32), dtype=wp.vec3, device="cpu"))
    assert ext[3] == pytest.approx(eps_r, rel=1e-4)
    assert ext[2] == pytest.approx(3e-4, rel=1e-4)


def test_triaxial_extension_and_proportional_paths_run(cube):
    p = Protocol(kind="triaxial_extension", confinement=20e6, stress_rate=1e12, strain_rate=20.0, max_strain=0.002)
    curve, summary, _ = run_protocol(concrete_model(cube), p)
    loading = curve["phase"] == 1
    assert np.all(np.diff(curve["axial_strain"][loading]) < 0)          # the platens move apart
    assert curve["axial_stress"][loading][-1] < 0.9 * 20e6              # axial stress falls below the confinement
    p = Protocol(kind="proportional", ratio=0.3, strain_rate=20.0, max_strain=0.002, seating_stress=0.0)
    curve, summary, _ = run_protocol(concrete_model(cube), p)
    late = curve["axial_stress"] > 10e6
    assert late.sum() > 5
    assert np.allclose(curve["lateral_stress"][late], 0.3 * curve["axial_stress"][late], rtol=0.05)


def test_tension_between_glued_platens_peaks_and_softens(cube):
    p = Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=3e-3, peak_drop=0.5)
    curve, summary, _ = run_protocol(concrete_model(cube), p, record_every=100)
    assert summary["peak_axial_stress"] < -1e6                        # tension is negative
    assert summary["stops"][-1].startswith("tension: load fell")
    assert curve["broken_link_fraction"][-1] > curve["broken_link_fraction"][0]
    assert np.all(np.diff(curve["axial_strain"]) <= 0)


@pytest.mark.parametrize("link_kernel", ["per_sphere", "gather", "per_link_gather"])
def test_energy_balance_closes_in_compression(cube, link_kernel):
    """W_ext = E_el + E_kin + damping + friction + softening within 1 % of W_ext, past the peak;
    also with the link shares gathered (friction work summed per sphere, no memset of forces)."""
    p = Protocol(strain_rate=20.0, max_strain=0.008, peak_drop=0.8)
    curve, summary, _ = run_protocol(concrete_model(cube), p, track_energy=True, link_kernel=link_kernel)
    w = curve["energy_external_work"][-1]
    assert w > 0 and curve["energy_softening"][-1] > 0
    assert abs(curve["energy_residual"][-1]) < 0.01 * w


@pytest.fixture(scope="module")
def cylinder():
    return build_specimen("cylinder", 0.006, 0.012, r_min=0.25e-3, r_max=0.75e-3)[0]


def test_membrane_pressure_totals_p_times_the_lateral_area(cylinder):
    from dem_warp.kernels.walls import wall_kernels
    model = concrete_model(cylinder)
    sim = dw.Simulator(model, damping=0.4)
    frame = Walls(model, "cylinder")
    sim.add_loading(frame)
    frame.control("radial", "pressure", stress=10e6)
    sim.run(1)                                  # one update: current areas on the device
    force = wp.zeros(model.n_spheres, dtype=wp.vec3, device="cpu")
    ids, weight = frame.membrane
    wp.launch(wall_kernels(model.real).membrane_forces, len(frame.membrane_ids),
              inputs=[frame.W, frame.n - 1, ids, weight, model.x0, sim.state.u, sim.state.v, sim.state.dt, 0, force,
                      sim.state.driver_work], device="cpu")
    f = force.numpy()[frame.membrane_ids].astype(np.float64)
    x = (model.centers - model.origin)[frame.membrane_ids]
    inward = -(f[:, 0] * x[:, 0] + f[:, 1] * x[:, 1]) / np.hypot(x[:, 0], x[:, 1])
    height = frame.span(2)[0]
    assert np.all(inward > 0) and np.allclose(f[:, 2], 0.0)
    assert inward.sum() == pytest.approx(10e6 * 2 * np.pi * frame.radius0 * height, rel=1e-5)


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_the_walls_share_of_the_time_step_is_k_w_on_the_layer_next_to_each_wall(cube, cylinder, shape, precision):
    """MODEL.md §5: a sphere closer to a wall than R_max gets K_w on that wall's axis (the
    membrane adds none). The device's sum against the formula in float64 on the host, with the
    spheres and walls moved off their places: equal to the last bit."""
    from dem_warp.kernels.walls import RADIAL
    model = concrete_model(cube if shape == "box" else cylinder, precision=precision)
    sim = dw.Simulator(model)
    walls = Walls(model, shape)
    sim.add_loading(walls)
    rng = np.random.default_rng(3)
    u = (rng.normal(size=(model.n_spheres, 3)) * 0.3 * model.r_max).astype(sim.state.u.numpy().dtype)
    sim.state.u.assign(u)
    walls.values["disp"][:] = rng.normal(size=walls.n) * 0.2 * model.r_max
    k0 = (rng.random((model.n_spheres, 3)) * 1e7).astype(u.dtype)
    k_t = wp.array(k0, dtype=model.vec3, device="cpu")
    walls.add_stiffness(k_t)
    x = model.centers - model.origin + u
    expected, k_w, p = k0.copy(), mirror_stiffness(model), walls.positions()
    for w in range(walls.n):
        axis = walls.values["axis"][w]
        if axis == int(RADIAL):
            continue
        near = walls.values["side"][w] * (x[:, axis] - p[w]) - model.radii < model.r_max
        assert near.any()
        expected[near, axis] += k_w[near]
    assert np.array_equal(k_t.numpy(), expected)
    assert not np.array_equal(expected, k0)


def test_triaxial_compression_of_a_cylinder_between_platens_and_membrane(cylinder):
    model = concrete_model(cylinder)
    p = Protocol(kind="triaxial_compression", confinement=10e6, stress_rate=1e12, strain_rate=20.0, max_strain=0.004)
    runner = dw.make_run(model, p, shape="cylinder", record_every=200, damping=0.4).runner
    summary = runner.run()
    c = {k: np.asarray(v) for k, v in runner.curve.items()}
    assert summary["stops"][0].startswith("confinement")
    loading = c["phase"] == 1
    assert np.allclose(c["lateral_stress"][loading], 10e6, rtol=1e-9)      # the membrane applies exactly p
    assert (c["axial_stress"] - c["lateral_stress"])[loading].max() > 10e6
    assert c["lateral_strain"][-1] < c["lateral_strain"][np.argmax(loading)]  # the specimen bulges
    assert c["volumetric_strain"][-1] == pytest.approx(c["axial_strain"][-1] + 2 * c["lateral_strain"][-1])
    # the strain limit counts from the phase's start, and the stop says both strains
    start = c["axial_strain"][np.argmax(loading) - 1]
    assert summary["stops"][-1] == (f"compression: axial strain limit 0.004 of the phase reached (axial strain "
                                    f"{c['axial_strain'][-1]:.4g} in all, {start:.4g} at the phase's start)")


def test_loading_too_fast_is_reported_with_cause_and_remedy(cube):
    p = Protocol(strain_rate=2000.0, max_strain=0.004, peak_drop=0.0, seating_stress=0.0)
    with pytest.warns(dw.QuasiStaticWarning, match=r"loading too fast for quasi-static: kinetic / elastic energy"):
        curve, summary, _ = run_protocol(concrete_model(cube), p, record_every=10)
    assert "lower strain_rate" in summary["warnings"][0]
    assert np.max(curve["kinetic_ratio"][curve["phase"] == 0]) > 0.05


def test_a_quasi_static_test_raises_no_warning(cube, recwarn):
    p = Protocol(strain_rate=20.0, max_strain=0.002, peak_drop=0.0)
    _, summary, _ = run_protocol(concrete_model(cube), p)
    assert summary["warnings"] == [] and not [w for w in recwarn if w.category is dw.QuasiStaticWarning]


def test_strain_increments_below_float32_resolution_are_reported(cube):
    p = Protocol(strain_rate=1e-3, max_strain=0.01, max_steps=400, seating_stress=0.0)
    with pytest.warns(dw.QuasiStaticWarning, match=r"less than one significant digit .*\(solver.precision = 'float64'\)"):
        run_protocol(concrete_model(cube), p)


def test_switching_off_unused_physics_leaves_the_curve_unchanged(cube):
    """Tension to the peak: energy tracking only adds sums, and no contact forms before the
    peak, so the curve without them equals the full one bit for bit (same dt)."""
    p = Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=1e-3, peak_drop=0.0)
    dt = 1.5e-8
    full, _, _ = run_protocol(concrete_model(cube), p, record_every=100, time_step=dt, track_energy=True)
    lean, _, sim = run_protocol(concrete_model(cube), p, record_every=100, time_step=dt, contacts=False)
    assert np.array_equal(full["axial_stress"], lean["axial_stress"])
    assert np.array_equal(full["broken_link_fraction"], lean["broken_link_fraction"])
    assert sim.state.friction_work.shape[0] == 1        # no work arrays without energy tracking


def test_walls_and_glued_platens_are_loading_devices(cube):
    """One interface for every device: the protocols, the measurement and the checkpoints use
    nothing else, and both devices drive the axis with one sign (compression positive)."""
    from dem_warp.loading.device import LoadingDevice
    from dem_warp.loading.platens import GluedPlatens
    for make in (lambda m: Walls(m), lambda m: GluedPlatens(m)):
        model = concrete_model(cube)
        device = make(model)
        assert LoadingDevice in type(device).__mro__
        sim = dw.Simulator(model, damping=0.4)
        sim.add_loading(device)
        device.drive_axial(10.0)          # compression: the top moves down, the bottom up
        sim.run(200)
        assert device.measure({0: 0.0, 1: 0.0, 2: 0.0}, 1e-4)["axial_strain"] > 0
        state = device.state_dict()
        device.load_state_dict(state)
        assert all(np.array_equal(np.asarray(v), np.asarray(device.state_dict()[k])) for k, v in state.items())


class _PhaseRun:
    """What a loading phase's stop rule reads (loading.runner.loading_stop): the protocol, the
    runner's state with its peak tracking, the curve so far and whether the device can pull."""

    def __init__(self, protocol, phase_start_strain, can_pull=False):
        self.protocol = protocol
        self.rs = RunnerState(phase_start_strain=phase_start_strain)
        self.curve = {"step": [], "axial_strain": []}
        self.can_pull = can_pull

    @property
    def peak_load(self):
        return self.rs.peak_load

    def stop(self, phase, strain, axial, lateral=0.0):
        self.curve["step"].append(len(self.curve["step"]))
        self.curve["axial_strain"].append(strain)
        point = {"axial_strain": strain, "axial_stress": axial, "lateral_stress": lateral}
        return loading_stop(self.protocol, phase, point, self.rs, self.curve, self.can_pull)


def test_a_deviator_of_the_wrong_sign_after_the_confinement_is_not_a_peak():
    """The first two points of a fine-cube triaxial at 300 MPa once stopped it: q = -1.03 MPa
    just after the ramp was taken for a 1.03 MPa peak and q = +0.41 MPa for a 60 % drop from it.
    A real peak and its drop still stop the phase, in compression and in tension."""
    p = Protocol(kind="triaxial_compression", confinement=300e6, strain_rate=10.0, max_strain=0.04, peak_drop=0.4)
    loading = p.phases()[1]
    run = _PhaseRun(p, phase_start_strain=0.0277)
    assert run.stop(loading, 0.0277292, 298.40e6, 299.43e6) is None
    assert run.stop(loading, 0.0278165, 300.30e6, 299.89e6) is None
    assert run.peak_load == pytest.approx(0.41e6, rel=1e-6)
    assert run.stop(loading, 0.0300, 400e6, 300e6) is None                    # q rises to 100 MPa
    assert run.stop(loading, 0.0340, 330e6, 300e6).startswith("compression: load fell to 0.30")
    p = Protocol(kind="uniaxial_tension", strain_rate=5.0, max_strain=0.004, peak_drop=0.4)
    run = _PhaseRun(p, phase_start_strain=0.0, can_pull=True)                   # glued platens
    tension = p.phases()[0]
    assert run.stop(tension, -1e-4, -9e6) is None
    assert run.peak_load == pytest.approx(9e6)
    assert run.stop(tension, -2e-4, -3e6).startswith("tension: load fell to 0.33")


def test_a_peak_within_the_servos_tolerance_of_the_confinement_does_not_stop_a_triaxial():
    """A 1.3 cm fine concrete cube at 500 MPa once stopped at 0.05 % strain: its deviator rose to
    7.87 MPa and dipped to 0.76 of it, inside the 2 % (10 MPa) the lateral walls may sit off their
    target. That is no peak; one above the band and its drop still stop the phase."""
    p = Protocol(kind="triaxial_compression", confinement=500e6, strain_rate=10.0, max_strain=0.04, peak_drop=0.9)
    loading = p.phases()[1]
    run = _PhaseRun(p, phase_start_strain=0.08)
    assert run.stop(loading, 0.0804, 503.0e6, 495.13e6) is None           # q = 7.87 MPa
    assert run.stop(loading, 0.0805, 500.0e6, 494.02e6) is None           # 0.76 of it: servo noise
    assert run.stop(loading, 0.0900, 780e6, 500e6) is None                # q = 280 MPa
    assert run.stop(loading, 0.0930, 740e6, 500e6).startswith("compression: load fell to 0.86")
    # without confinement every peak counts, however small
    p = Protocol(kind="uniaxial_compression", strain_rate=1.0, max_strain=0.02, peak_drop=0.9)
    run = _PhaseRun(p, phase_start_strain=0.0)
    compression = p.phases()[-1]
    assert run.stop(compression, 1e-4, 5e6) is None
    assert run.stop(compression, 2e-4, 4e6).startswith("compression: load fell to 0.80")
