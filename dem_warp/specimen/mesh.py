"""Tetrahedral meshes of the specimen domain (gmsh), or any tetrahedral mesh read by meshio."""
from __future__ import annotations

import contextlib
import io
import signal
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Domain:
    """Analytic specimen domain: a box [lo, hi] or a z-axis cylinder (centre xy, radius, z range)."""

    shape: str                       # "box", "cylinder" or "mesh"
    lo: np.ndarray                   # domain_min, m
    hi: np.ndarray                   # domain_max, m
    params: dict = field(default_factory=dict)

    def clamp(self, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Move centres inward so each sphere is inside and tangent to any wall it crossed."""
        c = centers.copy()
        r = radii[:, None]
        if self.shape == "box":
            return np.clip(c, self.lo + r, self.hi - r)
        if self.shape == "cylinder":
            axis = np.asarray(self.params["center"])
            xy = c[:, :2] - axis
            rho = np.linalg.norm(xy, axis=1)
            limit = self.params["radius"] - radii
            scale = np.where(rho > limit, np.maximum(limit, 0.0) / np.maximum(rho, 1e-300), 1.0)
            c[:, :2] = axis + xy * scale[:, None]
            c[:, 2] = np.clip(c[:, 2], self.lo[2] + radii, self.hi[2] - radii)
            return c
        return c

    def inside(self, centers: np.ndarray, radii: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """Whether every sphere lies inside the domain (within tol m)."""
        if self.shape == "cylinder":
            rho = np.linalg.norm(centers[:, :2] - np.asarray(self.params["center"]), axis=1)
            ok = rho + radii <= self.params["radius"] + tol
            return ok & (centers[:, 2] - radii >= self.lo[2] - tol) & (centers[:, 2] + radii <= self.hi[2] + tol)
        return np.all((centers - radii[:, None] >= self.lo - tol) & (centers + radii[:, None] <= self.hi + tol), axis=1)

    def wall_gap(self, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Distance from each sphere's surface to the nearest wall (inf for a mesh domain)."""
        if self.shape == "box":
            return np.minimum(centers - self.lo, self.hi - centers).min(axis=1) - radii
        if self.shape == "cylinder":
            rho = np.linalg.norm(centers[:, :2] - np.asarray(self.params["center"]), axis=1)
            axial = np.minimum(centers[:, 2] - self.lo[2], self.hi[2] - centers[:, 2])
            return np.minimum(self.params["radius"] - rho, axial) - radii
        return np.full(len(radii), np.inf)

    def volume(self) -> float:
        if self.shape == "cylinder":
            return float(np.pi * self.params["radius"] ** 2 * (self.hi[2] - self.lo[2]))
        return float(np.prod(self.hi - self.lo))


@dataclass
class TetMesh:
    nodes: np.ndarray        # (M, 3) float64, m
    tets: np.ndarray         # (K, 4) int64
    domain: Domain

    def __post_init__(self):
        check_tets(self.nodes, self.tets)

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Unique edges (E, 2) and, for each tetrahedron, the indices of its six edges (K, 6)."""
        pairs = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
        e = np.sort(self.tets[:, pairs], axis=2).reshape(-1, 2)
        unique, inverse = np.unique(e, axis=0, return_inverse=True)
        return unique, inverse.reshape(-1, 6)

    def faces(self) -> tuple[np.ndarray, np.ndarray]:
        """Unique triangles (F, 3) and, for each tetrahedron, its four faces (K, 4)."""
        tri = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
        f = np.sort(self.tets[:, tri], axis=2).reshape(-1, 3)
        unique, inverse = np.unique(f, axis=0, return_inverse=True)
        return unique, inverse.reshape(-1, 4)

    def mean_edge(self) -> float:
        e, _ = self.edges()
        return float(np.linalg.norm(self.nodes[e[:, 1]] - self.nodes[e[:, 0]], axis=1).mean())


def tet_volumes(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    p = nodes[tets]
    return np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) / 6.0


def check_tets(nodes: np.ndarray, tets: np.ndarray) -> None:
    if tets.ndim != 2 or tets.shape[1] != 4 or len(tets) == 0:
        raise ValueError(f"the mesh has no tetrahedra (cells of shape {tets.shape}); a tetrahedral volume mesh "
                         "is needed.")
    if tets.min() < 0 or tets.max() >= len(nodes):
        raise ValueError(f"tetrahedra refer to node {tets.max()} but the mesh has {len(nodes)} nodes.")
    vol = np.abs(tet_volumes(nodes, tets))
    scale = np.linalg.norm(nodes[tets[:, 1]] - nodes[tets[:, 0]], axis=1) ** 3
    bad = np.flatnonzero(vol <= 1e-9 * scale)
    if len(bad):
        raise ValueError(f"{len(bad)} degenerate tetrahedra (zero volume), first: element {bad[0]} "
                         f"with nodes {tets[bad[0]].tolist()}.")


def orient(nodes: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Tetrahedra with positive volume (inverted ones are reordered)."""
    tets = tets.copy()
    neg = tet_volumes(nodes, tets) < 0
    tets[neg, 0], tets[neg, 1] = tets[neg, 1], tets[neg, 0].copy()
    return tets


class SignalHandlersKept:
    """Puts back the process' signal handlers after a library reset them: gmsh.initialize sets
    SIGTERM, SIGHUP and SIGPIPE to their defaults (measured, gmsh 4.15), which would let a
    SIGTERM kill a run without its checkpoint and a closed pipe kill a command."""

    def __enter__(self):
        self.handlers = {}
        if threading.current_thread() is threading.main_thread():
            for s in signal.valid_signals():
                try:
                    handler = signal.getsignal(s)
                except (OSError, ValueError):
                    continue
                if handler is not None:
                    self.handlers[s] = handler
        return self

    def restore(self) -> None:
        for s, handler in self.handlers.items():
            try:
                signal.signal(s, handler)
            except (OSError, ValueError):   # SIGKILL, SIGSTOP
                pass

    def __exit__(self, *exc):
        self.restore()
        return False


def _gmsh_mesh(build, edge: float) -> tuple[np.ndarray, np.ndarray]:
    import gmsh
    # not interruptible: gmsh would install a SIGINT handler, which fails outside the main thread
    # (a dask worker runs its tasks in a thread)
    with SignalHandlersKept() as kept:
        gmsh.initialize(interruptible=False)
        kept.restore()
        try:
            return _mesh_of(gmsh, build, edge)
        finally:
            gmsh.finalize()


def _mesh_of(gmsh, build, edge: float) -> tuple[np.ndarray, np.ndarray]:
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("specimen")
    build(gmsh.model.occ)
    gmsh.model.occ.synchronize()
    gmsh.option.setNumber("Mesh.MeshSizeMin", edge)
    gmsh.option.setNumber("Mesh.MeshSizeMax", edge)
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    gmsh.model.mesh.generate(3)
    tags, coords, _ = gmsh.model.mesh.getNodes()
    nodes = coords.reshape(-1, 3)
    index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    types, _, conn = gmsh.model.mesh.getElements(3)
    tet = [c for t, c in zip(types, conn) if t == 4]
    if not tet:
        raise ValueError("gmsh produced no tetrahedra.")
    tets = index[np.concatenate(tet).astype(np.int64)].reshape(-1, 4)
    used = np.unique(tets)
    remap = np.full(len(nodes), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return nodes[used], remap[tets]


def box_mesh(size=(0.025, 0.025, 0.025), edge: float = 3e-3, origin=(0.0, 0.0, 0.0)) -> TetMesh:
    """Tetrahedral mesh of a box (default the thesis' 2.5 cm cube), target edge length ``edge`` (m)."""
    size = np.broadcast_to(np.asarray(size, dtype=float), (3,)).copy()
    origin = np.asarray(origin, dtype=float)
    if np.any(size <= 0) or edge <= 0:
        raise ValueError(f"box size {size.tolist()} and edge {edge} must be positive (m).")
    nodes, tets = _gmsh_mesh(lambda occ: occ.addBox(*origin, *size), edge)
    return TetMesh(nodes, orient(nodes, tets), Domain("box", origin, origin + size, {"size": size.tolist()}))


def cylinder_mesh(diameter: float = 0.07, height: float = 0.14, edge: float = 3e-3) -> TetMesh:
    """Tetrahedral mesh of a z-axis cylinder (default the 7 cm x 14 cm specimen), base at z = 0."""
    if diameter <= 0 or height <= 0 or edge <= 0:
        raise ValueError(f"cylinder diameter {diameter}, height {height} and edge {edge} must be positive (m).")
    r = 0.5 * diameter
    nodes, tets = _gmsh_mesh(lambda occ: occ.addCylinder(r, r, 0.0, 0.0, 0.0, height, r), edge)
    dom = Domain("cylinder", np.array([0.0, 0.0, 0.0]), np.array([diameter, diameter, height]),
                 {"center": [r, r], "radius": r, "height": height})
    return TetMesh(nodes, orient(nodes, tets), dom)


def read_mesh(path: str | Path) -> TetMesh:
    """Any tetrahedral mesh meshio reads (.msh, .vtu, .mesh, ...); its domain is its bounding box."""
    import meshio
    if not Path(path).is_file():
        raise FileNotFoundError(f"mesh file {path} does not exist.")
    said = io.StringIO()
    try:        # meshio prints its complaints, and exits when no reader of the suffix can read it
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            m = meshio.read(path)
    except (meshio.ReadError, OSError, ValueError, KeyError, IndexError, SystemExit) as err:
        why = " ".join(said.getvalue().split()) or f"{type(err).__name__}: {err}"
        raise ValueError(f"{path} cannot be read as a mesh ({why}): give a tetrahedral "
                         "mesh in a format meshio reads (.msh, .vtu, .mesh...).") from err
    tets = [c.data for c in m.cells if c.type == "tetra"]
    if not tets:
        raise ValueError(f"{path}: the mesh has no tetrahedra (cell types: {[c.type for c in m.cells]}).")
    nodes = np.asarray(m.points, dtype=float)
    if nodes.shape[1] != 3:
        raise ValueError(f"{path}: points have {nodes.shape[1]} coordinates, a volume mesh needs 3.")
    tets = np.concatenate(tets).astype(np.int64)
    check_tets(nodes, tets)
    vol = tet_volumes(nodes, tets)
    inverted = np.flatnonzero(vol < 0)
    if 0 < len(inverted) < len(tets):
        raise ValueError(f"{path}: {len(inverted)} of {len(tets)} tetrahedra are inverted (negative volume), "
                         f"first: element {inverted[0]} with nodes {tets[inverted[0]].tolist()}; the mesh mixes "
                         "orientations.")
    return TetMesh(nodes, orient(nodes, tets), Domain("mesh", nodes.min(axis=0), nodes.max(axis=0)))
