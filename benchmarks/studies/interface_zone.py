"""An interface zone of fixed thickness against the one-sphere layer.

An interface zone of fixed thickness against the one-sphere layer (MODEL.md §2; docs/THESIS.md,
"Resolution"): the interface links' share and the concrete's peaks at several sphere sizes.

    python -m benchmarks.studies.interface_zone [--edge 0.013] [--sizes coarse fine large] [--zones 0 0.001]
        [--tests compression] [--pores removed] [--links-only] [--device cpu] [--work runs/zone] [--json rows.json]
    python -m benchmarks.studies.interface_zone --figure zone.png --from rows.json [more.json ...]

With the thesis' rule (the links that cross an aggregate's surface take the weak interface law)
the interface is one layer of spheres, its share of the links falls as the mean radius, and the
concrete's compression peak keeps rising with resolution. With ``model.interface_zone = h`` the
mortar links within h of an aggregate take the interface law too, so that (hypothesis) the
share and the peak stop depending on the sphere size once the spheres are smaller than h.
Zone 0 is the thesis' rule. The pore spheres are removed (the reading of the tables in
docs/THESIS.md, "Resolution") unless ``--pores kept`` (the scene default since the zone became
it). Cubes as benchmarks/studies/hydrostatic_damage.py builds them (the thesis'
radii x thesis.py's SIZES, one synthetic mesostructure); tests with thesis.py's protocols.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks.studies import thesis
from benchmarks.studies.hydrostatic_damage import specimen_of


def interface_share(f: Path, zone: float, keep_pores: bool) -> dict:
    """Share of the links with an interface law (crossing a surface, between aggregates, in the
    zone) among all links of the concrete model of ``f``."""
    from dem_warp.specimen.concrete import concrete_model
    from dem_warp.specimen.files import Specimen
    model = concrete_model(Specimen.load(f), interface_zone=zone, keep_pores=keep_pores)
    law = model.links.law.numpy()
    names = [row.name for row in model.law_rows]
    weak = np.isin(law, [i for i, n in enumerate(names) if n not in ("mortar", "aggregate")])
    return {"n_spheres": model.n_spheres, "r_mean": float(model.radii.mean()), "interface_share": float(weak.mean()),
            "share_by_law": {n: float(np.mean(law == i)) for i, n in enumerate(names)}}


def figure(tables: list[Path], out: Path) -> None:
    """Two panels from result tables: the interface links' share and the compression peak against
    the spheres in the cube, one line per zone."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for t in tables for r in json.loads(t.read_text())]
    from matplotlib.ticker import NullFormatter
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 4.6), sharex=True)
    for zone in sorted({r["zone"] for r in rows}):
        label = "one sphere layer (thesis)" if zone == 0 else f"zone {1e3 * zone:g} mm"
        share = sorted({(r["n_spheres"], r["interface_share"]) for r in rows if r["zone"] == zone})
        ax0.plot(*np.array(share).T * [[1], [100]], "o-", label=label)
        peak = sorted((r["n_spheres"], r["peak"]) for r in rows if r["zone"] == zone and r.get("test") == "compression")
        if peak:
            ax1.plot(*np.array(peak).T * [[1], [1e-6]], "o-", label=label)
    edge = rows[0]["edge"]
    for ax, what in ((ax0, "links with an interface law (%)"), (ax1, "compression peak (MPa)")):
        ax.set_xscale("log")
        ax.set_xlabel(f"spheres in the {100 * edge:g} cm concrete cube")
        ax.set_ylabel(what)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(alpha=0.3)
    handles, labels = ax0.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle("Interface of one sphere layer against a zone of fixed thickness (MODEL.md §2)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(out, dpi=120)
    print(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--edge", type=float, default=0.013, help="m; a whole number of the fine voxel (52 um)")
    ap.add_argument("--sizes", nargs="+", default=["coarse", "fine", "large"], choices=list(thesis.SIZES))
    ap.add_argument("--zones", nargs="+", type=float, default=[0.0, 1e-3], help="m; 0 is the thesis' rule")
    ap.add_argument("--tests", nargs="+", default=["compression"], choices=["compression", "tension"])
    ap.add_argument("--pores", default="removed", choices=["removed", "kept"])
    ap.add_argument("--links-only", action="store_true", help="the interface shares only, no test")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--work", type=Path, default=Path("runs/zone"))
    ap.add_argument("--json", type=Path)
    ap.add_argument("--figure", type=Path, help="draw this PNG from the tables of --from instead of running")
    ap.add_argument("--from", dest="tables", nargs="+", type=Path, default=[])
    args = ap.parse_args()
    if args.figure:
        figure(args.tables, args.figure)
        return
    args.work.mkdir(parents=True, exist_ok=True)
    rows = json.loads(args.json.read_text()) if args.json and args.json.exists() else []
    keep = args.pores == "kept"
    done = {(r["size"], r["zone"], r.get("test")) for r in rows if r.get("keep_pores", False) == keep}
    print("| size | spheres | mean R (mm) | zone (mm) | interface links | test | peak (MPa) at strain | "
          "broken at the peak | wall (s) |")
    print("|---|---:|---:|---:|---:|---|---|---:|---:|")
    for size in args.sizes:
        f = specimen_of(size, args.edge, args.work)
        for zone in args.zones:
            share = interface_share(f, zone, keep)
            for test in [None] if args.links_only else args.tests:
                if (size, zone, test) in done:
                    continue
                row = {"size": size, "edge": args.edge, "zone": zone, "keep_pores": keep, "test": test, **share}
                cells = "| - | - | - |"
                if test:
                    r = thesis.run_variant("concrete", test, f"default_z{zone:g}_k{'' if keep else '0'}", f, args.device)
                    row.update({k: r[k] for k in ("peak", "strain_at_peak", "gauge_strain_at_peak", "broken_at_peak",
                                                  "softening_at_peak", "stop", "steps", "wall_s", "device")})
                    cells = (f"{row['peak'] / 1e6:.2f} at {100 * row['strain_at_peak']:.3f} % | "
                             f"{100 * row['broken_at_peak']:.1f} % | {row['wall_s']:.0f} |")
                rows.append(row)
                print(f"| {size} | {share['n_spheres']:,} | {1e3 * share['r_mean']:.3f} | {1e3 * zone:g} | "
                      f"{100 * share['interface_share']:.1f} % | {test or '-'} {cells}", flush=True)
                if args.json:
                    args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
