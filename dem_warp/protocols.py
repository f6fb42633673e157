"""Load protocols: phases that drive the walls or platens and decide when to stop (MODEL.md §6).

A :class:`Protocol` is a list of phases. A phase sets how each axis is driven when it starts
and, at every recorded point, says whether it is over. :class:`Runner` runs the phases on a
:class:`~dem_warp.simulator.Simulator`, records the curve, tracks the peak and writes
checkpoints. The axial direction is z. Stresses and strains are compression positive.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np

from dem_warp.guard import QuasiStaticWarning, increment_resolution_message, increment_too_fine, too_fast_message

from dem_warp.loading import GluedPlatens, Walls
from dem_warp.measure import Measurement, energy_terms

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
      peak_drop       stop when the load falls below this fraction of its peak (0 disables)
      max_steps       stop after this many steps in all
      tolerance       a stress-controlled phase is reached when every wall is within this
                      fraction of its target
      servo_gain      fraction of the wall-contact correction applied per step (kernels.walls)
      servo_rate      servo speed cap as a strain rate of the wall's half-span, 1/s (default:
                      5 x the larger of strain_rate and stress_rate / E)
    """

    kind: str = "uniaxial_compression"
    strain_rate: float = 0.5
    confinement: float = 0.0
    pressure: float = 0.0
    stress_rate: float = 2.0e10
    ratio: float = 0.0
    seating_stress: float = 0.5e6
    max_strain: float = 0.02
    peak_drop: float = 0.7
    max_steps: int = 2_000_000
    tolerance: float = 0.02
    servo_gain: float = 0.05
    servo_rate: float | None = None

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
        h = run.frame.pull()
        walls = [w for axis in (self.axes or run.axes()) for w in run.frame.walls_of(axis)]
        ramp_done = bool(np.all(np.abs(h["target"][walls] - self.target) <= 1e-9 * self.target))
        errors = np.abs(h["stress"][walls] - self.target)
        if ramp_done and np.all(errors <= run.protocol.tolerance * self.target):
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
        frame, sim = run.frame, run.sim
        half = 0.5 * run.height0()
        speed = self.axial_sign * p.strain_rate * half
        if isinstance(frame, GluedPlatens):
            frame.drive(sim, -speed)
            return
        frame.control("z", "strain", speed=speed)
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

    def stop(self, run, point):
        p = run.protocol
        load = abs(point["axial_stress"] - point["lateral_stress"])
        run.track_peak(load)
        strain = abs(point["axial_strain"] - run.phase_start_strain)
        if strain >= p.max_strain:
            return f"{self.name}: axial strain limit {p.max_strain:g} reached"
        peak_strain = (abs(run.curve["axial_strain"][run.rs.peak_index] - run.phase_start_strain)
                       if run.rs.peak_index >= 0 else 0.0)
        # past the peak (by a tenth of its strain, so one noisy point cannot stop a test) and
        # below the drop fraction
        if (p.peak_drop > 0.0 and peak_strain > 0.0 and strain >= 1.1 * peak_strain
                and load < p.peak_drop * run.peak_load):
            return f"{self.name}: load fell to {load / run.peak_load:.2f} of its peak {run.peak_load / 1e6:.2f} MPa"
        if self.axial_sign < 0 and isinstance(run.frame, Walls) and point["axial_stress"] <= 0.0:
            return f"{self.name}: the platens lost contact (axial stress <= 0)"
        return None


QUASI_STATIC_GRACE = 2.0      # wave transits at the start of a loading phase not judged (start-up)


@dataclass
class RunnerState:
    """What a checkpoint must restore besides the simulator (all plain numbers)."""
    phase: int = 0
    phase_started: bool = False
    phase_start_strain: float = 0.0
    peak_load: float = 0.0
    peak_index: int = -1
    stops: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    fast_points: int = 0
    phase_start_time: float = 0.0


class Runner:
    """Runs a protocol: records a curve point every ``record_every`` steps.

    ``on_record(runner, point)`` is called after each point (snapshots, checkpoints, progress).
    """

    def __init__(self, sim, protocol: Protocol, frame, measurement: Measurement, record_every: int = 500,
                 on_record=None, track_energy: bool = True):
        protocol.check()
        if not (isinstance(record_every, int) and record_every >= 1):
            raise ValueError(f"record_every = {record_every} must be an integer >= 1.")
        self.sim = sim
        self.protocol = protocol
        self.frame = frame
        self.measurement = measurement
        self.record_every = record_every
        self.on_record = on_record
        self.track_energy = track_energy
        self.phases = protocol.phases()
        self.curve: dict[str, list] = {}
        self.rs = RunnerState()
        self._transit = self.wave_transit()

    # helpers used by phases ------------------------------------------------------------------
    @property
    def phase_start_strain(self) -> float:
        return self.rs.phase_start_strain

    @property
    def peak_load(self) -> float:
        return self.rs.peak_load

    def axes(self) -> list[str]:
        return ["z", "radial"] if self.measurement.shape == "cylinder" else ["x", "y", "z"]

    def height0(self) -> float:
        if isinstance(self.frame, Walls):
            return self.frame.span(2)[1]
        return self.frame.height0

    def servo_speed(self) -> dict[str, float]:
        p = self.protocol
        m = self.sim.model
        young = max(r.young for r in m.law_rows)
        rate = p.servo_rate if p.servo_rate is not None else 5.0 * max(p.strain_rate, p.stress_rate / young)
        ext = self.measurement.extent0
        out = {"x": rate * 0.5 * ext[0], "y": rate * 0.5 * ext[1], "z": rate * 0.5 * ext[2],
               "radial": rate * self.measurement.radius0}
        return out

    def track_peak(self, load: float) -> None:
        if load > self.rs.peak_load:
            self.rs.peak_load = load
            self.rs.peak_index = len(self.curve["step"]) - 1

    # the loop --------------------------------------------------------------------------------
    def record(self) -> dict:
        point = self.measurement.sample()
        point["phase"] = self.rs.phase
        if self.track_energy:
            e = energy_terms(self.sim, [self.frame])
            point["kinetic_ratio"] = e["kinetic"] / e["elastic"] if e["elastic"] > 0 else 0.0
            for k, v in e.items():
                point[f"energy_{k}"] = v
        for k, v in point.items():
            self.curve.setdefault(k, []).append(v)
        return point

    def warn(self, message: str) -> None:
        if message.split(":")[0] not in [w.split(":")[0] for w in self.rs.warnings]:
            self.rs.warnings.append(message)
            warnings.warn(message, QuasiStaticWarning, stacklevel=3)

    def check_resolution(self) -> None:
        """Warns when a loading's displacement increments are below the state's resolution,
        counting the displacements already there (a rigid motion of the whole specimen)."""
        sim, p = self.sim, self.protocol
        height = self.centers_span() + 2.0 * sim.model.r_max
        per_step = p.strain_rate * sim.dt
        offset = sim.largest_displacement()
        if increment_too_fine(per_step, p.max_strain, offset, height, sim.model.precision):
            self.warn(increment_resolution_message(per_step, p.max_strain, sim.model.precision, offset, height))

    def wave_transit(self) -> float:
        """Time a P wave takes to cross the specimen's height, s (nominal E and rho: an
        underestimate, the masses are heavier by the compactness)."""
        c = max(math.sqrt(m.young / m.density) for m in self.sim.model.materials)
        return self.centers_span() / c

    def centers_span(self) -> float:
        """Extent of the sphere centres along the loading axis z, m."""
        z = self.sim.model.centers[:, 2]
        return float(z.max() - z.min())

    def check_quasi_static(self, phase, point: dict, ending: bool = False) -> None:
        """Loading phases: kinetic over elastic energy above 0.05 for three points in a row,
        after the first QUASI_STATIC_GRACE wave transits (at the start the kinetic energy of the
        imposed velocity field dwarfs a still tiny elastic energy, whatever the rate); a loading
        phase that ends inside that window is judged on its last point."""
        ratio = point.get("kinetic_ratio")
        if not isinstance(phase, Loading) or ratio is None:
            return
        in_grace = point["time"] - self.rs.phase_start_time < QUASI_STATIC_GRACE * self._transit
        if in_grace and not ending:
            return
        self.rs.fast_points = self.rs.fast_points + 1 if ratio > 0.05 else 0
        if self.rs.fast_points >= 3 or (in_grace and ratio > 0.05):
            self.warn(too_fast_message(ratio, point["axial_strain"], self.protocol.strain_rate, self.sim.damping))

    def run(self) -> dict:
        sim, p = self.sim, self.protocol
        if not self.curve:
            self.record()
        while self.rs.phase < len(self.phases):
            phase = self.phases[self.rs.phase]
            if not self.rs.phase_started:
                phase.start(self)
                sim.invalidate_graph()
                self.rs.phase_started = True
                self.rs.phase_start_strain = self.curve["axial_strain"][-1]
                self.rs.phase_start_time = sim.state.time
                self.rs.peak_load, self.rs.peak_index = 0.0, -1
                if isinstance(phase, Loading):
                    self.check_resolution()
            if sim.state.step >= p.max_steps:
                self.rs.stops.append(f"step limit {p.max_steps} reached")
                break
            sim.run(min(self.record_every, p.max_steps - sim.state.step))
            point = self.record()
            reason = phase.stop(self, point)
            self.check_quasi_static(phase, point, ending=reason is not None)
            if reason is not None:
                self.rs.stops.append(reason)
                self.rs.phase += 1
                self.rs.phase_started = False
            if self.on_record is not None:
                self.on_record(self, point)
        return self.summary()

    def summary(self) -> dict:
        c = self.curve
        out = {"stops": list(self.rs.stops), "warnings": list(self.rs.warnings), "points": len(c.get("step", []))}
        if self.rs.peak_index >= 0:
            i = self.rs.peak_index
            out.update(peak_axial_stress=c["axial_stress"][i], peak_axial_strain=c["axial_strain"][i],
                       peak_lateral_strain=c["lateral_strain"][i], peak_deviator=self.rs.peak_load)
        return out

    def runner_state(self) -> dict:
        return asdict(self.rs)

    def restore(self, curve: dict, state: dict) -> None:
        self.curve = {k: list(v) for k, v in curve.items()}
        self.rs = RunnerState(**state)
