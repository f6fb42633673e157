"""Tetrahedral meshes and Jerier's geometric packing (MODEL.md §2)."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from dem_warp.specimen.jerier import jerier_packing, tangent_to_four, tangent_to_three_in_plane
from dem_warp.specimen.mesh import Domain, TetMesh, box_mesh, cylinder_mesh, read_mesh

R_MIN, R_MAX = 0.369e-3, 1.108e-3   # thesis radius range, m


def max_overlap(c, r):
    pairs = cKDTree(c).query_pairs(2 * r.max(), output_type="ndarray")
    over = r[pairs[:, 0]] + r[pairs[:, 1]] - np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
    return np.max(over / np.minimum(r[pairs[:, 0]], r[pairs[:, 1]]))


def test_tangent_sphere_solvers():
    rng = np.random.default_rng(0)
    c = rng.normal(size=(200, 4, 3))
    r = rng.uniform(0.1, 0.3, (200, 4))
    x, rad = tangent_to_four(c, r)
    ok = np.isfinite(rad)
    assert ok.mean() > 0.5
    np.testing.assert_allclose(np.linalg.norm(x[ok, None] - c[ok], axis=2), rad[ok, None] + r[ok], rtol=1e-9)
    x3, r3 = tangent_to_three_in_plane(c[:, :3], r[:, :3])
    ok = np.isfinite(r3)
    np.testing.assert_allclose(np.linalg.norm(x3[ok, None] - c[ok, :3], axis=2), r3[ok, None] + r[ok, :3],
                               rtol=1e-9)
    n = np.cross(c[ok, 1] - c[ok, 0], c[ok, 2] - c[ok, 0])
    assert np.abs(np.einsum("ij,ij->i", x3[ok] - c[ok, 0], n)).max() < 1e-9 * np.abs(n).max()


def test_regular_tetrahedron_gives_one_sphere_per_entity():
    L = 6e-3
    nodes = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float) * L / np.sqrt(8.0)
    mesh = TetMesh(nodes, np.array([[0, 1, 2, 3]]), Domain("box", nodes.min(0) - L, nodes.max(0) + L))
    p = jerier_packing(mesh, 0.05 * L, 0.2 * L, k1=6.0, types=(1, 2, 3, 4), grow=0)
    assert p.counts == {1: 6, 2: 4, 3: 4, 4: 1, 6: 0}
    r = {t: p.radii[p.sphere_type == t] for t in (1, 2, 3, 4)}
    np.testing.assert_allclose(r[1], L / 6.0)            # edge / k1
    np.testing.assert_allclose(r[2], L / 6.0)            # (edge / 2) / k2, k2 = k1 / 2
    np.testing.assert_allclose(r[3], L / np.sqrt(12.0) - L / 6.0)   # in-plane, tangent to 3 edge spheres
    assert max_overlap(p.centers, p.radii) < 1e-9


@pytest.fixture(scope="module")
def cube_packing():
    mesh = box_mesh(0.015, edge=6.0 * 0.5 * (R_MIN + R_MAX))
    return mesh, jerier_packing(mesh, R_MIN, R_MAX)


def test_cube_packing_is_inside_in_range_and_dense(cube_packing):
    mesh, p = cube_packing
    assert np.all(p.radii >= R_MIN * (1 - 1e-9)) and np.all(p.radii <= R_MAX)
    assert np.all(p.centers - p.radii[:, None] >= -1e-12) and np.all(p.centers + p.radii[:, None] <= 0.015 + 1e-12)
    assert max_overlap(p.centers, p.radii) <= 1e-3 * (1 + 1e-6)
    # boundary spheres are tangent to the walls: each face is touched by many spheres
    touching = np.isclose(p.centers - p.radii[:, None], 0.0, atol=1e-9 * R_MAX)
    assert touching.sum(axis=0).min() > 20
    inner = np.all((p.centers > 0.15 * 0.015) & (p.centers < 0.85 * 0.015), axis=1)
    fraction = np.sum(4 / 3 * np.pi * p.radii[inner] ** 3) / (0.7 * 0.015) ** 3
    assert fraction > 0.58
    assert set(np.unique(p.sphere_type)) == {1, 2, 3, 4, 5, 6}


def test_cylinder_mesh_and_packing_stay_inside():
    mesh = cylinder_mesh(0.012, 0.012, edge=6.0 * 0.5 * (R_MIN + R_MAX))
    p = jerier_packing(mesh, R_MIN, R_MAX, densify=2)
    rho = np.linalg.norm(p.centers[:, :2] - 0.006, axis=1)
    assert np.all(rho + p.radii <= 0.006 + 1e-12)
    assert np.all(p.centers[:, 2] - p.radii >= -1e-12) and np.all(p.centers[:, 2] + p.radii <= 0.012 + 1e-12)


def test_bad_inputs():
    mesh = box_mesh(0.01, edge=4e-3)
    with pytest.raises(ValueError, match="R_min = 0.001 and R_max = 0.0005 must satisfy"):
        jerier_packing(mesh, 1e-3, 0.5e-3)
    with pytest.raises(ValueError, match="cannot fill this mesh"):
        jerier_packing(mesh, 1e-5, 2e-5)
    with pytest.raises(ValueError, match="the mesh has no tetrahedra"):
        TetMesh(np.zeros((4, 3)), np.zeros((0, 4), dtype=int), mesh.domain)
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    with pytest.raises(ValueError, match="degenerate tetrahedra"):
        TetMesh(flat, np.array([[0, 1, 2, 3]]), mesh.domain)


def test_meshio_meshes_are_read_and_checked(tmp_path):
    import meshio
    mesh = box_mesh(0.01, edge=3e-3)
    meshio.write(tmp_path / "m.vtu", meshio.Mesh(mesh.nodes, [("tetra", mesh.tets)]))
    back = read_mesh(tmp_path / "m.vtu")
    assert len(back.tets) == len(mesh.tets) and back.domain.shape == "mesh"
    bad = mesh.tets.copy()
    bad[0, [0, 1]] = bad[0, [1, 0]]   # one inverted element
    meshio.write(tmp_path / "inv.vtu", meshio.Mesh(mesh.nodes, [("tetra", bad)]))
    with pytest.raises(ValueError, match="1 of .* tetrahedra are inverted"):
        read_mesh(tmp_path / "inv.vtu")
    meshio.write(tmp_path / "tri.vtu", meshio.Mesh(mesh.nodes, [("triangle", mesh.tets[:, :3])]))
    with pytest.raises(ValueError, match="the mesh has no tetrahedra"):
        read_mesh(tmp_path / "tri.vtu")
