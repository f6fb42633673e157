"""Links broken by a hydrostatic ramp, at two sphere sizes.

Links broken by a hydrostatic ramp (or a triaxial at its pressure): the thesis concrete's cubes of
one edge at the coarse and the fine sphere sizes, with compaction on and off (docs/THESIS.md, "The
fine cube, and the two devices").

    python -m benchmarks.studies.hydrostatic_damage [--edge 0.013] [--pressure 500e6] [--test triaxial]
        [--sizes coarse fine] [--compaction on off] [--set SECTION.KEY=VALUE ...] [--device cpu]
        [--json rows.json]

The fine concrete cube enters its 500 and 650 MPa triaxials with 17-19 % of its links broken by the
confining ramp, the coarse one with 10-11 %. This asks whether the sphere size or compaction
(MODEL.md §4) carries it, on cubes small enough for one CPU core: the thesis' radii x SIZES,
the synthetic mesostructure at thesis.py's voxel size, the thesis' ramp (5e11 Pa/s).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from benchmarks.studies import thesis


def specimen_of(size: str, edge: float, work: Path) -> Path:
    """The concrete cube of ``edge`` at the sphere size ``size``: thesis.py build's own for its
    2.5 cm, else built here once (gmsh) and kept in ``work``."""
    if edge == 0.025:
        return thesis.specimen_files(work, size)["concrete"]
    f = work / f"specimen_{size}_{edge:g}_concrete.h5"
    if not f.exists():
        thesis.concrete_cube(size, edge)[0].save(f)
    return f


def ramp(size: str, edge: float, pressure: float, compaction: bool, device: str, work: Path,
         test: str = "hydrostatic", settings: dict | None = None) -> dict:
    """One hydrostatic ramp to ``pressure``, or one triaxial test at that confinement (its ramp,
    then the deviatoric phase), with thesis.py's protocol and ``settings`` (dotted scene keys)."""
    from dem_warp.apps.job import Job, resolve_device
    from dem_warp.scene.schema import scene_from_dict
    from dem_warp.specimen.files import Specimen
    from dem_warp.apps.sweep import apply_overrides
    f = specimen_of(size, edge, work)
    raw = apply_overrides(thesis.base_scene("concrete", f), {**thesis.overrides_of(test, pressure),
                                                             "physics.compaction": compaction, **(settings or {})})
    spec = Specimen.load(f)
    job = Job(scene_from_dict(raw, f.parent), spec, resolve_device(device))
    t = time.perf_counter()
    summary = job.runner.run()
    c = {k: np.asarray(v) for k, v in job.runner.curve.items()}
    ramp_part = c["phase"] == c["phase"].min()
    mean = c["lateral_stress"][ramp_part]           # the three axes held at the same stress
    broken = c["broken_link_fraction"]
    row = {**where_broken(job, spec), "size": size, "edge": edge, "test": test, "pressure": pressure,
           "compaction": compaction, "settings": settings or {}, "n_spheres": job.model.n_spheres,
           "steps": job.sim.state.step, "wall_s": time.perf_counter() - t,
           "broken_at_300MPa": float(np.interp(300e6, mean, broken[ramp_part])),
           "broken_after_ramp": float(broken[ramp_part][-1]), "broken_end": float(broken[-1]),
           "volumetric_strain_after_ramp": float(c["volumetric_strain"][ramp_part][-1]),
           "stop": summary["stops"][-1]}
    if test == "triaxial":
        load = ~ramp_part
        q = c["axial_stress"][load] - c["lateral_stress"][load]
        k = int(np.argmax(q))
        row.update(q_peak=float(q[k]), strain_at_peak=float(c["axial_strain"][load][k] - c["axial_strain"][load][0]),
                   broken_at_peak=float(broken[load][k]))
    return row


DEPTHS = (0.0, 0.5e-3, 1e-3, 2e-3, 4e-3, 1.0)      # m: bins of a link's depth below the nearest face
PORE_GAPS = (-1.0, 0.0, 0.5e-3, 1e-3, 2e-3, 1.0)   # m: bins of its distance to the nearest pore sphere's surface


def where_broken(job, spec) -> dict:
    """The share of broken links at the end by link law (mortar, interface, aggregate, between
    aggregates), near the walls (both spheres' centres within 2 R_max of a face) or inside, by
    the depth of the link's midpoint below the nearest face (DEPTHS), and, for the links deeper
    than 4 mm, by its distance to the surface of the nearest pore sphere (the removed ones)."""
    from scipy.spatial import cKDTree
    from dem_warp.kernels.constants import BROKEN
    from dem_warp.specimen.files import PORE_PHASE
    m = job.model
    broken = job.sim.state.link_state.numpy() >= int(BROKEN)
    law = m.links.law.numpy()
    by_law = {row.name: float(broken[law == k].mean()) for k, row in enumerate(m.law_rows) if (law == k).any()}
    share = {row.name: float((law == k).mean()) for k, row in enumerate(m.law_rows) if (law == k).any()}
    x = m.x0.numpy()
    lo, hi = x.min(axis=0), x.max(axis=0)
    near = np.any((x < lo + 2 * m.r_max) | (x > hi - 2 * m.r_max), axis=1)
    a, b = m.links.a.numpy(), m.links.b.numpy()
    wall = near[a] & near[b]
    mid = 0.5 * (x[a] + x[b])
    depth = np.minimum(mid - lo, hi - mid).min(axis=1) + m.r_min     # the spheres' own radius below the wall
    bins = np.digitize(depth, DEPTHS) - 1
    by_depth = [float(broken[bins == k].mean()) if (bins == k).any() else float("nan") for k in range(len(DEPTHS) - 1)]
    pore = spec.phase == PORE_PHASE
    gap, k = cKDTree(spec.center[pore]).query(mid + m.origin)
    gap -= spec.radius[pore][k]
    deep = bins == len(DEPTHS) - 2
    by_pore = [float(broken[deep & (gap >= g0) & (gap < g1)].mean()) if (deep & (gap >= g0) & (gap < g1)).any()
               else float("nan") for g0, g1 in zip(PORE_GAPS[:-1], PORE_GAPS[1:])]
    return {"broken_by_depth": by_depth, "depths_m": list(DEPTHS), "deep_broken_by_pore_gap": by_pore,
            "pore_gaps_m": list(PORE_GAPS), "broken_by_law": by_law, "link_share_by_law": share, "broken_near_walls": float(broken[wall].mean()),
            "broken_inside": float(broken[~wall].mean()), "links_near_walls": float(wall.mean())}


def span(lo: float, hi: float) -> str:
    """A bin of DEPTHS or PORE_GAPS in words: the open ends as such."""
    if lo < 0.0:
        return f"below {1e3 * hi:g} mm"
    return f"over {1e3 * lo:g} mm" if hi >= 1.0 else f"{1e3 * lo:g}-{1e3 * hi:g} mm"


def main() -> None:
    from dem_warp.apps.cli import parse_overrides
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--edge", type=float, default=0.013, help="m; a whole number of the fine voxel (52 um)")
    ap.add_argument("--pressure", type=float, default=500e6, help="Pa: the ramp's end, the triaxial's confinement")
    ap.add_argument("--test", default="hydrostatic", choices=("hydrostatic", "triaxial"))
    ap.add_argument("--sizes", nargs="+", default=["coarse", "fine"], choices=list(thesis.SIZES))
    ap.add_argument("--compaction", nargs="+", default=["on", "off"], choices=["on", "off"])
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a scene key for every run, as dem-warp run --set reads it, e.g. "
                         "materials.mortar.contact_friction_angle=30")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--work", type=Path, default=Path("runs/hydrostatic_damage"),
                    help="specimens (thesis.py build's, for --edge 0.025) and the runs' folders")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    settings = parse_overrides(args.set)
    rows = []
    triaxial = args.test == "triaxial"
    print(f"{args.test} at {args.pressure / 1e6:g} MPa, {args.edge * 1e3:g} mm cubes" +
          (f", {settings}" if settings else ""))
    print("| spheres | size | compaction | broken at 300 MPa | broken after the ramp | eps_v after the ramp | "
          + ("q peak (MPa) at strain | broken at the peak | " if triaxial else "") + "steps | wall (s) |")
    print("|---:|---|---|---:|---:|---:|" + ("---|---:|" if triaxial else "") + "---:|---:|")
    for comp in args.compaction:
        for size in args.sizes:
            r = ramp(size, args.edge, args.pressure, comp == "on", args.device, args.work, args.test, settings)
            rows.append(r)
            peak = (f"{r['q_peak'] / 1e6:.1f} at {100 * r['strain_at_peak']:.2f} % | {100 * r['broken_at_peak']:.1f} % | "
                    if triaxial else "")
            print(f"| {r['n_spheres']:,} | {size} | {comp} | {100 * r['broken_at_300MPa']:.1f} % | "
                  f"{100 * r['broken_after_ramp']:.1f} % | {100 * r['volumetric_strain_after_ramp']:.2f} % | {peak}"
                  f"{r['steps']:,} | {r['wall_s']:.0f} |", flush=True)
            print("    broken at the end by law: " + ", ".join(f"{k} {100 * v:.1f} % (of {100 * r['link_share_by_law'][k]:.1f} % "
                  "of the links)" for k, v in r["broken_by_law"].items()) + f"; near the walls {100 * r['broken_near_walls']:.1f} %"
                  f" ({100 * r['links_near_walls']:.0f} % of the links), inside {100 * r['broken_inside']:.1f} %", flush=True)
            print("    broken at the end by depth below the nearest face: " + ", ".join(
                f"{span(d0, d1)} {100 * v:.1f} %" for d0, d1, v in
                zip(DEPTHS[:-1], DEPTHS[1:], r["broken_by_depth"])), flush=True)
            print("    deeper than 4 mm, by the distance to the nearest pore sphere's surface: " + ", ".join(
                f"{span(g0, g1)} {100 * v:.1f} %" for g0, g1, v in
                zip(PORE_GAPS[:-1], PORE_GAPS[1:], r["deep_broken_by_pore_gap"])), flush=True)
            if args.json:
                args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
