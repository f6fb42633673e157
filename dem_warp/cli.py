"""Command line: ``dem-warp run`` runs the built-in demo scene."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import warp as wp


def _device(name: str) -> str:
    if name == "auto":
        return "cuda" if wp.get_cuda_device_count() > 0 else "cpu"
    if name.startswith("cuda") and wp.get_cuda_device_count() == 0:
        sys.exit(f"--device {name}: no CUDA device is visible here; use --device cpu or auto.")
    return name


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="dem-warp", description="Mesoscale DEM of concrete on NVIDIA Warp.")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the built-in demo: uniaxial tension of mortar (thesis Table 4)")
    run.add_argument("--device", default="auto", help="cpu, cuda or auto (default auto)")
    run.add_argument("--spheres", type=int, default=2000, help="about this many spheres (default 2000)")
    run.add_argument("--out", type=Path, default=Path("dem-warp-demo"), help="output folder (default ./dem-warp-demo)")
    spec = sub.add_parser("specimen", help="build a specimen: gmsh mesh, Jerier packing; writes HDF5")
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
    args = ap.parse_args(argv)
    if args.command == "specimen":
        return _specimen(args)
    from dem_warp.demo import uniaxial_tension, write_curve
    device = _device(args.device)
    result = uniaxial_tension(args.spheres, device=device)
    args.out.mkdir(parents=True, exist_ok=True)
    write_curve(result["curve"], args.out / "curve.csv")
    m = result["model"]
    print(f"{m['n_spheres']} spheres, {m['n_links']} links ({m['links_per_sphere']:.2f} per sphere, "
          f"lambda = {m['interaction_radius']:.4f}), dt = {result['dt']:.3e} s, {result['steps']} steps on {device}")
    print(f"peak tensile stress {-result['peak_stress'] / 1e6:.2f} MPa at axial strain {-result['peak_strain']:.3e}")
    print(f"curve written to {args.out / 'curve.csv'}")
    return 0


def _specimen(args) -> int:
    from dem_warp.build import build_specimen
    from dem_warp.report import format_report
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
