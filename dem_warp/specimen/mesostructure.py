"""Mesostructures: labelled volumes and the phase of each sphere.

Mesostructure: labelled voxel volumes (read, or generated synthetically) and the phase of each
sphere (MODEL.md §2).

A volume is an integer array indexed (i, j, k) along (x, y, z), a voxel size h (m) and the
position of the corner of voxel (0, 0, 0) (m). The user says which label is mortar and which
is pore; every other label is one aggregate. TIFF stacks are stored (z, y, x), as image stacks
are, and transposed on reading and writing.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dem_warp.fileio import atomic_file, atomic_h5
from dem_warp.specimen.files import AGGREGATE_PHASE, MORTAR_PHASE, PORE_PHASE


@dataclass
class LabelVolume:
    labels: np.ndarray          # (nx, ny, nz) integer labels
    voxel_size: float           # h, m
    origin: np.ndarray          # corner of voxel (0, 0, 0), m
    mortar_label: int = 0
    pore_label: int = 1
    aggregate_labels: tuple | None = None   # None: every label but mortar and pore is an aggregate
    inclusions: dict | None = None          # synthetic volumes: centres and radii of the balls placed

    def __post_init__(self):
        self.labels = np.asarray(self.labels)
        self.origin = np.asarray(self.origin, dtype=float).reshape(3)
        if self.labels.ndim != 3 or not np.issubdtype(self.labels.dtype, np.integer):
            raise ValueError(f"a labelled volume is a 3-D integer array; got {self.labels.ndim}-D "
                             f"{self.labels.dtype}.")
        if not self.voxel_size > 0:
            raise ValueError(f"voxel size {self.voxel_size} must be > 0 m.")
        if self.aggregate_labels is not None:
            known = {self.mortar_label, self.pore_label, *self.aggregate_labels}
            unknown = sorted(set(np.unique(self.labels).tolist()) - known)
            if unknown:
                raise ValueError(f"labels {unknown[:10]} are neither mortar ({self.mortar_label}), pore "
                                 f"({self.pore_label}) nor a listed aggregate label.")

    @property
    def upper(self) -> np.ndarray:
        return self.origin + np.array(self.labels.shape) * self.voxel_size

    def fractions(self) -> dict:
        """Volume fractions of mortar, aggregate and pore over the whole volume."""
        n = self.labels.size
        mortar = np.count_nonzero(self.labels == self.mortar_label) / n
        pore = np.count_nonzero(self.labels == self.pore_label) / n
        return {"mortar": mortar, "aggregate": 1.0 - mortar - pore, "pore": pore}

    def lookup(self, points: np.ndarray) -> np.ndarray:
        """Labels at points (m); points must lie inside the volume."""
        idx = np.floor((points - self.origin) / self.voxel_size).astype(np.int64)
        idx = np.clip(idx, 0, np.array(self.labels.shape) - 1)
        return self.labels[idx[..., 0], idx[..., 1], idx[..., 2]]

    def save(self, path: str | Path, dataset: str = "labels") -> None:
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".tif", ".tiff", ".npy", ".h5", ".hdf5"):
            raise ValueError(f"{path}: unknown volume format {suffix!r} (use .tif, .npy or .h5).")
        if suffix in (".h5", ".hdf5"):
            with atomic_h5(path) as f:
                f[dataset] = self.labels
                f[dataset].attrs.update({"voxel_size": self.voxel_size, "origin": self.origin,
                                         "mortar_label": self.mortar_label, "pore_label": self.pore_label})
            return
        with atomic_file(path, suffix) as tmp:
            if suffix == ".npy":
                with open(tmp, "wb") as f:      # np.save(name) would add .npy to the temporary's name
                    np.save(f, self.labels)
            else:
                import tifffile
                tifffile.imwrite(tmp, np.ascontiguousarray(self.labels.transpose(2, 1, 0)),
                                 metadata={"voxel_size_m": self.voxel_size, "origin_m": self.origin.tolist()})


def read_volume(path: str | Path, voxel_size: float, origin=(0.0, 0.0, 0.0), mortar_label: int = 0,
                pore_label: int = 1, aggregate_labels=None, dataset: str = "labels") -> LabelVolume:
    """Read a segmented volume: 3-D TIFF stack (z, y, x), .npy (x, y, z) or an HDF5 dataset (x, y, z)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"labelled volume {path} does not exist.")
    suffix = path.suffix.lower()
    if suffix in (".tif", ".tiff"):
        import tifffile
        labels = tifffile.imread(path).transpose(2, 1, 0)
    elif suffix == ".npy":
        labels = np.load(path)
    elif suffix in (".h5", ".hdf5"):
        import h5py
        with h5py.File(path, "r") as f:
            if dataset not in f:
                raise ValueError(f"{path}: no dataset {dataset!r} (datasets: {list(f.keys())}).")
            labels = f[dataset][()]
    else:
        raise ValueError(f"{path}: unknown volume format {suffix!r} (use .tif, .npy or .h5).")
    return LabelVolume(labels, voxel_size, np.asarray(origin, float), mortar_label, pore_label,
                       tuple(aggregate_labels) if aggregate_labels is not None else None)


def fuller_diameters(rng, volume: float, d_min: float, d_max: float, exponent: float = 0.5) -> np.ndarray:
    """Aggregate diameters (m) whose spheres add up to ``volume`` (m3), largest first, by mass
    grading P(d) = ((d^q - d_min^q) / (d_max^q - d_min^q)) with q = exponent (Fuller: q = 0.5)."""
    q = exponent
    out, total = [], 0.0
    while total < volume:
        u = rng.uniform(size=256)
        # volume-weighted grading -> number-weighted sampling: weight each draw by 1/d^3
        d = (d_min ** q + u * (d_max ** q - d_min ** q)) ** (1.0 / q)
        keep = rng.uniform(size=256) < (d_min / d) ** 3
        for di in d[keep]:
            out.append(di)
            total += np.pi / 6.0 * di ** 3
            if total >= volume:
                break
    return np.sort(np.array(out))[::-1]


def synthetic_volume(lo, hi, voxel_size: float = 1e-4, aggregate_fraction: float = 0.332,
                     porosity: float = 0.034, d_aggregate=(2e-3, 8e-3), d_pore=(1e-3, 3e-3),
                     seed: int = 0, max_tries: int = 20000) -> LabelVolume:
    """Synthetic concrete: spherical aggregates of a Fuller grading in [d_min, d_max] (default
    gravel D 2/8 mm) and spherical pores in the mortar, none overlapping, placed by random
    sequential addition (largest first) until the voxel fractions reach the targets.
    Labels: 0 mortar, 1 pore, 2 + k aggregate k. Aggregates may be cut by the walls, as in a
    specimen cut from a larger block; reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    shape = np.maximum(1, np.round((hi - lo) / voxel_size).astype(int))
    labels = np.zeros(tuple(shape), dtype=np.int32)
    n_vox = labels.size
    grid = [lo[a] + (np.arange(shape[a]) + 0.5) * voxel_size for a in range(3)]

    def place(diameters, label_of, target, gap, obstacles=(np.zeros((0, 3)), np.zeros(0))):
        placed_c, placed_r, count = [], [], 0
        for d in diameters:
            if count >= target * n_vox:
                break
            r = 0.5 * d
            for _ in range(max_tries // 256 + 1):
                c = rng.uniform(lo, hi, size=(256, 3))
                free = np.ones(256, bool)
                if placed_c:
                    pc, pr = np.array(placed_c), np.array(placed_r)
                    dist = np.linalg.norm(c[:, None] - pc[None], axis=2)
                    free = np.all(dist >= pr[None] + r + gap, axis=1)
                if len(obstacles[1]):      # pores stay out of the aggregates
                    dist = np.linalg.norm(c[:, None] - obstacles[0][None], axis=2)
                    free &= np.all(dist >= obstacles[1][None] + r, axis=1)
                if free.any():
                    c = c[np.argmax(free)]
                    break
            else:
                continue
            sl, mask = _ball_voxels(grid, c, r, voxel_size, lo, shape)
            region = labels[sl]
            new = mask & (region == 0)
            value = len(placed_c) + 2 if label_of is None else label_of
            region[new] = value
            count += int(new.sum())
            placed_c.append(c)
            placed_r.append(r)
        return np.array(placed_c).reshape(-1, 3), np.array(placed_r)

    domain_volume = float(np.prod(hi - lo))
    diam = fuller_diameters(rng, 1.5 * aggregate_fraction * domain_volume, *d_aggregate)
    agg_c, agg_r = place(diam, None, aggregate_fraction, 0.05 * d_aggregate[0])
    pores = rng.uniform(d_pore[0], d_pore[1], size=int(3 * porosity * domain_volume / (np.pi / 6 * d_pore[0] ** 3)) + 10)
    pore_c, pore_r = place(np.sort(pores)[::-1], 1, porosity, 0.0, (agg_c, agg_r))
    return LabelVolume(labels, voxel_size, lo, 0, 1, inclusions={
        "aggregate_center": agg_c, "aggregate_radius": agg_r, "pore_center": pore_c, "pore_radius": pore_r})


def _ball_voxels(grid, c, r, h, lo, shape):
    i0 = np.maximum(0, np.floor((c - r - lo) / h).astype(int))
    i1 = np.minimum(shape, np.ceil((c + r - lo) / h).astype(int) + 1)
    sl = tuple(slice(a, b) for a, b in zip(i0, i1))
    x, y, z = (grid[a][sl[a]] for a in range(3))
    mask = (x[:, None, None] - c[0]) ** 2 + (y[None, :, None] - c[1]) ** 2 + (z[None, None, :] - c[2]) ** 2 <= r * r
    return sl, mask


def _stencil(spacing: float = 0.4) -> np.ndarray:
    """Fixed points of a cubic lattice of spacing 0.4 inside the unit ball: 56 points."""
    g = np.arange(-1.0, 1.0 + 1e-9, spacing / 1.0)
    g = g - g.mean()
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return p[np.linalg.norm(p, axis=1) <= 1.0]


def assign_phases(center: np.ndarray, radius: np.ndarray, volume: LabelVolume,
                  chunk: int = 200_000) -> tuple[np.ndarray, np.ndarray]:
    """Phase (0 mortar, 1 aggregate, 2 pore) and aggregate id (label, -1 when none) of every sphere.

    Rule: the labels at a fixed stencil of points filling the sphere (a cubic lattice of
    spacing 0.4 R, 56 points) vote; the phase with most points wins (ties:
    aggregate, then mortar, then pore), and an aggregate sphere takes the most frequent
    aggregate label among its points. Majority by covered volume keeps the phase fractions of
    the spheres unbiased, where the label at the centre alone would be noisier for spheres
    across an interface.
    """
    lo = center - radius[:, None]
    hi = center + radius[:, None]
    v_lo, v_hi = volume.origin, volume.upper
    outside = np.any(lo < v_lo - 1e-12, axis=1) | np.any(hi > v_hi + 1e-12, axis=1)
    if outside.any():
        raise ValueError(f"the labelled volume [{v_lo.tolist()}, {v_hi.tolist()}] m does not cover the specimen: "
                         f"{int(outside.sum())} spheres reach outside it, spanning "
                         f"[{lo.min(0).tolist()}, {hi.max(0).tolist()}] m.")
    stencil = _stencil()
    phase = np.empty(len(radius), dtype=np.int8)
    aggregate = np.empty(len(radius), dtype=np.int32)
    for s in range(0, len(radius), chunk):
        c, r = center[s:s + chunk], radius[s:s + chunk]
        lab = volume.lookup(c[:, None, :] + r[:, None, None] * stencil[None])
        is_m = lab == volume.mortar_label
        is_p = lab == volume.pore_label
        is_a = ~(is_m | is_p)
        votes = np.stack([is_m.sum(1), is_a.sum(1), is_p.sum(1)], axis=1)
        # ties broken in the order aggregate, mortar, pore
        ph = np.array([MORTAR_PHASE, AGGREGATE_PHASE, PORE_PHASE])[
            np.argmax(votes * 4 + np.array([2, 3, 1]), axis=1)]
        agg_lab = np.where(is_a, lab.astype(np.int64), np.iinfo(np.int64).max)
        phase[s:s + chunk] = ph
        aggregate[s:s + chunk] = np.where(ph == AGGREGATE_PHASE, _row_mode(agg_lab), -1)
    return phase, aggregate


def _row_mode(a: np.ndarray) -> np.ndarray:
    """Most frequent value of each row (the smallest on ties), ignoring the int64-max sentinel;
    -1 for a row of sentinels."""
    n, m = a.shape
    rows = np.repeat(np.arange(n), m)
    vals = a.ravel()
    keep = vals != np.iinfo(np.int64).max
    rows, vals = rows[keep], vals[keep]
    order = np.lexsort((vals, rows))
    rows, vals = rows[order], vals[order]
    new = np.r_[True, (rows[1:] != rows[:-1]) | (vals[1:] != vals[:-1])]
    starts = np.flatnonzero(new)
    counts = np.diff(np.r_[starts, len(rows)])
    run_rows, run_vals = rows[starts], vals[starts]
    best = np.lexsort((run_vals, -counts, run_rows))
    first = best[np.r_[True, run_rows[best][1:] != run_rows[best][:-1]]]
    out = np.full(n, -1, dtype=np.int64)
    out[run_rows[first]] = run_vals[first]
    return out


def link_repartition(phase: np.ndarray, aggregate: np.ndarray, a: np.ndarray, b: np.ndarray) -> dict:
    """Share of links by type (thesis Table 2)."""
    pa, pb = phase[a], phase[b]
    M, A, P = MORTAR_PHASE, AGGREGATE_PHASE, PORE_PHASE
    kinds = {
        "mortar-mortar": (pa == M) & (pb == M),
        "mortar-aggregate": ((pa == M) & (pb == A)) | ((pa == A) & (pb == M)),
        "aggregate-aggregate same": (pa == A) & (pb == A) & (aggregate[a] == aggregate[b]),
        "aggregate-aggregate different": (pa == A) & (pb == A) & (aggregate[a] != aggregate[b]),
        "pore-pore": (pa == P) & (pb == P),
        "pore-mortar": ((pa == P) & (pb == M)) | ((pa == M) & (pb == P)),
        "pore-aggregate": ((pa == P) & (pb == A)) | ((pa == A) & (pb == P)),
    }
    n = max(1, len(a))
    return {k: float(v.sum() / n) for k, v in kinds.items()}


def sphere_fractions(phase: np.ndarray, radius: np.ndarray) -> dict:
    v = radius ** 3
    return {name: float(v[phase == p].sum() / v.sum())
            for name, p in (("mortar", MORTAR_PHASE), ("aggregate", AGGREGATE_PHASE), ("pore", PORE_PHASE))}
