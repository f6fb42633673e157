"""The share of interface links against the sphere size.

The share of interface links against the sphere size, at one mesostructure (docs/THESIS.md,
"Resolution").

    python -m benchmarks.studies.interface_links [--edge 0.013] [--sizes coarse fine large million] [--json rows.json]

The concrete's compression peak grows with resolution (+25, +9, +8 % from the coarse to the
million-sphere cube) where the mortar's settles. The synthetic mesostructure is the same at
every size (thesis.py's voxels, 52 um from the fine cube on), so what changes is how many links
cross an aggregate's surface: one layer of spheres thick, its share of all links should fall
as the mean radius. This builds cubes of one edge at thesis.py's sphere sizes and prints the
link repartition (MODEL.md §2) and that share over the mean radius.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from benchmarks.studies import thesis


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--edge", type=float, default=0.013, help="m; a whole number of the fine voxel (52 um)")
    ap.add_argument("--sizes", nargs="+", default=list(thesis.SIZES), choices=list(thesis.SIZES))
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rows = []
    print("| size | spheres | mean R (mm) | mortar-aggregate | same aggregate | mortar-mortar | "
          "mortar-aggregate / mean R (1/mm) | build (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for size in args.sizes:
        t = time.perf_counter()
        spec, rep = thesis.concrete_cube(size, args.edge)
        rep_links = rep["link_repartition"]
        r_mean = float(spec.radius.mean())
        row = {"size": size, "edge": args.edge, "n_spheres": int(len(spec.radius)), "r_mean": r_mean,
               "link_repartition": rep_links, "build_s": time.perf_counter() - t}
        rows.append(row)
        print(f"| {size} | {row['n_spheres']:,} | {1e3 * r_mean:.3f} | {100 * rep_links['mortar-aggregate']:.1f} % | "
              f"{100 * rep_links['aggregate-aggregate same']:.1f} % | {100 * rep_links['mortar-mortar']:.1f} % | "
              f"{rep_links['mortar-aggregate'] / (1e3 * r_mean):.3f} | {row['build_s']:.0f} |", flush=True)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
