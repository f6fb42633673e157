"""Scenes, the result file, checkpoints and resume, and the `dem-warp` command line."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem_warp.apps.cli import main
from dem_warp.output.results import read_result, write_result
from dem_warp.scene.schema import SceneError, load_scene, reference_table, scene_from_dict

from helpers import SMALL_SCENE as SMALL  # noqa: E402


def write_scene(tmp_path, text=SMALL, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_demo_scene_small_runs_end_to_end(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    # this scene stops at its strain limit (0.4 %) before the peak: the command line says so
    assert "no peak reached before the strain limit: the largest axial stress" in printed and "result.h5" in printed
    for name in ("result.h5", "curve.csv", "stress_strain.png", "volumetric.png", "specimen.h5", "checkpoint.h5"):
        assert (tmp_path / "out" / name).exists(), name
    r = read_result(tmp_path / "out" / "result.h5")
    assert r["attrs"]["protocol"] == "uniaxial_compression" and r["attrs"]["device"] == "cpu"
    assert r["curve"]["axial_stress"].max() > 10e6
    assert main(["info", str(tmp_path / "out" / "result.h5")]) == 0
    assert main(["info", str(tmp_path / "out" / "specimen.h5")]) == 0
    assert main(["plot", str(tmp_path / "out" / "result.h5"), "--out", str(tmp_path / "plots"),
                 "--format", "png", "svg"]) == 0
    for name in ("stress_strain", "volumetric", "damage"):
        assert (tmp_path / "plots" / f"{name}.png").stat().st_size > 0 and (tmp_path / "plots" / f"{name}.svg").exists()
    svg = (tmp_path / "plots" / "stress_strain.svg").read_text()
    assert "secant E" in svg and "peak" in svg and "uniaxial compression" in svg      # legend and title
    csv = np.genfromtxt(tmp_path / "out" / "curve.csv", delimiter=",", names=True)
    assert np.allclose(csv["axial_stress_Pa"], r["curve"]["axial_stress"])       # units in the header
    with h5py.File(tmp_path / "out" / "result.h5") as f:
        assert f["curve/axial_stress"].attrs["units"] == "Pa" and f["curve/time"].attrs["units"] == "s"
        assert all("units" in d.attrs for d in f["curve"].values())
        assert json.loads(f["curve/phase"].attrs["legend"]) == {"0": "seating", "1": "compression"}
    capsys.readouterr()
    assert main(["info", str(tmp_path / "out" / "result.h5")]) == 0
    shown = capsys.readouterr().out
    assert " MPa" in shown and " %" in shown and "peak_axial_stress: " in shown
    assert main(["info", "--json", str(tmp_path / "out" / "result.h5")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["summary"]["peak_axial_stress"] == pytest.approx(r["summary"]["peak_axial_stress"])


def test_builtin_demo_scene_is_mortar_compression_on_a_thesis_cube():
    from dem_warp.scene.builtin import demo_scene
    scene, _ = demo_scene()
    assert scene["protocol"]["kind"] == "uniaxial_compression"
    assert scene["specimen"]["size"] == 0.025 and scene["materials"]["mortar"]["young"] == 19e9


def test_result_file_round_trip(tmp_path):
    n = 5
    curve = {k: np.linspace(0, 1, n) for k in ("step", "time", "axial_strain", "axial_stress", "lateral_strain",
                                              "lateral_stress", "volumetric_strain", "broken_link_fraction")}
    curve["energy_elastic"] = np.arange(n) * 2.0
    attrs = {"protocol": "hydrostatic", "n_spheres": 10, "n_links": 60, "links_per_sphere": 12.0, "dt": 1e-8,
             "device": "cpu", "precision": "float32", "wall_time_s": 1.5}
    write_result(tmp_path / "r.h5", curve, attrs, {"stops": ["x"], "peak": 3.0}, "scene text")
    r = read_result(tmp_path / "r.h5")
    assert r["attrs"]["format"] == "dem-warp-result" and r["attrs"]["version"] == 3
    for k, v in attrs.items():
        assert r["attrs"][k] == v
    for k, v in curve.items():
        assert np.array_equal(r["curve"][k], v)
    assert r["summary"] == {"stops": ["x"], "peak": 3.0} and r["scene"] == "scene text"
    with pytest.raises(ValueError, match="lacks"):
        write_result(tmp_path / "bad.h5", {"step": [1]}, attrs)
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(ValueError, match="not a dem-warp result"):
        read_result(tmp_path / "other.h5")


def test_resume_after_a_kill_reproduces_the_curve_bit_for_bit(tmp_path):
    scene = write_scene(tmp_path)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[1])] + sys.path))
    cmd = [sys.executable, "-m", "dem_warp.apps.cli", "run", str(scene), "--quiet", "--out"]
    subprocess.run(cmd + [str(tmp_path / "whole")], check=True, env=env, capture_output=True)
    rng = np.random.default_rng()
    killed = tmp_path / "killed"
    proc = subprocess.Popen(cmd + [str(killed)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not (killed / "checkpoint.h5").exists():
        assert proc.poll() is None, "the run ended before its first checkpoint"
        time.sleep(0.01)
    time.sleep(rng.uniform(0.0, 1.0))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (killed / "result.h5").exists(), "the kill came after the end of the run"
    with pytest.raises(SystemExit, match="exists and is not empty"):
        main(["run", str(scene), "--out", str(killed), "--quiet"])
    assert main(["run", str(scene), "--out", str(killed), "--quiet", "--resume"]) == 0
    whole, resumed = read_result(tmp_path / "whole" / "result.h5"), read_result(killed / "result.h5")
    for group in ("curve", "cracks", "spheres"):     # the break steps and times survive the kill too
        a, b = whole[group], resumed[group]
        assert a.keys() == b.keys()
        for k in a:
            assert np.array_equal(a[k], b[k]), (group, k)


def test_checkpoint_of_another_scene_is_refused(tmp_path):
    scene = write_scene(tmp_path)
    from dem_warp.apps.job import run_scene
    s, text = load_scene(scene)
    assert run_scene(s, tmp_path / "out", progress=False, stop_after_points=3)["stopped_early"]
    other = write_scene(tmp_path, SMALL.replace("strain_rate = 20.0", "strain_rate = 10.0"), "other.toml")
    before = (tmp_path / "out" / "checkpoint.h5").read_bytes()
    with pytest.raises(SystemExit, match="different scene"):
        main(["run", str(other), "--out", str(tmp_path / "out"), "--quiet", "--resume"])
    assert (tmp_path / "out" / "checkpoint.h5").read_bytes() == before


@pytest.mark.parametrize("edit, message", [
    ({"protocol": {"strain_rat": 1.0}}, "did you mean 'strain_rate'"),
    ({"protocoll": {"kind": "hydrostatic"}}, "did you mean 'protocol'"),
    ({"specimen": {"file": "missing.h5"}}, "does not exist"),
    ({"protocol": {"kind": "triaxial_compression", "confinement": -5e6}}, "confinement"),
    ({"solver": {"safety_factor": 1.5}}, "safety factor"),
    ({"solver": {"safety_factor": 0.0}}, "safety factor"),
    ({"materials": {"mortar": {"softening": -1.0}}}, "softening"),
    ({"physics": {"compaction": True}, "compaction": {"a": -0.5}}, "a \\+ c"),
    ({"physics": {"compaction": True}, "compaction": {"eps_jeu": -0.01}}, "eps_jeu"),
    ({"physics": {"compaction": {"a": 1.0}}}, "did you mean 'compaction'"),
    ({"physics": {"contacts": 1}}, "true or false"),
    ({"specimen": {"size": 25.0}}, "metres"),
    ({"protocol": {"confinement": 50.0}}, "in Pa"),
    ({"solver": {"chunk": 2.5}}, "integer"),
    ({"model": {"links_per_sphere": 0.0}}, "links_per_sphere = 0.0 must be >= 4"),
    ({"model": {"interface_factor": 0.0}}, "interface_factor = 0.0 must be > 0"),
    ({"model": {"interface_zone": -0.001}}, "interface_zone = -0.001 must be >= 0"),
    ({"solver": {"contact_capacity": 1000000}}, "contact_capacity = 1000000 must be <= 64"),
    ({"physics": {"softening_shear": "halved"}}, "must be one of 'kept', 'cohesion_scaled'"),
])
def test_bad_scenes_fail_before_any_work(tmp_path, edit, message):
    import tomllib
    data = tomllib.loads(SMALL)
    for section, values in edit.items():
        data.setdefault(section, {})
        for k, v in values.items():
            data[section][k] = v
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("earlier work")
    with pytest.raises((SceneError, ValueError, FileNotFoundError), match=message):
        from dem_warp.apps.job import run_scene
        run_scene(scene_from_dict(data, tmp_path), out, progress=False, overwrite=True)
    assert (out / "keep.txt").read_text() == "earlier work"


def test_compaction_switch_and_constants_parse_from_toml():
    """The switch lives in [physics], the constants in [compaction] (TOML cannot have both under
    one name)."""
    import tomllib
    s = scene_from_dict(tomllib.loads("[physics]\ncompaction = true\n[compaction]\na = 2.0\n"))
    assert s["physics"]["compaction"] is True and s["physics"]["compaction_law"]["a"] == 2.0
    table = reference_table()
    assert "`strain_rate`" in table and "1/s" in table


def test_existing_result_directory_needs_overwrite_or_resume(tmp_path):
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(SystemExit, match="--overwrite"):
        main(["run", str(scene), "--out", str(out), "--quiet"])
    with pytest.raises(SystemExit, match="nothing to resume"):
        main(["run", str(scene), "--out", str(out), "--quiet", "--resume"])
    assert (out / "notes.txt").read_text() == "mine"


def test_vtk_snapshot_series_and_specimen_from_a_scene(tmp_path):
    import pyvista as pv
    scene = write_scene(tmp_path, SMALL.replace("checkpoint_every = 2", "checkpoint_every = 0\nsnapshot_every = 5\n"
                                                "plots = false"))
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    pvd = (tmp_path / "out" / "snapshot.pvd").read_text()
    files = sorted((tmp_path / "out").glob("snapshot_*.vtu"))
    assert len(files) >= 2 and all(f.name in pvd for f in files)
    cloud = pv.read(files[-1])
    for name in ("sphere_id", "radius", "phase", "aggregate", "damage", "displacement", "velocity"):
        assert name in cloud.point_data.keys(), name
    assert cloud.point_data["displacement"].shape == (cloud.n_points, 3)
    assert np.abs(cloud.point_data["displacement"]).max() > 0
    # meshio reads it too, and sphere_id is the row of the specimen file the run used
    import meshio
    mesh = meshio.read(files[-1])
    assert np.allclose(mesh.points, cloud.points) and np.array_equal(mesh.point_data["sphere_id"],
                                                                     cloud.point_data["sphere_id"])
    from dem_warp.specimen.files import Specimen
    used = Specimen.load(tmp_path / "out" / "specimen.h5")
    ids = cloud.point_data["sphere_id"]
    assert np.allclose(cloud.points - cloud.point_data["displacement"], used.center[ids], atol=1e-12)
    assert np.allclose(cloud.point_data["radius"], used.radius[ids])
    assert not (tmp_path / "out" / "checkpoint.h5").exists() and not (tmp_path / "out" / "stress_strain.png").exists()
    assert main(["specimen", "--scene", str(scene), "--out", str(tmp_path / "spec.h5")]) == 0
    from dem_warp.specimen.files import Specimen
    a, b = Specimen.load(tmp_path / "spec.h5"), Specimen.load(tmp_path / "out" / "specimen.h5")
    assert np.array_equal(a.center, b.center)


def test_packaged_scenes_parse():
    from importlib import resources
    names = [p.name for p in resources.files("dem_warp.scene").joinpath("builtin").iterdir() if p.name.endswith(".toml")]
    assert {"demo.toml", "triaxial.toml", "hydrostatic.toml"} <= set(names)
    for name in names:
        with resources.as_file(resources.files("dem_warp.scene").joinpath("builtin", name)) as path:
            scene, _ = load_scene(path)
        assert scene["protocol"]["kind"]


def test_a_device_this_host_lacks_is_refused_with_what_it_has(monkeypatch):
    import warp as wp
    from dem_warp.apps.job import resolve_device
    assert resolve_device("cpu") == "cpu"
    with pytest.raises(SceneError, match="device 'gpu' must be 'cpu', 'cuda', 'cuda:N' or 'auto'"):
        resolve_device("gpu")
    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 0)
    assert resolve_device("auto") == "cpu"
    with pytest.raises(SceneError, match="device 'cuda:1' does not exist here: no CUDA device is visible"):
        resolve_device("cuda:1")
    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 2)
    assert resolve_device("auto") == "cuda"
    assert resolve_device("cuda:1") == "cuda:1"
    with pytest.raises(SceneError, match=r"'cuda:2' does not exist here: 2 CUDA device\(s\) visible, cuda:0 to cuda:1"):
        resolve_device("cuda:2")


def test_a_benchmark_on_a_device_that_does_not_exist_says_so():
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-m", "benchmarks.throughput", "--device", "cuda:64", "--sizes", "100",
                          "--record", ""], cwd=root, capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "device 'cuda:64' does not exist here" in out.stderr


def thesis_script(monkeypatch):
    """benchmarks/studies/thesis.py as a module (the checkout's root on the path, as under python -m)."""
    import importlib
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1]))
    return importlib.import_module("benchmarks.studies.thesis")


def test_the_thesis_matrix_selects_tests_by_whole_words(monkeypatch):
    """`thesis.py run --select "triaxial 50"` runs the 50 MPa triaxial, not the 500 MPa one too."""
    thesis = thesis_script(monkeypatch)
    labels = lambda select: [thesis.label_of(t, s) for t, s in thesis.TESTS["concrete"]
                             if thesis.selects(select, thesis.label_of(t, s))]
    assert labels("triaxial 50") == labels("triaxial 50 MPa") == ["triaxial 50 MPa"]
    assert labels("650 MPa") == ["hydrostatic 650 MPa", "triaxial 650 MPa"]
    assert labels("compression") == ["compression"]
    assert len(labels("")) == len(thesis.TESTS["concrete"])


def test_the_thesis_readings_name_the_concrete_they_ran_with(monkeypatch):
    """The law as written (thesis.py's first table) keeps the concrete of that table, the thesis'
    interface rule with the pores removed; ``_z0_k0`` selects it under the default law; a row
    that does not record its reading ran before the zone became the default (MODEL.md §2)."""
    from dem_warp.scene.materials import THESIS_RULE_PORES_REMOVED
    thesis = thesis_script(monkeypatch)
    assert THESIS_RULE_PORES_REMOVED == {"model.interface_factor": 3.0, "model.interface_zone": 0.0,
                                         "specimen.keep_pores": False}
    for name in ("written", "cohesion_lost", "micro_macro+shear_rupture"):
        assert thesis.VARIANTS[name].items() >= THESIS_RULE_PORES_REMOVED.items(), name
    assert thesis.variant_overrides("concrete", "default_z0_k0") == {"model.interface_zone": 0.0,
                                                                      "specimen.keep_pores": False}
    assert thesis.variant_overrides("concrete", "default_k") == {"specimen.keep_pores": True}
    old = {"material": "concrete", "variant": "default"}
    assert thesis.reading_label(old) == "thesis' interface, factor 3, pores removed"
    assert thesis.reading_label({**old, "variant": "default_z0.0005_k"}) == "zone 0.5 mm, factor 3, pores kept (the default)"
    now = {**old, "reading": {"interface_zone": 5e-4, "interface_factor": 2.5, "keep_pores": False}}
    assert thesis.reading_label({**now, "variant": "identified"}) == "identified, zone 0.5 mm, factor 2.5, pores removed"
    assert thesis.reading_label({"material": "mortar", "variant": "default"}) == "default"


def test_run_scene_calls_back_after_every_point(tmp_path):
    """A notebook draws the curve as it grows: run_scene hands each point and the curve so far."""
    import tomllib
    from dem_warp.apps.job import run_scene
    seen = []
    summary = run_scene(scene_from_dict(tomllib.loads(SMALL)), tmp_path / "out", progress=False,
                        on_record=lambda point, curve: seen.append((point["step"], len(curve["step"]))))
    r = read_result(tmp_path / "out" / "result.h5")
    assert [s for s, _ in seen] == list(r["curve"]["step"][1:])       # every point after the first
    assert [n for _, n in seen] == list(range(2, len(r["curve"]["step"]) + 1))
    assert summary["points"] == len(r["curve"]["step"])
