"""Load protocols on a device: agreement with the CPU, and what walls and the servo cost.

    python benchmarks/protocols.py --device cpu --sizes 4000
    python benchmarks/protocols.py --device cuda --agreement --sizes 100000 1000000 --json out.json

Part 1 (``--agreement``): three small scenes (uniaxial compression, triaxial compression at
20 MPa, hydrostatic to 1 GPa with compaction) run on the CPU and on ``--device``; the table
gives the peak (or final) stress on each and the largest curve difference over the largest
stress. Part 2: throughput of the step under the same axial compression (strain rate 2 /s)
applied by glued platens (driven end layers: no wall kernels, the baseline), by
strain-controlled wall platens, and by platens plus four servo-controlled lateral walls, on
random assemblies of the given sizes. Prints tables; ``--json`` writes the rows.
"""
from __future__ import annotations
__import__("_checkout")  # this checkout's dem_warp before an installed copy (benchmarks/_checkout.py)

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

import dem_warp as dw  # noqa: E402
from dem_warp.loading.platens import GluedPlatens  # noqa: E402
from dem_warp.loading.walls import Walls  # noqa: E402
from dem_warp.scene.materials import Compaction  # noqa: E402
from dem_warp.specimen.packings import random_packing  # noqa: E402
from dem_warp.scene.protocol import Protocol  # noqa: E402
from dem_warp.specimen.concrete import concrete_model  # noqa: E402
from dem_warp.apps.job import resolve_device  # noqa: E402
from dem_warp.scene.schema import SceneError  # noqa: E402

SCENES = {
    "uniaxial compression": (Protocol(strain_rate=20.0, max_strain=0.006, peak_drop=0.7), None),
    "triaxial 20 MPa": (Protocol(kind="triaxial_compression", confinement=20e6, stress_rate=1e12, strain_rate=20.0,
                                 max_strain=0.006), None),
    "hydrostatic 1 GPa, compaction": (Protocol(kind="hydrostatic", pressure=1e9, stress_rate=2e12), Compaction()),
}


def run_scene_on(spec, protocol, compaction, device):
    model = concrete_model(spec, device=device)
    runner = dw.make_run(model, protocol, record_every=200, damping=0.4, compaction=compaction).runner
    t = time.perf_counter()
    runner.run()
    wall = time.perf_counter() - t
    return {k: np.asarray(v) for k, v in runner.curve.items()}, wall, model.n_spheres


def agreement(device, specimen_file=None) -> list[dict]:
    if specimen_file:
        from dem_warp.specimen.files import Specimen
        spec = Specimen.load(specimen_file)
    else:
        from dem_warp.specimen.build import small_cube
        spec = small_cube()
    rows = []
    for name, (protocol, compaction) in SCENES.items():
        ref, t_cpu, n = run_scene_on(spec, protocol, compaction, "cpu")
        got, t_dev, _ = run_scene_on(spec, protocol, compaction, device)
        m = min(len(ref["step"]), len(got["step"]))
        s_ref, s_got = ref["axial_stress"][:m], got["axial_stress"][:m]
        rows.append({"scene": name, "spheres": n, "points": m, "cpu_peak_MPa": float(s_ref.max() / 1e6),
                     "device_peak_MPa": float(s_got.max() / 1e6),
                     "peak_rel_diff": float(abs(s_got.max() - s_ref.max()) / s_ref.max()),
                     "curve_max_diff": float(np.max(np.abs(s_got - s_ref)) / np.max(np.abs(s_ref))),
                     "cpu_s": t_cpu, "device_s": t_dev})
    return rows


def throughput(device, n, steps) -> list[dict]:
    centers, radii = random_packing(n, 0.025 * (n / 4000) ** (1 / 3), polydispersity=0.5, seed=0)
    rows = []
    for load in ("glued platens", "platens (strain)", "six walls (servo)"):
        model = dw.Model.from_spheres(centers, radii, [dw.MORTAR], device=device)
        sim = dw.Simulator(model, damping=0.4)
        if load == "glued platens":      # the same compression with no wall kernels: the baseline
            glued = GluedPlatens(model)
            glued.drive_axial(1.0)
        else:
            frame = Walls(model)
            sim.add_loading(frame)
            half = 0.5 * frame.span(2)[1]
            frame.control("z", "strain", speed=1.0 * half)
            if load.startswith("six"):
                for axis in ("x", "y"):
                    frame.control(axis, "stress", stress=1e6, gain=0.05, max_speed=5.0 * half)
        sim.run(2 * sim.chunk)             # compile, capture
        wp.synchronize_device(model.device)
        t = time.perf_counter()
        sim.run(steps)
        wp.synchronize_device(model.device)
        dt = time.perf_counter() - t
        rows.append({"load": load, "spheres": model.n_spheres, "steps": steps, "ms_per_step": 1e3 * dt / steps,
                     "particle_steps_per_s": model.n_spheres * steps / dt})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--agreement", action="store_true", help="run part 1 (scenes on CPU and on --device)")
    ap.add_argument("--specimen", help="specimen file for part 1 (default: build the 6 mm Jerier cube)")
    ap.add_argument("--sizes", type=int, nargs="*", default=[4000])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--json")
    args = ap.parse_args()
    try:
        args.device = resolve_device(args.device)
    except SceneError as err:
        sys.exit(str(err))
    out = {"device": wp.get_device(args.device).name, "agreement": [], "throughput": []}
    if args.agreement:
        out["agreement"] = agreement(args.device, args.specimen)
        print(f"\nAgreement, CPU vs {out['device']}")
        print(f"{'scene':32s} {'spheres':>7s} {'cpu peak':>10s} {'dev peak':>10s} {'peak diff':>10s} {'curve diff':>10s}")
        for r in out["agreement"]:
            print(f"{r['scene']:32s} {r['spheres']:7d} {r['cpu_peak_MPa']:8.2f}MPa {r['device_peak_MPa']:8.2f}MPa "
                  f"{r['peak_rel_diff']:10.2e} {r['curve_max_diff']:10.2e}")
    print(f"\nThroughput on {out['device']}")
    print(f"{'load':20s} {'spheres':>9s} {'ms/step':>9s} {'particle-steps/s':>17s}")
    for n in args.sizes:
        for r in throughput(args.device, n, args.steps):
            out["throughput"].append(r)
            print(f"{r['load']:20s} {r['spheres']:9d} {r['ms_per_step']:9.3f} {r['particle_steps_per_s']:17.3e}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
