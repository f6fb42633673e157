"""The Simulator: a Stepper and the host work between its chunks.

The simulator of a run (MODEL.md §5): a :class:`~dem_warp.core.stepper.Stepper` that launches
steps, and the host work between chunks of them: one read-back (core.readback) for the divergence
guard (core.guard) and the Verlet skin test of the contact rows (core.contact_rows), the chunk
length (core.chunks), the critical time step (core.time_step), and the state a checkpoint keeps.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import warp as wp

from dem_warp.core.chunks import ChunkLength
from dem_warp.core.contact_rows import ContactRows
from dem_warp.core.guard import Guard
from dem_warp.core.readback import ReadBack
from dem_warp.core.state import State
from dem_warp.core.stepper import StepOptions, Stepper
from dem_warp.core.time_step import CriticalTimeStep, TimeStep
from dem_warp.scene.materials import Compaction, LinkLaw, MomentLaw
from dem_warp.scene.params import Physics, Solver, options as options_of
from dem_warp.kernels.constants import STATUS_NONFINITE
from dem_warp.kernels.energy import energy_kernels
from dem_warp.kernels.measurement import measurement_kernels
from dem_warp.kernels.reductions import reduction_kernels, reduction_launch


def run_options(solver: Solver | None, physics: Physics | None, law: LinkLaw | None, given: dict):
    """The [solver] and [physics] options of a run: ``solver`` and ``physics`` (default: the
    declared ones) with the fields that ``given`` names by their scene names, and ``law``'s two
    readings. A name that is neither is refused."""
    given = dict(given)
    if law is not None:
        law.check()
        given.update(softening_shear=law.softening_shear, shear_rupture=law.shear_rupture)
    if "time_step" in given and given["time_step"] is None:
        given["time_step"] = 0.0          # None, as 0: the p rule
    for name in ("device", "precision"):
        if name in given:
            raise TypeError(f"{name!r} is the model's (Model.from_spheres), not the simulator's.")
    solver = options_of(Solver, {**vars(solver or Solver()), **given})
    physics = options_of(Physics, {**vars(physics or Physics()), **given})
    unknown = set(given) - set(vars(solver)) - set(vars(physics))
    if unknown:
        raise TypeError(f"unknown run options {sorted(unknown)}: the [solver] and [physics] keys are "
                        f"{sorted(set(vars(solver)) | set(vars(physics)))}.")
    return solver, physics


class Simulator:
    """Runs a :class:`~dem_warp.core.model.Model` from a :class:`~dem_warp.core.state.State`.

    The options are the scene's [solver] and [physics] keys (dem_warp.scene.params, their
    meaning and defaults in docs/REFERENCE.md): ``solver`` and ``physics`` objects, or their
    fields by name (``Simulator(model, damping=0.2, contacts=False)``; ``time_step=None`` is the p
    rule, as 0). ``law`` (dem_warp.scene.materials.LinkLaw) sets the two readings of the cohesive
    law at once; ``compaction`` (Compaction) switches compaction on with those constants, and
    ``moment_law`` (dem_warp.scene.materials.MomentLaw) the moment law with its. The
    model sets the device and precision. Not scene keys: ``max_contact_capacity`` (rows widen to at
    most this, default the larger of 64 and contact_capacity), ``energy_growth`` (the guard's
    factor, core.guard), ``use_graph`` (CUDA graphs) and ``stepping`` (False: a scene of a batch,
    whose steps the batch's stepper launches).

    Loading devices (dem_warp.loading.device.LoadingDevice) join with :meth:`add_loading`;
    ``readback``, ``guard``, ``contact_rows``, ``time_step`` and ``stepper`` are the parts.
    """

    def __init__(self, model, state: State | None = None, *, solver: Solver | None = None,
                 physics: Physics | None = None, compaction: Compaction | None = None, law: LinkLaw | None = None,
                 moment_law: MomentLaw | None = None, max_contact_capacity: int | None = None, energy_growth: float = 100.0, use_graph: bool = True,
                 stepping: bool = True, **options):
        self.solver, physics = run_options(solver, physics, law, options)
        s = self.solver
        self.max_contact_capacity = int(max(64, s.contact_capacity) if max_contact_capacity is None
                                        else max_contact_capacity)
        if self.max_contact_capacity < s.contact_capacity:
            raise ValueError(f"max_contact_capacity = {self.max_contact_capacity} is below contact_capacity = "
                             f"{s.contact_capacity}.")
        self.options = StepOptions.of(physics, s.damping, s.link_kernel, model.device, compaction, moment_law)
        self.model = model
        self.device = model.device
        track = self.options.physics.track_energy
        self.state = state if state is not None else State(model, s.contact_capacity,
                                                           compaction=self.options.compaction is not None,
                                                           track_energy=track,
                                                           moment_law=self.options.moment_law is not None)
        if ((self.options.compaction is not None and not self.state.compaction) or (track and not self.state.track_energy)
                or (self.options.moment_law is not None and not self.state.moment_law)):
            raise ValueError("the State was made without the arrays this run needs: make it with "
                             "State(model, compaction=..., track_energy=..., moment_law=...) matching the Simulator.")
        self.loadings: list = []
        self.on_invalidate: Callable[[], None] | None = None    # a scene of a batch: the batch's step changes
        self.stepper = Stepper(model, self.state, self.options, use_graph=use_graph) if stepping else None
        self.readback = ReadBack(self.device)
        L = model.links
        self.guard = Guard(energy_growth, Guard.floor_of(L.k_n.numpy(), L.d_eq.numpy()) if L.count else 0.0)
        self.chunking = ChunkLength(s.chunk)
        self.skin = s.skin * model.r_min
        self.kinetic = wp.zeros(1, dtype=wp.float64, device=self.device)
        self.record_reads: list[Callable[[], None]] = []     # what a record reads, to queue (read_ahead)
        self.ahead = None            # the arrays of the next host check, its reductions launched
        self.call_ends = False       # the chunk launched last ends a chunks() call
        self.contact_rows = ContactRows(model, self.state, contact_radius=physics.contact_interaction_radius,
                                        skin=self.skin, max_capacity=self.max_contact_capacity,
                                        on_widen=self.invalidate) if physics.contacts else None
        self.estimate = CriticalTimeStep(model)
        if self.contact_rows is not None:
            self.contact_rows.rebuild()
        self.time_step = TimeStep(self.state, model.real, s.safety_factor, s.time_step or None)
        critical = self.critical_time_step()
        if s.time_step == 0.0 and not np.isfinite(critical):
            raise ValueError("no link or touching contact gives any stiffness, so the critical time step is "
                             "undefined: give time_step explicitly.")
        self.time_step.follow(critical)

    # what users read ----------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return self.time_step.dt

    @property
    def dt_critical(self) -> float:
        return self.time_step.critical

    @property
    def dt_history(self) -> list:
        return self.time_step.history

    @property
    def chunk(self) -> int:
        """Steps between two host checks: the one asked for, halved while the motion per chunk
        is large against the skin and doubled back when it slows (core.chunks)."""
        return self.chunking.now

    @chunk.setter
    def chunk(self, steps: int) -> None:
        self.chunking.ask(steps)

    @property
    def link_kernel(self) -> str:
        return self.options.link_kernel

    @property
    def damping(self) -> float:
        return self.options.damping

    @property
    def rebuilds(self) -> int:
        """Contact rebuilds so far."""
        return self.contact_rows.rebuilds if self.contact_rows is not None else 0

    @property
    def launches(self) -> int:
        """Launch calls so far (host copies of device state are stale after one)."""
        return self.stepper.launches if self.stepper is not None else 0

    # configuration ------------------------------------------------------------------------------
    def add_loading(self, device) -> None:
        """Adds a loading device (walls, platens, membrane); the time step then includes its stiffness."""
        self.loadings.append(device)
        device.bind(self)
        if self.stepper is not None:
            self.stepper.set_devices(self.loadings)
        self.invalidate()
        self.time_step.follow(self.critical_time_step())

    def invalidate(self) -> None:
        """Call after changing what the step launches (a device's mode, the rows' arrays)."""
        if self.stepper is not None:
            self.stepper.invalidate()
        if self.on_invalidate is not None:
            self.on_invalidate()

    def critical_time_step(self) -> float:
        """min over spheres and directions of sqrt(m / K_eq) from the links, touching contacts and
        loading devices (core.time_step)."""
        shares = self.stepper.shares if self.stepper is not None else None
        return self.estimate(self.state, self.options, self.loadings, shares)

    def set_time_step(self, dt: float) -> None:
        """dt (s) for the steps from now on; ``dt_history`` keeps (step, time, dt) of each change."""
        self.time_step.set(dt)

    def fix_time_step(self, dt: float) -> None:
        """dt (s) fixed from now on: rebuilds no longer lower it to p times the estimate."""
        self.time_step.fixed = float(dt)
        self.time_step.set(dt)

    def time_of_steps(self, steps) -> np.ndarray:
        """The time (s) at the end of each of ``steps``, exact across time-step changes."""
        return self.time_step.times_of(steps)

    # stepping -----------------------------------------------------------------------------------
    def launch_steps(self, steps: int) -> None:
        """Launch ``steps`` steps as the run does (one captured graph on CUDA), with no check."""
        self.stepper.launch_steps(steps)

    def evaluate_forces(self) -> None:
        """Forces and torques of the current configuration, without moving anything."""
        self.stepper.evaluate_forces()

    def run(self, steps: int, on_chunk: Callable[["Simulator"], None] | None = None) -> None:
        """Advance ``steps`` steps; ``on_chunk(sim)`` is called after every chunk (protocols, output)."""
        for n in self.chunks(steps, on_chunk):
            self.launch_steps(n)

    def chunks(self, steps: int, on_chunk: Callable[["Simulator"], None] | None = None):
        """``steps`` steps as chunks: yields each chunk's length for the caller to launch (one
        scene: :meth:`run`; a batch of scenes: dem_warp.apps.batch, which steps them all at once),
        then does the host check after it. Rebuilds and time-step changes happen between chunks."""
        s = self.state
        done = 0
        if self.guard.last_energy is None:
            self.guard.last_energy = self.kinetic_energy(free_only=True)
        while done < steps:
            if self.contact_rows is not None and self.contact_rows.need_rebuild:
                self.contact_rows.rebuild()
                self.time_step.lower(self.critical_time_step())
            n = min(self.chunk, steps - done)
            if self.contact_rows is not None:
                wp.copy(s.u_chunk, s.u)
            self.call_ends = done + n >= steps
            yield n
            done += n
            s.step += n
            s.time += n * self.dt
            self.after_chunk(n)
            if on_chunk is not None:
                on_chunk(self)

    # the host check after a chunk ---------------------------------------------------------------
    def check_arrays(self, shared: bool = False) -> list:
        """Launches the reductions of the host check after a chunk (the guard's kinetic energy, the
        skin test's motion); the arrays it reads back. ``shared``: a batch launches those two for
        all its scenes at once (:meth:`shared_checks`), so only the skin fit's, if any."""
        if not shared:
            self.launch_kinetic_energy(free_only=True)
        arrays = [self.state.status, self.kinetic]
        if self.contact_rows is not None:
            arrays += self.contact_rows.reductions(motion=not shared)
        return arrays

    def shared_checks(self) -> list:
        """The arrays of the host check whose values a batch's one launch gives every scene."""
        return [self.kinetic] + ([self.contact_rows.motion] if self.contact_rows is not None else [])

    def read_ahead(self, shared: bool = False) -> None:
        """For a scene of a batch whose chunk has just ended: the reductions of its host check
        launched and their copies queued, not waited for, and, when the chunk ends a ``chunks``
        call (a protocol records then), the reads of ``record_reads`` too. The batch waits once for
        all its scenes; :meth:`after_chunk` and the records then read them with no wait of their
        own. ``shared``: the batch gives the values of :meth:`shared_checks` after its wait
        (``readback.give``) instead."""
        self.ahead = self.check_arrays(shared)
        own = self.ahead
        if shared:
            common = {id(a) for a in self.shared_checks()}
            own = [a for a in own if id(a) not in common]
        self.readback.queue_ahead(*own)
        if self.call_ends:
            for queue_reads in self.record_reads:
                queue_reads()

    def drop_ahead(self) -> None:
        """Read-backs queued and not read: stale once the device steps again."""
        self.ahead = None
        self.readback.drop_ahead()

    def after_chunk(self, steps: int) -> None:
        """The host check after a chunk of ``steps``: the divergence guard and the skin test, from
        one read-back (queued already by :meth:`read_ahead` in a batch); the chunk length follows
        the motion against the skin."""
        queued, self.ahead = self.ahead, None
        host = self.readback.fetch(*(queued if queued is not None else self.check_arrays()))
        self.guard.check(host[0][STATUS_NONFINITE] > 0, float(host[1][0]), step=self.state.step, dt=self.dt,
                         dt_critical=self.dt_critical, damping=self.damping, driven=bool(self.loadings))
        if self.contact_rows is not None:
            growth = self.contact_rows.check(host[2:], steps, self.readback.read)
            self.chunking.follow(growth, steps, self.skin)

    # energies and link strains ------------------------------------------------------------------
    def launch_kinetic_energy(self, free_only: bool, out: wp.array | None = None) -> None:
        """The kinetic energy summed into ``out[0]`` (float64; default: this simulator's own
        buffer, zeroed first), not read; ``free_only`` leaves out the degrees of freedom a
        protocol drives."""
        m, s = self.model, self.state
        if out is None:
            out = self.kinetic
            out.zero_()
        reduction_launch(energy_kernels(m.real).kinetic_energy, m.n_spheres,
                         [m.mass, m.inertia, s.v, s.w, m.flags, int(free_only), out], self.device)

    def kinetic_energy(self, free_only: bool = False) -> float:
        """Kinetic energy, J; ``free_only`` leaves out the degrees of freedom a protocol drives."""
        self.launch_kinetic_energy(free_only)
        return float(self.kinetic.numpy()[0])

    def mechanical_energy(self) -> float:
        """Kinetic plus recoverable elastic energy of the links, J (float64 sums)."""
        s, L = self.state, self.model.links
        if not L.count:
            return self.kinetic_energy()
        self.kinetic.zero_()
        wp.launch(energy_kernels(self.model.real).link_elastic_energy, L.count,
                  inputs=[L.a, L.b, L.d0, L.d_eq, L.k_s, s.link_state, s.link_shear, s.link_f_n, s.u, self.kinetic],
                  device=self.device)
        return float(self.kinetic.numpy()[0]) + self.kinetic_energy()

    def link_strains(self) -> np.ndarray:
        """(D_ab - D_eq) / D_eq of every link, positive in extension."""
        m, s, L = self.model, self.state, self.model.links
        out = wp.zeros(L.count, dtype=m.real, device=self.device)
        wp.launch(measurement_kernels(m.real).link_strain, L.count, inputs=[L.a, L.b, L.d0, L.d_eq, s.u, out],
                  device=self.device)
        return out.numpy()

    def largest_displacement(self) -> float:
        """max |u| over the spheres, m (one reduction; the precision checks use it)."""
        out = wp.zeros(1, dtype=self.model.real, device=self.device)
        reduction_launch(reduction_kernels(self.model.real).largest_length, self.model.n_spheres, [self.state.u, out],
                         self.device)
        return float(out.numpy()[0])

    # checkpoints --------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything a resumed run needs of the simulator: the State's arrays, step and time, and
        the adaptive scalars (time step, chunk length, guard, contact rows)."""
        scalars = {**self.time_step.state_dict(), **self.chunking.state_dict(), **self.guard.state_dict()}
        if self.contact_rows is not None:
            scalars["contact_rows"] = self.contact_rows.state_dict()
        return {"arrays": self.state.arrays(), "step": self.state.step, "time": self.state.time, "scalars": scalars}

    def load_state_dict(self, d: dict) -> None:
        """Inverse of :meth:`state_dict`; only the fields it names are set, each with its type."""
        self.state.restore(d["arrays"])
        self.state.step = int(d["step"])
        self.state.time = float(d["time"])
        if "clock" not in d["arrays"]:       # a checkpoint written before the device clock
            self.state.clock.fill_(self.state.step)
        sc = d["scalars"]
        self.chunking.load_state_dict(sc)
        self.guard.load_state_dict(sc)
        if self.contact_rows is not None:
            self.contact_rows.load_state_dict(sc["contact_rows"])
        self.time_step.load_state_dict(sc)
        self.invalidate()

