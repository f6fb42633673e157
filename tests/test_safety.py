"""Nothing lost, nothing spins: the result directory, stop rules, and one clear message for every
bad input (the command line's error path).

The cases a red-team pass found broken at 4ab068f (CPU, the 379-sphere 6 mm cube), and what each
does now (its test):

Ownership of the run folder (the folder's manifest says what its runs wrote)
- a scene named damage.toml run with ``--out . --overwrite``; user files damage.xlsx,
  stress_strain.docx, view_lab_photo.png, big_download.part and files named like every output:
  --overwrite is refused naming them, nothing is touched; --resume runs and keeps them byte for
  byte (test_user_files_named_like_every_output_survive_overwrite_and_resume); a user's file with
  an output's exact name, or an output the user edited, is not the run's
  (test_a_user_file_with_an_output_name_is_not_replaced_and_a_changed_output_is_not_the_runs)
- two runs into one folder, the first slow to build: the lock is taken before the folder is
  looked at, the second run is refused "busy" (test_the_lock_is_held_from_before_the_build...)
- ``.dem-warp-new`` a link to another folder: refused, the other folder untouched
  (test_a_staging_folder_that_is_a_link_is_never_followed)
- specimen --slice-png / --volume-out / --vtk onto existing files: refused before the build
  unless --overwrite (test_specimen_side_outputs_never_replace_an_existing_file)
- convert under a file-size limit or a full disk: no file, an older one kept whole
  (test_a_conversion_that_cannot_be_written_whole_leaves_no_file_and_keeps_the_old_one)

Tracebacks, now one message naming the file, key or dataset (exit 1, or 2 for a bad option)
- view/info/plot of a result lacking spheres/damage, cracks (view only: the others need no
  cracks), curve/lateral_stress, n_spheres, or with a 2-D centre, an empty curve, a text
  column (test_info_plot_and_view_name_what_a_damaged_result_lacks)
- LIGGGHTS with 0 atoms, ``--set protocol.strain_rate.x=1``, a TOML nested 100,000 deep,
  ``height = 1e-9``, sweeps with grid="abc", variants=[1,2], scene=5, ``--mesh nope.msh`` and a
  mesh meshio cannot read (meshio exits: caught), a 256-byte specimen name (BAD_INPUTS)
- lock files holding [1,2], binary junk, or another host's lock: refused, --force-unlock takes
  them over (test_a_lock_of_another_host_or_not_a_lock_needs_force_unlock)
- an address-space limit of 0.9, 1.2 or 1.6 GiB: refused at the start with the limit named
  (test_an_address_space_limit_too_small_is_refused_at_the_start)

Silent wrong results, now refused (BAD_INPUTS)
- convert of text with NaN centres, negative, zero or infinite radii; --density nan or -5;
  identify --tensile nan, --poisson 0.7; --set with a newline; ``run ''``

Hangs and memory
- record_every = 20000 or 10**9: the stop rules end the 2,278-step test at its step
  (test_the_stop_rules_end_a_run_at_the_same_step_whatever_record_every_is); a SIGTERM stops such
  a run at its next chunk with a checkpoint (test_a_run_with_sparse_curve_points_still_stops...);
  record_every = 1e23 is refused; /dev/zero as a scene is refused unread (BAD_INPUTS)

Ends of a run: one line on stderr, the documented status, the lock released
- SIGHUP, SIGTERM, SIGINT: checkpoint, 129, 143, 130, and resume gives the same files
  (test_ctrl_c_sigterm_and_sighup_...); gmsh had set SIGTERM, SIGHUP and SIGPIPE back to their
  defaults, so a SIGTERM after the mesh killed the run with no checkpoint: the handlers are put
  back (test_gmsh_leaves_the_signal_handlers_of_the_process_in_place)
- a closed pipe (``run | head -1``, ``info | head -1``): the command ends its work, exit 0, no
  message (test_a_closed_pipe_does_not_end_a_run_nor_info); ``info > /dev/full``: one message,
  no advice about checkpoints (test_a_full_standard_output_is_one_message...)
- SIGTERM during the final write: every file written whole, then 143 with a message saying so
  (test_sigterm_during_the_final_write_leaves_every_file_whole)
- SIGINT during ``dem-warp specimen``: 130 with nothing written, or with every file whole if
  it came during the writes; never a crash (test_sigint_during_a_specimen_build_exits_130...)
- a full disk: the message names the file, and advises --resume only where a checkpoint is
  (test_a_full_disk_names_the_file_and_advises_resume_only_where_a_checkpoint_is)
- --debug shows the traceback for every command (test_debug_shows_the_traceback_of_every_command)
- ``run good.toml bad.toml``: the good scene's summary, then the bad one's failure, exit 1
  (test_several_scenes_each_report_their_own_end)
- a 255-byte specimen name is written (test_a_specimen_name_of_255_bytes_is_written)

Left as it is: a Ctrl-C in the first ~0.3 s, while Python itself imports numpy and h5py before
dem-warp's main runs, ends with Python's own KeyboardInterrupt traceback.
"""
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
def signalled_run(scene: Path, out: Path, signum: int) -> tuple[int, str, float]:
    """A run in a child process, sent ``signum`` 1 s after its specimen is written: (status,
    stderr, seconds from the signal to the end)."""
    proc = subprocess.Popen(CLI + ["run", str(scene), "--out", str(out), "--quiet"], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not (out / "specimen.h5").exists():
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.02)
    time.sleep(1.0)
    sent = time.time()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err, time.time() - sent


@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_ctrl_c_sigterm_and_sighup_write_a_checkpoint_and_resume_gives_the_same_files(tmp_path, signum, status):
    scene = scene_file(tmp_path, SLOW.replace("checkpoint_every = 2", "checkpoint_every = 0\nplots = false"))
    assert cli("run", scene, "--out", tmp_path / "whole", "--quiet")[0] == 0
    out = tmp_path / "cut"
    got, err, _ = signalled_run(scene, out, signum)
    assert got == status and signal.Signals(signum).name in err, err
    assert "checkpoint written" in err and "--resume" in err and "Traceback" not in err
    assert (out / "checkpoint.h5").exists() and not list(out.glob(".*.tmp-*")) and not (out / ".dem-warp.lock").exists()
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


# the 30 breaks of a red-team pass at 4ab068f, each a case (the module docstring lists them) --------
BASE = QUICK.replace("strain_rate = 20.0", "strain_rate = 40.0").replace("max_strain = 0.004", "max_strain = 0.0015")
OUTPUT_NAMES = ["result.h5", "curve.csv", "specimen.h5", "checkpoint.h5", "cracks.vtu", "cracks.pvd",
                "cracks_0001.vtu", "snapshot.pvd", "snapshot_0001.vtu", "stress_strain.png", "volumetric.svg",
                "damage.pdf", "view_damage.png", "view_phases.png", "view_damage.gif", "variant.json"]
# a user's files named like every output: same stems, same suffixes, temporaries' and staging's look
LOOKALIKES = (["damage.toml", "damage.xlsx", "stress_strain.docx", "view_lab_photo.png", "big_download.part",
               "dataset.part", ".dataset.part.tmp-1", ".result.h5.tmp-1", ".dem-warp-new.txt", "result.h5.bak",
               "curve.csv~", "checkpoint_old.h5", "cracks_final.vtu"]
              + [f"my_{n}" for n in OUTPUT_NAMES] + [f"{n}.orig" for n in OUTPUT_NAMES])


def user_files(folder: Path, names) -> dict:
    """Writes a user's files into ``folder``: {name: bytes}."""
    made = {}
    for n in names:
        made[n] = f"the user's own {n}\n".encode()
        (folder / n).write_bytes(made[n])
    return made


def unchanged(folder: Path, made: dict) -> bool:
    return all((folder / n).is_file() and (folder / n).read_bytes() == b for n, b in made.items())


def test_user_files_named_like_every_output_survive_overwrite_and_resume(tmp_path):
    """--overwrite and --resume touch only what the folder's manifest says a run wrote: a user's
    files named like outputs (and the scene itself, named damage.toml) stay byte for byte."""
    from dem_warp.apps.job import run_scene
    from dem_warp.scene.schema import load_scene
    out = tmp_path / "out"
    scene = scene_file(tmp_path, BASE.replace("checkpoint_every = 0", "checkpoint_every = 1"))
    assert run_scene(load_scene(scene)[0], out, progress=False, stop_after_points=3)["stopped_early"]
    (out / "damage.toml").write_text(scene.read_text())
    made = user_files(out, LOOKALIKES[1:] + ["stress_strain.png"])   # plots = false: never a run's
    made["damage.toml"] = (out / "damage.toml").read_bytes()
    kept = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    status, _, err = cli("run", "damage.toml", "--out", ".", "--overwrite", "--quiet", cwd=out)
    assert status == 1 and "also holds" in err and "Traceback" not in err, err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == kept
    status, _, err = cli("run", "damage.toml", "--out", ".", "--resume", "--quiet", cwd=out)
    assert status == 0, err
    assert unchanged(out, made) and (out / "result.h5").exists() and not (out / ".dem-warp.lock").exists()


def test_a_user_file_with_an_output_name_is_not_replaced_and_a_changed_output_is_not_the_runs(tmp_path):
    scene = scene_file(tmp_path, BASE)
    out = tmp_path / "out"
    assert cli("run", scene, "--out", out, "--quiet")[0] == 0           # plots = false: no stress_strain.png
    made = user_files(out, ["stress_strain.png", "view_damage.png"])
    status, _, err = cli("run", scene, "--out", out, "--quiet", "--overwrite")
    assert status == 1 and "stress_strain.png" in err and "view_damage.png" in err
    assert unchanged(out, made)
    (out / "stress_strain.png").unlink()
    (out / "view_damage.png").unlink()
    with h5py.File(out / "result.h5", "a") as f:        # the user edits the result: it is theirs now
        f.attrs["my_note"] = "checked by hand"
    edited = (out / "result.h5").read_bytes()
    status, _, err = cli("run", scene, "--out", out, "--quiet", "--overwrite")
    assert status == 1 and "result.h5" in err and "changed since" in err
    assert (out / "result.h5").read_bytes() == edited
    status, _, err = cli("view", out)
    assert status == 0, err
    status, _, err = cli("plot", out / "result.h5")
    assert status == 0, err
    made = user_files(out, ["stress_strain.png"])          # replaces a picture dem-warp drew...
    status, _, err = cli("plot", out / "result.h5")
    assert status == 1 and "stress_strain.png" in err and "--overwrite" in err and unchanged(out, made)
    assert cli("plot", out / "result.h5", "--overwrite")[0] == 0        # ...and a user's only when told


def test_the_lock_is_held_from_before_the_build_so_a_second_run_is_refused(tmp_path):
    """The emptiness check comes after the lock: a run still building its specimen holds it."""
    slow = BASE.replace("size = 0.006", "size = 0.014")
    out = tmp_path / "c7"
    first = subprocess.Popen(CLI + ["run", str(scene_file(tmp_path, slow, "big.toml")), "--out", str(out), "--quiet"],
                             env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        while not (out / ".dem-warp.lock").exists():
            assert first.poll() is None, first.stderr.read()
            time.sleep(0.01)
        assert not (out / "specimen.h5").exists()           # still building
        for flags in ([], ["--overwrite"]):
            status, _, err = cli("run", scene_file(tmp_path, BASE), "--out", out, "--quiet", *flags)
            assert status == 1 and "busy" in err, err
    finally:
        first.wait(timeout=600)
    assert first.returncode == 0
    assert "size = 0.014" in read_result(out / "result.h5")["scene"]


def test_a_staging_folder_that_is_a_link_is_never_followed(tmp_path):
    scene = scene_file(tmp_path, BASE)
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    assert cli("run", scene, "--out", out, "--quiet")[0] == 0
    elsewhere.mkdir()
    made = user_files(elsewhere, ["result.h5", "thesis.pdf"])
    (out / ".dem-warp-new").symlink_to(elsewhere)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    for flags in (["--overwrite"], ["--resume"]):
        status, _, err = cli("run", scene, "--out", out, "--quiet", *flags)
        assert status == 1 and "Traceback" not in err, err
    assert sorted(p.name for p in elsewhere.iterdir()) == sorted(made) and unchanged(elsewhere, made)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


@pytest.mark.parametrize("option, name", [("--slice-png", "mypic.png"), ("--volume-out", "myvol.npy"),
                                          ("--vtk", "user.vtp")])
def test_specimen_side_outputs_never_replace_an_existing_file(tmp_path, option, name):
    made = user_files(tmp_path, [name])
    args = ["specimen", "--size", "0.004", "--rmin", "0.25e-3", "--rmax", "0.75e-3", "--mesostructure", "synthetic",
            "--voxel-size", "2e-4", option, tmp_path / name, "--out", tmp_path / "s.h5"]
    status, _, err = cli(*args)
    assert status == 1 and name in err and "--overwrite" in err and "Traceback" not in err, err
    assert unchanged(tmp_path, made) and not (tmp_path / "s.h5").exists()
    assert cli(*args, "--overwrite")[0] == 0 and (tmp_path / name).read_bytes() != made[name]


def limited(script: str, *, fsize: int | None = None, address_space: int | None = None) -> subprocess.CompletedProcess:
    """``script`` (Python, with ``main`` imported) in a child under a file-size or address-space limit."""
    head = "import resource, sys\n"
    if fsize is not None:
        head += f"resource.setrlimit(resource.RLIMIT_FSIZE, ({fsize}, {fsize}))\n"
    if address_space is not None:
        head += f"resource.setrlimit(resource.RLIMIT_AS, ({address_space}, {address_space}))\n"
    head += "from dem_warp.apps.cli import main\n"
    return subprocess.run([sys.executable, "-c", head + script], env=ENV, capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("target", ["yade", "liggghts", "dem-warp"])
def test_a_conversion_that_cannot_be_written_whole_leaves_no_file_and_keeps_the_old_one(tmp_path, target):
    from dem_warp.specimen.build import small_cube
    small_cube().save(tmp_path / "s.h5")
    out = tmp_path / f"out.{ {'yade': 'txt', 'liggghts': 'data', 'dem-warp': 'h5'}[target] }"
    call = f"sys.exit(main(['convert', {str(tmp_path / 's.h5')!r}, {str(out)!r}, '--to', {target!r}, '--overwrite']))"
    p = limited(call, fsize=6000)
    assert p.returncode == 1 and "file size limit" in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert not out.exists() and not list(tmp_path.glob(".*tmp*"))
    out.write_bytes(b"an older conversion")
    assert limited(call, fsize=6000).returncode == 1
    assert out.read_bytes() == b"an older conversion" and not list(tmp_path.glob(".*tmp*"))


def damaged_result(tmp_path, damage: str) -> Path:
    """A run folder whose result.h5 has one defect (its name says which)."""
    folder = tmp_path / damage.replace("/", "_").replace(" ", "_")
    if not (tmp_path / "good" / "result.h5").exists():
        assert cli("run", scene_file(tmp_path, BASE), "--out", tmp_path / "good", "--quiet")[0] == 0
    folder.mkdir()
    path = folder / "result.h5"
    path.write_bytes((tmp_path / "good" / "result.h5").read_bytes())
    with h5py.File(path, "a") as f:
        if damage == "2-D center":
            del f["spheres/center"]
            f["spheres/center"] = np.zeros((len(f["spheres/radius"]), 2))
        elif damage == "empty curve":
            for k in list(f["curve"]):
                del f[f"curve/{k}"]
                f[f"curve/{k}"] = np.zeros(0)
        elif damage == "string column":
            del f["curve/axial_stress"]
            f["curve/axial_stress"] = np.array([b"x"] * len(f["curve/step"]))
        elif damage == "no n_spheres":
            del f.attrs["n_spheres"]
        else:
            del f[damage]
    return folder


@pytest.mark.parametrize("damage, named, needed_by", [
    ("spheres/damage", "spheres/damage", "info plot view"), ("cracks", "cracks", "view"),
    ("2-D center", "spheres/center", "info plot view"), ("empty curve", "points", "info plot view"),
    ("curve/lateral_stress", "curve/lateral_stress", "info plot view"),
    ("string column", "curve/axial_stress", "info plot view"), ("no n_spheres", "n_spheres", "info plot view")])
def test_info_plot_and_view_name_what_a_damaged_result_lacks(tmp_path, damage, named, needed_by):
    """(a result without its cracks is summed up and plotted; only view, which draws them, refuses it)"""
    folder = damaged_result(tmp_path, damage)
    for args in (["info", folder / "result.h5"], ["plot", folder / "result.h5"], ["view", folder]):
        status, _, err = cli(*args)
        assert "Traceback" not in err, (args[0], err)
        if args[0] in needed_by:
            assert status == 1 and named in err, (args[0], err)
        else:
            assert status == 0, (args[0], err)


# one message per bad input; {t} is the test's folder, the others files made for the case
BAD_INPUTS = [
    (["convert", "{zero_atoms}", "{t}/o.h5"], 1, "holds no sphere (0 atoms)"),
    (["convert", "{nan_centre}", "{t}/o.h5"], 1, "centres must be finite"),
    (["convert", "{negative_radius}", "{t}/o.h5"], 1, "radius"),
    (["convert", "{zero_radius}", "{t}/o.h5"], 1, "radius"),
    (["convert", "{inf_radius}", "{t}/o.data"], 1, "radius"),
    (["convert", "{good}", "{t}/o.data", "--density", "nan"], 2, "--density"),
    (["convert", "{good}", "{t}/o.data", "--density", "-5"], 2, "--density"),
    (["identify", "--specimen", "{good}", "--tensile", "nan"], 2, "--tensile"),
    (["identify", "--specimen", "{good}", "--poisson", "0.7"], 2, "--poisson"),
    (["run", "{base}", "--quiet", "--set", "protocol.strain_rate.x=1"], 1, "protocol.strain_rate"),
    (["run", "{base}", "--quiet", "--set", "protocol.strain_rate=2.0\n[extra]\nx = 1"], 1, "one line"),
    (["run", "{base}", "--quiet", "--set", "protocol={{kind = 'hydrostatic'}}"], 1, "SECTION.KEY=VALUE"),
    (["run", "", "--quiet"], 1, "empty"),
    (["run", "{deep}", "--quiet"], 1, "nested"),
    (["run", "/dev/zero", "--quiet"], 1, "not a regular file"),
    (["run", "{base}", "--quiet", "--out", "{t}/o", "--set", "specimen.height=1e-9"], 1, "height"),
    (["run", "{base}", "--quiet", "--out", "{t}/o", "--set", "output.record_every=1e23"], 1, "record_every"),
    (["sweep", "{grid_text}", "--out", "{t}/sw"], 1, "grid"),
    (["sweep", "{variants_numbers}", "--out", "{t}/sw"], 1, "variants"),
    (["sweep", "{scene_number}", "--out", "{t}/sw"], 1, "scene"),
    (["specimen", "--mesh", "{t}/nope.msh", "--out", "{t}/s.h5"], 1, "nope.msh"),
    (["specimen", "--mesh", "{junk_mesh}", "--out", "{t}/s.h5"], 1, "junk.msh"),
    (["specimen", "--size", "0.004", "--rmin", "0.25e-3", "--rmax", "0.75e-3", "--out", "{t}/" + "n" * 253 + ".h5"],
     1, "too long"),
]


def bad_input_files(t: Path) -> dict:
    from dem_warp.specimen.build import small_cube
    small_cube().save(t / "good.h5")
    files = {"t": t, "good": t / "good.h5", "base": scene_file(t, BASE)}
    texts = {"zero_atoms.data": "LIGGGHTS data\n\n0 atoms\n1 atom types\n\nAtoms\n\n",
             "nan_centre.txt": "0 0 0 1e-3\nnan 0 0 1e-3\n", "negative_radius.txt": "0 0 0 1e-3\n0.01 0 0 -1e-3\n",
             "zero_radius.txt": "0 0 0 0\n", "inf_radius.txt": "0 0 0 inf\n",
             "deep.toml": "x = " + "[" * 100_000 + "]" * 100_000 + "\n",
             "grid_text.toml": f'[sweep]\nscene = "{files["base"]}"\ngrid = "abc"\n',
             "variants_numbers.toml": f'[sweep]\nscene = "{files["base"]}"\nvariants = [1, 2]\n',
             "scene_number.toml": '[sweep]\nscene = 5\n[sweep.grid]\n"protocol.strain_rate" = [10.0]\n',
             "junk.msh": "$MeshFormat\nthis is not a mesh\n"}
    for name, text in texts.items():
        (t / name).write_text(text)
        files[name.split(".")[0].replace("junk", "junk_mesh")] = t / name
    return files


@pytest.mark.parametrize("args, status, message", BAD_INPUTS, ids=[" ".join(a)[:60] for a, _, _ in BAD_INPUTS])
def test_every_bad_input_is_one_message_and_writes_nothing(tmp_path, args, status, message):
    files = bad_input_files(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    got, out, err = cli(*[a.format(**files) for a in args], cwd=tmp_path)
    assert got == status and message in err and "Traceback" not in err, err[-3000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == before      # nothing written, not even a folder
    assert "spheres" not in out                                      # nothing ran


@pytest.mark.parametrize("limit_gib", [0.9, 1.2, 1.6])
def test_an_address_space_limit_too_small_is_refused_at_the_start(tmp_path, limit_gib):
    scene = scene_file(tmp_path, BASE)
    p = limited(f"sys.exit(main(['run', {str(scene)!r}, '--quiet', '--out', {str(tmp_path / 'o')!r}]))",
                address_space=int(limit_gib * 2**30))
    assert p.returncode == 1 and "address-space limit" in p.stderr and "ulimit -v" in p.stderr, p.stderr[-2000:]
    assert not (tmp_path / "o").exists()


def test_the_stop_rules_end_a_run_at_the_same_step_whatever_record_every_is(tmp_path):
    """Seating and the strain limit are judged between curve points: a curve point every 20,000
    steps or 10^9 steps (one point at the end) ends the 2,278-step test at its step all the same."""
    steps = {}
    for every in (200, 20_000, 10**9):
        out = tmp_path / f"every{every}"
        status, _, err = cli("run", scene_file(tmp_path, BASE), "--out", out, "--quiet",
                             "--set", f"output.record_every={every}")
        assert status == 0, err
        steps[every] = int(read_result(out / "result.h5")["attrs"]["steps"])
    assert steps[20_000] == steps[10**9] == steps[200], steps


@pytest.mark.slow
def test_a_run_with_sparse_curve_points_still_stops_on_sigterm_with_its_checkpoint(tmp_path):
    scene = scene_file(tmp_path, SLOW.replace("record_every = 200", "record_every = 1000000000")
                       .replace("checkpoint_every = 2", "checkpoint_every = 0\nplots = false"))
    out = tmp_path / "out"
    status, err, took = signalled_run(scene, out, signal.SIGTERM)
    assert status == 143 and "checkpoint written" in err, err
    assert took < 10.0 and (out / "checkpoint.h5").exists() and not (out / ".dem-warp.lock").exists()
    assert cli("run", scene, "--out", out, "--quiet", "--resume")[0] == 0 and (out / "result.h5").exists()


def test_gmsh_leaves_the_signal_handlers_of_the_process_in_place():
    """gmsh's first initialize in a process sets SIGTERM, SIGHUP and SIGPIPE to their defaults: a
    SIGTERM after the mesh would kill a run without its checkpoint (so: a fresh process)."""
    script = ("import os, signal, sys, time\n"
              "caught = []\n"
              "for s in (signal.SIGTERM, signal.SIGHUP):\n"
              "    signal.signal(s, lambda signum, frame: caught.append(signum))\n"
              "signal.signal(signal.SIGPIPE, signal.SIG_IGN)\n"
              "from dem_warp.specimen.mesh import box_mesh\n"
              "box_mesh((0.004, 0.004, 0.004), edge=2e-3)\n"
              "os.kill(os.getpid(), signal.SIGTERM)\n"
              "os.kill(os.getpid(), signal.SIGHUP)\n"
              "time.sleep(0.05)\n"
              "print(caught, signal.getsignal(signal.SIGPIPE) == signal.SIG_IGN)\n")
    p = subprocess.run([sys.executable, "-c", script], env=ENV, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.split() == [f"[{signal.SIGTERM},", f"{signal.SIGHUP}]", "True"], \
        (p.returncode, p.stdout, p.stderr)


def test_a_closed_pipe_does_not_end_a_run_nor_info(tmp_path):
    """``dem-warp run s.toml | head -1`` and ``dem-warp info r.h5 | head -1``: the reader left
    before the first line; the command does its work and exits 0, with no message."""
    scene = scene_file(tmp_path, BASE)
    for args in (["run", str(scene), "--out", str(tmp_path / "out")], ["info", str(tmp_path / "out" / "result.h5")]):
        proc = subprocess.Popen(CLI + args, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdout.close()
        err = proc.stderr.read().decode()
        proc.wait(timeout=600)
        assert proc.returncode == 0 and "Broken pipe" not in err and "Traceback" not in err, err
    assert (tmp_path / "out" / "result.h5").exists() and not (tmp_path / "out" / ".dem-warp.lock").exists()


def test_a_full_standard_output_is_one_message_with_no_advice_about_checkpoints(tmp_path):
    from dem_warp.specimen.build import small_cube
    small_cube().save(tmp_path / "s.h5")
    with open("/dev/full", "w") as full:
        p = subprocess.run(CLI + ["info", str(tmp_path / "s.h5")], env=ENV, stdout=full, stderr=subprocess.PIPE,
                           text=True, timeout=120)
    assert p.returncode == 1 and "standard output" in p.stderr and "No space left" in p.stderr, p.stderr
    assert "checkpoint" not in p.stderr and "--resume" not in p.stderr and "Traceback" not in p.stderr


def test_a_full_disk_names_the_file_and_advises_resume_only_where_a_checkpoint_is(tmp_path):
    scene = scene_file(tmp_path, BASE)
    out = tmp_path / "out"
    p = limited(f"sys.exit(main(['run', {str(scene)!r}, '--out', {str(out)!r}, '--quiet']))", fsize=30000)
    last = p.stderr.strip().splitlines()[-1]
    assert p.returncode == 1 and str(out) in last and "nothing of it was kept" in last, p.stderr[-2000:]
    assert "--resume" not in last and not (out / "checkpoint.h5").exists() and not (out / ".dem-warp.lock").exists()


def test_sigterm_during_the_final_write_leaves_every_file_whole(tmp_path):
    """The signal comes while the end files are written: they are written whole (result.h5 and
    curve.csv both), then the command says so and exits 143; no temporary, no lock."""
    scene = scene_file(tmp_path, BASE)
    out = tmp_path / "out"
    p = limited("import os, signal\n"
                "from dem_warp.apps import job\n"
                "finish = job.SceneOutput.finish\n"
                "def finish_hit(self, summary):\n"
                "    os.kill(os.getpid(), signal.SIGTERM)\n"
                "    return finish(self, summary)\n"
                "job.SceneOutput.finish = finish_hit\n"
                f"sys.exit(main(['run', {str(scene)!r}, '--out', {str(out)!r}, '--quiet']))\n")
    assert p.returncode == 143 and "SIGTERM" in p.stderr and "files are written" in p.stderr, p.stderr[-2000:]
    written = json.loads((out / ".dem-warp-files.json").read_text())["files"]
    assert {"result.h5", "curve.csv", "specimen.h5"} <= set(written) and all((out / n).is_file() for n in written)
    assert not list(out.glob(".*.tmp-*")) and not (out / ".dem-warp.lock").exists()
    read_result(out / "result.h5")


def loaded(proc, library: str) -> bool:
    """Whether the child process has mapped ``library`` (Linux): how a test knows the command's
    work is under way (a signal in Python's own start-up gives Python's KeyboardInterrupt)."""
    try:
        return library in Path(f"/proc/{proc.pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc to see the build under way")
@pytest.mark.parametrize("after", [0.0, 0.5, 1.5])
def test_sigint_during_a_specimen_build_exits_130_with_nothing_written(tmp_path, after):
    from dem_warp.specimen.files import Specimen
    out = tmp_path / "s.h5"
    proc = subprocess.Popen(CLI + ["specimen", "--size", "0.012", "--rmin", "0.25e-3", "--rmax", "0.75e-3",
                                   "--vtk", str(tmp_path / "s.vtu"), "--out", str(out)],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not loaded(proc, "gmsh"):            # meshing: the build has begun
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.01)
    time.sleep(after)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    # -SIGINT: it came after the command's end, as Python shut down (a shell shows 130 too)
    assert proc.returncode in (0, 130, -signal.SIGINT) and "Traceback" not in err, (proc.returncode, err)
    written = out.exists(), (tmp_path / "s.vtu").exists()
    if proc.returncode == 130 and "files are written" not in err:     # stopped during the build
        assert "SIGINT" in err and written == (False, False), err
    else:                              # it came while the files were written: all of them are whole
        assert written == (True, True), err
        Specimen.load(out)
    assert not list(tmp_path.glob(".*tmp*"))


def test_a_lock_of_another_host_or_not_a_lock_needs_force_unlock(tmp_path):
    scene = scene_file(tmp_path, BASE)
    for k, text in enumerate([json.dumps({"pid": 1, "host": "another-host", "started": "2026-01-01 00:00:00"}),
                              "[1, 2]", "\x00\xff" * 10]):
        out = tmp_path / f"out{k}"
        out.mkdir()
        (out / ".dem-warp.lock").write_text(text)
        status, _, err = cli("run", scene, "--out", out, "--quiet")
        assert status == 1 and "--force-unlock" in err and "Traceback" not in err, err
        assert (out / ".dem-warp.lock").read_text() == text and not (out / "result.h5").exists()
        status, _, err = cli("run", scene, "--out", out, "--quiet", "--force-unlock")
        assert status == 0 and "--force-unlock" in err, err
        assert (out / "result.h5").exists() and not (out / ".dem-warp.lock").exists()


def test_debug_shows_the_traceback_of_every_command(tmp_path):
    (tmp_path / "bad.txt").write_text("0 0 0 -1\n")
    files = bad_input_files(tmp_path)
    for args in (["convert", tmp_path / "bad.txt", tmp_path / "o.h5"], ["info", tmp_path / "bad.txt"],
                 ["sweep", files["grid_text"]], ["specimen", "--mesh", files["junk_mesh"], "--out", tmp_path / "s.h5"]):
        status, _, err = cli(*args)
        assert status == 1 and "Traceback" not in err, (args, err)
        status, _, err = cli("--debug", *args)
        assert status == 1 and "Traceback" in err, (args, err)


def test_several_scenes_each_report_their_own_end(tmp_path):
    good = scene_file(tmp_path, BASE, "good.toml")
    bad = scene_file(tmp_path, BASE + "\n[solver]\ntime_step = 1e-5\n", "bad.toml")
    status, out, err = cli("run", good, bad, "--out", tmp_path / "runs", "--quiet")
    assert status == 1 and "Traceback" not in err, err
    assert "379 spheres" in out and "files:" in out                    # the good scene's summary
    assert "bad: FAILED" in err and ("diverg" in err or "non-finite" in err), err
    runs = tmp_path / "runs"
    assert (runs / "good" / "result.h5").exists() and not (runs / "bad" / "result.h5").exists()


def test_a_specimen_name_of_255_bytes_is_written(tmp_path):
    """(one of 256 bytes is refused before the build: BAD_INPUTS)"""
    args = ["specimen", "--size", "0.004", "--rmin", "0.25e-3", "--rmax", "0.75e-3", "--out"]
    name = "n" * 252 + ".h5"
    status, _, err = cli(*args, tmp_path / name)
    assert status == 0 and (tmp_path / name).exists() and not list(tmp_path.glob(".*tmp*")), err
