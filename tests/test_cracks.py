"""Crack output (MODEL.md §6): broken links with when and how they broke, as result.h5 columns
and VTK discs; their directions in tension and compression; the pictures of `dem-warp view`."""
import h5py
import numpy as np
import pytest

from dem_warp.apps.cli import main
from dem_warp.output.cracks import crack_table, mean_abs_component
from dem_warp.kernels.constants import BROKEN
from dem_warp.output.results import read_result
from dem_warp.scene.protocol import Protocol

from helpers import SMALL_SCENE

TENSION = (SMALL_SCENE.replace("uniaxial_compression", "uniaxial_tension")
           .replace("max_strain = 0.004", "max_strain = 0.004\npeak_drop = 0.3")
           .replace("checkpoint_every = 2", "checkpoint_every = 0\nsnapshot_every = 4\nplots = false"))
COMPRESSION = (SMALL_SCENE.replace("max_strain = 0.004", "max_strain = 0.02\npeak_drop = 0.3")
               .replace("checkpoint_every = 2", "checkpoint_every = 0\nplots = false"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tension and a compression run of the small cube (379 spheres), kept for the module."""
    out = {}
    for name, text in (("tension", TENSION), ("compression", COMPRESSION)):
        d = tmp_path_factory.mktemp(name)
        (d / "scene.toml").write_text(text)
        assert main(["run", str(d / "scene.toml"), "--out", str(d / "out"), "--quiet"]) == 0
        out[name] = d / "out"
    return out


def test_the_crack_table_holds_exactly_the_links_the_state_marks_broken(cube):
    from helpers import run_protocol
    import dem_warp as dw
    model = dw.Model.from_spheres(cube.center, cube.radius, device="cpu")
    protocol = Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=0.004, peak_drop=0.3)
    curve, _, sim = run_protocol(model, protocol)
    state = sim.state.link_state.numpy()
    table = crack_table(sim)
    assert sim.state.clock.numpy()[0] == sim.state.step        # the device clock counts every step
    assert set(table["link"]) == set(np.flatnonzero(state >= int(BROKEN)))
    assert len(table["link"]) == round(curve["broken_link_fraction"][-1] * model.links.count) > 5
    # in the order they broke, each within the run, at the time of its step
    assert np.all(np.diff(table["step"]) >= 0) and 0 < table["step"].min() and table["step"].max() <= sim.state.step
    assert np.allclose(table["time"], table["step"] * sim.dt, rtol=1e-12)      # one dt for the whole run
    assert np.isclose(sim.time_of_steps([sim.state.step])[0], sim.state.time, rtol=1e-12)
    assert np.all(table["mode"] == 0)            # the default law breaks in tension only
    a, b = model.link_pairs()
    assert np.array_equal(table["sphere_a"], model.order[a[table["link"]]])
    assert np.allclose(np.linalg.norm(table["normal"], axis=1), 1.0)
    r = np.sqrt(model.links.s_int.numpy()[table["link"]] / np.pi)
    assert np.allclose(table["radius"], r)


def test_the_time_of_a_step_follows_every_change_of_dt(cube):
    import dem_warp as dw
    model = dw.Model.from_spheres(cube.center, cube.radius, device="cpu")
    sim = dw.Simulator(model, time_step=1e-8)
    sim.run(10)
    sim.set_time_step(3e-8)
    sim.run(5)
    assert np.allclose(sim.time_of_steps([0, 4, 10, 11, 15]), [0.0, 4e-8, 1e-7, 1.3e-7, 2.5e-7], rtol=1e-12)
    assert np.isclose(sim.time_of_steps([15])[0], sim.state.time, rtol=1e-12)


def test_tension_cracks_are_normal_to_the_load_and_compression_ones_along_it(runs):
    t = read_result(runs["tension"] / "result.h5")["cracks"]
    c = read_result(runs["compression"] / "result.h5")["cracks"]
    assert len(t["step"]) > 5 and len(c["step"]) > 50
    assert mean_abs_component(t) > 0.8            # normals along z: one crack across the load
    assert mean_abs_component(c) < 0.45           # splitting: normals across z (random directions give 0.5)


def test_result_file_holds_cracks_and_the_final_spheres_and_versions_1_and_2_still_read(runs, tmp_path):
    from dem_warp.specimen.files import Specimen
    path = runs["compression"] / "result.h5"
    r = read_result(path)
    assert r["attrs"]["version"] == 3
    assert r["cracks_legend"][0] == "mortar"
    assert len(r["cracks"]["step"]) == round(r["curve"]["broken_link_fraction"][-1] * r["attrs"]["n_links"])
    sp, used = r["spheres"], Specimen.load(runs["compression"] / "specimen.h5")
    assert np.array_equal(np.sort(sp["sphere_id"]), sp["sphere_id"])
    assert np.allclose(sp["center"] - sp["displacement"], used.center[sp["sphere_id"]], atol=1e-12)
    with h5py.File(path, "r") as f:
        assert f["cracks/time"].attrs["units"] == "s" and f["spheres/center"].attrs["units"] == "m"
        assert f["spheres/stress"].attrs["units"] == "Pa" and f["links/normal_force"].attrs["units"] == "N"
    two = tmp_path / "v2.h5"         # version 2 named the centre spheres/position and had no links
    with h5py.File(path, "r") as src, h5py.File(two, "w") as dst:
        for key in ("curve", "summary", "scene", "cracks"):
            src.copy(key, dst)
        g = dst.create_group("spheres")
        for key in src["spheres"]:
            if key not in ("stress", "mean_stress", "von_mises", "coordination"):
                src.copy(f"spheres/{key}", g, name="position" if key == "center" else key)
        dst.attrs.update(src.attrs)
        dst.attrs["version"] = 2
    r2 = read_result(two)
    assert np.array_equal(r2["spheres"]["center"], sp["center"]) and "links" not in r2
    old = tmp_path / "v1.h5"
    with h5py.File(path, "r") as src, h5py.File(old, "w") as dst:
        for key in ("curve", "summary", "scene"):
            src.copy(key, dst)
        dst.attrs.update(src.attrs)
        dst.attrs["version"] = 1
    r1 = read_result(old)
    assert "cracks" not in r1 and np.array_equal(r1["curve"]["axial_stress"], r["curve"]["axial_stress"])


def test_crack_discs_read_with_meshio_and_pyvista(runs):
    import meshio
    import pyvista as pv
    out = runs["tension"]
    cracks = read_result(out / "result.h5")["cracks"]
    for name in ["cracks.vtu"] + [p.name for p in sorted(out.glob("cracks_*.vtu"))]:
        grid, mesh = pv.read(out / name), meshio.read(out / name)
        assert grid.n_cells == sum(len(c.data) for c in mesh.cells)
    grid = pv.read(out / "cracks.vtu")
    assert grid.n_cells == len(cracks["step"])
    assert np.array_equal(grid.cell_data["step"], cracks["step"])
    # each disc lies in the plane normal to its link, centred on the contact point
    pts = np.asarray(grid.points).reshape(len(cracks["step"]), -1, 3)
    assert np.allclose(pts.mean(axis=1), cracks["position"], atol=1e-12)
    assert np.allclose(np.einsum("kij,kj->ki", pts - cracks["position"][:, None], cracks["normal"]), 0.0,
                       atol=1e-12)
    series = (out / "cracks.pvd").read_text()
    assert all(p.name in series for p in out.glob("cracks_*.vtu"))


def _check_picture(path):
    from PIL import Image
    img = np.asarray(Image.open(path).convert("RGB"))
    assert path.stat().st_size > 1000 and img.shape[0] > 100
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20, f"{path.name} is nearly one colour"


def test_view_draws_the_pictures_with_matplotlib(runs, tmp_path, capsys):
    from dem_warp.output.pictures import PICTURES
    assert main(["view", str(runs["compression"]), "--out", str(tmp_path), "--matplotlib"]) == 0
    assert "matplotlib" in capsys.readouterr().out
    for name in PICTURES:
        _check_picture(tmp_path / name)


def test_view_renders_off_screen_with_vtk(runs, tmp_path, capsys):
    from dem_warp.output.pictures import PICTURES, vtk_backend
    if vtk_backend() is None:
        pytest.skip("VTK cannot render on this host (no display, EGL or OSMesa): the matplotlib test covers view")
    assert main(["view", str(runs["tension"]), "--out", str(tmp_path)]) == 0
    assert "pyvista" in capsys.readouterr().out
    for name in PICTURES:
        _check_picture(tmp_path / name)


def test_the_movie_has_a_frame_per_snapshot_each_with_its_own_strain_and_one_colour_range(runs, tmp_path):
    import imageio.v2 as imageio
    from PIL import Image
    assert main(["view", str(runs["tension"]), "--out", str(tmp_path), "--movie", "--matplotlib"]) == 0
    snapshots = len(list(runs["tension"].glob("snapshot_*.vtu")))
    gif = Image.open(tmp_path / "view_damage.gif")
    assert gif.n_frames == snapshots >= 2
    assert imageio.get_reader(tmp_path / "view_damage.mp4").count_frames() == snapshots
    frames = []
    for k in range(gif.n_frames):
        gif.seek(k)
        frames.append(np.asarray(gif.convert("RGB")))
    assert not np.array_equal(frames[0], frames[-1])        # its own strain and damage on each frame
    # the frames' titles differ (their strain), their colour bars are the same (the movie's range;
    # a GIF's palette may move a colour by a few levels)
    h, w = frames[0].shape[:2]
    title, bar = (slice(0, h // 12), slice(None)), (slice(h // 12, h), slice(int(0.8 * w), w))
    differ = [np.abs(frames[0][r].astype(int) - frames[-1][r].astype(int)).mean() for r in (title, bar)]
    assert differ[0] > 1.0 and differ[1] < 0.2 * differ[0]


def test_view_movie_of_a_run_without_snapshots_says_so_and_writes_nothing(runs, tmp_path):
    with pytest.raises(SystemExit, match="no snapshots"):
        main(["view", str(runs["compression"]), "--out", str(tmp_path / "pics"), "--movie"])
    assert not (tmp_path / "pics").exists() or not any((tmp_path / "pics").iterdir())


def test_the_section_picture_is_a_true_section_with_the_range_of_the_section(runs):
    """The plane cuts each sphere in a disc of radius sqrt(R^2 - d^2); the colour range is the
    section's, so a section with damage shows it whatever the rest of the specimen holds."""
    from dem_warp.output.pictures import crack_traces, load_end_state, section
    end = load_end_state(runs["tension"])
    sp = end["spheres"]
    keep, radii, at = section(sp)
    d = sp["center"][keep, 1] - at
    assert np.allclose(radii ** 2 + d ** 2, sp["radius"][keep] ** 2) and np.all(radii > 0)
    assert keep.sum() < len(keep) and np.all(np.abs(sp["center"][~keep, 1] - at) >= sp["radius"][~keep])
    traces, reach = crack_traces(end["cracks"], at, 0.25 * np.ptp(sp["center"][:, 1]))
    assert len(traces) > 0 and reach <= 0.25 * np.ptp(sp["center"][:, 1])
    nearest, near = crack_traces(end["cracks"], at, 1.0, most=3)
    assert len(nearest) == 3 and near <= reach
    # a tension crack runs across the load: its traces lie nearly along x
    along = traces[:, 1] - traces[:, 0]
    assert np.mean(np.abs(along[:, 0]) / np.linalg.norm(along, axis=1)) > 0.8


def test_view_of_a_folder_without_a_result_says_so(tmp_path):
    with pytest.raises(SystemExit, match="holds no result.h5"):
        main(["view", str(tmp_path)])
