"""Views of a specimen: VTK points for ParaView and a slice picture like the thesis' figures 6-7."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dem_warp.fileio import atomic_file, save_figure

# one palette for the phases everywhere (slices, views, notebooks): mortar, aggregate, pore
PHASE_COLORS = {0: "#b8b8b8", 1: "#c8823c", 2: "#3a78c2"}
PHASE_NAMES = {0: "mortar", 1: "aggregate", 2: "pore"}


def write_vtk(spec, path: str | Path, point_data: dict | None = None) -> None:
    """Spheres as VTK points (ParaView: Point Gaussian or Glyph by ``radius``), with radius,
    phase, aggregate id, Jerier type and any extra per-sphere arrays."""
    path = Path(path)
    if path.suffix not in (".vtp", ".vtk", ".vtu"):
        raise ValueError(f"{path}: a VTK file of spheres is .vtu, .vtk or .vtp (ParaView's points).")
    data = {"radius": np.asarray(spec.radius, dtype=np.float64), "phase": spec.phase.astype(np.int32),
            "aggregate": np.asarray(spec.aggregate)}
    if spec.sphere_type is not None:
        data["sphere_type"] = spec.sphere_type.astype(np.int32)
    data.update(point_data or {})
    x = np.asarray(spec.center, dtype=np.float64)
    if path.suffix == ".vtp":        # polydata: pyvista (the [view] extra)
        try:
            import pyvista as pv
        except ImportError:
            raise ValueError(f"{path}: .vtp files are written with pyvista (python3 -m pip install "
                             "\"dem-warp[view]\"); .vtu holds the same points without it.") from None
        cloud = pv.PolyData(x)
        for k, v in data.items():
            cloud.point_data[k] = v
        with atomic_file(path, path.suffix) as tmp:
            cloud.save(tmp)
        return
    import meshio
    mesh = meshio.Mesh(x, [("vertex", np.arange(len(x), dtype=np.int64)[:, None])], point_data=data)
    with atomic_file(path, path.suffix) as tmp:
        meshio.write(tmp, mesh, file_format="vtu" if path.suffix == ".vtu" else "vtk")


def slice_png(spec, path: str | Path, axis: int = 2, position: float | None = None, dpi: int = 150) -> None:
    """Cut of the spheres by the plane x_axis = position (default the middle): each cut sphere is
    a disc of radius sqrt(R^2 - d^2), coloured by phase. Drawn with matplotlib (off-screen,
    no graphics driver needed)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.figure import Figure     # no pyplot: a notebook's own backend stays as it is
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle
    lo, hi = spec.domain_min, spec.domain_max
    position = 0.5 * (lo[axis] + hi[axis]) if position is None else position
    d = spec.center[:, axis] - position
    cut = np.abs(d) < spec.radius
    rad = np.sqrt(spec.radius[cut] ** 2 - d[cut] ** 2)
    u, v = [a for a in range(3) if a != axis]
    fig = Figure(figsize=(6, 6 * (hi[v] - lo[v]) / (hi[u] - lo[u])))
    ax = fig.subplots()
    patches = [Circle((x * 1e3, y * 1e3), r * 1e3) for x, y, r in zip(spec.center[cut, u], spec.center[cut, v], rad)]
    colors = [PHASE_COLORS.get(int(p), "red") for p in spec.phase[cut]]
    ax.add_collection(PatchCollection(patches, facecolors=colors, edgecolors="none"))
    ax.set_xlim(lo[u] * 1e3, hi[u] * 1e3)
    ax.set_ylim(lo[v] * 1e3, hi[v] * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[u]} (mm)")
    ax.set_ylabel(f"{'xyz'[v]} (mm)")
    ax.set_title(f"{cut.sum()} spheres cut by {'xyz'[axis]} = {position * 1e3:.2f} mm")
    handles = [Line2D([], [], marker="o", ls="", color=c, label=PHASE_NAMES[p]) for p, c in PHASE_COLORS.items()]
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=dpi)
