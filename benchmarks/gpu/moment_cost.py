"""The moment law's cost on a device: the throughput scene (benchmarks.harness) with the law off
and on, in one process, particle-steps per second of the same steps.

    python -m benchmarks.gpu.moment_cost --device cuda --sizes 100000 1000000
"""
from __future__ import annotations

import argparse
import time

import warp as wp

import dem_warp as dw
from benchmarks.harness import build, excite


def rate(n: int, device: str, steps: int, moment_law) -> tuple[float, float]:
    model, _ = build(n, device)
    sim = dw.Simulator(model, damping=0.2, contacts=True, rotations=True, contact_capacity=16, moment_law=moment_law)
    excite(sim)
    sim.run(sim.chunk)
    wp.synchronize_device(device)
    t = time.perf_counter()
    sim.run(steps)
    wp.synchronize_device(device)
    return model.n_spheres * steps / (time.perf_counter() - t), sim.dt


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--sizes", type=int, nargs="+", default=[100000, 1000000])
    ap.add_argument("--steps", type=int, default=1000)
    args = ap.parse_args()
    print("spheres  law   particle-steps/s   dt (s)")
    for n in args.sizes:
        for law in (None, dw.MomentLaw(), None):
            r, dt = rate(n, args.device, args.steps, law)
            print(f"{n:8d}  {'on ' if law else 'off'}  {r:16.4g}   {dt:.4g}", flush=True)


if __name__ == "__main__":
    main()
