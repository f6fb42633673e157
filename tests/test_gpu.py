"""The same scene on CUDA and on the CPU (skipped where no CUDA device is visible)."""
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.packings import random_packing


def run(device, precision="float32"):
    centers, radii = random_packing(3000, 0.025, polydispersity=0.5, seed=11)
    model = dw.Model.from_spheres(centers, radii, device=device, precision=precision)
    sim = dw.Simulator(model, damping=0.2)
    x = model.centers - model.centers.mean(axis=0)
    sim.state.v.assign(x * 1e-5 / (100 * sim.dt))   # elastic: 1e-5 strain
    sim.run(500)
    return model, sim


@pytest.mark.gpu
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_cuda_matches_cpu(precision):
    m_cpu, cpu = run("cpu", precision)
    m_gpu, gpu = run("cuda", precision)
    assert m_gpu.links.count == m_cpu.links.count
    assert m_gpu.interaction_radius == m_cpu.interaction_radius
    np.testing.assert_array_equal(m_gpu.links.a.numpy(), m_cpu.links.a.numpy())
    assert gpu.dt == pytest.approx(cpu.dt, rel=1e-6)
    u_cpu, u_gpu = cpu.state.u.numpy(), gpu.state.u.numpy()
    assert np.abs(u_gpu - u_cpu).max() < 1e-4 * np.abs(u_cpu).max()
    f_cpu, f_gpu = cpu.state.link_f_n.numpy(), gpu.state.link_f_n.numpy()
    assert np.linalg.norm(f_gpu - f_cpu) < 1e-3 * np.linalg.norm(f_cpu)
