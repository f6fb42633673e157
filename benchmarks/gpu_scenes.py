"""GPU scale for a link-dominated scene (tension) and a contact-rich one (compression past the peak).

    python benchmarks/gpu_scenes.py --device cuda --sizes 10000 100000 1000000 4000000 10000000 --json out.json

Random polydisperse assemblies (12 links per sphere), or with ``--tile`` k^3 copies of a Jerier
cube (dense: spheres touch, so broken links give contacts), of mortar between glued platens
(the end layers are driven). Tension: the platens pull at 2 /s and the step is timed before the peak.
Compression: the platens push to 1 % strain within 2,000 steps (past the peak: links broken,
contacts formed), then the step is timed. Columns: contacts per sphere and broken-link fraction
(new contacts in the contact rows; broken links revived as contacts, per sphere) and the
broken-link fraction in the timed state, time per step, particle-steps/s, device bytes per sphere (Model + State +
contact search), and the memory-traffic floor (bytes each step must move at the measured copy
bandwidth; contacts counted at 16 B read + 12 B written per touching pair), then the contact
rebuilds within the timed steps and the chunk (steps between host checks) at the end, and the
parts of a step timed apart: a graph replay per step, one contact rebuild, one host check, and
each kernel of a step. ``--link-kernel`` compares link kernels on the same model (default
'auto': the Simulator's choice for the device).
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

import dem_warp as dw
from dem_warp.loading.platens import GluedPlatens  # noqa: E402
from dem_warp.scene.params import LINK_KERNELS  # noqa: E402
from dem_warp.apps.job import resolve_device  # noqa: E402
from dem_warp.scene.schema import SceneError  # noqa: E402
from dem_warp.apps.bench import array_bytes, build, copy_bandwidth, floor_bytes  # noqa: E402


def free_memory(device) -> int:
    dev = wp.get_device(device)
    return dev.free_memory if dev.is_cuda else 0


def tiled(tile: str, n: int, device: str, precision: str = "float32"):
    """k^3 copies of a packed cube (a specimen file, .h5, or .npz with center, radius, lo, hi),
    k the smallest giving >= n spheres: a dense packing of any size without packing it."""
    if str(tile).endswith(".h5"):
        from dem_warp.specimen.files import Specimen
        spec = Specimen.load(tile)
        c, r, lo, hi = spec.center, spec.radius, spec.domain_min, spec.domain_max
    else:
        data = np.load(tile)
        c, r, lo, hi = data["center"], data["radius"], data["lo"], data["hi"]
    k = max(1, int(np.ceil((n / len(r)) ** (1.0 / 3.0) - 1e-9)))
    shifts = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), -1).reshape(-1, 3) * (hi - lo)
    centers = (c[None, :, :] + shifts[:, None, :]).reshape(-1, 3)
    return dw.Model.from_spheres(centers, np.tile(r, len(shifts)), device=device, precision=precision)


def cost_parts(sim, device, repeats: int = 5) -> dict:
    """What a step is made of, timed apart after the run: each kernel of a step (launched one by
    one), the steps of one chunk (a graph replay, per step), one contact rebuild with the critical time step that follows it, that time
    step alone, and one host check after a chunk (guard and skin test)."""
    def ms(fn):
        wp.synchronize_device(device)
        t = time.perf_counter()
        for _ in range(repeats):
            fn()
        wp.synchronize_device(device)
        return 1e3 * (time.perf_counter() - t) / repeats
    kernels = {}
    parts = sim.parts()
    if wp.get_device(device).is_cuda:     # each kernel of a step, launched one by one
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_MEMSET)
        for _ in range(repeats):
            parts["step"]()
        for r in wp.timing_end():
            kernels[r.name] = kernels.get(r.name, 0.0) + r.elapsed / repeats
    return {"kernels_ms_per_step": kernels,
            "graph_ms_per_step": ms(parts["chunk"]) / sim.chunk,
            "rebuild_ms": ms(parts["rebuild"]) if "rebuild" in parts else 0.0,
            "critical_dt_ms": ms(parts["time_step"]),
            "check_ms": ms(parts["check"])}


def scene(model, device, kind, steps, skin=1.0, link_kernel="auto"):
    precision = model.precision
    free0 = free_memory(device)
    sim = dw.Simulator(model, damping=0.2, skin=skin, link_kernel=link_kernel)
    link_kernel = sim.link_kernel       # 'auto' resolved
    glued = GluedPlatens(model)
    sim.add_loading(glued)
    if kind == "tension":
        glued.drive_axial(-2.0)          # pulled apart at 2 /s
        sim.run(2 * sim.chunk)
    else:
        rate = 0.01 / (2000 * sim.dt)
        glued.drive_axial(rate)
        sim.run(2000)
    wp.synchronize_device(device)
    used = free0 - free_memory(device)
    rebuilds0 = sim.rebuilds
    t = time.perf_counter()
    sim.run(steps)
    wp.synchronize_device(device)
    wall = time.perf_counter() - t
    rebuilds, chunk = sim.rebuilds - rebuilds0, sim.chunk
    parts = cost_parts(sim, device)
    states = np.bincount(sim.state.link_state.numpy(), minlength=4)
    contacts = int(sim.state.contact_count.numpy().sum())
    links = model.links.count
    sphere_bytes, link_bytes = floor_bytes(precision, link_kernel)
    contact_bytes = 28.0 if precision == "float32" else 52.0      # partner + shear read, shear written
    floor = sphere_bytes + link_bytes * links / model.n_spheres + contact_bytes * contacts / model.n_spheres
    return {"scene": kind, "precision": precision, "n_spheres": model.n_spheres, "links_per_sphere": round(model.links_per_sphere, 2),
            "contact_candidates_per_sphere": contacts / model.n_spheres,
            "broken_fraction": float(states[2:].sum() / max(links, 1)),
            "revived_contacts_per_sphere": float(states[3] / model.n_spheres), "steps": steps, "wall_s": wall,
            "ms_per_step": 1e3 * wall / steps, "particle_steps_per_s": model.n_spheres * steps / wall,
            "array_bytes_per_sphere": array_bytes(model, model.links, sim.state) / model.n_spheres,
            "device_bytes_per_sphere": used / model.n_spheres if used > 0 else float("nan"),
            "floor_bytes_per_particle_step": floor, "rebuilds": rebuilds, "chunk": chunk, "link_kernel": link_kernel,
            **parts}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10000, 100000, 1000000])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--tile", help="tile this packed cube (specimen .h5 or .npz) instead of random assemblies")
    ap.add_argument("--precision", nargs="+", default=["float32"], choices=["float32", "float64"])
    ap.add_argument("--scenes", nargs="+", default=["tension", "compression"], choices=["tension", "compression"])
    ap.add_argument("--skin", type=float, nargs="+", default=[1.0], help="Verlet skins (x R_min) to compare")
    ap.add_argument("--link-kernel", nargs="+", default=["auto"], choices=LINK_KERNELS,
                    help="link kernels to compare")
    ap.add_argument("--json")
    args = ap.parse_args()
    try:
        args.device = resolve_device(args.device)
    except SceneError as err:
        sys.exit(str(err))
    if not args.device.startswith("cuda"):
        sys.exit(f"--device {args.device}: this benchmark needs a CUDA device.")
    bw = copy_bandwidth(args.device)
    print(f"{wp.get_device(args.device).name}, copy bandwidth {bw / 1e9:.0f} GB/s")
    print(f"{'scene':12s} {'link kernel':15s} {'prec':7s} {'skin':>4s} {'N':>9s} {'cont/sph':>8s} {'revived':>7s} {'broken':>7s} {'ms/step':>8s} {'p-s/s':>10s} {'B/sph':>6s} "
          f"{'dev B/sph':>9s} {'floor p-s/s':>11s} {'of floor':>8s} {'rebuilds':>8s} {'chunk':>5s} "
          f"{'graph ms':>8s} {'rebuild ms':>10s} {'of it dt ms':>11s} {'check ms':>8s}")
    rows = []
    for n, precision in ((n, p) for n in args.sizes for p in args.precision):
        model = tiled(args.tile, n, args.device, precision) if args.tile else build(n, args.device,
                                                                                     precision=precision)[0]
        for kind, skin, kernel in ((k, sk, lk) for k in args.scenes for sk in args.skin for lk in args.link_kernel):
            rows.append(row(model, args.device, kind, args.steps, skin, kernel, bw))
            if args.json:     # after every row: a run cut short keeps what it measured
                Path(args.json).write_text(json.dumps({"device": wp.get_device(args.device).name, "bandwidth": bw,
                                                       "rows": rows}, indent=1))
        del model


def row(model, device, kind, steps, skin, kernel, bw):
    precision = model.precision
    r = scene(model, device, kind, steps, skin, kernel)
    r["skin"] = skin
    r["floor_particle_steps_per_s"] = bw / r["floor_bytes_per_particle_step"]
    r["of_floor"] = r["particle_steps_per_s"] / r["floor_particle_steps_per_s"]
    print(f"{kind:12s} {r['link_kernel']:15s} {precision:7s} {skin:4.2g} {r['n_spheres']:9d} {r['contact_candidates_per_sphere']:8.2f} "
          f"{r['revived_contacts_per_sphere']:7.2f} {r['broken_fraction']:7.3f} "
          f"{r['ms_per_step']:8.3f} {r['particle_steps_per_s']:10.3e} {r['array_bytes_per_sphere']:6.0f} "
          f"{r['device_bytes_per_sphere']:9.0f} {r['floor_particle_steps_per_s']:11.3e} {r['of_floor']:8.2f} "
          f"{r['rebuilds']:8d} {r['chunk']:5d} {r['graph_ms_per_step']:8.3f} {r['rebuild_ms']:10.3f} "
          f"{r['critical_dt_ms']:11.3f} {r['check_ms']:8.3f}",
          flush=True)
    print("    kernels, ms/step: " + ", ".join(f"{name} {t:.3f}" for name, t in
                                              sorted(r["kernels_ms_per_step"].items(), key=lambda kv: -kv[1])))
    return r


if __name__ == "__main__":
    main()
