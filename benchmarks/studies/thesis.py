"""The thesis reproduced (Verga 2010, ch. 4; MODEL.md §7-8): rock, mortar and concrete.

Three steps, each one command:

  python -m benchmarks.studies.thesis build  --out DIR              # specimens (gmsh, scipy: CPU host)
  python -m benchmarks.studies.thesis run    --out DIR [--size coarse|fine] [--only mortar,concrete]
                                     [--tests key|all] [--device cpu|cuda] [--workers N]
  python -m benchmarks.studies.thesis report --out DIR [DIR ...] [--docs docs/THESIS.md] [--figures DIR]

Specimens: the thesis' 2.5 cm cube. "coarse": radii 0.91 x the thesis' bounds (0.336-1.008
mm), which gives about the thesis' 9,449 spheres with our packing (its own bounds give 7,117);
"fine": radii 0.51 x, about 56,500 spheres (thesis: 53,784). Mortar and rock use the packing
with one phase; concrete the same packing with a synthetic mesostructure (MODEL.md §2).
Parameters: Tables 3 and 4 (``dem_warp.scene.materials``); the interface rules of MODEL.md §2.
Compaction (MODEL.md §4, our constants) is on for the hydrostatic test and for confinements
of 300 MPa and more, off below. ``run`` works without dask (one task after the other) on a
host that lacks it; each material is a sweep (``dem_warp.apps.sweep``) with its own table.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import re
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from dem_warp.scene.materials import PACKING_MICRO_MACRO, ROCK, THESIS_MICRO_MACRO, THESIS_RULE_PORES_REMOVED
from dem_warp.scene.params import ModelOptions, SpecimenOptions
from dem_warp.apps.sweep import run_serial, run_sweep

SIZES = {"coarse": 0.91, "fine": 0.51, "large": 0.36, "million": 0.19}
VOXEL = {"coarse": 1e-4, "fine": 5.2e-5, "large": 5.2e-5, "million": 5.2e-5}    # m: synthetic volume resolution (thesis scan: 52 um)
R_MIN, R_MAX = 0.369e-3, 1.108e-3
TENSION_RATE, COMPRESSION_RATE, TRIAXIAL_RATE = 5.0, 5.0, 10.0
RAMP_RATE = 5e11            # Pa/s: confinement and hydrostatic ramps
COMPACTION_FROM = 300e6     # Pa: compaction on at and above this confinement

# material -> tests, as in the thesis' figures 25-35
TESTS = {
    "rock": [("tension", 0.0), ("compression", 0.0), ("triaxial", 50e6)],
    "mortar": [("tension", 0.0), ("compression", 0.0), ("triaxial", 60e6), ("triaxial", 120e6),
               ("triaxial", 300e6), ("triaxial", 650e6)],
    "concrete": [("tension", 0.0), ("compression", 0.0), ("hydrostatic", 650e6), ("triaxial", 50e6),
                 ("triaxial", 100e6), ("triaxial", 500e6), ("triaxial", 650e6)],
}
KEY_TESTS = {"tension", "compression"}
# the concrete with identified mortar parameters (``run --identified FILE``, the JSON that
# ``dem-warp identify --out`` writes); its tension is loaded at 2 /s as in the identification
TESTS["concrete_identified"] = TESTS["concrete"]
IDENTIFIED_TENSION_RATE = 2.0


def overrides_of(test: str, stress: float, tension_rate: float = TENSION_RATE) -> dict:
    """Scene overrides of one test (dotted keys, SI)."""
    if test == "tension":
        return {"protocol.kind": "uniaxial_tension", "protocol.strain_rate": tension_rate,
                "protocol.max_strain": 0.004, "protocol.peak_drop": 0.4,
                "output.record_every": 50}    # the peak's strain to about 1e-5 at 5 /s
    if test == "compression":
        return {"protocol.kind": "uniaxial_compression", "protocol.strain_rate": COMPRESSION_RATE,
                "protocol.max_strain": 0.015, "protocol.peak_drop": 0.6}
    if test == "hydrostatic":
        return {"protocol.kind": "hydrostatic", "protocol.pressure": stress, "protocol.stress_rate": RAMP_RATE,
                "physics.compaction": True}
    return {"protocol.kind": "triaxial_compression", "protocol.confinement": stress,
            "protocol.stress_rate": RAMP_RATE, "protocol.strain_rate": TRIAXIAL_RATE,
            "protocol.max_strain": 0.04, "protocol.peak_drop": 0.9,
            "physics.compaction": stress >= COMPACTION_FROM}


def base_scene(material: str, specimen_file: Path, identified: Path | None = None, checkpoint_every: int = 0) -> dict:
    mats = {}
    if material == "rock":     # the one-phase packing with the rock's parameters
        mats = {"mortar": {k: v for k, v in asdict(ROCK).items() if k != "name"}}
    if material == "concrete_identified":
        mats = {"mortar": json.loads(identified.read_text())["material"]}
    return {"specimen": {"file": specimen_file.name}, "materials": mats,      # relative to the run folder
            "output": {"record_every": 500, "plots": False, "checkpoint_every": checkpoint_every}}


def specimen_files(out: Path, size: str) -> dict:
    return {"one_phase": out / f"specimen_{size}_one_phase.h5", "concrete": out / f"specimen_{size}_concrete.h5"}


def tasks_of(material: str, which: str, select: str = "") -> list[dict]:
    rate = IDENTIFIED_TENSION_RATE if material == "concrete_identified" else TENSION_RATE
    return [overrides_of(t, s, rate) for t, s in TESTS[material]
            if (which == "all" or t in KEY_TESTS) and selects(select, label_of(t, s))]


def selects(select: str, label: str) -> bool:
    """Whether `select` is in `label` as whole words: "triaxial 50" is not "triaxial 500 MPa"."""
    return not select or re.search(rf"(?<!\w){re.escape(select)}(?!\w)", label) is not None


def label_of(test: str, stress: float) -> str:
    return test if stress == 0.0 else f"{test} {stress / 1e6:.0f} MPa"


def concrete_cube(size: str, edge: float = 0.025):
    """(specimen, build report) of the thesis concrete cube of ``edge`` at the sphere size
    ``size``: the thesis' radii x SIZES[size], the synthetic mesostructure at VOXEL[size], seed 0."""
    from dem_warp.specimen.build import build_specimen
    s = SIZES[size]
    return build_specimen("box", edge, r_min=R_MIN * s, r_max=R_MAX * s, mesostructure="synthetic",
                          voxel_size=VOXEL[size], seed=0)


def build(args) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    for size in args.sizes:
        spec, rep = concrete_cube(size)
        files = specimen_files(args.out, size)
        spec.save(files["concrete"])
        one_phase_of(spec).save(files["one_phase"])
        info = {"n_spheres": rep["n_spheres"], "links_per_sphere": rep["links_per_sphere"],
                "interaction_radius": rep["interaction_radius"], "sphere_fractions": rep.get("sphere_fractions"),
                "link_repartition": rep.get("link_repartition")}
        (args.out / f"specimen_{size}.json").write_text(json.dumps(info, indent=1))
        print(f"{size}: {rep['n_spheres']} spheres, links/sphere {rep['links_per_sphere']:.2f}, "
              f"sphere fractions {rep.get('sphere_fractions')}")


def one_phase_of(spec):
    """The same packing with one phase (mortar everywhere): the mortar and rock specimens."""
    from dem_warp.specimen.files import Specimen
    return Specimen(spec.center, spec.radius, np.zeros_like(spec.phase), np.full_like(spec.aggregate, -1),
                    spec.shape, spec.domain_min, spec.domain_max, dict(spec.attrs, mesostructure=""),
                    spec.sphere_type)


def one_phase(args) -> None:
    """Write specimen_SIZE_one_phase.h5 beside each specimen_SIZE_concrete.h5 that lacks it (a
    host without gmsh gets the concrete files only)."""
    from dem_warp.specimen.files import Specimen
    for size in SIZES:
        files = specimen_files(args.out, size)
        if files["concrete"].exists() and not files["one_phase"].exists():
            one_phase_of(Specimen.load(files["concrete"])).save(files["one_phase"])
            print(f"{files['one_phase']} written")


def run(args) -> None:
    from dem_warp.apps.cli import parse_overrides
    from dem_warp.apps.sweep import apply_overrides
    files = specimen_files(args.out, args.size)
    if args.identified is not None:
        if not args.identified.exists():
            sys.exit(f"{args.identified} does not exist (write it with 'dem-warp identify --out').")
        args.only = ["concrete_identified"]
    batched = []          # with --batch: every material's tests in the same batches
    settings = parse_overrides(args.set)      # --set: on top of every test, e.g. specimen.keep_pores=true
    for material in args.only:
        spec = files["concrete" if material.startswith("concrete") else "one_phase"]
        if not spec.exists():
            sys.exit(f"{spec} does not exist: run 'thesis.py build --out {args.out}' first.")
        base, tasks = base_scene(material, spec, args.identified, args.checkpoint_every), tasks_of(material, args.tests, args.select)
        if args.law == "written":       # the law exactly as MODEL.md §4 writes it, the first table's concrete
            base = apply_overrides(base, {**WRITTEN_PHYSICS, **THESIS_RULE_PORES_REMOVED})
        if settings:
            base = apply_overrides(base, settings)
        if not tasks:
            continue
        where = args.out / args.size / material
        if args.batch:
            batched.append((material, (base, tasks, where)))
            continue
        if args.workers != 1 and importlib.util.find_spec("distributed") is not None:
            rows = run_sweep(base, tasks, where, base_dir=args.out, workers=args.workers, device=args.device)
        else:
            rows = run_serial(base, tasks, where, base_dir=args.out, device=args.device)
        print_rows(args.size, material, rows)
    if batched:
        import time
        from dem_warp.apps.sweep import run_batched_sweeps
        t = time.perf_counter()
        timings = []
        tables = run_batched_sweeps([sweep for _, sweep in batched], base_dir=args.out, device=args.device,
                                    timings=timings)
        for (material, _), rows in zip(batched, tables):
            print_rows(args.size, material, rows)
        print(f"{sum(len(t) for t in tables)} tests in batches: {time.perf_counter() - t:.1f} s", flush=True)
        for tm in timings:        # where each batch's time went (dem_warp.apps.batch.Batch.timing)
            print(f"  batch of {tm['places']} places for {tm['scenes']} scenes, {tm['spheres']:,} spheres: "
                  f"{tm['steps']:,} steps in {tm['launches']:,} launches, device {tm['device_s']:.1f} s (launching the "
                  f"read ahead {tm['ahead_s']:.1f} s), host {tm['host_s']:.1f} s", flush=True)


def print_rows(size: str, material: str, rows: list[dict]) -> None:
    """A line per task; a triaxial's peak as q = sigma_1 - sigma_3 and sigma_1 apart."""
    for r in rows:
        peak = r.get("peak_axial_stress", float("nan"))
        q = r.get("peak_deviator", float("nan"))
        shown = (f"q {abs(q) / 1e6:8.2f} MPa, sigma_1 {abs(peak) / 1e6:8.2f} MPa" if "triaxial" in r["task"]
                 else f"peak {abs(peak) / 1e6:8.2f} MPa")
        print(f"{size:<7} {material:<9} {r['task'][:60]:<60} {r['status']:<15} "
              f"{shown}  strain {abs(r.get('peak_axial_strain', np.nan)) * 100:7.4f} %  "
              f"{r.get('wall_time_s', np.nan):8.1f} s  {r.get('error', '')}", flush=True)


# ---------------------------------------------------------------------------------------------
# variants: the readings of the text that MODEL.md §9 leaves open, side by side on one specimen

# name -> scene overrides (dotted keys) on top of each test's own. "written" is the law as
# MODEL.md §4 writes it, with the thesis' micro-macro constants and the concrete of the first
# tables (the thesis' interface rule, pores removed); every other variant changes one thing of it,
# or two ("micro_macro+..."); "default" is the scene defaults (the chosen model)
WRITTEN_PHYSICS = {"physics.softening_shear": "kept", "physics.shear_rupture": False}
WRITTEN = {"model.alpha": THESIS_MICRO_MACRO.alpha, "model.beta": THESIS_MICRO_MACRO.beta,
           "model.gamma": THESIS_MICRO_MACRO.gamma, **WRITTEN_PHYSICS, **THESIS_RULE_PORES_REMOVED}
_MM = {"model.alpha": PACKING_MICRO_MACRO.alpha, "model.beta": PACKING_MICRO_MACRO.beta,
       "model.gamma": PACKING_MICRO_MACRO.gamma}
_ONE = {"cohesion_scaled": {"physics.softening_shear": "cohesion_scaled"},
        "scaled": {"physics.softening_shear": "scaled"},
        "cohesion_lost": {"physics.softening_shear": "cohesion_lost"},
        "shear_rupture": {"physics.shear_rupture": True},
        "damping_0": {"solver.damping": 0.0}, "damping_0.02": {"solver.damping": 0.02},
        "damping_0.1": {"solver.damping": 0.1}, "rate_1": {"protocol.strain_rate": 1.0},
        "links_10": {"model.links_per_sphere": 10.0}, "links_14": {"model.links_per_sphere": 14.0},
        "micro_macro": _MM}
VARIANTS = {"written": dict(WRITTEN), **{name: {**WRITTEN, **o} for name, o in _ONE.items()},
            **{f"micro_macro+{name}": {**WRITTEN, **_MM, **_ONE[name]}
               for name in ("cohesion_lost", "shear_rupture", "damping_0.02")},
            "default": {}, "identified": {}}


def identified_overrides(material: str) -> dict:
    """Scene overrides for the parameters identified with the default law (dem_warp.scene.materials):
    the mortar's in the mortar slot, the rock's in the rock slot (or in the mortar slot of the
    one-phase rock specimen)."""
    from dem_warp.scene.materials import MORTAR_IDENTIFIED, ROCK_IDENTIFIED
    if material == "rock":
        return {"materials.mortar.tensile_strength": ROCK_IDENTIFIED.tensile_strength,
                "materials.mortar.cohesion": ROCK_IDENTIFIED.cohesion}
    out = {"materials.mortar.tensile_strength": MORTAR_IDENTIFIED.tensile_strength,
           "materials.mortar.cohesion": MORTAR_IDENTIFIED.cohesion}
    if material == "concrete":
        out.update({"materials.rock.tensile_strength": ROCK_IDENTIFIED.tensile_strength,
                    "materials.rock.cohesion": ROCK_IDENTIFIED.cohesion})
    return out


# the settings an ``identified`` variant's name may carry: identified_p0.25_d0.1_r2.5; a flag
# (``k``: the pore spheres kept as mortar) takes no number, or 0 (``k0``: removed)
SETTING_TOKENS = {"p": "solver.safety_factor", "d": "solver.damping", "r": "protocol.strain_rate",
                  "z": "model.interface_zone", "f": "model.interface_factor"}
FLAG_TOKENS = {"k": "specimen.keep_pores"}


def variant_overrides(material: str, variant: str) -> dict:
    """The scene overrides of a variant. ``identified`` and ``default`` may carry settings after
    them: ``identified_p0.25`` at the time-step factor p = 0.25, ``identified_d0.1`` at damping 0.1,
    ``identified_r2.5`` at the strain rate 2.5 /s, ``identified_p0.25_d0.1`` at both (MODEL.md §5),
    to see whether a peak is converged in them; ``default_z0.0005`` with an interface zone 0.5 mm
    thick (MODEL.md §2); ``default_k`` with the pore spheres kept as mortar, ``default_z0_k0`` the
    thesis' interface rule with the pores removed (the default before the zone)."""
    base, *tokens = variant.split("_")
    if base in ("identified", "default"):
        fixed = identified_overrides(material) if base == "identified" else {}
        flag_tokens = [t for t in tokens if t[0] in FLAG_TOKENS and t[1:] in ("", "0")]
        flags = {FLAG_TOKENS[t[0]]: t[1:] != "0" for t in flag_tokens}
        settings = {SETTING_TOKENS[t[0]]: float(t[1:]) for t in tokens if t not in flag_tokens}
        return {**fixed, **settings, **flags}
    return VARIANTS[variant]


# (material, test) pairs of the experiment matrix
MATRIX = [("mortar", "tension"), ("mortar", "compression"), ("rock", "tension"), ("rock", "compression"),
          ("concrete", "tension"), ("concrete", "compression")]


def link_geometry(job) -> tuple[np.ndarray, np.ndarray]:
    """Mid-points (m) and unit normals of every link in the current configuration."""
    m, s = job.model, job.sim.state
    a, b = m.link_pairs()
    x = m.centers + s.u.numpy().astype(np.float64)
    d = x[b] - x[a]
    return 0.5 * (x[a] + x[b]), d / np.linalg.norm(d, axis=1)[:, None]


def band_fraction(z: np.ndarray, width: float) -> tuple[float, float]:
    """Largest share of the points ``z`` in one window of ``width`` (a crack band), and its
    centre: about width / height for damage spread through the specimen, near 1 for one crack."""
    if len(z) == 0:
        return 0.0, float("nan")
    z = np.sort(z)
    hi = np.searchsorted(z, z + width, side="right")
    i = int(np.argmax(hi - np.arange(len(z))))
    return float((hi[i] - i) / len(z)), float(z[i] + 0.5 * width)


def run_variant(material: str, test: str, variant: str, spec_file: Path, device: str | None,
                links_out: Path | None = None) -> dict:
    """One test of the matrix: peak, strains, and where the softening and broken links are at the
    peak and at the end (MODEL.md §6; issue 'localisation')."""
    import time

    from dem_warp.apps.job import Job, resolve_device
    from dem_warp.specimen.files import Specimen
    from dem_warp.apps.sweep import apply_overrides
    from dem_warp.scene.schema import scene_from_dict
    from dem_warp.kernels.constants import BROKEN, SOFTENING
    extra = variant_overrides(material, variant)
    kind, _, stress = test.partition(":")          # e.g. 'triaxial:60e6' (confinement, Pa)
    raw = apply_overrides(base_scene(material, spec_file), {**overrides_of(kind, float(stress or 0.0)), **extra})
    scene = scene_from_dict(raw, spec_file.parent)
    job = Job(scene, Specimen.load(spec_file), resolve_device(device or "auto"))
    state_at_peak = {}

    def on_record(run, point):
        if run.rs.peak_index == len(run.curve["step"]) - 1:      # a new peak: keep the link states
            state_at_peak["state"] = job.sim.state.link_state.numpy().copy()
    job.runner.on_record = on_record
    t0 = time.perf_counter()
    summary = job.runner.run()
    wall = time.perf_counter() - t0
    c = {k: np.asarray(v) for k, v in job.runner.curve.items()}
    load = c["phase"] == c["phase"].max()
    i = int(np.argmax(np.abs(c["axial_stress"] - c["lateral_stress"]) * load))
    mid, normal = link_geometry(job)
    final = job.sim.state.link_state.numpy()
    broken = final >= int(BROKEN)
    height = float(job.model.centers[:, 2].max() - job.model.centers[:, 2].min())
    width = 4.0 * job.model.r_max
    band, where = band_fraction(mid[broken, 2], width)
    peak_state = state_at_peak.get("state", final)
    if links_out is not None:     # where the links are, and their states at the peak and at the end
        np.savez_compressed(links_out, mid=mid.astype(np.float32), origin=job.model.origin, state_peak=peak_state,
                            state_final=final, normal=normal.astype(np.float32))
    row = {"material": material, "test": test, "variant": variant, "n_spheres": job.model.n_spheres,
           "device": str(job.model.device), "peak": float(abs(summary.get("peak_axial_stress", np.nan))),
           "peak_deviator": float(summary.get("peak_deviator", np.nan)),
           "strain_at_peak": float(abs(c["axial_strain"][i] - c["axial_strain"][int(np.argmax(load)) - 1]
                                       if np.argmax(load) > 0 else abs(c["axial_strain"][i]))),
           "gauge_strain_at_peak": float(abs(c["gauge_axial_strain"][i])),
           "softening_at_peak": float(np.mean(peak_state == int(SOFTENING))),
           "broken_at_peak": float(np.mean(peak_state >= int(BROKEN))),
           "broken_final": float(np.mean(broken)), "band_fraction": band, "band_z": where - job.model.origin[2],
           "band_width_over_height": width / height,
           "mean_abs_nz_broken": float(np.mean(np.abs(normal[broken, 2]))) if broken.any() else float("nan"),
           "stop": (summary.get("stops") or [""])[-1], "steps": job.sim.state.step, "wall_s": wall,
           "links_per_sphere": float(job.model.links_per_sphere),
           "reading": {"interface_zone": job.scene["model"]["interface_zone"],      # the concrete's (MODEL.md §2)
                       "interface_factor": job.scene["model"]["interface_factor"],
                       "keep_pores": job.scene["specimen"]["keep_pores"]}}
    return row


# the concrete's reading of rows written before they recorded it (before the zone became the default)
EARLIER_READING = {key.split(".")[1]: value for key, value in THESIS_RULE_PORES_REMOVED.items()}


def reading_label(row: dict) -> str:
    """The variant of a row, and for ``default`` / ``identified`` ones the concrete's reading it
    ran with (a row that does not record it ran before the zone became the default)."""
    variant = row["variant"]
    if row.get("material") != "concrete" or variant.split("_")[0] not in ("default", "identified"):
        return variant
    r = row.get("reading")
    if r is None:           # the earlier defaults, with the variant's own settings on top
        named = {key.split(".")[1]: value for key, value in variant_overrides("concrete", variant).items()}
        r = {key: named.get(key, value) for key, value in EARLIER_READING.items()}
    zone = "thesis' interface" if r["interface_zone"] == 0 else f"zone {1e3 * r['interface_zone']:g} mm"
    label = f"{zone}, factor {r['interface_factor']:g}, pores {'kept' if r['keep_pores'] else 'removed'}"
    now = (ModelOptions.interface_zone, ModelOptions.interface_factor, SpecimenOptions.keep_pores)
    if (r["interface_zone"], r["interface_factor"], r["keep_pores"]) == now:
        label += " (the default)"
    return label if variant.startswith("default") else f"identified, {label}"


def variants(args) -> None:
    files = specimen_files(args.out, args.size)
    table = args.json or args.out / f"variants_{args.size}.json"
    rows = json.loads(table.read_text()) if table.exists() else []
    done = {(r["material"], r["test"], r["variant"]) for r in rows}
    pairs = [p for p in MATRIX if p[0] in args.only and p[1] in args.tests]
    pairs += [(m, t) for t in args.tests if ":" in t for m in args.only]        # triaxials: 'triaxial:60e6'
    for variant in args.variants:
        for material, test in pairs:
            if (material, test, variant) in done:
                continue
            spec = files["concrete" if material == "concrete" else "one_phase"]
            links = table.parent / f"links_{args.size}_{material}_{test}_{variant}.npz" if args.save_links else None
            try:
                row = run_variant(material, test, variant, spec, args.device, links)
            except Exception as err:          # noqa: BLE001 - a failing variant is a row of the table
                row = {"material": material, "test": test, "variant": variant, "error": f"{type(err).__name__}: {err}"}
            rows.append(row)
            table.write_text(json.dumps(rows, indent=1))
            print(format_variant(row), flush=True)


def variants_table(rows: list[dict]) -> str:
    """Markdown: one line per variant, one column per (material, test) of the matrix: the peak
    (MPa), its platen strain (%), and for tension the band fraction of the broken links."""
    pairs = [p for p in MATRIX if any((r["material"], r["test"]) == p for r in rows)]
    names = [v for v in VARIANTS if any(r["variant"] == v for r in rows)]
    head = "| reading | " + " | ".join(f"{m} {t}" for m, t in pairs) + " | tension / compression (mortar) |"
    lines = [head, "|---|" + "---:|" * (len(pairs) + 1)]
    for v in names:
        cells, got = [], {}
        for m, t in pairs:
            r = next((r for r in rows if (r["material"], r["test"], r["variant"]) == (m, t, v)), None)
            if r is None or "error" in r:
                cells.append("-" if r is None else "error")
                continue
            got[(m, t)] = r["peak"]
            extra = f", band {r['band_fraction']:.2f}" if t == "tension" else ""
            limit = " (no peak)" if "strain limit" in r.get("stop", "") else ""
            cells.append(f"{r['peak'] / 1e6:.1f} at {100 * r['strain_at_peak']:.3f} %{extra}{limit}")
        ratio = (f"{got[('mortar', 'tension')] / got[('mortar', 'compression')]:.3f}"
                 if ("mortar", "tension") in got and ("mortar", "compression") in got else "-")
        lines.append(f"| {v} | " + " | ".join(cells) + f" | {ratio} |")
    return "\n".join(lines)


def variants_report(args) -> None:
    rows = []
    for table in args.json:
        rows += json.loads(table.read_text())
    seen, unique = set(), []
    for r in rows:          # a later table wins
        key = (r["material"], r["test"], r["variant"])
        if key in seen:
            unique = [u for u in unique if (u["material"], u["test"], u["variant"]) != key]
        seen.add(key)
        unique.append(r)
    print(variants_table(unique))


def localisation_figure(args) -> None:
    """Where the softening and broken links of tension tests are, at the peak and at the end
    (side view x-z, and the broken links' share per height): one row per links file."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from dem_warp.kernels.constants import BROKEN, SOFTENING
    fig, axes = plt.subplots(len(args.links), 3, figsize=(11, 3.4 * len(args.links)), squeeze=False)
    for row, path in zip(axes, args.links):
        d = np.load(path)
        mid = (d["mid"] - d["origin"]) * 1e3           # mm from the centre
        label = path.stem.replace("links_", "")
        for ax, key, when in ((row[0], "state_peak", "at the peak"), (row[1], "state_final", "at the end")):
            state = d[key]
            soft, broken = state == int(SOFTENING), state >= int(BROKEN)
            ax.scatter(mid[soft, 0], mid[soft, 2], s=1, c="tab:orange", alpha=0.4, label=f"softening ({soft.mean():.3f})")
            ax.scatter(mid[broken, 0], mid[broken, 2], s=2, c="k", label=f"broken ({broken.mean():.4f})")
            ax.set_title(f"{label}: {when}", fontsize=9)
            ax.set_xlabel("x (mm)")
            ax.set_ylabel("z (mm), load along z")
            ax.set_aspect("equal")
            ax.legend(fontsize=7, loc="upper right", markerscale=4)
        broken = d["state_final"] >= int(BROKEN)
        bins = np.linspace(mid[:, 2].min(), mid[:, 2].max(), 26)
        row[2].hist(mid[broken, 2], bins=bins, orientation="horizontal", color="k")
        row[2].set_xlabel("broken links at the end, per 1 mm of height")
        row[2].set_ylabel("z (mm)")
        row[2].set_title("where the crack is", fontsize=9)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(args.out)


def resolution(args) -> None:
    """Peak against sphere count, one line per (material, test, reading) of the variant tables,
    with the change from one size to the next; a table on stdout and a figure. Where two tables
    hold the same specimen (a GPU run and its CPU check), the first one given counts."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = [r for table in args.json for r in json.loads(table.read_text()) if "error" not in r]
    series: dict = {}
    for r in rows:
        if "variant" not in r:     # a row of benchmarks/studies/interface_zone.py: the default at its zone
            if r.get("edge") != 0.025 or not r.get("test"):
                continue
            pores = "" if r.get("keep_pores", False) else "0"
            r = {**r, "material": "concrete", "variant": f"default_z{r['zone']:g}_k{pores}"}
        if args.tests and r["test"] not in args.tests.split(","):
            continue
        series.setdefault((r["material"], r["test"], reading_label(r)), {}).setdefault(r["n_spheres"], r["peak"])
    fig, ax = plt.subplots(figsize=(9.0, 4.5))
    print("| material | test | reading | spheres | peak (MPa) | change to the next size |")
    print("|---|---|---|---|---|---|")
    for (material, test, variant), points in sorted(series.items()):
        points = sorted(points.items())
        if len(points) < 2:
            continue
        n, peak = np.array(points).T
        ax.plot(n, peak / 1e6, "o-", label=f"{material} {test} ({variant})")
        change = ", ".join(f"{100 * (b / a - 1):+.1f} %" for a, b in zip(peak[:-1], peak[1:]))
        print(f"| {material} | {test} | {variant} | {' / '.join(f'{int(x):,}' for x in n)} | "
              f"{' / '.join(f'{p / 1e6:.2f}' for p in peak)} | {change} |")
    ax.set_xscale("log")
    ax.set_xlabel("spheres in the 2.5 cm cube")
    ax.set_ylabel("peak axial stress (MPa)")
    ax.set_title("Peaks against resolution, one 2.5 cm cube per size (devices: docs/THESIS.md)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))     # beside the lines, not on them
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(args.out)


def micro_macro(args) -> None:
    """alpha, beta, gamma identified on this project's packing (MODEL.md §4; thesis §3.2.1)."""
    import time

    from dem_warp.apps.identify import identify_micro_macro
    from dem_warp.apps.job import resolve_device
    from dem_warp.scene.materials import MORTAR
    from dem_warp.specimen.files import Specimen
    spec = Specimen.load(specimen_files(args.out, args.size)["one_phase"])
    t = time.perf_counter()
    fit = identify_micro_macro(spec, MORTAR, strain_rate=args.rate, device=resolve_device(args.device or "auto"))
    print(f"{args.size}: {len(spec.radius)} spheres, strain rate {args.rate:g} /s, {time.perf_counter() - t:.1f} s")
    print(fit.format())
    mm = fit.micro_macro
    out = args.out / f"micro_macro_{args.size}.json"
    out.write_text(json.dumps({"alpha": mm.alpha, "beta": mm.beta, "gamma": mm.gamma, "rows": fit.rows,
                               "strain_rate": args.rate, "n_spheres": len(spec.radius)}, indent=1))


# the experimental values the thesis quotes for concrete R30A7 (MODEL.md §8), platen strains
CONCRETE_TARGETS = {"tensile_strength": 3.5e6, "compressive_strength": 40e6, "tension_peak_strain": 1.2e-4,
                    "compression_peak_strain": 2e-3}


def identify_concrete(args) -> None:
    """The concrete's mortar E, T, C0 and zeta from the experimental values (MODEL.md §8): both
    strengths and both peak strains, on a 1 cm concrete cube first, then confirmed on the
    coarse cube; the rock keeps Table 3, the interfaces follow the mortar (MODEL.md §2)."""
    import time

    from dem_warp.apps.identify import Targets, identify
    from dem_warp.apps.job import resolve_device
    from dem_warp.scene.materials import MORTAR
    from dem_warp.specimen.files import Specimen
    full = Specimen.load(specimen_files(args.out, args.size)["concrete"])
    small_file = args.out / "specimen_small_concrete.h5"   # kept: a GPU host has no gmsh to build it
    if small_file.exists():
        small = Specimen.load(small_file)
    else:
        from dem_warp.specimen.build import build_specimen
        small, _ = build_specimen("box", 0.01, r_min=0.25e-3, r_max=0.75e-3, mesostructure="synthetic",
                                  voxel_size=VOXEL["coarse"], seed=1)
        small.save(small_file)
    targets = Targets(None, None, **{k: v for k, v in CONCRETE_TARGETS.items()
                                     if k != "compression_peak_strain" or not args.no_compression_strain})
    t = time.perf_counter()
    start = MORTAR.with_(softening=args.softening, **{k: v for k, v in (("young", args.young), ("tensile_strength",
                         args.tensile), ("cohesion", args.cohesion)) if v is not None})
    rep = identify(full, targets, start, small=None if args.no_small else small, strain_rate=COMPRESSION_RATE,
                   tension_rate=IDENTIFIED_TENSION_RATE, record_every=10, device=resolve_device(args.device or "auto"),
                   batched=args.batch)
    wall = time.perf_counter() - t
    print(rep.format())
    m = rep.material
    full_runs = [r for r in rep.runs if r.specimen == "full"]
    last = {r.test: r.result for r in full_runs}           # the confirming runs on the coarse cube
    args.json.write_text(json.dumps({
        "material": {k: getattr(m, k) for k in ("young", "poisson", "cohesion", "tensile_strength", "softening",
                                               "internal_friction_angle", "contact_friction_angle", "density")},
        "targets": {k: getattr(targets, k) for k in CONCRETE_TARGETS}, "residuals": rep.residuals,
        "confirmed": rep.confirmed, "coarse": last, "runs": len(rep.runs), "seconds": rep.seconds, "wall": wall,
        "n_spheres": {"small": len(small.radius), "full": len(full.radius)}}, indent=1))
    print(f"{args.json} written")


def format_variant(r: dict) -> str:
    if "error" in r:
        return f"{r['variant']:<16} {r['material']:<9} {r['test']:<12} ERROR {r['error']}"
    return (f"{r['variant']:<16} {r['material']:<9} {r['test']:<12} peak {r['peak'] / 1e6:8.2f} MPa at "
            f"{100 * r['strain_at_peak']:.4f} % (gauge {100 * r['gauge_strain_at_peak']:.4f} %)  "
            f"soft@peak {r['softening_at_peak']:.3f} broken@peak {r['broken_at_peak']:.4f} "
            f"final {r['broken_final']:.3f} band {r['band_fraction']:.2f} |nz| {r['mean_abs_nz_broken']:.2f}  "
            f"{r['n_spheres']} sph {r['steps']} steps {r['wall_s']:.1f} s  {r['stop'][:40]}")


# ---------------------------------------------------------------------------------------------
# report: figures like the thesis' 25-35, and the comparison table

# quantity -> (experiment quoted by the thesis, the thesis' simulation); MODEL.md §8
THESIS = {
    ("rock", "tension"): ("about 23 MPa", "\"a proper peak\" (no value; 23 MPa is our inference)"),
    ("rock", "compression"): ("-", "about 40 MPa above the experiment"),
    ("rock", "triaxial 50 MPa"): ("-", "curve followed, peak about 120 MPa short"),
    ("mortar", "tension"): ("about 9 MPa", "about 9 MPa"),
    ("mortar", "compression"): ("about 60 MPa, elastic to about 30 MPa, brittle",
                                "between the two experimental curves, post-peak \"not so far\""),
    ("mortar", "triaxial 60 MPa"): ("-", "reproduced"),
    ("mortar", "triaxial 120 MPa"): ("-", "reproduced, peak slightly high"),
    ("mortar", "triaxial 300 MPa"): ("-", "reproduced, peak slightly high"),
    ("mortar", "triaxial 650 MPa"): ("-", "reproduced, peak slightly high"),
    ("concrete", "tension"): ("about 3.5 MPa at about 0.012 %", "higher, at about 0.03 %"),
    ("concrete", "compression"): ("40 MPa at 0.2 %", "about 37 MPa"),
    ("concrete", "hydrostatic 650 MPa"): ("-", "-"),
    ("concrete", "triaxial 50 MPa"): ("-", "good"),
    ("concrete", "triaxial 100 MPa"): ("-", "good"),
    ("concrete", "triaxial 500 MPa"): ("-", "further off"),
    ("concrete", "triaxial 650 MPa"): ("-", "further off"),
    ("concrete_identified", "tension"): ("about 3.5 MPa at about 0.012 %", "-"),
    ("concrete_identified", "compression"): ("40 MPa at 0.2 %", "-"),
    ("concrete_identified", "triaxial 50 MPa"): ("-", "-"),
    ("concrete_identified", "triaxial 100 MPa"): ("-", "-"),
}
EXPERIMENT = {("rock", "tension"): 23e6, ("mortar", "tension"): 9e6, ("mortar", "compression"): 60e6,
              ("concrete", "tension"): 3.5e6, ("concrete", "compression"): 40e6,
              ("concrete_identified", "tension"): 3.5e6, ("concrete_identified", "compression"): 40e6}
EXPERIMENT_STRAIN = {("concrete", "tension"): 1.2e-4, ("concrete", "compression"): 2e-3,
                     ("concrete_identified", "tension"): 1.2e-4, ("concrete_identified", "compression"): 2e-3}


def test_of(res: dict) -> tuple[str, float]:
    """(test, stress) of a result, from the scene it stores."""
    scene = json.loads(res["scene"]) if res["scene"] else {}
    p = scene.get("protocol", {})
    kind = p.get("kind", res["attrs"]["protocol"])
    if kind == "hydrostatic":
        return "hydrostatic", float(p.get("pressure", 0.0))
    if kind.startswith("triaxial"):
        return "triaxial", float(p.get("confinement", 0.0))
    return ("tension" if kind == "uniaxial_tension" else "compression"), 0.0


def collect(root: Path) -> dict:
    """(size, material, label) -> result dict, for every finished task under ``root``."""
    from dem_warp.output.results import read_result
    found = {}
    for size in SIZES:
        for material in TESTS:
            for f in sorted((root / size / material).glob("*/result.h5")):
                res = read_result(f)
                found[(size, material, label_of(*test_of(res)))] = res
    return found


def device_agreement(a: dict, b: dict) -> tuple[float, float]:
    """Relative peak difference and largest difference of the axial stress (over the peak) of two
    runs of one test on two devices, compared at the steps both recorded."""
    na, nb = numbers(a), numbers(b)
    ca, cb = a["curve"], b["curve"]
    common, ia, ib = np.intersect1d(ca["step"], cb["step"], return_indices=True)
    ya, yb = np.abs(ca["axial_stress"][ia]), np.abs(cb["axial_stress"][ib])
    gap = float(np.max(np.abs(ya - yb))) if len(common) else np.nan
    return na["peak"] / nb["peak"] - 1.0, gap / max(na["peak"], nb["peak"])


def loading_strain(c: dict) -> np.ndarray:
    """Axial strain of the loading phase from its start (the last point of the phase before)."""
    load = c["phase"] == c["phase"].max()
    first = int(np.argmax(load))
    origin = c["axial_strain"][first - 1] if first > 0 else c["axial_strain"][first]
    return np.abs(c["axial_strain"][load] - origin)


def numbers(res: dict) -> dict:
    c, s, a = res["curve"], res["summary"], res["attrs"]
    load = c["phase"] == c["phase"].max()
    q = np.abs(c["axial_stress"] - c["lateral_stress"])[load]
    ea = loading_strain(c)
    out = {"peak": float(np.max(q)) if len(q) else np.nan,
           "strain_at_peak": float(ea[int(np.argmax(q))]) if len(q) else np.nan,
           "n": int(a["n_spheres"]), "device": str(a.get("device_name", a["device"])).replace("NVIDIA ", ""),
           "wall": float(a["wall_time_s"]),
           "steps": int(a["steps"]), "stop": str((s.get("stops") or [""])[-1]),
           # still rising at the end: the last point within 1 % of the largest
           "peak_at_end": bool(len(q) and q[-1] >= 0.99 * np.max(q))}
    if a["protocol"] == "hydrostatic":
        out["peak"] = float(np.max(c["axial_stress"]))
        out["volumetric_strain"] = float(np.max(c["volumetric_strain"]))
    return out


def report(args) -> None:
    per_root = [collect(r) for r in args.out]
    found = {}
    for f in per_root:            # a later root wins
        found.update(f)
    if not found:
        sys.exit(f"no results under {args.out}")
    if args.figures is None:      # each table its own figures: the default table's do not overwrite the first's
        args.figures = Path("benchmarks/results/thesis_default" if args.marker == "default-table" else "benchmarks/results")
    args.figures.mkdir(parents=True, exist_ok=True)
    figures(found, args.figures)
    rows = ["| material | test | experiment (quoted by the thesis) | thesis simulation | dem-warp coarse | "
            "dem-warp fine | difference to the experiment |", "|---|---|---|---|---|---|---|"]
    for (material, label), (exp, sim) in THESIS.items():
        cells = []
        for size in SIZES:
            r = found.get((size, material, label))
            if r is None:
                cells.append("not run")
                continue
            v = numbers(r)
            word = "p_max" if label.startswith("hydro") else "peak"
            txt = f"{word} {v['peak'] / 1e6:.3g} MPa at {v['strain_at_peak'] * 100:.3g} %"
            if label.startswith("hydro"):
                txt = f"{v['peak'] / 1e6:.0f} MPa, eps_v {v['volumetric_strain'] * 100:.2f} %"
            elif label.startswith("triaxial"):
                txt = f"q {v['peak'] / 1e6:.1f} MPa at {v['strain_at_peak'] * 100:.2f} %"
            if not label.startswith("hydro") and "strain" in v["stop"] and v["peak_at_end"]:
                txt += " (no peak before the strain limit)"
            cells.append(f"{txt} ({v['n']} spheres, {v['device']})")
        diffs = []
        for size in SIZES if (material, label) in EXPERIMENT else ():
            r = found.get((size, material, label))
            if r is not None:
                v = numbers(r)
                d = f"{size} {100 * (v['peak'] / EXPERIMENT[(material, label)] - 1):+.0f} %"
                if (material, label) in EXPERIMENT_STRAIN:
                    d += f" (strain x{v['strain_at_peak'] / EXPERIMENT_STRAIN[(material, label)]:.1f})"
                diffs.append(d)
        diff = "; ".join(diffs) or "-"
        rows.append(f"| {material} | {label} | {exp} | {sim} | {cells[0]} | {cells[1]} | {diff} |")
    if args.compare:
        first, second = collect(args.compare[0]), collect(args.compare[1])
        rows += ["", "| material | test | spheres | devices | peak difference | largest curve difference / peak |",
                 "|---|---|---:|---|---:|---:|"]
        for key in sorted(set(first) & set(second)):
            a, b = first[key], second[key]
            dp, dc = device_agreement(a, b)
            rows.append(f"| {key[1]} | {key[2]} | {a['attrs']['n_spheres']} | {numbers(a)['device']} / "
                        f"{numbers(b)['device']} | {dp:.1e} | {dc:.1e} |")
    table = "\n".join(rows)
    print(table)
    if args.docs:         # the table between the markers of the page
        text = args.docs.read_text()
        start, end = f"<!-- {args.marker}:start -->", f"<!-- {args.marker}:end -->"
        if start not in text or end not in text:
            sys.exit(f"{args.docs} lacks the markers {start} ... {end}")
        head, rest = text.split(start, 1)
        args.docs.write_text(head + start + "\n" + table + "\n" + end + rest.split(end, 1)[1])
    summary = {f"{k[0]}/{k[1]}/{k[2]}": numbers(v) for k, v in found.items()}
    (args.figures / "thesis_numbers.json").write_text(json.dumps(summary, indent=1))


def figures(found: dict, where: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    style = {"coarse": "-", "fine": "--"}
    for material, tests in TESTS.items():
        labels = [label_of(t, s) for t, s in tests]
        done = [label for size, m, label in found if m == material]
        panels = [p for p in ("tension", "compression", "hydrostatic 650 MPa", "triaxial", "triaxial volume")
                  if any(label.startswith(p.replace(" volume", "")) for label in done)]
        if not panels:
            continue
        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6), squeeze=False)
        for ax, panel in zip(axes[0], panels):
            for size in SIZES:
                for label in labels:
                    if not label.startswith(panel.replace(" volume", "")):
                        continue
                    r = found.get((size, material, label))
                    if r is None:
                        continue
                    c = r["curve"]
                    load = c["phase"] == c["phase"].max()
                    n = r["attrs"]["n_spheres"]
                    # one colour per confinement in the triaxial panels (both cubes), else per cube
                    color = f"C{labels.index(label) if panel.startswith('triaxial') else list(SIZES).index(size)}"
                    if panel == "hydrostatic 650 MPa":
                        ax.plot(100 * c["volumetric_strain"], c["axial_stress"] / 1e6, style[size], color=color,
                                label=f"{n} sph.")
                        ax.set_xlabel("volumetric strain (%)")
                        ax.set_ylabel("mean stress (MPa)")
                        continue
                    q = np.abs(c["axial_stress"] - c["lateral_stress"])[load]
                    ea = loading_strain(c)
                    name = label.replace("triaxial ", "") if panel.startswith("triaxial") else f"{n} sph."
                    if panel == "triaxial volume":   # compaction (> 0) then dilatancy
                        ax.plot(100 * ea, 100 * (c["volumetric_strain"][load] - c["volumetric_strain"][load][0]),
                                style[size], color=color, label=name if size == "coarse" else None)
                        ax.set_xlabel("axial strain in the deviatoric phase (%)")
                        ax.set_ylabel("volumetric strain change (%)")
                        continue
                    line, = ax.plot(100 * ea, q / 1e6, style[size], color=color, label=name if size == "coarse" or
                                    panel != "triaxial" else None)
                    if panel == "compression":
                        ax.plot(-100 * c["lateral_strain"][load], q / 1e6, style[size], color=line.get_color(),
                                alpha=0.5)
                    ax.set_xlabel("axial strain in the deviatoric phase (%)" if panel == "triaxial" else
                                  "axial strain (%)" + (" | lateral, light" if panel == "compression" else ""))
                    ax.set_ylabel("deviator q (MPa)" if panel == "triaxial" else "axial stress (MPa)")
            key = (material, panel)
            if key in EXPERIMENT_STRAIN:
                ax.plot(100 * EXPERIMENT_STRAIN[key], EXPERIMENT[key] / 1e6, "k*", ms=9, label="experimental peak (thesis)")
            elif key in EXPERIMENT:
                ax.axhline(EXPERIMENT[key] / 1e6, color="k", lw=0.8, ls=":", label="experiment (thesis)")
            ax.set_title(f"{material}: {panel}" + (" (solid coarse, dashed fine)" if panel.startswith("triaxial")
                                                     and any(k[0] == "fine" and k[1] == material for k in found) else ""),
                         fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(where / f"thesis_{material}.png", dpi=120)
        plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build")
    b.add_argument("--out", type=Path, required=True)
    b.add_argument("--sizes", nargs="+", default=["coarse", "fine"], choices=list(SIZES))
    op = sub.add_parser("one-phase", help="the one-phase specimens from the concrete ones (same packing)")
    op.add_argument("--out", type=Path, required=True)
    r = sub.add_parser("run")
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--size", default="coarse", choices=list(SIZES))
    r.add_argument("--only", type=lambda s: s.split(","), default=["rock", "mortar", "concrete"])
    r.add_argument("--identified", type=Path, help="identification JSON: run the concrete with its mortar")
    r.add_argument("--tests", default="all", choices=("key", "all"))
    r.add_argument("--select", default="", help="only the tests whose label holds this as whole words, e.g. '650 MPa'")
    r.add_argument("--device", default=None, help="cpu, cuda (default: each worker's own device)")
    r.add_argument("--workers", type=int, default=None, help="dask workers (1: serial, no dask)")
    r.add_argument("--batch", action="store_true", help="each material's tests as batches on one device "
                   "(dem_warp.apps.batch)")
    r.add_argument("--law", default="default", choices=("default", "written"),
                   help="the default reading of the law, or the law as written (the first table of docs/THESIS.md)")
    r.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="a scene setting for every test, e.g. specimen.keep_pores=true (give --out a root "
                        "of its own, with the specimens, so as not to mix it with the default's results)")
    r.add_argument("--checkpoint-every", type=int, default=0,
                   help="curve points between checkpoints: a run killed midway continues when run again")
    v = sub.add_parser("variants", help="the readings MODEL.md §9 leaves open, side by side (a JSON table)")
    v.add_argument("--out", type=Path, required=True)
    v.add_argument("--size", default="coarse", choices=list(SIZES))
    v.add_argument("--variants", type=lambda s: s.split(","), default=list(VARIANTS),
                   help="comma-separated names of VARIANTS; identified_p0.25_d0.1_r2.5: the identified parameters "
                   "at p = 0.25, damping 0.1 and 2.5 /s")
    v.add_argument("--only", type=lambda s: s.split(","), default=["mortar", "rock", "concrete"])
    v.add_argument("--tests", type=lambda s: s.split(","), default=["tension", "compression"])
    v.add_argument("--device", default=None)
    v.add_argument("--save-links", action="store_true", help="also write each run's link positions and states "
                   "(peak and end) beside the table, for the localisation figure")
    v.add_argument("--json", type=Path, default=None, help="table file (default OUT/variants_SIZE.json); rows "
                   "already in it are not run again")
    vr = sub.add_parser("variants-report", help="the variant tables as one markdown table")
    vr.add_argument("--json", type=Path, nargs="+", required=True)
    lf = sub.add_parser("localisation", help="figure: softening and broken links of tension tests")
    lf.add_argument("--links", type=Path, nargs="+", required=True, help="links_*.npz of 'variants --save-links'")
    lf.add_argument("--out", type=Path, default=Path("benchmarks/results/thesis_localisation.png"))
    rs = sub.add_parser("resolution", help="peaks against sphere count from the variant tables (table and figure)")
    rs.add_argument("--json", type=Path, nargs="+", required=True)
    rs.add_argument("--out", type=Path, default=Path("benchmarks/results/thesis_resolution.png"))
    rs.add_argument("--tests", default="", help="comma-separated tests to draw (default: all), e.g. compression")
    mm = sub.add_parser("micro-macro", help="alpha, beta, gamma identified on the packing (elastic tests)")
    mm.add_argument("--out", type=Path, required=True)
    mm.add_argument("--size", default="coarse", choices=list(SIZES))
    mm.add_argument("--rate", type=float, default=1.0, help="strain rate of the elastic tests, 1/s")
    mm.add_argument("--device", default=None)
    ic = sub.add_parser("identify-concrete", help="the concrete's mortar from the experimental values (MODEL.md §8)")
    ic.add_argument("--out", type=Path, required=True)
    ic.add_argument("--size", default="coarse", choices=list(SIZES))
    ic.add_argument("--softening", type=float, default=0.1, help="zeta to start from (identified with both strains)")
    ic.add_argument("--young", type=float, help="micro E to start from, Pa (default Table 4)")
    ic.add_argument("--tensile", type=float, help="T to start from, Pa (default Table 4)")
    ic.add_argument("--cohesion", type=float, help="C0 to start from, Pa (default Table 4)")
    ic.add_argument("--no-small", action="store_true", help="identify on the full specimen only (no 1 cm cube first)")
    ic.add_argument("--no-compression-strain", action="store_true",
                    help="leave the compression peak's strain out of the targets (zeta then kept)")
    ic.add_argument("--device", default=None)
    ic.add_argument("--batch", action="store_true", help="trial runs in batched rounds (dem_warp.apps.identify)")
    ic.add_argument("--json", type=Path, default=Path("identified_concrete.json"))
    p = sub.add_parser("report")
    p.add_argument("--out", type=Path, nargs="+", required=True, help="result roots (a later one wins)")
    p.add_argument("--compare", type=Path, nargs=2, metavar=("ROOT_A", "ROOT_B"),
                   help="also tabulate how the runs of two roots (two devices) agree")
    p.add_argument("--docs", type=Path, default=None, help="page whose table (between markers) is replaced")
    p.add_argument("--marker", default="thesis-table", help="the markers' name: <!-- NAME:start --> ... "
                   "<!-- NAME:end --> (one table of the page per law: thesis-table, default-table)")
    p.add_argument("--figures", type=Path, default=None, help="where the figures go (default: benchmarks/results "
                   "for the first table, benchmarks/results/thesis_default for --marker default-table)")
    args = ap.parse_args(argv)
    {"build": build, "one-phase": one_phase, "run": run, "variants": variants, "variants-report": variants_report, "localisation": localisation_figure, "resolution": resolution, "micro-macro": micro_macro,
     "identify-concrete": identify_concrete, "report": report}[args.cmd](args)


if __name__ == "__main__":
    main()
