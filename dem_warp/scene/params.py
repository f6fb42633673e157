"""Every parameter declared once, and the one check of a value against it.

Every parameter, declared once: name, default, unit and meaning, with the choices or bounds a
value must keep, on the typed option classes (a scene's sections, and the same classes in Python).
The scene schema and its validation (dem_warp.scene.schema), the Python constructors' defaults and
checks (Simulator, Model, Protocol, Runner) and the key table of docs/REFERENCE.md are made from
these declarations; :func:`problem` is the one check of a value against its declaration.

Plain Python only: reading a scene imports no Warp.
"""
from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from enum import StrEnum


class Choice(StrEnum):
    """A closed set of names (a scene's string values compare equal to its members)."""

    @classmethod
    def values(cls) -> tuple[str, ...]:
        return tuple(m.value for m in cls)

    def __repr__(self) -> str:
        return repr(self.value)


class Shape(Choice):
    BOX = "box"
    CYLINDER = "cylinder"


class SofteningShear(Choice):
    """The shear of a softening link (MODEL.md §4); the order is the code the link kernels are
    compiled for (dem_warp.kernels.shear_law)."""
    KEPT = "kept"
    COHESION_SCALED = "cohesion_scaled"
    SCALED = "scaled"
    COHESION_LOST = "cohesion_lost"


class LinkKernel(Choice):
    AUTO = "auto"
    PER_SPHERE = "per_sphere"
    PER_LINK = "per_link"
    GATHER = "gather"
    PER_LINK_GATHER = "per_link_gather"


class Precision(Choice):
    FLOAT32 = "float32"
    FLOAT64 = "float64"


SOFTENING_SHEAR = SofteningShear.values()
LINK_KERNELS = LinkKernel.values()
PRECISIONS = Precision.values()


def param(default=MISSING, unit: str = "-", doc: str = "", *, choices=None, lo: float | None = None,
          hi: float | None = None, lo_open: bool = False, hi_open: bool = False, label: str | None = None):
    """A dataclass field with its unit, meaning and admissible values (``choices``, a
    :class:`Choice` or a tuple of values, or bounds ``lo`` and ``hi``, excluded with ``lo_open`` /
    ``hi_open``); ``label`` names it in the messages of Python constructors (default: its name)."""
    if isinstance(choices, type) and issubclass(choices, Choice):
        choices = choices.values()
    meta = {"unit": unit, "doc": doc, "choices": choices, "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
            "label": label}
    return field(metadata=meta) if default is MISSING else field(default=default, metadata=meta)


def declared(cls) -> list:
    """The declared fields of an option class (those made with :func:`param`)."""
    return [f for f in fields(cls) if "unit" in f.metadata]


def interval(f) -> str:
    """The admissible values of a declared field, as text ('' when any value goes)."""
    m = f.metadata
    if m["choices"] is not None:
        return ", ".join(repr(c) for c in m["choices"])
    lo, hi = m["lo"], m["hi"]
    if lo is not None and hi is not None:
        return f"{'(' if m['lo_open'] else '['}{lo:g}, {hi:g}{')' if m['hi_open'] else ']'}"
    if lo is not None:
        return f"{'>' if m['lo_open'] else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if m['hi_open'] else '<='} {hi:g}"
    return ""


_TYPES = {"bool": bool, "int": int, "float": float, "str": str}


def kind_of(f, default=MISSING) -> type:
    """The type a field's values must have: its default's, else its annotation's."""
    value = f.default if default is MISSING else default
    if value is MISSING or value is None:
        return _TYPES.get(str(f.type).split("|")[0].strip(), object)
    return bool if isinstance(value, bool) else int if isinstance(value, int) else \
        float if isinstance(value, float) else str if isinstance(value, str) else object


def problem(f, value, default=MISSING) -> str | None:
    """Why ``value`` is not admissible for field ``f`` (its type, choices and bounds), or None.
    ``default``: the value whose type it must have, where it is not the field's own (the
    sections of a scene whose defaults are an instance's, as a material's)."""
    kind = kind_of(f, default)
    if kind is bool and not isinstance(value, bool):
        return "must be true or false"
    if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        return "must be an integer"
    if kind is float and (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)):
        return "must be a finite number (SI units)"
    if kind is str and not isinstance(value, str):
        return "must be a string"
    m = f.metadata
    if m["choices"] is not None and value not in m["choices"]:
        names = [repr(c) for c in m["choices"]]
        return f"must be {names[0]} or {names[1]}" if len(names) == 2 else "must be one of " + ", ".join(names)
    two_sided = m["lo"] is not None and m["hi"] is not None
    side = None
    if m["lo"] is not None and (value < m["lo"] or (m["lo_open"] and value == m["lo"])):
        side = f"{'>' if m['lo_open'] else '>='} {m['lo']:g}"
    elif m["hi"] is not None and (value > m["hi"] or (m["hi_open"] and value == m["hi"])):
        side = f"{'<' if m['hi_open'] else '<='} {m['hi']:g}"
    if side is None:
        return None
    return f"must be {side}: it must be in {interval(f)}" if two_sided else f"must be {side}"


TYPE_PROBLEMS = ("must be true or false", "must be an integer", "must be a finite number (SI units)",
                 "must be a string")


def message(name: str, f, value, why: str) -> str:
    """The one wording of a refused value: its name, the value, why, and what the key means."""
    if why in TYPE_PROBLEMS:
        return f"{name} = {value!r} {why}."
    return f"{name} = {value!r} {why} ({f.metadata['doc']})."


def check(obj, error=ValueError) -> None:
    """Refuses an option object with a value outside its declaration (the message names the
    field by its label)."""
    for f in declared(type(obj)):
        value = getattr(obj, f.name)
        why = problem(f, value)
        if why is not None:
            raise error(message(f.metadata["label"] or f.name, f, value, why))


class Checked:
    """Base of the option classes: an instance is checked against its declarations when made."""

    def __post_init__(self):
        check(self)


def options(cls, given: dict):
    """An option object of ``cls`` from the keyword arguments ``given`` that name its fields (taken
    out of ``given``); the others stay for other option classes."""
    names = {f.name for f in fields(cls)}
    return cls(**{k: given.pop(k) for k in list(given) if k in names})


@dataclass(frozen=True)
class SpecimenOptions(Checked):
    """[specimen]: the specimen file, or how to build one (MODEL.md §2)."""
    file: str = param("", "-", "specimen HDF5 file (dem-warp-specimen schema); empty: build one from the keys below")
    shape: str = param(Shape.BOX, "-", "specimen shape (axis z)", choices=Shape)
    size: float = param(0.025, "m", "box side or cylinder diameter")
    height: float = param(0.0, "m", "height; 0: the side (box) or twice the diameter (cylinder)", lo=0.0)
    r_min: float = param(0.369e-3, "m", "smallest sphere radius R_min")
    r_max: float = param(1.108e-3, "m", "largest sphere radius R_max")
    k1: float = param(6.0, "-", "mesh edge over mean radius (Jerier)", lo=0.0, lo_open=True)
    mesostructure: str = param("", "-", "'' (all mortar), 'synthetic', or a labelled volume (.tif/.npy/.h5)")
    voxel_size: float = param(1e-4, "m", "voxel size of the (synthetic or read) volume", lo=0.0, lo_open=True)
    seed: int = param(0, "-", "seed of the packing and of the synthetic mesostructure", lo=0)
    keep_pores: bool = param(True, "-", "keep pore spheres, with the mortar's law (Sdec kept them: thesis Table 2 "
                                        "counts their links, their law is not given; MODEL.md §2); false: remove them "
                                        "(voids, the reading before the interface zone)")


@dataclass(frozen=True)
class ModelOptions(Checked):
    """[model]: links at t = 0 and the micro-macro relation (MODEL.md §3-§4)."""
    links_per_sphere: float = param(12.0, "-", "mean links per sphere the interaction radius is tuned to",
                                    lo=4.0, hi=20.0)
    interaction_radius: float = param(0.0, "-", "fixed lambda instead of tuning it (0: tune)", lo=0.0)
    interface_factor: float = param(3.0, "-", "interface C0 and T are the mortar's divided by this", lo=0.0,
                                    lo_open=True)
    interface_zone: float = param(5e-4, "m", "mortar-mortar links with their midpoint within this distance of an "
                                  "aggregate take the interface law too (MODEL.md §2); 0: only the links that cross "
                                  "an aggregate's surface, one sphere thick, as the thesis counts them", lo=0.0)
    # the thesis' (Rousseau 2009); those identified on this project's packings are 2.850, 2.399, 4.329
    alpha: float = param(3.7, "-", "micro-macro constant alpha of K_n, K_s (MODEL.md §4; thesis, Rousseau "
                                   "2009; dem-warp's packings: 2.850)", lo=0.0, lo_open=True)
    beta: float = param(2.198, "-", "micro-macro constant beta (dem-warp's packings: 2.399)", lo=0.0, lo_open=True)
    gamma: float = param(3.79, "-", "micro-macro constant gamma (dem-warp's packings: 4.329)", lo=0.0, lo_open=True)


@dataclass(frozen=True)
class Physics(Checked):
    """[physics]: which laws a scene uses; a law that is off is compiled out."""
    contacts: bool = param(True, "-", "search and compute contacts between unlinked spheres")
    rotations: bool = param(True, "-", "integrate rotations")
    contact_interaction_radius: float = param(1.0, "-", "lambda_c of new contacts (>= 1)", lo=1.0,
                                              label="contact interaction radius lambda_c")
    compaction: bool = param(False, "-", "compaction law under high confinement (MODEL.md §4); constants in "
                                         "[compaction]")
    track_energy: bool = param(False, "-", "sum damping, friction and external work (energy balance; costs memory "
                                           "traffic)")
    softening_shear: str = param(SofteningShear.COHESION_LOST, "-", "shear of a softening link: 'cohesion_lost' "
                                 "(C0 = 0 once it softens; docs/THESIS.md), 'kept' (full K_s and C0, as written), "
                                 "'cohesion_scaled' or 'scaled' (C0 and K_s; MODEL.md §4)", choices=SofteningShear)
    shear_rupture: bool = param(False, "-", "a link breaks when its shear reaches the Mohr-Coulomb limit "
                                            "(MODEL.md §4)")
    moment_law: bool = param(False, "-", "rolling and twisting resistance of the links (MODEL.md §4, 'Moment "
                                         "law'); constants in [moment_law]")


@dataclass(frozen=True)
class Solver(Checked):
    """[solver]: the stepper (MODEL.md §5)."""
    device: str = param("auto", "-", "'cpu', 'cuda', 'cuda:N' or 'auto' (the command line's --device wins)")
    safety_factor: float = param(0.5, "-", "safety factor p in dt = p min sqrt(m / K_eq)", lo=0.0, hi=1.0,
                                 lo_open=True, label="safety factor p")
    damping: float = param(0.4, "-", "Cundall local damping", lo=0.0, hi=1.0, hi_open=True, label="local damping")
    time_step: float = param(0.0, "s", "fixed dt instead of the p rule (0: p rule)", lo=0.0)
    chunk: int = param(50, "steps", "steps between host checks (one CUDA graph)", lo=1)
    contact_capacity: int = param(8, "-", "contact slots per sphere to start with (rows widen when needed)", lo=1,
                                  hi=64)
    skin: float = param(1.0, "-", "Verlet skin, fraction of R_min", lo=0.0, lo_open=True)
    link_kernel: str = param(LinkKernel.AUTO, "-", "the link force kernel; 'auto': per_link_gather on "
                             "CUDA, per_sphere on the CPU (docs/DESIGN.md)", choices=LinkKernel)
    precision: str = param(Precision.FLOAT32, "-", "the type of every float on the device (MODEL.md §1)",
                           choices=Precision)


@dataclass(frozen=True)
class Output(Checked):
    """[output]: what a run writes and how often."""
    record_every: int = param(500, "steps", "steps between two curve points", lo=1, hi=10**9)
    snapshot_every: int = param(0, "points", "curve points between two VTK snapshots (0: none)", lo=0)
    checkpoint_every: int = param(20, "points", "curve points between two checkpoints (0: none)", lo=0)
    plots: bool = param(True, "-", "write the PNG plots")
    snapshot_links: bool = param(True, "-", "snapshots also hold the intact links and touching contacts as lines "
                                 "(links_*.vtu, with their forces)")
