"""What a load protocol does: its parameters and checks, and the phases that drive the loading
device and decide when each is over (MODEL.md §6). Plain Python: a scene reads it without Warp;
:class:`dem_warp.loading.runner.Runner` runs it. The axial direction is z; stresses and strains are
compression positive.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from dem_warp.scene.params import param

if TYPE_CHECKING:
    from dem_warp.loading.runner import Runner

KINDS = ("uniaxial_compression", "uniaxial_tension", "hydrostatic", "triaxial_compression", "triaxial_extension",
         "proportional")


@dataclass
class Protocol:
    """What is done to the specimen. SI units; stresses compression positive.

      kind            one of KINDS
      strain_rate     axial strain rate of the loading phase, 1/s (> 0; its sign is set by kind)
      confinement     lateral stress of triaxial tests, Pa (>= 0)
      pressure        final pressure of a hydrostatic test, Pa (> 0)
      stress_rate     rate of the hydrostatic ramps, Pa/s
      ratio           proportional paths: lateral stress = ratio x axial stress
      seating_stress  uniaxial compression and proportional paths start by bringing the platens
                      onto the specimen's faces under this axial stress (servo), Pa; a rough
                      face otherwise touches a few spheres only and the first points are bedding
      max_strain      stop when the axial strain of the loading phase passes this (absolute)
      peak_drop       stop when the load falls below this fraction of its peak (0 disables); in a
                      triaxial a peak counts once above tolerance x confinement (servo noise)
      max_steps       stop after this many steps in all
      tolerance       a stress-controlled phase is reached when every wall is within this
                      fraction of its target
      servo_gain      fraction of the wall-contact correction applied per step (kernels.walls)
      servo_rate      servo speed cap as a strain rate of the wall's half-span, 1/s (default:
                      5 x the larger of strain_rate and stress_rate / E)
    """

    kind: str = param("uniaxial_compression", "-", "one of " + ", ".join(KINDS), choices=KINDS)
    strain_rate: float = param(0.5, "1/s", "axial strain rate of the loading phase")
    confinement: float = param(0.0, "Pa", "lateral stress of triaxial tests")
    pressure: float = param(0.0, "Pa", "final pressure of a hydrostatic test")
    stress_rate: float = param(2.0e10, "Pa/s", "rate of the stress ramps (hydrostatic, confinement, seating)")
    ratio: float = param(0.0, "-", "proportional path: lateral = ratio x axial stress")
    seating_stress: float = param(0.5e6, "Pa", "axial stress that seats the platens first (uniaxial compression, "
                                               "proportional)")
    max_strain: float = param(0.02, "-", "stop: axial strain of the loading phase")
    peak_drop: float = param(0.7, "-", "stop: load below this fraction of the peak (0: off)")
    max_steps: int = param(2_000_000, "steps", "stop: total steps")
    tolerance: float = param(0.02, "-", "a stress target is reached within this fraction")
    servo_gain: float = param(0.05, "-", "servo: fraction of the wall-contact correction per step")
    servo_rate: float | None = param(None, "1/s", "servo speed cap as a strain rate (0: 5 x max(strain_rate, "
                                                  "stress_rate / E))")

    def check(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"protocol kind {self.kind!r} must be one of {', '.join(KINDS)}.")
        if not (self.strain_rate > 0.0 and math.isfinite(self.strain_rate)):
            raise ValueError(f"strain_rate = {self.strain_rate} 1/s must be > 0 (the kind sets its direction).")
        if self.confinement < 0.0:
            raise ValueError(f"confinement = {self.confinement} Pa must be >= 0 (compression positive).")
        if self.kind in ("triaxial_compression", "triaxial_extension") and not (self.confinement > 0.0):
            raise ValueError(f"a {self.kind} test needs confinement > 0 Pa (compression positive); "
                             f"got {self.confinement}.")
        if self.kind == "hydrostatic" and not (self.pressure > 0.0):
            raise ValueError(f"a hydrostatic test needs pressure > 0 Pa (compression positive); got {self.pressure}.")
        if not (self.stress_rate > 0.0):
            raise ValueError(f"stress_rate = {self.stress_rate} Pa/s must be > 0.")
        if not (self.seating_stress >= 0.0):
            raise ValueError(f"seating_stress = {self.seating_stress} Pa must be >= 0.")
        if self.ratio < 0.0:
            raise ValueError(f"ratio = {self.ratio} must be >= 0 (lateral over axial stress).")
        if not (self.max_strain > 0.0):
            raise ValueError(f"max_strain = {self.max_strain} must be > 0.")
        if not (0.0 <= self.peak_drop < 1.0):
            raise ValueError(f"peak_drop = {self.peak_drop} must be in [0, 1).")
        if not (0.0 < self.tolerance < 1.0):
            raise ValueError(f"tolerance = {self.tolerance} must be in (0, 1).")
        if not (0.0 < self.servo_gain <= 1.0):
            raise ValueError(f"servo_gain = {self.servo_gain} must be in (0, 1].")
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ValueError(f"max_steps = {self.max_steps} must be a positive integer.")

    def estimated_steps(self, dt: float) -> int:
        """Steps to the strain limit (stress ramps at their rate): an upper bound when the
        test stops at the peak drop, used for progress and ETA."""
        total = 0.0
        for phase in self.phases():
            if isinstance(phase, Consolidation):
                total += 1.2 * phase.target / self.stress_rate / dt
            else:
                total += self.max_strain / self.strain_rate / dt
        return int(min(self.max_steps, max(total, 1.0)))

    @property
    def needs_glued_platens(self) -> bool:
        return self.kind == "uniaxial_tension"

    def phases(self) -> list["Phase"]:
        k = self.kind
        seat = [Consolidation("seating", self.seating_stress, axes=("z",))] if self.seating_stress > 0 else []
        if k == "uniaxial_compression":
            return seat + [Loading("compression", axial_sign=1.0, lateral="off")]
        if k == "uniaxial_tension":
            return [Loading("tension", axial_sign=-1.0, lateral="off")]
        if k == "hydrostatic":
            return [Consolidation("hydrostatic", self.pressure)]
        if k == "triaxial_compression":
            return [Consolidation("confinement", self.confinement), Loading("compression", 1.0, "stress")]
        if k == "triaxial_extension":
            return [Consolidation("confinement", self.confinement), Loading("extension", -1.0, "stress")]
        return seat + [Loading("proportional", 1.0, "proportional")]


@dataclass
class Phase:
    name: str

    def start(self, run: "Runner") -> None:
        raise NotImplementedError

    def stop(self, run: "Runner", point: dict) -> str | None:
        raise NotImplementedError

    def steps_left(self, run: "Runner") -> int | None:
        """Steps until a limit this phase can predict is crossed (None: none), so the runner
        records its point on the step where the limit is reached, not up to a chunk later."""
        return None


@dataclass
class Consolidation(Phase):
    """The walls of ``axes`` (default all: walls, or platens and membrane) stress-controlled,
    ramped to ``target``; over when the ramp is done and each stress is within the tolerance."""
    target: float = 0.0
    axes: tuple | None = None

    def start(self, run):
        p = run.protocol
        frame = run.frame
        speed = run.servo_speed()
        for axis in self.axes or run.axes():
            mode = "pressure" if axis == "radial" else "stress"
            frame.control(axis, mode, stress=0.0, stress_rate=p.stress_rate, final=self.target,
                          gain=p.servo_gain, max_speed=speed[axis])

    def stop(self, run, point):
        if run.frame.stresses_reached(self.axes or run.axes(), self.target, run.protocol.tolerance):
            return f"{self.name}: {self.target / 1e6:.1f} MPa reached on every wall"
        return None


@dataclass
class Loading(Phase):
    """Axial strain at the protocol's rate (axial_sign +1 compresses), lateral walls 'off',
    held at their stress ('stress'), or at ratio x axial stress ('proportional')."""
    axial_sign: float = 1.0
    lateral: str = "off"

    def start(self, run):
        p = run.protocol
        frame = run.frame
        frame.drive_axial(run.sim, self.axial_sign * p.strain_rate)
        caps = run.servo_speed()
        for axis in run.axes():
            if axis == "z":
                continue
            mode = "pressure" if axis == "radial" else "stress"
            if self.lateral == "off":
                frame.control(axis, "off")
            elif self.lateral == "stress":
                frame.control(axis, mode, stress=p.confinement, stress_rate=0.0, gain=p.servo_gain,
                              max_speed=caps[axis])
            else:
                frame.control(axis, mode, stress=0.0, ratio=p.ratio, source="z", gain=p.servo_gain,
                              max_speed=caps[axis])

    def steps_left(self, run):
        """The platens impose strain_rate x dt of axial strain a step: the limit is crossed after
        the steps that take the imposed strain (rate x time in this phase) to max_strain. From the
        clock, not the measured strain, so that round-off never moves the last step."""
        p, sim = run.protocol, run.sim
        per_step = p.strain_rate * sim.dt
        if per_step <= 0.0:
            return None
        imposed = p.strain_rate * (sim.state.time - run.rs.phase_start_time)
        return max(1, math.ceil((p.max_strain - imposed) / per_step - 1e-6))

    def stop(self, run, point):
        p = run.protocol
        # signed: the deviator this phase drives (compression positive, tension and extension
        # the other way), so a deviator of the wrong sign (the servo's overshoot after a
        # confinement ramp) is never taken for a peak
        load = self.axial_sign * (point["axial_stress"] - point["lateral_stress"])
        run.track_peak(load)
        strain = abs(point["axial_strain"] - run.phase_start_strain)
        if strain >= p.max_strain:
            return f"{self.name}: axial strain limit {p.max_strain:g} reached"
        peak_strain = (abs(run.curve["axial_strain"][run.rs.peak_index] - run.phase_start_strain)
                       if run.rs.peak_index >= 0 else 0.0)
        # a peak within the servo's tolerance of the confinement is the servo's noise, not a
        # strength: a 1.3 cm fine concrete cube at 500 MPa once stopped at 0.05 % strain on a
        # 7.9 MPa "peak" (its lateral walls may sit 10 MPa off their target)
        noise = p.tolerance * p.confinement if self.lateral == "stress" else 0.0
        # past the peak (by a tenth of its strain, so one noisy point cannot stop a test) and
        # below the drop fraction
        if (p.peak_drop > 0.0 and peak_strain > 0.0 and strain >= 1.1 * peak_strain
                and run.peak_load > noise and load < p.peak_drop * run.peak_load):
            return f"{self.name}: load fell to {load / run.peak_load:.2f} of its peak {run.peak_load / 1e6:.2f} MPa"
        if self.axial_sign < 0 and not run.frame.can_pull and point["axial_stress"] <= 0.0:
            return f"{self.name}: the platens lost contact (axial stress <= 0)"
        return None
