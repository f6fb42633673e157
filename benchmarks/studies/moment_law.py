"""The moment law's factorial (MODEL.md §4, "Moment law"; docs/THESIS.md, "Rotations").

Hypothesis: resisting the relative rotation of linked spheres raises the compression peak more
than the tension peak, so that mortar's tension / compression ratio falls towards the thesis'
0.15 (9 / 60 MPa), and rock's compression comes to depend on its C0.

    python -m benchmarks.studies.moment_law build --out DIR        # the coarse one-phase cube
    python -m benchmarks.studies.moment_law run   --out DIR [--part K/N] [--device cpu]
    python -m benchmarks.studies.moment_law report --out DIR [--json FILE]

The thesis' 2.5 cm cube at the coarse radii of benchmarks.studies.thesis (one phase), Tables 3
(rock) and 4 (mortar) unchanged, the scene defaults otherwise; tension and compression as in the
thesis study (5 /s). Variants: rotations free (the default), blocked (physics.rotations = false),
and the moment law at (beta, eta) = (0.3, 0.3), (1, 1), (3, 3) for rolling and twisting alike;
rock's compression also at C0 x 0.5 and x 2 when rotations are blocked and under the moment law
(1, 1); mortar free, blocked and under the law (1, 1) at 10 links per sphere too.
``run --part K/N`` runs every N-th task from the K-th (one process per core); each row
is appended to DIR/rows.jsonl, and a task already there is skipped; ``--only REGEX`` keeps the
tasks whose key (material/test/variant/C0xF) matches.
"""
from __future__ import annotations

import argparse
import json
import re
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from dem_warp.scene.materials import MORTAR, ROCK

VARIANTS = {
    "free": {},
    "blocked": {"physics.rotations": False},
    "moment 0.3": {"physics.moment_law": True, "moment_law.rolling_stiffness": 0.3,
                   "moment_law.twisting_stiffness": 0.3, "moment_law.rolling_limit": 0.3,
                   "moment_law.twisting_limit": 0.3},
    "moment 1": {"physics.moment_law": True},
    "moment 3": {"physics.moment_law": True, "moment_law.rolling_stiffness": 3.0,
                 "moment_law.twisting_stiffness": 3.0, "moment_law.rolling_limit": 3.0,
                 "moment_law.twisting_limit": 3.0},
}
C0_FACTORS = {"blocked": (0.5, 2.0), "moment 1": (0.5, 2.0)}


def tasks() -> list[dict]:
    out = [{"material": m, "test": t, "variant": v, "c0_factor": 1.0}
           for m in ("mortar", "rock") for t in ("tension", "compression") for v in VARIANTS]
    out += [{"material": "rock", "test": "compression", "variant": v, "c0_factor": f}
            for v, factors in C0_FACTORS.items() for f in factors]
    out += [{"material": "mortar", "test": t, "variant": v, "c0_factor": 1.0, "links": 10.0}
            for t in ("tension", "compression") for v in ("free", "blocked", "moment 1")]
    return out


def key(task: dict) -> str:
    links = task.get("links", 12.0)
    return f"{task['material']}/{task['test']}/{task['variant']}/C0x{task['c0_factor']:g}" + \
        ("" if links == 12.0 else f"/L{links:g}")


def build(args) -> None:
    from benchmarks.studies.thesis import concrete_cube, one_phase_of
    args.out.mkdir(parents=True, exist_ok=True)
    spec, rep = concrete_cube("coarse")
    one_phase_of(spec).save(args.out / "coarse_one_phase.h5")
    print(f"{rep['n_spheres']} spheres, {rep['links_per_sphere']:.2f} links per sphere")


def shear_use(job) -> np.ndarray:
    """|F_s| over its Mohr-Coulomb limit for every link that holds (MODEL.md §4, the default
    reading: C0 = 0 once a link softens; a revived contact's phi_c), from the State."""
    from dem_warp.kernels.constants import BROKEN, CONTACT, SOFTENING
    m, s = job.model, job.sim.state
    rows = m.law_rows
    law = m.links.law.numpy()
    c0 = np.array([r.cohesion for r in rows])[law]
    tan_i = np.tan(np.radians(np.array([r.internal_friction_angle for r in rows])))[law]
    tan_c = np.tan(np.radians(np.array([r.contact_friction_angle for r in rows])))[law]
    state, f_n = s.link_state.numpy(), s.link_f_n.numpy().astype(np.float64)
    shear = np.linalg.norm(s.link_shear.numpy().astype(np.float64), axis=1)
    s_int = m.links.s_int.numpy().astype(np.float64)
    limit = np.where(state == int(CONTACT), -tan_c * f_n,
                     np.where(state == int(SOFTENING), -tan_i * f_n, s_int * c0 - tan_i * f_n))
    keep = state != int(BROKEN)
    return np.where(limit[keep] > 0.0, shear[keep] / np.maximum(limit[keep], 1e-300), 0.0)


def shear_use_task(task: dict, spec_file: Path, device: str) -> dict:
    """The compression of ``task`` with the histogram of shear use at each curve point; kept: the
    last point before the peak at or below 80 % of it."""
    job = make_job(task, spec_file, device)
    points = []

    def on_record(run, point):
        use = shear_use(job)
        points.append((abs(point["axial_stress"]), np.histogram(np.minimum(use, 1.0), bins=10, range=(0.0, 1.0))[0],
                       float(np.mean(use >= 0.999))))
    job.runner.on_record = on_record
    summary = job.runner.run()
    peak = abs(float(summary["peak_axial_stress"]))
    top = int(np.argmax([p[0] for p in points]))
    before = [i for i in range(top + 1) if points[i][0] <= 0.8 * peak]
    stress, hist, at_limit = points[before[-1]]
    return {**task, "key": key(task) + "/shear_use", "peak": peak, "stress": stress, "histogram": hist.tolist(),
            "at_limit": at_limit, "links": int(hist.sum())}


def make_job(task: dict, spec_file: Path, device: str):
    """The Job of one task (dem_warp.apps.job)."""
    from benchmarks.studies.thesis import overrides_of
    from dem_warp.apps.job import Job, resolve_device
    from dem_warp.apps.sweep import apply_overrides
    from dem_warp.scene.schema import scene_from_dict
    from dem_warp.specimen.files import Specimen
    material = ROCK if task["material"] == "rock" else MORTAR
    mats = {k: v for k, v in asdict(material).items() if k != "name"}
    mats["cohesion"] = material.cohesion * task["c0_factor"]
    raw = {"specimen": {"file": spec_file.name}, "materials": {"mortar": mats},
           "output": {"record_every": 500, "plots": False, "checkpoint_every": 0}}
    raw = apply_overrides(raw, {**overrides_of(task["test"], 0.0), **VARIANTS[task["variant"]],
                                "model.links_per_sphere": task.get("links", 12.0)})
    scene = scene_from_dict(raw, spec_file.parent)
    return Job(scene, Specimen.load(spec_file), resolve_device(device))


def run_task(task: dict, spec_file: Path, device: str) -> dict:
    job = make_job(task, spec_file, device)
    t0 = time.perf_counter()
    summary = job.runner.run()
    peak = float(summary.get("peak_axial_stress", float("nan")))
    return {**task, "key": key(task), "peak": abs(peak), "peak_strain": abs(float(summary.get("peak_axial_strain",
                                                                                              float("nan")))),
            "stop": (summary.get("stops") or [""])[-1], "steps": job.sim.state.step,
            "wall_s": time.perf_counter() - t0, "n_spheres": job.model.n_spheres, "device": str(job.model.device),
            "links_per_sphere": float(job.model.links_per_sphere)}


def run(args) -> None:
    rows = args.out / "rows.jsonl"
    done = {json.loads(line)["key"] for line in rows.read_text().splitlines()} if rows.exists() else set()
    k, n = (int(x) for x in args.part.split("/"))
    if args.shear_use:        # the compressions, with the shear use at 80 % of the peak
        chosen = [{"material": m, "test": "compression", "variant": v, "c0_factor": 1.0}
                  for m in ("mortar", "rock") for v in ("free", "blocked", "moment 1")]
        rows = args.out / "shear_use.jsonl"
        done = {json.loads(line)["key"] for line in rows.read_text().splitlines()} if rows.exists() else set()
        for i, task in enumerate(chosen):
            if i % n == k and key(task) + "/shear_use" not in done:
                row = shear_use_task(task, args.out / "coarse_one_phase.h5", args.device)
                with open(rows, "a") as f:
                    f.write(json.dumps(row) + "\n")
                print(f"{row['key']}: at {row['stress'] / 1e6:.1f} of {row['peak'] / 1e6:.1f} MPa, "
                      f"{100 * row['at_limit']:.2f} % of the links at their limit", flush=True)
        return
    chosen = [t for t in tasks() if not args.only or re.search(args.only, key(t))]
    for i, task in enumerate(chosen):
        if i % n != k or key(task) in done:
            continue
        row = run_task(task, args.out / "coarse_one_phase.h5", args.device)
        with open(rows, "a") as f:
            f.write(json.dumps(row) + "\n")
        print(f"{row['key']}: {row['peak'] / 1e6:.2f} MPa ({row['stop']}, {row['wall_s']:.0f} s)", flush=True)


def report(args) -> None:
    rows = {r["key"]: r for r in map(json.loads, (args.out / "rows.jsonl").read_text().splitlines())}
    lines = ["| material | variant | tension (MPa) | compression (MPa) | tension / compression | compression stop |",
             "|---|---|---|---|---|---|"]
    for material in ("mortar", "rock"):
        for v in VARIANTS:
            t, c = (rows.get(f"{material}/{test}/{v}/C0x1") for test in ("tension", "compression"))
            ratio = t["peak"] / c["peak"] if t and c else float("nan")
            lines.append(f"| {material} | {v} | {t['peak'] / 1e6 if t else float('nan'):.2f} | "
                         f"{c['peak'] / 1e6 if c else float('nan'):.2f} | {ratio:.3f} | "
                         f"{c['stop'] if c else '-'} |")
    lines += ["", "| mortar, 10 links per sphere | tension (MPa) | compression (MPa) | tension / compression |",
              "|---|---|---|---|"]
    for v in ("free", "blocked", "moment 1"):
        t, c = (rows.get(f"mortar/{test}/{v}/C0x1/L10") for test in ("tension", "compression"))
        if t and c:
            lines.append(f"| {v} | {t['peak'] / 1e6:.2f} | {c['peak'] / 1e6:.2f} | {t['peak'] / c['peak']:.3f} |")
    lines += ["", "| rock compression | C0 x 0.5 | C0 x 1 | C0 x 2 |", "|---|---|---|---|"]
    for v in C0_FACTORS:
        cells = [rows.get(f"rock/compression/{v}/C0x{f:g}") for f in (0.5, 1.0, 2.0)]
        lines.append(f"| {v} | " + " | ".join(f"{r['peak'] / 1e6:.1f}" if r else "-" for r in cells) + " |")
    use_file = args.out / "shear_use.jsonl"
    if use_file.exists():
        lines += ["", "| compression, shear use at 80 % of the peak | point (MPa) | links at the limit | "
                      "use 0.5-0.9 | use < 0.5 |", "|---|---|---|---|---|"]
        for r in map(json.loads, use_file.read_text().splitlines()):
            h = np.asarray(r["histogram"], dtype=float) / max(r["links"], 1)
            lines.append(f"| {r['material']} {r['variant']} | {r['stress'] / 1e6:.1f} of {r['peak'] / 1e6:.1f} | "
                         f"{100 * r['at_limit']:.2f} % | {100 * h[5:9].sum():.1f} % | {100 * h[:5].sum():.1f} % |")
    any_row = next(iter(rows.values()))
    print(f"{any_row['n_spheres']:,} spheres, {any_row['links_per_sphere']:.2f} links per sphere, {any_row['device']}")
    print("\n".join(lines))
    if args.json:
        args.json.write_text(json.dumps({"rows": list(rows.values()), "table": lines}, indent=1))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.studies.moment_law", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    for name in ("build", "run", "report"):
        p = sub.add_parser(name)
        p.add_argument("--out", type=Path, required=True)
        if name == "run":
            p.add_argument("--part", default="0/1")
            p.add_argument("--device", default="cpu")
            p.add_argument("--only", default="", help="the tasks whose key matches this regular expression")
            p.add_argument("--shear-use", action="store_true", help="the compressions with the histogram of |F_s| "
                                                                     "over its limit at 80 %% of the peak")
        if name == "report":
            p.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    {"build": build, "run": run, "report": report}[args.command](args)


if __name__ == "__main__":
    main()
