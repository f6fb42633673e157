"""A sweep of 16 variants: one process after the other against a dask LocalCluster.

    python benchmarks/sweep_speed.py [--workers N] [--json FILE]

The variants (grid of strain rate x T x damping) are simple compressions of the 392-sphere test
cube to 1.2 % strain (past the peak). Both runs start from the same warm kernel cache; the
parallel one includes starting the cluster. The peaks of both runs are compared: the same tasks
on the same device must agree to the last bit.
"""
from __future__ import annotations
__import__("_checkout")  # this checkout's dem_warp before an installed copy (benchmarks/_checkout.py)

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from dem_warp.specimen.build import small_cube
from dem_warp.apps.sweep import run_serial, run_sweep, variants_of

GRID = {"protocol.strain_rate": [20.0, 40.0], "materials.mortar.tensile_strength": [6e6, 7e6, 8e6, 9e6],
        "solver.damping": [0.2, 0.4]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        small_cube().save(tmp / "cube.h5")
        base = {"specimen": {"file": str(tmp / "cube.h5")},
                "protocol": {"kind": "uniaxial_compression", "max_strain": 0.012, "peak_drop": 0.0},
                "output": {"record_every": 200, "plots": False, "checkpoint_every": 0}}
        tasks = variants_of(GRID)
        run_serial(base, tasks[:1], tmp / "warm", device="cpu")       # kernels compiled once, for both
        t = time.perf_counter()
        serial = run_serial(base, tasks, tmp / "serial", device="cpu")
        t_serial = time.perf_counter() - t
        from distributed import LocalCluster
        t = time.perf_counter()
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None)
        t_start = time.perf_counter() - t
        try:
            parallel = run_sweep(base, tasks, tmp / "parallel", scheduler=cluster.scheduler_address, device="cpu")
        finally:
            cluster.close()
        t_parallel = time.perf_counter() - t
    same = all(a["peak_axial_stress"] == b["peak_axial_stress"] for a, b in zip(serial, parallel))
    task_s = float(np.sum([r["wall_time_s"] for r in serial]))
    print(f"{'mode':<28} {'tasks':>5} {'wall s':>8} {'speed-up':>8}")
    print(f"{'one process, serial':<28} {len(tasks):>5} {t_serial:>8.1f} {1.0:>8.2f}")
    print(f"{f'LocalCluster, {args.workers} workers':<28} {len(tasks):>5} {t_parallel:>8.1f} "
          f"{t_serial / t_parallel:>8.2f}")
    print(f"{'  of which starting it':<28} {'':>5} {t_start:>8.1f}")
    print(f"{'  the tasks on it':<28} {len(tasks):>5} {t_parallel - t_start:>8.1f} "
          f"{t_serial / (t_parallel - t_start):>8.2f}")
    print(f"sum of the tasks' own run times (serial): {task_s:.1f} s; peaks identical in both: {same}")
    if args.json:
        args.json.write_text(json.dumps({"tasks": len(tasks), "workers": args.workers, "serial_s": t_serial,
                                         "parallel_s": t_parallel, "cluster_start_s": t_start,
                                         "speedup": t_serial / t_parallel,
                                         "peaks_identical": same}, indent=1))


if __name__ == "__main__":
    main()
