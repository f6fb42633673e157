"""The divergence guard and the errors and warnings of a run gone wrong.

The divergence guard during a run and the errors and warnings of a run that goes wrong (MODEL.md §5).

Plain Python (dem_warp imports it without Warp).
"""
from __future__ import annotations

import numpy as np


class DivergenceError(RuntimeError):
    """The run blew up. ``cause`` names the likely reason and ``remedy`` what to change."""

    def __init__(self, what: str, cause: str, remedy: str, step: int):
        self.what, self.cause, self.remedy, self.step = what, cause, remedy, step
        super().__init__(f"run diverged at step {step}: {what}. Likely cause: {cause}. Remedy: {remedy}.")


class ContactCapacityError(RuntimeError):
    """A contact row needs more slots than the run was given."""


def diagnose(what: str, step: int, dt: float, dt_critical: float, damping: float) -> DivergenceError:
    ratio = dt / dt_critical if dt_critical > 0 else float("inf")
    if ratio > 1.0:
        cause = (f"time step too large: dt = {dt:.3e} s is {ratio:.2f} x the critical estimate "
                 f"sqrt(m/K_eq) = {dt_critical:.3e} s")
        remedy = "leave dt unset and use a safety factor p <= 1 (default 0.5), or lower dt below the estimate"
    elif damping == 0.0:
        cause = (f"undamped dynamics with dt at {ratio:.2f} x the estimate: energy is fed faster than "
                 "links can carry it (loading too fast, or new stiff contacts)")
        remedy = "add local damping (0.1-0.4), slow the loading, or lower p"
    else:
        cause = (f"a bad parameter (dt is {ratio:.2f} x the estimate, damping {damping}): e.g. a zero or "
                 "tiny mass, an extreme stiffness, or a contact much stiffer than the links")
        remedy = "check E, nu, density and compactness, lower p, and check the specimen for tiny spheres"
    return DivergenceError(what, cause, remedy, step)


class Guard:
    """The divergence guard after each chunk: a non-finite position or velocity, or the kinetic
    energy of the free degrees of freedom growing by more than ``energy_growth`` in one chunk (in
    two chunks in a row when loads drive the specimen and dt is within the estimate: a fast platen
    hitting the specimen makes one jump, which the protocol's quasi-static check reports), stops
    the run with a :class:`DivergenceError` naming the likely cause and the remedy. Energies below
    ``floor`` (that stored at a link strain of 1e-5) mean nothing and are not judged."""

    def __init__(self, energy_growth: float, floor: float):
        self.energy_growth, self.floor = float(energy_growth), float(floor)
        self.last_energy: float | None = None
        self.strikes = 0

    @staticmethod
    def floor_of(k_n, d_eq) -> float:
        """The energy stored at a link strain of 1e-5 in links of stiffness ``k_n`` and length
        ``d_eq`` (host arrays)."""
        if not len(k_n):
            return 0.0
        k_n, d_eq = np.asarray(k_n, dtype=np.float64), np.asarray(d_eq, dtype=np.float64)
        return float(0.5 * np.sum(k_n * (1e-5 * d_eq) ** 2))

    def check(self, nonfinite: bool, energy: float, *, step: int, dt: float, dt_critical: float, damping: float,
              driven: bool) -> None:
        """Judges the chunk that ended at ``step``: ``nonfinite``, what the status says, and
        ``energy``, the free kinetic energy now; ``driven``: loading devices drive the specimen."""
        if nonfinite:
            raise diagnose("a position or velocity became non-finite", step, dt, dt_critical, damping)
        floor = self.floor
        if energy > floor and energy > self.energy_growth * max(self.last_energy, floor):
            self.strikes += 1
            if self.strikes >= (2 if driven and dt <= dt_critical else 1):
                raise diagnose(f"kinetic energy grew more than {self.energy_growth:g}x in a chunk, to "
                               f"{energy:.3e} J", step, dt, dt_critical, damping)
        else:
            self.strikes = 0
        self.last_energy = energy

    def state_dict(self) -> dict:
        return {"last_energy": self.last_energy, "growth_strikes": self.strikes}

    def load_state_dict(self, sc: dict) -> None:
        self.strikes = int(sc["growth_strikes"])
        self.last_energy = None if sc["last_energy"] is None else float(sc["last_energy"])


RELATIVE_RESOLUTION = {"float32": 6e-8, "float64": 1.1e-16}   # half an ulp, relative


class QuasiStaticWarning(UserWarning):
    """A protocol's loading is too fast, or too fine, for the quasi-static curve it reports."""


def too_fast_message(ratio: float, strain: float, strain_rate: float, damping: float) -> str:
    return (f"loading too fast for quasi-static: kinetic / elastic energy = {ratio:.3g} at axial strain "
            f"{strain:.3e} (above 0.05 for 3 points in a row). Likely cause: strain_rate = {strain_rate:g} /s "
            f"excites the specimen's waves (damping {damping}). Remedy: lower strain_rate (at least "
            f"{max(ratio / 0.01, 2.0):.0f}x), or raise damping; peaks of a dynamic test are not the quasi-static ones")


def increment_too_fine(strain_per_step: float, max_strain: float, offset: float, height: float,
                       precision: str = "float32") -> bool:
    """The displacement increment of a step (strain_per_step x height) is below 10 ulp of the
    largest displacement the loading reaches: the offset already there plus max_strain x height."""
    return strain_per_step * height < 10 * RELATIVE_RESOLUTION[precision] * (max_strain * height + offset)


def increment_resolution_message(strain_per_step: float, max_strain: float, precision: str = "float32",
                                 offset: float = 0.0, height: float = 1.0) -> str:
    """The strain increment per step is below 10 ulp of the largest displacement (MODEL.md §1)."""
    eps = RELATIVE_RESOLUTION[precision]
    remedy = ("raise strain_rate, lower max_strain, or run in float64 (solver.precision = 'float64')"
              if precision == "float32" else "raise strain_rate or lower max_strain")
    start = (f" on top of displacements of {offset:.2e} m already there (a rigid motion or an earlier phase)"
             if offset > 0.1 * max_strain * height else "")
    return (f"strain increment per step {strain_per_step:.2e} is below {10 * eps:.0e} x the strain limit "
            f"{max_strain:g}{start}: {precision} displacements near the end of the test keep less than one "
            f"significant digit of each increment (relative resolution {eps:.0e}). Remedy: {remedy}")
