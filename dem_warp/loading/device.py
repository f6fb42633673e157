"""The LoadingDevice contract: what every caller may use of a device.

The contract of a loading device (MODEL.md §6): what the runner, the measurement, the time step,
the stepper, checkpoints and batches use of walls, platens and membranes, glued platens, or a
future periodic cell. Nothing calls a device through anything else.

Compression positive throughout: ``drive_axial(rate)`` with rate > 0 shortens the specimen along
z. A device is bound once to the simulator that runs it (:meth:`LoadingDevice.bind`) and uses of
it only what :class:`DeviceHost` names.
"""
from __future__ import annotations

from typing import Hashable, Protocol


class DeviceHost(Protocol):
    """What a device may use of the simulator it is bound to (dem_warp.core.simulator.Simulator)."""

    model: object        # the Model (its static arrays and host geometry)
    state: object        # the State (u, v, force, dt, driver_work)
    readback: object     # core.readback.ReadBack: fetch / queue_ahead of small device arrays
    options: object      # core.stepper.StepOptions (physics.track_energy)
    launches: int        # launch calls so far: host copies of device state are stale after one


class PackedDevices(Protocol):
    """Several scenes' devices of one kind stepped as one set in a batch (:meth:`LoadingDevice.pack`)."""

    def force_commands(self) -> list: ...
    def update_commands(self) -> list: ...
    def set_active(self, place: int, on: bool) -> None: ...
    def adopt(self, place: int, device: "LoadingDevice", spheres: tuple[int, int]) -> bool: ...


class LoadingDevice:
    """Base of every loading device: the members every caller may use. The step calls
    ``force_commands`` after the interaction forces and ``update_commands`` after the integration
    (recorded launches); the critical time step adds ``add_stiffness``; ``measure`` gives a curve
    point's axial strain and stresses; ``state_dict`` / ``load_state_dict`` are what a checkpoint
    keeps; ``pack_key`` and ``pack`` let a batch step the devices of many scenes as one."""

    axes: tuple[str, ...] = ()     # axes the device can drive: 'z' and 'x', 'y' or 'radial'
    can_pull: bool = False         # tension is possible (glued); walls lose contact instead
    height0: float = 0.0           # initial height between the axial platens, m

    def bind(self, host: DeviceHost) -> None:
        """Called once by ``Simulator.add_loading``: the simulator that runs this device."""
        self.host = host

    # what the runner asks -----------------------------------------------------------------------
    def drive_axial(self, strain_rate: float) -> None:
        """The axial platens move together at ``strain_rate`` of the initial height (compression
        positive; negative pulls them apart)."""
        raise NotImplementedError

    def control(self, axis: str, mode: str, **kw) -> None:
        """How the walls of ``axis`` are driven: 'strain', 'stress', 'pressure' (a membrane) or
        'off' (dem_warp.loading.walls.Walls.control gives the arguments)."""
        raise ValueError(f"{type(self).__name__} drives the axial strain only (drive_axial); axis {axis!r} mode "
                         f"{mode!r} needs walls.")

    def stresses_reached(self, axes, target: float, tolerance: float) -> bool:
        """The stress ramps of ``axes`` are done and every wall is within ``tolerance`` of ``target``."""
        raise ValueError(f"{type(self).__name__} holds no stress; a stress-controlled phase needs walls.")

    # what the measurement asks ------------------------------------------------------------------
    def measure(self, extensions: dict, axial_area: float) -> dict:
        """The curve point's axial strain, axial and lateral stresses (Pa, compression positive),
        given the gauges' ``extensions`` and the current ``axial_area``."""
        raise NotImplementedError

    def read_ahead(self) -> None:
        """What :meth:`measure` reads from the device, launched and queued (``host.readback``), so
        that a batch waits once for all its scenes."""

    def elastic_energy(self, out) -> None:
        """Adds the energy the device stores (J) to ``out[0]`` (float64, on the device)."""

    def external_work(self) -> float:
        """Work done by the device on the specimen so far, J (beyond what the State's driver_work
        sums on driven spheres)."""
        return 0.0

    # what the step and the time step ask --------------------------------------------------------
    def force_commands(self) -> list:
        return []

    def update_commands(self) -> list:
        return []

    def add_stiffness(self, k_t) -> None:
        """Adds the device's stiffness on each sphere (N/m, per axis) to ``k_t`` (the time step)."""

    # what the fields ask ------------------------------------------------------------------------
    def add_boundary_moments(self, moment) -> None:
        """Adds, for each sphere, the sum of (P_c - G_i) (x) f over the device's forces on it at
        their points P_c (N m; ``moment``: float64 3x3 per sphere, on the device) for the
        Love-Weber stress (kernels.stress). Glued platens add nothing: they hold their spheres
        at the centre."""

    # checkpoints and batches --------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, arrays: dict) -> None:
        pass

    def pack_key(self) -> Hashable | None:
        """Devices of several scenes with one equal key can be stepped as one set (:meth:`pack`);
        None: this one steps alone."""
        return None

    @classmethod
    def pack(cls, members: list, model, state) -> PackedDevices:
        """The devices ``members`` ((place, device, sphere range) of each scene, equal pack keys)
        as one set over a batch's packed ``model`` and ``state``."""
        raise NotImplementedError(f"{cls.__name__} does not pack")
