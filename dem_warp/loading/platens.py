"""Glued platens: driven end layers that can pull (tension).

Glued platens (MODEL.md §6): the bottom and top layers of spheres move as rigid platens glued to
the specimen, so that they can pull (tension needs platens that pull; a wall cannot). The axial
direction is z; strain rates and stresses are compression positive.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from dem_warp.loading.device import LoadingDevice
from dem_warp.kernels.constants import DRIVEN_ROT, DRIVEN_X, DRIVEN_Y, DRIVEN_Z
from dem_warp.kernels.measurement import measurement_kernels

ALL_DRIVEN = int(DRIVEN_X | DRIVEN_Y | DRIVEN_Z | DRIVEN_ROT)


class GluedPlatens(LoadingDevice):
    """The bottom and top layers (thickness ``layer``, default 1.5 R_max) move as rigid platens
    glued to the specimen: their spheres' velocities are imposed (flags DRIVEN_*)."""

    axes = ("z",)
    can_pull = True

    def __init__(self, model, layer: float | None = None):
        self.model = model
        self.host = None
        z = model.centers[:, 2]
        layer = layer if layer is not None else 1.5 * model.r_max
        self.bottom = np.flatnonzero(z < z.min() + layer)
        self.top = np.flatnonzero(z > z.max() - layer)
        flags = model.flags.numpy()
        flags[self.bottom] = ALL_DRIVEN
        flags[self.top] = ALL_DRIVEN
        model.flags.assign(flags)
        self.height0 = float(z[self.top].mean() - z[self.bottom].mean())
        self.top_ids = wp.array(self.top.astype(np.int32), dtype=wp.int32, device=model.device)
        self.bottom_ids = wp.array(self.bottom.astype(np.int32), dtype=wp.int32, device=model.device)
        self.sum = wp.zeros(3, dtype=wp.float64, device=model.device)
        self.speed = 0.0

    def drive_axial(self, strain_rate: float) -> None:
        """The platens move together at ``strain_rate`` of the initial height (compression
        positive; negative pulls them apart)."""
        self.drive(-strain_rate * 0.5 * self.height0)

    def drive(self, speed: float, affine: bool = True) -> None:
        """Platens move apart at ``speed`` each (m/s; negative: towards each other). ``affine``
        starts the free spheres on the matching linear velocity field, so there is no shock."""
        m, state = self.model, self.host.state
        z = m.centers[:, 2]
        zc = 0.5 * (z[self.top].mean() + z[self.bottom].mean())
        v = state.v.numpy()
        if affine:
            v[:, 2] = speed * (z - zc) / (0.5 * self.height0)
        v[self.top] = 0.0
        v[self.bottom] = 0.0
        v[self.top, 2] = speed
        v[self.bottom, 2] = -speed
        state.v.assign(v)
        self.speed = speed

    def launch_reaction(self) -> wp.array:
        """The sum of the forces on the top platen's spheres (float64, N), launched; the array."""
        self.sum.zero_()
        wp.launch(measurement_kernels(self.model.real).group_force, len(self.top),
                  inputs=[self.top_ids, self.host.state.force, self.sum], device=self.model.device)
        return self.sum

    def reaction(self) -> float:
        """Axial force the specimen exerts on the top platen, N, compression positive."""
        return float(self.host.readback.fetch(self.sum, launch=self.launch_reaction)[0][2])

    def read_ahead(self) -> None:
        """The reaction and the displacements, launched and queued for the next measure."""
        self.host.readback.queue_ahead(self.launch_reaction(), self.host.state.u)

    def height(self) -> float:
        u, = self.host.readback.fetch(self.host.state.u)
        return self.height0 + float(u[self.top, 2].mean() - u[self.bottom, 2].mean())

    def measure(self, extensions: dict, axial_area: float) -> dict:
        """Axial strain from the platens' distance, stress from the top platen's reaction over
        the current area (``axial_area``); the sides are free."""
        height = self.height()
        return {"axial_strain": -(height - self.height0) / self.height0,
                "axial_stress": self.reaction() / axial_area, "lateral_stress": 0.0}

    def elastic_energy(self, out) -> None:
        """The platens store no energy of their own (their spheres' links hold it)."""

    def external_work(self) -> float:
        return 0.0           # the work on driven spheres is the State's driver_work

    def state_dict(self) -> dict:
        return {"speed": np.array([self.speed])}

    def load_state_dict(self, arrays: dict) -> None:
        self.speed = float(np.asarray(arrays["speed"]).ravel()[0])
