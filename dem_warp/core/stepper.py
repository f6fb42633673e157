"""The Stepper: records one step's launches and launches chunks of steps.

The stepper: one step's launches over a Model, a State and the loading devices, recorded once,
and chunks of steps launched with no host synchronisation, on CUDA as captured graphs (MODEL.md
§5). It reads nothing back and decides nothing; what happens between chunks is the Simulator's
(dem_warp.core.simulator). A batch of scenes is the same stepper over a packed Model and State
with packed devices (dem_warp.apps.batch).

One step: link forces -> contact forces (if the scene has contacts) -> the devices' force
kernels -> leapfrog -> the devices' update kernels (servo, wall motion, stress ramps).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import warp as wp

from dem_warp.core.memory import check_share_memory
from dem_warp.scene.materials import Compaction, LinkLaw, MomentLaw
from dem_warp.scene.params import LinkKernel, Physics
from dem_warp.kernels import recorded_launch
from dem_warp.kernels.compaction import compaction_inputs
from dem_warp.kernels.moment_law import moment_inputs
from dem_warp.kernels.contacts import contact_kernel, contact_rows, pair_law
from dem_warp.kernels.integrate import leapfrog_kernel
from dem_warp.kernels.links import GATHERED, link_inputs, link_kernels, link_shares
from dem_warp.kernels.shear_law import SOFTENING_SHEAR

MAX_GRAPHS = 12     # captured step counts kept as they come; more are sums of powers of two


def graph_lengths(steps: int, captured) -> list[int]:
    """The captured graphs that launch ``steps`` steps: one of exactly ``steps`` while few lengths
    are captured (a scene's chunk and its remainders), else powers of two summing to it, so a
    batch whose scenes end their chunks at ever other steps captures at most ~log2(chunk) more
    graphs instead of one per length (each capture costs a Python launch per kernel)."""
    if steps in captured or len(captured) < MAX_GRAPHS:
        return [steps]
    return [1 << b for b in range(steps.bit_length() - 1, -1, -1) if steps >> b & 1]


@dataclass(frozen=True)
class StepOptions:
    """What the step's kernels are compiled and launched with. Every scene of a batch shares it
    (the kernels take it once): the [physics] switches, the damping, the link kernel (resolved:
    never 'auto'), the compaction constants (None: compaction off) and the moment law's (None:
    off)."""
    physics: Physics
    damping: float
    link_kernel: str
    compaction: Compaction | None = None
    moment_law: MomentLaw | None = None

    @classmethod
    def of(cls, physics: Physics, damping: float, link_kernel: str, device,
           compaction: Compaction | None = None, moment_law: MomentLaw | None = None) -> "StepOptions":
        """The options of a run on ``device``: 'auto' is 'per_link_gather' on CUDA (2x the others
        there), 'per_sphere' on the CPU (the fastest there); compaction is on with ``compaction``'s
        constants, or the defaults where only the switch is on; the moment law likewise."""
        if link_kernel == LinkKernel.AUTO:
            link_kernel = LinkKernel.PER_LINK_GATHER if wp.get_device(device).is_cuda else LinkKernel.PER_SPHERE
        if compaction is None and physics.compaction:
            compaction = Compaction()
        if compaction is not None:
            compaction.check()
        moment_law = MomentLaw.of(moment_law)
        if moment_law is None and physics.moment_law:
            moment_law = MomentLaw()
        if moment_law is not None:
            moment_law.check()
            if physics.track_energy:
                raise ValueError("physics.track_energy does not count the moment law's springs and slips yet: "
                                 "switch one of them off.")
        return cls(replace(physics, compaction=compaction is not None, moment_law=moment_law is not None),
                   float(damping), str(link_kernel), compaction, moment_law)

    @property
    def law(self) -> LinkLaw:
        return LinkLaw(self.physics.softening_shear, self.physics.shear_rupture)


class Stepper:
    """Launches steps of ``model`` from ``state`` with ``options`` (:class:`StepOptions`) and the
    loading ``devices`` (each gives recorded launches: ``force_commands()``, ``update_commands()``).
    ``launches`` counts the launch calls (host copies of device state are stale after one)."""

    def __init__(self, model, state, options: StepOptions, devices=(), use_graph: bool = True):
        self.model, self.state, self.options = model, state, options
        self.device = model.device
        self.devices = list(devices)
        self.use_graph = use_graph and self.device.is_cuda
        if options.link_kernel in GATHERED:       # before allocation
            check_share_memory(model.links.count, model.n_spheres, options.link_kernel, model.precision, self.device)
        self.shares = link_shares(model, options.link_kernel)
        self.compaction_law = compaction_inputs(model.real, options.compaction)
        self.moment_law = moment_inputs(model.real, options.moment_law)
        self.launches = 0
        self.graphs: dict[int, object] = {}    # captured graphs by step count (chunk, remainders)
        self.commands: list[Callable[[], None]] | None = None

    def set_devices(self, devices) -> None:
        """The devices whose launches the step makes from now on."""
        self.devices = list(devices)
        self.invalidate()

    def invalidate(self) -> None:
        """The step changed (devices, their modes, arrays widened): record and capture it again."""
        self.graphs.clear()
        self.commands = None

    # the step ----------------------------------------------------------------------------------
    def step_commands(self) -> list[Callable[[], None]]:
        """The launches of one step, recorded (Warp ``record_cmd``): replaying them costs no
        argument packing, which is most of a small CPU step."""
        m, s, o = self.model, self.state, self.options
        rotations = 1 if o.physics.rotations else 0
        cmds: list[Callable[[], None]] = []
        if not (m.links.count and o.link_kernel in GATHERED):    # those write the first force of a step
            cmds.append(s.force.zero_)
            if o.physics.rotations:
                cmds.append(s.torque.zero_)
        cmds += self.force_commands(rotations)
        cmds.append(recorded_launch(leapfrog_kernel(o.physics.track_energy, m.real), m.n_spheres,
                                    [m.flags, m.inv_mass, m.inv_inertia, s.force, s.torque, o.damping, s.dt, rotations,
                                     s.u, s.v, s.w, s.status, s.damping_work, s.driver_work, s.clock], self.device))
        cmds += [cmd for d in self.devices for cmd in d.update_commands()]
        return cmds

    def force_commands(self, rotations: int) -> list[Callable[[], None]]:
        """The launches that compute the forces: links, contacts, the devices'."""
        m, s, o = self.model, self.state, self.options
        L, dev, sh = m.links, self.device, self.shares
        cmds = []
        if L.count:
            kernel, per_link, gather = link_kernels(o.compaction is not None, o.physics.track_energy, m.real,
                                                    SOFTENING_SHEAR[o.physics.softening_shear],
                                                    o.physics.shear_rupture, o.moment_law is not None)[o.link_kernel]
            cmds.append(recorded_launch(kernel, L.count if per_link else m.n_spheres,
                                        [link_inputs(m, s), m.laws, self.compaction_law, self.moment_law, m.radius,
                                         s.u, s.v, s.w, s.dt,
                                         rotations, s.force, s.torque, s.friction_work, sh.force, sh.torque_a,
                                         sh.torque_b], dev))
            if gather is not None:
                cmds.append(recorded_launch(gather, m.n_spheres,
                                            [L.first, sh.incoming_first, sh.incoming, sh.force, sh.torque_a,
                                             sh.torque_b, rotations, s.force, s.torque], dev))
        if o.physics.contacts:
            cmds.append(recorded_launch(
                contact_kernel(o.physics.track_energy, m.real), m.n_spheres,
                [contact_rows(s, m.real), pair_law(m, o.physics.contact_interaction_radius), m.scene_base, m.flags,
                 m.x0, s.u, s.v, s.w, s.dt, rotations, s.force, s.torque, s.friction_work], dev))
        cmds += [cmd for d in self.devices for cmd in d.force_commands()]
        return cmds

    def step(self) -> None:
        """One step's launches one by one (no graph; the part a benchmark times)."""
        if self.commands is None:
            self.commands = self.step_commands()
        for cmd in self.commands:
            cmd()

    def launch_steps(self, steps: int) -> None:
        """Launch ``steps`` steps (one captured graph per length on CUDA), with no check."""
        self.launches += 1
        if not self.use_graph:
            for _ in range(steps):
                self.step()
            return
        for n in graph_lengths(steps, self.graphs):
            graph = self.graphs.get(n)
            if graph is None:
                with wp.ScopedCapture(device=self.device) as capture:
                    for _ in range(n):
                        self.step()
                graph = self.graphs[n] = capture.graph
            wp.capture_launch(graph)

    def evaluate_forces(self) -> None:
        """Forces and torques of the current configuration, without moving anything (rotations on,
        whatever the options say). The link laws update their history (shear, softening memory,
        state) as in a step."""
        self.launches += 1
        self.state.force.zero_()
        self.state.torque.zero_()
        for cmd in self.force_commands(1):
            cmd()
