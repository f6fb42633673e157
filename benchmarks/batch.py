"""Many specimens on one device: a batch of B scenes (dem_warp.apps.batch) against one scene alone.

    python -m benchmarks.batch --specimen SPEC.h5 --sizes 1 4 16 64 --steps 3000 --device cuda --json out.json

Each scene is a simple compression of the specimen (mortar, Table 4, 5 /s between
frictionless walls, damping 0.4), stopped after ``--steps`` steps; the scenes of a batch are
copies of one model (the same floats, so every scene should give the curve of the scene
alone). Columns: B, spheres in the batch, wall time of the batch, of one scene alone (the same
steps), their ratio, the batch's particle-steps/s, its throughput over that of the scenes
run one after another (B x the measured time alone), the largest difference of any
scene's axial-stress curve from the scene alone, over its peak (0 on the CPU: bit for bit),
the batch's wall time per step and the kernel launches in one of its steps with every scene running.
Then where the batch's wall time goes: graph launches per step (a launch runs up to the
nearest chunk end of any scene), the device part (launches and the packed status read that waits
for them) and the host part (each scene's host check, protocol and records between launches),
both in ms per step; on CUDA ``--parts`` adds each kernel of one step, timed apart, and one
chunk's graph replayed alone (launch to synchronisation: the device's own time for a step), both
on a second batch of the same scenes stopped halfway, while every scene runs (a batch that has
ended holds its scenes, and held scenes' kernels return at once).
``--read-ahead off`` makes each scene's host check wait for the device on its own (as alone),
``both`` runs each B both ways.
``--mixed`` gives the scenes of a batch different protocols instead (compression, tension,
triaxials at 10 to 100 MPa), each compared with its own run alone. ``--held`` adds, for each B,
the wall time of a batch in which all scenes but one end after a tenth of the steps (held: the
kernels skip them), to be read against the batch with all running and the scene alone.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import warp as wp

from benchmarks.harness import copy_bandwidth, device_of, floor_bytes, header, parser, record

COLUMNS = [("scenes", "B", ""), ("spheres", "spheres", ","), ("batch_s", "batch s", ".2f"), ("alone_s", "alone s", ".2f"),
           ("particle_steps_per_s", "particle-steps/s", ".3e"), ("speedup", "vs one by one", ".1f"),
           ("curve_diff", "curve diff", ".1e"), ("step_ms", "ms/step", ".3f"), ("launches_per_step", "launches", ""),
           ("device_ms_per_step", "device ms/step", ".4f"), ("host_ms_per_step", "host ms/step", ".4f"),
           ("read_ahead", "read ahead", "")]


def protocols(n: int, steps: int, mixed: bool):
    from dem_warp.scene.protocol import Protocol
    out = []
    for k in range(n):
        if not mixed or k % 4 == 0:
            out.append(Protocol(strain_rate=5.0, max_strain=0.05, peak_drop=0.0, max_steps=steps))
        elif k % 4 == 1:
            out.append(Protocol(kind="uniaxial_tension", strain_rate=5.0, max_strain=0.05, peak_drop=0.0,
                                max_steps=steps))
        else:
            out.append(Protocol(kind="triaxial_compression", confinement=10e6 * (1 + k % 10), stress_rate=5e11,
                                strain_rate=5.0, max_strain=0.05, peak_drop=0.0, max_steps=steps))
    return out


def step_kernels(stepper, repeats: int = 5) -> dict:
    """ms of each kernel (and memset) of one step, launched one by one (CUDA timing)."""
    out = {}
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_MEMSET)
    for _ in range(repeats):
        stepper.step()
    for r in wp.timing_end():
        out[r.name] = out.get(r.name, 0.0) + r.elapsed / repeats
    return out


def step_bytes(stepper) -> int:
    """Bytes a step of the batch moves at least: the project's floor per sphere and per link
    (benchmarks.harness.floor_bytes, as the scenes case counts it) times the batch's spheres and links."""
    m = stepper.model
    sphere, link = floor_bytes(m.precision, stepper.link_kernel)
    return int(sphere * m.n_spheres + link * m.links.count)


def running_parts(specs: list, steps: int, repeats: int = 5) -> dict:
    """On a batch of ``specs`` run to half of ``steps`` (every scene still running): the step's
    kernels timed apart (:func:`step_kernels`) and the ms per step of one chunk's graph replayed
    ``repeats`` times, each replay waited for. The batch is thrown away (its state moved on)."""
    from dem_warp.apps.batch import Batch
    probe = Batch(specs)
    stepping = probe.stepping()
    while probe.timing["steps"] < steps // 2:
        next(stepping)
    stepper, device = probe.stepper, probe.model.device
    kernels = step_kernels(stepper)
    n = min(s.sim.chunk for s in probe.scenes if s.active)
    stepper.launch_steps(n)         # captured if it was not
    wp.synchronize_device(device)
    t = time.perf_counter()
    for _ in range(repeats):
        stepper.launch_steps(n)
        wp.synchronize_device(device)
    graph_ms = 1e3 * (time.perf_counter() - t) / (repeats * n)
    running = sum(s.active for s in probe.scenes)
    moved = step_bytes(stepper)
    del stepping, probe
    return {"kernels_ms_per_step": kernels, "graph_ms_per_step": graph_ms, "graph_steps": n,
            "running_scenes": running, "step_bytes": moved}


def main(argv=None) -> None:
    from dem_warp.apps.batch import Batch, SceneSpec, copy_model
    from dem_warp.specimen.concrete import concrete_model
    from dem_warp.loading.run import make_run
    from dem_warp.specimen.files import Specimen
    ap = parser(__doc__, "batch")
    ap.set_defaults(device="auto")
    ap.add_argument("--specimen", type=Path, required=True)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16, 64])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--mixed", action="store_true")
    ap.add_argument("--record-every", type=int, default=500)
    ap.add_argument("--held", action="store_true", help="also a batch whose scenes but one end early")
    ap.add_argument("--parts", action="store_true", help="each kernel of a step timed apart (CUDA)")
    ap.add_argument("--read-ahead", choices=["on", "off", "both"], default="on",
                    help="the scenes' host checks wait once per launch for all (on, the default) or once each "
                         "(off); both: each B run both ways")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here after every row")
    args = ap.parse_args(argv)
    device = str(device_of(args))
    head = header(args, wp.get_device(device))
    spec = Specimen.load(args.specimen)
    base = concrete_model(spec, device=device)
    opts = {"record_every": args.record_every, "record_energy": False, "damping": 0.4}

    def alone(protocol):
        run = make_run(copy_model(base), protocol, **opts)
        wp.synchronize_device(device)
        t = time.perf_counter()
        run.runner.run()
        wp.synchronize_device(device)
        return time.perf_counter() - t, run

    alone(protocols(1, 200, False)[0])        # compiles the kernels
    kinds = protocols(max(args.sizes), args.steps, args.mixed)
    rows = []
    bandwidth = copy_bandwidth(device, mib=2048) if args.parts and wp.get_device(device).is_cuda else None
    if bandwidth:
        print(f"device-to-device copy: {bandwidth / 1e12:.3f} TB/s")
    solo = {}
    for p in kinds:
        if repr(p) not in solo:
            solo[repr(p)] = alone(p)
    print(f"{'B':>4} {'spheres':>9} {'batch s':>8} {'alone s':>8} {'ratio':>6} {'particle-steps/s':>17} "
          f"{'vs one by one':>13} {'curve diff':>10} {'ms/step':>8} {'launches':>8}")
    ahead = {"on": [True], "off": [False], "both": [True, False]}[args.read_ahead]
    for n, read_ahead in ((n, a) for n in args.sizes for a in ahead):
        specs = [SceneSpec(copy_model(base), p, opts, f"scene{k}") for k, p in enumerate(kinds[:n])]
        t = time.perf_counter()
        batch = Batch(specs, read_ahead=read_ahead)
        pack = time.perf_counter() - t
        launches = len(batch.stepper.step_commands())       # every scene running
        wp.synchronize_device(device)
        t = time.perf_counter()
        batch.run()
        wp.synchronize_device(device)
        wall = time.perf_counter() - t
        tm = dict(batch.timing)
        scenes, spheres = batch.scenes, batch.model.n_spheres
        parts = {}
        if args.parts and wp.get_device(device).is_cuda:
            parts = running_parts([SceneSpec(copy_model(base), p, opts, f"scene{k}") for k, p in enumerate(kinds[:n])],
                                  args.steps)
        kernels = parts.get("kernels_ms_per_step", {})
        errors = [s.error for s in scenes if s.error is not None]
        diff = 0.0
        for s in scenes:
            ref = solo[repr(s.run.runner.protocol)][1].runner.curve["axial_stress"]
            got = s.run.runner.curve["axial_stress"]
            m = min(len(ref), len(got))
            scale = max(np.max(np.abs(ref)), 1e-30)
            diff = max(diff, float(np.max(np.abs(np.asarray(ref[:m]) - np.asarray(got[:m])))) / scale)
        one = np.mean([solo[repr(s.run.runner.protocol)][0] for s in scenes])
        row = {"scenes": n, "spheres": spheres, "batch_s": wall, "alone_s": float(one), "pack_s": pack,
               "launches_per_step": launches, "step_ms": 1e3 * wall / args.steps,
               "particle_steps_per_s": spheres * args.steps / wall, "speedup": n * one / wall,
               "curve_diff": diff, "errors": [repr(e) for e in errors], "device": str(wp.get_device(device).name),
               "steps": args.steps, "mixed": args.mixed, "launches_per_step_run": tm["launches"] / tm["steps"],
               "device_ms_per_step": 1e3 * tm["device_s"] / tm["steps"], "host_ms_per_step": 1e3 * tm["host_s"] / tm["steps"],
               "ahead_ms_per_step": 1e3 * tm["ahead_s"] / tm["steps"],
               "read_ahead": read_ahead, **parts, "kernels_ms_per_step": kernels, "copy_bytes_per_s": bandwidth}
        if args.held and n > 1:
            from dem_warp.scene.protocol import Protocol
            short = [Protocol(strain_rate=5.0, max_strain=0.05, peak_drop=0.0, max_steps=max(args.steps // 10, 1))] * (n - 1)
            held = Batch([SceneSpec(copy_model(base), p, opts) for p in [kinds[0]] + short])
            wp.synchronize_device(device)
            t = time.perf_counter()
            held.run()
            wp.synchronize_device(device)
            row["held_batch_s"] = time.perf_counter() - t
            del held
        rows.append(row)
        print(f"{n:>4} {spheres:>9,} {wall:>8.2f} {one:>8.2f} {wall / one:>6.2f} {row['particle_steps_per_s']:>17.3e} "
              f"{row['speedup']:>12.1f}x {diff:>10.1e} {row['step_ms']:>8.3f} {launches:>8} {' '.join(row['errors'])}"
              + (f"  held: {row['held_batch_s']:.2f} s" if "held_batch_s" in row else ""), flush=True)
        print(f"{'':>4} graph launches/step {row['launches_per_step_run']:.4f}, device {row['device_ms_per_step']:.4f} "
              f"ms/step (launching the read ahead {row['ahead_ms_per_step']:.4f}), host {row['host_ms_per_step']:.4f} "
              f"ms/step, read ahead {'on' if read_ahead else 'off'}"
              + (f"\n{'':>4} every scene running: a chunk's graph alone {parts['graph_ms_per_step']:.4f} ms/step "
                 f"({parts['graph_steps']} steps, {parts['running_scenes']} scenes), the kernels apart "
                 f"{sum(kernels.values()):.4f} ms/step"
                 + (f"; at least {parts['step_bytes'] / 1e6:.1f} MB a step, {parts['step_bytes'] / bandwidth * 1e3:.4f} "
                    f"ms at the copy's rate" if parts.get("step_bytes") and bandwidth else "") if parts else "")
              + "".join(f"\n{'':>6}{k[:60]:<60} {v:8.4f} ms" for k, v in sorted(kernels.items(), key=lambda kv: -kv[1])),
              flush=True)
        del batch, scenes
        if args.json:         # after every row: a run cut short keeps the rows it finished
            args.json.write_text(json.dumps(rows, indent=1))
    record(args, head, rows, COLUMNS, about=__doc__.split("\n\n")[0], copy_bandwidth=bandwidth)


if __name__ == "__main__":
    main()
