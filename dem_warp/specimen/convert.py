"""Specimens to and from the plain sphere formats of peer codes.

- YADE: one sphere a line, ``x y z r`` (m), as ``yade.ymport.text`` reads and
  ``yade.export.text`` writes (``#`` lines are comments). Phases are not part of the format: a
  file read from it is all mortar.
- LIGGGHTS: a ``read_data`` file of ``atom_style sphere``: ``atom-ID atom-type diameter density
  x y z`` under ``Atoms``, with the box (``xlo xhi`` ...). Types 1, 2, 3 are mortar, aggregate and
  pore (dem_warp.specimen.files's phases + 1); other types read as mortar.
- dem-warp: the specimen file (HDF5, docs/REFERENCE.md).

Numbers are written with 17 significant digits, so a round trip returns the same float64s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dem_warp.fileio import refuse_existing, write_text
from dem_warp.specimen.files import MORTAR_PHASE, PHASE_NAMES, Specimen

SUFFIXES = {".h5": "dem-warp", ".hdf5": "dem-warp", ".txt": "yade", ".dat": "yade", ".yade": "yade",
            ".data": "liggghts", ".lmp": "liggghts"}


def format_of(path: Path, given: str | None) -> str:
    if given:
        return given
    fmt = SUFFIXES.get(Path(path).suffix.lower())
    if fmt is None:
        raise ValueError(f"cannot tell the format of {path} from its suffix (known: {', '.join(sorted(SUFFIXES))}); "
                         "give --from / --to.")
    return fmt


def _box(center: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (center - radius[:, None]).min(axis=0), (center + radius[:, None]).max(axis=0)


def check_spheres(path, center: np.ndarray, radius: np.ndarray, first_line: int = 1) -> None:
    """Refuses spheres that mean nothing: a centre that is not finite, a radius that is not a
    finite number > 0 (the sphere's line in the file is named, counted from ``first_line``)."""
    bad_c = np.flatnonzero(~np.all(np.isfinite(center), axis=1))
    bad_r = np.flatnonzero(~(np.isfinite(radius) & (radius > 0.0)))
    if len(bad_c):
        i = int(bad_c[0])
        raise ValueError(f"{path}: sphere {i + 1} has the centre {center[i].tolist()}: centres must be finite "
                         f"({len(bad_c)} such spheres).")
    if len(bad_r):
        i = int(bad_r[0])
        raise ValueError(f"{path}: sphere {i + 1} has the radius {radius[i]}: radii must be finite and > 0 "
                         f"({len(bad_r)} such spheres).")


def read_yade(path) -> Specimen:
    """Spheres of a YADE text file (``x y z r`` a line)."""
    rows = []
    for number, line in enumerate(Path(path).read_text().splitlines(), 1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = text.replace(",", " ").split()
        if len(parts) < 4:
            raise ValueError(f"{path}:{number}: expected 'x y z r', got {line!r}.")
        try:
            rows.append([float(p) for p in parts[:4]])
        except ValueError:
            raise ValueError(f"{path}:{number}: not numbers: {line!r}.") from None
    if not rows:
        raise ValueError(f"{path} holds no sphere.")
    data = np.array(rows)
    center, radius = data[:, :3], data[:, 3]
    check_spheres(path, center, radius)
    lo, hi = _box(center, radius)
    n = len(radius)
    return Specimen(center, radius, np.full(n, MORTAR_PHASE, np.int8), np.full(n, -1, np.int32), "box", lo, hi,
                    {"source": f"yade text {Path(path).name}"})


def write_yade(spec: Specimen, path) -> None:
    lines = ["# x y z r (m), written by dem-warp; load with yade.ymport.text(FILE)"]
    lines += [" ".join(f"{v:.17g}" for v in (*c, r)) for c, r in zip(spec.center, spec.radius)]
    write_text(path, "\n".join(lines) + "\n")


def read_liggghts(path) -> Specimen:
    """Spheres of a LIGGGHTS ``read_data`` file of atom_style sphere."""
    lines = Path(path).read_text().splitlines()
    bounds = {}
    atoms, start = None, None
    for i, line in enumerate(lines):
        words = line.split("#", 1)[0].split()
        if len(words) == 2 and words[1] == "atoms":
            atoms = int(words[0])
        elif len(words) == 4 and words[2][1:] in ("lo",) and words[3][1:] == "hi":
            bounds[words[2][0]] = (float(words[0]), float(words[1]))
        elif words[:1] == ["Atoms"]:
            start = i + 1
            break
    if atoms is None or start is None:
        raise ValueError(f"{path}: not a LIGGGHTS data file (no 'N atoms' line or no 'Atoms' section).")
    if atoms < 1:
        raise ValueError(f"{path} holds no sphere ({atoms} atoms).")
    rows = []
    for line in lines[start:]:
        words = line.split("#", 1)[0].split()
        if not words:
            if rows:
                break
            continue
        if len(words) < 7:
            raise ValueError(f"{path}: atom line {line!r} has fewer than 7 columns (id type diameter density x y z).")
        try:
            rows.append([float(w) for w in words[:7]])
        except ValueError:
            raise ValueError(f"{path}: atom line {line!r} is not numbers.") from None
        if len(rows) == atoms:
            break
    if len(rows) != atoms:
        raise ValueError(f"{path}: {atoms} atoms announced, {len(rows)} found.")
    data = np.array(rows)
    data = data[np.argsort(data[:, 0], kind="stable")]
    kinds = data[:, 1].astype(int) - 1
    phase = np.where(np.isin(kinds, list(PHASE_NAMES)), kinds, MORTAR_PHASE).astype(np.int8)
    center, radius = data[:, 4:7], 0.5 * data[:, 2]
    check_spheres(path, center, radius)
    lo, hi = _box(center, radius)
    if len(bounds) == 3:
        lo = np.array([bounds[a][0] for a in "xyz"])
        hi = np.array([bounds[a][1] for a in "xyz"])
    return Specimen(center, radius, phase, np.full(len(radius), -1, np.int32), "box", lo, hi,
                    {"source": f"liggghts data {Path(path).name}"})


def write_liggghts(spec: Specimen, path, density: float = 2187.0) -> None:
    n = len(spec.radius)
    lines = ["LIGGGHTS data file written by dem-warp (atom_style sphere; SI units)", "",
             f"{n} atoms", f"{max(3, int(spec.phase.max()) + 1)} atom types", ""]
    for axis, name in enumerate("xyz"):
        lines.append(f"{spec.domain_min[axis]:.17g} {spec.domain_max[axis]:.17g} {name}lo {name}hi")
    lines += ["", "Atoms", ""]
    for i, (c, r, p) in enumerate(zip(spec.center, spec.radius, spec.phase), 1):
        lines.append(f"{i} {int(p) + 1} {2 * r:.17g} {density:.17g} {c[0]:.17g} {c[1]:.17g} {c[2]:.17g}")
    write_text(path, "\n".join(lines) + "\n")


READERS = {"dem-warp": Specimen.load, "yade": read_yade, "liggghts": read_liggghts}


def convert(source, target, source_format: str | None = None, target_format: str | None = None, *,
            density: float = 2187.0, overwrite: bool = False) -> int:
    """Read ``source`` and write ``target`` in another format; returns the sphere count."""
    source, target = Path(source), Path(target)
    if not source.exists():
        raise FileNotFoundError(f"{source} does not exist.")
    refuse_existing(target, overwrite, "the output")
    if not (np.isfinite(density) and density > 0.0):
        raise ValueError(f"--density = {density} must be a finite density > 0 (kg/m3).")
    fmt_in, fmt_out = format_of(source, source_format), format_of(target, target_format)
    spec = READERS[fmt_in](source)
    check_spheres(source, np.asarray(spec.center), np.asarray(spec.radius))
    if fmt_out == "dem-warp":
        spec.save(target)
    elif fmt_out == "yade":
        write_yade(spec, target)
    else:
        write_liggghts(spec, target, density)
    return len(spec.radius)
