"""Built-in demo: uniaxial tension of a mortar specimen between two driven layers of spheres.

Mortar of thesis Table 4 on a random polydisperse cube with 12 links per sphere; the bottom
layer is fixed, the top layer moves up at a constant speed. Stress is the reaction on the top
layer over the cross-section, compression positive (so tension reads negative).
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import warp as wp

from dem_warp.materials import MORTAR
from dem_warp.model import Model
from dem_warp.packings import random_packing
from dem_warp.simulator import Simulator
from kernels.constants import DRIVEN_ROT, DRIVEN_X, DRIVEN_Y, DRIVEN_Z
from kernels.diagnostics import group_force

ALL = DRIVEN_X | DRIVEN_Y | DRIVEN_Z | DRIVEN_ROT


def uniaxial_tension(n_spheres: int = 2000, side: float = 0.025, strain_rate_per_step: float = 2.5e-8,
                     max_strain: float = 2.5e-3, damping: float = 0.4, device: str = "cpu",
                     progress: bool = True) -> dict:
    """Runs the demo; returns the curve (axial strain, axial stress, compression positive) and peak."""
    centers, radii = random_packing(n_spheres, side, polydispersity=0.5, seed=0)
    model = Model.from_spheres(centers, radii, [MORTAR], device=device)
    z = model.centers[:, 2]
    layer = 1.5 * model.r_max
    bottom = np.flatnonzero(z < z.min() + layer)
    top = np.flatnonzero(z > z.max() - layer)
    flags = np.zeros(model.n_spheres, dtype=np.int32)
    flags[bottom] = flags[top] = ALL
    model.flags.assign(flags)
    sim = Simulator(model, damping=damping, contacts=True)
    height = z.max() - z.min()
    speed = strain_rate_per_step * height / sim.dt
    v = np.zeros((model.n_spheres, 3))
    v[:, 2] = speed * (z - z.min()) / height   # start from the affine velocity field: no shock
    v[bottom] = 0.0
    sim.state.v.assign(v.astype(np.float32))
    top_ids = wp.array(top.astype(np.int32), dtype=wp.int32, device=model.device)
    reaction = wp.zeros(3, dtype=wp.float64, device=model.device)
    area = (np.ptp(model.centers[:, 0]) + 2 * model.r_max) * (np.ptp(model.centers[:, 1]) + 2 * model.r_max)
    steps = int(max_strain / strain_rate_per_step)
    curve = {"step": [], "axial_strain": [], "axial_stress": []}
    peak = {"stress": 0.0, "strain": 0.0}

    def record(s: Simulator):
        reaction.zero_()
        wp.launch(group_force, len(top), inputs=[top_ids, s.state.force, reaction], device=model.device)
        # the specimen pulls the top layer down in tension: reaction z < 0, stress (compr. +) < 0
        stress = float(reaction.numpy()[2]) / area
        strain = -s.state.step * strain_rate_per_step   # compression positive
        curve["step"].append(s.state.step)
        curve["axial_strain"].append(strain)
        curve["axial_stress"].append(stress)
        if stress < peak["stress"]:
            peak.update(stress=stress, strain=strain)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=steps, unit="step", desc="uniaxial tension")
    chunk_steps = 500
    done = 0
    while done < steps:
        n = min(chunk_steps, steps - done)
        sim.run(n, on_chunk=record)
        done += n
        if bar is not None:
            bar.update(n)
        if peak["stress"] < 0 and curve["axial_stress"][-1] > 0.3 * peak["stress"]:
            break  # post-peak drop to 30 % of the peak
    if bar is not None:
        bar.close()
    return {"curve": curve, "peak_stress": peak["stress"], "peak_strain": peak["strain"], "model": model.summary(),
            "dt": sim.dt, "steps": sim.state.step}


def write_curve(curve: dict, path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        keys = list(curve)
        w.writerow(keys)
        w.writerows(zip(*(curve[k] for k in keys)))
