"""Command line: ``dem-warp run | specimen | plot | info | sweep | identify``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="dem-warp", description="Mesoscale DEM of concrete on NVIDIA Warp.")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene (TOML); with no scene, the built-in demo: mortar (thesis "
                                     "Table 4) in simple compression on a thesis-like cube")
    run.add_argument("scene", nargs="?", type=Path, help="scene file, .toml (default: the built-in demo)")
    run.add_argument("--device", help="cpu, cuda, cuda:N or auto (default: the scene's, else auto)")
    run.add_argument("--out", type=Path, help="result directory (default ./dem-warp-<scene name>)")
    run.add_argument("--overwrite", action="store_true", help="replace the run in an existing result directory")
    run.add_argument("--resume", action="store_true", help="continue the run of the result directory from its checkpoint")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    spec = sub.add_parser("specimen", help="build a specimen: gmsh mesh, Jerier packing; writes HDF5")
    spec.add_argument("--scene", type=Path, help="take the [specimen] section of this scene (other options ignored)")
    spec.add_argument("--shape", choices=["box", "cylinder"], default="box")
    spec.add_argument("--size", type=float, default=0.025, help="box side or cylinder diameter, m (0.025)")
    spec.add_argument("--height", type=float, help="box or cylinder height, m (default: --size; cylinder 2x)")
    spec.add_argument("--rmin", type=float, default=0.369e-3, help="R_min, m (0.369e-3)")
    spec.add_argument("--rmax", type=float, default=1.108e-3, help="R_max, m (1.108e-3)")
    spec.add_argument("--k1", type=float, default=6.0, help="edge / radius ratio of the mesh (6)")
    spec.add_argument("--mesh", help="use this tetrahedral mesh (any meshio format) instead of --shape")
    spec.add_argument("--mesostructure", help="'synthetic' or a labelled volume (.tif, .npy, .h5)")
    spec.add_argument("--voxel-size", type=float, default=1e-4, help="voxel size of the volume, m (1e-4)")
    spec.add_argument("--mortar-label", type=int, default=0, help="label of mortar in the volume (0)")
    spec.add_argument("--pore-label", type=int, default=1, help="label of pores in the volume (1); others: aggregates")
    spec.add_argument("--dataset", default="labels", help="HDF5 dataset of the volume (labels)")
    spec.add_argument("--volume-out", help="write the synthetic volume here (.tif, .npy or .h5)")
    spec.add_argument("--vtk", help="also write the spheres as VTK points (.vtu/.vtp) for ParaView")
    spec.add_argument("--slice-png", help="also write a slice view (PNG) through the middle")
    spec.add_argument("--seed", type=int, default=0)
    spec.add_argument("--out", type=Path, required=True, help="specimen file, .h5")
    plot = sub.add_parser("plot", help="PNG plots of a result file")
    plot.add_argument("result", type=Path)
    plot.add_argument("--out", type=Path, help="folder of the plots (default: beside the result)")
    info = sub.add_parser("info", help="summarise a specimen or result file")
    info.add_argument("file", type=Path)
    sw = sub.add_parser("sweep", help="run the variants of a scene as tasks on dask.distributed")
    sw.add_argument("sweep", type=Path, help="sweep file, .toml ([sweep] scene, [sweep.grid], [[sweep.variants]])")
    sw.add_argument("--out", type=Path, help="sweep directory (default ./dem-warp-sweep-<name>)")
    sw.add_argument("--scheduler", help="address of an existing dask scheduler (default: a LocalCluster)")
    sw.add_argument("--workers", type=int, help="LocalCluster workers (default: one per GPU, else per core)")
    sw.add_argument("--device", help="device of every task (default: each worker's GPU, else cpu)")
    idf = sub.add_parser("identify", help="identify E, nu, T, C0 from macroscopic targets (MODEL.md §7)")
    idf.add_argument("--specimen", type=Path, required=True, help="specimen file the parameters are for (.h5)")
    idf.add_argument("--small", type=Path, help="a smaller specimen to identify on first (.h5)")
    idf.add_argument("--young", type=float, help="macro Young's modulus, Pa (omitted: micro E kept, or found "
                     "from --tension-strain)")
    idf.add_argument("--poisson", type=float, help="macro Poisson ratio (omitted: micro nu kept)")
    idf.add_argument("--tension-strain", type=float, help="axial strain at the tension peak (sets E when --young "
                     "is not given)")
    idf.add_argument("--tensile", type=float, help="tensile strength, Pa")
    idf.add_argument("--compressive", type=float, help="compressive strength, Pa")
    idf.add_argument("--triaxial", type=float, nargs=2, metavar=("CONFINEMENT", "PEAK"),
                     help="a triaxial peak axial stress at a confinement, Pa")
    idf.add_argument("--strain-rate", type=float, default=20.0, help="strain rate of the tests, 1/s (20)")
    idf.add_argument("--device", default="cpu")
    idf.add_argument("--out", type=Path, help="also write the report as JSON")
    args = ap.parse_args(argv)
    if args.command == "identify":
        return _identify(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "specimen":
        return _specimen(args)
    if args.command == "plot":
        return _plot(args)
    if args.command == "info":
        return _info(args)
    return _run(args)


def _run(args) -> int:
    from dem_warp.job import run_scene
    from dem_warp.scene import SceneError, load_scene
    try:
        if args.scene is None:
            from dem_warp.demo import demo_scene
            scene, text = demo_scene()
            name = "demo"
        else:
            scene, text = load_scene(args.scene)
            name = args.scene.stem
        out = args.out or Path(f"dem-warp-{name}")
        summary = run_scene(scene, out, scene_text=text, device=args.device, overwrite=args.overwrite,
                            resume=args.resume, progress=not args.quiet)
    except (SceneError, FileNotFoundError, ValueError) as err:
        sys.exit(f"dem-warp run: {err}")
    print(f"{summary['n_spheres']} spheres, {summary['steps']} steps of dt = {summary['dt']:.3e} s on "
          f"{summary['device']} in {summary['wall_time_s']:.1f} s")
    for reason in summary["stops"]:
        print(f"  {reason}")
    if "peak_axial_stress" in summary:
        print(f"peak axial stress {summary['peak_axial_stress'] / 1e6:.2f} MPa (compression positive) at axial strain "
              f"{summary['peak_axial_strain']:.3e}; peak deviator {summary['peak_deviator'] / 1e6:.2f} MPa")
    print("files:")
    for f in summary["files"]:
        print(f"  {f}")
    return 0


def _identify(args) -> int:
    import json
    from dem_warp.identify import Targets, UnreachableTarget, identify
    from dem_warp.specimen import Specimen
    for path in (args.specimen, args.small):
        if path is not None and not path.exists():
            sys.exit(f"dem-warp identify: specimen file {path} does not exist.")
    if args.young is not None and not args.young > 0:
        sys.exit(f"dem-warp identify: --young {args.young} Pa must be > 0.")
    if args.poisson is not None and not 0 <= args.poisson < 0.5:
        sys.exit(f"dem-warp identify: --poisson {args.poisson} must be in [0, 0.5).")
    if args.tension_strain is not None and not (args.tension_strain > 0 and args.tensile):
        sys.exit("dem-warp identify: --tension-strain must be > 0 and needs --tensile.")
    targets = Targets(args.young, args.poisson, args.tensile, args.compressive,
                      tuple(args.triaxial) if args.triaxial else None, args.tension_strain)
    small = Specimen.load(args.small) if args.small else None

    def runs_of(runs):
        return [{"test": r.test, "specimen": r.specimen, "material": r.material,
                 "result": {k: float(v) for k, v in r.result.items()}, "seconds": r.seconds} for r in runs]
    try:
        report = identify(Specimen.load(args.specimen), targets, small=small, strain_rate=args.strain_rate,
                          device=args.device)
    except UnreachableTarget as err:      # the runs made so far are kept
        if args.out:
            args.out.write_text(json.dumps({"error": str(err), "runs": runs_of(err.runs)}, indent=1))
        sys.exit(f"dem-warp identify: {err}" + (f" (runs so far in {args.out})" if args.out else ""))
    print(report.format())
    if args.out:
        m = report.material
        args.out.write_text(json.dumps({
            "material": {k: getattr(m, k) for k in ("young", "poisson", "cohesion", "tensile_strength", "softening",
                                                   "internal_friction_angle", "contact_friction_angle", "density")},
            "residuals": report.residuals, "confirmed": report.confirmed, "runs": runs_of(report.runs)}, indent=1))
        print(f"report written to {args.out}")
    return 0


def _sweep(args) -> int:
    from dem_warp.scene import SceneError
    from dem_warp.sweep import load_sweep, run_sweep
    try:
        base, tasks, base_dir = load_sweep(args.sweep)
    except SceneError as err:
        sys.exit(f"dem-warp sweep: {err}")
    out = args.out or Path(f"dem-warp-sweep-{args.sweep.stem}")
    try:
        rows = run_sweep(base, tasks, out, base_dir=base_dir, scheduler=args.scheduler, workers=args.workers,
                         device=args.device)
    except SceneError as err:
        sys.exit(f"dem-warp sweep: {err}")
    for r in rows:
        peak = r.get("peak_axial_stress")
        shown = f"peak {peak / 1e6:8.2f} MPa" if isinstance(peak, float) and peak == peak else ""
        print(f"{r['task']:40s} {r['status']:16s} {shown} {r.get('error', '')}")
    failed = sum(r["status"] == "failed" for r in rows)
    print(f"{len(rows)} tasks, {failed} failed; table in {out / 'sweep.csv'} and {out / 'sweep.h5'}")
    return 0


def _plot(args) -> int:
    from dem_warp.results import plot_result, read_result
    try:
        result = read_result(args.result)
    except (FileNotFoundError, ValueError) as err:
        sys.exit(f"dem-warp plot: {err}")
    out = args.out or args.result.parent
    out.mkdir(parents=True, exist_ok=True)
    for p in plot_result(result, out):
        print(p)
    return 0


def _info(args) -> int:
    import h5py
    path = args.file
    if not path.exists():
        sys.exit(f"dem-warp info: {path} does not exist.")
    with h5py.File(path, "r") as f:
        kind = f.attrs.get("format")
    if kind == "dem-warp-result":
        from dem_warp.results import read_result
        r = read_result(path)
        a, c = r["attrs"], r["curve"]
        print(f"result of a {a['protocol']} test: {a['n_spheres']} spheres, {a['n_links']} links "
              f"({a['links_per_sphere']:.2f} per sphere), dt = {a['dt']:.3e} s, {a.get('steps', '?')} steps on "
              f"{a['device']}, {a['wall_time_s']:.1f} s")
        i = int(abs(c["axial_stress"] - c["lateral_stress"]).argmax())
        print(f"{len(c['step'])} curve points; largest |deviator| {abs(c['axial_stress'][i] - c['lateral_stress'][i]) / 1e6:.2f} "
              f"MPa at axial strain {c['axial_strain'][i]:.3e}; final broken-link fraction "
              f"{c['broken_link_fraction'][-1]:.3f}")
        for k, v in r["summary"].items():
            print(f"  {k}: {v}")
    elif kind == "dem-warp-specimen":
        from dem_warp.report import format_report, packing_report
        from dem_warp.specimen import Specimen
        spec = Specimen.load(path)
        print(f"specimen ({spec.shape}), domain {spec.domain_min.tolist()} .. {spec.domain_max.tolist()} m")
        print(format_report(packing_report(spec.center, spec.radius, spec.domain(), None)))
        counts = {name: int((spec.phase == k).sum()) for k, name in enumerate(("mortar", "aggregate", "pore"))}
        print(f"phases (spheres): {counts}")
    else:
        sys.exit(f"dem-warp info: {path} is neither a dem-warp specimen nor a result (format = {kind!r}).")
    return 0


def _specimen(args) -> int:
    from dem_warp.build import build_specimen
    from dem_warp.report import format_report
    if args.scene is not None:
        from dem_warp.scene import SceneError, load_scene
        try:
            sp = load_scene(args.scene)[0]["specimen"]
        except SceneError as err:
            sys.exit(f"dem-warp specimen: {err}")
        args.shape, args.size, args.height = sp["shape"], sp["size"], sp["height"] or None
        args.rmin, args.rmax, args.k1, args.seed = sp["r_min"], sp["r_max"], sp["k1"], sp["seed"]
        args.mesostructure, args.voxel_size = sp["mesostructure"] or None, sp["voxel_size"]
    try:
        spec, report = build_specimen(args.shape, args.size, args.height, args.rmin, args.rmax, args.k1,
                                      mesh_file=args.mesh, mesostructure=args.mesostructure, seed=args.seed,
                                      voxel_size=args.voxel_size, mortar_label=args.mortar_label,
                                      pore_label=args.pore_label, dataset=args.dataset, volume_out=args.volume_out)
    except (ValueError, FileNotFoundError) as err:
        sys.exit(f"dem-warp specimen: {err}")
    spec.save(args.out)
    print(format_report(report))
    print(f"specimen written to {args.out}")
    if args.vtk:
        from dem_warp.views import write_vtk
        write_vtk(spec, args.vtk)
        print(f"VTK points written to {args.vtk}")
    if args.slice_png:
        from dem_warp.views import slice_png
        slice_png(spec, args.slice_png)
        print(f"slice view written to {args.slice_png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
