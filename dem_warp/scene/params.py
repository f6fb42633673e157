"""Every scene parameter, declared once: name, default, unit and meaning (with the choices or
bounds a value must keep) on the typed scene sections. The schema, the validation and the key
table of docs/REFERENCE.md are made from these declarations (dem_warp.scene.schema).

Plain Python only: reading a scene imports no Warp.
"""
from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields

# the readings of the cohesive law the thesis leaves open (MODEL.md §4); their order is the code
# the link kernels are compiled for (dem_warp.kernels.shear_law.SOFTENING_SHEAR)
SOFTENING_SHEAR = ("kept", "cohesion_scaled", "scaled", "cohesion_lost")
LINK_KERNELS = ("auto", "per_sphere", "per_link", "gather", "per_link_gather")
PRECISIONS = ("float32", "float64")


def param(default=MISSING, unit: str = "-", doc: str = "", *, choices: tuple | None = None, lo: float | None = None,
          hi: float | None = None, lo_open: bool = False, hi_open: bool = False):
    """A dataclass field with its unit, meaning and admissible values (``choices``, or bounds
    ``lo`` and ``hi``, excluded with ``lo_open`` / ``hi_open``)."""
    meta = {"unit": unit, "doc": doc, "choices": choices, "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open}
    return field(metadata=meta) if default is MISSING else field(default=default, metadata=meta)


def declared(cls) -> list:
    """The declared fields of a section class (those made with :func:`param`)."""
    return [f for f in fields(cls) if "unit" in f.metadata]


def admissible(f, value) -> str | None:
    """Why ``value`` is not admissible for field ``f`` (None when it is)."""
    m = f.metadata
    if m["choices"] is not None and value not in m["choices"]:
        names = [repr(c) for c in m["choices"]]
        return f"must be {names[0]} or {names[1]}" if len(names) == 2 else "must be one of " + ", ".join(names)
    if m["lo"] is not None and (value < m["lo"] or (m["lo_open"] and value == m["lo"])):
        return f"must be {'>' if m['lo_open'] else '>='} {m['lo']:g}"
    if m["hi"] is not None and (value > m["hi"] or (m["hi_open"] and value == m["hi"])):
        return f"must be {'<' if m['hi_open'] else '<='} {m['hi']:g}"
    return None


@dataclass(frozen=True)
class SpecimenOptions:
    """[specimen]: the specimen file, or how to build one (MODEL.md §2)."""
    file: str = param("", "-", "specimen HDF5 file (dem-warp-specimen schema); empty: build one from the keys below")
    shape: str = param("box", "-", "'box' or 'cylinder' (axis z)", choices=("box", "cylinder"))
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
class ModelOptions:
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
class Physics:
    """[physics]: which laws a scene uses; a law that is off is compiled out."""
    contacts: bool = param(True, "-", "search and compute contacts between unlinked spheres")
    rotations: bool = param(True, "-", "integrate rotations")
    contact_interaction_radius: float = param(1.0, "-", "lambda_c of new contacts (>= 1)", lo=1.0)
    compaction: bool = param(False, "-", "compaction law under high confinement (MODEL.md §4); constants in "
                                         "[compaction]")
    track_energy: bool = param(False, "-", "sum damping, friction and external work (energy balance; costs memory "
                                           "traffic)")
    softening_shear: str = param("cohesion_lost", "-", "shear of a softening link: 'cohesion_lost' (C0 = 0 once it "
                                 "softens; docs/THESIS.md), 'kept' (full K_s and C0, as written), 'cohesion_scaled' "
                                 "or 'scaled' (C0 and K_s; MODEL.md §4)", choices=SOFTENING_SHEAR)
    shear_rupture: bool = param(False, "-", "a link breaks when its shear reaches the Mohr-Coulomb limit "
                                            "(MODEL.md §4)")


@dataclass(frozen=True)
class Solver:
    """[solver]: the stepper (MODEL.md §5)."""
    device: str = param("auto", "-", "'cpu', 'cuda', 'cuda:N' or 'auto' (the command line's --device wins)")
    safety_factor: float = param(0.5, "-", "safety factor p in dt = p min sqrt(m / K_eq), in (0, 1]", lo=0.0, hi=1.0,
                                 lo_open=True)
    damping: float = param(0.4, "-", "Cundall local damping, in [0, 1)", lo=0.0, hi=1.0, hi_open=True)
    time_step: float = param(0.0, "s", "fixed dt instead of the p rule (0: p rule)", lo=0.0)
    chunk: int = param(50, "steps", "steps between host checks (one CUDA graph)", lo=1)
    contact_capacity: int = param(8, "-", "contact slots per sphere to start with (rows widen when needed)", lo=1,
                                  hi=64)
    skin: float = param(1.0, "-", "Verlet skin, fraction of R_min", lo=0.0, lo_open=True)
    link_kernel: str = param("auto", "-", "'auto' (per_link_gather on CUDA, per_sphere on CPU), 'per_sphere', "
                                          "'per_link', 'gather' or 'per_link_gather'", choices=LINK_KERNELS)
    precision: str = param("float32", "-", "'float32' or 'float64': every float on the device (MODEL.md §1)",
                           choices=PRECISIONS)


@dataclass(frozen=True)
class Output:
    """[output]: what a run writes and how often."""
    record_every: int = param(500, "steps", "steps between two curve points", lo=1)
    snapshot_every: int = param(0, "points", "curve points between two VTK snapshots (0: none)", lo=0)
    checkpoint_every: int = param(20, "points", "curve points between two checkpoints (0: none)", lo=0)
    plots: bool = param(True, "-", "write the PNG plots")
