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
    args = ap.parse_args(argv)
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


if __name__ == "__main__":
    sys.exit(main())
