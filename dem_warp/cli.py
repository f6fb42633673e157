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
    spec.add_argument("--mesostructure", help="synthetic or a labelled volume (not available yet)")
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
    import time

    from dem_warp.jerier import jerier_packing
    from dem_warp.mesh import box_mesh, cylinder_mesh
    from dem_warp.report import format_report, packing_report
    from dem_warp.specimen import Specimen
    if args.mesostructure:
        sys.exit("--mesostructure: phase assignment from a labelled or synthetic volume is not available yet; "
                 "the specimen is written all mortar without it.")
    if not (0 < args.rmin < args.rmax):
        sys.exit(f"--rmin {args.rmin} and --rmax {args.rmax} must satisfy 0 < rmin < rmax (m).")
    edge = args.k1 * 0.5 * (args.rmin + args.rmax)
    t = time.perf_counter()
    if args.shape == "box":
        mesh = box_mesh((args.size, args.size, args.height or args.size), edge=edge)
    else:
        mesh = cylinder_mesh(args.size, args.height or 2.0 * args.size, edge=edge)
    packing = jerier_packing(mesh, args.rmin, args.rmax, k1=args.k1, seed=args.seed)
    seconds = time.perf_counter() - t
    spec = Specimen.from_packing(packing, generator="jerier", k1=args.k1, seed=args.seed, mesh_edge=edge,
                                 mesh_tetrahedra=len(mesh.tets))
    spec.save(args.out)
    print(format_report(packing_report(packing.centers, packing.radii, mesh.domain, seconds)))
    print(f"specimen written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
