"""The Verlet skin test that decides when the contact rows are rebuilt (dem_warp.core.simulator).

A fast load moves spheres far, but mostly as an affine field, which closes the gap between near
spheres by little (|A| times their distance); the test bounds the motion that the fitted affine
field leaves plus what the field itself does over a pair's distance, and these tests hold it to
what it claims: no pair outside
the rows reaches contact while it says no rebuild is needed, and it says so for motions the
plain max |u| test would rebuild for.
"""
import numpy as np
import pytest

import dem_warp as dw
from helpers import NoCurve
from dem_warp.output.checkpoint import restore_checkpoint, save_checkpoint
from dem_warp.specimen.packings import random_packing

SIDE = 0.01
SKIN = 0.2     # x R_min: the motions below are sized against it


def unlinked_model():
    centers, radii = random_packing(500, SIDE, polydispersity=0.5, seed=5)
    # lambda below 1: no links, so every near pair is a contact candidate
    return dw.Model.from_spheres(centers, radii, interaction_radius=0.9, precision="float64")


def rows(sim):
    """The candidate pairs (a, b) held in the contact rows."""
    other, count = sim.state.contact_other.numpy(), sim.state.contact_count.numpy()
    cap = sim.state.contact_capacity
    return {(a, int(other[a * cap + k])) for a in range(len(count)) for k in range(count[a])}


def touching_outside_rows(sim):
    """Pairs now within lambda_c (R_a + R_b) that the rows do not hold (brute force)."""
    m = sim.model
    x = m.centers + sim.state.u.numpy()
    r = m.radii
    d = np.linalg.norm(x[:, None] - x[None], axis=-1) - sim.options.physics.contact_interaction_radius * (r[:, None] + r[None])
    a, b = np.nonzero(np.triu(d < 0.0, 1))
    return set(zip(a.tolist(), b.tolist())) - rows(sim)


def impose(sim, strain, translation, noise, seed=0):
    """u = translation + strain * x + a random field of largest length ``noise``."""
    m = sim.model
    x = m.centers - m.centers.mean(axis=0)
    rng = np.random.default_rng(seed)
    r = rng.normal(size=x.shape)
    r *= noise / np.linalg.norm(r, axis=1).max()
    sim.state.u.assign(translation + x @ np.asarray(strain).T + r)


@pytest.fixture
def sim():
    return dw.Simulator(unlinked_model(), contacts=True, time_step=1e-9, skin=SKIN)


def test_an_affine_motion_far_beyond_the_skin_needs_no_rebuild(sim):
    skin = sim.skin
    strain = np.diag([-0.02, 0.01, 0.01])
    impose(sim, strain, translation=np.array([10.0, -4.0, 3.0]) * skin, noise=0.1 * skin)
    measure = sim.contact_rows.affine_skin_measure()
    assert np.abs(sim.state.u.numpy()).max() > 10.0 * skin       # the plain test would rebuild
    assert measure < 0.5 * skin                                    # this one need not
    # and rightly: no pair outside the rows has come into contact
    assert touching_outside_rows(sim) == set()
    # the measure is at least the noise it cannot fit, plus the strain over a pair
    assert measure >= 0.1 * skin * 0.9


def test_a_strain_that_closes_gaps_asks_for_a_rebuild(sim):
    """20 % compression closes gaps wider than the skin: the bound's |A| term must see it."""
    skin = sim.skin
    impose(sim, -0.2 * np.eye(3), translation=np.zeros(3), noise=0.0)
    assert touching_outside_rows(sim) != set()     # contacts the rows miss: a rebuild is due
    assert sim.contact_rows.affine_skin_measure() >= 0.5 * skin


def thrown_and_squeezed(mode="fitted"):
    model = unlinked_model()
    sim = dw.Simulator(model, contacts=True, time_step=2e-9, damping=0.0, chunk=20, skin=SKIN)
    x = model.centers - model.centers.mean(axis=0)
    sim.state.v.assign(np.array([300.0, 0.0, 100.0]) - 1.6e5 * x)
    if mode == "plain":
        sim.contact_rows.affine_skin_measure = lambda moments=None, read=None: float("inf")
    return sim


def test_a_fast_load_rebuilds_less_and_runs_the_same():
    """An unlinked assembly thrown sideways while it is squeezed by 25 % (hundreds of contacts
    form): the same run, to float64 round-off, as one rebuilt after every chunk, with fewer
    rebuilds than the plain max |u| test makes."""
    def go(mode):
        sim = thrown_and_squeezed(mode)
        every = (lambda s: setattr(s.contact_rows, "need_rebuild", True)) if mode == "every chunk" else None
        sim.run(800, on_chunk=every)
        return sim

    fitted, plain, every = go("fitted"), go("plain"), go("every chunk")
    assert np.abs(every.state.u.numpy()).max() > 20.0 * every.skin
    assert every.rebuilds == 40 and fitted.rebuilds < plain.rebuilds / 4
    u_ref = every.state.u.numpy()
    for sim in (fitted, plain):
        assert np.abs(sim.state.u.numpy() - u_ref).max() < 1e-9 * np.abs(u_ref).max()
        assert touching_outside_rows(sim) == set()
    m = every.model
    x = m.centers + u_ref
    gap = np.linalg.norm(x[:, None] - x[None], axis=-1) - (m.radii[:, None] + m.radii[None])
    assert np.triu(gap < 0.0, 1).sum() > 100        # contacts did form


def test_a_resumed_run_takes_the_same_rebuilds(tmp_path):
    """A checkpoint carries what the skin test needs (the positions of the last rebuild, the
    last fit): a run resumed halfway is the same run, bit for bit, with the same rebuilds."""
    whole = thrown_and_squeezed()
    whole.run(800)
    first = thrown_and_squeezed()
    first.run(400)
    save_checkpoint(tmp_path / "c.h5", first, NoCurve(), "scene")
    second = thrown_and_squeezed()
    restore_checkpoint(tmp_path / "c.h5", second, NoCurve(), "scene")
    assert first.rebuilds > 1 and second.contact_rows.state_dict() == first.contact_rows.state_dict()
    assert second.contact_rows.affine_skin_measure() == first.contact_rows.affine_skin_measure()
    second.run(400)
    assert second.rebuilds == whole.rebuilds
    assert np.array_equal(second.state.u.numpy(), whole.state.u.numpy())


def test_the_chunk_shortens_under_fast_motion_and_grows_back(tmp_path):
    """Random velocities that move spheres 0.4 skin per chunk halve the chunk; once they stop,
    the chunk returns to the one asked for; a checkpoint in between carries both."""
    model = unlinked_model()
    sim = dw.Simulator(model, contacts=True, time_step=2e-9, damping=0.0, chunk=20, skin=SKIN)
    v = np.random.default_rng(1).normal(size=(model.n_spheres, 3))
    sim.state.v.assign(0.4 * sim.skin / (20 * sim.dt) * v / np.linalg.norm(v, axis=1).max())
    sim.run(200)
    assert sim.chunk == 10
    save_checkpoint(tmp_path / "c.h5", sim, NoCurve(), "scene")
    resumed = dw.Simulator(unlinked_model(), contacts=True, time_step=2e-9, damping=0.0, chunk=20, skin=SKIN)
    restore_checkpoint(tmp_path / "c.h5", resumed, NoCurve(), "scene")
    for s in (sim, resumed):
        assert s.chunk == 10
        s.state.v.zero_()
        s.state.w.zero_()
        chunks = []
        s.run(200, on_chunk=lambda s: chunks.append(s.chunk))
        assert chunks[:3] == [10, 10, 20] and s.chunk == 20
    # asking for a chunk sets the one it grows back to
    sim.chunk = 5
    sim.run(100)
    assert sim.chunk == 5
