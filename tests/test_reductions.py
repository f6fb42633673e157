"""The block reductions of the guard, the skin test and the measurements (kernels.reductions, kernels.skin, kernels.energy, kernels.time_step)
against float64 sums in numpy, on the CPU and, where one is visible, on CUDA; sizes that are
not whole blocks, one block, and empty."""
import numpy as np
import pytest
import warp as wp

import dem_warp as dw
from dem_warp.loading.measure import Gauge
from dem_warp.specimen.packings import random_packing
from types import SimpleNamespace

from dem_warp.kernels.energy import energy_kernels
from dem_warp.kernels.reductions import BLOCK, reduction_kernels, reduction_launch, sum_float64
from dem_warp.kernels.skin import skin_kernels
from dem_warp.kernels.time_step import time_step_kernels

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.gpu)]


def vectors(n, seed, scale=1.0):
    return scale * np.random.default_rng(seed).normal(size=(n, 3))


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("n", [0, 1, 255, BLOCK, 3 * BLOCK + 17, 20011])
def test_sums_maxima_and_minimum_match_numpy(device, n):
    D = SimpleNamespace(**vars(skin_kernels(wp.float64)), **vars(reduction_kernels(wp.float64)),
                        **vars(energy_kernels(wp.float64)), **vars(time_step_kernels(wp.float64)))
    u, u_build, u_chunk = vectors(n, 1), vectors(n, 2), vectors(n, 3)
    arr = {k: wp.array(v, dtype=wp.vec3d, device=device) for k, v in
           (("u", u), ("u_build", u_build), ("u_chunk", u_chunk))}

    out = wp.zeros(2, dtype=wp.float64, device=device)
    reduction_launch(D.max_displacements, n, [arr["u"], arr["u_build"], arr["u_chunk"], out], device)
    expect = [np.linalg.norm(u - u_build, axis=1).max(initial=0.0), np.linalg.norm(u - u_chunk, axis=1).max(initial=0.0)]
    np.testing.assert_allclose(out.numpy(), expect, rtol=1e-14)

    out = wp.zeros(1, dtype=wp.float64, device=device)
    reduction_launch(D.largest_length, n, [arr["u"], out], device)
    assert out.numpy()[0] == pytest.approx(np.linalg.norm(u, axis=1).max(initial=0.0), rel=1e-14)

    rng = np.random.default_rng(4)
    mass, inertia = rng.uniform(1.0, 2.0, n), rng.uniform(1.0, 2.0, n)
    flags = rng.integers(0, 16, n).astype(np.int32)
    for free_only in (0, 1):
        out = wp.zeros(1, dtype=wp.float64, device=device)
        reduction_launch(D.kinetic_energy, n, [wp.array(mass, dtype=wp.float64, device=device),
                                                wp.array(inertia, dtype=wp.float64, device=device),
                                                arr["u"], arr["u_build"], wp.array(flags, device=device), free_only,
                                                out], device)
        mask = flags * free_only
        free = np.stack([(mask & (1 << k)) == 0 for k in range(4)], axis=1)   # DRIVEN_X, _Y, _Z, _ROT
        e = 0.5 * (mass[:, None] * u ** 2 * free[:, :3]).sum() + 0.5 * (inertia * (u_build ** 2).sum(1) * free[:, 3]).sum()
        assert out.numpy()[0] == pytest.approx(e, rel=1e-12, abs=1e-300)

    k_t, k_r = np.abs(vectors(n, 5)) + 0.1, np.abs(vectors(n, 6)) + 0.1
    out = wp.full(1, 1.0e30, dtype=wp.float64, device=device)
    reduction_launch(D.critical_time_step, n, [wp.array(mass, dtype=wp.float64, device=device),
                                               wp.array(inertia, dtype=wp.float64, device=device),
                                               wp.array(k_t, dtype=wp.vec3d, device=device),
                                               wp.array(k_r, dtype=wp.vec3d, device=device), out], device)
    expect = min(np.sqrt(mass[:, None] / k_t).min(initial=1e30), np.sqrt(inertia[:, None] / k_r).min(initial=1e30))
    assert out.numpy()[0] == pytest.approx(expect, rel=1e-14)

    x = vectors(n, 7, 1e-2).astype(np.float32)
    out = wp.zeros(24, dtype=wp.float64, device=device)
    reduction_launch(D.motion_moments, n, [wp.array(x, dtype=wp.vec3f, device=device), arr["u"],
                                           arr["u_build"], out], device)
    y, d = x.astype(np.float64), u - u_build
    expect = np.concatenate([y.sum(0), (y.T @ y).ravel(), d.sum(0), (y.T @ d).ravel()])
    np.testing.assert_allclose(out.numpy(), expect, rtol=1e-10, atol=1e-12 * max(n, 1))

    values = np.random.default_rng(8).normal(size=n)
    out = wp.zeros(1, dtype=wp.float64, device=device)
    reduction_launch(sum_float64, n, [wp.array(values, dtype=wp.float64, device=device), out], device)
    assert out.numpy()[0] == pytest.approx(values.sum(), rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_gauge_fit_recovers_an_imposed_strain(device, shape):
    """The gauge sums over a few thousand spheres (many blocks) give back a homogeneous strain."""
    centers, radii = random_packing(4000, 0.01, polydispersity=0.5, seed=3)
    model = dw.Model.from_spheres(centers, radii, device=device)
    gauge = Gauge(model, shape)
    strain = np.array([-2e-4, 1e-4, 3e-4]) if shape == "box" else np.array([-2e-4, -2e-4, 3e-4])
    u = (model.centers - model.origin) * strain + 1e-6
    ext = gauge.extensions(wp.array(u, dtype=wp.vec3f, device=device))
    assert sorted(ext) == ([0, 1, 2] if shape == "box" else [2, 3])
    for axis, e in ext.items():
        assert e == pytest.approx(strain[min(axis, 3) if axis < 3 else 0], rel=1e-4)
