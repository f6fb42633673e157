"""Scenes: a TOML file (or a dict) that says which specimen, which physics, which protocol.

Every key, its unit and its default is in :data:`SCHEMA`; the README's "Scene keys" table is
made from it (:func:`reference_table`). :func:`load_scene` refuses unknown keys (suggesting
the nearest valid name), wrong types and values out of range before any work starts.
"""
from __future__ import annotations

import difflib
import hashlib
import json
import math
import tomllib
from dataclasses import fields
from pathlib import Path

from dem_warp.materials import MORTAR, ROCK, Compaction, Material
from dem_warp.protocols import KINDS, Protocol

_M = {f.name: getattr(MORTAR, f.name) for f in fields(Material) if f.name != "name"}
_R = {f.name: getattr(ROCK, f.name) for f in fields(Material) if f.name != "name"}
_MAT_DOC = {"young": ("Pa", "micro Young's modulus E"), "poisson": ("-", "micro Poisson ratio nu (<= 1/alpha)"),
            "density": ("kg/m3", "density rho (mass corrected by compactness)"),
            "cohesion": ("Pa", "cohesion C0"), "tensile_strength": ("Pa", "tensile strength T"),
            "softening": ("-", "softening zeta (0: brittle)"),
            "internal_friction_angle": ("deg", "internal friction angle phi_i"),
            "contact_friction_angle": ("deg", "contact friction angle phi_c")}
_C = Compaction()
_P = Protocol()

# section -> key -> (default, unit, description)
SCHEMA: dict[str, dict[str, tuple]] = {
    "specimen": {
        "file": ("", "-", "specimen HDF5 file (dem-warp-specimen schema); empty: build one from the keys below"),
        "shape": ("box", "-", "'box' or 'cylinder' (axis z)"),
        "size": (0.025, "m", "box side or cylinder diameter"),
        "height": (0.0, "m", "height; 0: the side (box) or twice the diameter (cylinder)"),
        "r_min": (0.369e-3, "m", "smallest sphere radius R_min"),
        "r_max": (1.108e-3, "m", "largest sphere radius R_max"),
        "k1": (6.0, "-", "mesh edge over mean radius (Jerier)"),
        "mesostructure": ("", "-", "'' (all mortar), 'synthetic', or a labelled volume (.tif/.npy/.h5)"),
        "voxel_size": (1e-4, "m", "voxel size of the (synthetic or read) volume"),
        "seed": (0, "-", "seed of the packing and of the synthetic mesostructure"),
        "keep_pores": (False, "-", "keep pore spheres (as mortar) instead of removing them"),
    },
    "materials.mortar": {k: (v, *_MAT_DOC[k]) for k, v in _M.items()},
    "materials.rock": {k: (v, *_MAT_DOC[k]) for k, v in _R.items()},
    "model": {
        "links_per_sphere": (12.0, "-", "mean links per sphere the interaction radius is tuned to"),
        "interaction_radius": (0.0, "-", "fixed lambda instead of tuning it (0: tune)"),
        "interface_factor": (3.0, "-", "interface C0 and T are the mortar's divided by this"),
    },
    "physics": {
        "contacts": (True, "-", "search and compute contacts between unlinked spheres"),
        "rotations": (True, "-", "integrate rotations"),
        "contact_interaction_radius": (1.0, "-", "lambda_c of new contacts (>= 1)"),
        "compaction": (False, "-", "compaction law under high confinement (MODEL.md §4); constants in [compaction]"),
        "track_energy": (False, "-", "sum damping, friction and external work (energy balance; costs memory traffic)"),
    },
    "compaction": {
        "eps_max": (_C.eps_max, "-", "compressive link strain where the slider slips"),
        "eps_jeu": (_C.eps_jeu, "-", "compressive link strain where the nonlinear spring engages"),
        "a": (_C.a, "-", "stiffening amplitude: end slope (a + c) K_n"),
        "b": (_C.b, "-", "curvature of the stiffening"),
        "c": (_C.c, "-", "slope at the start of compaction, in K_n"),
        "shear_cap": (_C.shear_cap, "Pa", "shear cap C1: |F_s| <= S_int C1"),
    },
    "solver": {
        "device": ("auto", "-", "'cpu', 'cuda', 'cuda:N' or 'auto' (the command line's --device wins)"),
        "safety_factor": (0.5, "-", "p in dt = p min sqrt(m / K_eq), in (0, 1]"),
        "damping": (0.4, "-", "Cundall local damping, in [0, 1)"),
        "time_step": (0.0, "s", "fixed dt instead of the p rule (0: p rule)"),
        "chunk": (50, "steps", "steps between host checks (one CUDA graph)"),
        "contact_capacity": (8, "-", "contact slots per sphere to start with (rows widen when needed)"),
        "skin": (1.0, "-", "Verlet skin, fraction of R_min"),
        "link_kernel": ("auto", "-", "'auto' (per_link_gather on CUDA, per_sphere on CPU), 'per_sphere', 'per_link', "
                                     "'gather' or 'per_link_gather'"),
        "precision": ("float32", "-", "'float32' or 'float64': every float on the device (MODEL.md §1)"),
    },
    "protocol": {
        "kind": (_P.kind, "-", "one of " + ", ".join(KINDS)),
        "strain_rate": (_P.strain_rate, "1/s", "axial strain rate of the loading phase"),
        "confinement": (_P.confinement, "Pa", "lateral stress of triaxial tests"),
        "pressure": (_P.pressure, "Pa", "final pressure of a hydrostatic test"),
        "stress_rate": (_P.stress_rate, "Pa/s", "rate of the stress ramps (hydrostatic, confinement, seating)"),
        "ratio": (_P.ratio, "-", "proportional path: lateral = ratio x axial stress"),
        "seating_stress": (_P.seating_stress, "Pa", "axial stress that seats the platens first (uniaxial compression, proportional)"),
        "max_strain": (_P.max_strain, "-", "stop: axial strain of the loading phase"),
        "peak_drop": (_P.peak_drop, "-", "stop: load below this fraction of the peak (0: off)"),
        "max_steps": (_P.max_steps, "steps", "stop: total steps"),
        "tolerance": (_P.tolerance, "-", "a stress target is reached within this fraction"),
        "servo_gain": (_P.servo_gain, "-", "servo: fraction of the wall-contact correction per step"),
        "servo_rate": (0.0, "1/s", "servo speed cap as a strain rate (0: 5 x max(strain_rate, stress_rate / E))"),
    },
    "output": {
        "record_every": (500, "steps", "steps between two curve points"),
        "snapshot_every": (0, "points", "curve points between two VTK snapshots (0: none)"),
        "checkpoint_every": (20, "points", "curve points between two checkpoints (0: none)"),
        "plots": (True, "-", "write the PNG plots"),
    },
}


class SceneError(ValueError):
    """A scene that cannot run; the message says which key and what is expected."""


def _suggest(name: str, options) -> str:
    close = difflib.get_close_matches(name, list(options), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else f" (valid: {', '.join(sorted(options))})"


def _flatten(data: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in data.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(_flatten(v, key))
        else:
            out[key] = v
    return out


def _check_value(section: str, key: str, value, default):
    where = f"[{section}] {key}"
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise SceneError(f"{where} = {value!r} must be true or false.")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"{where} = {value!r} must be an integer.")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SceneError(f"{where} = {value!r} must be a finite number (SI units).")
        value = float(value)
    elif isinstance(default, str) and not isinstance(value, str):
        raise SceneError(f"{where} = {value!r} must be a string.")
    return value


def _check_ranges(s: dict) -> None:
    sp = s["specimen"]
    if sp["file"] == "":
        if not (1e-4 <= sp["size"] <= 10.0):
            raise SceneError(f"[specimen] size = {sp['size']} m is outside [1e-4, 10] m: lengths are in metres "
                             "(the thesis cube is 0.025).")
        if not (0.0 < sp["r_min"] < sp["r_max"] < sp["size"]):
            raise SceneError(f"[specimen] needs 0 < r_min < r_max < size (m); got r_min = {sp['r_min']}, "
                             f"r_max = {sp['r_max']}, size = {sp['size']}.")
        if sp["shape"] not in ("box", "cylinder"):
            raise SceneError(f"[specimen] shape = {sp['shape']!r} must be 'box' or 'cylinder'.")
    for name in ("mortar", "rock"):
        mat = s["materials"][name]
        if 0 < mat["young"] < 1e6:
            raise SceneError(f"[materials.{name}] young = {mat['young']} Pa is below 1 MPa: stresses and moduli are "
                             "in Pa (19 GPa is 19e9).")
        for key in ("cohesion", "tensile_strength"):
            if 0 < mat[key] < 1e3:
                raise SceneError(f"[materials.{name}] {key} = {mat[key]} Pa is below 1 kPa: give Pa (9 MPa is 9e6).")
    pr = s["protocol"]
    for key in ("confinement", "pressure", "seating_stress"):
        if 0 < pr[key] < 1e3:
            raise SceneError(f"[protocol] {key} = {pr[key]} Pa is below 1 kPa: stresses are in Pa (50 MPa is 50e6).")
    if s["solver"]["precision"] not in ("float32", "float64"):
        raise SceneError(f"[solver] precision = {s['solver']['precision']!r} must be 'float32' or 'float64'.")
    if s["solver"]["time_step"] < 0:
        raise SceneError(f"[solver] time_step = {s['solver']['time_step']} s must be >= 0 (0: the p rule).")
    if s["model"]["interaction_radius"] < 0:
        raise SceneError("[model] interaction_radius must be >= 0 (0: tuned to links_per_sphere).")
    out = s["output"]
    for key in ("record_every",):
        if out[key] < 1:
            raise SceneError(f"[output] {key} = {out[key]} must be >= 1.")
    for key in ("snapshot_every", "checkpoint_every"):
        if out[key] < 0:
            raise SceneError(f"[output] {key} = {out[key]} must be >= 0.")


def scene_from_dict(data: dict, base_dir: Path | None = None) -> dict:
    """Validated scene: every section with every key (defaults filled in)."""
    flat = _flatten(data)
    sections = set(SCHEMA)
    scene = {sec: {k: v[0] for k, v in keys.items()} for sec, keys in SCHEMA.items()}
    for full, value in flat.items():
        section, _, key = full.rpartition(".")
        if section not in sections:
            top = full.split(".")[0] if "." in full else full
            if section == "" or top not in {s.split(".")[0] for s in sections}:
                raise SceneError(f"unknown scene section or key '{full}'"
                                 f"{_suggest(section or full, sections)}.")
            raise SceneError(f"unknown scene section '[{section}]'{_suggest(section, sections)}.")
        if key not in SCHEMA[section]:
            raise SceneError(f"unknown key '{key}' in [{section}]{_suggest(key, SCHEMA[section])}.")
        scene[section][key] = _check_value(section, key, value, SCHEMA[section][key][0])
    nested = {k: v for k, v in scene.items() if "." not in k}
    nested["materials"] = {"mortar": scene["materials.mortar"], "rock": scene["materials.rock"]}
    nested["physics"]["compaction_law"] = nested.pop("compaction")
    _check_ranges(nested)
    if nested["specimen"]["file"] and base_dir is not None:
        path = Path(nested["specimen"]["file"])
        nested["specimen"]["file"] = str(path if path.is_absolute() else (base_dir / path))
    return nested


def load_scene(path) -> tuple[dict, str]:
    """(validated scene, its text) from a TOML file."""
    path = Path(path)
    if not path.exists():
        raise SceneError(f"scene file {path} does not exist.")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: not valid TOML: {err}") from None
    return scene_from_dict(data, path.parent), text


def scene_hash(scene: dict) -> str:
    """Fingerprint of everything that changes a run's curve (the output section aside)."""
    core = {k: v for k, v in scene.items() if k != "output"}
    # the device and the link kernel change only the order of sums, and the rows widen to what the
    # contacts need: a run resumes with any of them
    core["solver"] = {k: v for k, v in core["solver"].items()
                      if k not in ("device", "link_kernel", "contact_capacity")}
    return hashlib.sha256(json.dumps(core, sort_keys=True, default=str).encode()).hexdigest()[:16]


def materials_of(scene: dict) -> tuple[Material, Material]:
    m = scene["materials"]
    return MORTAR.with_(**m["mortar"]), ROCK.with_(**m["rock"])


def protocol_of(scene: dict) -> Protocol:
    p = dict(scene["protocol"])
    p["servo_rate"] = p["servo_rate"] or None
    return Protocol(**p)


def compaction_of(scene: dict) -> Compaction | None:
    if not scene["physics"]["compaction"]:
        return None
    return Compaction(**scene["physics"]["compaction_law"])


def reference_table() -> str:
    """The README table of every scene key."""
    lines = ["| section | key | default | unit | meaning |", "|---|---|---|---|---|"]
    for section, keys in SCHEMA.items():
        for key, (default, unit, doc) in keys.items():
            shown = json.dumps(default) if isinstance(default, (str, bool)) else f"{default:g}"
            lines.append(f"| `[{section}]` | `{key}` | {shown} | {unit} | {doc} |")
    return "\n".join(lines)
