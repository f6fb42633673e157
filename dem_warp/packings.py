"""Simple sphere assemblies for tests, benchmarks and demos (the Jerier packing is separate)."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def fcc_lattice(cells: tuple[int, int, int], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Face-centred cubic lattice of touching spheres: cubic cell of side ``spacing``,
    nearest-neighbour distance spacing / sqrt(2), radius half of it. Returns (centers, radii)."""
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    idx = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"), -1).reshape(-1, 1, 3)
    centers = ((idx + base[None]) * spacing).reshape(-1, 3)
    radii = np.full(len(centers), spacing / np.sqrt(2.0) / 2.0)
    return centers, radii


def cubic_lattice(cells: tuple[int, int, int], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Simple cubic lattice of touching spheres of radius spacing / 2."""
    idx = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"), -1).reshape(-1, 3)
    return idx * spacing, np.full(len(idx), spacing / 2.0)


def random_packing(n: int, size: float | tuple[float, float, float], polydispersity: float = 0.3,
                   seed: int = 0, jitter: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """Random polydisperse assembly of about ``n`` spheres in a box ``size`` (m), lower corner 0.

    Sites of a jittered FCC lattice of nearest-neighbour distance a; radii drawn uniformly in
    [(1 - polydispersity) a/2, a/2], then capped pair by pair so that no two spheres overlap.
    """
    rng = np.random.default_rng(seed)
    size = np.broadcast_to(np.asarray(size, dtype=float), (3,))
    spacing = (4.0 * np.prod(size) / n) ** (1.0 / 3.0)
    cells = np.maximum(1, np.round(size / spacing).astype(int))
    centers, _ = fcc_lattice(tuple(cells), 1.0)
    centers = (centers + 0.25) / cells * size
    a = size / cells / np.sqrt(2.0)
    centers += rng.uniform(-jitter, jitter, centers.shape) * a
    r_max = 0.5 * float(a.min())
    radii = rng.uniform((1.0 - polydispersity) * r_max, r_max, len(centers))
    tree = cKDTree(centers)
    for _ in range(20):
        pairs = tree.query_pairs(2.0 * radii.max(), output_type="ndarray")
        d = np.linalg.norm(centers[pairs[:, 1]] - centers[pairs[:, 0]], axis=1)
        over = radii[pairs[:, 0]] + radii[pairs[:, 1]] - d
        bad = over > 0
        if not bad.any():
            break
        scale = d[bad] / (radii[pairs[bad, 0]] + radii[pairs[bad, 1]])
        for col in (0, 1):
            np.minimum.at(radii, pairs[bad, col], radii[pairs[bad, col]] * scale)
    return centers, radii
