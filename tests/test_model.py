"""Model building: links per sphere, precision of link strains, determinism, bad input."""
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.kernels.precision import numpy_of
from dem_warp.scene.materials import PACKING_MICRO_MACRO, THESIS_MICRO_MACRO
from helpers import NoCurve, R
from dem_warp.specimen.packings import fcc_lattice, random_packing

SIDE = 0.025  # the thesis' 2.5 cm cube


@pytest.fixture(scope="module")
def cube():
    centers, radii = random_packing(1500, SIDE, polydispersity=0.5, seed=3)
    return centers, radii


def test_lambda_search_reaches_twelve_links_per_sphere(cube):
    centers, radii = cube
    model = dw.Model.from_spheres(centers, radii)
    assert abs(model.links_per_sphere - 12.0) <= 0.1
    assert 2.0 * model.links.count / model.n_spheres == pytest.approx(model.links_per_sphere)
    # every pair within lambda (R_a + R_b) is linked, and no other (brute force, float64)
    a, b = model.link_pairs()
    c, r = model.centers, model.radii
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) / (r[:, None] + r[None])
    iu = np.triu_indices(len(r), 1)
    expected = set(zip(*[x[d[iu] <= model.interaction_radius] for x in iu]))
    assert set(zip(a.tolist(), b.tolist())) == expected
    other = dw.Model.from_spheres(centers, radii, links_per_sphere=8.0)
    assert abs(other.links_per_sphere - 8.0) <= 0.1 and other.interaction_radius < model.interaction_radius


def test_float32_link_strains_match_float64_at_1e_minus_6(cube):
    centers, radii = cube
    centers = centers + 0.1  # a specimen away from the origin, as in a real mesh (m)
    model = dw.Model.from_spheres(centers, radii)
    sim = dw.Simulator(model, contacts=False)
    strain = 1e-6 * np.array([[1.0, 0.3, -0.2], [0.3, -0.5, 0.4], [-0.2, 0.4, 0.8]])
    u = (model.centers - model.centers.mean(axis=0)) @ strain.T
    sim.state.u.assign(u.astype(np.float32))
    a, b = model.link_pairs()
    d0 = model.centers[b] - model.centers[a]
    ref = (np.linalg.norm(d0 + u[b] - u[a], axis=1) - np.linalg.norm(d0, axis=1)) / np.linalg.norm(d0, axis=1)
    got = sim.link_strains()
    assert np.linalg.norm(got - ref) / np.linalg.norm(ref) < 1e-3
    assert np.abs(got - ref).max() < 1e-3 * 1e-6
    # what the design avoids: float32 absolute positions lose these strains
    x32 = (model.centers + u).astype(np.float32)
    naive = (np.linalg.norm(x32[b] - x32[a], axis=1) - np.linalg.norm(d0, axis=1).astype(np.float32)) / \
        np.linalg.norm(d0, axis=1)
    assert np.linalg.norm(naive - ref) / np.linalg.norm(ref) > 1e-2


def run_scene(cube):
    centers, radii = cube
    model = dw.Model.from_spheres(centers[:400], radii[:400], links_per_sphere=4.0)
    sim = dw.Simulator(model, damping=0.1, contacts=True)
    rng = np.random.default_rng(5)
    x = model.centers - model.centers.mean(axis=0)
    v = -2000.0 * x + rng.normal(size=x.shape) * 2.0  # implode the specimen: breaks links, makes contacts
    sim.state.v.assign(v.astype(np.float32))
    sim.run(600)
    return sim.state.arrays()


def test_cpu_runs_are_bit_for_bit_identical(cube):
    first, second = run_scene(cube), run_scene(cube)
    assert first.keys() == second.keys()
    for key in first:
        assert np.array_equal(first[key], second[key]), key
    assert (first["link_state"] > 0).any()  # the scene broke links
    assert first["contact_count"].sum() > 0  # and has contact candidates


def test_contact_capacity_overflow_stops_with_a_clear_error():
    # touching, but not linked; a skin of 0.2 R_min holds the 12 nearest neighbours only
    centers, radii = fcc_lattice((3, 3, 3), 2.0 * np.sqrt(2.0) * R)
    model = dw.Model.from_spheres(centers, radii, interaction_radius=0.9)
    assert model.links.count == 0
    with pytest.raises(dw.ContactCapacityError, match=r"has 9 contact candidates but contact_capacity is 2 .*"
                                                      r"max_contact_capacity = 8 .* contact_capacity >= 12"):
        dw.Simulator(model, contact_capacity=2, max_contact_capacity=8, contacts=True, time_step=1e-8, skin=0.2)
    sim = dw.Simulator(model, contact_capacity=9, contacts=True, time_step=1e-8, skin=0.2)
    assert sim.state.contact_count.numpy().max() == 9


def test_contact_rows_widen_when_a_rebuild_needs_more_slots(tmp_path):
    """An unlinked assembly squeezed by 25 %: rows of one slot widen as contacts form, and the
    run is the one with 64 slots from the start, bit for bit (the widened rows kept their shear);
    a checkpoint of it resumes into a fresh run with one slot."""
    from dem_warp.output.checkpoint import restore_checkpoint, save_checkpoint
    from dem_warp.specimen.packings import random_packing

    centers, radii = random_packing(500, 0.01, polydispersity=0.5, seed=5)
    model = dw.Model.from_spheres(centers, radii, interaction_radius=0.9, precision="float64")
    x = model.centers - model.centers.mean(axis=0)

    def squeezed(capacity):
        sim = dw.Simulator(model, contact_capacity=capacity, contacts=True, time_step=2e-9, damping=0.0, chunk=20,
                           skin=0.2)
        sim.state.v.assign(-1.6e5 * x)
        return sim

    narrow, wide = squeezed(1), squeezed(64)
    widths = []
    narrow.run(800, on_chunk=lambda s: widths.append(s.state.contact_capacity))
    wide.run(800)
    assert len(set(widths)) >= 3 and narrow.state.contact_capacity < 64      # widened twice or more, mid-run
    assert np.array_equal(narrow.state.u.numpy(), wide.state.u.numpy())
    n, k = model.n_spheres, narrow.state.contact_capacity
    shear = wide.state.contact_shear.numpy().reshape(n, 64, 3)
    assert np.abs(shear).max() > 0.0
    assert np.array_equal(narrow.state.contact_shear.numpy().reshape(n, k, 3), shear[:, :k])

    save_checkpoint(tmp_path / "c.h5", narrow, NoCurve(), "scene")
    resumed = squeezed(1)
    restore_checkpoint(tmp_path / "c.h5", resumed, NoCurve(), "scene")
    assert resumed.state.contact_capacity == k
    for sim in (narrow, resumed, wide):
        sim.run(200)
    assert np.array_equal(resumed.state.u.numpy(), wide.state.u.numpy())
    assert np.array_equal(narrow.state.u.numpy(), wide.state.u.numpy())
    # and into a run with wider rows than the checkpoint's: the run's width is kept
    save_checkpoint(tmp_path / "c.h5", narrow, NoCurve(), "scene")
    wider = squeezed(64)
    restore_checkpoint(tmp_path / "c.h5", wider, NoCurve(), "scene")
    assert wider.state.contact_capacity == 64
    for sim in (wider, wide):
        sim.run(200)
    assert np.array_equal(wider.state.u.numpy(), wide.state.u.numpy())


@pytest.mark.parametrize("radii, message", [
    ([R, 0.0], "radius of sphere 1 is 0.0"),
    ([R, -R], "radius of sphere 1 is"),
    ([R], "radii must have shape"),
])
def test_bad_radii(radii, message):
    with pytest.raises(ValueError, match=message):
        dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0]]), np.array(radii))


def test_coincident_centres():
    with pytest.raises(ValueError, match=r"coincident sphere centres: spheres 1 and 2 are both at"):
        dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0], [2 * R, 0, 0]]), np.full(3, R),
                              interaction_radius=1.1)
    # nearly coincident (1e-9 m apart): caught by the pair search
    with pytest.raises(ValueError, match="coincident sphere centres: two spheres are closer than"):
        dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0], [2 * R + 1e-9, 0, 0]]), np.full(3, R),
                              interaction_radius=1.1)


def test_poisson_above_one_over_alpha():
    with pytest.raises(ValueError, match=r"nu = 0.3 exceeds 1/alpha = 0.2703"):
        dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0]]), np.full(2, R),
                              [dw.MORTAR.with_(poisson=0.3)], interaction_radius=1.1, micro_macro=THESIS_MICRO_MACRO)
    with pytest.raises(ValueError, match=r"nu = 0.36 exceeds 1/alpha = 0.3509"):     # the packings' constants
        dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0]]), np.full(2, R),
                              [dw.MORTAR.with_(poisson=0.36)], interaction_radius=1.1, micro_macro=PACKING_MICRO_MACRO)


def test_mismatched_phase_and_shapes():
    with pytest.raises(ValueError, match="centers must have shape"):
        dw.Model.from_spheres(np.zeros((2, 2)), np.full(2, R))
    with pytest.raises(ValueError, match="phase must have shape"):
        dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0]]), np.full(2, R), phase=[0, 0, 0])
    with pytest.raises(ValueError, match=r"phase indices must be in \[0, 0\]"):
        dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0]]), np.full(2, R), phase=[0, 1])


def test_bad_run_parameters():
    model = dw.Model.from_spheres(np.array([[0, 0, 0], [2 * R, 0, 0]]), np.full(2, R), interaction_radius=1.1)
    with pytest.raises(ValueError, match="contact_capacity = 0"):
        dw.Simulator(model, contact_capacity=0)
    with pytest.raises(ValueError, match="local damping = 1.0"):
        dw.Simulator(model, damping=1.0)
    with pytest.raises(ValueError, match="time_step = -1"):
        dw.Simulator(model, time_step=-1.0)


def test_link_kernels_agree(cube):
    """The per-sphere link kernels (atomics at the b ends, or their shares gathered) and the
    per-link one with gathered shares compute the same law as the per-link one (only the order
    of the force sums differs): elastic scene (no rupture) to round-off, breaking scene in its
    damage.
    Twelve links per sphere: with four, a hundred spheres hang on one link and spin freely, and
    their motion amplifies round-off far past it (5e-4 of the largest u for a 1e-8 change of dt)."""
    centers, radii = cube
    model = dw.Model.from_spheres(centers[:400], radii[:400], links_per_sphere=12.0)
    x = model.centers - model.centers.mean(axis=0)
    for rate, elastic in ((-1e-5 / 300, True), (-1e-1 / 300, False)):
        out = []
        for kernel in ("per_link", "per_sphere", "gather", "per_link_gather"):
            sim = dw.Simulator(model, dw.State(model), damping=0.1, link_kernel=kernel)
            sim.state.v.assign((rate / sim.dt * x).astype(np.float32))
            sim.run(300)
            out.append(sim.state.arrays())
        for other in out[1:]:
            if elastic:
                assert not (out[0]["link_state"] >= 2).any()
                for key in ("u", "v", "w", "force", "torque", "link_shear", "link_f_n"):
                    scale = np.abs(out[0][key]).max()
                    assert np.abs(out[0][key].astype(np.float64) - other[key]).max() <= 1e-4 * scale, key
            else:
                broken = [np.count_nonzero(o["link_state"] >= 2) for o in (out[0], other)]
                assert broken[0] > 0.1 * model.links.count
                assert abs(broken[0] - broken[1]) <= 0.02 * broken[0]


@pytest.mark.parametrize("precision, tol", [("float32", 2e-6), ("float64", 1e-13)])
def test_the_gathered_critical_time_step_is_the_per_sphere_one(cube, precision, tol):
    """A thread per link and a gather (no atomics) give each sphere the stiffness the per-sphere
    kernel gives it, to round-off, and so the same critical time step, on a squeezed cube with
    broken links and touching contacts; compaction scales K_n the same way in both."""
    from dem_warp.scene.materials import Compaction
    centers, radii = cube
    model = dw.Model.from_spheres(centers[:600], radii[:600], links_per_sphere=12.0, precision=precision)
    x = model.centers - model.centers.mean(axis=0)
    sim = dw.Simulator(model, dw.State(model, compaction=True), damping=0.1)
    sim.state.v.assign((-0.1 / 300 / sim.dt * x).astype(numpy_of(model.real)))
    sim.run(300)
    assert np.count_nonzero(sim.state.link_state.numpy() >= 2) > 0.1 * model.links.count
    assert int(sim.state.contact_count.numpy().sum()) > 0
    k_t = {}
    for compaction in (None, Compaction()):
        sims = [dw.Simulator(model, sim.state, link_kernel=kernel, compaction=compaction)
                for kernel in ("per_sphere", "per_link_gather")]
        dts = [one.critical_time_step() for one in sims]
        assert dts[1] == pytest.approx(dts[0], rel=tol, abs=0)
        (kt, kr), (kt_g, kr_g) = ([a.numpy().astype(np.float64) for a in (one.estimate.k_t,
                                                                           one.estimate.k_r)]
                                  for one in sims)
        np.testing.assert_allclose(kt_g, kt, rtol=tol, atol=tol * np.abs(kt).max())
        np.testing.assert_allclose(kr_g, kr, rtol=tol, atol=tol * np.abs(kr).max())
        k_t[compaction is None] = kt
    assert k_t[False].sum() > 1.5 * k_t[True].sum()        # compaction's stiffer tangent was counted


def test_a_specimen_too_large_for_the_gpu_is_refused_before_allocation():
    from types import SimpleNamespace
    from dem_warp.core.memory import check_device_memory, device_bytes_per_sphere
    # the layout's Model + State + links part is what throughput.py measured on the GPU (822 B,
    # per-sphere kernel, 16 slots), plus the break step of each link added since (int32, 6 links
    # per sphere) and the per-sphere time step, step clock and scene base (4 B each) of batches;
    # the per-link gather adds its shares, 40 B per link
    search = 12 + 8 + 4 + 16 * 16
    assert device_bytes_per_sphere(12.0, 16, link_kernel="per_sphere") - search == pytest.approx(822 + 6 * 4 + 12,
                                                                                                   abs=5)
    assert device_bytes_per_sphere(12.0, 16) - device_bytes_per_sphere(12.0, 16, link_kernel="per_sphere") == 6 * 40
    gpu = SimpleNamespace(is_cuda=True, alias="cuda:0", free_memory=8 * 2**30, total_memory=80 * 2**30)
    check_device_memory(5_000_000, gpu)                         # ~6.4 GiB fits in 8 GiB free
    with pytest.raises(MemoryError, match=r"20,000,000 spheres need about .* GiB on cuda:0 .* 8.0 GiB are free"):
        check_device_memory(20_000_000, gpu)
    check_device_memory(10**9, SimpleNamespace(is_cuda=False))   # host memory is not checked here


def test_auto_link_kernel_is_the_per_sphere_one_on_the_cpu(cube):
    centers, radii = cube
    model = dw.Model.from_spheres(centers[:200], radii[:200])
    assert dw.Simulator(model).link_kernel == "per_sphere"
    assert dw.Simulator(model, link_kernel="per_link_gather").link_kernel == "per_link_gather"
    with pytest.raises(ValueError, match="link_kernel = 'atomic' must be one of 'auto', 'per_sphere'"):
        dw.Simulator(model, link_kernel="atomic")


def test_the_shares_of_a_gathered_link_kernel_are_refused_where_they_cannot_fit():
    from types import SimpleNamespace
    from dem_warp.core.memory import check_share_memory
    gpu = SimpleNamespace(is_cuda=True, free_memory=1 << 30, total_memory=1 << 33, alias="cuda:0")
    # 2 vec3 and an index per link in float32 (28 B), 3 vec3 and an index in float64 (76 B)
    check_share_memory(10**7, 2 * 10**6, "gather", "float32", gpu)            # 0.27 GiB
    check_share_memory(10**7, 2 * 10**6, "per_link_gather", "float64", gpu)   # 0.72 GiB
    with pytest.raises(MemoryError, match=r"'gather' needs 1\.05 GiB more on cuda:0 .* 1\.00 GiB are free"):
        check_share_memory(4 * 10**7, 2 * 10**6, "gather", "float32", gpu)
    with pytest.raises(MemoryError, match="'per_link_gather' needs 1.07 GiB"):
        check_share_memory(15 * 10**6, 2 * 10**6, "per_link_gather", "float64", gpu)
    check_share_memory(10**12, 1, "gather", "float32", SimpleNamespace(is_cuda=False))



def test_rows_widened_past_the_gpu_memory_are_refused_before_allocation():
    from types import SimpleNamespace
    from dem_warp.core.memory import check_row_memory
    gpu = SimpleNamespace(is_cuda=True, free_memory=1 << 30, total_memory=1 << 33, alias="cuda:0")
    check_row_memory(10**6, 8, 32, "float32", gpu)          # 2 sets x 32 slots x 16 B: 0.95 GiB
    with pytest.raises(MemoryError, match=r"need 40 slots per sphere \(rows of 8 now\): 1\.19 GiB on cuda:0"):
        check_row_memory(10**6, 8, 40, "float32", gpu)
    check_row_memory(10**9, 8, 64, "float64", SimpleNamespace(is_cuda=False))
