"""Loading devices: rigid walls and platens with a servo, a membrane, glued platens (MODEL.md §6).

Every device implements :class:`LoadingDevice`, the one interface the protocols, the
measurement and the checkpoints use. :class:`Walls` holds the six walls of a box specimen, or
the two platens and the membrane of a cylinder; each wall is strain-controlled (moves at a
velocity), stress-controlled (servo) or off. :class:`GluedPlatens` drives the top and bottom
layers of spheres (tension needs platens that can pull; a wall cannot). The axial direction is
z; strain rates and stresses are compression positive.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import warp as wp

from dem_warp.core.simulator import Simulator
from dem_warp.kernels import recorded_launch
from dem_warp.kernels.constants import DRIVEN_ROT, DRIVEN_X, DRIVEN_Y, DRIVEN_Z
from dem_warp.kernels.diagnostics import diagnostic_kernels
from dem_warp.kernels.precision import numpy_of
from dem_warp.kernels.walls import (RADIAL, SHAPE_BOX, SHAPE_CYLINDER, WALL_OFF, WALL_PRESSURE, WALL_STRESS, WALL_VELOCITY,
                           WALLS_MAX, WallSet, wall_kernels, wall_positions)

MODES = {"off": int(WALL_OFF), "strain": int(WALL_VELOCITY), "stress": int(WALL_STRESS),
         "pressure": int(WALL_PRESSURE)}
FIELDS_F64 = ("pos0", "disp", "vel", "target", "target_rate", "target_final", "ratio", "gain", "max_speed", "force",
              "stiffness", "reaction", "stress", "target_now", "area", "work", "radius")
FIELDS_I32 = ("axis", "side", "mode", "source")
# the fields the step writes (kernels.walls: update_walls, wall_contacts); the host writes the
# others, and only through push(), so its copies of them are always current
DEVICE_FIELDS = ("disp", "vel", "target", "target_now", "force", "stiffness", "reaction", "stress", "area", "work")


@runtime_checkable
class LoadingDevice(Protocol):
    """What a run needs of a loading device (walls, glued platens, or a future periodic cell).

    Compression positive throughout: ``drive_axial(sim, rate)`` with rate > 0 shortens the
    specimen along z. The step calls ``force_commands`` after the interaction forces and
    ``update_commands`` after the integration (recorded launches); the critical time step adds
    ``add_stiffness``. ``measure`` gives the curve point's axial strain and stresses;
    ``state_dict`` / ``load_state_dict`` are what a checkpoint keeps.
    """

    axes: list[str]          # axes the device can drive: 'z' and 'x', 'y' or 'radial'
    can_pull: bool           # tension is possible (glued); walls lose contact instead
    height0: float           # initial height between the axial platens, m

    def drive_axial(self, sim, strain_rate: float) -> None: ...
    def control(self, axis, mode: str, **kw) -> None: ...
    def measure(self, sim, extensions: dict, axial_area: float) -> dict: ...
    def force_commands(self, sim) -> list: ...
    def update_commands(self, sim) -> list: ...
    def add_stiffness(self, sim, k_t) -> None: ...
    def elastic_energy(self, sim, out) -> None: ...
    def external_work(self) -> float: ...
    def state_dict(self) -> dict: ...
    def load_state_dict(self, arrays: dict) -> None: ...


def mirror_stiffness(model) -> np.ndarray:
    """K_w = 2 K_n(E, nu, pi R^2, 2R) of every sphere against a wall (kernels.walls)."""
    mm = model.micro_macro
    rows = model.law_rows
    diag = np.array(model.pair_law.numpy()).reshape(model.n_phases, model.n_phases).diagonal()
    young = np.array([rows[k].young for k in diag])[model.phase_host]
    nu = np.array([rows[k].poisson for k in diag])[model.phase_host]
    r = model.radii
    k_n = young * np.pi * r ** 2 / (2 * r) * (1 + mm.alpha) / (mm.beta * (1 + nu) + mm.gamma * (1 - mm.alpha * nu))
    return 2.0 * k_n


class Walls:
    """Walls of a box (``shape='box'``: x-, x+, y-, y+, z-, z+) or platens z-, z+ and a membrane
    (``shape='cylinder'``), placed touching the outermost spheres."""

    def __init__(self, model, shape: str = "box", membrane_layer: float | None = None):
        if shape not in ("box", "cylinder"):
            raise ValueError(f"shape = {shape!r} must be 'box' or 'cylinder'.")
        self.model = model
        self.shape = shape
        dev = model.device
        x = model.centers - model.origin
        r = model.radii
        self.lo = (x - r[:, None]).min(axis=0)
        self.hi = (x + r[:, None]).max(axis=0)
        if shape == "box":
            axes = [0, 0, 1, 1, 2, 2]
            sides = [1, -1, 1, -1, 1, -1]
        else:
            axes = [2, 2, int(RADIAL)]
            sides = [1, -1, -1]
        n = len(axes)
        self.n = n
        self.radius0 = float(np.max(np.hypot(x[:, 0], x[:, 1]) + r)) if shape == "cylinder" else 0.0
        pos0 = np.array([self.lo[a] if s > 0 else self.hi[a] for a, s in zip(axes, sides)]) if shape == "box" else \
            np.array([self.lo[2], self.hi[2], self.radius0])
        self.host = {k: np.zeros(n) for k in FIELDS_F64}
        self.host.update({k: np.zeros(n, dtype=np.int32) for k in FIELDS_I32})
        self.host["radius"] = np.array([self.radius0])
        self.host["axis"][:] = axes
        self.host["side"][:] = sides
        self.host["source"][:] = -1
        self.host["pos0"][:] = pos0
        self.host["gain"][:] = 0.05
        self.W = WallSet()
        for k in FIELDS_F64:
            setattr(self.W, k, wp.array(self.host[k], dtype=wp.float64, device=dev))
        for k in FIELDS_I32:
            setattr(self.W, k, wp.array(self.host[k], dtype=wp.int32, device=dev))
        self.W.shape = int(SHAPE_BOX if shape == "box" else SHAPE_CYLINDER)
        self.kernels = wall_kernels(model.real)
        self._none = wp.zeros(1, dtype=wp.int32, device=dev)     # the batched kernels' arrays, unused here
        self._mirror = mirror_stiffness(model)       # float64, for the time step after each rebuild
        self._stiffness_inputs = None
        self.wall_k = wp.array(self._mirror.astype(numpy_of(model.real)), dtype=model.real, device=dev)
        self.membrane = None
        self._sim = self._pulled = None     # bind(), pull()
        self._gathered = wp.empty((len(DEVICE_FIELDS), self.n), dtype=wp.float64, device=model.device)
        if shape == "cylinder":
            layer = membrane_layer if membrane_layer is not None else model.r_max
            rr = np.hypot(x[:, 0], x[:, 1]) + r
            ids = np.flatnonzero(rr >= self.radius0 - layer).astype(np.int32)
            weight = r[ids] ** 2 / np.sum(r[ids] ** 2)
            self.membrane = (wp.array(ids, dtype=wp.int32, device=dev),
                             wp.array(weight.astype(numpy_of(model.real)), dtype=model.real, device=dev))
            self.membrane_ids = ids

    can_pull = False

    @property
    def axes(self) -> list[str]:
        return ["z", "radial"] if self.shape == "cylinder" else ["x", "y", "z"]

    @property
    def height0(self) -> float:
        return self.span(2)[1]

    # configuration (host) --------------------------------------------------------------------
    def drive_axial(self, sim, strain_rate: float) -> None:
        """The platens z move together at ``strain_rate`` of the initial height (compression
        positive; negative pulls them apart)."""
        self.control("z", "strain", speed=strain_rate * 0.5 * self.height0)

    def walls_of(self, axis: int | str) -> list[int]:
        code = {"x": 0, "y": 1, "z": 2, "radial": int(RADIAL), "lateral": -1}.get(axis, axis)
        if code == -1:
            return [w for w in range(self.n) if self.host["axis"][w] != 2]
        return [w for w in range(self.n) if self.host["axis"][w] == code]

    def control(self, axis, mode: str, *, speed: float = 0.0, stress: float | None = None, stress_rate: float = 0.0,
                final: float | None = None, ratio: float = 0.0, source=None, gain: float | None = None,
                max_speed: float | None = None) -> None:
        """Sets how the walls of ``axis`` ('x', 'y', 'z', 'radial' or 'lateral') are driven.

        mode 'strain': each wall moves inwards at ``speed`` (m/s; negative pulls out). mode 'stress':
        the servo holds ``stress`` (Pa, compression positive), ramped at ``stress_rate`` (Pa/s) up to
        ``final``, plus ``ratio`` x the stress of axis ``source`` (proportional paths). A membrane
        takes mode 'pressure' with the same stress arguments. mode 'off': the wall touches nothing.
        """
        if mode not in MODES:
            raise ValueError(f"wall mode {mode!r} must be one of {sorted(MODES)}.")
        h = self.host
        self.pull()
        for w in self.walls_of(axis):
            is_membrane = h["axis"][w] == int(RADIAL)
            if is_membrane != (mode == "pressure") and mode != "off":
                raise ValueError("a membrane takes mode 'pressure' (or 'off'); walls take 'strain', 'stress' or 'off'.")
            h["mode"][w] = MODES[mode]
            h["vel"][w] = h["side"][w] * speed if mode == "strain" else 0.0
            if stress is not None:
                h["target"][w] = stress
                h["target_now"][w] = stress
            h["target_rate"][w] = stress_rate
            h["target_final"][w] = final if final is not None else h["target"][w]
            h["ratio"][w] = ratio
            h["source"][w] = self.walls_of(source)[0] if source is not None else -1
            if gain is not None:
                h["gain"][w] = gain
            if max_speed is not None:
                h["max_speed"][w] = max_speed
        self.push()

    def bind(self, sim: Simulator) -> None:
        """Called by ``Simulator.add_load``: reads wait for that simulator's launches."""
        self._sim, self._pulled = sim, None

    def _read_key(self):
        sim = self._sim
        return None if sim is None else (sim.state.step, sim.launches)

    def push(self) -> None:
        for k in FIELDS_F64 + FIELDS_I32:
            getattr(self.W, k).assign(self.host[k])
        self._pulled = self._read_key()          # host and device agree until the next launch

    def gather(self) -> wp.array:
        """The fields the step writes, packed into one array (one copy reads them all)."""
        wp.launch(self.kernels.gather_walls, self.n, inputs=[self.W], outputs=[self._gathered],
                  device=self.model.device)
        return self._gathered

    def read_ahead(self, sim) -> None:
        """The packed fields, launched and queued for the next pull (Simulator.read_ahead)."""
        sim.queue_ahead(self.gather())

    def pull(self) -> dict:
        """The host copy, current: the fields the step writes are read back in one copy (one
        synchronisation on CUDA), and not again until the simulator has launched steps since."""
        key = self._read_key()
        if key is not None and key == self._pulled:
            return self.host
        host = self._sim.fetch(self._gathered, launch=self.gather)[0] if key is not None else self.gather().numpy()
        for i, k in enumerate(DEVICE_FIELDS):
            self.host[k] = host[i].copy()
        self._pulled = key
        return self.host

    # geometry (host) ------------------------------------------------------------------------
    def positions(self) -> np.ndarray:
        return self.host["pos0"] + self.host["disp"]

    def span(self, axis: int) -> tuple[float, float]:
        """(current, initial) distance between the two walls of an axis, m."""
        lo, hi = self.walls_of(axis)
        p = self.positions()
        return float(p[hi] - p[lo]), float(self.host["pos0"][hi] - self.host["pos0"][lo])

    def follow_specimen(self, lateral_extension: dict[int, float]) -> None:
        """Walls that are off sit on the specimen's faces, moved by the measured extension per axis
        (so stresses use the current area); the cylinder's radius likewise."""
        h = self.pull()
        changed = False
        for w in range(self.n):
            a = h["axis"][w]
            if h["mode"][w] == int(WALL_OFF) and a in lateral_extension and a != int(RADIAL):
                half = 0.5 * (self.hi[a] - self.lo[a])
                mid = 0.5 * (self.hi[a] + self.lo[a])
                h["disp"][w] = mid - h["side"][w] * half * (1.0 + lateral_extension[a]) - h["pos0"][w]
                changed = True
        if self.shape == "cylinder" and int(RADIAL) in lateral_extension:
            h["radius"][0] = self.radius0 * (1.0 + lateral_extension[int(RADIAL)])
            changed = True
        if changed:
            for k in ("disp", "radius"):
                getattr(self.W, k).assign(h[k])

    def measure(self, sim, extensions: dict, axial_area: float) -> dict:
        """Axial strain between the platens, mean stress on each axis' active walls; the walls
        that are off follow the specimen's faces (the gauges' ``extensions``) first."""
        self.follow_specimen({k: v for k, v in extensions.items() if k != 2})
        h = self.host
        current, initial = self.span(2)
        point = {"axial_strain": -(current - initial) / initial,
                 "axial_stress": float(np.mean(h["stress"][self.walls_of(2)]))}
        active = [w for w in self.walls_of("lateral") if h["mode"][w] != 0]
        point["lateral_stress"] = float(np.mean(h["stress"][active])) if active else 0.0
        if self.shape == "box":
            for axis, name in ((0, "x"), (1, "y")):
                ws = [w for w in self.walls_of(axis) if h["mode"][w] != 0]
                point[f"lateral_stress_{name}"] = float(np.mean(h["stress"][ws])) if ws else 0.0
                # strain between the walls (or the faces they follow when off)
                current, initial = self.span(axis)
                point[f"wall_strain_{name}"] = -(current - initial) / initial
        return point

    def stresses_reached(self, axes, target: float, tolerance: float) -> bool:
        """The stress ramps of ``axes`` are done and every wall is within ``tolerance`` of ``target``."""
        h = self.pull()
        walls = [w for axis in axes for w in self.walls_of(axis)]
        ramp_done = bool(np.all(np.abs(h["target"][walls] - target) <= 1e-9 * target))
        return ramp_done and bool(np.all(np.abs(h["stress"][walls] - target) <= tolerance * target))

    def external_work(self) -> float:
        return float(self.pull()["work"].sum())

    # the step -------------------------------------------------------------------------------
    def force_commands(self, sim: Simulator) -> list:
        m, s = sim.model, sim.state
        return [recorded_launch(self.kernels.wall_contacts, m.n_spheres,
                                [self.W, m.x0, s.u, m.radius, self.wall_k, s.force, self._none, self._none,
                                 self._none, self._none], m.device)] + \
            self.membrane_commands(sim)

    def membrane_commands(self, sim: Simulator) -> list:
        """The membrane's pressure on its spheres (cylinders; none for a box)."""
        m, s = sim.model, sim.state
        cmds = []
        if self.membrane is not None:
            ids, weight = self.membrane
            cmds.append(recorded_launch(self.kernels.membrane_forces, len(self.membrane_ids),
                                        [self.W, self.n - 1, ids, weight, m.x0, s.u, s.v, s.dt,
                                         1 if sim.track_work else 0, s.force, s.driver_work], m.device))
        return cmds

    def update_commands(self, sim: Simulator) -> list:
        return [recorded_launch(self.kernels.update_walls, 1, [self.W, sim.state.dt, self._none, self._none,
                                                               self._none], sim.model.device)]

    def add_stiffness(self, sim: Simulator, k_t: wp.array) -> None:
        """Adds K_w on its axis to the spheres of the layer next to each wall (time step), on the
        device (kernels.walls wall_stiffness), at the wall positions of the host copy."""
        m = self.model
        if self._stiffness_inputs is None:      # float64 geometry, made once
            dev = m.device
            self._stiffness_inputs = (wp.array(m.centers - m.origin, dtype=wp.vec3d, device=dev),
                                      wp.array(m.radii, dtype=wp.float64, device=dev),
                                      wp.array(self._mirror, dtype=wp.float64, device=dev))
        x0, radius, mirror = self._stiffness_inputs
        where = np.zeros(WALLS_MAX)
        where[:self.n] = self.positions()
        wp.launch(self.kernels.wall_stiffness, m.n_spheres,
                  inputs=[self.W, wall_positions(*where), x0, sim.state.u, radius, mirror, float(m.r_max), k_t],
                  device=m.device)

    def elastic_energy(self, sim: Simulator, out: wp.array) -> None:
        """Adds the energy stored in the sphere-wall contacts (J) to ``out[0]`` (float64, on the
        device; measure.energy_terms reads it with the other terms)."""
        m, s = sim.model, sim.state
        wp.launch(self.kernels.wall_energy, m.n_spheres, inputs=[self.W, m.x0, s.u, m.radius, self.wall_k, out],
                  device=m.device)

    def state_dict(self) -> dict:
        """Every wall field (the servo's state included), for a checkpoint."""
        return {f"walls/{k}": v.copy() for k, v in self.pull().items()}

    def load_state_dict(self, arrays: dict) -> None:
        for k in FIELDS_F64 + FIELDS_I32:
            value = np.asarray(arrays[f"walls/{k}"])
            if value.shape != self.host[k].shape:
                raise ValueError(f"checkpoint field walls/{k} has shape {value.shape}, these walls need "
                                 f"{self.host[k].shape}.")
            self.host[k] = value.astype(self.host[k].dtype).copy()
        self.push()


ALL_DRIVEN = int(DRIVEN_X | DRIVEN_Y | DRIVEN_Z | DRIVEN_ROT)


class GluedPlatens:
    """The bottom and top layers (thickness ``layer``, default 1.5 R_max) move as rigid platens
    glued to the specimen: their spheres' velocities are imposed, so the platens can pull."""

    def __init__(self, model, layer: float | None = None):
        self.model = model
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
        self._sum = wp.zeros(3, dtype=wp.float64, device=model.device)
        self.speed = 0.0

    axes = ["z"]
    can_pull = True

    def drive_axial(self, sim, strain_rate: float) -> None:
        """The platens move together at ``strain_rate`` of the initial height (compression
        positive; negative pulls them apart)."""
        self.drive(sim, -strain_rate * 0.5 * self.height0)

    def control(self, axis, mode: str, **kw) -> None:
        raise ValueError(f"glued platens drive the axial strain only (drive_axial); axis {axis!r} mode {mode!r} "
                         "needs walls.")

    def drive(self, sim: Simulator, speed: float, affine: bool = True) -> None:
        """Platens move apart at ``speed`` each (m/s; negative: towards each other). ``affine``
        starts the free spheres on the matching linear velocity field, so there is no shock."""
        m = self.model
        z = m.centers[:, 2]
        zc = 0.5 * (z[self.top].mean() + z[self.bottom].mean())
        v = sim.state.v.numpy()
        if affine:
            v[:, 2] = speed * (z - zc) / (0.5 * self.height0)
        v[self.top] = 0.0
        v[self.bottom] = 0.0
        v[self.top, 2] = speed
        v[self.bottom, 2] = -speed
        sim.state.v.assign(v)
        self.speed = speed

    def reaction(self, sim: Simulator) -> float:
        """Axial force the specimen exerts on the top platen, N, compression positive."""
        return float(sim.fetch(self._sum, launch=lambda: self._launch_reaction(sim))[0][2])

    def _launch_reaction(self, sim) -> wp.array:
        self._sum.zero_()
        wp.launch(diagnostic_kernels(self.model.real).group_force, len(self.top),
                  inputs=[self.top_ids, sim.state.force, self._sum], device=self.model.device)
        return self._sum

    def read_ahead(self, sim) -> None:
        """The reaction and the displacements, launched and queued for the next measure."""
        sim.queue_ahead(self._launch_reaction(sim), sim.state.u)

    def height(self, sim: Simulator) -> float:
        u, = sim.fetch(sim.state.u)
        return self.height0 + float(u[self.top, 2].mean() - u[self.bottom, 2].mean())

    def measure(self, sim, extensions: dict, axial_area: float) -> dict:
        """Axial strain from the platens' distance, stress from the top platen's reaction over
        the current area (``axial_area``); the sides are free."""
        height = self.height(sim)
        return {"axial_strain": -(height - self.height0) / self.height0,
                "axial_stress": self.reaction(sim) / axial_area, "lateral_stress": 0.0}

    def force_commands(self, sim):
        return []

    def update_commands(self, sim):
        return []

    def add_stiffness(self, sim, k_t):
        return None

    def elastic_energy(self, sim, out) -> None:
        """The platens store no energy of their own (their spheres' links hold it)."""

    def external_work(self) -> float:
        return 0.0           # the work on driven spheres is the State's driver_work

    def state_dict(self) -> dict:
        return {"speed": np.array([self.speed])}

    def load_state_dict(self, arrays: dict) -> None:
        self.speed = float(np.asarray(arrays["speed"]).ravel()[0])
