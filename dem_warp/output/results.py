"""Result files: the HDF5 curve file, its CSV twin, PNG plots and VTK snapshot series.

Schema (docs/REFERENCE.md, "Result file"): group ``curve`` of equal-length datasets (SI,
compression positive), the run's attributes at the root, ``summary`` attributes, the scene
text, and (version 2) the broken links in ``cracks`` and the final per-sphere state in
``spheres``. Version 1 files still read (without those two groups).
Files are written to a temporary name and renamed, so a crash never leaves a half file.
"""
from __future__ import annotations

import csv
import json
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np

from dem_warp.fileio import atomic_file, atomic_h5, reading, save_figure

FORMAT = "dem-warp-result"
PLOTS = ("stress_strain", "volumetric", "damage")        # the plots of a result, each in its formats
VERSION = 3
READS = (1, 2, 3)
CURVE_REQUIRED = ("step", "time", "axial_strain", "axial_stress", "lateral_strain", "lateral_stress",
                  "volumetric_strain", "broken_link_fraction")
ATTRS_REQUIRED = ("protocol", "n_spheres", "n_links", "links_per_sphere", "dt", "device", "precision", "wall_time_s")


def unit_of(column: str) -> str:
    """SI unit of a curve column ('1' where dimensionless): stresses Pa, energies J, time s."""
    if column == "time":
        return "s"
    if "stress" in column:
        return "Pa"
    if column.startswith("energy_"):
        return "J"
    return "1"


def csv_header(column: str) -> str:
    """The CSV name of a column: its unit after an underscore where it has one (``axial_stress_Pa``,
    ``time_s``); dimensionless columns keep their name. pandas and spreadsheets read it as is."""
    unit = unit_of(column)
    return column if unit == "1" else f"{column}_{unit}"


def write_result(path, curve: dict, attrs: dict, summary: dict | None = None, scene_text: str = "",
                 phase_names: list[str] | None = None, cracks: dict | None = None,
                 link_types: list[str] | None = None, spheres: dict | None = None,
                 spheres_legend: dict | None = None, links: dict | None = None) -> None:
    """``phase_names``: the protocol's phases, the legend of ``curve/phase``; ``cracks``: the
    broken links (dem_warp.output.cracks.crack_table) with ``link_types`` their legend; ``spheres``:
    the final per-sphere state (``SPHERE_COLUMNS``) with ``spheres_legend`` the names of its
    phases; ``links``: the final intact links and touching contacts (dem_warp.output.fields.link_group)."""
    path = Path(path)
    missing = [k for k in CURVE_REQUIRED if k not in curve]
    if missing:
        raise ValueError(f"the curve lacks {missing}.")
    lengths = {len(v) for v in curve.values()}
    if len(lengths) != 1:
        raise ValueError("every curve column must have the same length.")
    missing = [k for k in ATTRS_REQUIRED if k not in attrs]
    if missing:
        raise ValueError(f"result attributes lack {missing}.")
    with atomic_h5(path) as f:
        f.attrs["format"] = FORMAT
        f.attrs["version"] = VERSION
        for k, v in attrs.items():
            f.attrs[k] = v
        g = f.create_group("curve")
        for k, v in curve.items():
            d = g.create_dataset(k, data=np.asarray(v))
            d.attrs["units"] = unit_of(k)
        if phase_names and "phase" in g:
            g["phase"].attrs["legend"] = json.dumps(dict(enumerate(phase_names)))
        s = f.create_group("summary")
        for k, v in (summary or {}).items():
            s.attrs[k] = json.dumps(v) if isinstance(v, (list, dict)) else v
        f.create_dataset("scene", data=scene_text)
        if cracks is not None:
            from dem_warp.output.cracks import COLUMNS, MODES
            g = write_table(f, "cracks", COLUMNS, cracks)
            g.attrs["legend"] = json.dumps(dict(enumerate(link_types or [])))
            g.attrs["modes"] = json.dumps(dict(enumerate(MODES)))
        if spheres is not None:
            columns = {**SPHERE_COLUMNS, **{k: v for k, v in FIELD_COLUMNS.items() if k in spheres}}
            g = write_table(f, "spheres", columns, spheres)
            g.attrs["legend"] = json.dumps(spheres_legend or {0: "mortar", 1: "aggregate"})
        if links is not None:
            from dem_warp.output.fields import LINE_STATES, LINK_COLUMNS
            g = write_table(f, "links", LINK_COLUMNS, links)
            g.attrs["legend"] = json.dumps({**dict(enumerate(link_types or [])), -1: "contact"})
            g.attrs["states"] = json.dumps(LINE_STATES)


def write_table(f, name: str, columns: dict, table: dict):
    """A group of equal-length datasets, one per column of ``columns`` (name -> (unit, meaning)),
    each with its ``units`` attribute."""
    g = f.create_group(name)
    for k, (unit, _) in columns.items():
        g.create_dataset(k, data=np.asarray(table[k])).attrs["units"] = unit
    return g


# the final per-sphere state in result.h5 (group ``spheres``), in the order of the specimen's rows
SPHERE_COLUMNS = {
    "sphere_id": ("1", "row of the specimen file"),
    "center": ("m", "centre at the end of the run (specimen frame; the specimen file's spheres/center at the start)"),
    "displacement": ("m", "from the reference position"),
    "velocity": ("m/s", ""),
    "radius": ("m", ""),
    "phase": ("1", "phase index (attribute legend: 0 mortar, 1 aggregate)"),
    "damage": ("1", "broken links over initial links of the sphere"),
}
# the Love-Weber fields (dem_warp.output.fields), in files of version 3
FIELD_COLUMNS = {
    "stress": ("Pa", "Love-Weber stress tensor (3 x 3), compression positive"),
    "mean_stress": ("Pa", "trace / 3, compression positive"),
    "von_mises": ("Pa", "sqrt(3/2 s:s)"),
    "coordination": ("1", "intact links and touching contacts"),
}
VECTOR_COLUMNS = ("center", "displacement", "velocity")


def sphere_table(model, state, damage: np.ndarray, fields=None) -> dict[str, np.ndarray]:
    """The per-sphere state (``SPHERE_COLUMNS``, and ``FIELD_COLUMNS`` given the fields), sorted
    by specimen row."""
    rows = np.asarray(getattr(model, "specimen_rows", model.order), dtype=np.int64)
    order = np.argsort(rows, kind="stable")
    u = state.u.numpy().astype(np.float64)
    cols = {"sphere_id": rows, "center": model.centers + u, "displacement": u,
            "velocity": state.v.numpy().astype(np.float64), "radius": model.radii,
            "phase": model.phase_host.astype(np.int32), "damage": np.asarray(damage, dtype=np.float64)}
    if fields is not None:
        per = fields.per_sphere()
        cols.update({k: per[k] for k in FIELD_COLUMNS})
    return {k: v[order] for k, v in cols.items()}


def read_result(path) -> dict:
    """{'attrs', 'curve', 'summary', 'scene'} (and, version 2, 'cracks', 'spheres'); refuses files
    of another format or version, and a result that lacks what every reader of it uses
    (:func:`check_result`), naming the missing dataset."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"result file {path} does not exist.")
    with reading(path, "result"), h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is not a dem-warp result (format = {f.attrs.get('format')!r}).")
        if int(f.attrs.get("version", -1)) not in READS:
            raise ValueError(f"{path} has result version {f.attrs.get('version')}; this dem-warp reads "
                             f"versions {', '.join(map(str, READS))}.")
        if "curve" not in f or "summary" not in f:
            raise ValueError(f"{path} lacks its {'curve' if 'curve' not in f else 'summary'} group: the file is "
                             "damaged or not a dem-warp result.")
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
        curve = {k: f["curve"][k][()] for k in f["curve"]}
        summary = {}
        for k, v in f["summary"].attrs.items():
            v = v.item() if hasattr(v, "item") else v
            if isinstance(v, str) and v[:1] in "[{":
                v = json.loads(v)
            summary[k] = v
        scene = f["scene"][()].decode() if "scene" in f else ""
        out = {"attrs": attrs, "curve": curve, "summary": summary, "scene": scene}
        for group in ("cracks", "spheres", "links"):      # version 2 (links: 3)
            if group in f:
                out[group] = {k: f[group][k][()] for k in f[group]}
                if "legend" in f[group].attrs:
                    out[f"{group}_legend"] = {int(k): v for k, v in json.loads(f[group].attrs["legend"]).items()}
        if "position" in out.get("spheres", {}):     # version 2's name of the centre
            out["spheres"]["center"] = out["spheres"].pop("position")
    check_result(out, path)
    return out


def check_result(result: dict, path) -> None:
    """What every reader of a result uses is there and is numbers of the right shape: the curve's
    required columns (1-D, one length, at least one point), the attributes, and, where the groups
    are (version 2), the spheres' and the cracks' columns."""
    curve, attrs = result["curve"], result["attrs"]
    missing = [f"curve/{k}" for k in CURVE_REQUIRED if k not in curve] + \
        [f"attribute {k}" for k in ATTRS_REQUIRED if k not in attrs]
    if missing:
        raise ValueError(f"{path} lacks {', '.join(missing)}: the file is damaged or of another program.")
    lengths = set()
    for k, v in curve.items():
        v = np.asarray(v)
        if v.ndim != 1 or not np.issubdtype(v.dtype, np.number):
            raise ValueError(f"{path}: curve/{k} is {v.dtype} of shape {v.shape}, not a column of numbers.")
        lengths.add(len(v))
    if len(lengths) != 1 or 0 in lengths:
        raise ValueError(f"{path}: the curve's columns have {sorted(lengths)} points (one length, at least one "
                         "point expected).")
    for key in ("n_spheres", "n_links", "steps"):
        if key in attrs and not isinstance(attrs[key], (int, np.integer)):
            raise ValueError(f"{path}: attribute {key} = {attrs[key]!r} is not an integer.")
    from dem_warp.output.cracks import COLUMNS
    for group, columns, vectors in (("spheres", SPHERE_COLUMNS, VECTOR_COLUMNS),
                                    ("cracks", COLUMNS, ("position", "normal"))):
        table = result.get(group)
        if table is None:
            continue
        lacking = [f"{group}/{k}" for k in columns if k not in table]
        if lacking:
            raise ValueError(f"{path} lacks {', '.join(lacking)}: the file is damaged or of another program.")
        n = {len(np.asarray(table[k])) for k in columns}
        if len(n) != 1:
            raise ValueError(f"{path}: the columns of {group} have {sorted(n)} rows (one count expected).")
        for k in columns:
            v = np.asarray(table[k])
            want = 2 if k in vectors else 1
            if v.ndim != want or (want == 2 and v.shape[1] != 3) or not np.issubdtype(v.dtype, np.number):
                raise ValueError(f"{path}: {group}/{k} is {v.dtype} of shape {v.shape}; "
                                 f"{'(N, 3) numbers' if want == 2 else 'a column of numbers'} expected.")


def write_csv(path, curve: dict) -> None:
    path = Path(path)
    keys = list(curve)
    with atomic_file(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([csv_header(k) for k in keys])
        w.writerows(zip(*(curve[k] for k in keys)))


def derived_quantities(result: dict) -> dict:
    """Peak, strain at peak, and the secant moduli between 10 % and 40 % of the peak of the
    loading: E and nu from the deviator (axial tests), K = p / eps_v (hydrostatic; E and nu
    are then NaN)."""
    c, s, a = result["curve"], result["summary"], result["attrs"]
    out = {k: s.get(k, np.nan) for k in ("peak_axial_stress", "peak_axial_strain", "peak_deviator")}
    phase = np.asarray(c["phase"])
    load = phase == phase.max()
    hydro = a.get("protocol") == "hydrostatic"
    sa, sl = np.asarray(c["axial_stress"])[load], np.asarray(c["lateral_stress"])[load]
    q = (sa + 2 * sl) / 3 if hydro else np.abs(sa - sl)
    ea = np.asarray(c["volumetric_strain"] if hydro else c["axial_strain"])[load]
    el = np.asarray(c["lateral_strain"])[load]
    peak_i = int(np.argmax(q)) if len(q) else 0
    window = (q[:peak_i + 1] >= 0.1 * q.max()) & (q[:peak_i + 1] <= 0.4 * q.max()) if len(q) else []
    out["young_modulus"] = out["poisson_ratio"] = out["bulk_modulus"] = np.nan
    if np.count_nonzero(window) >= 2:
        x = ea[:peak_i + 1][window]
        slope = float(abs(np.polyfit(x, q[:peak_i + 1][window], 1)[0]))
        if hydro:
            out["bulk_modulus"] = slope
        else:
            out["young_modulus"] = slope
            out["poisson_ratio"] = float(-np.polyfit(x, el[:peak_i + 1][window], 1)[0])
    out["final_broken_link_fraction"] = float(c["broken_link_fraction"][-1])
    out["steps"] = int(a.get("steps", -1))
    out["wall_time_s"] = float(a["wall_time_s"])
    return out


def peak_text(peak: float, deviator: float | None = None) -> str:
    """A peak axial stress (Pa, compression positive) as people read it: its size and its sense,
    and, where a lateral stress makes them differ (a triaxial), q = sigma_1 - sigma_3 apart."""
    text = f"{abs(peak) / 1e6:.2f} MPa {'tensile' if peak < 0 else 'compressive'}"
    if deviator is not None and deviator == deviator and abs(abs(peak) - abs(deviator)) > 1e-6 * abs(peak):
        text = f"sigma_1 {text}, q {abs(deviator) / 1e6:.2f} MPa"
    return text


def no_peak_reached(summary: dict) -> bool:
    """The loading phase ended on its strain limit (protocol.Loading's stop), not after a peak."""
    return "strain limit" in (summary.get("stops") or [""])[-1]


def scene_that_ran(result: dict) -> dict:
    """The scene of the run as it ran (attribute ``scene_run``: the validated scene, --set values
    included), or, in files before it, the stored scene text parsed."""
    texts = [(json.loads, result["attrs"].get("scene_run") or "")]
    texts += [(tomllib.loads, result.get("scene") or ""), (json.loads, result.get("scene") or "")]
    for parse, text in texts:
        try:
            scene = parse(text)
        except ValueError:
            continue
        if isinstance(scene, dict) and scene:
            return scene
    return {}


def describe(result: dict) -> str:
    """A title: the test, its confinement or pressure, the material and the specimen."""
    a, c = result["attrs"], result["curve"]
    protocol = str(a.get("protocol", "")).replace("_", " ")
    p = scene_that_ran(result).get("protocol", {})
    extra = ""
    if "confinement" in p and a.get("protocol", "").startswith("triaxial"):
        extra = f" at {float(p['confinement']) / 1e6:g} MPa confinement"
    elif "pressure" in p and a.get("protocol") == "hydrostatic":
        extra = f" to {float(p['pressure']) / 1e6:g} MPa"
    material = "concrete (mortar, aggregates, interfaces)" if any(k in c for k in ("broken_aggregate", "broken_rock")) else "one phase"
    return f"{protocol}{extra}: {material}, {int(a.get('n_spheres', 0)):,} spheres"


def plot_result(result: dict, out_dir, formats: tuple = ("png",), tension_positive: bool = True) -> list[Path]:
    """The plots people expect, like the thesis' figures: stress against axial and lateral strain
    (compression positive, so lateral extension lies on the left, as in figs. 25-35) with the peak
    marked and the secant E and nu in the legend ("no peak reached" where the run stopped on its
    strain limit), volumetric strain, and the broken-link fraction against strain, overall and
    per link type. ``formats``: any of png, svg, pdf. A tension test is drawn tension positive
    (stress and strain in the first quadrant) unless ``tension_positive`` is False."""
    from matplotlib.figure import Figure    # no pyplot: a notebook's own backend stays as it is
    out_dir = Path(out_dir)
    c, summary = result["curve"], result["summary"]
    protocol = result["attrs"].get("protocol", "")
    title = describe(result)
    mpa = 1e-6
    hydro = protocol == "hydrostatic"
    # a tension test reads tension positive (the file and the CSV stay compression positive)
    sign = -1.0 if protocol == "uniaxial_tension" and tension_positive else 1.0
    sense = "tension positive" if sign < 0 else "compression positive"
    stress = (np.asarray(c["axial_stress"]) + 2 * np.asarray(c["lateral_stress"])) / 3 if hydro else \
        np.asarray(c["axial_stress"]) - np.asarray(c["lateral_stress"])
    stress = sign * stress
    label = "mean stress p (MPa)" if hydro else ("tensile stress (MPa)" if sign < 0 else "axial stress (MPa)"
                                                if protocol.startswith("uniaxial")
                                                else "deviatoric stress q = sigma_a - sigma_l (MPa)")
    axial, lateral = sign * np.asarray(c["axial_strain"]), sign * np.asarray(c["lateral_strain"])
    no_peak = no_peak_reached(summary)
    derived = derived_quantities(result) if "phase" in c else {}
    paths = []

    def save(fig, name):
        for fmt in formats:
            paths.append(save_figure(fig, out_dir / f"{name}.{fmt}", dpi=120))

    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.subplots()
    moduli = ""
    if np.isfinite(derived.get("young_modulus", np.nan)):
        moduli = f" (secant E {derived['young_modulus'] / 1e9:.1f} GPa, nu {derived['poisson_ratio']:.3f})"
    elif np.isfinite(derived.get("bulk_modulus", np.nan)):
        moduli = f" (secant bulk modulus K {derived['bulk_modulus'] / 1e9:.1f} GPa, on eps_v)"
    ax.plot(100 * axial, stress * mpa, label="axial strain" + ("" if hydro else moduli))
    ax.plot(100 * lateral, stress * mpa, label="lateral (radial) strain")
    if hydro:
        ax.plot(100 * np.asarray(c["volumetric_strain"]), stress * mpa, label="volumetric strain" + moduli)
    if not hydro and len(stress):
        i = int(np.argmax(stress))
        if no_peak:
            ax.text(0.02, 0.95, "no peak reached (stopped at the strain limit)", transform=ax.transAxes,
                    va="top", fontsize=9, color="tab:red")
        else:
            ax.plot(100 * axial[i], stress[i] * mpa, "k*", ms=10,
                    label=f"peak {stress[i] * mpa:.2f} MPa at {100 * axial[i]:.3g} % axial strain")
    ax.axvline(0.0, color="0.7", lw=0.8)
    ax.set_xlabel(f"strain (%), {sense}")
    ax.set_ylabel(label)
    ax.set_title(title, fontsize=10, wrap=True)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "stress_strain")
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.subplots()
    ax.plot(100 * sign * np.asarray(c["volumetric_strain"]), stress * mpa)
    ax.set_xlabel(f"volumetric strain (%), {'expansion' if sign < 0 else 'compression'} positive")
    ax.set_ylabel(label)
    ax.set_title(f"{title}: volumetric strain", fontsize=10)
    ax.grid(alpha=0.3)
    save(fig, "volumetric")
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.subplots()
    strain = 100 * axial
    ax.plot(strain, 100 * np.asarray(c["broken_link_fraction"]), "k", lw=2, label="all links")
    for key in sorted(k for k in c if k.startswith("broken_") and k != "broken_link_fraction"):
        ax.plot(strain, 100 * np.asarray(c[key]), label=key[len("broken_"):].replace("_", " ") + " links")
    ax.set_xlabel(f"axial strain (%), {sense}")
    ax.set_ylabel("broken links (% of the initial links)")
    ax.set_title(f"{title}: damage", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "damage")
    return paths


def write_vtu(path, mesh, texts: dict[str, str]) -> Path:
    """A meshio mesh as a VTK XML unstructured grid, with a FieldData block holding each entry of
    ``texts`` as a UInt8 array of its UTF-8 text (meshio's writer keeps no field data; meshio's
    reader, pyvista and ParaView read the block: :func:`vtu_texts` decodes it)."""
    import meshio      # numpy only: a run writes its files where VTK is not installed (a GPU host)
    path = Path(path)
    block = "".join(f'<DataArray type="UInt8" Name="{k}" NumberOfTuples="{len(v.encode())}" format="ascii">'
                    f'{" ".join(str(c) for c in v.encode())}</DataArray>\n' for k, v in texts.items())
    with atomic_file(path, ".vtu") as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
        text = Path(tmp).read_text()
        Path(tmp).write_text(text.replace("<UnstructuredGrid>\n", f"<UnstructuredGrid>\n<FieldData>\n{block}"
                                          "</FieldData>\n", 1))
    return path


def vtu_texts(field_data: dict) -> dict[str, str]:
    """The texts of :func:`write_vtu` from a reader's field data (meshio's ``mesh.field_data``,
    pyvista's ``grid.field_data``): ``units`` (JSON: field -> SI unit) and the legends."""
    return {k: bytes(np.asarray(v, dtype=np.uint8).ravel()).decode() for k, v in field_data.items()}


def sphere_point_data(model, state, damage: np.ndarray, fields=None) -> dict[str, np.ndarray]:
    """The per-sphere data of a snapshot, by device sphere (``SNAPSHOT_UNITS``)."""
    u = state.u.numpy().astype(np.float64)
    agg = model.aggregate if model.aggregate is not None else np.full(model.n_spheres, -1)
    data = {"sphere_id": np.asarray(getattr(model, "specimen_rows", model.order), dtype=np.int64),
            "radius": np.asarray(model.radii, dtype=np.float64), "phase": model.phase_host.astype(np.int32),
            "aggregate": np.asarray(agg, dtype=np.int32), "damage": np.asarray(damage, dtype=np.float64),
            "displacement": u, "velocity": state.v.numpy().astype(np.float64)}
    if fields is not None:
        for k, v in fields.per_sphere().items():
            data[k] = v.reshape(len(v), -1) if v.ndim == 3 else v
    return data


def phase_legend(model) -> dict[int, str]:
    """Phase index -> name of a model's spheres (a concrete's: mortar, aggregate)."""
    return dict(enumerate(model.phase_names))


class VtkSeries:
    """Snapshots as VTK unstructured grids of points (``.vtu``: ParaView, pyvista and meshio read
    them) with per-sphere ``sphere_id`` (the row of the specimen file), ``radius``, ``phase``,
    ``aggregate``, ``damage``, ``displacement``, ``velocity`` and, given the fields
    (dem_warp.output.fields), ``stress`` (9 components), ``mean_stress``, ``von_mises``,
    ``principal_stress``, ``major_direction`` and ``coordination``; field data ``units`` and
    ``phase_legend`` (JSON). A ``.pvd`` collection orders them in time."""

    def __init__(self, out_dir, name: str = "snapshot"):
        self.dir = Path(out_dir)
        self.name = name
        self.entries: list[tuple[float, str]] = []

    def write(self, model, state, damage: np.ndarray, time: float, step: int, fields=None) -> Path:
        name = f"{self.name}_{step:09d}.vtu"
        write_spheres(self.dir / name, model, state, damage, fields)
        self.add(time, name)
        return self.dir / name

    def write_lines(self, model, state, fields, legend: list[str], time: float, step: int) -> Path:
        """The intact links and touching contacts (dem_warp.output.fields.line_table) as one
        entry of the series."""
        name = f"{self.name}_{step:09d}.vtu"
        write_lines(self.dir / name, model, state, fields, legend)
        self.add(time, name)
        return self.dir / name

    def write_cracks(self, table: dict, time: float, step: int) -> Path:
        """The crack discs so far (dem_warp.output.cracks) as one entry of the series."""
        from dem_warp.output.cracks import write_discs
        name = f"{self.name}_{step:09d}.vtu"
        write_discs(table, self.dir / name)
        self.add(time, name)
        return self.dir / name

    def add(self, time: float, name: str) -> None:
        """Adds a written file to the series (the .pvd is rewritten)."""
        self.entries.append((time, name))
        self._write_pvd()

    def _write_pvd(self) -> None:
        root = ET.Element("VTKFile", type="Collection", version="0.1")
        col = ET.SubElement(root, "Collection")
        for t, name in self.entries:
            ET.SubElement(col, "DataSet", timestep=repr(t), part="0", file=name)
        path = self.dir / f"{self.name}.pvd"
        with atomic_file(path) as tmp:
            ET.ElementTree(root).write(tmp)


def write_spheres(path, model, state, damage: np.ndarray, fields=None) -> Path:
    """The spheres of a state as VTK points with :func:`sphere_point_data` and their units."""
    import meshio
    data = sphere_point_data(model, state, damage, fields)
    cloud = meshio.Mesh(model.centers + data["displacement"],
                        [("vertex", np.arange(model.n_spheres, dtype=np.int64)[:, None])], point_data=data)
    units = {k: SNAPSHOT_UNITS.get(k, "1") for k in data}
    return write_vtu(path, cloud, {"units": json.dumps(units), "phase_legend": json.dumps(phase_legend(model))})


def write_lines(path, model, state, fields, legend: list[str]) -> Path:
    """The intact links and touching contacts as VTK line cells between the sphere centres, with
    cell data ``normal_force`` (N, compression positive), ``shear_force`` (N), ``state`` and
    ``link_type`` (field data ``units``, ``state_legend``, ``link_type_legend``)."""
    import meshio
    from dem_warp.output.fields import LINE_FIELDS, LINE_STATES, line_table
    table = line_table(model, state, fields)
    points = model.centers + state.u.numpy().astype(np.float64)
    mesh = meshio.Mesh(points, [("line", np.column_stack([table["a"], table["b"]]))],
                       cell_data={k: [table[k]] for k in LINE_FIELDS})
    return write_vtu(path, mesh, {"units": json.dumps({k: u for k, (u, _) in LINE_FIELDS.items()}),
                                  "state_legend": json.dumps(LINE_STATES),
                                  "link_type_legend": json.dumps({**dict(enumerate(legend)), -1: "contact"})})


# units of the snapshots' point data ('1': dimensionless or an index)
SNAPSHOT_UNITS = {"radius": "m", "displacement": "m", "velocity": "m/s", "stress": "Pa", "mean_stress": "Pa",
                  "von_mises": "Pa", "principal_stress": "Pa"}


# the file format as docs/REFERENCE.md shows it (dem_warp.apps.reference)
FILE_TABLE = """\
| path | meaning |
|---|---|
| attribute `format`, `version` | `dem-warp-result`, 3 (versions 1 and 2 still read: 1 without `cracks` and `spheres`, 2 without `links` and the stress) |
| attributes `protocol`, `n_spheres`, `n_links`, `links_per_sphere`, `dt` (s), `device`, `device_name` (e.g. the GPU model), `precision`, `wall_time_s` | the run |
| attributes `steps`, `interaction_radius`, `shape`, `scene_hash`, `specimen_spheres` | more about the run |
| attribute `scene_run` | JSON: the scene as it ran (every key, `--set` values included); `scene` is the text as given |
| `curve/step`, `curve/time` (s) | when each point was taken |
| `curve/axial_strain`, `curve/axial_stress` (Pa) | from the platens |
| `curve/gauge_axial_strain` | axial strain of the gauge spheres inside (middle half of the height) |
| `curve/lateral_strain`, `curve/lateral_stress` (Pa) | gauge strain (mean of x and y, or radial), mean lateral wall stress |
| `curve/volumetric_strain`, `curve/broken_link_fraction` | |
| `curve/lateral_strain_x`, `_y`, `wall_strain_x`, `_y`, `lateral_stress_x`, `_y` | per axis (boxes) |
| `curve/broken_<law>` | broken fraction per link type (`mortar`, `aggregate`, `interface`, `between_aggregates`, `interface_zone`; files before version 3: `rock`, `mortar_rock`) |
| `curve/energy_<term>`, `curve/kinetic_ratio`, `curve/phase` | energies (J), quasi-static indicator, protocol phase (index) |
| attribute `units` of every `curve/*` dataset | its SI unit: `Pa`, `s`, `J`, or `1` (dimensionless) |
| attribute `legend` of `curve/phase` | JSON: phase index -> the protocol phase's name (e.g. `{"0": "seating", "1": "compression"}`) |
| `summary` (attributes) | stop reasons, peak stress and strains |
| `scene` | the scene text |
| `cracks/link`, `sphere_a`, `sphere_b` | every broken link, in the order they broke: its index, and the specimen rows of its spheres |
| `cracks/step`, `cracks/time` (s) | when it broke (the step itself, not the curve point after it) |
| `cracks/mode` | 0 tension (its softening ran out), 1 shear (`physics.shear_rupture`); attribute `modes` |
| `cracks/link_type` | row of the link types (attribute `legend`: JSON, e.g. `{"0": "mortar", "1": "aggregate", "2": "interface"}`) |
| `cracks/position` (m), `cracks/normal`, `cracks/radius` (m) | contact point at the end of the run, unit vector from a to b, crack-disc radius sqrt(S_int / pi) |
| `spheres/sphere_id`, `center` (m), `displacement` (m), `velocity` (m/s), `radius` (m), `phase`, `damage` | the final state of every sphere, by specimen row (damage: broken / initial links; `center` is the specimen file's `spheres/center` plus the displacement; version 2 named it `position`); attribute `legend`: phase names |
| `spheres/stress` (Pa, N x 3 x 3), `mean_stress` (Pa), `von_mises` (Pa), `coordination` | version 3: the Love-Weber stress of each sphere, compression positive (MODEL.md §6), and its intact links and touching contacts |
| `links/sphere_a`, `sphere_b`, `normal_force` (N, compression positive), `shear_force` (N), `state`, `link_type` | version 3: the intact links and touching contacts at the end (attributes `legend`: link types, -1 a contact; `states`: 0 cohesive, 1 softening, 2 a broken link touching again, 3 contact) |

All curve datasets have the same length; SI units, compression positive. `curve.csv` has
the same columns, in the same order; a column with a unit carries it after an underscore
(`axial_stress_Pa`, `lateral_stress_Pa`, `time_s`, `energy_kinetic_J`), dimensionless ones keep
their names (`axial_strain`, `phase`): `pandas.read_csv` and spreadsheets read the header as is.
Files written before the `units` and `legend` attributes existed read the same.

Beside `result.h5`: `cracks.vtu` (once a link broke), the broken links as 12-sided discs with
cell data `step`, `time`, `mode`, `link_type`, `sphere_a`, `sphere_b`, `normal`; with
`output.snapshot_every`, `snapshot_*.vtu` (spheres as points: `sphere_id`, `radius`, `phase`,
`aggregate`, `damage`, `displacement`, `velocity`, `stress` (9 components), `mean_stress`,
`von_mises`, `principal_stress`, `major_direction`, `coordination`), `links_*.vtu` (with
`output.snapshot_links`, on by default: the intact links and touching contacts as line cells
between the sphere centres, cell data `normal_force`, `shear_force`, `state`, `link_type`) and
`cracks_*.vtu` (the discs so far), each series ordered in time by `snapshot.pvd`, `links.pvd` and
`cracks.pvd`. All are VTK XML unstructured grids: ParaView, pyvista and meshio read them (meshio
reads no empty file, so the crack series starts at the first crack). Their field data hold the
units (`units`: JSON, field -> SI unit) and the legends (`phase_legend`, `state_legend`,
`link_type_legend`: JSON) as UTF-8 bytes: `dem_warp.vtu_texts(mesh.field_data)` decodes them.
"""
