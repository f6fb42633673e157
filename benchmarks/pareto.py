"""Speed against accuracy: wall time against the error of the curve, and the Pareto front.

    python benchmarks/pareto.py [--png pareto.png] [--json pareto.json]

Mortar (thesis Table 4) in simple compression on the 392-sphere Jerier cube (6 mm), varying the
strain rate, the time-step factor p and the damping. Reference: 2 /s, p = 0.25, damping 0.05 (the
slowest, smallest-step run affordable on one CPU core; float32 only, since no float64 state
exists). Errors: of the peak stress, and of the whole curve as the RMS difference of the axial
stress, sampled at 50 axial strains from 0 to 1.2 x the reference's strain at peak, over the
reference peak. Prints the table, marks the Pareto front (no other run is both faster and more
accurate in the curve norm).
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stability_map import run  # noqa: E402

from dem_warp.build import small_cube  # noqa: E402
from dem_warp.protocols import Protocol  # noqa: E402


def curve_error(c, ref, grid):
    s = np.interp(grid, c["axial_strain"], c["axial_stress"])
    r = np.interp(grid, ref["axial_strain"], ref["axial_stress"])
    return float(np.sqrt(np.mean((s - r) ** 2)) / ref["axial_stress"].max())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rates", type=float, nargs="+", default=[2.0, 5.0, 20.0, 80.0])
    ap.add_argument("--ps", type=float, nargs="+", default=[0.25, 0.5, 1.0])
    ap.add_argument("--dampings", type=float, nargs="+", default=[0.05, 0.2, 0.4])
    ap.add_argument("--png")
    ap.add_argument("--json")
    args = ap.parse_args()
    spec = small_cube()

    def one(rate, p, damping):
        t = time.perf_counter()
        outcome, c, _, sim = run(spec, Protocol(strain_rate=rate, max_strain=0.01, peak_drop=0.8), p, damping,
                                 record_every=max(20, int(1000 / rate)))
        return c, time.perf_counter() - t, sim.state.step, outcome
    ref, t_ref, n_ref, _ = one(2.0, 0.25, 0.05)
    i_peak = int(np.argmax(ref["axial_stress"]))
    grid = np.linspace(0.0, 1.2 * ref["axial_strain"][i_peak], 50)
    rows = []
    for rate, p, d in itertools.product(args.rates, args.ps, args.dampings):
        c, wall, steps, outcome = (ref, t_ref, n_ref, "stable") if (rate, p, d) == (2.0, 0.25, 0.05) else one(rate, p, d)
        rows.append({"strain_rate": rate, "p": p, "damping": d, "outcome": outcome, "wall_s": wall, "steps": steps,
                     "peak_error": float(abs(c["axial_stress"].max() / ref["axial_stress"].max() - 1.0)),
                     "curve_error": curve_error(c, ref, grid)})
        r = rows[-1]
        print(f"rate {rate:5.1f} /s p {p:4.2f} damping {d:4.2f}: {r['wall_s']:7.1f} s {steps:7d} steps, "
              f"peak error {r['peak_error']:.2e}, curve error {r['curve_error']:.2e}", flush=True)
    ok = [r for r in rows if r["outcome"] == "stable"]
    for r in ok:
        r["pareto"] = not any(o["wall_s"] < r["wall_s"] and o["curve_error"] < r["curve_error"] for o in ok)
    print("Pareto front (wall time, curve error):")
    for r in sorted((r for r in ok if r["pareto"]), key=lambda r: r["wall_s"]):
        print(f"   {r['wall_s']:7.1f} s  {r['curve_error']:.2e}  (rate {r['strain_rate']:g}, p {r['p']:g}, "
              f"damping {r['damping']:g})")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        for r in ok:
            ax.scatter(r["wall_s"], r["curve_error"], c="tab:red" if r["pareto"] else "tab:blue", s=25)
        front = sorted((r for r in ok if r["pareto"]), key=lambda r: r["wall_s"])
        ax.plot([r["wall_s"] for r in front], [r["curve_error"] for r in front], "r-")
        for r in front:
            ax.annotate(f"{r['strain_rate']:g}/s p{r['p']:g} d{r['damping']:g}", (r["wall_s"], r["curve_error"]),
                        fontsize=7, textcoords="offset points", xytext=(4, 4))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time on one CPU core (s)")
        ax.set_ylabel("RMS curve error / reference peak")
        ax.set_title("mortar, simple compression, 392 spheres: Pareto front in red")
        fig.tight_layout()
        fig.savefig(args.png, dpi=120)


if __name__ == "__main__":
    main()
