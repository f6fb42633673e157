"""Pictures of a run (``dem-warp view RESULT_DIR``): sections, force chains, stress, cracks, movies.

Sections are true sections: the plane y = mid cuts each sphere it meets in a disc of radius
sqrt(R^2 - d^2), drawn with matplotlib with the colour range of the section, axes in mm, a
scale bar and the load direction. Force chains draw the links and contacts near the plane as
lines between the centres, wider for larger forces. The crack discs are drawn in 3-D with pyvista
(VTK) where it can render off-screen (a display, EGL or OSMesa; a probe in a child process finds
which), else with matplotlib's 3-D polygons, and the command says which.

Pictures (PNG, in RESULT_DIR or ``--out``):
  view_damage.png          section coloured by damage, with the crack traces in the plane
  view_phases.png          section coloured by phase (mortar, aggregate, pore: PHASE_COLORS)
  view_stress.png          section coloured by each sphere's axial stress (Love-Weber)
  view_force_chains.png    links and contacts near the plane, width by force, compression red
  view_cracks.png          every broken link as a disc, in 3-D, coloured by mode (tension, shear)
  view_cracks_by_type.png  the crack discs of each link family present (mortar, aggregate, interface)
  view_damage.gif, .mp4    (``--movie``) the damage section over the snapshots
"""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from dem_warp.fileio import atomic_file, save_figure
from dem_warp.output.specimen_views import PHASE_COLORS, PHASE_NAMES

PICTURES = ("view_damage.png", "view_phases.png", "view_stress.png", "view_force_chains.png", "view_cracks.png",
            "view_cracks_by_type.png")
MOVIES = ("view_damage.gif", "view_damage.mp4")
MODE_NAMES = {0: "tension", 1: "shear"}
MODE_COLORS = {0: "#d62728", 1: "#1f77b4"}
_PROBE = """
import numpy as np, pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(64, 48))
p.add_mesh(pv.Sphere(), color="red")
img = p.screenshot(return_img=True)
print("OK" if len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 1 else "FLAT")
"""


def vtk_backend() -> str | None:
    """The VTK window class that renders off-screen here ('' for VTK's own choice, with a
    display), or None where VTK cannot render. Each try runs in a child process: a missing GL
    library can abort the process that tries."""
    tries = [""] if os.environ.get("DISPLAY") else []
    tries += ["vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow"]
    for window in tries:
        env = dict(os.environ, **({"VTK_DEFAULT_OPENGL_WINDOW": window} if window else {}))
        try:
            out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                                 timeout=120)
        except subprocess.TimeoutExpired:
            continue
        if out.returncode == 0 and out.stdout.strip().endswith("OK"):
            return window
    return None


def load_end_state(result_dir: Path) -> dict:
    """The final spheres, links and cracks of a run folder (result.h5 of version 2 or later),
    its title and how it was loaded."""
    from dem_warp.output.results import describe, read_result
    path = Path(result_dir) / "result.h5"
    r = read_result(path)
    for group in ("spheres", "cracks"):
        if group not in r:
            raise ValueError(f"{path} holds no {group} group (the final state of a result file of version 2): run "
                             "it again with this dem-warp to get the pictures.")
    return {"spheres": r["spheres"], "cracks": r["cracks"], "links": r.get("links"),
            "legend": r.get("cracks_legend", {}), "title": describe(r), "protocol": str(r["attrs"]["protocol"]),
            "strain": float(r["curve"]["axial_strain"][-1]), "result": r}


def strain_text(protocol: str, strain: float) -> str:
    """The axial strain as the test reads it: tension positive for a tension test."""
    if protocol == "uniaxial_tension":
        return f"axial strain {-100 * strain:.3g} % (tension)"
    return f"axial strain {100 * strain:.3g} %"


def section(spheres: dict, axis: int = 1, at: float | None = None):
    """The true section of the spheres by the plane normal to ``axis`` through ``at`` (default
    the middle): (the spheres it cuts, the radii of their discs, the plane's position)."""
    x, r = spheres["center"], spheres["radius"]
    if at is None:
        at = 0.5 * (x[:, axis].min() + x[:, axis].max())
    d = x[:, axis] - at
    keep = np.abs(d) < r
    return keep, np.sqrt(r[keep] ** 2 - d[keep] ** 2), at


def _nice_length(span: float) -> float:
    """A round length near a fifth of ``span`` (m): 1, 2 or 5 times a power of ten."""
    target = span / 5.0
    p = 10.0 ** np.floor(np.log10(target))
    return float(min((1.0, 2.0, 5.0, 10.0), key=lambda k: abs(k * p - target)) * p)


def _frame(ax, spheres: dict, protocol: str) -> None:
    """Axes in mm, the scale bar and the load arrows around the section of ``spheres``."""
    from matplotlib.ticker import FuncFormatter
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
    x, r = spheres["center"], spheres["radius"]
    lo, hi = (x - r[:, None]).min(axis=0), (x + r[:, None]).max(axis=0)
    width, height = hi[0] - lo[0], hi[2] - lo[2]
    pad = 0.2 * height
    ax.set_xlim(lo[0] - 0.25 * width, hi[0] + 0.25 * width)
    ax.set_ylim(lo[2] - pad, hi[2] + pad)
    ax.set_aspect("equal")
    mm = FuncFormatter(lambda v, _: f"{1e3 * v:g}")
    ax.xaxis.set_major_formatter(mm)
    ax.yaxis.set_major_formatter(mm)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    bar = _nice_length(width)
    ax.add_artist(AnchoredSizeBar(ax.transData, bar, f"{1e3 * bar:g} mm", "lower right", pad=0.4, frameon=False,
                                  size_vertical=0.015 * height))
    inward = protocol != "uniaxial_tension"
    cx = 0.5 * (lo[0] + hi[0])
    arrow = {"arrowstyle": "-|>", "lw": 2.0, "color": "black", "mutation_scale": 18}
    for edge, out in ((hi[2], 1.0), (lo[2], -1.0)):
        far, near = edge + out * 0.17 * height, edge + out * 0.03 * height
        ax.annotate("", xy=(cx, near if inward else far), xytext=(cx, far if inward else near), arrowprops=arrow)
    ax.text(cx + 0.04 * width, hi[2] + 0.1 * height, "load" if protocol != "hydrostatic" else "pressure",
            fontsize=9, va="center")
    if protocol.startswith("triaxial") or protocol == "hydrostatic":
        cz = 0.5 * (lo[2] + hi[2])
        for edge, out in ((hi[0], 1.0), (lo[0], -1.0)):
            ax.annotate("", xy=(edge + out * 0.03 * width, cz), xytext=(edge + out * 0.2 * width, cz),
                        arrowprops={**arrow, "lw": 1.2})
        if protocol.startswith("triaxial"):
            ax.text(hi[0] + 0.03 * width, cz + 0.05 * height, "confinement", fontsize=8)


def _discs(ax, spheres, keep, radii, values, cmap, norm):
    """The section's discs, coloured by ``values`` (one per disc)."""
    from matplotlib.collections import EllipseCollection
    x = spheres["center"][keep]
    col = EllipseCollection(2 * radii, 2 * radii, np.zeros(len(radii)), units="xy", offsets=x[:, [0, 2]],
                            offset_transform=ax.transData, cmap=cmap, norm=norm, linewidths=0.0)
    col.set_array(np.asarray(values, dtype=np.float64))
    ax.add_collection(col)
    return col


def _figure(title: str, fixed: bool = False):
    """A figure of one section; ``fixed``: axes at fixed places (a movie's frames line up)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(7.2, 6.4), layout=None if fixed else "constrained")
    ax = fig.add_axes((0.1, 0.08, 0.66, 0.8)) if fixed else fig.subplots()
    fig.suptitle(title, fontsize=9, wrap=True)
    return fig, ax


def crack_traces(cracks: dict, at: float, slab: float, axis: int = 1, most: int | None = None):
    """The crack discs whose centre lies within ``slab`` of the plane (the ``most`` nearest of
    them), as their traces on it: segments in the plane's (x, z) coordinates, across the
    projected normal, of the disc's diameter. Returns (segments, the distance they reach)."""
    if len(cracks["step"]) == 0:
        return np.zeros((0, 2, 2)), 0.0
    c, n, r = cracks["position"], cracks["normal"], cracks["radius"]
    d = np.abs(c[:, axis] - at)
    keep = np.flatnonzero(d < slab)
    if most is not None and len(keep) > most:
        keep = keep[np.argsort(d[keep], kind="stable")[:most]]
    reach = float(d[keep].max()) if len(keep) else 0.0
    c, n, half = c[keep], n[keep], r[keep]
    along = np.column_stack([-n[:, 2], n[:, 0]])           # in the plane, across the normal
    along /= np.maximum(np.linalg.norm(along, axis=1), 1e-300)[:, None]
    mid = c[:, [0, 2]]
    return np.stack([mid - half[:, None] * along, mid + half[:, None] * along], axis=1), reach


# at most this many crack traces on a section: the nearest to the plane (a crushed specimen has
# thousands, which would hide the section)
TRACES = 150


def _add_traces(ax, end: dict, at: float, color: str = "black") -> None:
    from matplotlib.collections import LineCollection
    y = end["spheres"]["center"][:, 1]
    slab = 0.25 * float(y.max() - y.min())      # the middle half of the depth at most
    traces, reach = crack_traces(end["cracks"], at, slab, most=TRACES)
    ax.add_collection(LineCollection(traces, colors=color, linewidths=1.2,
                                     label=f"traces of the {len(traces)} crack discs within {1e3 * reach:.2g} mm "
                                           "of the plane"))


def damage_section(end: dict, path: Path) -> Path:
    """The section coloured by damage (the section's colour range), with the crack traces."""
    return save_figure(damage_figure(end), path, dpi=130)


def damage_figure(end: dict, spheres=None, title=None, vmax=None):
    """The figure of :func:`damage_section`; given ``spheres`` (a snapshot's), a movie frame:
    colours up to ``vmax``, axes at fixed places, no traces."""
    from matplotlib.colors import Normalize
    sp = spheres if spheres is not None else end["spheres"]
    keep, radii, at = section(sp)
    values = sp["damage"][keep]
    top = vmax if vmax is not None else max(float(values.max()) if len(values) else 0.0, 1e-3)
    fig, ax = _figure(title or f"{end['title']}, {strain_text(end['protocol'], end['strain'])}\n"
                      "section at mid-depth (y): damage = broken / initial links of each sphere; black: crack traces",
                      fixed=spheres is not None)
    col = _discs(ax, sp, keep, radii, values, "magma_r", Normalize(0.0, top))
    if spheres is None:
        _add_traces(ax, end, at)
        ax.figure.legend(loc="outside lower center", fontsize=8, frameon=False)
        fig.colorbar(col, ax=ax, label="damage", shrink=0.8)
    else:
        fig.colorbar(col, cax=fig.add_axes((0.82, 0.18, 0.03, 0.6)), label="damage")
    _frame(ax, sp, end["protocol"])
    return fig


def phase_section(end: dict, path: Path) -> Path:
    from matplotlib.colors import BoundaryNorm
    from matplotlib.patches import Patch
    sp = end["spheres"]
    keep, radii, _ = section(sp)
    legend = end["result"].get("spheres_legend") or {0: "mortar", 1: "aggregate"}
    fig, ax = _figure(f"{end['title']}\nsection at mid-depth (y), phases")
    cmap = _phase_colormap()
    _discs(ax, sp, keep, radii, sp["phase"][keep], cmap, BoundaryNorm(np.arange(-0.5, len(PHASE_COLORS)), cmap.N))
    present = sorted(set(np.unique(sp["phase"]).tolist()))
    fig.legend(handles=[Patch(color=PHASE_COLORS.get(k, "black"), label=legend.get(k, PHASE_NAMES.get(k, str(k))))
                        for k in present], loc="outside lower center", ncols=len(present), fontsize=8, frameon=False)
    _frame(ax, sp, end["protocol"])
    return save_figure(fig, path, dpi=130)


def axial_stress(spheres: dict) -> np.ndarray:
    """Each sphere's sigma_zz (Pa, compression positive): version 3 results' Love-Weber stress."""
    return np.asarray(spheres["stress"])[:, 2, 2]


def stress_section(end: dict, path: Path) -> Path:
    from matplotlib.colors import TwoSlopeNorm
    sp = end["spheres"]
    fig, ax = _figure(f"{end['title']}, {strain_text(end['protocol'], end['strain'])}\nsection at mid-depth (y): "
                      "axial stress of each sphere (Love-Weber), compression positive")
    keep, radii, _ = section(sp)
    if "stress" in sp:
        s = axial_stress(sp)[keep] * 1e-6
        top = max(float(np.abs(s).max()) if len(s) else 0.0, 1e-9)
        col = _discs(ax, sp, keep, radii, s, "RdBu_r", TwoSlopeNorm(0.0, -top, top))
        fig.colorbar(col, ax=ax, label="sigma_zz (MPa): red compression, blue tension", shrink=0.8)
    else:
        ax.text(0.5, 0.5, "no stress in this result (version 2): run it again", transform=ax.transAxes, ha="center")
    _frame(ax, sp, end["protocol"])
    return save_figure(fig, path, dpi=130)


def force_chain_picture(end: dict, path: Path) -> Path:
    """The links and contacts whose midpoint lies within a mean radius of the section plane, as
    lines between the centres: width by |normal force|, red compression, blue tension."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    sp, links = end["spheres"], end["links"]
    keep, radii, at = section(sp)
    fig, ax = _figure(f"{end['title']}, {strain_text(end['protocol'], end['strain'])}\nforce chains: links and "
                      "contacts within one mean radius of the mid-depth plane, width by normal force")
    _discs(ax, sp, keep, radii, np.zeros(int(keep.sum())), "Greys", None).set_alpha(0.12)
    if links is not None and len(links["sphere_a"]):
        row = np.searchsorted(sp["sphere_id"], links["sphere_a"]), np.searchsorted(sp["sphere_id"], links["sphere_b"])
        xa, xb = sp["center"][row[0]], sp["center"][row[1]]
        near = np.abs(0.5 * (xa[:, 1] + xb[:, 1]) - at) < sp["radius"].mean()
        f = links["normal_force"][near]
        scale = max(float(np.percentile(np.abs(f), 99)) if len(f) else 0.0, 1e-30)
        seg = np.stack([xa[near][:, [0, 2]], xb[near][:, [0, 2]]], axis=1)
        order = np.argsort(np.abs(f))            # the strongest on top
        ax.add_collection(LineCollection(seg[order], linewidths=0.2 + 3.0 * np.minimum(np.abs(f[order]) / scale, 1.5),
                                         colors=np.where(f[order] >= 0.0, "#c0392b", "#2e6fd0")))
        _add_traces(ax, end, at, color="0.25")
        ax.figure.legend(handles=[Line2D([], [], color="#c0392b", lw=2.5, label="compression"),
                           Line2D([], [], color="#2e6fd0", lw=2.5, label="tension"),
                           ax.collections[-1],
                           Line2D([], [], color="none", label=f"full width: {scale:.3g} N")],
                  loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    else:
        ax.text(0.5, 0.5, "no links in this result (version 2): run it again", transform=ax.transAxes, ha="center")
    _frame(ax, sp, end["protocol"])
    return save_figure(fig, path, dpi=130)


def type_groups(legend: dict) -> dict[str, list[int]]:
    """Link-type rows of each family shown apart: mortar, aggregate, interface."""
    out: dict[str, list[int]] = {k: [] for k in TYPE_GROUPS}
    for row, name in legend.items():
        for group, names in TYPE_GROUPS.items():
            if name in names or (group == "interface" and ("-" in name or name.startswith("interface"))):
                out[group].append(int(row))
                break
    return out


# the families of link types shown apart (results before version 3 named them "rock", "mortar-rock")
TYPE_GROUPS = {"mortar": ("mortar",), "aggregate": ("aggregate", "rock", "between aggregates"),
               "interface": ("interface", "mortar-rock", "interface zone")}


def render(result_dir, out_dir=None, *, movie: bool = False, backend: str = "auto") -> tuple[list[Path], str]:
    """Writes the pictures of ``result_dir``; returns (paths, how the 3-D ones were drawn).
    ``backend``: 'auto' (VTK where it can render, else matplotlib), 'matplotlib', or a VTK window
    class. ``movie``: also the GIF and MP4 of the damage section over the snapshots (refused
    where the run wrote none)."""
    result_dir = Path(result_dir)
    out_dir = Path(out_dir) if out_dir is not None else result_dir
    if movie and not (result_dir / "snapshot.pvd").exists():
        raise ValueError(f"{result_dir} holds no snapshots (snapshot.pvd), so there is no movie to make: run the "
                         "scene with output.snapshot_every > 0.")
    end = load_end_state(result_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [damage_section(end, out_dir / "view_damage.png"), phase_section(end, out_dir / "view_phases.png"),
             stress_section(end, out_dir / "view_stress.png"), force_chain_picture(end, out_dir / "view_force_chains.png")]
    from importlib.util import find_spec
    why = "VTK cannot render on this host (no display, no EGL or OSMesa library)"
    if backend == "auto" and find_spec("pyvista") is None:
        backend, why = None, "pyvista is not installed (python3 -m pip install \"dem-warp[view]\")"
    elif backend == "auto":
        backend = vtk_backend()
    if backend is None or backend == "matplotlib":
        how = "matplotlib (asked for)" if backend == "matplotlib" else f"matplotlib: {why}"
        paths += _cracks_matplotlib(end, out_dir)
    else:
        if backend:
            os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = backend
        paths += _cracks_pyvista(end, out_dir)
        how = f"pyvista (VTK {backend or 'default window'}) for the 3-D crack pictures, matplotlib for the sections"
    if movie:
        paths += damage_movie(result_dir, out_dir, end)
        if not can_write_mp4():
            how += "; the movie as a GIF only (the MP4 needs imageio and its ffmpeg: python3 -m pip install " \
                   "\"dem-warp[view]\")"
    return paths, how


# 3-D crack pictures -------------------------------------------------------------------------------
def _crack_groups(end: dict) -> list[tuple[str, np.ndarray]]:
    """(family, selection of the cracks) of each link family the specimen has."""
    cr = end["cracks"]
    out = []
    for group, rows in type_groups(end["legend"]).items():
        if rows:
            out.append((group, np.isin(cr["link_type"], rows) if len(cr["step"]) else np.zeros(0, bool)))
    return out


def _mode_counts(cr: dict, sel=None) -> str:
    mode = cr["mode"] if sel is None else cr["mode"][sel]
    return ", ".join(f"{int(np.sum(mode == k)):,} {v}" for k, v in MODE_NAMES.items())


def _plotter(title: str, size=(1000, 800), shape=(1, 1)):
    import pyvista as pv
    p = pv.Plotter(off_screen=True, window_size=size, shape=shape)
    p.set_background("white")
    p.add_text(title, font_size=9, color="black", position="upper_edge")
    return p


def _outline(sp):
    import pyvista as pv
    x, r = sp["center"], sp["radius"]
    return pv.Box(bounds=np.ravel(np.column_stack([(x - r[:, None]).min(0), (x + r[:, None]).max(0)])))


def _add_cracks(p, grid, legend: bool):
    from matplotlib.colors import ListedColormap
    cmap = ListedColormap([MODE_COLORS[0], MODE_COLORS[1]])
    p.add_mesh(grid, scalars="mode", cmap=cmap, clim=(-0.5, 1.5), n_colors=2, annotations=MODE_NAMES,
               show_scalar_bar=legend, scalar_bar_args={"title": "mode", "color": "black", "n_labels": 0,
                                                        "vertical": True, "position_x": 0.86, "position_y": 0.3})


def _cracks_pyvista(end: dict, out_dir: Path) -> list[Path]:
    from dem_warp.output.cracks import disc_grid
    sp, cr, title = end["spheres"], end["cracks"], end["title"]
    paths = []
    p = _plotter(f"{title}, {strain_text(end['protocol'], end['strain'])}\n{len(cr['step']):,} broken links as "
                 f"discs normal to them ({_mode_counts(cr)}); load along z")
    p.add_mesh(_outline(sp), style="wireframe", color="grey")
    if len(cr["step"]):
        _add_cracks(p, disc_grid(cr), True)
    p.show_axes()
    p.view_isometric()
    paths.append(_save(p, out_dir / "view_cracks.png"))
    groups = _crack_groups(end)
    p = _plotter("", size=(520 * max(len(groups), 1), 560), shape=(1, max(len(groups), 1)))
    for k, (group, sel) in enumerate(groups):
        p.subplot(0, k)
        p.set_background("white")
        p.add_text(f"{group} links: {int(sel.sum()):,} broken ({_mode_counts(cr, sel)})", font_size=9,
                   color="black", position="upper_edge")
        p.add_mesh(_outline(sp), style="wireframe", color="grey")
        if sel.any():
            _add_cracks(p, disc_grid({key: v[sel] for key, v in cr.items()}), False)
        p.view_isometric()
    paths.append(_save(p, out_dir / "view_cracks_by_type.png"))
    return paths


def _save(p, path: Path) -> Path:
    with atomic_file(path, ".png") as tmp:
        p.screenshot(str(tmp))
    p.close()
    return path


def _cracks_matplotlib(end: dict, out_dir: Path) -> list[Path]:
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from dem_warp.output.cracks import disc_polygons
    sp, cr = end["spheres"], end["cracks"]
    x, r = sp["center"], sp["radius"]
    lo, hi = (x - r[:, None]).min(0) * 1e3, (x + r[:, None]).max(0) * 1e3
    groups = _crack_groups(end)
    paths = []
    for name, shown in (("view_cracks.png", [("all", np.ones(len(cr["step"]), bool))]), ("view_cracks_by_type.png",
                                                                                         groups)):
        fig = Figure(figsize=(5.2 * max(len(shown), 1), 5.4), layout="constrained")
        for k, (group, sel) in enumerate(shown):
            ax = fig.add_subplot(1, len(shown), k + 1, projection="3d")
            if sel.any():
                pts, cells, data = disc_polygons({key: v[sel] for key, v in cr.items()})
                ax.add_collection3d(Poly3DCollection(pts[cells] * 1e3, facecolors=[MODE_COLORS[int(m)]
                                                                                   for m in data["mode"]],
                                                     linewidths=0.0, alpha=0.9))
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_zlim(lo[2], hi[2])
            ax.set_box_aspect(hi - lo)
            ax.set_title(f"{group} links: {int(sel.sum()):,} broken", fontsize=9)
            ax.set_xlabel("x (mm)")
            ax.set_ylabel("y (mm)")
            ax.set_zlabel("z (mm), load")
        fig.legend(handles=[Patch(color=MODE_COLORS[k], label=f"{v} rupture") for k, v in MODE_NAMES.items()],
                   loc="outside lower center", ncols=2, fontsize=8, frameon=False)
        fig.suptitle(f"{end['title']}, {strain_text(end['protocol'], end['strain'])}: broken links as discs normal "
                     f"to them ({_mode_counts(cr)})", fontsize=9, wrap=True)
        paths.append(save_figure(fig, out_dir / name, dpi=110))
    return paths


# movies -----------------------------------------------------------------------------------------
def can_write_mp4() -> bool:
    """imageio and its ffmpeg are installed (the [view] extra)."""
    from importlib.util import find_spec
    return find_spec("imageio") is not None and find_spec("imageio_ffmpeg") is not None


def snapshot_entries(result_dir: Path) -> list[tuple[float, str]]:
    """(time, file) of each snapshot of a run folder, in order (snapshot.pvd)."""
    pvd = Path(result_dir) / "snapshot.pvd"
    return [(float(d.get("timestep")), d.get("file")) for d in ET.parse(pvd).getroot().iter("DataSet")]


def damage_movie(result_dir: Path, out_dir: Path, end: dict) -> list[Path]:
    """The damage section over the snapshots, as a GIF (Pillow) and an MP4 (imageio with its
    ffmpeg): each frame with its own strain, one colour range over the whole movie."""
    import meshio
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image
    c = end["result"]["curve"]
    frames, data = [], []
    for t, name in snapshot_entries(result_dir):
        mesh = meshio.read(Path(result_dir) / name)
        step = int(name.rsplit("_", 1)[-1].split(".")[0])
        data.append((t, step, {"center": np.asarray(mesh.points, dtype=np.float64),
                               "radius": np.asarray(mesh.point_data["radius"]),
                               "damage": np.asarray(mesh.point_data["damage"])}))
    top = max(max((float(d["damage"].max()) for *_, d in data), default=0.0), 1e-3)
    for t, step, sp in data:
        strain = float(np.interp(step, c["step"], c["axial_strain"]))
        fig = damage_figure(end, spheres=sp, vmax=top,
                            title=f"{end['title']}\nt = {1e3 * t:.4g} ms, {strain_text(end['protocol'], strain)}: "
                            "damage in the section at mid-depth (y)")
        fig.set_dpi(130)
        canvas = FigureCanvasAgg(fig)       # drawn in memory: no frame file in the run folder
        canvas.draw()
        frames.append(Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("RGB"))
    out = []
    gif = out_dir / "view_damage.gif"
    with atomic_file(gif, ".gif") as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=400, loop=0)
    out.append(gif)
    if not can_write_mp4():
        return out
    import imageio.v2 as imageio
    mp4 = out_dir / "view_damage.mp4"
    w, h = frames[0].size
    with atomic_file(mp4, ".mp4") as tmp:
        with imageio.get_writer(tmp, format="FFMPEG", fps=3, codec="libx264", quality=8, macro_block_size=1,
                                output_params=["-pix_fmt", "yuv420p"]) as writer:
            for f in frames:
                writer.append_data(np.asarray(f.resize((w - w % 2, h - h % 2))))
    out.append(mp4)
    return out



def _phase_colormap():
    from matplotlib.colors import ListedColormap
    return ListedColormap([PHASE_COLORS[k] for k in sorted(PHASE_COLORS)])


def specimen_picture(spec, path, *, backend: str = "auto") -> tuple[Path, str]:
    """A 3-D picture of a specimen (dem_warp.specimen.files.Specimen) cut open at its mid-plane (y):
    the spheres behind the cut, coloured by phase (``PHASE_COLORS``). Returns (path, how it was
    drawn)."""
    path = Path(path)
    x, r, phase = np.asarray(spec.center), np.asarray(spec.radius), np.asarray(spec.phase)
    mid = 0.5 * (x[:, 1].min() + x[:, 1].max())
    keep = x[:, 1] >= mid
    title = f"{len(r):,} spheres, cut at the mid-plane (y), by phase"
    if backend == "auto":
        backend = vtk_backend()
    if backend is None or backend == "matplotlib":
        from matplotlib.figure import Figure
        from matplotlib.patches import Patch
        fig = Figure(figsize=(6.5, 6), layout="constrained")
        ax = fig.add_subplot(projection="3d")
        ax.scatter(*(1e3 * x[keep]).T, c=[PHASE_COLORS.get(int(k), "black") for k in phase[keep]],
                   s=2000 * (r[keep] / r.max()) ** 2 * 0.02)
        ax.legend(handles=[Patch(color=PHASE_COLORS[k], label=v) for k, v in PHASE_NAMES.items() if (phase == k).any()],
                  fontsize=8, frameon=False)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_zlabel("z (mm)")
        ax.set_title(title, fontsize=9)
        return save_figure(fig, path, dpi=110), "matplotlib"
    import pyvista as pv
    if backend:
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = backend
    p = _plotter(title)
    cloud = pv.PolyData(x[keep])
    cloud["radius"] = r[keep]
    cloud["phase"] = phase[keep].astype(float)
    glyphs = cloud.glyph(scale="radius", orient=False, factor=1.0,
                         geom=pv.Sphere(radius=1.0, theta_resolution=12, phi_resolution=8))
    names = {float(k): v for k, v in PHASE_NAMES.items() if (phase == k).any()}
    p.add_mesh(glyphs, scalars="phase", cmap=_phase_colormap(), clim=(-0.5, len(PHASE_COLORS) - 0.5),
               n_colors=len(PHASE_COLORS), annotations=names,
               scalar_bar_args={"title": "phase", "color": "black", "n_labels": 0, "vertical": True,
                                "position_x": 0.86, "position_y": 0.3})
    p.show_axes()
    p.view_vector((0.6, -1.0, 0.5))
    return _save(p, path), "pyvista"
