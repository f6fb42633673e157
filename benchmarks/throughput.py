"""Particle-steps per second of the full law (links + contacts + rotations) against sphere count.

    python benchmarks/throughput.py --device cpu --sizes 1000 4000 16000
    python benchmarks/throughput.py --device cuda --sizes 10000 100000 1000000 4000000

Scene: a random polydisperse assembly (12 links per sphere) under a small uniaxial strain rate
with random thermal noise, local damping 0.2, contacts searched with a Verlet skin. Prints a
table; ``--json FILE`` also writes the rows. On CUDA it measures the device-to-device copy
bandwidth and the memory-traffic floor of the data layout (bytes each step must move).
"""
from __future__ import annotations
__import__("_checkout")  # this checkout's dem_warp before an installed copy (benchmarks/_checkout.py)

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

import dem_warp as dw
from dem_warp.apps.bench import build, copy_bandwidth, excite, measure
from dem_warp.apps.job import resolve_device
from dem_warp.scene.schema import SceneError
from dem_warp.scene.params import SOFTENING_SHEAR
from dem_warp.scene.params import LINK_KERNELS

def profile(n: int, device: str, steps: int = 100, link_kernel: str = "auto") -> list[tuple[str, float]]:
    model, _ = build(n, device)
    sim = dw.Simulator(model, damping=0.2, contacts=True, use_graph=False, link_kernel=link_kernel)
    excite(sim)
    sim.run(100)
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_MEMSET | wp.TIMING_MEMCPY)
    sim.run(steps)
    results = wp.timing_end()
    total: dict[str, float] = {}
    for r in results:
        total[r.name] = total.get(r.name, 0.0) + r.elapsed
    return sorted(((k, v / steps) for k, v in total.items()), key=lambda kv: -kv[1])


def consistency(device: str) -> float:
    """Same scene on CPU and on ``device``: max relative difference of the displacements."""
    out = []
    for dev in ("cpu", device):
        model, _ = build(2000, dev, seed=7)
        sim = dw.Simulator(model, damping=0.2, contacts=True)
        excite(sim)
        sim.run(500)
        out.append(sim.state.u.numpy().astype(np.float64))
    return float(np.abs(out[1] - out[0]).max() / np.abs(out[0]).max())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--link-kernel", default="auto", choices=LINK_KERNELS)
    ap.add_argument("--softening-shear", default=dw.LinkLaw().softening_shear, choices=SOFTENING_SHEAR,
                    help="the law's reading (MODEL.md §4); 'kept' is the law as written")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="also time each kernel (no graph) over 100 steps at N spheres")
    args = ap.parse_args(argv)
    law = dw.LinkLaw(softening_shear=args.softening_shear)
    try:
        args.device = resolve_device(args.device)
    except SceneError as err:
        sys.exit(str(err))
    device = wp.get_device(args.device)
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    header = {"link_kernel": args.link_kernel, "softening_shear": args.softening_shear, "device": device.name if device.is_cuda else platform.processor() or "cpu", "alias": str(device),
              "commit": commit, "date": time.strftime("%Y-%m-%d"), "warp": wp.__version__}
    print("#", json.dumps(header))
    bandwidth = None
    if device.is_cuda:
        bandwidth = copy_bandwidth(device)
        print(f"# copy bandwidth (read + write): {bandwidth / 1e9:.0f} GB/s")
        print(f"# CPU vs {device}: max relative difference of u after 500 steps: {consistency(str(device)):.2e}")
    rows = []
    print(f"{'N':>10} {'links/sph':>9} {'steps':>6} {'wall s':>8} {'part-steps/s':>13} {'B/sphere':>9} "
          f"{'floor B/ps':>10} {'floor p-s/s':>12} {'of floor':>8} {'contacts':>9} {'broken':>7}")
    for n in args.sizes:
        row = measure(n, str(device), args.steps, args.link_kernel, law)
        if bandwidth:
            row["floor_particle_steps_per_s"] = bandwidth / row["floor_bytes_per_particle_step"]
        rows.append(row)
        floor = row.get("floor_particle_steps_per_s")
        print(f"{row['n_spheres']:>10} {row['links_per_sphere']:>9.2f} {row['steps']:>6} {row['wall_s']:>8.2f} "
              f"{row['particle_steps_per_s']:>13.3e} {row['bytes_per_sphere']:>9.0f} "
              f"{row['floor_bytes_per_particle_step']:>10.0f} {floor or float('nan'):>12.3e} "
              f"{(row['particle_steps_per_s'] / floor) if floor else float('nan'):>8.2f} "
              f"{row['contact_candidates']:>9} {row['broken_fraction']:>7.3f}", flush=True)
    if args.profile:
        print(f"# time per kernel over 100 steps at N = {args.profile} (launched one by one)")
        for name, ms in profile(args.profile, str(device), link_kernel=args.link_kernel):
            print(f"{name:>40} {ms:9.3f} ms/step")
    if args.json:
        args.json.write_text(json.dumps({"header": header, "bandwidth": bandwidth, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
