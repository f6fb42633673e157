"""Scenes: a TOML file (or a dict) that says which specimen, which physics, which protocol.

Every key, its unit and its default is in :data:`SCHEMA`; the README's "Scene keys" table is
made from it (:func:`reference_table`). :func:`load_scene` refuses unknown keys (suggesting
the nearest valid name), wrong types and values out of range before any work starts.
"""
from __future__ import annotations

import difflib
import hashlib
import json
import tomllib
from pathlib import Path

from dem_warp.scene.materials import MORTAR, ROCK, Compaction, LinkLaw, Material, MicroMacro, MomentLaw
from dem_warp.scene.params import ModelOptions, Output, Physics, Solver, SpecimenOptions, declared, interval, message, problem
from dem_warp.scene.protocol import Protocol

# section -> the typed class that declares its keys, and the instance that gives their defaults
SECTIONS = {"specimen": SpecimenOptions(), "materials.mortar": MORTAR, "materials.rock": ROCK,
            "model": ModelOptions(), "physics": Physics(), "compaction": Compaction(), "moment_law": MomentLaw(),
            "solver": Solver(),
            "protocol": Protocol(), "output": Output()}
# section -> key -> (default, unit, description), made from the declarations (dem_warp.scene.params)
SCHEMA: dict[str, dict[str, tuple]] = {
    section: {f.name: (getattr(obj, f.name), f.metadata["unit"], f.metadata["doc"]) for f in declared(type(obj))}
    for section, obj in SECTIONS.items()}
FIELDS = {section: {f.name: f for f in declared(type(obj))} for section, obj in SECTIONS.items()}
# keys added after checkpoints were first written, with the value the code had before them: left
# out of the fingerprint at that value, so those checkpoints still resume (only) with that law
LATER_KEYS = {("model", "alpha"): 3.7, ("model", "beta"): 2.198, ("model", "gamma"): 3.79,
              ("physics", "softening_shear"): "kept", ("physics", "shear_rupture"): False,
              ("protocol", "check_every"): 1000, ("physics", "moment_law"): False}


MAX_SCENE_BYTES = 1 << 20        # a scene is a few keys; a larger file is something else
MAX_NESTING = 8                  # [materials.mortar] and a sweep's [[sweep.variants]] nest three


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
    """The value of ``[section] key`` as the scene will hold it (ints of float keys as floats), or
    the SceneError of the one check of declared values (dem_warp.scene.params.problem)."""
    f = FIELDS[section][key]
    why = problem(f, value, default)
    if why is not None:
        raise SceneError(message(f"[{section}] {key}", f, value, why))
    return float(value) if isinstance(default, float) else value


def _check_ranges(s: dict) -> None:
    sp = s["specimen"]
    if sp["file"] == "":
        if not (1e-4 <= sp["size"] <= 10.0):
            raise SceneError(f"[specimen] size = {sp['size']} m is outside [1e-4, 10] m: lengths are in metres "
                             "(the thesis cube is 0.025).")
        if not (0.0 < sp["r_min"] < sp["r_max"] < sp["size"]):
            raise SceneError(f"[specimen] needs 0 < r_min < r_max < size (m); got r_min = {sp['r_min']}, "
                             f"r_max = {sp['r_max']}, size = {sp['size']}.")
        if sp["height"] and not (2.0 * sp["r_max"] < sp["height"] <= 10.0):
            raise SceneError(f"[specimen] height = {sp['height']} m must hold more than one sphere (> 2 r_max = "
                             f"{2 * sp['r_max']:g} m) and be at most 10 m (0: the side, or twice the diameter).")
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



def scene_from_dict(data: dict, base_dir: Path | None = None) -> dict:
    """Validated scene: every section with every key (defaults filled in)."""
    flat = _flatten(data)
    sections = set(SCHEMA)
    scene = {sec: {k: v[0] for k, v in keys.items()} for sec, keys in SCHEMA.items()}
    for full, value in flat.items():
        section, _, key = full.rpartition(".")
        if section == "" and full in sections:
            raise SceneError(f"'{full}' is a section: write it as a [{full}] table of keys, not "
                             f"'{full} = {value!r}'.")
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
    nested["physics"]["moment_law_constants"] = nested.pop("moment_law")
    _check_ranges(nested)
    if nested["specimen"]["file"] and base_dir is not None:
        path = Path(nested["specimen"]["file"])
        nested["specimen"]["file"] = str(path if path.is_absolute() else (base_dir / path))
    return nested


def read_scene_file(path) -> tuple[dict, str]:
    """(TOML data, text) of a scene file, with a message naming the file for each way it can be
    wrong (missing, a directory, not UTF-8, not TOML)."""
    path = Path(path)
    if not path.exists():
        raise SceneError(f"scene file {path} does not exist.")
    if path.is_dir():
        raise SceneError(f"{path} is a directory, not a scene file (.toml).")
    if not path.is_file():
        raise SceneError(f"{path} is not a regular file (a device or a pipe): give a scene file (.toml).")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_SCENE_BYTES + 1)
        if len(raw) > MAX_SCENE_BYTES:
            raise SceneError(f"scene file {path} is over {MAX_SCENE_BYTES // 1024} KiB: a scene is a few keys; "
                             "give the specimen as a file ([specimen] file).")
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SceneError(f"scene file {path} is not UTF-8 text (TOML files are UTF-8; byte {err.start} cannot be "
                         "read): save it as UTF-8.") from None
    return parse_scene_text(text, path), text


def parse_scene_text(text: str, where) -> dict:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{where}: not valid TOML: {err}") from None
    except RecursionError:
        raise SceneError(f"{where}: its tables or arrays are nested too deep to read (a scene nests two "
                         "levels).") from None
    if nesting(data) > MAX_NESTING:
        raise SceneError(f"{where}: nested {nesting(data)} levels deep; a scene nests at most {MAX_NESTING}.")
    return data


def nesting(value, depth: int = 0) -> int:
    """How deep tables and arrays nest in a parsed TOML value (stops counting past MAX_NESTING)."""
    if depth > MAX_NESTING:
        return depth
    if isinstance(value, dict):
        return max((nesting(v, depth + 1) for v in value.values()), default=depth + 1)
    if isinstance(value, list):
        return max((nesting(v, depth + 1) for v in value), default=depth + 1)
    return depth


def load_scene(path) -> tuple[dict, str]:
    """(validated scene, its text) from a TOML file."""
    data, text = read_scene_file(path)
    return scene_from_dict(data, Path(path).parent), text


def scene_hash(scene: dict) -> str:
    """Fingerprint of everything that changes a run's curve (the output section aside)."""
    core = {k: dict(v) if isinstance(v, dict) else v for k, v in scene.items() if k != "output"}
    for (section, key), before in LATER_KEYS.items():
        if core[section].get(key) == before:
            del core[section][key]
    if not scene["physics"].get("moment_law"):      # its constants change nothing while it is off
        core["physics"].pop("moment_law_constants", None)
    # the device and the link kernel change only the order of sums, and the rows widen to what the
    # contacts need: a run resumes with any of them
    core["solver"] = {k: v for k, v in core["solver"].items()
                      if k not in ("device", "link_kernel", "contact_capacity")}
    return hashlib.sha256(json.dumps(core, sort_keys=True, default=str).encode()).hexdigest()[:16]


def materials_of(scene: dict) -> tuple[Material, Material]:
    m = scene["materials"]
    return MORTAR.with_(**m["mortar"]), ROCK.with_(**m["rock"])


def protocol_of(scene: dict) -> Protocol:
    return Protocol(**scene["protocol"])


def link_law_of(scene: dict) -> LinkLaw:
    ph = scene["physics"]
    return LinkLaw(ph["softening_shear"], ph["shear_rupture"])


def micro_macro_of(scene: dict) -> MicroMacro:
    mo = scene["model"]
    return MicroMacro(mo["alpha"], mo["beta"], mo["gamma"])


# [solver] device and precision go to the model, [physics] compaction to the Compaction object,
# softening_shear and shear_rupture to the law
NOT_SIMULATOR = {"device", "precision", "compaction", "softening_shear", "shear_rupture", "moment_law"}


def simulator_options(scene: dict) -> dict:
    """The Simulator's keyword arguments of a scene: its [solver] and [physics] keys by their own
    names (dem_warp.scene.params), the compaction constants and the law."""
    out = {k: scene[section][k] for section in ("solver", "physics") for k in SCHEMA[section] if k not in NOT_SIMULATOR}
    out.update(compaction=compaction_of(scene), law=link_law_of(scene), moment_law=moment_law_of(scene))
    return out


def moment_law_of(scene: dict) -> MomentLaw | None:
    if not scene["physics"]["moment_law"]:
        return None
    return MomentLaw(**scene["physics"]["moment_law_constants"])


def compaction_of(scene: dict) -> Compaction | None:
    if not scene["physics"]["compaction"]:
        return None
    return Compaction(**scene["physics"]["compaction_law"])


def reference_table() -> str:
    """The table of every scene key: default, unit, admissible values and meaning."""
    lines = ["| section | key | default | unit | values | meaning |", "|---|---|---|---|---|---|"]
    for section, keys in SCHEMA.items():
        for key, (default, unit, doc) in keys.items():
            shown = json.dumps(default) if isinstance(default, (str, bool)) else f"{default:g}"
            values = interval(FIELDS[section][key]).replace("|", "\\|")
            lines.append(f"| `[{section}]` | `{key}` | {shown} | {unit} | {values} | {doc} |")
    return "\n".join(lines)
