"""GPU scale for a link-dominated scene (tension) and a contact-rich one (compression past the peak).

    python -m benchmarks.scenes --device cuda --sizes 10000 100000 1000000 4000000 10000000 --json out.json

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

import json
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

import dem_warp as dw
from dem_warp.loading.platens import GluedPlatens
from dem_warp.scene.params import LINK_KERNELS
from benchmarks.harness import (array_bytes, build, copy_bandwidth, device_of, floor_bytes, header, parser, record,
                                run_parts, table)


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
    parts = run_parts(sim)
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


COLUMNS = [("scene", "scene", ""), ("link_kernel", "link kernel", ""), ("precision", "prec", ""), ("skin", "skin", ".2g"),
           ("n_spheres", "N", ""), ("contact_candidates_per_sphere", "cont/sph", ".2f"),
           ("revived_contacts_per_sphere", "revived", ".2f"), ("broken_fraction", "broken", ".3f"),
           ("ms_per_step", "ms/step", ".3f"), ("particle_steps_per_s", "p-s/s", ".3e"),
           ("array_bytes_per_sphere", "B/sph", ".0f"), ("device_bytes_per_sphere", "dev B/sph", ".0f"),
           ("floor_particle_steps_per_s", "floor p-s/s", ".3e"), ("of_floor", "of floor", ".2f"),
           ("rebuilds", "rebuilds", ""), ("chunk", "chunk", ""), ("graph_ms_per_step", "graph ms", ".3f"),
           ("rebuild_ms", "rebuild ms", ".3f"), ("critical_dt_ms", "of it dt ms", ".3f"), ("check_ms", "check ms", ".3f")]


def main(argv=None):
    ap = parser(__doc__, "scenes")
    ap.set_defaults(device="cuda")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10000, 100000, 1000000])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--tile", help="tile this packed cube (specimen .h5 or .npz) instead of random assemblies")
    ap.add_argument("--precision", nargs="+", default=["float32"], choices=["float32", "float64"])
    ap.add_argument("--scenes", nargs="+", default=["tension", "compression"], choices=["tension", "compression"])
    ap.add_argument("--skin", type=float, nargs="+", default=[1.0], help="Verlet skins (x R_min) to compare")
    ap.add_argument("--link-kernel", nargs="+", default=["auto"], choices=LINK_KERNELS,
                    help="link kernels to compare")
    ap.add_argument("--json", help="also write the rows here after every row (a run cut short keeps them)")
    args = ap.parse_args(argv)
    device = device_of(args)
    if not device.is_cuda:
        sys.exit(f"--device {args.device}: this benchmark needs a CUDA device.")
    head = header(args, device)
    bw = copy_bandwidth(args.device)
    print(f"{device.name}, copy bandwidth {bw / 1e9:.0f} GB/s")
    rows = []
    for n, precision in ((n, p) for n in args.sizes for p in args.precision):
        model = tiled(args.tile, n, args.device, precision) if args.tile else build(n, args.device,
                                                                                     precision=precision)[0]
        for kind, skin, kernel in ((k, sk, lk) for k in args.scenes for sk in args.skin for lk in args.link_kernel):
            rows.append(row(model, args.device, kind, args.steps, skin, kernel, bw, len(rows) == 0))
            if args.json:
                Path(args.json).write_text(json.dumps({"device": device.name, "bandwidth": bw, "rows": rows}, indent=1))
        del model
    record(args, head, rows, COLUMNS, about=__doc__.split("\n\n")[0], copy_bandwidth=bw)


def row(model, device, kind, steps, skin, kernel, bw, first=False):
    r = scene(model, device, kind, steps, skin, kernel)
    r["skin"] = skin
    r["floor_particle_steps_per_s"] = bw / r["floor_bytes_per_particle_step"]
    r["of_floor"] = r["particle_steps_per_s"] / r["floor_particle_steps_per_s"]
    lines = table([r], COLUMNS).split("\n")
    print("\n".join(lines if first else lines[1:]), flush=True)
    print("    kernels, ms/step: " + ", ".join(f"{name} {t:.3f}" for name, t in
                                              sorted(r["kernels_ms_per_step"].items(), key=lambda kv: -kv[1])))
    return r


if __name__ == "__main__":
    main()
