"""The same scene on CUDA and on the CPU (skipped where no CUDA device is visible)."""
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.specimen.packings import random_packing


def run(device, precision="float32", link_kernel="per_sphere", contacts=True, time_step=None):
    centers, radii = random_packing(3000, 0.025, polydispersity=0.5, seed=11)
    model = dw.Model.from_spheres(centers, radii, device=device, precision=precision)
    sim = dw.Simulator(model, damping=0.2, link_kernel=link_kernel, contacts=contacts, time_step=time_step)
    x = model.centers - model.centers.mean(axis=0)
    sim.state.v.assign(x * 1e-5 / (100 * sim.dt))   # elastic: 1e-5 strain
    sim.run(500)
    return model, sim


def errors(sim, ref):
    """(max |u - u_ref| / max |u_ref|, |f_n - f_n,ref| / |f_n,ref|) against a reference run."""
    u, u_ref = (s.state.u.numpy().astype(np.float64) for s in (sim, ref))
    f, f_ref = (s.state.link_f_n.numpy().astype(np.float64) for s in (sim, ref))
    return np.abs(u - u_ref).max() / np.abs(u_ref).max(), np.linalg.norm(f - f_ref) / np.linalg.norm(f_ref)


@pytest.mark.gpu
@pytest.mark.parametrize("link_kernel", ["per_sphere", "gather", "per_link_gather"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_cuda_matches_cpu(precision, link_kernel):
    m_cpu, cpu = run("cpu", precision, link_kernel)
    m_gpu, gpu = run("cuda", precision, link_kernel)
    assert m_gpu.links.count == m_cpu.links.count
    assert m_gpu.interaction_radius == m_cpu.interaction_radius
    np.testing.assert_array_equal(m_gpu.links.a.numpy(), m_cpu.links.a.numpy())
    assert gpu.dt == pytest.approx(cpu.dt, rel=1e-6)
    du, df = errors(gpu, cpu)
    print(f"{precision} {link_kernel}: CUDA against CPU, u {du:.2e}, f_n {df:.2e}")
    if precision == "float64":
        # only the order of the atomic sums differs: round-off of float64
        assert du < 1e-9 and df < 1e-9
    else:
        # float32 round-off alone moves f_n by ~1e-3 here (the CPU in another summation order
        # does too), so each device is held to its distance from a float64 run: CUDA no
        # worse than the CPU
        assert du < 1e-4
        _, ref = run("cpu", "float64")
        cpu_u, cpu_f = errors(cpu, ref)
        gpu_u, gpu_f = errors(gpu, ref)
        print(f"float32 against float64: CPU u {cpu_u:.2e} f_n {cpu_f:.2e}, CUDA u {gpu_u:.2e} f_n {gpu_f:.2e}")
        assert cpu_f < 1e-2 and gpu_u < 2 * cpu_u and gpu_f < 2 * cpu_f


def test_float32_round_off_on_the_cpu_is_what_the_cuda_check_allows():
    """The CPU half of the check above: float32 sits ~1e-3 from float64 in f_n, and a change of
    summation order alone (per-link kernel) moves it as much; float64 moves by round-off only."""
    _, ref = run("cpu", "float64")
    _, f32 = run("cpu", "float32")
    f32_u, f32_f = errors(f32, ref)
    _, order32_f = errors(run("cpu", "float32", "per_link")[1], f32)
    _, order64_f = errors(run("cpu", "float64", "per_link")[1], ref)
    assert 1e-4 < f32_f < 1e-2 and f32_u < 1e-3
    assert order32_f > 0.3 * f32_f
    assert order64_f < 1e-12


@pytest.mark.gpu
def test_gathered_link_forces_repeat_bit_for_bit_on_cuda():
    """Without atomics in the link forces (and no contacts, whose b ends still use them) two CUDA
    runs are identical; with atomics at the b ends the order of the sums, and so the round-off,
    may change from run to run. per_link_gather also sums the critical time step's stiffnesses
    without atomics, so it repeats with the time step it computes; gather still sums them with
    atomics, so it is given that time step."""
    first, second = (run("cuda", "float32", "per_link_gather", contacts=False)[1] for _ in range(2))
    assert first.dt_critical == second.dt_critical
    runs = {"per_link_gather": (first, second)}
    runs["gather"] = tuple(run("cuda", "float32", "gather", contacts=False, time_step=first.dt)[1] for _ in range(2))
    for first, second in runs.values():
        for key in ("u", "v", "w", "link_f_n", "link_shear"):
            np.testing.assert_array_equal(getattr(first.state, key).numpy(), getattr(second.state, key).numpy())


@pytest.mark.gpu
def test_auto_link_kernel_gathers_per_link_on_cuda():
    centers, radii = random_packing(300, 0.01, polydispersity=0.5, seed=3)
    model = dw.Model.from_spheres(centers, radii, device="cuda")
    assert dw.Simulator(model).link_kernel == "per_link_gather"


@pytest.mark.gpu
def test_a_batch_on_cuda_gives_the_scenes_alone_within_float32_round_off():
    """Three protocols in one batch on CUDA against each run alone on CUDA (the gather kernel:
    the link forces sum in one order), before the peaks: the curves agree to float32 round-off."""
    from dem_warp.apps.batch import Batch, SceneSpec, copy_model
    from dem_warp.specimen.concrete import concrete_model
    from dem_warp.specimen.files import Specimen
    from dem_warp.scene.protocol import Protocol
    from dem_warp.loading.run import make_run
    # a packing made without a mesh (the GPU hosts have no gmsh), of the test cube's size
    c, r = random_packing(400, 0.006, polydispersity=0.5, seed=0)
    spec = Specimen(c, r, np.zeros(len(r), np.int8), np.full(len(r), -1, np.int32), "box", [0, 0, 0],
                    [0.006] * 3, {})
    model = concrete_model(spec, device="cuda")
    protocols = [Protocol(strain_rate=20.0, max_strain=0.002, peak_drop=0.0),
                 Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=0.0004, peak_drop=0.0),
                 Protocol(kind="triaxial_compression", confinement=20e6, stress_rate=1e12, strain_rate=20.0,
                          max_strain=0.002, peak_drop=0.0)]
    opts = {"record_every": 100, "record_energy": False, "damping": 0.4}
    alone = []
    for p in protocols:
        run = make_run(copy_model(model), p, **opts)
        run.runner.run()
        alone.append(run)
    batch = Batch([SceneSpec(copy_model(model), p, opts) for p in protocols])
    batch.run()
    for a, scene in zip(alone, batch.scenes):
        assert scene.error is None and scene.sim.state.step == a.sim.state.step
        ref, got = (np.asarray(r.runner.curve["axial_stress"]) for r in (a, scene.run))
        assert np.max(np.abs(got - ref)) <= 1e-4 * np.max(np.abs(ref))


@pytest.mark.gpu
@pytest.mark.parametrize("kind, protocol", [("uniaxial_compression", {"max_strain": 0.003}),
                                            ("uniaxial_tension", {"max_strain": 0.0008})])
def test_love_weber_identity_on_cuda_and_its_fields_match_the_cpu(kind, protocol):
    """The Love-Weber average of the sphere stresses is the platens' stress on CUDA too, and it
    follows the CPU run's up to the peak (float32 round-off)."""
    from test_fields import love_points
    from dem_warp.output.fields import compute_fields
    rows, _, run_gpu = love_points(kind, device="cuda", **protocol)
    measured, love = rows[:, 0], rows[:, 1]
    peak = int(np.argmax(np.abs(measured)))
    loaded = np.abs(measured) > 0.2 * np.abs(measured).max()
    loaded[peak + 1:] = False
    assert loaded.sum() >= 3 and np.all(np.abs(love[loaded] / measured[loaded] - 1.0) < 0.01)
    # up to the peak (past it the cracks of float32 runs part ways: the order of the atomic sums)
    cpu_rows, _, run_cpu = love_points(kind, device="cpu", **protocol)
    upto = slice(0, peak + 1)
    assert np.allclose(cpu_rows[upto, 1], rows[upto, 1], rtol=1e-3, atol=1e-3 * np.abs(rows[:, 1]).max())
    if peak == len(rows) - 1:        # the run ended before its peak: the per-sphere stresses agree too
        s_gpu = compute_fields(run_gpu.sim, run_gpu.loading).stress
        s_cpu = compute_fields(run_cpu.sim, run_cpu.loading).stress
        assert np.abs(s_gpu - s_cpu).max() < 2e-3 * np.abs(s_cpu).max()
