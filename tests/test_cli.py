"""The command line and files as a user expects them: version, help on every argument, built-in
scenes by name, --set overrides, quiet progress in logs, no CUDA warning on a CPU host, peer
formats (YADE, LIGGGHTS) both ways, readable sweep folders."""
import subprocess
import sys

import numpy as np
import pytest

from dem_warp.apps.cli import build_parser, main, parse_overrides, scene_of_argument
from dem_warp.scene.schema import SceneError


def test_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    import dem_warp
    assert f"dem-warp {dem_warp.__version__}" in capsys.readouterr().out


def test_every_argument_has_help():
    parser = build_parser()
    commands = {name: sub for name, (sub, _) in parser.commands.items()}
    assert set(commands) >= {"run", "scenes", "specimen", "convert", "plot", "info", "sweep", "identify"}
    missing = [f"{name} {a.dest}" for name, sub in commands.items() for a in sub.arguments
               if a.dest != "help" and not a.help]
    assert missing == []
    assert all(help for _, help in parser.commands.values())


def test_builtin_scenes_are_listed_copied_and_run_by_name(tmp_path, capsys):
    assert main(["scenes"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in ("demo", "triaxial", "hydrostatic"))
    assert main(["scenes", "--copy", "triaxial", str(tmp_path)]) == 0
    copied = tmp_path / "triaxial.toml"
    assert "triaxial_compression" in copied.read_text()
    with pytest.raises(SystemExit, match="exists"):
        main(["scenes", "--copy", "triaxial", str(tmp_path)])
    with pytest.raises(SystemExit, match="no built-in scene 'triax'"):
        main(["scenes", "--copy", "triax"])
    scene, text, name = scene_of_argument("triaxial", [])
    assert name == "triaxial" and scene["protocol"]["kind"] == "triaxial_compression"
    with pytest.raises(SceneError, match="built-in scenes: demo"):
        scene_of_argument("triaxal", [])


def test_set_overrides_are_validated_like_the_file():
    assert parse_overrides(["protocol.strain_rate=2.5", "output.plots=false", "protocol.kind=uniaxial_tension"]) == \
        {"protocol.strain_rate": 2.5, "output.plots": False, "protocol.kind": "uniaxial_tension"}
    scene, text, _ = scene_of_argument("demo", ["protocol.strain_rate=2.5", "materials.mortar.cohesion=6e6"])
    assert scene["protocol"]["strain_rate"] == 2.5 and scene["materials"]["mortar"]["cohesion"] == 6e6
    assert "--set protocol.strain_rate=2.5" in text
    with pytest.raises(SceneError, match="did you mean 'strain_rate'"):
        scene_of_argument("demo", ["protocol.strain_rat=2.5"])
    with pytest.raises(SceneError, match="must be a finite number"):
        scene_of_argument("demo", ["protocol.strain_rate=fast"])
    with pytest.raises(SceneError, match="SECTION.KEY=VALUE"):
        scene_of_argument("demo", ["strain_rate"])


def test_progress_in_a_log_is_a_line_every_tenth(capsys):
    from dem_warp.output.progress import LogProgress, progress_bar
    bar = progress_bar(1000, 0, "compression")
    assert isinstance(bar, LogProgress)          # stderr is captured here: not a terminal
    for _ in range(1000):
        bar.set_postfix(strain="1e-3")
        bar.update(1)
    bar.close()
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("compression: 100 %") and "strain 1e-3" in lines[-1]


def test_no_cuda_warning_on_a_host_without_a_driver():
    import ctypes.util
    if ctypes.util.find_library("cuda") is not None:
        pytest.skip("this host has a CUDA driver")
    out = subprocess.run([sys.executable, "-c", "import dem_warp.kernels, warp; print(warp.get_cuda_device_count())"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "0"
    assert "CUDA" not in out.stderr
    with pytest.raises(SceneError, match="no CUDA device is visible"):
        from dem_warp.apps.job import resolve_device
        resolve_device("cuda")


@pytest.mark.parametrize("suffix", [".txt", ".data"])
def test_convert_round_trip(tmp_path, suffix):
    from dem_warp.specimen.files import AGGREGATE_PHASE, PORE_PHASE, Specimen
    rng = np.random.default_rng(3)
    n = 50
    center = rng.uniform(0.0, 0.01, (n, 3))
    radius = rng.uniform(2e-4, 6e-4, n)
    phase = rng.choice([0, AGGREGATE_PHASE, PORE_PHASE], n).astype(np.int8)
    spec = Specimen(center, radius, phase, np.full(n, -1), "box", [0, 0, 0], [0.01, 0.01, 0.01])
    spec.save(tmp_path / "a.h5")
    import h5py
    with h5py.File(tmp_path / "a.h5") as f:         # units on every dataset, the phases decoded
        assert f["spheres/center"].attrs["units"] == "m" and f["spheres/phase"].attrs["units"] == "1"
        assert '"1": "aggregate"' in f["spheres/phase"].attrs["legend"]
    assert main(["convert", str(tmp_path / "a.h5"), str(tmp_path / f"b{suffix}")]) == 0
    assert main(["convert", str(tmp_path / f"b{suffix}"), str(tmp_path / "c.h5")]) == 0
    back = Specimen.load(tmp_path / "c.h5")
    assert np.array_equal(back.center, spec.center) and np.array_equal(back.radius, spec.radius)
    if suffix == ".data":       # LIGGGHTS carries the phase as the atom type, and the box
        assert np.array_equal(back.phase, spec.phase)
        assert np.array_equal(back.domain_max, spec.domain_max)
        first = (tmp_path / "b.data").read_text().split("Atoms")[1].split()[:7]
        assert first[0] == "1" and int(first[1]) == spec.phase[0] + 1 and float(first[2]) == 2 * spec.radius[0]
    else:                       # YADE's text format: x y z r, as ymport.text reads it
        first = (tmp_path / "b.txt").read_text().splitlines()[1].split()
        assert [float(v) for v in first] == [*spec.center[0], spec.radius[0]]
    with pytest.raises(SystemExit, match="exists"):
        main(["convert", str(tmp_path / "a.h5"), str(tmp_path / f"b{suffix}")])


def test_sweep_folders_are_readable():
    from dem_warp.apps.sweep import task_name
    assert task_name(0, {"materials.mortar.tensile_strength": 6e6}) == "task000_T=6MPa"
    assert task_name(3, {"protocol.confinement": 650e6, "materials.rock.cohesion": 2.1e8,
                         "protocol.kind": "triaxial_compression"}) == \
        "task003_conf=650MPa_rock_C0=210MPa_triaxial_compression"
    assert task_name(1, {"protocol.strain_rate": 5.0, "model.links_per_sphere": 10.0}) == "task001_rate=5s-1_links=10"
