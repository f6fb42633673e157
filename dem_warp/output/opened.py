"""A run's results as one object: ``dw.open_result(folder)`` (docs/REFERENCE.md, "Result file").

The curve, the cracks, the spheres and the links of result.h5 as pandas DataFrames (SI units,
compression positive; each frame's ``attrs["units"]`` names the unit of every column), the
summary and the scene that ran, the derived moduli, pyvista meshes for a look in 3-D, and the
plots and pictures the command line draws.
"""
from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from dem_warp.output.results import (CURVE_REQUIRED, FIELD_COLUMNS, SPHERE_COLUMNS, derived_quantities, describe,
                                     peak_text, plot_result, read_result, scene_that_ran, unit_of)


def _frame(table: dict, units: dict[str, str], legends: dict | None = None):
    """A DataFrame of a result group: vectors split into ``_x``, ``_y``, ``_z`` and 3 x 3
    tensors into ``_xx`` .. ``_zz`` columns."""
    import pandas as pd
    columns, unit = {}, {}
    for k, v in table.items():
        v = np.asarray(v)
        if v.ndim == 2:
            for i, axis in enumerate("xyz"):
                columns[f"{k}_{axis}"], unit[f"{k}_{axis}"] = v[:, i], units.get(k, "1")
        elif v.ndim == 3:
            for i, a in enumerate("xyz"):
                for j, b in enumerate("xyz"):
                    columns[f"{k}_{a}{b}"], unit[f"{k}_{a}{b}"] = v[:, i, j], units.get(k, "1")
        else:
            columns[k], unit[k] = v, units.get(k, "1")
    frame = pd.DataFrame(columns)
    frame.attrs["units"] = unit
    if legends:
        frame.attrs["legends"] = legends
    return frame


class Result:
    """The result of one run: a run folder (or its result.h5) opened. See :func:`open_result`."""

    def __init__(self, where):
        where = Path(where)
        self.path = where if where.suffix == ".h5" else where / "result.h5"
        self.folder = self.path.parent
        self.data = read_result(self.path)
        self.attrs, self.summary = self.data["attrs"], self.data["summary"]

    def __repr__(self) -> str:
        peak = self.summary.get("peak_axial_stress")
        shown = f", peak {peak_text(peak)}" if isinstance(peak, float) and peak == peak else ""
        return f"<dem-warp result {self.folder}: {self.title}{shown}>"

    @property
    def title(self) -> str:
        """The test, its confinement or pressure, the material and the specimen."""
        return describe(self.data)

    @property
    def scene(self) -> dict:
        """The scene as it ran (every key, ``--set`` values included)."""
        return scene_that_ran(self.data)

    @cached_property
    def curve(self):
        """The curve (pandas DataFrame, one row per curve point), SI units, compression positive."""
        c = self.data["curve"]
        c = {k: c[k] for k in [*CURVE_REQUIRED, *sorted(set(c) - set(CURVE_REQUIRED))]}
        return _frame(c, {k: unit_of(k) for k in c})

    @cached_property
    def cracks(self):
        """Every broken link, in the order they broke (empty before version 2)."""
        from dem_warp.output.cracks import COLUMNS, MODES
        table = self.data.get("cracks", {k: np.zeros(0) for k in COLUMNS})
        return _frame(table, {k: u for k, (u, _) in COLUMNS.items()},
                      {"link_type": self.data.get("cracks_legend", {}), "mode": dict(enumerate(MODES))})

    @cached_property
    def spheres(self):
        """The final state of every sphere, by specimen row: centre, displacement, velocity, radius,
        phase, damage and (version 3) the Love-Weber stress, its invariants and the coordination."""
        if "spheres" not in self.data:
            raise ValueError(f"{self.path} holds no spheres group (a result file of version 1).")
        return _frame(self.data["spheres"], {k: u for k, (u, _) in {**SPHERE_COLUMNS, **FIELD_COLUMNS}.items()},
                      {"phase": self.data.get("spheres_legend", {})})

    @cached_property
    def links(self):
        """The intact links and touching contacts at the end (version 3)."""
        from dem_warp.output.fields import LINE_STATES, LINK_COLUMNS
        if "links" not in self.data:
            raise ValueError(f"{self.path} holds no links group (a result file before version 3).")
        return _frame(self.data["links"], {k: u for k, (u, _) in LINK_COLUMNS.items()},
                      {"link_type": self.data.get("links_legend", {}), "state": LINE_STATES})

    def crack_alignment(self, axis: int = 2) -> float:
        """Mean |n_axis| of the crack normals: 1 when every crack is normal to the axis (one
        crack across a tension), 0.5 for random directions, small for splitting along it."""
        from dem_warp.output.cracks import mean_abs_component
        return mean_abs_component(self.data.get("cracks", {"normal": np.zeros((0, 3))}), axis)

    @cached_property
    def derived(self) -> dict:
        """Peak, strain at peak, the secant moduli (E and nu, or K for a hydrostatic test)."""
        return derived_quantities(self.data)

    def to_pyvista(self, what: str = "spheres"):
        """A pyvista mesh of the final state: 'spheres' (points with every sphere column as
        point data; glyph them by ``radius``), 'links' (lines with the link columns) or 'cracks'
        (the crack discs)."""
        import pyvista as pv
        if what == "cracks":
            from dem_warp.output.cracks import disc_grid
            return disc_grid(self.data["cracks"])
        sp = self.data["spheres"]
        if what == "spheres":
            cloud = pv.PolyData(np.asarray(sp["center"], dtype=np.float64))
            for k, v in sp.items():
                if k != "center":
                    v = np.asarray(v)
                    cloud.point_data[k] = v.reshape(len(v), -1) if v.ndim == 3 else v
            return cloud
        if what == "links":
            L = self.data["links"]
            row = np.searchsorted(sp["sphere_id"], L["sphere_a"]), np.searchsorted(sp["sphere_id"], L["sphere_b"])
            lines = np.column_stack([np.full(len(row[0]), 2), row[0], row[1]]).ravel()
            mesh = pv.PolyData(np.asarray(sp["center"], dtype=np.float64), lines=lines)
            for k, v in L.items():
                if k not in ("sphere_a", "sphere_b"):
                    mesh.cell_data[k] = np.asarray(v)
            return mesh
        raise ValueError(f"what = {what!r}: 'spheres', 'links' or 'cracks'.")

    def plot(self, out_dir=None, formats: tuple = ("png",), tension_positive: bool = True) -> list[Path]:
        """The plots of the command line's ``plot`` (stress-strain, volumetric, damage), in
        ``out_dir`` (default the run folder)."""
        return plot_result(self.data, out_dir or self.folder, formats, tension_positive)

    def render(self, out_dir=None, *, movie: bool = False, backend: str = "auto") -> list[Path]:
        """The pictures of the command line's ``view`` (sections, force chains, cracks, movie)."""
        from dem_warp.output.pictures import render
        return render(self.folder, out_dir, movie=movie, backend=backend)[0]


def open_result(where) -> Result:
    """The result of a run: ``where`` is its folder (``dem-warp run --out``) or its result.h5."""
    return Result(where)
