"""Speed case: what the host does between a batch's launches, counted.

What the host does between a batch's launches, counted: kernel launches outside the step,
device-to-host copies (``.numpy()``) and pinned reads (each a wait for the device on CUDA).

    python -m benchmarks.reads --specimen SPEC.h5 [--scenes 4] [--steps 1000] [--device cpu]

B copies of the specimen (mortar, Table 4) in simple compression at 5 /s, damping 0.4, a record
every 500 steps, run as one batch (dem_warp.apps.batch); the counts are the same on any device, and
where they happen (the top callers of ``.numpy()``) says what to remove.
"""
from __future__ import annotations

import traceback
from collections import Counter
from pathlib import Path

import warp as wp

from benchmarks.harness import device_of, header, parser, record, table

COLUMNS = [("what", "what", ""), ("count", "count", "")]


def main(argv=None) -> None:
    from dem_warp.apps.batch import Batch, SceneSpec, copy_model
    from dem_warp.specimen.concrete import concrete_model
    from dem_warp.scene.protocol import Protocol
    from dem_warp.core.readback import ReadBack
    from dem_warp.specimen.files import Specimen
    ap = parser(__doc__, "reads")
    ap.add_argument("--specimen", type=Path, required=True)
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--read-ahead", choices=["on", "off"], default="on",
                    help="the scenes' host checks queued before the batch's one wait (on) or each waiting (off)")
    args = ap.parse_args(argv)
    head = header(args, device_of(args))
    base = concrete_model(Specimen.load(args.specimen), device=args.device)
    opts = {"record_every": 500, "record_energy": False, "damping": 0.4}
    batch = Batch([SceneSpec(copy_model(base), Protocol(strain_rate=5.0, max_strain=0.05, peak_drop=0.0,
                                                        max_steps=args.steps), opts, f"s{k}")
                   for k in range(args.scenes)], read_ahead=args.read_ahead == "on")
    launches, copies, where, reads, queued = Counter(), [0], Counter(), [0], [0]
    stepping, inside_read = [False], [False]
    launch, numpy, read, queue, steps = (wp.launch, wp.array.numpy, ReadBack.read, ReadBack.queue,
                                         batch.stepper.launch_steps)

    def counted_launch(kernel, *a, **k):
        if not stepping[0]:
            launches[kernel.key.split("__")[-1]] += 1
        return launch(kernel, *a, **k)

    def counted_numpy(self):
        if inside_read[0]:              # the CPU's pinned read is .numpy() of each array
            return numpy(self)
        copies[0] += 1
        st = traceback.extract_stack(limit=4)[:-1]
        where[" <- ".join(f"{f.name}" for f in reversed(st))] += 1
        return numpy(self)

    def counted_read(self, *arrays):
        reads[0] += 1
        inside_read[0] = True
        try:
            return read(self, *arrays)
        finally:
            inside_read[0] = False

    def counted_queue(self, arrays):
        if inside_read[0]:              # a pinned read's own copies
            return queue(self, arrays)
        queued[0] += 1                  # queued, not waited for: the batch's one wait covers them
        inside_read[0] = True
        try:
            return queue(self, arrays)
        finally:
            inside_read[0] = False

    def counted_steps(n):
        stepping[0] = True
        try:
            steps(n)
        finally:
            stepping[0] = False
    wp.launch, wp.array.numpy, ReadBack.read, ReadBack.queue = counted_launch, counted_numpy, counted_read, \
        counted_queue
    batch.stepper.launch_steps = counted_steps
    try:
        batch.run()
    finally:
        wp.launch, wp.array.numpy, ReadBack.read, ReadBack.queue = launch, numpy, read, queue
    t = batch.timing
    print(f"{args.scenes} scenes x {base.n_spheres} spheres, {t['steps']} steps in {t['launches']} launches: "
          f"{sum(launches.values())} kernel launches outside the step, {copies[0]} .numpy() copies (each a "
          f"wait on CUDA), {reads[0]} pinned reads (one wait each), {queued[0]} queued reads (no wait of their own)")
    for k, v in launches.most_common():
        print(f"  launch {k}: {v}")
    for k, v in where.most_common(8):
        print(f"  copy {v:5d}  {k}")
    rows = [{"what": "kernel launches outside the step", "count": sum(launches.values())},
            {"what": ".numpy() copies (a wait each on CUDA)", "count": copies[0]},
            {"what": "pinned reads (a wait each)", "count": reads[0]},
            {"what": "queued reads (no wait of their own)", "count": queued[0]},
            {"what": "batch launches", "count": t["launches"]}, {"what": "steps", "count": t["steps"]}]
    print(table(rows, COLUMNS))
    record(args, head, rows, COLUMNS, about=__doc__.split("\n\n")[0], launches=dict(launches),
           copies_from=dict(where.most_common(8)))


if __name__ == "__main__":
    main()
