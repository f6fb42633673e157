"""Load protocols on a device: agreement with the CPU, and what walls and the servo cost.

    python -m benchmarks.protocols --device cpu --sizes 4000
    python -m benchmarks.protocols --device cuda --agreement --sizes 100000 1000000 --json out.json

Part 1 (``--agreement``): three small scenes (uniaxial compression, triaxial compression at
20 MPa, hydrostatic to 1 GPa with compaction) run on the CPU and on ``--device``; the table
gives the peak (or final) stress on each and the largest curve difference over the largest
stress. Part 2: throughput of the step under the same axial compression (strain rate 2 /s)
applied by glued platens (driven end layers: no wall kernels, the baseline), by
strain-controlled wall platens, and by platens plus four servo-controlled lateral walls, on
random assemblies of the given sizes. Prints tables and records the run (benchmarks.harness).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import warp as wp

import dem_warp as dw
from dem_warp.loading.platens import GluedPlatens
from dem_warp.loading.walls import Walls
from dem_warp.scene.materials import Compaction
from dem_warp.specimen.packings import random_packing
from dem_warp.scene.protocol import Protocol
from dem_warp.specimen.concrete import concrete_model
from benchmarks.harness import device_of, header, parser, record, table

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
            sim.add_loading(glued)         # no launches of its own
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


AGREEMENT = [("scene", "scene", ""), ("spheres", "spheres", ""), ("cpu_peak_MPa", "cpu peak MPa", ".2f"),
             ("device_peak_MPa", "dev peak MPa", ".2f"), ("peak_rel_diff", "peak diff", ".2e"),
             ("curve_max_diff", "curve diff", ".2e")]
COLUMNS = [("load", "load", ""), ("spheres", "spheres", ""), ("ms_per_step", "ms/step", ".3f"),
           ("particle_steps_per_s", "particle-steps/s", ".3e")]


def main(argv=None) -> None:
    ap = parser(__doc__, "protocols")
    ap.add_argument("--agreement", action="store_true", help="run part 1 (scenes on CPU and on --device)")
    ap.add_argument("--specimen", help="specimen file for part 1 (default: build the 6 mm Jerier cube)")
    ap.add_argument("--sizes", type=int, nargs="*", default=[4000])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--json", help="also write both tables here")
    args = ap.parse_args(argv)
    device = device_of(args)
    head = header(args, device)
    out = {"device": device.name, "agreement": [], "throughput": []}
    if args.agreement:
        out["agreement"] = agreement(args.device, args.specimen)
        print(f"\nAgreement, CPU vs {out['device']}")
        print(table(out["agreement"], AGREEMENT))
    for n in args.sizes:
        out["throughput"] += throughput(args.device, n, args.steps)
    print(f"\nThroughput on {out['device']}")
    print(table(out["throughput"], COLUMNS))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    record(args, head, out["throughput"], COLUMNS, about=__doc__.split("\n\n")[0], agreement=out["agreement"])


if __name__ == "__main__":
    main()
