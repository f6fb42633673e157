"""Where the explicit scheme fails, and where it stays accurate (the stability map).

    python -m benchmarks.studies.stability_map [--png map.png] [--json map.json]

On the 392-sphere Jerier cube of mortar (thesis Table 4):
  1. time step (dt = p sqrt(m/K_eq), p from 0.25 to 2) x local damping (0 to 0.8): an elastic
     compression to 1e-3; outcome (the divergence guard's cause, or stable) and the error of
     the secant modulus against p = 0.25, damping 0.05, 2 /s;
  2. strain rate (2 to 2000 /s) x damping: compression past the peak; error of the peak against
     2 /s with the same damping, the largest kinetic / elastic energy, and the guard's warning;
  3. softening zeta from 10 down to 0 (brittle) in tension: peak and post-peak;
  4. hydrostatic pressure up to 1 GPa without and with compaction: completes or not, the
     largest compressive link strain;
  5. precision at tiny strains: glued-platen tension to 2e-6 in about 3,000 steps after a rigid
     motion of the whole specimen (0 to 10 mm), float32 and float64: error of the secant modulus
     at the end against float64 without the motion, and the guard's warning.
Prints tables; ``--png`` draws maps 1 and 2; ``--sections 5`` runs only some of them.
"""
from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

import dem_warp as dw  # noqa: E402
from benchmarks.harness import run_at_fraction as run  # noqa: E402
from dem_warp.specimen.build import small_cube  # noqa: E402
from dem_warp.loading.platens import GluedPlatens  # noqa: E402
from dem_warp.scene.materials import MORTAR, Compaction  # noqa: E402
from dem_warp.loading.measure import Measurement  # noqa: E402
from dem_warp.loading.runner import Protocol, Runner  # noqa: E402
from dem_warp.specimen.concrete import concrete_model  # noqa: E402


def tension_after_rigid_motion(spec, precision, offset, strain=2e-6, steps=3000):
    """Secant modulus at the last point (Pa) of a glued-platen tension to ``strain`` after the
    whole specimen moved by ``offset`` (m) along x, y, z; and the guard's warnings."""
    model = concrete_model(spec, precision=precision)
    sim = dw.Simulator(model, damping=0.4)
    frame = GluedPlatens(model)
    sim.add_loading(frame)
    sim.state.u.assign(np.full((model.n_spheres, 3), offset / np.sqrt(3.0)))
    p = Protocol(kind="uniaxial_tension", strain_rate=strain / (steps * sim.dt), max_strain=strain, peak_drop=0.0,
                 max_steps=int(1.2 * steps))
    runner = Runner(sim, p, frame, Measurement(sim, frame), record_every=300)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        runner.run()
    strain_end = runner.curve["axial_strain"][-1]
    secant = float(runner.curve["axial_stress"][-1] / strain_end) if strain_end != 0.0 else float("nan")
    return secant, [str(w.message).split(":")[0] for w in caught if w.category is dw.QuasiStaticWarning]


def secant_modulus(c):
    load = (c["phase"] == c["phase"].max()) & (c["axial_strain"] > 0)
    return float(np.polyfit(c["axial_strain"][load], c["axial_stress"][load], 1)[0]) if load.sum() > 2 else np.nan


def precision_at_tiny_strains(spec, out) -> None:
    rows = []
    print("5. precision at tiny strains (tension to 2e-6 in 3,000 steps after a rigid motion)")
    reference, _ = tension_after_rigid_motion(spec, "float64", 0.0)
    for precision in ("float32", "float64"):
        for offset in (0.0, 1e-4, 1e-3, 1e-2):
            stress, warned = tension_after_rigid_motion(spec, precision, offset)
            rows.append({"precision": precision, "offset_m": offset, "modulus_error": abs(stress / reference - 1.0),
                         "warned": warned})
            result = (f"modulus error {rows[-1]['modulus_error']:.2e} ({stress / 1e9:6.2f} GPa)" if stress == stress
                      else "no strain at all: every increment lost")
            print(f"   {precision} after {offset * 1e3:5.1f} mm: {result} {warned}", flush=True)
    out["precision"] = rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--png")
    ap.add_argument("--json")
    ap.add_argument("--sections", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    args = ap.parse_args()
    spec = small_cube()
    out = {}
    if 5 in args.sections:
        precision_at_tiny_strains(spec, out)
    if args.sections == [5]:
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1, default=float))
        return
    # 1. time step x damping
    elastic = Protocol(strain_rate=20.0, max_strain=1e-3, peak_drop=0.0, seating_stress=0.0)
    _, c_ref, _, _ = run(spec, Protocol(strain_rate=2.0, max_strain=1e-3, peak_drop=0.0, seating_stress=0.0), 0.25,
                         0.05, record_every=500)
    e_ref = secant_modulus(c_ref)
    ps, dampings = [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0], [0.0, 0.05, 0.2, 0.4, 0.8]
    rows = []
    print(f"1. time step x damping (elastic compression to 1e-3 at 20 /s; reference modulus {e_ref / 1e9:.2f} GPa)")
    for p in ps:
        for d in dampings:
            outcome, c, _, _ = run(spec, elastic, p, d)
            err = abs(secant_modulus(c) / e_ref - 1.0) if outcome == "stable" else np.nan
            rows.append({"p": p, "damping": d, "outcome": outcome, "modulus_error": err})
            print(f"   p = {p:4.2f} damping = {d:4.2f}: {outcome:40s} modulus error {err:.2e}", flush=True)
    out["time_step"] = rows
    # 2. strain rate x damping
    rates, dampings2 = [2.0, 20.0, 200.0, 2000.0], [0.05, 0.2, 0.4, 0.8]
    rows = []
    print("2. strain rate x damping (compression past the peak)")
    for d in dampings2:
        peak_ref = None
        for rate in rates:
            prot = Protocol(strain_rate=rate, max_strain=0.01, peak_drop=0.8)
            outcome, c, s, _ = run(spec, prot, 0.5, d, record_every=max(20, int(2000 / rate)))
            peak = float(np.max(c["axial_stress"]))
            peak_ref = peak if peak_ref is None else peak_ref
            kin = float(np.max(c["kinetic_ratio"][c["phase"] == c["phase"].max()]))
            rows.append({"strain_rate": rate, "damping": d, "outcome": outcome, "peak_MPa": peak / 1e6,
                         "peak_error": abs(peak / peak_ref - 1.0), "max_kinetic_ratio": kin, "warned": s["warned"]})
            print(f"   rate = {rate:7.1f} /s damping = {d:4.2f}: {outcome:8s} peak {peak / 1e6:7.2f} MPa "
                  f"(error {rows[-1]['peak_error']:.2e}), max kinetic/elastic {kin:.2e} {s['warned']}", flush=True)
    out["strain_rate"] = rows
    # 3. softening
    rows = []
    print("3. softening zeta (tension at 20 /s)")
    for zeta in [10.0, 1.0, 1e-2, 1e-4, 0.0]:
        outcome, c, s, _ = run(spec, Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=3e-3,
                                              peak_drop=0.3), mortar=MORTAR.with_(softening=zeta))
        peak = float(-np.min(c["axial_stress"]))
        rows.append({"softening": zeta, "outcome": outcome, "peak_MPa": peak / 1e6,
                     "strain_at_peak": float(-c["axial_strain"][np.argmin(c["axial_stress"])]),
                     "final_broken": float(c["broken_link_fraction"][-1]), "warned": s["warned"]})
        print(f"   zeta = {zeta:7.0e}: {outcome:8s} peak {peak / 1e6:6.2f} MPa at {rows[-1]['strain_at_peak']:.2e}, "
              f"broken {rows[-1]['final_broken']:.3f} {s['warned']}", flush=True)
    out["softening"] = rows
    # 4. confinement
    rows = []
    print("4. hydrostatic pressure (ramp 2e12 Pa/s)")
    for comp in (None, Compaction()):
        for pressure in (1e8, 3e8, 1e9):
            outcome, c, s, sim = run(spec, Protocol(kind="hydrostatic", pressure=pressure, stress_rate=2e12),
                                     compaction=comp)
            strain = float(-np.min(sim.link_strains())) if outcome == "stable" else np.nan
            rows.append({"compaction": comp is not None, "pressure_MPa": pressure / 1e6, "outcome": outcome,
                         "volumetric_strain": float(c["volumetric_strain"][-1]), "max_link_compression": strain})
            print(f"   compaction {str(comp is not None):5s} p = {pressure / 1e6:6.0f} MPa: {outcome:8s} "
                  f"eps_v {rows[-1]['volumetric_strain']:.3e}, largest link compression {strain:.3e}", flush=True)
    out["confinement"] = rows
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
        ax = axes[0]
        for r in out["time_step"]:
            ok = r["outcome"] == "stable"
            err = r["modulus_error"]
            color = "tab:red" if not ok else ("tab:green" if err < 0.01 else "tab:orange")
            ax.scatter(r["p"], r["damping"], c=color, s=160, marker="s" if ok else "x")
            if ok:
                ax.annotate(f"{100 * err:.1f}%", (r["p"], r["damping"]), textcoords="offset points", xytext=(0, 9),
                            ha="center", fontsize=7)
        ax.set_xlabel("p = dt / sqrt(m / K_eq)")
        ax.set_ylabel("local damping")
        ax.set_title("elastic compression: green < 1 % modulus error,\norange >= 1 %, red x diverged")
        ax = axes[1]
        for r in out["strain_rate"]:
            err = r["peak_error"]
            color = "tab:green" if err < 0.02 and not r["warned"] else ("tab:orange" if err < 0.1 else "tab:red")
            ax.scatter(r["strain_rate"], r["damping"], c=color, s=160, marker="s")
            ax.annotate(f"{100 * err:.1f}%", (r["strain_rate"], r["damping"]), textcoords="offset points",
                        xytext=(0, 9), ha="center", fontsize=7)
        ax.set_xscale("log")
        ax.set_xlabel("axial strain rate (1/s)")
        ax.set_ylabel("local damping")
        ax.set_title("compression peak vs 2 /s: green < 2 % and quasi-static,\norange < 10 %, red >= 10 %")
        fig.tight_layout()
        fig.savefig(args.png, dpi=120)


if __name__ == "__main__":
    main()
