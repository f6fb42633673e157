"""Particle-steps per second of the full law (links + contacts + rotations) against sphere count.

    python -m benchmarks.throughput --device cpu --sizes 1000 4000 16000
    python -m benchmarks.throughput --device cuda --sizes 10000 100000 1000000 4000000

Scene: a random polydisperse assembly (12 links per sphere) under a small uniaxial strain rate
with random thermal noise, local damping 0.2, contacts searched with a Verlet skin. Prints a
table and records the run (benchmarks.harness). On CUDA it measures the device-to-device copy
bandwidth and the memory-traffic floor of the data layout (bytes each step must move).
"""
from __future__ import annotations

import json

import numpy as np
import warp as wp

import dem_warp as dw
from benchmarks.harness import build, copy_bandwidth, device_of, excite, header, measure, parser, record, table
from dem_warp.scene.params import LINK_KERNELS, SOFTENING_SHEAR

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


COLUMNS = [("n_spheres", "N", ""), ("links_per_sphere", "links/sph", ".2f"), ("steps", "steps", ""),
           ("wall_s", "wall s", ".2f"), ("particle_steps_per_s", "part-steps/s", ".3e"),
           ("bytes_per_sphere", "B/sphere", ".0f"), ("floor_bytes_per_particle_step", "floor B/ps", ".0f"),
           ("floor_particle_steps_per_s", "floor p-s/s", ".3e"), ("of_floor", "of floor", ".2f"),
           ("contact_candidates", "contacts", ""), ("broken_fraction", "broken", ".3f")]


def main(argv=None):
    ap = parser(__doc__, "throughput")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--link-kernel", default="auto", choices=LINK_KERNELS)
    ap.add_argument("--softening-shear", default=dw.LinkLaw().softening_shear, choices=SOFTENING_SHEAR,
                    help="the law's reading (MODEL.md §4); 'kept' is the law as written")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="also time each kernel (no graph) over 100 steps at N spheres")
    args = ap.parse_args(argv)
    law = dw.LinkLaw(softening_shear=args.softening_shear)
    device = device_of(args)
    head = header(args, device)
    print("#", json.dumps(head))
    bandwidth = None
    extra = {}
    if device.is_cuda:
        bandwidth = copy_bandwidth(device)
        extra = {"copy_bandwidth": bandwidth, "cpu_vs_device": consistency(str(device))}
        print(f"# copy bandwidth (read + write): {bandwidth / 1e9:.0f} GB/s")
        print(f"# CPU vs {device}: max relative difference of u after 500 steps: {extra['cpu_vs_device']:.2e}")
    rows = []
    for n in args.sizes:
        row = measure(n, str(device), args.steps, args.link_kernel, law)
        if bandwidth:
            row["floor_particle_steps_per_s"] = bandwidth / row["floor_bytes_per_particle_step"]
            row["of_floor"] = row["particle_steps_per_s"] / row["floor_particle_steps_per_s"]
        rows.append(row)
        print(table([row], COLUMNS).split("\n")[-1] if len(rows) > 1 else table([row], COLUMNS), flush=True)
    if args.profile:
        print(f"# time per kernel over 100 steps at N = {args.profile} (launched one by one)")
        extra["profile_ms"] = profile(args.profile, str(device), link_kernel=args.link_kernel)
        for name, ms in extra["profile_ms"]:
            print(f"{name:>40} {ms:9.3f} ms/step")
    record(args, head, rows, COLUMNS, about=__doc__.split("\n\n")[0], **extra)


if __name__ == "__main__":
    main()
