"""Speed against accuracy: wall time against the error of the curve, and the Pareto front.

    python -m benchmarks.studies.pareto --scene compression [--png pareto.png] [--json pareto.json]
    python -m benchmarks.studies.pareto --scene triaxial ...
    python -m benchmarks.studies.pareto --specimen specimen_coarse_one_phase.h5 --scene compression|tension \
        --device cuda [--rates ...] [--ps ...] [--dampings ...] --png ... --json ...

With ``--specimen`` (a thesis cube, ``thesis.py build``): mortar in the thesis' tension or
compression on that cube, the grid run in batches (one per damping and precision) and every run
scored against a reference on the same specimen (float64, the slowest rate / 2, p 0.25, damping
0.02): see ``thesis_grid``. Resolution, the other axis, is the study of ``thesis.py resolution``.

Two scenes (issue "speed against accuracy"):

- ``compression``: mortar (thesis Table 4) in simple compression on the 6 mm Jerier cube
  (392 spheres; the finer cube of the same size, radii x 0.8, about 730 spheres);
- ``triaxial``: concrete (synthetic mesostructure) in triaxial compression at 100 MPa on an
  8 mm cube, radii of the thesis range x 0.6 (about 1,150 spheres) and x 0.5 (about 2,000).

Varied: the loading rate, the time-step factor p and the damping on a grid (float32, the
coarser specimen); at p = 0.5 and damping 0.4 (the defaults) also float64 and the finer
specimen. Reference: the finer specimen in float64, the slowest rate / 2, p = 0.25 and light
damping (0.02 for compression, 0.05 for triaxial); ``--damping-check`` adds the reference at
twice that damping, to show how far the reference itself is from damping -> 0;
``--same-specimen`` puts the reference on the coarser specimen too (the scheme's error alone).
Errors: of the peak (axial stress, or deviator q for triaxial), and of the whole curve as the
RMS difference of that stress at 50 axial strains from 0 to 1.2 x the reference's strain at
peak (to the end of the test for triaxial, which hardens), over the reference peak. A run is
on the Pareto front when no other run is both faster and more accurate in the curve norm.
"""
from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from benchmarks.harness import run_at_fraction as run  # noqa: E402

from dem_warp.specimen.build import build_specimen  # noqa: E402
from dem_warp.loading.runner import Protocol  # noqa: E402

R_MIN, R_MAX = 0.369e-3, 1.108e-3       # thesis radii, m


def compression_specimen(scale):
    return build_specimen("box", 0.006, r_min=0.25e-3 * scale, r_max=0.75e-3 * scale, seed=0)[0]


def triaxial_specimen(scale):
    return build_specimen("box", 0.008, r_min=R_MIN * scale, r_max=R_MAX * scale, mesostructure="synthetic",
                          voxel_size=5.2e-5, seed=0)[0]


SCENES = {
    "compression": {
        "specimen": compression_specimen, "scales": (1.0, 0.8),
        "protocol": lambda rate: Protocol(strain_rate=rate, max_strain=0.01, peak_drop=0.8),
        "rates": [2.0, 5.0, 20.0, 80.0], "ps": [0.5, 1.0], "dampings": [0.05, 0.4], "reference_damping": 0.02,
        "stress": "axial", "record": lambda rate: max(20, int(1000 / rate)),
        "title": "mortar, simple compression, 6 mm cube"},
    "triaxial": {
        "specimen": triaxial_specimen, "scales": (0.6, 0.5),
        "protocol": lambda rate: Protocol(kind="triaxial_compression", confinement=100e6, stress_rate=5e11,
                                          strain_rate=rate, max_strain=0.02, peak_drop=0.9),
        "rates": [10.0, 20.0, 40.0, 80.0], "ps": [0.5, 1.0], "dampings": [0.1, 0.4], "reference_damping": 0.05,
        "stress": "deviator", "record": lambda rate: max(50, int(2000 / rate)),
        "title": "concrete, triaxial compression at 100 MPa, 8 mm cube"},
}


def stress_of(c, which):
    return c["axial_stress"] - c["lateral_stress"] if which == "deviator" else c["axial_stress"]


def loading(c):
    """The loading phase (the last one), strains from its start."""
    load = c["phase"] == c["phase"].max()
    return {k: v[load] for k, v in c.items()}


# the thesis cubes (benchmarks/studies/thesis.py build), one batch per (damping, precision) -------------
THESIS_TESTS = {
    "compression": {"protocol": lambda rate: Protocol(strain_rate=rate, max_strain=0.015, peak_drop=0.6),
                    "record": lambda rate: max(5, int(1000 / rate)), "stress": "axial"},
    "tension": {"protocol": lambda rate: Protocol(kind="uniaxial_tension", strain_rate=rate, max_strain=0.004,
                                                  peak_drop=0.4),
                "record": lambda rate: max(2, int(100 / rate)), "stress": "axial"},
}


def thesis_grid(args) -> None:
    """The grid on a thesis cube with batches (dem_warp.apps.batch): rates x p in one batch for each
    damping (float32), the rates at p 0.5, damping 0.4 in float64, and the reference alone (float64,
    the slowest rate / 2, p 0.25, damping 0.02) on the same specimen: the scheme's error alone. p is
    the scenes' ``safety_factor`` (dt = p x the critical estimate, lowered with it at rebuilds).
    Errors: the peak, the curve to 1.2 x the reference's peak strain, and its pre-peak branch alone.
    Cost: the run's particle-steps, and its wall time alone estimated from ms per step measured
    alone on this device for each precision; the batch's own wall time is printed beside."""
    import warp as wp

    from dem_warp.apps.batch import Batch, SceneSpec, copy_model
    from dem_warp.specimen.concrete import concrete_model
    from dem_warp.apps.job import resolve_device
    from dem_warp.scene.materials import MORTAR
    from dem_warp.loading.run import make_run
    from dem_warp.specimen.files import Specimen
    device = resolve_device(args.device)
    test = THESIS_TESTS[args.scene]
    spec = Specimen.load(args.specimen)
    rates, ps, dampings = args.rates or [2.0, 5.0, 10.0, 20.0], args.ps or [0.5, 0.8], args.dampings or [0.1, 0.4]
    n = len(spec.radius)

    models = {}

    def model(precision):       # one model per precision, its copies share the static arrays
        if precision not in models:
            models[precision] = concrete_model(spec, mortar=MORTAR, precision=precision, device=device)
        return copy_model(models[precision])

    def specs(grid, precision):
        return [SceneSpec(model(precision),
                          test["protocol"](rate), {"record_every": test["record"](rate), "damping": d,
                                                   "safety_factor": p, "record_energy": False},
                          f"{rate:g}/s p{p:g} d{d:g} {precision}") for rate, p, d in grid]

    def run_batch(grid, precision):
        batch = Batch(specs(grid, precision))
        wp.synchronize_device(device)
        t = time.perf_counter()
        batch.run()
        wp.synchronize_device(device)
        wall = time.perf_counter() - t
        out = []
        for (rate, p, d), sc in zip(grid, batch.scenes):
            c = {k: np.asarray(v) for k, v in sc.run.runner.curve.items()}
            c = loading(c) if len(c.get("phase", [])) else c
            if args.scene == "tension":      # compression positive: tension's stress and strain < 0
                c = dict(c, axial_stress=-c["axial_stress"], axial_strain=-c["axial_strain"])
            out.append(({"strain_rate": rate, "p": p, "damping": d, "precision": precision, "spheres": n,
                         "outcome": "stable" if sc.error is None else f"failed: {type(sc.error).__name__}",
                         "steps": sc.sim.state.step, "particle_steps": sc.sim.state.step * n, "batch_s": wall,
                         "batch_size": len(grid)}, c))
        return out

    def ms_per_step(precision, steps=2000):
        run = make_run(model(precision), test["protocol"](5.0), record_every=500, damping=0.4, record_energy=False)
        run.sim.run(200)
        wp.synchronize_device(device)
        t = time.perf_counter()
        run.sim.run(steps)
        wp.synchronize_device(device)
        return 1e3 * (time.perf_counter() - t) / steps

    per_step = {pr: ms_per_step(pr) for pr in ("float32", "float64")}
    ref_rate = min(rates) / 2.0
    (ref_row, ref), = run_batch([(ref_rate, 0.25, 0.02)], "float64")
    s_ref = stress_of(ref, test["stress"])
    i_peak = int(np.argmax(s_ref))
    grid_e = np.linspace(0.0, 1.2 * ref["axial_strain"][i_peak], 50)
    peak_ref = float(s_ref.max())
    print(f"{args.specimen.name} ({n} spheres), mortar {args.scene} on {wp.get_device(device).name}; reference "
          f"float64, {ref_rate:g} /s, p 0.25, damping 0.02: peak {peak_ref / 1e6:.3f} MPa at "
          f"{100 * ref['axial_strain'][i_peak]:.4f} %, {ref_row['steps']} steps in {ref_row['batch_s']:.1f} s; "
          f"alone {per_step['float32']:.3f} ms/step (float32), {per_step['float64']:.3f} (float64)", flush=True)
    plan = [(list(itertools.product(rates, ps, [d])), "float32") for d in dampings]
    plan.append(([(r, 0.5, 0.4) for r in rates], "float64"))
    rows = []
    print(f"{'rate':>6s} {'p':>5s} {'damp':>5s} {'prec':>7s} {'steps':>8s} {'alone s':>8s} {'batch s':>8s} "
          f"{'peak MPa':>9s} {'peak err':>9s} {'curve err':>9s} {'pre-peak':>9s}  outcome")
    for grid, precision in plan:
        for row, c in run_batch(grid, precision):
            s = stress_of(c, test["stress"])
            row["peak_MPa"] = float(s.max() / 1e6)
            row["peak_error"] = float(abs(s.max() / peak_ref - 1.0))
            gap = np.interp(grid_e, c["axial_strain"], s) - np.interp(grid_e, ref["axial_strain"], s_ref)
            row["curve_error"] = float(np.sqrt(np.mean(gap ** 2)) / peak_ref)
            # the pre-peak branch alone (to the reference's peak strain): "peak right" apart from "post-peak right"
            row["pre_peak_error"] = float(np.sqrt(np.mean(gap[grid_e <= ref["axial_strain"][i_peak]] ** 2)) / peak_ref)
            row["wall_s"] = row["steps"] * per_step[precision] / 1e3       # alone, on this device
            rows.append(row)
            print(f"{row['strain_rate']:6.1f} {row['p']:5.2f} {row['damping']:5.2f} {precision:>7s} {row['steps']:8d} "
                  f"{row['wall_s']:8.2f} {row['batch_s']:8.2f} {row['peak_MPa']:9.3f} {row['peak_error']:9.2e} "
                  f"{row['curve_error']:9.2e} {row['pre_peak_error']:9.2e}  {row['outcome']}", flush=True)
    ok = pareto_front(rows, "wall time alone")
    if args.json:
        Path(args.json).write_text(json.dumps({"scene": args.scene, "specimen": args.specimen.name, "spheres": n,
                                               "device": str(wp.get_device(device).name), "ms_per_step": per_step,
                                               "reference": ref_row, "reference_peak": peak_ref, "rows": rows}, indent=1))
    if args.png:
        plot(ok, f"mortar {args.scene}, {args.specimen.stem} ({n} spheres), batched on "
                 f"{wp.get_device(device).name}", args.png, xlabel="wall time alone, estimated from ms/step (s)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", choices=list(SCENES) + ["tension"], default="compression")
    ap.add_argument("--specimen", type=Path, help="a thesis cube (thesis.py build): its grid in batches")
    ap.add_argument("--device", default="auto", help="with --specimen: cpu, cuda")
    ap.add_argument("--rates", type=float, nargs="+")
    ap.add_argument("--ps", type=float, nargs="+")
    ap.add_argument("--dampings", type=float, nargs="+")
    ap.add_argument("--damping-check", action="store_true", help="also the reference at twice its damping")
    ap.add_argument("--same-specimen", action="store_true",
                    help="reference and every run on the coarser specimen: the scheme's error alone")
    ap.add_argument("--png")
    ap.add_argument("--json")
    ap.add_argument("--replot", type=Path, help="a --specimen grid's JSON: its front and --png, without running")
    args = ap.parse_args()
    if args.replot is not None:
        return replot(args.replot, args.png)
    if args.specimen is not None:
        return thesis_grid(args)
    cfg = SCENES[args.scene]
    rates, ps, dampings = args.rates or cfg["rates"], args.ps or cfg["ps"], args.dampings or cfg["dampings"]
    coarse_scale, fine_scale = cfg["scales"]
    specimens = {s: cfg["specimen"](s) for s in cfg["scales"]}
    n_spheres = {s: len(specimens[s].radius) for s in cfg["scales"]}

    def one(rate, p, damping, scale=coarse_scale, precision="float32"):
        t = time.perf_counter()
        outcome, c, _, sim = run(specimens[scale], cfg["protocol"](rate), p, damping, record_every=cfg["record"](rate),
                                 precision=precision)
        c = loading(c)
        return {"strain_rate": rate, "p": p, "damping": damping, "spheres": n_spheres[scale], "precision": precision,
                "outcome": outcome, "wall_s": time.perf_counter() - t, "steps": sim.state.step,
                "particle_steps": sim.state.step * n_spheres[scale]}, c

    if args.same_specimen:
        fine_scale = coarse_scale
    ref_rate = min(rates) / 2.0
    ref_row, ref = one(ref_rate, 0.25, cfg["reference_damping"], fine_scale, "float64")
    s_ref = stress_of(ref, cfg["stress"])
    i_peak = int(np.argmax(s_ref))
    end = ref["axial_strain"][-1] if cfg["stress"] == "deviator" else 1.2 * ref["axial_strain"][i_peak]
    grid = np.linspace(0.0, end, 50)
    peak_ref = float(s_ref.max())
    print(f"{cfg['title']}; reference: {ref_row['spheres']} spheres, float64, {ref_rate:g} /s, p 0.25, damping "
          f"{cfg['reference_damping']}: peak {peak_ref / 1e6:.2f} MPa at {ref['axial_strain'][i_peak]:.4e}, "
          f"{ref_row['steps']} steps in {ref_row['wall_s']:.1f} s", flush=True)

    def score(row, c):
        s = stress_of(c, cfg["stress"])
        row["peak_error"] = float(abs(s.max() / peak_ref - 1.0))
        row["curve_error"] = float(np.sqrt(np.mean((np.interp(grid, c["axial_strain"], s) -
                                                    np.interp(grid, ref["axial_strain"], s_ref)) ** 2)) / peak_ref)
        row["peak_MPa"] = float(s.max() / 1e6)
        return row

    plan = [(r, p, d, coarse_scale, "float32") for r, p, d in itertools.product(rates, ps, dampings)]
    plan += [(r, 0.5, 0.4, coarse_scale, "float64") for r in rates]
    if fine_scale != coarse_scale:
        plan += [(r, 0.5, 0.4, fine_scale, "float32") for r in rates]
    if args.damping_check:
        plan.append((ref_rate, 0.25, 2 * cfg["reference_damping"], fine_scale, "float64"))
    print(f"{'rate':>6s} {'p':>5s} {'damp':>5s} {'spheres':>7s} {'prec':>7s} {'wall s':>8s} {'steps':>8s} "
          f"{'peak MPa':>9s} {'peak err':>9s} {'curve err':>9s} {'pre-peak':>9s}  outcome")
    rows = []
    for rate, p, d, scale, precision in plan:
        row, c = one(rate, p, d, scale, precision)
        rows.append(score(row, c))
        print(f"{rate:6.1f} {p:5.2f} {d:5.2f} {row['spheres']:7d} {precision:>7s} {row['wall_s']:8.1f} "
              f"{row['steps']:8d} {row['peak_MPa']:9.2f} {row['peak_error']:9.2e} {row['curve_error']:9.2e}  "
              f"{row['outcome']}", flush=True)
    ok = pareto_front(rows, "wall time")
    if args.json:
        Path(args.json).write_text(json.dumps({"scene": args.scene, "reference": ref_row, "reference_peak": peak_ref,
                                               "rows": rows}, indent=1))
    if args.png:
        plot(ok, cfg["title"], args.png)


def pareto_front(rows, time_name):
    """The stable runs, each marked ``pareto`` when no other is both faster and more accurate in
    the curve norm; the front printed."""
    ok = [r for r in rows if r["outcome"] == "stable"]
    for r in ok:
        r["pareto"] = not any(o["wall_s"] < r["wall_s"] and o["curve_error"] < r["curve_error"] for o in ok)
    print(f"Pareto front ({time_name}, curve error):")
    for r in sorted((r for r in ok if r["pareto"]), key=lambda r: r["wall_s"]):
        print(f"   {r['wall_s']:7.2f} s  {r['curve_error']:.2e}  (rate {r['strain_rate']:g}, p {r['p']:g}, "
              f"damping {r['damping']:g}, {r['spheres']} spheres, {r['precision']})")
    return ok


def replot(path: Path, png: str | None) -> None:
    """A thesis-cube grid written by ``--specimen ... --json`` (on a host without matplotlib,
    say): its front printed and its figure drawn here."""
    d = json.loads(path.read_text())
    ok = pareto_front(d["rows"], "wall time alone")
    if png:
        plot(ok, f"mortar {d['scene']}, {Path(d['specimen']).stem} ({d['spheres']} spheres), batched on "
                 f"{d['device']}", png, xlabel="wall time alone, estimated from ms/step (s)")


def plot(ok, title, path, xlabel="wall time on one CPU core (s)"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.8))
    marker = {"float32": "o", "float64": "s"}
    sizes = sorted({r["spheres"] for r in ok})
    for r in ok:
        ax.scatter(r["wall_s"], max(r["curve_error"], 1e-6), marker=marker[r["precision"]],
                   c="tab:red" if r["pareto"] else "tab:blue", s=22 if r["spheres"] == sizes[0] else 55,
                   edgecolors="k" if r["spheres"] != sizes[0] else "none")
    front = sorted((r for r in ok if r["pareto"]), key=lambda r: r["wall_s"])
    ax.plot([r["wall_s"] for r in front], [max(r["curve_error"], 1e-6) for r in front], "r-")
    for r in front:
        ax.annotate(f"{r['strain_rate']:g}/s p{r['p']:g} d{r['damping']:g}", (r["wall_s"], r["curve_error"]),
                    fontsize=7, textcoords="offset points", xytext=(4, 4))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("RMS curve error / reference peak")
    sized = f", large markers {sizes[-1]} spheres" if len(sizes) > 1 else ""
    ax.set_title(f"{title}\nsquares float64{sized}; Pareto front in red", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
