"""Model no more than a scene needs: what each physics switch costs, and what it changes.

    python -m benchmarks.studies.physics_switches [--spheres-scale 0.5] [--json out.json]

Two scenes on a Jerier cube of mortar (thesis Table 4): uniaxial tension between glued platens
(link-dominated) and triaxial compression at 20 MPa (walls, servo). Each runs with the physics
it needs and with one switch changed (compaction, energy tracking, contacts, rotations,
precision) at the same fixed dt. The table gives the time per step of the loading and the largest difference of
the axial-stress curve over the largest stress (0 = bit for bit).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import dem_warp as dw
from dem_warp.specimen.build import build_specimen
from dem_warp.specimen.concrete import concrete_model
from dem_warp.scene.materials import Compaction
from dem_warp.scene.protocol import Protocol

SCENES = {
    "tension": (Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=2e-3, peak_drop=0.5),
                {"contacts": True, "rotations": True}),
    "triaxial 20 MPa": (Protocol(kind="triaxial_compression", confinement=20e6, stress_rate=1e12, strain_rate=20.0,
                                 max_strain=0.006), {"contacts": True, "rotations": True}),
}
VARIANTS = {
    "as needed": {},
    "+ compaction": {"compaction": Compaction()},
    "+ energy tracking": {"track_energy": True},
    "- contacts": {"contacts": False},
    "- rotations": {"rotations": False},
    "float64": {"precision": "float64"},
}


def run(spec, protocol, switches, dt):
    switches = dict(switches)
    model = concrete_model(spec, precision=switches.pop("precision", "float32"))
    run = dw.make_run(model, protocol, record_every=200, record_energy=False, damping=0.4, time_step=dt, **switches)
    sim, runner = run.sim, run.runner
    t = time.perf_counter()
    runner.run()
    wall = time.perf_counter() - t
    return np.asarray(runner.curve["axial_stress"]), wall / sim.state.step, model.n_spheres


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=0.01, help="cube side, m (0.01: about 4k spheres)")
    ap.add_argument("--scale", type=float, default=0.5, help="radii of the thesis range times this")
    ap.add_argument("--json")
    args = ap.parse_args()
    spec = build_specimen("box", args.size, r_min=0.369e-3 * args.scale, r_max=1.108e-3 * args.scale)[0]
    probe = dw.Simulator(concrete_model(spec), compaction=Compaction())
    dt = 0.5 * probe.dt       # below every variant's own limit, walls included
    rows = []
    for scene, (protocol, base) in SCENES.items():
        ref = None
        for name, change in VARIANTS.items():
            switches = dict(base, **change)
            curve, per_step, n = run(spec, protocol, switches, dt)
            if ref is None:
                ref, ref_time = curve, per_step
            m = min(len(curve), len(ref))
            diff = float(np.max(np.abs(curve[:m] - ref[:m])) / np.max(np.abs(ref)))
            rows.append({"scene": scene, "variant": name, "spheres": n, "ms_per_step": 1e3 * per_step,
                         "time_ratio": per_step / ref_time, "curve_diff": diff, "points": len(curve),
                         "peak_MPa": float(np.max(np.abs(curve)) / 1e6)})
            r = rows[-1]
            print(f"{scene:16s} {name:18s} {n:6d} {r['ms_per_step']:8.3f} ms {r['time_ratio']:6.3f} "
                  f"{r['curve_diff']:10.2e} {r['peak_MPa']:8.2f} MPa {r['points']:4d}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
