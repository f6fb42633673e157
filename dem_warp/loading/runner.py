"""Running a load protocol (MODEL.md §6).

A :class:`~dem_warp.scene.protocol.Protocol` is a list of phases. A phase sets how each axis is
driven when it starts and, at every recorded point, says whether it is over. :class:`Runner`
runs the phases on a :class:`~dem_warp.core.simulator.Simulator`, records the curve, tracks the peak
and writes checkpoints. The axial direction is z. Stresses and strains are compression positive.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field

from dem_warp.core.guard import QuasiStaticWarning, increment_resolution_message, increment_too_fine, too_fast_message
from dem_warp.loading.measure import Measurement, energy_terms
from dem_warp.scene.protocol import KINDS, Consolidation, Loading, Phase, Protocol  # noqa: F401  (their home)

__all__ = ["KINDS", "Protocol", "Phase", "Consolidation", "Loading", "Runner", "RunnerState"]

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
        return self.frame.axes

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
        scene: :meth:`run`; a batch: dem_warp.apps.batch), the runner does everything between them;
        returns :meth:`summary` at the end."""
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
                    self.check_rate()
            if sim.state.step >= p.max_steps:
                self.rs.stops.append(f"step limit {p.max_steps} reached")
                break
            steps = min(self.record_every, p.max_steps - sim.state.step)
            left = phase.steps_left(self)
            yield from sim.chunks(steps if left is None else min(steps, left))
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
