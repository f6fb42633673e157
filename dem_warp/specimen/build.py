"""One call from options to a specimen: mesh, packing, phases, report.

One call from options to a specimen: mesh, packing, mesostructure, report (the CLI's
``dem-warp specimen`` and the Python API share it).
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

from dem_warp.scene.params import SpecimenOptions
from dem_warp.specimen.jerier import jerier_packing
from dem_warp.specimen.mesh import box_mesh, cylinder_mesh, read_mesh
from dem_warp.specimen.mesostructure import (assign_phases, link_repartition, read_volume, sphere_fractions,
                                    synthetic_volume)
from dem_warp.specimen.report import links_at, packing_report
from dem_warp.specimen.files import Specimen


def mesh_edge(k1: float, r_min: float, r_max: float) -> float:
    """Mesh edge length so that edge / k1 is the mean radius (MODEL.md §2)."""
    return k1 * 0.5 * (r_min + r_max)


SOLID_FRACTION = 0.55          # of a Jerier packing (0.53-0.61 measured, docs/DESIGN.md): for the estimate
HOST_BYTES_PER_SPHERE = 2_000  # building: mesh, packing, link search (1M spheres peaked at 1.9 GB, thesis.py build)


def estimated_spheres(volume: float, r_min: float, r_max: float) -> float:
    """Spheres a packing puts in ``volume`` (m3): counts of radius r taken as ~ r^-3 (each
    size class fills about the same volume; Jerier packings are within 15 % of it)."""
    mean_r3 = 2.0 * (r_max - r_min) / (r_min ** -2 - r_max ** -2)
    return SOLID_FRACTION * volume / (4.0 / 3.0 * math.pi * mean_r3)


def specimen_volume(shape: str, size: float, height: float | None) -> float:
    """m3 of a box (size x size x height, default a cube) or a cylinder (diameter size, height
    default 2 x size)."""
    h = height or (2.0 * size if shape == "cylinder" else size)
    return size * size * h * (math.pi / 4.0 if shape == "cylinder" else 1.0)


def host_memory() -> float:
    """Bytes of memory this host has available (Linux), or inf where it cannot be read."""
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def check_build_inputs(shape, size, height, r_min, r_max, k1, voxel_size, mesostructure, mesh_file=None) -> None:
    """Refuses values that mean nothing (nan, negative, R_min >= R_max) and a specimen whose
    estimated sphere count (or synthetic volume) does not fit the host's memory, before meshing."""
    named = {"size": size, "R_min": r_min, "R_max": r_max, "k1": k1, "voxel_size": voxel_size}
    if height is not None:
        named["height"] = height
    for name, value in named.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} = {value} must be a finite number > 0 (SI: m).")
    if not r_min < r_max:
        raise ValueError(f"R_min = {r_min} and R_max = {r_max} must satisfy 0 < R_min < R_max (m).")
    if mesh_file is not None:
        if not Path(mesh_file).is_file():
            raise FileNotFoundError(f"mesh file {mesh_file} does not exist.")
        return
    for name, value in (("size", size), ("height", height)):
        if value is not None and not value > 2.0 * r_max:
            raise ValueError(f"{name} = {value} m holds no sphere of R_max = {r_max} m: the specimen must be "
                             f"larger than 2 R_max = {2 * r_max:g} m (SI: m).")
    h = height or (2.0 * size if shape == "cylinder" else size)
    n = estimated_spheres(specimen_volume(shape, size, h), r_min, r_max)
    need = n * HOST_BYTES_PER_SPHERE
    if mesostructure == "synthetic":
        need += 8.0 * size * size * h / voxel_size ** 3       # the labelled volume and its work arrays
    have = host_memory()
    if need > have:
        raise ValueError(f"this specimen needs about {n:.3g} spheres and {need / 2**30:.3g} GiB to build "
                         f"({size:g} m, radii {r_min:g}-{r_max:g} m), more than the {have / 2**30:.3g} GiB free "
                         "here: check the units (metres), or take larger radii or a smaller specimen.")


def build_specimen(shape: str = SpecimenOptions.shape, size: float = SpecimenOptions.size, height: float | None = None,
                   r_min: float = SpecimenOptions.r_min, r_max: float = SpecimenOptions.r_max,
                   k1: float = SpecimenOptions.k1, mesh_file=None, mesostructure: str | None = None,
                   seed: int = SpecimenOptions.seed, voxel_size: float = SpecimenOptions.voxel_size,
                   mortar_label: int = 0, pore_label: int = 1, dataset: str = "labels",
                   volume_origin=(0.0, 0.0, 0.0), volume_out=None, stop=None) -> tuple[Specimen, dict]:
    """Specimen and its report. ``mesostructure``: None (all mortar), "synthetic" (default
    fractions, written to ``volume_out`` if given) or the path of a labelled volume. ``stop()``,
    called between the stages (mesh, packing, phases), may raise to end the build there (a signal
    noted by the command line: dem_warp.apps.errors.StopSignals)."""
    stop = stop or (lambda: None)
    check_build_inputs(shape, size, height, r_min, r_max, k1, voxel_size, mesostructure, mesh_file)
    t = time.perf_counter()
    edge = mesh_edge(k1, r_min, r_max)
    if mesh_file is not None:
        mesh = read_mesh(mesh_file)
    elif shape == "box":
        mesh = box_mesh((size, size, height or size), edge=edge)
    elif shape == "cylinder":
        mesh = cylinder_mesh(size, height or 2.0 * size, edge=edge)
    else:
        raise ValueError(f"shape = {shape!r} must be 'box' or 'cylinder'.")
    stop()
    packing = jerier_packing(mesh, r_min, r_max, k1=k1, seed=seed)
    stop()
    t_pack = time.perf_counter() - t
    spec = Specimen.from_packing(packing, generator="jerier", k1=k1, seed=seed, mesh_edge=edge,
                                 mesh_tetrahedra=len(mesh.tets))
    report = packing_report(packing.centers, packing.radii, mesh.domain, t_pack)
    if mesostructure:
        if mesostructure == "synthetic":
            volume = synthetic_volume(mesh.domain.lo, mesh.domain.hi, voxel_size, seed=seed)
            stop()
            if volume_out is not None:
                volume.save(volume_out)
        else:
            volume = read_volume(mesostructure, voxel_size, volume_origin, mortar_label, pore_label, dataset=dataset)
        spec.phase, spec.aggregate = assign_phases(spec.center, spec.radius, volume)
        spec.attrs.update(mesostructure=str(mesostructure), voxel_size=voxel_size)
        report["voxel_fractions"] = volume.fractions()
        report["sphere_fractions"] = sphere_fractions(spec.phase, spec.radius)
        a, b = links_at(spec.center, spec.radius)
        report["link_repartition"] = link_repartition(spec.phase, spec.aggregate, a, b)
    return spec, report




def small_cube(seed: int = 0):
    """The 6 mm Jerier cube (R 0.25-0.75 mm, 379 spheres with seed 0) of the tests and the CPU
    benchmarks: small enough for seconds per test on one core, with faces tangent to walls."""
    return build_specimen("box", 0.006, r_min=0.25e-3, r_max=0.75e-3, seed=seed)[0]
