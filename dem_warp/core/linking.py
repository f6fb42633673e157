"""Cohesive links at t = 0 (MODEL.md §3): pair search on a hash grid and the lambda search."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from dem_warp.kernels import links as K
from dem_warp.kernels.constants import STATUS_PAIR_ERROR, STATUS_SIZE


@dataclass
class LinkSet:
    a: np.ndarray               # (L,) int32, a < b
    b: np.ndarray               # (L,) int32
    interaction_radius: float   # lambda used
    links_per_sphere: float     # reached, each link counted at both ends


def grid_dims(n: int) -> int:
    """Hash-grid resolution per axis: about one cell per sphere, capped for memory."""
    return int(min(256, max(8, round(n ** (1.0 / 3.0)))))


def candidate_pairs(x: wp.array, radius: wp.array, r_max: float, interaction_radius: float,
                    device) -> tuple[np.ndarray, np.ndarray]:
    """All pairs i < j with D_ij <= lambda (R_i + R_j), found with wp.HashGrid."""
    n = x.shape[0]
    dims = grid_dims(n)
    grid = wp.HashGrid(dims, dims, dims, device=device)
    grid.build(x, 2.0 * interaction_radius * r_max)
    counts = wp.zeros(n, dtype=wp.int32, device=device)
    status = wp.zeros(STATUS_SIZE, dtype=float, device=device)
    wp.launch(K.count_candidate_pairs, n, inputs=[grid.id, x, radius, r_max, interaction_radius, counts, status],
              device=device)
    if status.numpy()[STATUS_PAIR_ERROR] > 0:
        raise ValueError("coincident sphere centres: two spheres are closer than 1e-6 (R_a + R_b); "
                         "remove duplicate spheres from the specimen.")
    offsets = wp.zeros(n, dtype=wp.int32, device=device)
    wp.utils.array_scan(counts, offsets, inclusive=False)
    total = int(counts.numpy().sum())
    pair_a = wp.zeros(total, dtype=wp.int32, device=device)
    pair_b = wp.zeros(total, dtype=wp.int32, device=device)
    if total:
        wp.launch(K.write_candidate_pairs, n,
                  inputs=[grid.id, x, radius, r_max, interaction_radius, offsets, pair_a, pair_b], device=device)
    return pair_a.numpy(), pair_b.numpy()


def find_links(centers: np.ndarray, radii: np.ndarray, x: wp.array, radius: wp.array, device,
               links_per_sphere: float = 12.0, tolerance: float = 0.1,
               interaction_radius: float | None = None) -> LinkSet:
    """Links for a fixed lambda, or lambda found by bisection so that the mean number of links
    per sphere (2 L / N) is ``links_per_sphere`` within ``tolerance``.

    The pair search runs on the device at an upper bound of lambda; bisection then counts
    pairs over their float64 ratios D_ab / (R_a + R_b).
    """
    n = len(radii)
    r_max = float(radii.max())
    lam_hi = interaction_radius if interaction_radius is not None else 1.05
    while True:
        pa, pb = candidate_pairs(x, radius, r_max, lam_hi * (1.0 + 1e-6), device)
        if interaction_radius is not None or 2.0 * len(pa) / n >= links_per_sphere + tolerance:
            break
        if lam_hi > 3.0:
            raise ValueError(f"cannot reach {links_per_sphere} links per sphere with interaction radius "
                             f"lambda <= 3 (reached {2.0 * len(pa) / n:.2f}); the packing is too loose.")
        lam_hi *= 1.15
    order = np.lexsort((pb, pa))
    pa, pb = pa[order], pb[order]
    ratio = np.linalg.norm(centers[pb] - centers[pa], axis=1) / (radii[pa] + radii[pb])
    if interaction_radius is None:
        sorted_ratio = np.sort(ratio)
        lo, hi = 0.0, lam_hi
        lam = hi
        for _ in range(200):
            lam = 0.5 * (lo + hi)
            reached = 2.0 * np.searchsorted(sorted_ratio, lam, side="right") / n
            if abs(reached - links_per_sphere) <= 0.5 * tolerance:
                break
            if reached < links_per_sphere:
                lo = lam
            else:
                hi = lam
        interaction_radius = lam
    keep = ratio <= interaction_radius
    pa, pb = pa[keep].astype(np.int32), pb[keep].astype(np.int32)
    reached = 2.0 * len(pa) / n
    return LinkSet(pa, pb, float(interaction_radius), reached)
