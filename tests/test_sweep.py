"""Sweeps on dask.distributed: grid expansion, failures reported, finished tasks skipped."""
import json
import os

import numpy as np
import pytest

from helpers import SMALL_SCENE
from dem_warp.apps.cli import main
from dem_warp.scene.schema import SceneError
from dem_warp.apps.sweep import apply_overrides, load_sweep, run_sweep, variants_of

BASE = (SMALL_SCENE.replace("max_strain = 0.004", "max_strain = 0.002\npeak_drop = 0.0")
        .replace("checkpoint_every = 2", "checkpoint_every = 0\nplots = false"))


def test_grid_and_list_of_variants():
    tasks = variants_of({"protocol.strain_rate": [1.0, 2.0], "solver.damping": [0.2, 0.4]},
                        [{"protocol.kind": "uniaxial_tension"}])
    assert len(tasks) == 5 and tasks[0] == {"protocol.strain_rate": 1.0, "solver.damping": 0.2}
    data = apply_overrides({"protocol": {"kind": "hydrostatic"}}, {"materials.mortar.young": 1e10})
    assert data == {"protocol": {"kind": "hydrostatic"}, "materials": {"mortar": {"young": 1e10}}}
    with pytest.raises(SceneError, match="needs a"):
        variants_of(None, None)


def test_a_variant_with_a_bad_key_is_refused_before_anything_runs(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "s.toml").write_text('[sweep]\nscene = "base.toml"\n[sweep.grid]\n"protocol.strain_rat" = [1.0]\n')
    with pytest.raises(SceneError, match="did you mean 'strain_rate'"):
        load_sweep(tmp_path / "s.toml")
    (tmp_path / "t.toml").write_text('[sweep]\nscene = "base.toml"\n[sweep.grid]\n"protocol.strain_rate" = [1.0]\n')
    with pytest.raises(SystemExit, match="did you mean 'damping'"):      # --set is checked like the file
        main(["sweep", str(tmp_path / "t.toml"), "--out", str(tmp_path / "o"), "--set", "solver.dampin=0.1"])


def test_sweep_on_two_workers_reports_failures_and_skips_finished_tasks(tmp_path, capsys):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "s.toml").write_text('[sweep]\nscene = "base.toml"\n[sweep.grid]\n"protocol.strain_rate" = [20.0, 40.0]\n'
                                     '[[sweep.variants]]\n"specimen.file" = "missing.h5"\n')
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--workers", "2", "--device", "cpu"]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    assert "3 tasks, 1 failed" in printed
    # progress on stderr, a line per task; readable folders that say which variant they hold
    assert "[3/3 done, 0 running, 1 failed" in captured.err and "sweep: 3 tasks on 2 workers" in captured.err
    assert (out / "task000_rate=20s-1" / "variant.json").exists()
    assert json.loads((out / "task001_rate=40s-1" / "variant.json").read_text()) == {"protocol.strain_rate": 40.0}
    base, tasks, base_dir = load_sweep(tmp_path / "s.toml")
    import csv
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert [r["status"] for r in rows] == ["done", "done", "failed"]
    assert "does not exist" in rows[2]["error"]
    peaks = [float(r["peak_axial_stress_Pa"]) for r in rows[:2]]     # units in the header, as curve.csv's
    assert all(p > 10e6 for p in peaks)
    assert all(float(r["young_modulus_Pa"]) > 5e9 for r in rows[:2])
    assert "param:protocol.strain_rate_1/s" in rows[0]
    first = [os.path.getmtime(out / r["task"] / "result.h5") for r in rows[:2]]
    again = run_sweep(base, tasks, out, base_dir=base_dir, workers=2, device="cpu")
    assert [r["status"] for r in again] == ["done (skipped)", "done (skipped)", "failed"]
    assert [os.path.getmtime(out / r["task"] / "result.h5") for r in again[:2]] == first
    assert np.allclose([r["peak_axial_stress"] for r in again[:2]], peaks)
    import h5py
    with h5py.File(out / "sweep.h5") as f:
        assert f.attrs["format"] == "dem-warp-sweep" and len(f["task"]) == 3
        assert f["peak_axial_stress"].attrs["units"] == "Pa" and f["param:protocol.strain_rate"].attrs["units"] == "1/s"


def crash_first_attempt(base, overrides, out_dir, base_dir, device):
    """A task that kills its own worker process the first time it runs (a lost worker)."""
    from pathlib import Path
    from dem_warp.apps.sweep import run_task
    out = Path(out_dir)
    starts = out.parent / "starts.log"
    with open(starts, "a") as f:
        f.write(out.name + "\n")
    if overrides.get("protocol.strain_rate") == 40.0 and not (out.parent / "crashed").exists():
        (out.parent / "crashed").touch()
        os._exit(1)
    return run_task(base, overrides, out_dir, base_dir, device)


def test_a_lost_worker_costs_only_its_task_which_runs_again_elsewhere(tmp_path):
    import sys
    import tomllib
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])   # the workers cannot import tests/
    base = tomllib.loads(BASE)
    tasks = variants_of({"protocol.strain_rate": [20.0, 40.0, 60.0]})
    out = tmp_path / "out"
    rows = run_sweep(base, tasks, out, workers=2, device="cpu", task=crash_first_attempt)
    assert [r["status"] for r in rows] == ["done"] * 3, rows
    assert (out / "crashed").exists()
    starts = (out / "starts.log").read_text().split()
    killed = [name for name in starts if "rate=40s-1" in name]
    assert len(killed) == 2                       # the lost task, then its rerun
    assert len(starts) == 4                       # nobody else ran twice
    assert all(np.isfinite(r["peak_axial_stress"]) for r in rows)


def test_an_unreachable_scheduler_is_a_clear_error_and_nothing_is_lost(tmp_path):
    import tomllib
    out = tmp_path / "out"
    (out / "task000_kept").mkdir(parents=True)
    (out / "task000_kept" / "result.h5").write_bytes(b"finished earlier")
    with pytest.raises(SceneError, match="cannot reach the dask scheduler at 'tcp://127.0.0.1:9'"):
        run_sweep(tomllib.loads(BASE), [{}], out, scheduler="tcp://127.0.0.1:9", connect_timeout=2.0)
    assert (out / "task000_kept" / "result.h5").read_bytes() == b"finished earlier"


def test_a_sweep_on_a_device_this_host_lacks_is_refused_before_any_worker_starts(tmp_path):
    import tomllib
    with pytest.raises(SceneError, match="device 'cuda:64' does not exist here"):
        run_sweep(tomllib.loads(BASE), [{}], tmp_path / "out", device="cuda:64")
    assert not any((tmp_path / "out").iterdir())


def test_a_batched_sweep_gives_the_serial_sweeps_table_and_reports_failures(tmp_path, capsys):
    """`dem-warp sweep --batch`: the tasks stepped together give the peaks of the tasks run one
    after the other, bit for bit (CPU); a task that cannot start is a failed row."""
    import csv
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "s.toml").write_text('[sweep]\nscene = "base.toml"\n[sweep.grid]\n"protocol.strain_rate" = [20.0, 40.0]\n'
                                     '[[sweep.variants]]\n"protocol.kind" = "uniaxial_tension"\n'
                                     '[[sweep.variants]]\n"specimen.file" = "missing.h5"\n')
    assert main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "batched"), "--batch",
                 "--device", "cpu"]) == 0
    assert "4 tasks, 1 failed" in capsys.readouterr().out
    base, tasks, base_dir = load_sweep(tmp_path / "s.toml")
    from dem_warp.apps.sweep import run_serial
    serial = run_serial(base, tasks, tmp_path / "serial", base_dir=base_dir, device="cpu")
    rows = list(csv.DictReader(open(tmp_path / "batched" / "sweep.csv")))
    assert [r["status"] for r in rows] == ["done", "done", "done", "failed"]
    assert "does not exist" in rows[3]["error"]
    for r, s in zip(rows[:3], serial[:3]):
        assert float(r["peak_axial_stress_Pa"]) == s["peak_axial_stress"] and int(r["steps"]) == s["steps"]
    assert (tmp_path / "batched" / rows[2]["task"] / "variant.json").exists()


def test_ctrl_c_or_sigterm_stops_a_serial_sweep_instead_of_failing_one_task(tmp_path, monkeypatch):
    """A task stopped by a signal has written its checkpoint: the sweep stops (and resumes that
    task when run again) rather than recording a failure and going on to the next task."""
    import signal
    import tomllib
    import dem_warp.apps.job
    from dem_warp.apps.errors import Interrupted
    from dem_warp.apps.sweep import run_serial

    def stopped(scene, out_dir, **kw):
        raise Interrupted(signal.SIGTERM, out_dir, 100)
    monkeypatch.setattr(dem_warp.apps.job, "run_scene", stopped)
    with pytest.raises(Interrupted, match="SIGTERM"):
        run_serial(tomllib.loads(BASE), variants_of({"protocol.strain_rate": [20.0, 40.0]}), tmp_path / "out",
                   device="cpu")
    assert not (tmp_path / "out" / "task001_rate=40s-1").exists()


def test_a_real_scheduler_passes_the_probe_that_refuses_other_services():
    """A dask scheduler of today's distributed sends its handshake as soon as a client connects;
    the probe knows it from another protocol's bytes (test_safety: junk and a silent port)."""
    from distributed import LocalCluster
    from dem_warp.apps.sweep import probe_scheduler
    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        probe_scheduler(cluster.scheduler_address, timeout=5.0)
