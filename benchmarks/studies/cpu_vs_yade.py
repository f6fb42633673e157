"""dem-warp against YADE's CpmMat on one CPU core, same spheres and links per sphere.

    python -m benchmarks.studies.cpu_vs_yade --sizes 1000 4000 16000 --steps 500 --repeats 3

Each code runs ``--repeats`` times, the two in turn, and the best of each is kept: on a shared
host a single pair of runs moves the ratio by 10-25 %.

Needs Debian's ``yade`` on PATH (a peer for comparison only; nothing of it is used by dem-warp).
Warp's CPU backend runs kernels on one thread; YADE is run with ``-j1``.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.harness import build, measure  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3, help="runs of each code, in turn; the best is kept")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    if shutil.which("yade") is None:
        sys.exit("yade is not on PATH: apt-get install yade (Debian) to run the peer.")
    rows = []
    print(f"{'N':>8} {'links/sph dw':>12} {'links/sph yade':>14} {'dem-warp p-s/s':>15} {'yade p-s/s':>12} {'ratio':>6}")
    for n in args.sizes:
        model, _ = build(n, "cpu")
        ours_runs, peer_runs = [], []
        with tempfile.TemporaryDirectory() as tmp:
            pack = Path(tmp) / "pack.npz"
            np.savez(pack, centers=model.centers, radii=model.radii, interaction_radius=model.interaction_radius)
            out = Path(tmp) / "yade.json"
            for _ in range(args.repeats):
                ours_runs.append(measure(n, "cpu", args.steps))
                subprocess.run(["yade", "-j1", "-n", "-x", str(Path(__file__).parent / "yade_cpm.py"), str(pack),
                                str(args.steps), str(out)], check=True, capture_output=True)
                peer_runs.append(json.loads(out.read_text()))
        ours = max(ours_runs, key=lambda r: r["particle_steps_per_s"])
        peer = max(peer_runs, key=lambda r: r["particle_steps_per_s"])
        row = {"n_spheres": n, "dem_warp": ours, "yade": peer,
               "ratio": ours["particle_steps_per_s"] / peer["particle_steps_per_s"],
               "dem_warp_runs": [r["particle_steps_per_s"] for r in ours_runs],
               "yade_runs": [r["particle_steps_per_s"] for r in peer_runs]}
        rows.append(row)
        print(f"{ours['n_spheres']:>8} {ours['links_per_sphere']:>12.2f} {peer['links_per_sphere']:>14.2f} "
              f"{ours['particle_steps_per_s']:>15.3e} {peer['particle_steps_per_s']:>12.3e} {row['ratio']:>6.2f}",
              flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
