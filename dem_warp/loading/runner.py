"""Running a load protocol (MODEL.md §6).

A :class:`~dem_warp.scene.protocol.Protocol` is a list of phases, each an intent (plain data). The
:class:`Runner` carries each one out on the loading device when it starts, records a curve point
every ``record_every`` steps, judges at each point whether the phase is over, tracks the peak and
warns when a loading leaves the quasi-static regime. The axial direction is z. Stresses and strains
are compression positive.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field

from dem_warp.core.guard import QuasiStaticWarning, increment_resolution_message, increment_too_fine, too_fast_message
from dem_warp.scene.params import Output
from dem_warp.scene.protocol import Consolidation, Lateral, Loading, Protocol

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
    next_record: int = -1         # the step of the next curve point (-1: record_every after this one)

    def track_peak(self, load: float, index: int) -> None:
        """The load of curve point ``index``: the phase's peak if it is the largest so far."""
        if load > self.peak_load:
            self.peak_load = load
            self.peak_index = index


def loading_load(phase: Loading, point: dict) -> float:
    """The load a loading phase drives, signed (compression positive, tension and extension the
    other way), so that a deviator of the wrong sign (the servo's overshoot after a confinement
    ramp) is never taken for a peak."""
    return phase.axial_sign * (point["axial_stress"] - point["lateral_stress"])


def loading_stop(protocol: Protocol, phase: Loading, point: dict, rs: RunnerState, curve: dict,
                 can_pull: bool) -> str | None:
    """Whether a loading phase is over at ``point`` (the last of ``curve``), and why; tracks the
    phase's peak in ``rs`` first."""
    p = protocol
    load = loading_load(phase, point)
    rs.track_peak(load, len(curve["step"]) - 1)
    strain = abs(point["axial_strain"] - rs.phase_start_strain)
    if strain >= p.max_strain:
        # max_strain counts from the phase's start (a triaxial's confinement ramp strains first)
        return (f"{phase.name}: axial strain limit {p.max_strain:g} of the phase reached (axial strain "
                f"{point['axial_strain']:.4g} in all, {rs.phase_start_strain:.4g} at the phase's start)")
    peak_strain = (abs(curve["axial_strain"][rs.peak_index] - rs.phase_start_strain) if rs.peak_index >= 0 else 0.0)
    # a peak within the servo's tolerance of the confinement is the servo's noise, not a
    # strength: a 1.3 cm fine concrete cube at 500 MPa once stopped at 0.05 % strain on a
    # 7.9 MPa "peak" (its lateral walls may sit 10 MPa off their target)
    noise = p.tolerance * p.confinement if phase.lateral == Lateral.STRESS else 0.0
    # past the peak (by a tenth of its strain, so one noisy point cannot stop a test) and
    # below the drop fraction
    if (p.peak_drop > 0.0 and peak_strain > 0.0 and strain >= 1.1 * peak_strain
            and rs.peak_load > noise and load < p.peak_drop * rs.peak_load):
        return f"{phase.name}: load fell to {load / rs.peak_load:.2f} of its peak {rs.peak_load / 1e6:.2f} MPa"
    if phase.axial_sign < 0 and not can_pull and point["axial_stress"] <= 0.0:
        return f"{phase.name}: the platens lost contact (axial stress <= 0)"
    return None


class Runner:
    """Runs a protocol on a simulator and its loading device: records a curve point every
    ``record_every`` steps (with the energies when ``record_energy``).

    ``on_record(runner, point)`` is called after each point (snapshots, checkpoints, progress),
    ``on_chunk(runner)`` after each chunk of steps (a signal's checkpoint: the runner's state
    resumes mid-way between two points). A stress-controlled phase is also judged every
    ``protocol.check_every`` steps between points further apart, so that a sparse curve does not
    run it on past its end.
    """

    def __init__(self, sim, protocol: Protocol, loading, measurement, record_every: int = Output.record_every,
                 on_record=None, record_energy: bool = True):
        protocol.check()
        if not (isinstance(record_every, int) and record_every >= 1):
            raise ValueError(f"record_every = {record_every} must be an integer >= 1.")
        self.sim = sim
        self.protocol = protocol
        self.loading = loading
        self.measurement = measurement
        self.record_every = record_every
        self.on_record = on_record
        self.on_chunk = None
        self.record_energy = record_energy
        self.phases = protocol.phases()
        self.curve: dict[str, list] = {}
        self.rs = RunnerState()
        self._transit = self.wave_transit()

    # carrying out a phase's intent --------------------------------------------------------------
    def servo_speed(self) -> dict[str, float]:
        """The servo's speed cap on each axis, m/s (Protocol.servo_rate)."""
        p = self.protocol
        young = max(r.young for r in self.sim.model.law_rows)
        rate = p.servo_rate or 5.0 * max(p.strain_rate, p.stress_rate / young)
        ext = self.measurement.extent0
        return {"x": rate * 0.5 * ext[0], "y": rate * 0.5 * ext[1], "z": rate * 0.5 * ext[2],
                "radial": rate * self.measurement.radius0}

    def start(self, phase) -> None:
        """Drives the loading device as ``phase`` says."""
        p, loading, speed = self.protocol, self.loading, self.servo_speed()
        if isinstance(phase, Consolidation):
            for axis in phase.axes or loading.axes:
                loading.control(axis, "pressure" if axis == "radial" else "stress", stress=0.0,
                                stress_rate=p.stress_rate, final=phase.target, gain=p.servo_gain,
                                max_speed=speed[axis])
            return
        loading.drive_axial(phase.axial_sign * p.strain_rate)
        for axis in loading.axes:
            if axis == "z":
                continue
            mode = "pressure" if axis == "radial" else "stress"
            if phase.lateral == Lateral.OFF:
                loading.control(axis, "off")
            elif phase.lateral == Lateral.STRESS:
                loading.control(axis, mode, stress=p.confinement, stress_rate=0.0, gain=p.servo_gain,
                                max_speed=speed[axis])
            else:
                loading.control(axis, mode, stress=0.0, ratio=p.ratio, source="z", gain=p.servo_gain,
                                max_speed=speed[axis])

    def stop_reason(self, phase, point: dict) -> str | None:
        """Whether ``phase`` is over at ``point``, and why."""
        p = self.protocol
        if isinstance(phase, Consolidation):
            if self.loading.stresses_reached(phase.axes or self.loading.axes, phase.target, p.tolerance):
                return f"{phase.name}: {phase.target / 1e6:.1f} MPa reached on every wall"
            return None
        return loading_stop(p, phase, point, self.rs, self.curve, self.loading.can_pull)

    def steps_left(self, phase) -> int | None:
        """Steps until a limit the phase can predict is crossed (None: none), so that its point is
        recorded on the step the limit is reached, not up to a chunk later. A loading: the platens
        impose strain_rate x dt of axial strain a step, so the limit is crossed after the steps that
        take the imposed strain (rate x time in this phase) to max_strain; from the clock, not the
        measured strain, so that round-off never moves the last step."""
        if not isinstance(phase, Loading):
            return None
        p, sim = self.protocol, self.sim
        per_step = p.strain_rate * sim.dt
        if per_step <= 0.0:
            return None
        imposed = p.strain_rate * (sim.state.time - self.rs.phase_start_time)
        return max(1, math.ceil((p.max_strain - imposed) / per_step - 1e-6))

    # the curve ----------------------------------------------------------------------------------
    @property
    def peak_load(self) -> float:
        return self.rs.peak_load

    def record(self) -> dict:
        point = self.measurement.sample()
        point["phase"] = self.rs.phase
        if self.record_energy:
            e = self.measurement.energies()
            point["kinetic_ratio"] = e["kinetic"] / e["elastic"] if e["elastic"] > 0 else 0.0
            for k, v in e.items():
                point[f"energy_{k}"] = v
        for k, v in point.items():
            self.curve.setdefault(k, []).append(v)
        return point

    # warnings -----------------------------------------------------------------------------------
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

    def check_rate(self) -> None:
        """Before a loading: warns when the strain rate reaches the links' elastic strain T / E
        before one P wave has crossed the specimen (far outside quasi-static: the response is
        a wave, not a stress state)."""
        p, rows = self.protocol, self.sim.model.law_rows
        elastic = min(r.tensile_strength / r.young for r in rows)
        transits = elastic / (p.strain_rate * self._transit) if p.strain_rate > 0 else math.inf
        if transits < 1.0:
            self.warn(f"loading far outside quasi-static: strain_rate = {p.strain_rate:g} /s reaches the links' "
                      f"elastic strain T / E = {elastic:.2e} in {transits:.2g} wave transits of the specimen "
                      f"({self._transit:.2e} s each). Remedy: lower strain_rate by at least "
                      f"{max(10.0 / transits, 10.0):.0f}x")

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

    # the loop -----------------------------------------------------------------------------------
    def run(self) -> dict:
        """Runs the protocol to its end; returns :meth:`summary`."""
        steps = self.steps()
        try:
            while True:
                self.sim.launch_steps(next(steps))
        except StopIteration as done:
            return done.value

    def steps(self):
        """The protocol as a generator of chunk lengths: the caller launches each chunk (one
        scene: :meth:`run`; a batch: dem_warp.apps.batch), the runner does everything between
        them; returns :meth:`summary` at the end."""
        sim, p = self.sim, self.protocol
        if not self.curve:
            self.record()
        while self.rs.phase < len(self.phases):
            phase = self.phases[self.rs.phase]
            if not self.rs.phase_started:
                self.start(phase)
                sim.invalidate()
                self.rs.phase_started = True
                self.rs.phase_start_strain = self.curve["axial_strain"][-1]
                self.rs.phase_start_time = sim.state.time
                self.rs.peak_load, self.rs.peak_index = 0.0, -1
                if isinstance(phase, Loading):
                    self.check_resolution()
                    self.check_rate()
            if sim.state.step >= p.max_steps:
                self.rs.stops.append(f"step limit {p.max_steps} reached")
                break
            if self.rs.next_record < 0:
                self.rs.next_record = sim.state.step + self.record_every
            steps = min(self.rs.next_record, p.max_steps) - sim.state.step
            left = self.steps_left(phase)
            n = steps if left is None else min(steps, left)
            check = isinstance(phase, Consolidation) and p.check_every and n > p.check_every
            yield from sim.chunks(p.check_every if check else n, on_chunk=self.chunk_done)
            if check and not self.loading.stresses_reached(phase.axes or self.loading.axes, phase.target,
                                                           p.tolerance):
                continue             # not over: on to the next check or the curve point
            self.rs.next_record = -1
            point = self.record()
            reason = self.stop_reason(phase, point)
            self.check_quasi_static(phase, point, ending=reason is not None)
            if reason is not None:
                self.rs.stops.append(reason)
                self.rs.phase += 1
                self.rs.phase_started = False
            if self.on_record is not None:
                self.on_record(self, point)
        return self.summary()

    def chunk_done(self, sim) -> None:
        if self.on_chunk is not None:
            self.on_chunk(self)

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
