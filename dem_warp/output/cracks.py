"""Cracks: the broken links of a run, when and how each broke, where it is (MODEL.md §6).

Each broken link is a crack element: a disc at its contact point, normal along the link,
radius sqrt(S_int / pi) (the area the link stood for, MODEL.md §4). The table goes into
result.h5 (group ``cracks``) and, as polygons, into VTK files that ParaView, pyvista and
meshio read (``cracks.vtu`` at the end of a run; ``cracks_<step>.vtu`` beside each snapshot,
from the first crack on: meshio reads no empty VTK file).
"""
from __future__ import annotations

import numpy as np

from dem_warp.fileio import atomic_file

MODES = ("tension", "shear")     # how a link broke: its softening ran out, or (shear_rupture) its shear limit
DISC_SIDES = 12

# column -> (unit, meaning): the schema of result.h5's ``cracks`` group (docs/REFERENCE.md)
COLUMNS = {
    "link": ("1", "index of the link in the run's link arrays"),
    "sphere_a": ("1", "row of the specimen file of the link's first sphere"),
    "sphere_b": ("1", "row of the specimen file of its second sphere"),
    "step": ("1", "step at which the link broke"),
    "time": ("s", "time at which it broke"),
    "mode": ("1", "0: tension (softening ran out), 1: shear (physics.shear_rupture)"),
    "link_type": ("1", "row of the link-type legend (attribute `legend` of the group): phase pair"),
    "position": ("m", "contact point in the current configuration (x, y, z, specimen frame)"),
    "normal": ("1", "unit vector along the link, from sphere_a to sphere_b"),
    "radius": ("m", "crack-disc radius sqrt(S_int / pi)"),
}


def crack_table(sim, specimen_rows=None) -> dict[str, np.ndarray]:
    """The broken links of the simulator's current state as columns (see ``COLUMNS``), in the
    order they broke. ``specimen_rows`` maps device spheres to specimen rows (default: the model's)."""
    m, s = sim.model, sim.state
    if m.links.count == 0:
        return empty_table()
    step = s.link_broken_step.numpy()
    links = np.flatnonzero(step > 0)
    links = links[np.argsort(step[links], kind="stable")]
    a, b = (x[links] for x in m.link_pairs())
    x = m.centers + s.u.numpy().astype(np.float64)
    d = x[b] - x[a]
    dist = np.linalg.norm(d, axis=1)
    n = d / np.maximum(dist, 1e-300)[:, None]
    ra, rb = m.radii[a], m.radii[b]
    position = x[a] + n * (ra + 0.5 * (dist - ra - rb))[:, None]      # mid-gap on the line of centres
    rows = np.asarray(specimen_rows if specimen_rows is not None else getattr(m, "specimen_rows", m.order))
    return {"link": links.astype(np.int64), "sphere_a": rows[a].astype(np.int64), "sphere_b": rows[b].astype(np.int64),
            "step": step[links].astype(np.int64), "time": sim.time_of_steps(step[links]),
            "mode": (s.link_u_max.numpy()[links] < 0).astype(np.int8),
            "link_type": m.links.law.numpy()[links].astype(np.int32), "position": position,
            "normal": n, "radius": np.sqrt(m.links.s_int.numpy()[links].astype(np.float64) / np.pi)}


def empty_table() -> dict[str, np.ndarray]:
    shapes = {"position": (0, 3), "normal": (0, 3)}
    return {k: np.zeros(shapes.get(k, (0,))) for k in COLUMNS}


def disc_polygons(table: dict):
    """The cracks as polygons, one disc of DISC_SIDES sides per broken link, in the plane normal to
    the link and centred on its contact point: (points (k * DISC_SIDES, 3), cells (k, DISC_SIDES),
    cell data step, time, mode, link_type, sphere_a, sphere_b and normal). No string arrays:
    meshio reads no VTK strings; the link-type legend is in result.h5 (``cracks`` attribute
    ``legend``)."""
    k = len(table["step"])
    c = np.asarray(table["position"], dtype=np.float64).reshape(-1, 3)
    n = np.asarray(table["normal"], dtype=np.float64).reshape(-1, 3)
    # two unit vectors across each normal
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(n, helper)
    e1 /= np.maximum(np.linalg.norm(e1, axis=1), 1e-300)[:, None]
    e2 = np.cross(n, e1)
    angle = 2 * np.pi * np.arange(DISC_SIDES) / DISC_SIDES
    r = np.asarray(table["radius"], dtype=np.float64)[:, None, None]
    pts = c[:, None, :] + r * (np.cos(angle)[None, :, None] * e1[:, None, :] + np.sin(angle)[None, :, None] * e2[:, None, :])
    cells = np.arange(k * DISC_SIDES, dtype=np.int64).reshape(k, DISC_SIDES)
    data = {key: np.asarray(table[key]) for key in ("step", "time", "mode", "link_type", "sphere_a", "sphere_b")}
    data["normal"] = n
    return pts.reshape(-1, 3), cells, data


def disc_grid(table: dict):
    """The crack discs (:func:`disc_polygons`) as a pyvista UnstructuredGrid, for views."""
    import pyvista as pv
    if len(table["step"]) == 0:       # no crack yet: an empty grid (pyvista refuses empty data arrays)
        return pv.UnstructuredGrid()
    pts, cells, data = disc_polygons(table)
    k = len(cells)
    flat = np.hstack([np.full((k, 1), DISC_SIDES), cells]).ravel()
    grid = pv.UnstructuredGrid(flat, np.full(k, pv.CellType.POLYGON, dtype=np.uint8), pts)
    for key, value in data.items():
        grid.cell_data[key] = value
    return grid


def write_discs(table: dict, path) -> None:
    """The crack discs as one .vtu file (written to a temporary name, then renamed), by meshio:
    it needs numpy only, so a run writes its files where VTK is not installed (a GPU host)."""
    import meshio

    pts, cells, data = disc_polygons(table)
    mesh = meshio.Mesh(pts, [("polygon", cells)], cell_data={k: [v] for k, v in data.items()})
    with atomic_file(path, ".vtu") as tmp:
        meshio.write(tmp, mesh, file_format="vtu")


def mean_abs_component(table: dict, axis: int = 2) -> float:
    """Mean |n_axis| of the crack normals (1: all along the axis, 0.5 for random directions)."""
    n = np.asarray(table["normal"]).reshape(-1, 3)
    return float(np.mean(np.abs(n[:, axis]))) if len(n) else float("nan")
