"""A linked pair and a small lattice moved and rotated as rigid bodies get no spurious force."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import dem_warp as dw
from helpers import ALL_DRIVEN, R, pair_model, set_kinematics
from dem_warp.specimen.packings import fcc_lattice

AXIS = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)


def rigid_motion(sim, angle, steps, translation=np.array([3e-3, -1e-3, 2e-3])):
    """Move every sphere along a rigid rotation about AXIS through the centroid plus a translation.

    As in a leapfrog step, the laws see pose k with the chord velocity that brought pose k-1 to k.
    """
    s, m = sim.state, sim.model
    x_start = m.centers + s.u.numpy().astype(np.float64)
    c = x_start.mean(axis=0)
    u_start = s.u.numpy().astype(np.float64)

    def pose(k):
        rot = Rotation.from_rotvec(AXIS * angle * k / steps)
        return c + rot.apply(x_start - c) + translation * k / steps

    x_prev = pose(0)
    spin = np.tile(AXIS * angle / steps / sim.dt, (m.n_spheres, 1))
    for k in range(1, steps + 1):
        x_next = pose(k)
        set_kinematics(s, u=u_start + (x_next - x_start), v=(x_next - x_prev) / sim.dt, w=spin)
        sim.evaluate_forces()
        x_prev = x_next
    return Rotation.from_rotvec(AXIS * angle)


def test_pair_rotated_keeps_its_forces():
    mat = dw.MORTAR
    model = pair_model(mat)
    sim = dw.Simulator(model, contacts=False, damping=0.0)
    k_n = float(model.links.k_n.numpy()[0])
    u_e = np.pi * R ** 2 * mat.tensile_strength / k_n
    # load the link: stretch 0.5 u_e, then slide b along y and z
    set_kinematics(sim.state, u=[[0, 0, 0], [0.5 * u_e, 0, 0]], v=[[0, 0, 0], [0, 1e-3, 5e-4]])
    sim.chunk = 1
    sim.run(2000)
    set_kinematics(sim.state, v=np.zeros((2, 3)))
    sim.evaluate_forces()
    shear0 = sim.state.link_shear.numpy()[0].astype(np.float64)
    fn0 = float(sim.state.link_f_n.numpy()[0])
    force0 = sim.state.force.numpy().astype(np.float64)
    assert np.linalg.norm(shear0) > 0.1 * abs(fn0)
    rot = rigid_motion(sim, angle=2.0, steps=2000)
    set_kinematics(sim.state, v=np.zeros((2, 3)), w=np.zeros((2, 3)))
    sim.evaluate_forces()
    shear1 = sim.state.link_shear.numpy()[0]
    assert float(sim.state.link_f_n.numpy()[0]) == pytest.approx(fn0, rel=1e-3)
    np.testing.assert_allclose(shear1, rot.apply(shear0), atol=1e-3 * np.linalg.norm(shear0))
    np.testing.assert_allclose(sim.state.force.numpy(), rot.apply(force0), atol=1e-3 * np.abs(force0).max())


def test_lattice_rigid_motion_has_no_spurious_force():
    centers, radii = fcc_lattice((2, 2, 2), 2.0 * np.sqrt(2.0) * R)
    model = dw.Model.from_spheres(centers, radii, interaction_radius=1.01, compactness=0.74)
    model.flags.assign(np.full(model.n_spheres, ALL_DRIVEN, dtype=np.int32))
    sim = dw.Simulator(model, contacts=False, damping=0.0)
    rigid_motion(sim, angle=2.0, steps=2000)
    strength = np.pi * R ** 2 * dw.MORTAR.tensile_strength
    # float32 displacements of a few mm resolve stretches to ~1e-10 m: forces stay far below strength
    assert np.abs(sim.state.link_f_n.numpy()).max() < 1e-3 * strength
    assert np.linalg.norm(sim.state.link_shear.numpy(), axis=1).max() < 1e-3 * strength
    assert np.all(sim.state.link_state.numpy() == 0)
