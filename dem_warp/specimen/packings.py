"""Simple sphere assemblies for tests, benchmarks and demos (the Jerier packing is separate)."""
from __future__ import annotations

import numpy as np


def fcc_lattice(cells: tuple[int, int, int], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Face-centred cubic lattice of touching spheres: cubic cell of side ``spacing``,
    nearest-neighbour distance spacing / sqrt(2), radius half of it. Returns (centers, radii)."""
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    idx = np.stack(np.meshgrid(*[np.arange(c) for c in cells], indexing="ij"), -1).reshape(-1, 1, 3)
    centers = ((idx + base[None]) * spacing).reshape(-1, 3)
    radii = np.full(len(centers), spacing / np.sqrt(2.0) / 2.0)
    return centers, radii


def random_packing(n: int, size: float | tuple[float, float, float], polydispersity: float = 0.3,
                   seed: int = 0, jitter: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Random polydisperse assembly of about ``n`` spheres in a box ``size`` (m), lower corner 0.

    Sites of an FCC lattice of nearest-neighbour distance a, each moved by up to ``jitter`` a
    per axis; radii uniform in [(1 - polydispersity) r_top, r_top] with
    r_top = (1 - 2 sqrt(3) jitter) a / 2, so no two spheres can overlap (no neighbour search).
    """
    if not (0.0 <= jitter < 0.5 / np.sqrt(3.0)):
        raise ValueError(f"jitter = {jitter} must be in [0, {0.5 / np.sqrt(3.0):.3f}).")
    rng = np.random.default_rng(seed)
    size = np.broadcast_to(np.asarray(size, dtype=float), (3,))
    spacing = (4.0 * np.prod(size) / n) ** (1.0 / 3.0)
    cells = np.maximum(1, np.round(size / spacing).astype(int))
    centers, _ = fcc_lattice(tuple(cells), 1.0)
    centers = (centers + 0.25) / cells * size
    a = float((size / cells).min() / np.sqrt(2.0))
    centers += rng.uniform(-jitter, jitter, centers.shape) * a
    r_top = 0.5 * a * (1.0 - 2.0 * np.sqrt(3.0) * jitter)
    radii = rng.uniform((1.0 - polydispersity) * r_top, r_top, len(centers))
    return centers, radii
