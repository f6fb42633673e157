"""Sensitivity of mortar in tension and compression to the local parameters (thesis §4.1).

    python -m benchmarks.studies.sensitivity [--png sensitivity.png] [--json sensitivity.json]

On the 392-sphere Jerier cube, mortar of thesis Table 4 as the base: T, C0, zeta halved and
doubled, phi_i and phi_c at 3 and 12 degrees (base 6), and the number of iterations for the same
strain (strain rate 5, 20 and 80 /s). Prints the change of the peak, of the strain at peak and
of the mean post-peak slope against the base, for both tests.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from dem_warp.specimen.build import small_cube  # noqa: E402
from dem_warp.apps.identify import Tester  # noqa: E402
from dem_warp.scene.materials import MORTAR  # noqa: E402

CHANGES = [("tensile_strength", 0.5), ("tensile_strength", 2.0), ("cohesion", 0.5), ("cohesion", 2.0),
           ("softening", 0.5), ("softening", 2.0), ("internal_friction_angle", 0.5),
           ("internal_friction_angle", 2.0), ("contact_friction_angle", 0.5), ("contact_friction_angle", 2.0)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--png")
    ap.add_argument("--json")
    args = ap.parse_args()
    spec = small_cube()
    rows = []
    for test in ("tension", "compression"):
        tester = Tester(spec, "cube", strain_rate=20.0)
        base = tester.run(test, MORTAR)
        for field, factor in CHANGES:
            r = tester.run(test, MORTAR.with_(**{field: getattr(MORTAR, field) * factor}))
            rows.append({"test": test, "parameter": field, "factor": factor, **{
                k: r[k] / base[k] - 1.0 for k in ("peak", "strain_at_peak", "post_peak_slope")}})
        for rate in (5.0, 80.0):   # iterations for the same strain: 4x more and 4x fewer
            r = Tester(spec, "cube", strain_rate=rate).run(test, MORTAR)
            rows.append({"test": test, "parameter": "iterations", "factor": 20.0 / rate, **{
                k: r[k] / base[k] - 1.0 for k in ("peak", "strain_at_peak", "post_peak_slope")}})
        print(f"{test}: base peak {base['peak'] / 1e6:.2f} MPa at {base['strain_at_peak']:.2e}, "
              f"post-peak slope {base['post_peak_slope'] / 1e9:.1f} GPa")
    print(f"{'test':12s} {'parameter':26s} {'factor':>6s} {'peak':>8s} {'strain@peak':>12s} {'post-peak':>10s}")
    for r in rows:
        print(f"{r['test']:12s} {r['parameter']:26s} {r['factor']:6.2f} {100 * r['peak']:+7.1f}% "
              f"{100 * r['strain_at_peak']:+11.1f}% {100 * r['post_peak_slope']:+9.1f}%")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
        for ax, test in zip(axes, ("tension", "compression")):
            sel = [r for r in rows if r["test"] == test]
            labels = [f"{r['parameter'].replace('_', ' ')} x{r['factor']:g}" for r in sel]
            y = np.arange(len(sel))
            ax.barh(y - 0.2, [100 * r["peak"] for r in sel], 0.4, label="peak")
            ax.barh(y + 0.2, [100 * r["post_peak_slope"] for r in sel], 0.4, label="post-peak slope")
            ax.set_yticks(y, labels, fontsize=7)
            ax.axvline(0, color="0.5", lw=0.8)
            ax.set_title(f"mortar, {test}: change against Table 4 (%)")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.png, dpi=120)


if __name__ == "__main__":
    main()
