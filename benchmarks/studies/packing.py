"""Numerical specimens: the thesis-like cube, the finer cube and the speed at 1e6 spheres.

    python -m benchmarks.studies.packing [--million]

Prints one row per specimen: spheres, solid fraction (whole, interior), largest overlap over
the smaller radius, fabric deviator norm, links per sphere, packing time (mesh included) and,
with a synthetic mesostructure, the voxel and sphere phase fractions.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from dem_warp.specimen.build import build_specimen  # noqa: E402

R_MIN, R_MAX = 0.369e-3, 1.108e-3


def row(name, size, scale, mesostructure, voxel):
    t = time.perf_counter()
    spec, rep = build_specimen("box", size, r_min=R_MIN * scale, r_max=R_MAX * scale, mesostructure=mesostructure,
                               voxel_size=voxel)
    total = time.perf_counter() - t
    out = {"name": name, "n": rep["n_spheres"], "solid": rep["solid_fraction"],
           "interior": rep["interior_solid_fraction"], "overlap": rep["largest_overlap"],
           "fabric_dev": rep["fabric_deviator_norm"], "links_per_sphere": rep["links_per_sphere"],
           "pack_s": rep["seconds"], "total_s": total, "spheres_per_s": rep["spheres_per_second"]}
    for key in ("voxel_fractions", "sphere_fractions", "link_repartition"):
        if key in rep:
            out[key] = rep[key]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--million", action="store_true", help="also pack about 1e6 spheres (no mesostructure)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rows = [row("thesis cube 2.5 cm", 0.025, 1.0, "synthetic", 1e-4),
            row("finer cube 2.5 cm", 0.025, 0.51, "synthetic", 5.2e-5)]
    if args.million:
        rows.append(row("cube 1e6 spheres", 0.025 * (1.05e6 / 7117) ** (1 / 3), 1.0, None, 0))
    print(f"{'specimen':<20} {'N':>9} {'solid':>6} {'inter.':>6} {'overlap':>8} {'fab.dev':>8} {'links':>6} "
          f"{'pack s':>7} {'sph/s':>8} {'vox agg/pore %':>15} {'sph agg/pore %':>15}")
    for r in rows:
        vf, sf = r.get("voxel_fractions"), r.get("sphere_fractions")
        vox = f"{vf['aggregate'] * 100:.2f}/{vf['pore'] * 100:.2f}" if vf else "-"
        sph = f"{sf['aggregate'] * 100:.2f}/{sf['pore'] * 100:.2f}" if sf else "-"
        print(f"{r['name']:<20} {r['n']:>9} {r['solid']:>6.3f} {r['interior']:>6.3f} {r['overlap']:>8.1e} "
              f"{r['fabric_dev']:>8.4f} {r['links_per_sphere']:>6.2f} {r['pack_s']:>7.1f} {r['spheres_per_s']:>8.0f} "
              f"{vox:>15} {sph:>15}")
    for r in rows:
        if "link_repartition" in r:
            print(f"link repartition, {r['name']}: " +
                  ", ".join(f"{k} {v * 100:.1f} %" for k, v in r["link_repartition"].items()))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
