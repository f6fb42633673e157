"""Speed case: what the fields of a state cost (dem_warp.output.fields), against one step.

    python -m benchmarks.fields --device cpu --sizes 2000 8000
    python -m benchmarks.fields --device cuda --sizes 100000 1000000

The throughput scene (benchmarks.harness: random polydisperse assembly, 12 links per sphere,
contacts, a small strain rate) run 1,000 steps so that links stretch, soften and break and
contacts touch, then: one step's time (the chunk's graph, per step), the device part of the
fields (the link and contact moment kernels; walls are not in this scene), and the whole
``compute_fields`` with its copies to the host and the invariants, each the median of five. A
snapshot pays the whole; the device part is what a periodic cell's stress would pay per read.
"""
from __future__ import annotations

import time

import numpy as np
import warp as wp

import dem_warp as dw
from benchmarks.harness import build, device_of, excite, header, parser, record, table
from dem_warp.kernels.contacts import contact_rows, pair_law
from dem_warp.kernels.links import link_inputs
from dem_warp.kernels.stress import stress_kernels
from dem_warp.output.fields import compute_fields

COLUMNS = [("n_spheres", "spheres", ","), ("n_links", "links", ","), ("step_ms", "step (ms)", ".4f"),
           ("moments_ms", "moment kernels (ms)", ".4f"), ("fields_ms", "compute_fields (ms)", ".2f"),
           ("moments_per_step", "kernels / step", ".2f"), ("fields_per_step", "whole / step", ".1f")]


def median_time(fn, device, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        wp.synchronize_device(device)
        t = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def measure_fields(n: int, device: str) -> dict:
    model, _ = build(n, device)
    sim = dw.Simulator(model, damping=0.2, contacts=True, rotations=True, contact_capacity=16)
    excite(sim)
    sim.run(1000)
    step = median_time(lambda: sim.launch_steps(sim.chunk), device) / sim.chunk
    link_moments, contact_moments = stress_kernels(model.real)
    moment = wp.zeros(model.n_spheres, dtype=wp.mat33d, device=device)
    count = wp.zeros(model.n_spheres, dtype=wp.int32, device=device)
    force = wp.zeros(model.links.count, dtype=wp.vec3d, device=device)
    normal = wp.zeros(model.n_spheres * sim.state.contact_capacity, dtype=model.real, device=device)
    links, rows = link_inputs(model, sim.state), contact_rows(sim.state, model.real)
    pairs = pair_law(model, sim.options.physics.contact_interaction_radius)

    def kernels():
        moment.zero_()
        count.zero_()
        wp.launch(link_moments, model.n_spheres, inputs=[links, model.radius, sim.state.u, moment, count, force],
                  device=device)
        wp.launch(contact_moments, model.n_spheres, inputs=[rows, pairs, model.scene_base, model.flags, model.x0,
                                                            sim.state.u, moment, count, normal], device=device)
    kernels()
    fields = compute_fields(sim)
    whole = median_time(lambda: compute_fields(sim).per_sphere(), device)
    moments = median_time(kernels, device)
    return {"n_spheres": model.n_spheres, "n_links": model.links.count, "step_ms": 1e3 * step,
            "moments_ms": 1e3 * moments, "fields_ms": 1e3 * whole, "moments_per_step": moments / step,
            "fields_per_step": whole / step, "touching_contacts": int(len(fields.contacts["a"]))}


def main(argv=None) -> None:
    ap = parser(__doc__, "fields")
    ap.add_argument("--sizes", type=int, nargs="+", default=[2000, 8000])
    args = ap.parse_args(argv)
    device = device_of(args)
    head = header(args, device)
    rows = [measure_fields(n, args.device) for n in args.sizes]
    print(f"{head['device']} ({head['alias']}), commit {head['commit']}")
    print(table(rows, COLUMNS))
    record(args, head, rows, COLUMNS, about=__doc__.split("\n\n")[0])


if __name__ == "__main__":
    main()
