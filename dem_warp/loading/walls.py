"""Walls, platens and a membrane with a servo, and their packed set.

Walls and platens with a servo, and a membrane (MODEL.md §6): the six walls of a box specimen, or
the two platens and the membrane of a cylinder, placed touching the outermost spheres; each wall
strain-controlled (moves at a velocity), stress-controlled (servo) or off. The axial direction is
z; strain rates and stresses are compression positive.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from dem_warp.loading.device import LoadingDevice
from dem_warp.kernels import recorded_launch
from dem_warp.kernels.precision import numpy_of
from dem_warp.kernels.walls import (RADIAL, SHAPE_BOX, SHAPE_CYLINDER, WALL_OFF, WALL_PRESSURE, WALL_STRESS,
                                    WALL_VELOCITY, WALLS_MAX, WallSet, wall_kernels, wall_positions)

MODES = {"off": int(WALL_OFF), "strain": int(WALL_VELOCITY), "stress": int(WALL_STRESS),
         "pressure": int(WALL_PRESSURE)}
FIELDS_F64 = ("pos0", "disp", "vel", "target", "target_rate", "target_final", "ratio", "gain", "max_speed", "force",
              "stiffness", "reaction", "stress", "target_now", "area", "work", "radius")
FIELDS_I32 = ("axis", "side", "mode", "source")
# the fields the step writes (kernels.walls: update_walls, wall_contacts); the host writes the
# others, and only through push(), so its copies of them are always current
DEVICE_FIELDS = ("disp", "vel", "target", "target_now", "force", "stiffness", "reaction", "stress", "area", "work")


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


class Walls(LoadingDevice):
    """Walls of a box (``shape='box'``: x-, x+, y-, y+, z-, z+) or platens z-, z+ and a membrane
    (``shape='cylinder'``), placed touching the outermost spheres. Each wall is strain-controlled
    (moves at a velocity), stress-controlled (servo) or off."""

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
        self.values = {k: np.zeros(n) for k in FIELDS_F64}
        self.values.update({k: np.zeros(n, dtype=np.int32) for k in FIELDS_I32})
        self.values["radius"] = np.array([self.radius0])
        self.values["axis"][:] = axes
        self.values["side"][:] = sides
        self.values["source"][:] = -1
        self.values["pos0"][:] = pos0
        self.values["gain"][:] = 0.05
        self.W = WallSet()
        for k in FIELDS_F64:
            setattr(self.W, k, wp.array(self.values[k], dtype=wp.float64, device=dev))
        for k in FIELDS_I32:
            setattr(self.W, k, wp.array(self.values[k], dtype=wp.int32, device=dev))
        self.W.shape = int(SHAPE_BOX if shape == "box" else SHAPE_CYLINDER)
        self.kernels = wall_kernels(model.real)
        self._none = wp.zeros(1, dtype=wp.int32, device=dev)     # the batched kernels' arrays, unused here
        self._mirror = mirror_stiffness(model)       # float64, for the time step after each rebuild
        self._stiffness_inputs = None
        self.wall_k = wp.array(self._mirror.astype(numpy_of(model.real)), dtype=model.real, device=dev)
        self.membrane = None
        self.host = self._pulled = None     # bind(), pull()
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
    def drive_axial(self, strain_rate: float) -> None:
        """The platens z move together at ``strain_rate`` of the initial height (compression
        positive; negative pulls them apart)."""
        self.control("z", "strain", speed=strain_rate * 0.5 * self.height0)

    def walls_of(self, axis: int | str) -> list[int]:
        code = {"x": 0, "y": 1, "z": 2, "radial": int(RADIAL), "lateral": -1}.get(axis, axis)
        if code == -1:
            return [w for w in range(self.n) if self.values["axis"][w] != 2]
        return [w for w in range(self.n) if self.values["axis"][w] == code]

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
        h = self.values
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

    def bind(self, host) -> None:
        """Called by ``Simulator.add_loading``: reads wait for that simulator's launches."""
        self.host, self._pulled = host, None

    def _read_key(self):
        host = self.host
        return None if host is None else (host.state.step, host.launches)

    def push(self) -> None:
        for k in FIELDS_F64 + FIELDS_I32:
            getattr(self.W, k).assign(self.values[k])
        self._pulled = self._read_key()          # host and device agree until the next launch

    def gather(self) -> wp.array:
        """The fields the step writes, packed into one array (one copy reads them all)."""
        wp.launch(self.kernels.gather_walls, self.n, inputs=[self.W], outputs=[self._gathered],
                  device=self.model.device)
        return self._gathered

    def read_ahead(self) -> None:
        """The packed fields, launched and queued for the next pull (Simulator.read_ahead)."""
        self.host.readback.queue_ahead(self.gather())

    def pull(self) -> dict:
        """The host copy, current: the fields the step writes are read back in one copy (one
        synchronisation on CUDA), and not again until the simulator has launched steps since."""
        key = self._read_key()
        if key is not None and key == self._pulled:
            return self.values
        read = self.host.readback.fetch(self._gathered, launch=self.gather)[0] if key is not None else \
            self.gather().numpy()
        for i, k in enumerate(DEVICE_FIELDS):
            self.values[k] = read[i].copy()
        self._pulled = key
        return self.values

    # geometry (host) ------------------------------------------------------------------------
    def positions(self) -> np.ndarray:
        return self.values["pos0"] + self.values["disp"]

    def span(self, axis: int) -> tuple[float, float]:
        """(current, initial) distance between the two walls of an axis, m."""
        lo, hi = self.walls_of(axis)
        p = self.positions()
        return float(p[hi] - p[lo]), float(self.values["pos0"][hi] - self.values["pos0"][lo])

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

    def measure(self, extensions: dict, axial_area: float) -> dict:
        """Axial strain between the platens, mean stress on each axis' active walls; the walls
        that are off follow the specimen's faces (the gauges' ``extensions``) first."""
        self.follow_specimen({k: v for k, v in extensions.items() if k != 2})
        h = self.values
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
    def force_commands(self) -> list:
        m, s = self.host.model, self.host.state
        return [recorded_launch(self.kernels.wall_contacts, m.n_spheres,
                                [self.W, m.x0, s.u, m.radius, self.wall_k, s.force, self._none, self._none,
                                 self._none, self._none], m.device)] + self.membrane_commands()

    def membrane_commands(self) -> list:
        """The membrane's pressure on its spheres (cylinders; none for a box)."""
        m, s = self.host.model, self.host.state
        cmds = []
        if self.membrane is not None:
            ids, weight = self.membrane
            cmds.append(recorded_launch(self.kernels.membrane_forces, len(self.membrane_ids),
                                        [self.W, self.n - 1, ids, weight, m.x0, s.u, s.v, s.dt,
                                         1 if self.host.options.physics.track_energy else 0, s.force, s.driver_work],
                                        m.device))
        return cmds

    def update_commands(self) -> list:
        return [recorded_launch(self.kernels.update_walls, 1, [self.W, self.host.state.dt, self._none, self._none,
                                                               self._none], self.model.device)]

    def add_stiffness(self, k_t: wp.array) -> None:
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
                  inputs=[self.W, wall_positions(*where), x0, self.host.state.u, radius, mirror, float(m.r_max), k_t],
                  device=m.device)

    def add_boundary_moments(self, moment: wp.array) -> None:
        m, s = self.model, self.host.state
        wp.launch(self.kernels.wall_moments, m.n_spheres, inputs=[self.W, m.x0, s.u, m.radius, self.wall_k, moment],
                  device=m.device)
        if self.membrane is not None:
            ids, weight = self.membrane
            wp.launch(self.kernels.membrane_moments, len(self.membrane_ids),
                      inputs=[self.W, self.n - 1, ids, weight, m.x0, s.u, m.radius, moment], device=m.device)

    def elastic_energy(self, out: wp.array) -> None:
        """Adds the energy stored in the sphere-wall contacts (J) to ``out[0]`` (float64, on the
        device; the measurement reads it with the other terms)."""
        m, s = self.model, self.host.state
        wp.launch(self.kernels.wall_energy, m.n_spheres, inputs=[self.W, m.x0, s.u, m.radius, self.wall_k, out],
                  device=m.device)

    def state_dict(self) -> dict:
        """Every wall field (the servo's state included), for a checkpoint."""
        return {f"walls/{k}": v.copy() for k, v in self.pull().items()}

    def load_state_dict(self, arrays: dict) -> None:
        for k in FIELDS_F64 + FIELDS_I32:
            value = np.asarray(arrays[f"walls/{k}"])
            if value.shape != self.values[k].shape:
                raise ValueError(f"checkpoint field walls/{k} has shape {value.shape}, these walls need "
                                 f"{self.values[k].shape}.")
            self.values[k] = value.astype(self.values[k].dtype).copy()
        self.push()

    # batches ------------------------------------------------------------------------------------
    def pack_key(self):
        """Walls of one shape pack (the batch's one WallSet)."""
        return ("walls", self.shape, self.n)

    @classmethod
    def pack(cls, members: list, model, state) -> "PackedWalls":
        return PackedWalls(members, model, state)


class PackedWalls:
    """The walls of several scenes of a batch (one shape), in one WallSet: one sphere-wall launch
    and one wall-update launch per step for all of them, instead of two per scene; the membranes
    launch per scene. Each scene's Walls keeps its host logic (control, servo targets,
    measurement, checkpoints) on views of these arrays."""

    def __init__(self, members: list, model, state):
        self.fields = FIELDS_F64 + FIELDS_I32
        self.model, self.state = model, state
        dev = model.device
        self.groups: dict[int, int] = {}       # place -> group
        self.members: list[list] = []          # [place, Walls, first wall, active]
        first = 0
        for place, walls, _ in members:
            self.groups[place] = len(self.members)
            self.members.append([place, walls, first, True])
            first += walls.n
        self.count = len(self.members)
        total = first
        self.W = WallSet()
        like = members[0][1]
        for key in self.fields:
            size = self.count if key == "radius" else total
            setattr(self.W, key, wp.zeros(size, dtype=getattr(like.W, key).dtype, device=dev))
        self.W.shape = like.W.shape
        self.first = wp.array(np.array([m[2] for m in self.members] + [total], np.int32), dtype=wp.int32, device=dev)
        self.dt_index = wp.array(np.array([spheres[0] for _, _, spheres in members], np.int32), dtype=wp.int32,
                                 device=dev)
        self.active = wp.array(np.ones(self.count, np.int32), dtype=wp.int32, device=dev)
        group = np.full(model.n_spheres, -1, np.int32)
        for g, (_, _, (s0, s1)) in enumerate(members):
            group[s0:s1] = g
        self.group = wp.array(group, dtype=wp.int32, device=dev)
        self.wall_k = wp.zeros(model.n_spheres, dtype=model.real, device=dev)
        for place, walls, spheres in members:
            self.adopt(place, walls, spheres)
        self.kernels = wall_kernels(model.real, batched=True)

    def adopt(self, place: int, walls, spheres: tuple[int, int]) -> bool:
        """Walls of the scene now in ``place`` join: their values copied in, then viewed. False
        (and nothing done) where they do not fit the place's (another shape or count), or the
        place was not one of this set's."""
        g = self.groups.get(place)
        if g is None:
            return False
        _, like, w0, _ = self.members[g]
        if walls.pack_key() != like.pack_key():
            return False
        self.members[g][1] = walls
        w1 = w0 + walls.n
        for key in self.fields:
            whole = getattr(self.W, key)
            view = whole[g:g + 1] if key == "radius" else whole[w0:w1]
            view.assign(getattr(walls.W, key).numpy())
            setattr(walls.W, key, view)
        s0, s1 = spheres
        view = self.wall_k[s0:s1]
        view.assign(walls.wall_k.numpy())
        walls.wall_k = view
        self.set_active(place, True)
        return True

    def set_active(self, place: int, on: bool) -> None:
        g = self.groups.get(place)
        if g is not None:
            self.members[g][3] = on
            self.active[g:g + 1].fill_(1 if on else 0)

    def force_commands(self) -> list:
        m, s = self.model, self.state
        cmds = [recorded_launch(self.kernels.wall_contacts, m.n_spheres,
                                [self.W, m.x0, s.u, m.radius, self.wall_k, s.force, self.group, self.first, m.flags,
                                 self.active], m.device)]
        return cmds + [cmd for _, walls, _, on in self.members if on for cmd in walls.membrane_commands()]

    def update_commands(self) -> list:
        return [recorded_launch(self.kernels.update_walls, self.count,
                                [self.W, self.state.dt, self.first, self.dt_index, self.active], self.model.device)]
