"""Precision as a scene switch (solver.precision, MODEL.md §1): float64 state against float32."""
import numpy as np
import pytest
import warp as wp

import dem_warp as dw
from dem_warp.loading.platens import GluedPlatens
from dem_warp.scene.materials import WRITTEN_LAW, LinkLaw
from dem_warp.loading.measure import Measurement
from dem_warp.core.memory import device_bytes_per_sphere
from dem_warp.specimen.packings import random_packing
from dem_warp.loading.runner import Protocol, Runner
from dem_warp.scene.schema import SceneError, scene_from_dict
from dem_warp.specimen.concrete import concrete_model
from helpers import run_protocol


def strains_under(model, u):
    sim = dw.Simulator(model, contacts=False)
    sim.state.u.assign(u.astype(np.float64 if model.precision == "float64" else np.float32))
    return sim.link_strains().astype(np.float64)


def test_float64_keeps_a_small_strain_on_top_of_a_large_displacement():
    """u = 1 mm rigid translation + 1e-6 strain: float32 displacements carry up to 6e-11 m of
    round-off each, against link extensions of about 1e-9 m (measured: 1.3 % RMS error of the
    link strains in float32, 1.2e-10 in float64)."""
    centers, radii = random_packing(600, 0.025, polydispersity=0.5, seed=4)
    strain = 1e-6 * np.array([[1.0, 0.3, -0.2], [0.3, -0.5, 0.4], [-0.2, 0.4, 0.8]])
    found = {}
    for precision in ("float32", "float64"):
        model = dw.Model.from_spheres(centers, radii, precision=precision)
        u = np.array([1e-3, -0.7e-3, 0.4e-3]) + (model.centers - model.centers.mean(axis=0)) @ strain.T
        a, b = model.link_pairs()
        d0 = model.centers[b] - model.centers[a]
        du = (u[b] - u[a])
        ref = (np.linalg.norm(d0 + du, axis=1) - np.linalg.norm(d0, axis=1)) / np.linalg.norm(d0, axis=1)
        found[precision] = np.linalg.norm(strains_under(model, u) - ref) / np.linalg.norm(ref)
    assert found["float64"] < 1e-6
    assert found["float32"] > 1e-2     # why the switch exists


def test_float64_state_arrays_and_model_summary():
    centers, radii = random_packing(200, 0.01, polydispersity=0.5, seed=1)
    model = dw.Model.from_spheres(centers, radii, precision="float64")
    sim = dw.Simulator(model, damping=0.2)
    for name in ("u", "v", "w", "force", "link_shear", "contact_shear"):
        assert getattr(sim.state, name).dtype == wp.vec3d, name
    for name in ("link_f_n", "link_u_max", "dt"):
        assert getattr(sim.state, name).dtype == wp.float64, name
    assert model.x0.dtype == wp.vec3d and model.links.k_n.dtype == wp.float64
    assert model.summary()["precision"] == "float64"
    assert device_bytes_per_sphere(12.0, 16, "float64") > 1.6 * device_bytes_per_sphere(12.0, 16, "float32")


@pytest.mark.parametrize("law", ["written", "default"])
@pytest.mark.parametrize("kind", ["uniaxial_tension", "uniaxial_compression"])
def test_float32_and_float64_runs_give_the_same_curve(cube, kind, law):
    """Same scene, same dt: the curves agree to float32 round-off (relative 1e-4 of the peak, on
    the loading phase, compared at the same axial strains: a seating phase may end one point
    earlier in one precision), and they are not identical (the float64 kernels did run). With
    the default reading a softening link drops its cohesion at once, a jump of the shear limit
    that round-off can reach a step earlier or later, from the first softening on (before the
    peak): there the curves agree to 1e-3 of the peak up to it and to 5e-3 after it (measured
    in tension on this cube: 5.9e-4 and 2.4e-3)."""
    p = Protocol(kind=kind, strain_rate=20.0, max_strain=1e-3 if kind == "uniaxial_tension" else 3e-3, peak_drop=0.0)
    curves = {}
    for precision in ("float32", "float64"):
        curves[precision], _, _ = run_protocol(concrete_model(cube, precision=precision), p, record_every=100,
                                               time_step=1.5e-8, law=WRITTEN_LAW if law == "written" else LinkLaw())
    load = {k: c["phase"] == c["phase"].max() for k, c in curves.items()}
    e32, s32 = (curves["float32"][k][load["float32"]] for k in ("axial_strain", "axial_stress"))
    e64, s64 = (curves["float64"][k][load["float64"]] for k in ("axial_strain", "axial_stress"))
    e32, e64 = np.abs(e32), np.abs(e64)     # increasing in both tests
    inside = (e64 >= e32.min()) & (e64 <= e32.max())
    assert inside.sum() > 10
    scale = np.abs(s64).max()
    gap = np.abs(np.interp(e64[inside], e32, s32) - s64[inside])
    before_peak = np.arange(len(gap)) <= np.argmax(np.abs(s64[inside]))
    assert gap[before_peak].max() < (1e-4 if law == "written" else 1e-3) * scale
    assert gap.max() < (1e-4 if law == "written" else 5e-3) * scale
    assert not np.array_equal(s32[:10], s64[:10])


def test_tiny_strain_increments_are_not_reported_in_float64(cube, recwarn):
    """The float32 resolution warning (pinned in test_protocols) does not apply to float64."""
    p = Protocol(strain_rate=1e-3, max_strain=0.01, max_steps=400, seating_stress=0.0)
    run_protocol(concrete_model(cube, precision="float64"), p, record_every=100)
    assert not [w for w in recwarn if "significant digit" in str(w.message)]


def test_a_bad_precision_is_refused():
    with pytest.raises(SceneError, match=r"precision = 'float16' must be 'float32' or 'float64'"):
        scene_from_dict({"solver": {"precision": "float16"}})
    centers, radii = random_packing(50, 0.01, seed=1)
    with pytest.raises(ValueError, match="precision 'half' must be one of"):
        dw.Model.from_spheres(centers, radii, precision="half")


def tension_after_a_rigid_motion(spec, precision, offset, strain=2e-6, steps=3000):
    """Glued-platen tension to ``strain`` in about ``steps`` steps, the whole specimen first moved
    rigidly by ``offset`` (m): the situation where float32 displacements lose the increments.
    Undamped: local damping switches with the sign of each velocity, which turns round-off into
    differences of the path (float64 with the offset: 1.8e-6 of the secant modulus at damping
    0.4, 2.5e-8 undamped), and this test is about what the precision keeps."""
    model = concrete_model(spec, precision=precision)
    sim = dw.Simulator(model, damping=0.0)
    frame = GluedPlatens(model)
    sim.add_loading(frame)
    sim.state.u.assign(np.tile(np.asarray(offset, dtype=np.float64), (model.n_spheres, 1)))
    # every run ends on its step limit, 1.1 steps (float32 may never reach the strain): at the
    # same step whatever the precision (a strain limit stops on the step it is crossed)
    p = Protocol(kind="uniaxial_tension", strain_rate=strain / (steps * sim.dt), max_strain=1.2 * strain,
                 peak_drop=0.0, max_steps=int(1.1 * steps))
    runner = Runner(sim, p, frame, Measurement(sim, frame), record_every=300)
    summary = runner.run()
    with np.errstate(divide="ignore"):     # a float32 run may not move at all
        secant = np.float64(runner.curve["axial_stress"][-1]) / runner.curve["axial_strain"][-1]
    return float(secant), summary["warnings"]


def test_a_rigid_offset_hides_small_increments_from_float32_and_the_guard_says_so(cube):
    offset = [1e-3, -0.5e-3, 2e-3]
    reference, warned = tension_after_a_rigid_motion(cube, "float64", [0.0, 0.0, 0.0])
    assert warned == [] and reference > 1e9      # the secant modulus at the end, Pa
    shifted64, warned64 = tension_after_a_rigid_motion(cube, "float64", offset)
    assert shifted64 == pytest.approx(reference, rel=1e-6) and warned64 == []
    plain32, warned = tension_after_a_rigid_motion(cube, "float32", [0.0, 0.0, 0.0])
    assert plain32 == pytest.approx(reference, rel=1e-3) and warned == []
    with pytest.warns(dw.QuasiStaticWarning, match="on top of displacements of"):
        shifted32, warned32 = tension_after_a_rigid_motion(cube, "float32", offset)
    assert abs(shifted32 / reference - 1.0) > 0.05          # float32 loses the increments
    assert any("on top of displacements of" in w and "solver.precision = 'float64'" in w for w in warned32)
