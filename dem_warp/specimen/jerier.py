"""Jerier's geometric sphere packing on a tetrahedral mesh (Jerier et al. 2009; MODEL.md §2).

Per tetrahedron, six sphere types in order: 1 at edge midpoints (R = edge / k1), 2 at
vertices (R = dist_1 / k2, capped to be tangent to the type-1 spheres), 3 on faces tangent to
the three type-1 spheres of the face, 4 at the centre tangent to its nearest sphere, 5 near
each vertex tangent to the vertex sphere and its three edge spheres, 6 in the leftover voids
(``voids="search"``: from random points of every tetrahedron, the sphere tangent to the four
nearest sphere surfaces;
``voids="delaunay"``: tangent to the four spheres of each Delaunay tetrahedron of the centres,
as in SpherePadder; repeated ``densify`` times). Types 4-6 can be switched off. A final densification pass grows every sphere into
half of its smallest gap, ``grow`` times. Every sphere keeps R in [R_min, R_max]; a new sphere is
accepted only if it overlaps no other by more than ``overlap_tolerance`` x the smaller radius.
Boundary spheres are moved inward until tangent to the specimen walls.

Everything is vectorised with numpy and scipy (KD-tree, Delaunay): no loop over spheres.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from dem_warp.specimen.mesh import TetMesh


@dataclass
class Packing:
    centers: np.ndarray           # (N, 3) float64, m
    radii: np.ndarray             # (N,) float64, m
    sphere_type: np.ndarray       # (N,) int8: 1-6, the Jerier type that placed the sphere
    domain: object
    seconds: float = 0.0
    counts: dict = field(default_factory=dict)   # spheres placed per type


def solve_tangent(A: np.ndarray, e: np.ndarray, d: np.ndarray, c0: np.ndarray, r0: np.ndarray):
    """Spheres (x, r) with A x + e r = d (three linear conditions) and |x - c0| = r + r0.

    Returns (x, r) with r the smallest positive root; r = nan where there is none. The 3x3
    systems are solved by cofactors (A^-1 = [a1 x a2, a2 x a0, a0 x a1] / det), vectorised:
    several times faster than a batched LU for millions of tiny systems.
    """
    a0, a1, a2 = A[:, 0], A[:, 1], A[:, 2]
    c12, c20, c01 = np.cross(a1, a2), np.cross(a2, a0), np.cross(a0, a1)
    det = np.einsum("ij,ij->i", a0, c12)
    ok = np.abs(det) > 1e-30 * np.abs(A).max(axis=(1, 2)) ** 3
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]

    def solve(rhs):
        return (rhs[:, 0:1] * c12 + rhs[:, 1:2] * c20 + rhs[:, 2:3] * c01) * inv
    p = solve(d)
    q = -solve(e)
    w = p - c0
    a = np.einsum("ij,ij->i", q, q) - 1.0
    b = 2.0 * (np.einsum("ij,ij->i", w, q) - r0)
    c = np.einsum("ij,ij->i", w, w) - r0 ** 2
    disc = b * b - 4.0 * a * c
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = (-b - sq) / (2.0 * a)
        r2 = (-b + sq) / (2.0 * a)
    r1 = np.where(r1 > 0, r1, np.inf)
    r2 = np.where(r2 > 0, r2, np.inf)
    r = np.minimum(r1, r2)
    r = np.where(ok & (disc >= 0) & np.isfinite(r), r, np.nan)
    return p + q * np.nan_to_num(r)[:, None], r


def tangent_to_four(c: np.ndarray, r: np.ndarray):
    """Sphere tangent (outside) to four spheres c (K,4,3), r (K,4). Solved relative to the first
    centre, so |c|^2 terms do not cancel digits far from the origin."""
    origin = c[:, 0]
    rel = c[:, 1:] - origin[:, None]
    A = 2.0 * rel
    e = 2.0 * (r[:, 1:] - r[:, :1])
    d = np.einsum("kij,kij->ki", rel, rel) - r[:, 1:] ** 2 + r[:, :1] ** 2
    x, rad = solve_tangent(A, e, d, np.zeros_like(origin), r[:, 0])
    return x + origin, rad


def tangent_to_three_in_plane(c: np.ndarray, r: np.ndarray):
    """Sphere tangent to three spheres c (K,3,3), r (K,3) with its centre in their plane."""
    n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    A = np.stack([2.0 * (c[:, 1] - c[:, 0]), 2.0 * (c[:, 2] - c[:, 0]), n], axis=1)
    e = np.stack([2.0 * (r[:, 1] - r[:, 0]), 2.0 * (r[:, 2] - r[:, 0]), np.zeros(len(r))], axis=1)
    sq = np.einsum("kij,kij->ki", c, c)
    d = np.stack([sq[:, 1] - sq[:, 0] - r[:, 1] ** 2 + r[:, 0] ** 2, sq[:, 2] - sq[:, 0] - r[:, 2] ** 2 + r[:, 0] ** 2,
                  np.einsum("ki,ki->k", n, c[:, 0])], axis=1)
    return solve_tangent(A, e, d, c[:, 0], r[:, 0])


class _Assembly:
    """Growing set of accepted spheres with the overlap test against all of them."""

    NEIGHBOURS = 24

    def __init__(self, r_min, r_max, tolerance, domain):
        self.r_min, self.r_max, self.tol, self.domain = r_min, r_max, tolerance, domain
        self.c = np.zeros((0, 3))
        self.r = np.zeros(0)
        self.t = np.zeros(0, dtype=np.int8)
        self.tree = None

    def add(self, c: np.ndarray, r: np.ndarray, kind: int, clamp: bool = True) -> np.ndarray:
        """Accept the candidates that fit; returns the index (into the assembly) of each, -1 if rejected."""
        out = np.full(len(r), -1, dtype=np.int64)
        keep = np.isfinite(r) & (r >= self.r_min * (1 - 1e-9))
        r = np.minimum(r, self.r_max)
        if clamp:
            c = self.domain.clamp(c, r)
        keep &= self.domain.inside(c, r, tol=1e-9 * self.r_max)
        idx = np.flatnonzero(keep)
        c, r = c[idx], r[idx]
        # against the spheres already accepted: the k nearest within reach (parallel KD-tree
        # query); a candidate with k neighbours in reach may have more, and is checked exactly
        if len(self.r) and len(idx):
            reach = float(r.max()) + self.r_max
            k = min(self.NEIGHBOURS, len(self.r))
            dist, near = self.tree.query(c, k=k, distance_upper_bound=reach, workers=-1)
            dist, near = dist.reshape(len(idx), k), near.reshape(len(idx), k)
            found = np.isfinite(dist)
            near = np.where(found, near, 0)
            other = self.r[near]
            bad = found & (r[:, None] + other - dist > self.tol * np.minimum(r[:, None], other))
            ok = ~bad.any(axis=1)
            full = np.flatnonzero(found[:, -1] & ok)
            if len(full):
                pairs = cKDTree(c[full]).sparse_distance_matrix(self.tree, reach, output_type="ndarray")
                who, j, d = pairs["i"], pairs["j"], pairs["v"]
                over = r[full][who] + self.r[j] - d
                ok[full[who[over > self.tol * np.minimum(r[full][who], self.r[j])]]] = False
            idx, c, r = idx[ok], c[ok], r[ok]
        # among the candidates: larger first, a candidate yields to an overlapping larger one
        if len(idx) > 1:
            tree = cKDTree(c)
            pairs = tree.query_pairs(2.0 * self.r_max, output_type="ndarray")
            if len(pairs):
                over = r[pairs[:, 0]] + r[pairs[:, 1]] - np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
                pairs = pairs[over > self.tol * np.minimum(r[pairs[:, 0]], r[pairs[:, 1]])]
            alive = np.ones(len(idx), dtype=bool)
            while len(pairs):
                # order by (radius, index): the smaller of each conflicting pair loses if its rival lives
                big = np.where((r[pairs[:, 0]] > r[pairs[:, 1]]) |
                               ((r[pairs[:, 0]] == r[pairs[:, 1]]) & (pairs[:, 0] < pairs[:, 1])),
                               pairs[:, 0], pairs[:, 1])
                small = pairs[:, 0] + pairs[:, 1] - big
                beaten = np.zeros(len(idx), dtype=bool)
                beaten[small] = True
                # a sphere that beats nobody alive and is beaten by nobody is safe; remove the losers
                # of pairs whose winner is not itself beaten
                lose = small[~beaten[big]]
                alive[lose] = False
                pairs = pairs[alive[pairs[:, 0]] & alive[pairs[:, 1]]]
            idx, c, r = idx[alive], c[alive], r[alive]
        start = len(self.r)
        self.c = np.vstack([self.c, c])
        self.r = np.concatenate([self.r, r])
        self.t = np.concatenate([self.t, np.full(len(r), kind, dtype=np.int8)])
        # unbalanced, non-compact: half the build time, the same query time (rebuilt on every add)
        self.tree = cKDTree(self.c, balanced_tree=False, compact_nodes=False)
        out[idx] = start + np.arange(len(idx))
        return out


def jerier_packing(mesh: TetMesh, r_min: float, r_max: float, k1: float = 6.0, k2: float | None = None,
                   types: tuple[int, ...] = (1, 2, 3, 4, 5, 6), densify: int = 6,
                   overlap_tolerance: float = 1e-3, grow: int = 8, voids: str = "search",
                   seed: int = 0) -> Packing:
    """Sphere packing of ``mesh`` with radii in [r_min, r_max] (m). See the module docstring."""
    if voids not in ("search", "delaunay"):
        raise ValueError(f"voids = {voids!r} must be 'search' or 'delaunay'.")
    if not (0.0 < r_min < r_max):
        raise ValueError(f"R_min = {r_min} and R_max = {r_max} must satisfy 0 < R_min < R_max (m).")
    if k1 <= 0:
        raise ValueError(f"k1 = {k1} must be > 0.")
    k2 = 0.5 * k1 if k2 is None else k2
    t0 = time.perf_counter()
    nodes, tets = mesh.nodes, mesh.tets
    edges, tet_edges = mesh.edges()
    length = np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1)
    if np.median(length) / k1 < r_min or np.median(length) / k1 > r_max * 1.5:
        raise ValueError(f"the radius range [{r_min}, {r_max}] m cannot fill this mesh: its median edge "
                         f"{np.median(length):.3e} m gives R = edge / k1 = {np.median(length) / k1:.3e} m; "
                         f"mesh with an edge near k1 x R_avg = {k1 * 0.5 * (r_min + r_max):.3e} m.")
    asm = _Assembly(r_min, r_max, overlap_tolerance, mesh.domain)
    counts = {}
    # type 1: edge midpoints
    mid = 0.5 * (nodes[edges[:, 0]] + nodes[edges[:, 1]])
    edge_sphere = asm.add(mid, length / k1, 1)
    counts[1] = int((edge_sphere >= 0).sum())
    # type 2: vertices, R = dist_1 / k2, capped to stay tangent to the type-1 spheres around
    ok_e = edge_sphere >= 0
    gap = np.full(len(nodes), np.inf)
    dist1 = np.full(len(nodes), np.inf)
    for end in (0, 1):
        v = edges[ok_e, end]
        dist = np.linalg.norm(asm.c[edge_sphere[ok_e]] - nodes[v], axis=1)
        np.minimum.at(dist1, v, dist)
        np.minimum.at(gap, v, dist - asm.r[edge_sphere[ok_e]])
    r2 = np.minimum(dist1 / k2, gap)
    vertex_sphere = asm.add(nodes, np.where(np.isfinite(r2), r2, np.nan), 2) if 2 in types else \
        np.full(len(nodes), -1)
    counts[2] = int((vertex_sphere >= 0).sum())
    # type 3: on each face, tangent to its three edge spheres, centre in the face plane
    faces, tet_faces = mesh.faces()
    if 3 in types:
        fe = _face_edges(faces, edges)
        s = edge_sphere[fe]
        ok = np.all(s >= 0, axis=1)
        c, r = tangent_to_three_in_plane(asm.c[s[ok]], asm.r[s[ok]])
        cand_r = np.full(len(faces), np.nan)
        cand_c = np.zeros((len(faces), 3))
        cand_r[ok], cand_c[ok] = r, c
        counts[3] = int((asm.add(cand_c, cand_r, 3) >= 0).sum())
    # type 4: tetrahedron centre, tangent to the nearest sphere
    if 4 in types:
        centre = nodes[tets].mean(axis=1)
        dist, near = asm.tree.query(centre, k=8, workers=-1)
        r4 = np.min(dist - asm.r[near], axis=1)
        counts[4] = int((asm.add(centre, r4, 4, clamp=False) >= 0).sum())
    # type 5: near each vertex of each tetrahedron, tangent to the vertex sphere and its 3 edge spheres
    if 5 in types:
        corner_edges = np.array([[0, 1, 2], [0, 3, 4], [1, 3, 5], [2, 4, 5]])   # edges at local vertex 0..3
        vs = vertex_sphere[tets]                       # (K, 4)
        es = edge_sphere[tet_edges][:, corner_edges]   # (K, 4, 3)
        quad = np.concatenate([vs[..., None], es], axis=2).reshape(-1, 4)
        ok = np.all(quad >= 0, axis=1)
        c, r = tangent_to_four(asm.c[quad[ok]], asm.r[quad[ok]])
        inside = _inside_tets(c, nodes[np.repeat(tets, 4, axis=0)[ok]])
        r = np.where(inside, r, np.nan)
        counts[5] = int((asm.add(c, r, 5, clamp=False) >= 0).sum())
    # type 6: leftover voids
    counts[6] = 0
    if 6 in types:
        rng = np.random.default_rng(seed)
        for _ in range(densify):
            before = len(asm.r)
            if voids == "delaunay":   # tangent to the four spheres of each Delaunay tetrahedron
                simplices = Delaunay(asm.c).simplices
                c, r = tangent_to_four(asm.c[simplices], asm.r[simplices])
            else:
                c, r = _void_spheres(asm, nodes[tets], rng)
            added = int((asm.add(c, r, 6, clamp=False) >= 0).sum())
            counts[6] += added
            if added < 0.005 * before:   # the voids left are too small for R_min
                break
    if grow:
        asm.r = _grow(asm.c, asm.r, r_max, mesh.domain, grow)
    return Packing(asm.c, asm.r, asm.t, mesh.domain, time.perf_counter() - t0, counts)


def _void_spheres(asm: _Assembly, tet_points: np.ndarray, rng, per_tet: int = 4, iterations: int = 2,
                  neighbours: int = 8):
    """Void spheres found locally: from random points of every tetrahedron, the sphere tangent to
    the four nearest sphere surfaces (the Delaunay construction without a global triangulation),
    re-centred ``iterations`` times on the four spheres nearest to the last solution."""
    k = len(tet_points)
    bary = rng.dirichlet(np.ones(4), size=(k, per_tet))
    x = np.einsum("kmv,kvd->kmd", bary, tet_points).reshape(-1, 3)
    r = np.full(len(x), np.nan)
    for it in range(iterations):
        dist, near = asm.tree.query(x, k=neighbours, workers=-1)
        order = np.argsort(dist - asm.r[near], axis=1)[:, :4]      # the four nearest surfaces
        near = np.take_along_axis(near, order, axis=1)
        xc, rc = tangent_to_four(asm.c[near], asm.r[near])
        moved = np.isfinite(rc) & np.all((xc >= asm.domain.lo) & (xc <= asm.domain.hi), axis=1)
        x, r = xc[moved], rc[moved]
        if it + 1 < iterations:
            # points that fell into the same void are followed once
            q = np.round((x - asm.domain.lo) / (0.25 * asm.r_min)).astype(np.int64) & 0x1FFFFF
            _, first = np.unique(q[:, 0] << 42 | q[:, 1] << 21 | q[:, 2], return_index=True)
            x, r = x[first], r[first]
    inside = asm.domain.wall_gap(x, np.zeros(len(x))) > 0
    dist, near = asm.tree.query(x, k=1, workers=-1)
    r = np.minimum(r, dist - asm.r[near])   # never past the nearest sphere
    return x, np.where(inside & (r > 0), r, np.nan)


def _grow(c: np.ndarray, r: np.ndarray, r_max: float, domain, passes: int, k: int = 16) -> np.ndarray:
    """Densification: each sphere grows by half its smallest gap (to neighbours and walls), up to R_max.

    Half gaps grown at once can never make two spheres overlap.
    """
    tree = cKDTree(c)
    k = min(k, len(r))
    dist, near = tree.query(c, k=k, workers=-1)
    dist, near = dist[:, 1:], near[:, 1:]
    r = r.copy()
    for _ in range(passes):
        gap = np.min(dist - r[:, None] - r[near], axis=1)
        gap = np.minimum(gap, 2.0 * domain.wall_gap(c, r))
        r = np.minimum(r + 0.5 * np.maximum(gap, 0.0), r_max)
    return r


def _face_edges(faces: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Indices of the three edges of each triangle."""
    key = edges[:, 0] * (edges.max() + 1) + edges[:, 1]
    order = np.argsort(key)
    out = []
    for a, b in ((0, 1), (0, 2), (1, 2)):
        k = faces[:, a] * (edges.max() + 1) + faces[:, b]
        out.append(order[np.searchsorted(key[order], k)])
    return np.stack(out, axis=1)


def _inside_tets(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Whether each point x (K,3) lies in its tetrahedron p (K,4,3) (barycentric coordinates >= 0)."""
    T = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]], axis=2)
    ok = np.abs(np.linalg.det(T)) > 0
    T = np.where(ok[:, None, None], T, np.eye(3))
    lam = np.linalg.solve(T, (np.nan_to_num(x) - p[:, 0])[..., None])[..., 0]
    return ok & np.all(lam >= -1e-9, axis=1) & (lam.sum(axis=1) <= 1 + 1e-9)
