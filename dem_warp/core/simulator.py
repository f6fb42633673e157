"""The stepper: runs the explicit loop in chunks (MODEL.md §5).

One step: clear forces, link forces, contact forces (when the scene has contacts), the
protocol's own force kernels, then the leapfrog update. Steps run in chunks of ``chunk``
steps with no host synchronisation inside a chunk; on CUDA a chunk is one captured graph.
After each chunk one small read-back serves the divergence guard and the Verlet-skin test
that decides when the contact rows are rebuilt.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import warp as wp

from dem_warp.core.contact_rows import ContactRows
from dem_warp.core.guard import check_run_parameters, diagnose
from dem_warp.scene.materials import LinkLaw
from dem_warp.core.model import check_share_memory
from dem_warp.scene.params import LINK_KERNELS  # noqa: F401  (declared with the scene keys; imported from here too)
from dem_warp.scene.params import Solver        # the defaults below are the scene's [solver] keys
from dem_warp.kernels import recorded_launch
from dem_warp.kernels.compaction import compaction_law
from dem_warp.kernels.constants import STATUS_NONFINITE
from dem_warp.kernels.contacts import contact_kernel
from dem_warp.kernels.diagnostics import diagnostic_kernels, reduction_launch
from dem_warp.kernels.integrate import leapfrog_kernel
from dem_warp.kernels.links import link_arrays, link_kernels
from dem_warp.kernels.precision import numpy_of
from dem_warp.kernels.shear_law import SOFTENING_SHEAR
from dem_warp.core.state import State
from dem_warp.core.time_step import CriticalTimeStep

GATHERED = ("gather", "per_link_gather")


MAX_GRAPHS = 12     # captured step counts kept as they come; more are sums of powers of two


def graph_lengths(steps: int, captured) -> list[int]:
    """The captured graphs that launch ``steps`` steps: one of exactly ``steps`` while few lengths
    are captured (a scene's chunk and its remainders), else powers of two summing to it, so a
    batch whose scenes end their chunks at ever other steps captures at most ~log2(chunk) more
    graphs instead of one per length (each capture costs a Python launch per kernel)."""
    if steps in captured or len(captured) < MAX_GRAPHS:
        return [steps]
    return [1 << b for b in range(steps.bit_length() - 1, -1, -1) if steps >> b & 1]


class Simulator:
    """Runs a :class:`~dem_warp.core.model.Model` from a :class:`~dem_warp.core.state.State`.

    Parameters (SI):
      safety_factor   p of dt = p min sqrt(m / K_eq), in (0, 1] (thesis eq. 3.11)
      damping         Cundall local damping coefficient, in [0, 1)
      time_step       fixed dt in s instead of the p rule (checked by the divergence guard)
      contacts        search and compute new contacts between unlinked spheres
      rotations       integrate rotations (off: spheres only translate, no torques)
      contact_interaction_radius  lambda_c (MODEL.md §3)
      skin            Verlet skin as a fraction of R_min
      contact_capacity  contact slots per sphere to start with; a rebuild that needs more widens
                      every row (by 25 % over the need) up to ``max_contact_capacity`` (default
                      the larger of 64 and contact_capacity), beyond which the run stops with an error
      chunk           steps between two host checks (one CUDA graph)
      energy_growth   divergence if the free kinetic energy grows more than this factor in one
                      chunk (two chunks in a row when loads drive the specimen and dt is
                      within the critical estimate)
      link_kernel     'per_sphere' (a thread per sphere over its links, a's sum in registers, atomics
                      at the b ends), 'per_link' (a thread per link, atomics at both ends), or
                      'gather' / 'per_link_gather' (the same two, but the shares the atomics
                      would add are stored per link and a second kernel sums them per sphere:
                      no atomics, so the link forces sum in the same order on every run); same
                      law, sums in another order. 'auto' (default): 'per_link_gather' on CUDA
                      (2x the others there), 'per_sphere' on the CPU (the fastest there)
      compaction      a :class:`~dem_warp.scene.materials.Compaction` (MODEL.md §4) or None (off)
      track_work      sum the energy dissipated by sliding and damping and the protocol's work
                      (energy balance); off by default since it adds memory traffic to every step
      law             a :class:`~dem_warp.scene.materials.LinkLaw`: the readings of the cohesive law
                      that the thesis leaves open (default ``LinkLaw()``: softening links lose
                      their cohesion; ``WRITTEN_LAW``: the law as written)

    The precision of every float (float32 or float64) is the model's (``model.precision``).
    Physics that is off is compiled out of the kernels (``wp.static``). Loading devices
    (dem_warp.loading.devices.LoadingDevice) are added with :meth:`add_load`; their recorded launches run
    every step after the interaction forces and after the update. Contact rows live in
    ``contact_rows`` (dem_warp.core.contact_rows), the critical time step in
    ``time_step_estimator`` (dem_warp.core.time_step); :meth:`state_dict` is what a checkpoint keeps
    and :meth:`parts` what a benchmark times.
    """

    def __init__(self, model, state: State | None = None, *, safety_factor: float = Solver.safety_factor,
                 damping: float = Solver.damping, time_step: float | None = None, contacts: bool = True,
                 rotations: bool = True, contact_interaction_radius: float = 1.0, skin: float = Solver.skin,
                 contact_capacity: int = Solver.contact_capacity, max_contact_capacity: int | None = None,
                 chunk: int = Solver.chunk, energy_growth: float = 100.0, use_graph: bool = True,
                 link_kernel: str = Solver.link_kernel, compaction=None, track_work: bool = False,
                 law: LinkLaw | None = None):
        check_run_parameters(safety_factor, damping, time_step, chunk, skin, contact_interaction_radius)
        if link_kernel not in LINK_KERNELS:
            raise ValueError(f"link_kernel = {link_kernel!r} must be one of {', '.join(map(repr, LINK_KERNELS))}.")
        if max_contact_capacity is None:
            max_contact_capacity = max(64, contact_capacity)
        if max_contact_capacity < contact_capacity:
            raise ValueError(f"max_contact_capacity = {max_contact_capacity} is below contact_capacity = "
                             f"{contact_capacity}.")
        self.max_contact_capacity = int(max_contact_capacity)
        self.law = law if law is not None else LinkLaw()
        self.law.check()
        if link_kernel == "auto":
            link_kernel = "per_link_gather" if model.device.is_cuda else "per_sphere"
        self.link_kernel = link_kernel
        self.model = model
        self._np_real = numpy_of(model.real)
        self.D = diagnostic_kernels(model.real)
        self.compaction = compaction
        self.track_work = bool(track_work)
        self.state = state if state is not None else State(model, contact_capacity, compaction=compaction is not None,
                                                           track_work=self.track_work)
        if (compaction is not None and not self.state.compaction) or (self.track_work and not self.state.track_work):
            raise ValueError("the State was made without the arrays this run needs: make it with "
                             "State(model, compaction=..., track_work=...) matching the Simulator.")
        self.compaction_law = compaction_law(model.real)()
        if compaction is not None:
            compaction.check()
            c = self.compaction_law
            c.eps_max, c.eps_jeu, c.a, c.b, c.c = (compaction.eps_max, compaction.eps_jeu, compaction.a,
                                                  compaction.b, compaction.c)
            c.shear_cap = compaction.shear_cap
        self.device = model.device
        self.safety_factor = safety_factor
        self.time_step = time_step
        self.damping = damping
        self.contacts = contacts
        self.rotations = rotations
        self.contact_radius = contact_interaction_radius
        self.skin = skin * model.r_min
        self.chunk = chunk             # the chunk asked for; the skin test may shorten it for a while
        self._slow_chunks = 0
        self.energy_growth = energy_growth
        self.use_graph = use_graph and self.device.is_cuda
        self.loads: list = []   # loading devices (dem_warp.loading.devices.LoadingDevice)
        self.on_invalidate: Callable[[], None] | None = None
        self._graphs: dict[int, object] = {}   # captured graphs by step count (chunk, remainders)
        self.launches = 0                      # launch_steps and evaluate_forces calls so far
        self._commands = None
        self._pinned: dict = {}        # host buffers of the small read-backs
        self._ahead = None             # the arrays of the next host check, its reductions launched (read_ahead)
        self._ahead_reads: dict = {}   # read-backs queued for the host work (queue_ahead, fetch)
        self._call_ends = False        # the chunk launched last ends a chunks() call
        self.record_reads: list[Callable[[], None]] = []   # what a record reads, to queue (read_ahead)
        self._energy = wp.zeros(1, dtype=wp.float64, device=self.device)
        self._last_energy = None
        self._growth_strikes = 0
        self.shares = self._link_shares()
        self.contact_rows = ContactRows(model, self.state, contact_radius=contact_interaction_radius, skin=self.skin,
                                        max_capacity=self.max_contact_capacity,
                                        on_widen=self.invalidate_graph) if contacts else None
        self.time_step_estimator = CriticalTimeStep(model)   # its k_t, k_r: each sphere's stiffness
        self._floor = self._energy_floor()
        if contacts:
            self.contact_rows.rebuild()
        self.dt_critical = self.critical_time_step()
        if time_step is None and not np.isfinite(self.dt_critical):
            raise ValueError("no link or touching contact gives any stiffness, so the critical time step is "
                             "undefined: give time_step explicitly.")
        self.dt_history: list[tuple[int, float, float]] = []
        self.set_time_step(float(time_step) if time_step is not None else safety_factor * self.dt_critical)

    @property
    def chunk(self) -> int:
        """Steps between two host checks: the one asked for, halved while the motion per chunk
        is large against the skin and doubled back when it slows."""
        return self._chunk

    @chunk.setter
    def chunk(self, steps: int) -> None:
        self._chunk = self._chunk_max = int(steps)

    @property
    def rebuilds(self) -> int:
        """Contact rebuilds so far."""
        return self.contact_rows.rebuilds if self.contact_rows is not None else 0

    def critical_time_step(self) -> float:
        """min over spheres and directions of sqrt(m / K_eq) from the links, touching contacts and
        loading devices (dem_warp.core.time_step)."""
        return self.time_step_estimator(self)

    # the step ----------------------------------------------------------------------------------
    def _step_commands(self) -> list[Callable[[], None]]:
        """The launches of one step, recorded once (Warp ``record_cmd``): replaying them costs
        no argument packing, which is most of a small CPU step."""
        m, s = self.model, self.state
        cmds: list[Callable[[], None]] = []
        if not (m.links.count and self.link_kernel in GATHERED):    # those write the first force of a step
            cmds.append(s.force.zero_)
            if self.rotations:
                cmds.append(s.torque.zero_)
        cmds += self._force_commands()
        cmds.append(recorded_launch(leapfrog_kernel(self.track_work, m.real), m.n_spheres,
                                    [m.flags, m.inv_mass, m.inv_inertia, s.force, s.torque, self.damping, s.dt,
                                     1 if self.rotations else 0, s.u, s.v, s.w, s.status, s.damping_work,
                                     s.driver_work, s.clock], self.device))
        cmds += self._load_commands("update_commands")
        return cmds

    def _load_commands(self, which: str) -> list[Callable[[], None]]:
        """The loading devices' recorded launches (``force_commands`` or ``update_commands``)."""
        return [cmd for load in self.loads for cmd in getattr(load, which)(self)]

    def _force_commands(self) -> list[Callable[[], None]]:
        m, s = self.model, self.state
        dev = self.device
        rot = 1 if self.rotations else 0
        L = m.links
        cmds = []
        if L.count:
            kernel, per_link, gather = link_kernels(self.compaction is not None, self.track_work, m.real,
                                                    SOFTENING_SHEAR[self.law.softening_shear],
                                                    self.law.shear_rupture)[self.link_kernel]
            incoming_first, incoming, share_f, share_ta, share_tb = self.shares
            cmds.append(recorded_launch(kernel, L.count if per_link else m.n_spheres,
                                        [self._link_arrays(), m.laws, self.compaction_law, m.radius, s.u, s.v,
                                         s.w, s.dt, rot, s.force, s.torque, s.friction_work, share_f, share_ta,
                                         share_tb], dev))
            if gather is not None:
                cmds.append(recorded_launch(gather, m.n_spheres,
                                            [L.first, incoming_first, incoming, share_f, share_ta, share_tb, rot,
                                             s.force, s.torque], dev))
        if self.contacts:
            mm = m.micro_macro
            cmds.append(recorded_launch(
                contact_kernel(self.track_work, m.real), m.n_spheres,
                [s.contact_capacity, s.contact_other, s.contact_count, s.contact_shear, m.scene_base, m.flags,
                 m.x0, s.u, s.v, s.w, m.radius, m.phase, m.n_phases, m.pair_law, m.laws, self.contact_radius,
                 mm.alpha, mm.beta, mm.gamma, s.dt, rot, s.force, s.torque, s.friction_work], dev))
        cmds += self._load_commands("force_commands")
        return cmds

    def _link_shares(self) -> tuple:
        """For the gather kernels: the links of each sphere as the b end (CSR, in link order) and
        per-link buffers of the shares the atomics would add (force, torques at a and b; 24-36 B
        per link in float32). One-element placeholders for the other kernels."""
        m, L, dev = self.model, self.model.links, self.device
        gather = self.link_kernel in GATHERED
        n = max(L.count, 1) if gather else 1
        if gather:
            check_share_memory(L.count, m.n_spheres, self.link_kernel, m.precision, dev)   # before allocation
            b = L.b.numpy()
            order = np.argsort(b, kind="stable").astype(np.int32)
            first = np.searchsorted(b[order], np.arange(m.n_spheres + 1)).astype(np.int32)
        else:
            order = first = np.zeros(1, np.int32)
        at_a = n if self.link_kernel == "per_link_gather" else 1     # the torque at a
        return (wp.array(first, dtype=wp.int32, device=dev), wp.array(order, dtype=wp.int32, device=dev),
                wp.zeros(n, dtype=m.vec3, device=dev), wp.zeros(at_a, dtype=m.vec3, device=dev),
                wp.zeros(n, dtype=m.vec3, device=dev))

    def _link_arrays(self):
        s, L = self.state, self.model.links
        arrays = link_arrays(self.model.real)()
        arrays.a, arrays.b, arrays.first, arrays.d0, arrays.d_eq = L.a, L.b, L.first, L.d0, L.d_eq
        arrays.k_n, arrays.k_s, arrays.s_int, arrays.law = L.k_n, L.k_s, L.s_int, L.law
        arrays.state, arrays.shear, arrays.u_max, arrays.f_n = s.link_state, s.link_shear, s.link_u_max, s.link_f_n
        arrays.slip = s.link_slip
        arrays.broken_step, arrays.clock, arrays.flags = s.link_broken_step, s.clock, self.model.flags
        return arrays

    def _step_kernels(self) -> None:
        if self._commands is None:
            self._commands = self._step_commands()
        for cmd in self._commands:
            cmd()

    def evaluate_forces(self) -> None:
        """Forces and torques of the current configuration, without moving anything.

        The link laws update their history (shear, softening memory, state) as in a step.
        """
        s = self.state
        self.launches += 1
        s.force.zero_()
        s.torque.zero_()
        rot = self.rotations
        self.rotations = True
        try:
            for cmd in self._force_commands():
                cmd()
        finally:
            self.rotations = rot

    def link_strains(self) -> np.ndarray:
        """(D_ab - D_eq) / D_eq of every link, positive in extension."""
        m, s = self.model, self.state
        out = wp.zeros(m.links.count, dtype=m.real, device=self.device)
        L = m.links
        wp.launch(self.D.link_strain, L.count, inputs=[L.a, L.b, L.d0, L.d_eq, s.u, out], device=self.device)
        return out.numpy()

    def largest_displacement(self) -> float:
        """max |u| over the spheres, m (one reduction; the precision checks use it)."""
        out = wp.zeros(1, dtype=self.model.real, device=self.device)
        reduction_launch(self.D.largest_length, self.model.n_spheres, [self.state.u, out], self.device)
        return float(out.numpy()[0])

    def launch_steps(self, steps: int) -> None:
        """Launch ``steps`` steps as the run does (one captured graph on CUDA), with no check."""
        self.launches += 1            # host copies of device state (walls) are stale from here
        if self.use_graph:
            for n in graph_lengths(steps, self._graphs):
                graph = self._graphs.get(n)
                if graph is None:
                    with wp.ScopedCapture(device=self.device) as capture:
                        for _ in range(n):
                            self._step_kernels()
                    graph = self._graphs[n] = capture.graph
                wp.capture_launch(graph)
        else:
            for _ in range(steps):
                self._step_kernels()

    def add_load(self, load) -> None:
        """Adds walls or a membrane; the critical time step then includes their stiffness."""
        self.loads.append(load)
        if hasattr(load, "bind"):
            load.bind(self)
        self.invalidate_graph()
        self.dt_critical = self.critical_time_step()
        if self.time_step is None:
            self.set_time_step(self.safety_factor * self.dt_critical)

    def invalidate_graph(self) -> None:
        """Call after changing what the step launches (hooks, physics switches, damping)."""
        self._graphs.clear()
        self._commands = None
        if self.on_invalidate is not None:      # a scene of a batch: the batch's step changes too
            self.on_invalidate()

    def kinetic_energy(self, free_only: bool = False) -> float:
        """Kinetic energy, J; ``free_only`` leaves out the degrees of freedom a protocol drives."""
        self._launch_kinetic_energy(free_only)
        return float(self._energy.numpy()[0])

    def _launch_kinetic_energy(self, free_only: bool, out: wp.array | None = None) -> None:
        """The kinetic energy summed into ``out[0]`` (float64; default: this simulator's own
        buffer, zeroed first), not read."""
        m, s = self.model, self.state
        if out is None:
            out = self._energy
            out.zero_()
        reduction_launch(self.D.kinetic_energy, m.n_spheres,
                         [m.mass, m.inertia, s.v, s.w, m.flags, int(free_only), out], self.device)

    def mechanical_energy(self) -> float:
        """Kinetic plus recoverable elastic energy of the links, J (float64 sums)."""
        s, L = self.state, self.model.links
        if not L.count:
            return self.kinetic_energy()
        self._energy.zero_()
        wp.launch(self.D.link_elastic_energy, L.count,
                  inputs=[L.a, L.b, L.d0, L.d_eq, L.k_s, s.link_state, s.link_shear, s.link_f_n, s.u, self._energy],
                  device=self.device)
        return float(self._energy.numpy()[0]) + self.kinetic_energy()

    def _queue(self, arrays) -> list:
        """Copies of small device arrays queued into pinned host buffers (allocated once per
        array) and not waited for; on the CPU copies of the values themselves."""
        if not self.device.is_cuda:
            return [a.numpy().copy() for a in arrays]
        buffers = []
        for a in arrays:
            entry = self._pinned.get(id(a))
            if entry is None or entry[0] is not a:
                entry = self._pinned[id(a)] = (a, wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=True))
            wp.copy(entry[1], a)
            buffers.append(entry[1])
        return buffers

    @staticmethod
    def _host(buffer) -> np.ndarray:
        """A queued copy (:meth:`_queue`) as a numpy array of its own, once the device is past it."""
        return buffer.numpy().copy() if isinstance(buffer, wp.array) else buffer

    def _read(self, *arrays) -> list[np.ndarray]:
        """Host copies of small device arrays with one synchronisation."""
        buffers = self._queue(arrays)
        if self.device.is_cuda:
            wp.synchronize_device(self.device)
        return [self._host(b) for b in buffers]

    def _check_arrays(self, shared: bool = False) -> list:
        """Launches the reductions of the host check after a chunk (the guard's kinetic energy,
        the skin test's motion); the arrays it reads back. ``shared``: a batch launches the two
        for all its scenes at once (:meth:`shared_checks`), so only the skin fit's, if any."""
        if not shared:
            self._launch_kinetic_energy(free_only=True)
        arrays = [self.state.status, self._energy]
        if self.contacts:
            arrays += self.contact_rows.reductions(motion=not shared)
        return arrays

    def shared_checks(self) -> list:
        """The arrays of the host check whose values a batch's one launch gives every scene:
        the kinetic energy, and the skin test's motion where there are contacts."""
        return [self._energy] + ([self.contact_rows._motion] if self.contacts else [])

    def read_ahead(self, shared: bool = False) -> None:
        """For a scene of a batch whose chunk has just ended (dem_warp.apps.batch): the reductions of
        its host check launched and their copies queued, not waited for, and, when the chunk ends
        a ``run``/``chunks`` call (a protocol records then), the reads of ``record_reads`` too. The
        batch waits once for all its scenes; :meth:`after_chunk` and :meth:`fetch` then read them
        with no wait of their own, and the batch drops what was not read (:meth:`drop_ahead`).
        ``shared``: the batch hands in the values of :meth:`shared_checks` after its wait
        (:meth:`give_ahead`) instead."""
        self._ahead = self._check_arrays(shared)
        own = self._ahead
        if shared:
            common = {id(a) for a in self.shared_checks()}
            own = [a for a in own if id(a) not in common]
        self.queue_ahead(*own)
        if self._call_ends:
            for queue_reads in self.record_reads:
                queue_reads()

    @property
    def ahead_pending(self) -> bool:
        """Whether :meth:`read_ahead` has launched this scene's next host check (not yet dropped)."""
        return self._ahead is not None

    def give_ahead(self, values: list) -> None:
        """Host values of :meth:`shared_checks`, in its order, read by the batch for this scene."""
        for a, value in zip(self.shared_checks(), values):
            self._ahead_reads[id(a)] = (a, value)

    def queue_ahead(self, *arrays) -> None:
        """Copies of ``arrays`` queued for the host work after this chunk (see :meth:`fetch`)."""
        for a, b in zip(arrays, self._queue(arrays)):
            self._ahead_reads[id(a)] = (a, b)

    def fetch(self, *arrays, launch: Callable[[], None] | None = None) -> list[np.ndarray]:
        """Host copies of small device arrays for the host work after a chunk: the copies queued
        by :meth:`read_ahead` if all are (no wait), else ``launch()`` (the kernel that fills them,
        if any) and one read."""
        entries = [self._ahead_reads.pop(id(a), None) for a in arrays]
        if all(e is not None and e[0] is a for e, a in zip(entries, arrays)):
            return [self._host(e[1]) for e in entries]
        if launch is not None:
            launch()
        return self._read(*arrays)

    def drop_ahead(self) -> None:
        """Read-backs queued and not read: stale once the simulator launches again."""
        self._ahead = None
        self._ahead_reads.clear()

    def after_chunk(self, steps: int) -> None:
        """The host check after a chunk of ``steps``: the divergence guard and the skin test, from
        one read-back (queued already by :meth:`read_ahead` in a batch); the chunk length follows
        the motion against the skin."""
        s = self.state
        queued, self._ahead = self._ahead, None
        host = self.fetch(*(queued if queued is not None else self._check_arrays()))
        status, energy = host[0], float(host[1][0])
        if status[STATUS_NONFINITE] > 0:
            raise diagnose("a position or velocity became non-finite", s.step, self.dt, self.dt_critical,
                           self.damping)
        # runaway: the kinetic energy of the free degrees of freedom jumps within a chunk (an
        # unstable mode grows exponentially). With loads and dt within the estimate, two chunks
        # in a row: a fast platen hitting the specimen makes one jump, which the protocol's
        # quasi-static check reports.
        floor = self._floor
        if energy > floor and energy > self.energy_growth * max(self._last_energy, floor):
            self._growth_strikes += 1
            # one jump is enough without loads, or with dt above the estimate
            if self._growth_strikes >= (2 if self.loads and self.dt <= self.dt_critical else 1):
                raise diagnose(f"kinetic energy grew more than {self.energy_growth:g}x in a chunk, to "
                               f"{energy:.3e} J", s.step, self.dt, self.dt_critical, self.damping)
        else:
            self._growth_strikes = 0
        self._last_energy = energy
        if self.contacts:
            growth = self.contact_rows.check(host[2:], steps, self._read)
            if growth > 0.25 * self.skin and self.chunk > 1:
                self._chunk = max(1, self.chunk // 2)
                self._slow_chunks = 0
            elif growth < 0.06 * self.skin and steps == self.chunk < self._chunk_max:
                # the motion slowed (a load stopped, a rupture settled): after three such
                # chunks in a row, twice the chunk still moves well under the halving limit
                self._slow_chunks += 1
                if self._slow_chunks >= 3:
                    self._chunk = min(self._chunk_max, 2 * self.chunk)
                    self._slow_chunks = 0
            else:
                self._slow_chunks = 0

    def _energy_floor(self) -> float:
        """Energy stored at a link strain of 1e-5: below it energy ratios mean nothing."""
        L = self.model.links
        if not L.count:
            return 0.0
        k_n = L.k_n.numpy().astype(np.float64)
        d_eq = L.d_eq.numpy().astype(np.float64)
        return float(0.5 * np.sum(k_n * (1e-5 * d_eq) ** 2))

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
        if self._last_energy is None:
            self._last_energy = self.kinetic_energy(free_only=True)
        while done < steps:
            if self.contacts and self.contact_rows.need_rebuild:
                self.contact_rows.rebuild()
                self.dt_critical = self.critical_time_step()
                if self.time_step is None and self.safety_factor * self.dt_critical < self.dt:
                    self.set_time_step(self.safety_factor * self.dt_critical)
            n = min(self.chunk, steps - done)
            if self.contacts:
                wp.copy(s.u_chunk, s.u)
            self._call_ends = done + n >= steps
            yield n
            done += n
            s.step += n
            s.time += n * self.dt
            self.after_chunk(n)
            if on_chunk is not None:
                on_chunk(self)

    # checkpoints and profiling ------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything a resumed run needs of the stepper: the State's arrays, step and time, and
        the adaptive scalars (time step, chunk length, guard, contact rows)."""
        scalars = {"dt": self.dt, "dt_critical": self.dt_critical, "chunk": self._chunk, "chunk_max": self._chunk_max,
                   "slow_chunks": self._slow_chunks, "last_energy": self._last_energy,
                   "growth_strikes": self._growth_strikes, "dt_history": self.dt_history}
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
        self.dt_critical = float(sc["dt_critical"])
        self._chunk, self._chunk_max = int(sc["chunk"]), int(sc["chunk_max"])
        self._slow_chunks, self._growth_strikes = int(sc["slow_chunks"]), int(sc["growth_strikes"])
        self._last_energy = None if sc["last_energy"] is None else float(sc["last_energy"])
        if self.contact_rows is not None:
            self.contact_rows.load_state_dict(sc["contact_rows"])
        self.set_time_step(float(sc["dt"]))
        if "dt_history" in sc:
            self.dt_history = [(int(a), float(b), float(c)) for a, b, c in sc["dt_history"]]
        self.invalidate_graph()

    def parts(self) -> dict[str, Callable[[], None]]:
        """The parts of a run, each to call (and time) alone: ``step`` one step's launches one by
        one, ``chunk`` one chunk as the run launches it (a graph replay on CUDA), ``rebuild`` a
        contact rebuild with the critical time step after it, ``time_step`` that estimate alone,
        ``check`` the host check after a chunk (guard and skin test)."""
        parts = {"step": self._step_kernels, "chunk": lambda: self.launch_steps(self.chunk),
                 "time_step": self.critical_time_step, "check": lambda: self.after_chunk(self.chunk)}
        if self.contacts:
            parts["rebuild"] = lambda: (self.contact_rows.rebuild(), self.critical_time_step())
        return parts

    def set_time_step(self, dt: float) -> None:
        """dt (s) for the steps from now on; ``dt_history`` keeps (step, time, dt) of each change."""
        self.dt = float(dt)
        self.state.dt.fill_(self._np_real(self.dt))
        s = self.state
        history = self.dt_history
        if history and history[-1][0] == s.step:
            history.pop()
        if not history or history[-1][2] != self.dt:
            history.append((s.step, s.time, self.dt))

    def time_of_steps(self, steps) -> np.ndarray:
        """The time (s) at the end of each of ``steps`` (step counts, as ``link_broken_step``),
        exact across time-step changes (``dt_history``)."""
        steps = np.asarray(steps, dtype=np.int64)
        start, t0, dt = (np.array(c) for c in zip(*self.dt_history))
        i = np.clip(np.searchsorted(start, steps, side="left") - 1, 0, len(start) - 1)
        return t0[i] + (steps - start[i]) * dt[i]
