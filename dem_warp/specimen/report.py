"""The packing report: counts, radii, solid fraction, links.

Packing report (issue of the numerical specimen): counts, radii, solid fraction, overlaps,
fabric of link orientations, links per sphere at the interaction radius, speed.
"""
from __future__ import annotations

import numpy as np
import warp as wp
from scipy.spatial import cKDTree

from dem_warp.core.linking import find_links


def links_at(center: np.ndarray, radius: np.ndarray, links_per_sphere: float = 12.0, device: str = "cpu",
             full: bool = False):
    """Links of the engine's link builder (lambda tuned to ``links_per_sphere``): (a, b)."""
    x = wp.array((center - center.mean(axis=0)).astype(np.float32), dtype=wp.vec3, device=device)
    r = wp.array(radius.astype(np.float32), dtype=float, device=device)
    links = find_links(center, radius, x, r, device, links_per_sphere)
    return links if full else (links.a, links.b)


def packing_report(center: np.ndarray, radius: np.ndarray, domain, seconds: float | None = None,
                   links_per_sphere: float = 12.0, device: str = "cpu") -> dict:
    """Solid fraction of the whole domain and of its interior (the domain shrunk by
    max(3 R_max, 10 % of its smallest side) on every side; spheres counted by their centre),
    largest overlap over the smaller radius, fabric tensor F = <n n> of the links made at the
    lambda giving ``links_per_sphere`` and the norm of its deviatoric part (0 is isotropic)."""
    volume = 4.0 / 3.0 * np.pi * radius ** 3
    lo, hi = np.asarray(domain.lo), np.asarray(domain.hi)
    margin = max(3.0 * radius.max(), 0.1 * float((hi - lo).min()))
    inner = np.all((center > lo + margin) & (center < hi - margin), axis=1)
    inner_volume = float(np.prod(hi - lo - 2 * margin))
    if domain.shape == "cylinder":
        rho = np.linalg.norm(center[:, :2] - np.asarray(domain.params["center"]), axis=1)
        inner = (rho < domain.params["radius"] - margin) & (center[:, 2] > lo[2] + margin) & \
            (center[:, 2] < hi[2] - margin)
        inner_volume = float(np.pi * (domain.params["radius"] - margin) ** 2 * (hi[2] - lo[2] - 2 * margin))
    pairs = cKDTree(center).query_pairs(2.0 * radius.max(), output_type="ndarray")
    over = radius[pairs[:, 0]] + radius[pairs[:, 1]] - np.linalg.norm(center[pairs[:, 0]] - center[pairs[:, 1]],
                                                                      axis=1)
    overlap = float(np.max(np.maximum(over, 0.0) / np.minimum(radius[pairs[:, 0]], radius[pairs[:, 1]]))) \
        if len(pairs) else 0.0
    links = links_at(center, radius, links_per_sphere, device, full=True)
    n = center[links.b] - center[links.a]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    fabric = n.T @ n / len(n)
    deviator = fabric - np.trace(fabric) / 3.0 * np.eye(3)
    hist, edges = np.histogram(radius, bins=10)
    out = {
        "n_spheres": int(len(radius)), "r_min": float(radius.min()), "r_max": float(radius.max()),
        "r_mean": float(radius.mean()), "radius_histogram": {"edges_m": edges.tolist(), "counts": hist.tolist()},
        "solid_fraction": float(volume.sum() / domain.volume()),
        "interior_solid_fraction": float(volume[inner].sum() / inner_volume),
        "largest_overlap": overlap, "fabric": fabric.tolist(), "fabric_deviator_norm": float(np.linalg.norm(deviator)),
        "links_per_sphere": links.links_per_sphere, "interaction_radius": links.interaction_radius,
    }
    if seconds:
        out["seconds"] = seconds
        out["spheres_per_second"] = len(radius) / seconds
    return out


def format_report(rep: dict) -> str:
    lines = [f"spheres               {rep['n_spheres']}",
             f"radius (mm)           min {rep['r_min'] * 1e3:.3f}  mean {rep['r_mean'] * 1e3:.3f}  max {rep['r_max'] * 1e3:.3f}",
             f"solid fraction        {rep['solid_fraction']:.3f} (interior {rep['interior_solid_fraction']:.3f})",
             f"largest overlap       {rep['largest_overlap']:.2e} of the smaller radius",
             f"links per sphere      {rep['links_per_sphere']:.2f} at lambda = {rep['interaction_radius']:.4f}",
             f"fabric deviator norm  {rep['fabric_deviator_norm']:.4f} (0: isotropic)"]
    h = rep["radius_histogram"]
    lines.append("radius histogram (mm) " + "  ".join(f"{e * 1e3:.2f}:{c}" for e, c in zip(h["edges_m"], h["counts"])))
    for key, title in (("voxel_fractions", "voxel fractions"), ("sphere_fractions", "sphere fractions")):
        if key in rep:
            lines.append(f"{title:<22}" + "  ".join(f"{k} {v * 100:.2f} %" for k, v in rep[key].items()))
    if "link_repartition" in rep:
        lines.append("link repartition      " + "  ".join(f"{k} {v * 100:.1f} %" for k, v in rep["link_repartition"].items()))
    if "seconds" in rep:
        lines.append(f"time                  {rep['seconds']:.2f} s ({rep['spheres_per_second']:.0f} spheres/s)")
    return "\n".join(lines)
