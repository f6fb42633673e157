"""Specimen files (HDF5) and models of concrete from them (MODEL.md §2).

Schema, version 1 (lengths in m):
  /spheres/center     (N, 3) float64
  /spheres/radius     (N,)   float64
  /spheres/phase      (N,)   int8    0 mortar, 1 aggregate, 2 pore
  /spheres/aggregate  (N,)   int32   aggregate id, -1 when none
  attributes: format = "dem-warp-specimen", version = 1, shape ("box" or "cylinder"),
              domain_min, domain_max (3 floats, m); anything else is provenance.
Optional: /spheres/sphere_type (N,) int8 (Jerier type 1-6).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dem_warp.fileio import atomic_h5, reading

MORTAR_PHASE, AGGREGATE_PHASE, PORE_PHASE = 0, 1, 2
PHASE_NAMES = {MORTAR_PHASE: "mortar", AGGREGATE_PHASE: "aggregate", PORE_PHASE: "pore"}
FORMAT = "dem-warp-specimen"
VERSION = 1


@dataclass
class Specimen:
    center: np.ndarray
    radius: np.ndarray
    phase: np.ndarray
    aggregate: np.ndarray
    shape: str
    domain_min: np.ndarray
    domain_max: np.ndarray
    attrs: dict = field(default_factory=dict)
    sphere_type: np.ndarray | None = None

    def __post_init__(self):
        self.center = np.asarray(self.center, dtype=np.float64)
        n = len(self.center)
        self.radius = np.asarray(self.radius, dtype=np.float64)
        self.phase = np.asarray(self.phase, dtype=np.int8)
        self.aggregate = np.asarray(self.aggregate, dtype=np.int32)
        self.domain_min = np.asarray(self.domain_min, dtype=np.float64)
        self.domain_max = np.asarray(self.domain_max, dtype=np.float64)
        checks = [("spheres/center", self.center.shape, (n, 3)), ("spheres/radius", self.radius.shape, (n,)),
                  ("spheres/phase", self.phase.shape, (n,)), ("spheres/aggregate", self.aggregate.shape, (n,)),
                  ("domain_min", self.domain_min.shape, (3,)), ("domain_max", self.domain_max.shape, (3,))]
        for name, got, want in checks:
            if got != want:
                raise ValueError(f"specimen: {name} has shape {got}, expected {want}.")
        if self.shape not in ("box", "cylinder"):
            raise ValueError(f"specimen: shape = {self.shape!r} must be 'box' or 'cylinder'.")
        bad = set(np.unique(self.phase).tolist()) - {MORTAR_PHASE, AGGREGATE_PHASE, PORE_PHASE}
        if bad:
            raise ValueError(f"specimen: unknown phase labels {sorted(bad)} (0 mortar, 1 aggregate, 2 pore).")

    def domain(self):
        """The analytic domain of the file's attributes (a cylinder of axis z fills its box)."""
        from dem_warp.specimen.mesh import Domain
        if self.shape == "cylinder":
            mid = 0.5 * (self.domain_min + self.domain_max)
            radius = 0.5 * float(self.domain_max[0] - self.domain_min[0])
            return Domain("cylinder", self.domain_min, self.domain_max, {"center": mid[:2].tolist(), "radius": radius})
        return Domain("box", self.domain_min, self.domain_max)

    @classmethod
    def from_packing(cls, packing, **attrs) -> "Specimen":
        n = len(packing.radii)
        d = packing.domain
        return cls(packing.centers, packing.radii, np.zeros(n, np.int8), np.full(n, -1, np.int32),
                   d.shape if d.shape in ("box", "cylinder") else "box", d.lo, d.hi, dict(attrs),
                   packing.sphere_type)

    def save(self, path: str | Path) -> None:
        """Write the file atomically (to a temporary name, then rename)."""
        path = Path(path)
        with atomic_h5(path) as f:
            g = f.create_group("spheres")
            g["center"] = self.center
            g["radius"] = self.radius
            g["phase"] = self.phase
            g["aggregate"] = self.aggregate
            if self.sphere_type is not None:
                g["sphere_type"] = np.asarray(self.sphere_type, dtype=np.int8)
            for name, d in g.items():
                d.attrs["units"] = "m" if name in ("center", "radius") else "1"
            g["phase"].attrs["legend"] = json.dumps({str(k): v for k, v in PHASE_NAMES.items()})
            f.attrs.update({"format": FORMAT, "version": VERSION, "shape": self.shape,
                            "domain_min": self.domain_min, "domain_max": self.domain_max})
            for k, v in self.attrs.items():
                f.attrs[k] = v

    @classmethod
    def load(cls, path: str | Path) -> "Specimen":
        import h5py
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"specimen file {path} does not exist.")
        with reading(path, "specimen"), h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ValueError(f"{path}: attribute format = {f.attrs.get('format')!r}, expected {FORMAT!r}.")
            if int(f.attrs.get("version", -1)) != VERSION:
                raise ValueError(f"{path}: version {f.attrs.get('version')} is not supported (expected {VERSION}).")
            for name in ("center", "radius", "phase", "aggregate"):
                if f"spheres/{name}" not in f:
                    raise ValueError(f"{path}: dataset spheres/{name} is missing.")
            for name in ("shape", "domain_min", "domain_max"):
                if name not in f.attrs:
                    raise ValueError(f"{path}: root attribute {name} is missing.")
            g = f["spheres"]
            extra = {k: v for k, v in f.attrs.items() if k not in ("format", "version", "shape", "domain_min",
                                                                     "domain_max")}
            shape = f.attrs["shape"]
            return cls(g["center"][()], g["radius"][()], g["phase"][()], g["aggregate"][()],
                       shape.decode() if isinstance(shape, bytes) else str(shape), f.attrs["domain_min"],
                       f.attrs["domain_max"], extra, g["sphere_type"][()] if "sphere_type" in g else None)


OVERLAP_WARNED = 0.05      # overlap / smaller radius: a packing's own overlaps are far below (5e-4, Jerier)
OVERLAP_REFUSED = 0.5      # beyond: the file is not a packing (duplicated spheres, wrong units)


def check_packing(spec: Specimen, where) -> str | None:
    """Refuses a specimen with spheres outside its domain (domain_min/max, by more than their
    radius) or overlapping by more than OVERLAP_REFUSED of the smaller radius; returns a warning
    (with the count) above OVERLAP_WARNED, else None."""
    from scipy.spatial import cKDTree
    c, r = np.asarray(spec.center, dtype=np.float64), np.asarray(spec.radius, dtype=np.float64)
    lo, hi = np.asarray(spec.domain_min, dtype=np.float64), np.asarray(spec.domain_max, dtype=np.float64)
    out = np.any((c < lo - 2 * r[:, None]) | (c > hi + 2 * r[:, None]), axis=1)
    if out.any():
        k = int(np.flatnonzero(out)[0])
        raise ValueError(f"{where}: {int(out.sum()):,} spheres lie outside the specimen's domain {lo.tolist()} - "
                         f"{hi.tolist()} m (the first, row {k}, at {c[k].tolist()} m); check the file's centres.")
    if len(r) < 2:
        return None
    pairs = cKDTree(c).query_pairs(2.0 * float(r.max()), output_type="ndarray")
    if len(pairs) == 0:
        return None
    a, b = pairs[:, 0], pairs[:, 1]
    overlap = (r[a] + r[b] - np.linalg.norm(c[a] - c[b], axis=1)) / np.minimum(r[a], r[b])
    worst = float(overlap.max())
    if worst > OVERLAP_REFUSED:
        raise ValueError(f"{where}: {int(np.sum(overlap > OVERLAP_REFUSED)):,} sphere pairs overlap by more than "
                         f"{OVERLAP_REFUSED:g} of the smaller radius (worst {worst:.3g}); this is not a packing "
                         "(duplicated spheres, or centres and radii in different units).")
    if worst > OVERLAP_WARNED:
        return (f"{where}: {int(np.sum(overlap > OVERLAP_WARNED)):,} sphere pairs overlap by more than "
                f"{OVERLAP_WARNED:g} of the smaller radius (worst {worst:.3g}): their links start prestressed.")
    return None


# the file format as docs/REFERENCE.md shows it (dem_warp.apps.reference)
FILE_TABLE = """\
| path | shape, type | meaning |
|---|---|---|
| `spheres/center` | (N, 3) float64 | centres, m |
| `spheres/radius` | (N,) float64 | radii, m |
| `spheres/phase` | (N,) int8 | 0 mortar, 1 aggregate, 2 pore (attribute `legend`: that mapping as JSON) |
| `spheres/aggregate` | (N,) int32 | aggregate id (its label), -1 when none |
| `spheres/sphere_type` | (N,) int8, optional | Jerier type 1-6 |
| attribute `format` | str | `dem-warp-specimen` |
| attribute `version` | int | 1 |
| attribute `shape` | str | `box` or `cylinder` |
| attributes `domain_min`, `domain_max` | 3 floats | bounding box of the specimen, m |

Other attributes (generator, k1, seed, mesh edge, mesostructure, voxel size) are provenance.
Any file with these datasets and attributes loads, whoever wrote it; the file is written to
a temporary name and renamed, so a crash never leaves a half-written specimen.
Every dataset carries a `units` attribute (`m` for centres and radii, `1` otherwise); files
written before it existed read the same.
"""
