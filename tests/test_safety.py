"""Nothing lost, nothing spins: the result directory, stop rules, and one clear message for every
bad input (the command line's error path)."""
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
from dem_warp.output.results import read_result

from helpers import SMALL_SCENE

QUICK = SMALL_SCENE.replace("checkpoint_every = 2", "checkpoint_every = 0\nplots = false")
SLOW = SMALL_SCENE.replace("strain_rate = 20.0", "strain_rate = 2.0").replace("max_strain = 0.004", "max_strain = 0.002")
ROOT = Path(__file__).parents[1]
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT)] + sys.path))
CLI = [sys.executable, "-m", "dem_warp.apps.cli"]


def scene_file(tmp_path, text=QUICK, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(*args, **kw):
    """The command in a child process: (status, stdout, stderr)."""
    p = subprocess.run(CLI + [str(a) for a in args], env=ENV, capture_output=True, text=True, timeout=600, **kw)
    return p.returncode, p.stdout, p.stderr


# the result directory ----------------------------------------------------------------------------
def test_overwrite_keeps_a_foreign_file_and_never_the_scene_beside_it(tmp_path):
    scene = scene_file(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    (out / "notes.txt").write_text("mine")
    before = (out / "result.h5").read_bytes()
    with pytest.raises(SystemExit, match="also holds notes.txt"):
        main(["run", str(scene), "--out", str(out), "--quiet", "--overwrite"])
    assert (out / "notes.txt").read_text() == "mine" and (out / "result.h5").read_bytes() == before
    # `cd dir; dem-warp run scene.toml --out . --overwrite`: the scene is a foreign file
    status, _, err = cli("run", "scene.toml", "--out", ".", "--overwrite", "--quiet", cwd=tmp_path)
    assert status == 1 and "scene.toml" in err and "Traceback" not in err
    assert scene.exists()


def test_the_previous_result_stays_until_the_overwriting_run_is_complete(tmp_path):
    from dem_warp.apps.job import run_scene
    from dem_warp.scene.schema import load_scene
    scene = scene_file(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    other = scene_file(tmp_path, QUICK.replace("strain_rate = 20.0", "strain_rate = 15.0").replace(
        "checkpoint_every = 0", "checkpoint_every = 1"), "other.toml")
    s, _ = load_scene(other)
    # the new run dies midway (as a kill would, after a checkpoint): the old result is whole
    assert run_scene(s, out, progress=False, overwrite=True, stop_after_points=3)["stopped_early"]
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert (out / ".dem-warp-new" / "checkpoint.h5").exists()
    # --resume continues the new run where it is, and the swap happens at its end
    assert main(["run", str(other), "--out", str(out), "--quiet", "--resume"]) == 0
    assert not (out / ".dem-warp-new").exists() and not (out / ".dem-warp.lock").exists()
    assert "strain_rate = 15.0" in read_result(out / "result.h5")["scene"]


def test_two_runs_into_one_directory_end_with_one_refusal(tmp_path):
    scene = scene_file(tmp_path, SLOW.replace("checkpoint_every = 2", "checkpoint_every = 0"))
    out = tmp_path / "out"
    first = subprocess.Popen(CLI + ["run", str(scene), "--out", str(out), "--quiet"], env=ENV,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while not (out / ".dem-warp.lock").exists():
            assert first.poll() is None, "the first run ended before it took the lock"
            time.sleep(0.02)
        status, _, err = cli("run", scene, "--out", out, "--quiet", "--overwrite")
        assert status == 1 and "busy" in err and f"pid {first.pid}" in err and "Traceback" not in err
    finally:
        first.wait(timeout=600)
    assert first.returncode == 0 and (out / "result.h5").exists()


def test_a_stale_lock_is_reported_and_taken_over(tmp_path):
    scene = scene_file(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / ".dem-warp.lock").write_text(json.dumps({"pid": dead.pid, "host": os.uname().nodename,
                                                    "started": "2026-01-01 00:00:00"}))
    status, _, err = cli("run", scene, "--out", out, "--quiet", "--overwrite")
    assert status == 0 and "stale lock" in err and str(dead.pid) in err
    assert (out / "result.h5").exists() and not (out / ".dem-warp.lock").exists()


def test_specimen_out_refuses_an_existing_file_and_never_replaces_another_kind(tmp_path):
    args = ["specimen", "--size", "0.004", "--rmin", "0.25e-3", "--rmax", "0.75e-3"]
    path = tmp_path / "s.h5"
    assert main(args + ["--out", str(path)]) == 0
    with pytest.raises(SystemExit, match="exists; pass --overwrite"):
        main(args + ["--out", str(path)])
    assert main(args + ["--out", str(path), "--overwrite"]) == 0
    scene = scene_file(tmp_path)
    assert main(["run", str(scene), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    result = tmp_path / "run" / "result.h5"
    before = result.read_bytes()
    with pytest.raises(SystemExit, match="not a dem-warp specimen file"):
        main(args + ["--out", str(result), "--overwrite"])
    assert result.read_bytes() == before


# stop rules ---------------------------------------------------------------------------------------
def test_the_strain_limit_acts_on_the_step_it_is_crossed_and_a_fast_rate_is_warned_first(tmp_path, capsys):
    text = QUICK.replace("strain_rate = 20.0", "strain_rate = 1e5").replace("max_strain = 0.004", "max_strain = 0.001")
    with pytest.warns(UserWarning, match="far outside quasi-static"):
        assert main(["run", str(scene_file(tmp_path, text)), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    r = read_result(tmp_path / "out" / "result.h5")
    c, dt = r["curve"], r["attrs"]["dt"]
    loading = c["phase"] == c["phase"].max()
    strain = c["axial_strain"][loading] - c["axial_strain"][np.argmax(loading) - 1]
    assert 0.001 <= strain[-1] < 0.001 + 1e5 * dt * 1.001         # one step's strain at most past the limit
    assert "no peak reached" in printed and "peak axial stress" not in printed


# one message for every bad input ------------------------------------------------------------------
BAD_SCENE_KEYS = [
    ("specimen.size = nan", "size"), ("specimen.size = -0.01", "size"), ("specimen.r_min = 0.0", "r_min"),
    ("specimen.seed = -1", "seed"), ("specimen.size = 10.0", "metres"), ("specimen.k1 = inf", "k1"),
    ("model.links_per_sphere = 0.0", "links_per_sphere"), ("model.links_per_sphere = 30.0", "links_per_sphere"),
    ("model.interface_factor = 0.0", "interface_factor"), ("solver.contact_capacity = 1000000", "contact_capacity"),
    ("solver.safety_factor = 2.0", "safety"), ("solver.damping = -0.1", "damping"),
    ("solver.device = 'tpu'", "device"), ("solver.precision = 'float16'", "precision"),
    ("protocol.kind = 'torsion'", "kind"), ("protocol.strain_rate = -1.0", "strain_rate"),
    ("protocol.max_strain = 0.0", "max_strain"), ("protocol.confinement = 50.0", "in Pa"),
    ("protocol.peak_drop = 1.5", "peak_drop"), ("output.record_every = 0", "record_every"),
    ("output.snapshot_every = -1", "snapshot_every"), ("materials.mortar.young = 0.0", "young"),
    ("materials.mortar.poisson = 0.6", "poisson"), ("materials.mortar.tensile_strength = -1.0", "tensile_strength"),
    ("physics.softening_shear = 'halved'", "softening_shear"), ("physics.contacts = 1", "true or false"),
    ("protocol.strain_rat = 1.0", "strain_rate"), ("protocoll.kind = 'hydrostatic'", "protocol"),
    ("specimen.file = 'missing.h5'", "does not exist"),
]


@pytest.mark.parametrize("override, key", BAD_SCENE_KEYS, ids=[o for o, _ in BAD_SCENE_KEYS])
def test_a_bad_scene_value_gets_one_line_naming_its_key(tmp_path, override, key, capsys):
    scene = scene_file(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet", "--set", override])
    message = str(exit_info.value.code)
    assert message.startswith("dem-warp run: ") and key.lower() in message.lower() and "\n" not in message.strip()
    assert not (tmp_path / "out" / "result.h5").exists()


def _files(tmp_path):
    """Damaged inputs: (name, path)."""
    out = {}
    (tmp_path / "text.h5").write_text("not hdf5 at all")
    out["text"] = tmp_path / "text.h5"
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = [1, 2, 3]
    out["foreign"] = tmp_path / "other.h5"
    from dem_warp.specimen.build import small_cube
    small_cube().save(tmp_path / "good.h5")
    data = (tmp_path / "good.h5").read_bytes()
    (tmp_path / "truncated.h5").write_bytes(data[: len(data) // 2])
    out["truncated"] = tmp_path / "truncated.h5"
    with h5py.File(tmp_path / "good.h5", "r") as src, h5py.File(tmp_path / "no_radius.h5", "w") as dst:
        dst.attrs.update(src.attrs)
        dst["spheres/center"] = src["spheres/center"][()]
    out["missing dataset"] = tmp_path / "no_radius.h5"
    return out


@pytest.mark.parametrize("command", ["info", "plot", "run", "view"])
def test_damaged_files_give_a_message_not_a_traceback(tmp_path, command):
    for kind, path in _files(tmp_path).items():
        named = path.name
        if command == "run":
            text = QUICK.replace("[specimen]\n", f'[specimen]\nfile = "{path}"\n')
            args = ["run", scene_file(tmp_path, text.replace("size = 0.006\n", "").replace("r_min = 0.25e-3\n", "")
                                      .replace("r_max = 0.75e-3\n", "")), "--out", tmp_path / f"o_{path.stem}",
                    "--quiet"]
        elif command == "view":
            folder = tmp_path / f"v_{path.stem}"
            folder.mkdir()
            (folder / "result.h5").write_bytes(path.read_bytes())
            args, named = ["view", folder], f"{folder.name}/result.h5"
        else:
            args = [command, path]
        status, _, err = cli(*args)
        assert status == 1, (command, kind, err)
        assert "Traceback" not in err and named in err, (command, kind, err)


def test_resume_from_a_damaged_checkpoint_says_so(tmp_path):
    scene = scene_file(tmp_path, SMALL_SCENE)
    from dem_warp.apps.job import run_scene
    from dem_warp.scene.schema import load_scene
    assert run_scene(load_scene(scene)[0], tmp_path / "out", progress=False, stop_after_points=3)["stopped_early"]
    ck = tmp_path / "out" / "checkpoint.h5"
    ck.write_bytes(ck.read_bytes()[:2000])
    status, _, err = cli("run", scene, "--out", tmp_path / "out", "--resume", "--quiet")
    assert status == 1 and "checkpoint" in err and "Traceback" not in err


@pytest.mark.parametrize("args, message", [
    (["specimen", "--size", "nan", "--out", "{t}/s.h5"], "size = nan"),
    (["specimen", "--size", "10", "--rmin", "0.2e-3", "--rmax", "0.6e-3", "--out", "{t}/s.h5"], "GiB"),
    (["specimen", "--rmin", "1e-3", "--rmax", "0.5e-3", "--out", "{t}/s.h5"], "R_min"),
    (["specimen", "--out", "{t}"], "is a directory"),
    (["run", "{t}", "--quiet"], "is a directory"),
    (["run", "{t}/missing.toml"], "does not exist"),
    (["run", "{scene}", "--out", "{t}/file.txt", "--quiet"], "is a file"),
    (["run", "{scene}", "--out", "{t}/file.txt/sub", "--quiet"], "is a file"),
    (["run", "{scene}", "--out", "{t}/x", "--resume", "--overwrite"], "exclude each other"),
    (["run", "{scene}", "--out", "/sys/dem-warp-out", "--quiet"], "cannot write in /sys"),
    (["specimen", "--out", "/sys/s.h5"], "cannot write in /sys"),
    (["run", "{scene}", "--set", "protocol.strain_rate", "--quiet"], "SECTION.KEY=VALUE"),
    (["run", "{scene}", "--device", "cuda:7", "--quiet", "--out", "{t}/x"], "cuda:7"),
    (["run", "{utf16}", "--quiet"], "not UTF-8"),
    (["run", "{section}", "--quiet"], "is a section"),
    (["run", "{syntax}", "--quiet"], "not valid TOML"),
    (["info", "{t}/missing.h5"], "does not exist"),
    (["view", "{t}"], "holds no result.h5"),
    (["sweep", "{syntax}", "--out", "{t}/sw"], "not valid TOML"),
    (["sweep", "{sweep}", "--out", "{t}/sw", "--scheduler", "localhost:99999"], "port 1-65535"),
    (["sweep", "{sweep}", "--out", "{t}/sw", "--scheduler", "http://localhost:8786"], "HOST:PORT"),
    (["sweep", "{sweep}", "--out", "{t}/sw", "--scheduler", "tcp://127.0.0.1:1"], "cannot reach"),
])
def test_bad_command_lines_exit_1_with_a_message(tmp_path, args, message):
    (tmp_path / "file.txt").write_text("x")
    scene = scene_file(tmp_path)
    (tmp_path / "u16.toml").write_text(QUICK, encoding="utf-16")
    (tmp_path / "section.toml").write_text("specimen = 5\n")
    (tmp_path / "syntax.toml").write_text("[protocol\nkind = 1\n")
    (tmp_path / "sweep.toml").write_text(f'[sweep]\nscene = "{scene}"\n[sweep.grid]\n"protocol.strain_rate" = [10.0]\n')
    names = {"t": tmp_path, "scene": scene, "utf16": tmp_path / "u16.toml", "section": tmp_path / "section.toml",
             "syntax": tmp_path / "syntax.toml", "sweep": tmp_path / "sweep.toml"}
    status, _, err = cli(*[a.format(**names) for a in args])
    assert status == 1, err
    assert message in err and "Traceback" not in err, err


def test_a_service_that_is_not_a_scheduler_is_refused(tmp_path):
    import socket
    import threading
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)

    def junk():
        conn, _ = server.accept()
        conn.sendall(b"\xff" * 64)
        time.sleep(2)
        conn.close()
    threading.Thread(target=junk, daemon=True).start()
    from dem_warp.scene.schema import SceneError
    from dem_warp.apps.sweep import probe_scheduler
    with pytest.raises(SceneError, match="not as a dask scheduler"):
        probe_scheduler(f"tcp://127.0.0.1:{server.getsockname()[1]}", 5.0)
    server.close()


def test_a_divergence_is_a_message_and_debug_shows_the_traceback(tmp_path):
    scene = scene_file(tmp_path)
    status, _, err = cli("run", scene, "--out", tmp_path / "a", "--quiet", "--set", "solver.time_step=1e-5")
    assert status == 1 and "Traceback" not in err and ("diverg" in err or "non-finite" in err), err
    status, _, err = cli("--debug", "run", scene, "--out", tmp_path / "b", "--quiet", "--set", "solver.time_step=1e-5")
    assert status == 1 and "Traceback" in err


def test_overlapping_and_misplaced_spheres_in_a_specimen_file_are_refused(tmp_path):
    from dem_warp.specimen.build import small_cube
    from dem_warp.apps.job import specimen_of
    from dem_warp.scene.schema import scene_from_dict
    import tomllib
    cube = small_cube()
    twice = type(cube)(np.vstack([cube.center, cube.center[:5] + 1e-6]), np.concatenate([cube.radius, cube.radius[:5]]),
                       np.zeros(len(cube.radius) + 5, np.int8), np.full(len(cube.radius) + 5, -1, np.int32),
                       cube.shape, cube.domain_min, cube.domain_max, dict(cube.attrs))
    twice.save(tmp_path / "twice.h5")
    far = type(cube)(cube.center.copy(), cube.radius, cube.phase, cube.aggregate, cube.shape, cube.domain_min,
                     cube.domain_max, dict(cube.attrs))
    far.center[7] += 1.0
    far.save(tmp_path / "far.h5")
    for name, message in (("twice.h5", "5 sphere pairs overlap"), ("far.h5", "1 spheres lie outside")):
        scene = scene_from_dict({**tomllib.loads(QUICK), "specimen": {"file": str(tmp_path / name)}})
        with pytest.raises(ValueError, match=message):
            specimen_of(scene, tmp_path / "out", False)


# signals and failed writes ------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_ctrl_c_and_sigterm_write_a_checkpoint_and_resume_gives_the_same_files(tmp_path, signum, status):
    scene = scene_file(tmp_path, SLOW.replace("checkpoint_every = 2", "checkpoint_every = 0\nplots = false"))
    assert cli("run", scene, "--out", tmp_path / "whole", "--quiet")[0] == 0
    out = tmp_path / "cut"
    proc = subprocess.Popen(CLI + ["run", str(scene), "--out", str(out), "--quiet"], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not (out / "specimen.h5").exists():
        assert proc.poll() is None
        time.sleep(0.02)
    time.sleep(1.0)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == status, err
    assert "checkpoint written" in err and "--resume" in err and "Traceback" not in err
    assert (out / "checkpoint.h5").exists() and not list(out.glob(".*.tmp-*"))
    assert cli("run", scene, "--out", out, "--quiet", "--resume")[0] == 0
    assert (out / "curve.csv").read_bytes() == (tmp_path / "whole" / "curve.csv").read_bytes()
    a, b = read_result(tmp_path / "whole" / "result.h5"), read_result(out / "result.h5")
    for group in ("curve", "cracks", "spheres"):
        assert list(a[group]) == list(b[group])
        assert all(np.array_equal(a[group][k], b[group][k]) for k in a[group])


def test_a_failed_write_is_reported_and_leaves_no_temporary_file(tmp_path):
    scene = scene_file(tmp_path, SMALL_SCENE)
    script = ("import resource, signal, sys\n"
              "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
              "resource.setrlimit(resource.RLIMIT_FSIZE, (30000, 30000))\n"
              "from dem_warp.apps.cli import main\n"
              f"sys.exit(main(['run', {str(scene)!r}, '--out', {str(tmp_path / 'out')!r}, '--quiet']))\n")
    p = subprocess.run([sys.executable, "-c", script], env=ENV, capture_output=True, text=True, timeout=600)
    assert p.returncode == 1, p.stderr[-2000:]
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("dem-warp run: writing") and "file size limit" in last, last
    assert not list((tmp_path / "out").glob(".*.tmp-*"))


def test_a_kill_during_a_write_leaves_a_resumable_folder_and_the_next_run_removes_its_temporaries(tmp_path):
    """A SIGKILL inside any write leaves its temporary (``.NAME.tmp-PID``) and the last good
    files; the next run on the folder resumes and removes the temporaries of dead processes."""
    from dem_warp.apps.job import run_scene
    from dem_warp.scene.schema import load_scene
    scene = scene_file(tmp_path, SMALL_SCENE)
    out = tmp_path / "out"
    assert run_scene(load_scene(scene)[0], out, progress=False, stop_after_points=3)["stopped_early"]
    for name in ("checkpoint.h5", "result.h5", "curve.csv", "specimen.h5", "snapshot.pvd", "cracks.vtu"):
        # a process of the run killed inside its write of NAME, the folder's ledger kept as a run keeps it
        code = ("import os, signal, sys; from pathlib import Path; from dem_warp.fileio import atomic_file, keeping\n"
                "with keeping(sys.argv[1]):\n"
                "    with atomic_file(Path(sys.argv[1]) / sys.argv[2], '.vtu' if sys.argv[2].endswith('.vtu') else '')"
                " as tmp:\n"
                "        Path(tmp).write_bytes(b'half a file'); os.kill(os.getpid(), signal.SIGKILL)")
        killed = subprocess.run([sys.executable, "-c", code, str(out), name], env=ENV)
        assert killed.returncode == -signal.SIGKILL
    assert len(list(out.glob(".*.tmp-*"))) == 6
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--resume"]) == 0
    assert not list(out.glob(".*.tmp-*")) and (out / "result.h5").exists()


def test_a_scheduler_address_that_never_completes_the_handshake_times_out(tmp_path):
    """An HTTP server accepts the connection and waits for a request: dask's handshake would hang."""
    import http.server
    import threading
    pytest.importorskip("distributed")
    from dem_warp.scene.schema import SceneError
    from dem_warp.apps.sweep import run_sweep
    import tomllib
    class Quiet(http.server.BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    server.daemon_threads = True      # its handler waits for a request line that never comes
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        with pytest.raises(SceneError, match="does not speak the dask protocol"):
            run_sweep(tomllib.loads(QUICK), [{}], tmp_path / "sw", scheduler=f"tcp://127.0.0.1:{server.server_port}",
                      connect_timeout=1.0)
    finally:
        server.shutdown()
