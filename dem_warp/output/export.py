"""A result's final (deformed) state in the formats of peer codes (``dem-warp convert result.h5``).

- YADE text (``.txt``): ``#format x_y_z_r_attrs`` with the columns ``x y z r`` (m) then
  ``damage mean_stress von_mises`` (Pa), which ``yade.ymport.textExt(FILE, format='x_y_z_r_attrs',
  attrs=a)`` reads (the attributes into ``a``).
- LIGGGHTS data (``.data``): the deformed spheres as a ``read_data`` file (dem_warp.specimen.convert).
- LAMMPS dump (``.dump``, ``.lammpstrj``): one ``ITEM: ATOMS`` frame of id, type (phase + 1),
  x y z, radius, damage, the Love-Weber stress (sxx syy szz sxy sxz syz, Pa, compression
  positive), mean stress, von Mises, coordination and velocity: LAMMPS' ``read_dump`` and OVITO
  read it.
- dem-warp (``.h5``): a specimen file of the deformed spheres.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dem_warp.fileio import refuse_existing, write_text
from dem_warp.output.results import read_result
from dem_warp.specimen.convert import format_of, write_liggghts
from dem_warp.specimen.files import Specimen

DUMP_SUFFIXES = (".dump", ".lammpstrj")


def deformed_specimen(result: dict, path) -> Specimen:
    """The spheres of a result at the end of its run, as a specimen (phases of the result)."""
    sp = result.get("spheres")
    if sp is None:
        raise ValueError(f"{path} holds no final state (a result file of version 1): run it again to export it.")
    c, r = np.asarray(sp["center"], dtype=np.float64), np.asarray(sp["radius"], dtype=np.float64)
    return Specimen(c, r, np.asarray(sp["phase"], dtype=np.int8), np.full(len(r), -1, np.int32), "box",
                    (c - r[:, None]).min(axis=0), (c + r[:, None]).max(axis=0),
                    {"source": f"final state of {Path(path).name}"})


def sphere_columns(sp: dict) -> dict[str, np.ndarray]:
    """Damage and, in results of version 3, the stress columns of the spheres (NaN before)."""
    n = len(sp["radius"])
    nan = np.full(n, np.nan)
    stress = np.asarray(sp["stress"]) if "stress" in sp else np.full((n, 3, 3), np.nan)
    return {"damage": np.asarray(sp["damage"]), "sxx": stress[:, 0, 0], "syy": stress[:, 1, 1], "szz": stress[:, 2, 2],
            "sxy": stress[:, 0, 1], "sxz": stress[:, 0, 2], "syz": stress[:, 1, 2],
            "mean_stress": np.asarray(sp.get("mean_stress", nan)), "von_mises": np.asarray(sp.get("von_mises", nan)),
            "coordination": np.asarray(sp.get("coordination", np.zeros(n, np.int32)))}


def write_yade_attrs(result: dict, path) -> None:
    sp = result["spheres"]
    cols = sphere_columns(sp)
    names = ("damage", "mean_stress", "von_mises")
    lines = ["#format x_y_z_r_attrs", "# final state of a dem-warp run: m, Pa (compression positive); read with "
             "yade.ymport.textExt(FILE, format='x_y_z_r_attrs', attrs=a)", "# x y z r " + " ".join(names)]
    lines += [" ".join(f"{v:.17g}" for v in (*c, r, *(cols[k][i] for k in names)))
              for i, (c, r) in enumerate(zip(sp["center"], sp["radius"]))]
    write_text(path, "\n".join(lines) + "\n")


def write_lammps_dump(result: dict, path) -> None:
    sp = result["spheres"]
    c = np.asarray(sp["center"])
    lo, hi = (c - sp["radius"][:, None]).min(axis=0), (c + sp["radius"][:, None]).max(axis=0)
    cols = sphere_columns(sp)
    names = ["damage", "sxx", "syy", "szz", "sxy", "sxz", "syz", "mean_stress", "von_mises", "coordination"]
    lines = ["ITEM: TIMESTEP", str(int(result["attrs"].get("steps", 0))), "ITEM: NUMBER OF ATOMS", str(len(c)),
             "ITEM: BOX BOUNDS ff ff ff"] + [f"{lo[a]:.17g} {hi[a]:.17g}" for a in range(3)]
    lines.append("ITEM: ATOMS id type x y z radius " + " ".join(names) + " vx vy vz")
    v = np.asarray(sp["velocity"])
    for i in range(len(c)):
        values = [f"{c[i, a]:.17g}" for a in range(3)] + [f"{sp['radius'][i]:.17g}"]
        values += [f"{cols[k][i]:.10g}" for k in names] + [f"{v[i, a]:.10g}" for a in range(3)]
        lines.append(f"{int(sp['sphere_id'][i]) + 1} {int(sp['phase'][i]) + 1} " + " ".join(values))
    write_text(path, "\n".join(lines) + "\n")


def export_result(source, target, target_format: str | None = None, *, density: float = 2187.0,
                  overwrite: bool = False) -> int:
    """The final state of the result ``source`` written to ``target`` (format from
    ``target_format`` or the suffix: yade, liggghts, lammps-dump, dem-warp); returns the sphere count."""
    source, target = Path(source), Path(target)
    refuse_existing(target, overwrite, "the output")
    result = read_result(source)
    spec = deformed_specimen(result, source)
    fmt = target_format or ("lammps-dump" if target.suffix.lower() in DUMP_SUFFIXES else format_of(target, None))
    if fmt == "yade":
        write_yade_attrs(result, target)
    elif fmt == "liggghts":
        write_liggghts(spec, target, density)
    elif fmt == "lammps-dump":
        write_lammps_dump(result, target)
    elif fmt == "dem-warp":
        spec.save(target)
    else:
        raise ValueError(f"a result exports to yade, liggghts, lammps-dump or dem-warp, not {fmt!r}.")
    return len(spec.radius)
