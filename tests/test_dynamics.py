"""Energy and momentum of an undamped lattice, the time-step rule and the divergence guard."""
import numpy as np
import pytest
import warp as wp

import dem_warp as dw
from helpers import R
from dem_warp.specimen.packings import fcc_lattice
from dem_warp.kernels.energy import energy_kernels


def lattice_sim(cells=(3, 3, 3), seed=0, **kw):
    centers, radii = fcc_lattice(cells, 2.0 * np.sqrt(2.0) * R)
    model = dw.Model.from_spheres(centers, radii, interaction_radius=1.01, compactness=0.74)
    sim = dw.Simulator(model, contacts=False, damping=0.0, **kw)
    rng = np.random.default_rng(seed)
    n = model.n_spheres
    # velocities of a strain of ~1e-5 per characteristic period: elastic, far from rupture
    speed = 1e-5 * R / sim.dt_critical
    sim.state.v.assign((rng.normal(size=(n, 3)) * speed).astype(np.float32))
    sim.state.w.assign((rng.normal(size=(n, 3)) * speed / R).astype(np.float32))
    return sim


def momenta(sim):
    m, s = sim.model, sim.state
    out = wp.zeros((2, 3), dtype=wp.float64, device=sim.device)
    wp.launch(energy_kernels(m.real).momentum, m.n_spheres, inputs=[m.mass, m.inertia, m.x0, s.u, s.v, s.w, out], device=sim.device)
    return out.numpy()


def test_undamped_lattice_conserves_energy_and_momentum():
    sim = lattice_sim()
    assert sim.solver.safety_factor == 0.5  # the default p
    p0 = momenta(sim)
    energies = []
    sim.run(10_000, on_chunk=lambda s: energies.append(s.mechanical_energy()))
    energies = np.array(energies)
    e_ref = energies.mean()
    # leapfrog: no secular drift (linear trend over the run), only the oscillation of an energy
    # sampled with half-step velocities
    slope = np.polyfit(np.arange(len(energies)), energies, 1)[0]
    drift = abs(slope * len(energies)) / e_ref
    assert drift < 2e-3, drift
    assert np.abs(energies - e_ref).max() / e_ref < 5e-2
    assert np.all(sim.state.link_state.numpy() == 0)
    p1 = momenta(sim)
    m = sim.model.mass.numpy().astype(np.float64)
    v_scale = np.sum(m * np.linalg.norm(sim.state.v.numpy(), axis=1))
    x_scale = np.abs(sim.model.x0.numpy()).max()
    assert np.abs(p1[0] - p0[0]).max() < 1e-5 * v_scale
    assert np.abs(p1[1] - p0[1]).max() < 1e-5 * v_scale * x_scale


@pytest.mark.parametrize("p", [0.5, 1.0])
def test_stable_up_to_p_one(p):
    sim = lattice_sim(safety_factor=p)
    e0 = sim.mechanical_energy()
    energies = []
    sim.run(5000, on_chunk=lambda s: energies.append(s.mechanical_energy()))
    # bounded: only the O((omega dt)^2) error of the half-step energy estimate, no growth
    assert max(energies) < 1.5 * e0
    assert np.mean(energies[-20:]) < 1.2 * np.mean(energies[:20])


def test_time_step_above_the_limit_is_caught():
    sim0 = lattice_sim()
    sim = lattice_sim(time_step=3.0 * sim0.dt_critical)
    with pytest.raises(dw.DivergenceError) as err:
        sim.run(5000)
    msg = str(err.value)
    assert "time step too large" in msg and "3.00 x the critical" in msg and "p <= 1" in msg


@pytest.mark.parametrize("p", [0.0, -0.1, 1.5])
def test_safety_factor_outside_range_is_refused(p):
    centers, radii = fcc_lattice((1, 1, 1), 2.0 * np.sqrt(2.0) * R)
    model = dw.Model.from_spheres(centers, radii, interaction_radius=1.01)
    with pytest.raises(ValueError, match=r"safety factor p = .* must be in \(0, 1\]"):
        dw.Simulator(model, safety_factor=p)


@pytest.mark.parametrize("link_kernel", ["per_sphere", "per_link_gather"])
def test_critical_time_step_of_a_pair(link_kernel):
    """Two spheres, one link along x: sqrt(m / K_n) is the smallest of the six directions (with
    atomics at the b end, or a thread per link and a gather)."""
    centers = np.array([[0.0, 0, 0], [2 * R, 0, 0]])
    model = dw.Model.from_spheres(centers, np.array([R, R]), interaction_radius=1.01, sort=False,
                                  compactness=0.5)
    sim = dw.Simulator(model, contacts=False, link_kernel=link_kernel)
    m = dw.MORTAR.density / 0.5 * 4 / 3 * np.pi * R ** 3
    k_n, k_s = float(model.links.k_n.numpy()[0]), float(model.links.k_s.numpy()[0])
    inertia = 0.4 * m * R ** 2
    expected = min(np.sqrt(m / k_n), np.sqrt(m / k_s), np.sqrt(inertia / (k_s * R ** 2)))
    assert sim.dt_critical == pytest.approx(expected, rel=1e-5)
    assert sim.dt == pytest.approx(0.5 * expected, rel=1e-5)


@pytest.mark.parametrize("link_kernel", ["per_sphere", "per_link_gather"])
def test_a_revived_contact_is_stiff_only_while_it_touches(link_kernel):
    """A broken link revived as a contact (kernels.links) carries force only while D_ab < D_eq:
    the time step counts it then (the pair's value), and not once it has come apart, when its
    lever arms grow with D_ab and it carries nothing; a broken link never counts."""
    from dem_warp.kernels.constants import BROKEN, CONTACT
    centers = np.array([[0.0, 0, 0], [2 * R, 0, 0]])
    model = dw.Model.from_spheres(centers, np.array([R, R]), interaction_radius=1.01, sort=False,
                                  compactness=0.5)
    sim = dw.Simulator(model, contacts=False, link_kernel=link_kernel)
    pair = sim.dt_critical
    for state, gap, expected in [(CONTACT, -1e-3 * R, pair), (CONTACT, 5.0 * R, float("inf")),
                                 (BROKEN, -1e-3 * R, float("inf"))]:
        sim.state.link_state.assign(np.array([int(state)], dtype=np.int32))
        sim.state.u.assign(np.array([[0.0, 0, 0], [gap, 0, 0]], dtype=np.float32))
        got = sim.critical_time_step()
        assert got == pytest.approx(expected, rel=1e-3), (int(state), gap)
