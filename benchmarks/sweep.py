"""A sweep of 16 variants: one process after the other against a dask LocalCluster.

    python -m benchmarks.sweep [--workers N]

The variants (grid of strain rate x T x damping) are simple compressions of the 392-sphere test
cube to 1.2 % strain (past the peak). Both runs start from the same warm kernel cache; the
parallel one includes starting the cluster. The peaks of both runs are compared: the same tasks
on the same device must agree to the last bit.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.harness import device_of, header, parser, record, table
from dem_warp.apps.sweep import run_serial, run_sweep, variants_of
from dem_warp.specimen.build import small_cube

COLUMNS = [("mode", "mode", ""), ("tasks", "tasks", ""), ("wall_s", "wall s", ".1f"), ("speedup", "speed-up", ".2f")]

GRID = {"protocol.strain_rate": [20.0, 40.0], "materials.mortar.tensile_strength": [6e6, 7e6, 8e6, 9e6],
        "solver.damping": [0.2, 0.4]}


def main(argv=None) -> None:
    ap = parser(__doc__, "sweep")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", type=Path, help="also write the summary here")
    args = ap.parse_args(argv)
    head = header(args, device_of(args))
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
    rows = [{"mode": "one process, serial", "tasks": len(tasks), "wall_s": t_serial, "speedup": 1.0},
            {"mode": f"LocalCluster, {args.workers} workers", "tasks": len(tasks), "wall_s": t_parallel,
             "speedup": t_serial / t_parallel},
            {"mode": "  of which starting it", "wall_s": t_start},
            {"mode": "  the tasks on it", "tasks": len(tasks), "wall_s": t_parallel - t_start,
             "speedup": t_serial / (t_parallel - t_start)}]
    print(table(rows, COLUMNS))
    print(f"sum of the tasks' own run times (serial): {task_s:.1f} s; peaks identical in both: {same}")
    if args.json:
        args.json.write_text(json.dumps({"tasks": len(tasks), "workers": args.workers, "serial_s": t_serial,
                                         "parallel_s": t_parallel, "cluster_start_s": t_start,
                                         "speedup": t_serial / t_parallel,
                                         "peaks_identical": same}, indent=1))
    record(args, head, rows, COLUMNS, about=__doc__.split("\n\n")[0], peaks_identical=same, task_s=task_s)


if __name__ == "__main__":
    main()
