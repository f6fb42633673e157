"""Pictures of a run's end state (``dem-warp view RESULT_DIR``): damage, cracks and phases.

Rendered off-screen with pyvista (VTK). Without a display, VTK draws through EGL or OSMesa
when the host has one of them (Mesa's libEGL, libOSMesa); a probe in a child process finds
which works. Where neither does, the same pictures are drawn with matplotlib instead (flat
circles and 3-D points, not shaded spheres), and the command says so.

Pictures (PNG, in RESULT_DIR or ``--out``):
  view_damage.png          the specimen cut at its mid-plane (y), spheres coloured by damage
  view_phases.png          the same cut coloured by phase (mortar, aggregate, pore)
  view_cracks.png          every broken link as a disc, in 3-D, coloured by the time it broke
  view_cracks_by_type.png  the crack discs of each link type (mortar, aggregate, interface)
  view_damage.gif          (``--movie``) the damage cut over the snapshots
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from dem_warp.fileio import atomic_file, save_figure

PICTURES = ("view_damage.png", "view_phases.png", "view_cracks.png", "view_cracks_by_type.png")
MOVIE = "view_damage.gif"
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
    """The final spheres and cracks of a run folder (result.h5, version 2), with its title."""
    from dem_warp.output.results import describe, read_result
    path = result_dir / "result.h5"
    r = read_result(path)
    for group in ("spheres", "cracks"):
        if group not in r:
            raise ValueError(f"{path} holds no {group} group (the final state of a result file of version 2): run "
                             "it again with this dem-warp to get the pictures.")
    c = r["curve"]
    strain = float(c["axial_strain"][-1])
    return {"spheres": r["spheres"], "cracks": r["cracks"], "legend": r.get("cracks_legend", {}),
            "title": f"{describe(r)}, axial strain {100 * strain:.3f} %", "result": r}


def mid_slab(spheres: dict, axis: int = 1) -> np.ndarray:
    """Spheres the mid-plane normal to ``axis`` cuts (centre within one radius of it)."""
    x = spheres["position"]
    mid = 0.5 * (x[:, axis].min() + x[:, axis].max())
    return np.abs(x[:, axis] - mid) < spheres["radius"]


PHASE_NAMES = {0: "mortar", 1: "aggregate", 2: "pore"}
TYPE_GROUPS = {"mortar": ("mortar",), "aggregate": ("rock", "between aggregates"),
               "interface": ("mortar-rock", "interface", "interface zone")}


def type_groups(legend: dict) -> dict[str, list[int]]:
    """Link-type rows of each family shown apart: mortar, aggregate, interface."""
    out: dict[str, list[int]] = {k: [] for k in TYPE_GROUPS}
    for row, name in legend.items():
        for group, names in TYPE_GROUPS.items():
            if name in names or (group == "interface" and "-" in name):
                out[group].append(int(row))
                break
    return out


def render(result_dir, out_dir=None, *, movie: bool = False, backend: str = "auto") -> tuple[list[Path], str]:
    """Writes the pictures of ``result_dir``; returns (paths, how they were drawn). ``backend``:
    'auto' (VTK where it can render, else matplotlib), 'matplotlib', or a VTK window class."""
    result_dir = Path(result_dir)
    out_dir = Path(out_dir) if out_dir is not None else result_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    end = load_end_state(result_dir)
    if backend == "matplotlib":
        return _render_matplotlib(end, out_dir), "matplotlib (asked for)"
    if backend == "auto":
        backend = vtk_backend()
    if backend is None:
        return _render_matplotlib(end, out_dir), ("matplotlib: VTK cannot render on this host (no display, "
                                                  "no EGL or OSMesa library)")
    if backend:
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = backend
    paths = _render_pyvista(end, out_dir)
    if movie:
        paths += _movie(result_dir, out_dir, end["title"])
    return paths, f"pyvista (VTK {backend or 'default window'})"


# pyvista ------------------------------------------------------------------------------------------
def _sphere_glyphs(pos, radius, values, name):
    import pyvista as pv
    cloud = pv.PolyData(pos)
    cloud["radius"] = radius
    cloud[name] = values
    return cloud.glyph(scale="radius", orient=False, factor=1.0,
                       geom=pv.Sphere(radius=1.0, theta_resolution=12, phi_resolution=8))


def _plotter(title: str, size=(1000, 800), shape=(1, 1)):
    import pyvista as pv
    p = pv.Plotter(off_screen=True, window_size=size, shape=shape)
    p.set_background("white")
    p.add_text(title, font_size=9, color="black", position="upper_edge")
    return p


def _bar(title: str, fmt: str = "%.2f") -> dict:
    return {"title": title, "color": "black", "vertical": True, "position_x": 0.86, "position_y": 0.12,
            "width": 0.06, "height": 0.7, "fmt": fmt, "title_font_size": 16, "label_font_size": 14}


def _cut_view(p, spheres, values, name, bar: str, categories=None, clim=None):
    keep = mid_slab(spheres)
    glyphs = _sphere_glyphs(spheres["position"][keep], spheres["radius"][keep], values[keep], name)
    args = dict(scalar_bar_args=_bar(bar))
    if categories is not None:
        args["annotations"] = categories
        args["n_colors"] = len(categories)
        args["scalar_bar_args"]["n_labels"] = 0
    p.add_mesh(glyphs, scalars=name, cmap="viridis" if categories is None else "Set2", clim=clim, **args)
    p.view_xz()
    p.camera.zoom(0.9)


def _render_pyvista(end: dict, out_dir: Path) -> list[Path]:
    import pyvista as pv
    from dem_warp.output.cracks import disc_grid
    sp, cr, title = end["spheres"], end["cracks"], end["title"]
    paths = []
    p = _plotter(f"{title}\nmid-plane cut (y); damage = broken / initial links of each sphere")
    _cut_view(p, sp, sp["damage"], "damage", "damage", clim=(0.0, max(float(sp["damage"].max()), 1e-3)))
    paths.append(_save(p, out_dir / "view_damage.png"))
    p = _plotter(f"{title}\nmid-plane cut (y), phases")
    phase = sp["phase"].astype(float)
    _cut_view(p, sp, phase, "phase", "phase", categories={float(k): v for k, v in PHASE_NAMES.items()
                                                           if (sp["phase"] == k).any()},
              clim=(phase.min() - 0.5, phase.max() + 0.5))
    paths.append(_save(p, out_dir / "view_phases.png"))
    outline = pv.Box(bounds=np.ravel(np.column_stack([sp["position"].min(0), sp["position"].max(0)])))
    p = _plotter(f"{title}\n{len(cr['step']):,} broken links (discs), coloured by the time they broke")
    p.add_mesh(outline, style="wireframe", color="grey")
    if len(cr["step"]):
        p.add_mesh(disc_grid(cr), scalars="time", cmap="plasma",
                   scalar_bar_args=_bar("break time (s)", "%.2e"))
    p.view_isometric()
    paths.append(_save(p, out_dir / "view_cracks.png"))
    groups = type_groups(end["legend"])
    p = _plotter("", size=(1500, 560), shape=(1, 3))
    for k, (group, rows) in enumerate(groups.items()):
        p.subplot(0, k)
        p.set_background("white")
        sel = np.isin(cr["link_type"], rows) if len(cr["step"]) else np.zeros(0, bool)
        p.add_text(f"{group} links: {int(sel.sum()):,} broken", font_size=9, color="black", position="upper_edge")
        p.add_mesh(outline, style="wireframe", color="grey")
        if sel.any():
            p.add_mesh(disc_grid({key: v[sel] for key, v in cr.items()}), scalars="time", cmap="plasma",
                       show_scalar_bar=False)
        p.view_isometric()
    paths.append(_save(p, out_dir / "view_cracks_by_type.png"))
    return paths


def _save(p, path: Path) -> Path:
    with atomic_file(path, ".png") as tmp:
        p.screenshot(str(tmp))
    p.close()
    return path


def _movie(result_dir: Path, out_dir: Path, title: str) -> list[Path]:
    """A GIF of the damage cut over the snapshot series (Pillow writes it)."""
    import pyvista as pv
    from PIL import Image
    pvd = result_dir / "snapshot.pvd"
    if not pvd.exists():
        return []
    import xml.etree.ElementTree as ET
    entries = [(float(d.get("timestep")), d.get("file")) for d in ET.parse(pvd).getroot().iter("DataSet")]
    frames = []
    for t, name in entries:
        g = pv.read(result_dir / name)
        sp = {"position": np.asarray(g.points, dtype=np.float64), "radius": np.asarray(g["radius"]),
              "damage": np.asarray(g["damage"])}
        p = _plotter(f"{title}\nt = {t:.3e} s", size=(640, 520))
        _cut_view(p, sp, sp["damage"], "damage", "damage", clim=(0.0, 1.0))
        frames.append(Image.fromarray(p.screenshot(return_img=True)))
        p.close()
    if not frames:
        return []
    path = out_dir / "view_damage.gif"
    with atomic_file(path, ".gif") as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=300, loop=0)
    return [path]


# matplotlib (where VTK cannot render) ---------------------------------------------------------------
def _render_matplotlib(end: dict, out_dir: Path) -> list[Path]:
    from matplotlib.collections import PatchCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle
    sp, cr, title = end["spheres"], end["cracks"], end["title"]
    keep = mid_slab(sp)
    x = sp["position"][keep]
    mid = 0.5 * (sp["position"][:, 1].min() + sp["position"][:, 1].max())
    r = np.sqrt(np.maximum(sp["radius"][keep] ** 2 - (x[:, 1] - mid) ** 2, 0.0))     # the cut's circles
    paths = []
    for name, values, label, cmap in (("view_damage.png", sp["damage"][keep], "damage (broken / initial links)",
                                       "viridis"),
                                      ("view_phases.png", sp["phase"][keep].astype(float), "phase (0 mortar, "
                                       "1 aggregate, 2 pore)", "Set2")):
        fig = Figure(figsize=(6.5, 6))
        ax = fig.subplots()
        col = PatchCollection([Circle((a, b), c) for a, b, c in zip(x[:, 0], x[:, 2], r)], cmap=cmap)
        col.set_array(values)
        ax.add_collection(col)
        ax.set_xlim(x[:, 0].min() - r.max(), x[:, 0].max() + r.max())
        ax.set_ylim(x[:, 2].min() - r.max(), x[:, 2].max() + r.max())
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
        fig.colorbar(col, ax=ax, label=label)
        ax.set_title(f"{title}\nmid-plane cut (y)", fontsize=9)
        paths.append(save_figure(fig, out_dir / name, dpi=120))
    groups = {"all": None, **type_groups(end["legend"])}
    for name, shown in (("view_cracks.png", ["all"]), ("view_cracks_by_type.png", list(groups)[1:])):
        fig = Figure(figsize=(5.5 * len(shown), 5))
        for k, group in enumerate(shown):
            ax = fig.add_subplot(1, len(shown), k + 1, projection="3d")
            sel = np.ones(len(cr["step"]), bool) if groups[group] is None else np.isin(cr["link_type"], groups[group])
            pts = ax.scatter(*cr["position"][sel].T, c=cr["time"][sel], cmap="plasma", s=6)
            ax.set_title(f"{group} links: {int(sel.sum()):,} broken", fontsize=9)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_zlabel("z (m)")
            if sel.any():
                fig.colorbar(pts, ax=ax, label="break time (s)", shrink=0.6)
        fig.suptitle(title, fontsize=9)
        paths.append(save_figure(fig, out_dir / name, dpi=110))
    return paths



def specimen_picture(spec, path, *, backend: str = "auto") -> tuple[Path, str]:
    """A 3-D picture of a specimen (dem_warp.specimen.files.Specimen) cut open at its mid-plane (y):
    the spheres behind the cut, coloured by phase. Returns (path, how it was drawn)."""
    path = Path(path)
    x, r, phase = np.asarray(spec.center), np.asarray(spec.radius), np.asarray(spec.phase)
    mid = 0.5 * (x[:, 1].min() + x[:, 1].max())
    keep = x[:, 1] >= mid
    names = {float(k): v for k, v in PHASE_NAMES.items() if (phase == k).any()}
    title = f"{len(r):,} spheres, cut at the mid-plane (y), by phase"
    if backend == "auto":
        backend = vtk_backend()
    if backend is None or backend == "matplotlib":
        from matplotlib.figure import Figure
        fig = Figure(figsize=(6.5, 6))
        ax = fig.add_subplot(projection="3d")
        pts = ax.scatter(*x[keep].T, c=phase[keep], s=2000 * (r[keep] / r.max()) ** 2 * 0.02, cmap="Set2")
        fig.colorbar(pts, ax=ax, label=", ".join(f"{int(k)} {v}" for k, v in names.items()), shrink=0.6)
        ax.set_title(title, fontsize=9)
        return save_figure(fig, path, dpi=110), "matplotlib"
    if backend:
        os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = backend
    p = _plotter(title)
    glyphs = _sphere_glyphs(x[keep], r[keep], phase[keep].astype(float), "phase")
    p.add_mesh(glyphs, scalars="phase", cmap="Set2", annotations=names, n_colors=max(len(names), 1),
               clim=(min(names) - 0.5, max(names) + 0.5), scalar_bar_args={**_bar("phase"), "n_labels": 0})
    p.view_vector((0.6, -1.0, 0.5))
    return _save(p, path), "pyvista"
