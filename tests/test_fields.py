"""Fields of a state (dem_warp.output.fields, kernels.stress): the Love-Weber stress of each
sphere, its invariants, the coordination, the link lines; in snapshots and the final state."""
import json

import numpy as np
import pytest

import dem_warp as dw
from dem_warp.loading.run import make_run
from dem_warp.output.fields import compute_fields, line_table
from dem_warp.specimen.packings import random_packing
from helpers import pair_model, set_kinematics


def love_points(kind, shape="box", n=600, device="cpu", **protocol):
    """(measured axial stress, Love-Weber average of sigma_zz, lateral pair, coordination) at
    each curve point of a small run."""
    c, r = random_packing(n, 0.01, polydispersity=0.3, seed=2)
    if shape == "cylinder":
        keep = np.hypot(c[:, 0] - 0.005, c[:, 1] - 0.005) < 0.005
        c, r = c[keep], r[keep]
    model = dw.Model.from_spheres(c, r, [dw.MORTAR], device=device)
    run = make_run(model, dw.Protocol(kind=kind, strain_rate=5.0, **protocol), record_every=400, damping=0.4,
                   shape=shape)
    loading, rows = run.loading, []

    def volume():
        if kind == "uniaxial_tension":        # between the glued layers' mean centres (their height)
            x = model.centers + run.sim.state.u.numpy()
            area = np.prod((x[:, :2] + model.radii[:, None]).max(0) - (x[:, :2] - model.radii[:, None]).min(0))
            return area * loading.height()
        if shape == "cylinder":
            return np.pi * loading.values["radius"][0] ** 2 * loading.span(2)[0]
        return np.prod([loading.span(a)[0] for a in range(3)])

    def record(runner, point):
        fields = compute_fields(run.sim, loading)
        s = fields.mean_stress_tensor(volume())
        rows.append((point["axial_stress"], s[2, 2], point["lateral_stress"], 0.5 * (s[0, 0] + s[1, 1]),
                     fields.coordination.mean(), point["phase"]))
    run.runner.on_record = record
    run.runner.run()
    return np.array(rows), model, run


def test_the_stress_of_two_linked_spheres_is_the_dyad_of_arm_and_force():
    """sigma_a = -1/V sym(arm (x) f): a link stretched by du along x pulls a towards b with
    f_n = K_n du, at the arm R_a + (D - R_a - R_b) / 2; tension is negative (compression positive)."""
    model = pair_model(gap=0.0)
    sim = dw.Simulator(model, damping=0.0, contacts=False)
    du = 1e-7
    set_kinematics(sim.state, u=[[0.0, 0.0, 0.0], [du, 0.0, 0.0]])
    sim.evaluate_forces()
    f_n = float(sim.state.link_f_n.numpy()[0])
    k_n = float(model.links.k_n.numpy()[0])
    assert f_n == pytest.approx(k_n * du, rel=1e-4)
    fields = compute_fields(sim)
    R = model.radii[0]
    d = 2 * R + du
    arm = R + 0.5 * (d - 2 * R)
    V = 4.0 / 3.0 * np.pi * R ** 3
    s = fields.stress
    assert s[0, 0, 0] == pytest.approx(-arm * f_n / V, rel=1e-4) and s[1, 0, 0] == pytest.approx(-arm * f_n / V,
                                                                                                 rel=1e-4)
    assert np.abs(s[:, 1:, 1:]).max() < 1e-9 * abs(s[0, 0, 0])
    inv = fields.invariants()
    assert inv["mean_stress"][0] == pytest.approx(s[0, 0, 0] / 3, rel=1e-9)
    assert inv["von_mises"][0] == pytest.approx(abs(s[0, 0, 0]), rel=1e-9)       # uniaxial: q = |sigma|
    assert np.allclose(inv["principal_stress"][0], [0.0, 0.0, s[0, 0, 0]], atol=1e-9 * abs(s[0, 0, 0]))
    assert fields.coordination.tolist() == [1, 1]
    table = line_table(model, sim.state, fields)
    assert table["normal_force"][0] == pytest.approx(-f_n) and table["state"][0] == 0    # compression positive


@pytest.mark.parametrize("kind, shape, protocol, tolerance", [
    ("uniaxial_compression", "box", {"max_strain": 0.003}, 0.01),
    ("uniaxial_tension", "box", {"max_strain": 0.0008}, 0.01),
    ("triaxial_compression", "cylinder", {"max_strain": 0.002, "confinement": 10e6, "stress_rate": 1e12}, 0.01),
])
def test_love_weber_average_of_the_sphere_stresses_is_the_platens_stress(kind, shape, protocol, tolerance):
    """sum_i V_i sigma_i / V = the stress the platens measure (Love's identity) at every curve point
    of the loading up to its peak, with walls, glued platens and a membrane: the per-sphere
    stress holds every force the step applies, at its point."""
    rows, _, run = love_points(kind, shape, **protocol)
    measured, love = rows[:, 0], rows[:, 1]
    peak = int(np.argmax(np.abs(measured)))
    # the loading phase (not a confinement ramp of 1e12 Pa/s), from a fifth of the peak to it
    loaded = (np.abs(measured) > 0.2 * np.abs(measured).max()) & (rows[:, 5] == rows[:, 5].max())
    loaded[peak + 1:] = False
    assert loaded.sum() >= 3
    assert np.all(np.abs(love[loaded] / measured[loaded] - 1.0) < tolerance), (love[loaded] / measured[loaded])
    if kind == "triaxial_compression":
        # the membrane pushes the spheres of its layer at their outer points, inside its radius:
        # the specimen feels p times the mean radius of those points over the membrane's
        walls = run.loading
        x = run.sim.model.centers - run.sim.model.origin + run.sim.state.u.numpy()
        ids = walls.membrane_ids
        r = run.sim.model.radii[ids]
        rho = np.hypot(x[ids, 0], x[ids, 1]) + r
        felt = rows[-1, 2] * np.sum(r ** 2 * rho) / np.sum(r ** 2) / walls.values["radius"][0]
        assert rows[-1, 3] == pytest.approx(felt, rel=0.01)
    elif kind == "uniaxial_compression":
        # frictionless walls: no lateral stress (glued platens clamp the ends: 3.7 % of the axial in
        # the tension run, measured, and physical)
        assert np.all(np.abs(rows[loaded, 3]) < 0.01 * np.abs(measured[loaded]))


def test_coordination_counts_each_link_at_both_ends():
    c, r = random_packing(300, 0.01, polydispersity=0.3, seed=3)
    model = dw.Model.from_spheres(c, r, [dw.MORTAR], device="cpu")
    sim = dw.Simulator(model)
    fields = compute_fields(sim)
    assert fields.coordination.sum() == 2 * model.links.count
    assert np.abs(fields.stress).max() == 0.0        # nothing stretched: no stress


def test_snapshots_and_the_final_state_hold_the_fields_with_units(tmp_path):
    import meshio
    import pyvista as pv
    from dem_warp.apps.job import run_scene
    from dem_warp.output.results import vtu_texts
    scene = dw.scene_from_dict({"specimen": {"size": 0.006, "r_min": 0.25e-3, "r_max": 0.75e-3},
                                "protocol": {"kind": "uniaxial_compression", "strain_rate": 20.0, "max_strain": 0.002},
                                "output": {"record_every": 200, "snapshot_every": 3, "checkpoint_every": 0,
                                           "plots": False}})
    run_scene(scene, tmp_path / "out", progress=False)
    out = tmp_path / "out"
    snaps = sorted(out.glob("snapshot_*.vtu"))
    lines = sorted(out.glob("links_*.vtu"))
    assert snaps and len(lines) == len(snaps) and "links_" in (out / "links.pvd").read_text()
    for name in (snaps[-1], lines[-1]):
        mesh, grid = meshio.read(name), pv.read(name)
        units = json.loads(vtu_texts(mesh.field_data)["units"])
        assert vtu_texts(grid.field_data)["units"] == vtu_texts(mesh.field_data)["units"]
        if name in snaps:
            assert units["stress"] == "Pa" and units["displacement"] == "m"
            assert mesh.point_data["stress"].shape == (len(mesh.points), 9)
            assert set(json.loads(vtu_texts(mesh.field_data)["phase_legend"]).values()) <= {"mortar", "aggregate"}
        else:
            assert units["normal_force"] == "N" and grid.n_cells == len(mesh.cells[0].data) > 0
            assert json.loads(vtu_texts(mesh.field_data)["link_type_legend"])["-1"] == "contact"
    result = dw.open_result(out)
    sp, links = result.spheres, result.links
    assert sp.attrs["units"]["stress_zz"] == "Pa" and links.attrs["units"]["normal_force"] == "N"
    # the last snapshot is the final state's step or before it; the final state's mean axial stress
    # is compressive, as the platens say
    axial = result.curve["axial_stress"].iloc[-1]
    volume = sp["radius"].pow(3).mul(4 / 3 * np.pi)
    assert (sp["stress_zz"] * volume).sum() > 0 and axial > 0
    assert (links["normal_force"] > 0).sum() > (links["normal_force"] < 0).sum()


def test_a_results_final_state_exports_to_lammps_yade_and_liggghts(tmp_path):
    """`dem-warp convert result.h5 ...`: the deformed spheres with damage and stress, in each format."""
    from dem_warp.apps.cli import main
    from dem_warp.specimen.convert import read_liggghts, read_yade
    scene = dw.scene_from_dict({"specimen": {"size": 0.006, "r_min": 0.25e-3, "r_max": 0.75e-3},
                                "protocol": {"kind": "uniaxial_compression", "strain_rate": 20.0, "max_strain": 0.002},
                                "output": {"record_every": 200, "checkpoint_every": 0, "plots": False}})
    dw.run_scene(scene, tmp_path / "run", progress=False)
    sp = dw.open_result(tmp_path / "run").data["spheres"]
    for name in ("final.dump", "final.txt", "final.data", "final.h5"):
        assert main(["convert", str(tmp_path / "run" / "result.h5"), str(tmp_path / name)]) == 0
    lines = (tmp_path / "final.dump").read_text().splitlines()
    assert lines[0] == "ITEM: TIMESTEP" and int(lines[3]) == len(sp["radius"])
    columns = lines[8].split()[2:]
    data = np.loadtxt(lines[9:])
    assert columns[:6] == ["id", "type", "x", "y", "z", "radius"] and data.shape == (len(sp["radius"]), len(columns))
    col = {k: data[:, i] for i, k in enumerate(columns)}
    assert np.array_equal(col["id"].astype(int) - 1, sp["sphere_id"])
    assert np.allclose(col["x"], sp["center"][:, 0], rtol=0, atol=0)
    assert np.allclose(col["szz"], sp["stress"][:, 2, 2], rtol=1e-9)
    assert np.allclose(col["damage"], sp["damage"]) and np.array_equal(col["coordination"], sp["coordination"])
    yade = read_yade(tmp_path / "final.txt")          # x y z r first, then the attributes
    assert np.array_equal(yade.center, sp["center"]) and np.array_equal(yade.radius, sp["radius"])
    text = (tmp_path / "final.txt").read_text().splitlines()
    assert text[0] == "#format x_y_z_r_attrs" and text[2] == "# x y z r damage mean_stress von_mises"
    assert np.allclose(np.loadtxt(text[3:])[:, 5], sp["mean_stress"], rtol=1e-12)
    lig = read_liggghts(tmp_path / "final.data")
    assert np.array_equal(lig.center, sp["center"]) and np.array_equal(lig.phase, sp["phase"])
    assert np.array_equal(dw.Specimen.load(tmp_path / "final.h5").center, sp["center"])
    # a specimen has no stress to dump
    with pytest.raises(SystemExit, match="LAMMPS dump is written from a run's result.h5"):
        main(["convert", str(tmp_path / "run" / "specimen.h5"), str(tmp_path / "s.dump"), "--to", "lammps-dump"])
