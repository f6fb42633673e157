"""What a load protocol does, as data: parameters and phases.

What a load protocol does, as data: its parameters with their bounds, and its phases, each an
intent (stress-control the walls to a target; drive the axial strain with the sides held one way)
that dem_warp.loading.runner.Runner carries out on the loading device and judges at every curve
point (MODEL.md §6). Plain Python: a scene reads it without Warp. The axial direction is z;
stresses and strains are compression positive.
"""
from __future__ import annotations

from dataclasses import dataclass

from dem_warp.scene.params import Checked, Choice, check, param


class ProtocolKind(Choice):
    UNIAXIAL_COMPRESSION = "uniaxial_compression"
    UNIAXIAL_TENSION = "uniaxial_tension"
    HYDROSTATIC = "hydrostatic"
    TRIAXIAL_COMPRESSION = "triaxial_compression"
    TRIAXIAL_EXTENSION = "triaxial_extension"
    PROPORTIONAL = "proportional"


KINDS = ProtocolKind.values()


class Lateral(Choice):
    """How a loading phase holds the lateral walls (or the membrane)."""
    OFF = "off"                        # free: the walls follow the specimen's faces
    STRESS = "stress"                  # held at the confinement
    PROPORTIONAL = "proportional"      # at ratio x the axial stress


@dataclass(frozen=True)
class Consolidation:
    """The walls of ``axes`` (None: all of the device's: walls, or platens and membrane)
    stress-controlled and ramped to ``target`` (Pa); over when the ramp is done and every stress
    is within the protocol's tolerance of it."""
    name: str
    target: float
    axes: tuple | None = None


@dataclass(frozen=True)
class Loading:
    """The axial strain driven at the protocol's rate (``axial_sign`` +1 compresses), the sides
    held as ``lateral`` says; over at the strain limit, after the peak's drop, or (tension on
    walls) when the platens lose contact."""
    name: str
    axial_sign: float = 1.0
    lateral: str = Lateral.OFF


@dataclass
class Protocol(Checked):
    """What is done to the specimen. SI units; stresses compression positive.

      kind            one of KINDS
      strain_rate     axial strain rate of the loading phase, 1/s (> 0; its sign is set by kind)
      confinement     lateral stress of triaxial tests, Pa (>= 0)
      pressure        final pressure of a hydrostatic test, Pa (> 0)
      stress_rate     rate of the stress ramps, Pa/s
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
      servo_rate      servo speed cap as a strain rate of the wall's half-span, 1/s (0: 5 x the
                      larger of strain_rate and stress_rate / E)
      check_every     a stress-controlled phase is also judged every this many steps between
                      curve points further apart (a sparse curve ends it on time)
    """

    kind: str = param(ProtocolKind.UNIAXIAL_COMPRESSION, "-", "the test", choices=ProtocolKind)
    strain_rate: float = param(0.5, "1/s", "axial strain rate of the loading phase (the kind sets its direction)",
                               lo=0.0, lo_open=True)
    confinement: float = param(0.0, "Pa", "lateral stress of triaxial tests", lo=0.0)
    pressure: float = param(0.0, "Pa", "final pressure of a hydrostatic test", lo=0.0)
    stress_rate: float = param(2.0e10, "Pa/s", "rate of the stress ramps (hydrostatic, confinement, seating)",
                               lo=0.0, lo_open=True)
    ratio: float = param(0.0, "-", "proportional path: lateral = ratio x axial stress", lo=0.0)
    seating_stress: float = param(0.5e6, "Pa", "axial stress that seats the platens first (uniaxial compression, "
                                               "proportional)", lo=0.0)
    max_strain: float = param(0.02, "-", "stop: axial strain of the loading phase", lo=0.0, lo_open=True)
    peak_drop: float = param(0.7, "-", "stop: load below this fraction of the peak (0: off)", lo=0.0, hi=1.0,
                             hi_open=True)
    max_steps: int = param(2_000_000, "steps", "stop: total steps", lo=1)
    tolerance: float = param(0.02, "-", "a stress target is reached within this fraction", lo=0.0, hi=1.0,
                             lo_open=True, hi_open=True)
    servo_gain: float = param(0.05, "-", "servo: fraction of the wall-contact correction per step", lo=0.0, hi=1.0,
                              lo_open=True)
    servo_rate: float = param(0.0, "1/s", "servo speed cap as a strain rate (0: 5 x max(strain_rate, "
                                          "stress_rate / E))", lo=0.0)
    check_every: int = param(1000, "steps", "a stress-controlled phase is judged at every curve point and, "
                             "between points further apart, every this many steps (0: at the points only)", lo=0)

    def check(self) -> None:
        """The declared bounds (checked when made too, and again here after a change), then what
        a kind needs of the others."""
        check(self)
        if self.kind in (ProtocolKind.TRIAXIAL_COMPRESSION, ProtocolKind.TRIAXIAL_EXTENSION) and \
                not (self.confinement > 0.0):
            raise ValueError(f"a {self.kind} test needs confinement > 0 Pa (compression positive); "
                             f"got {self.confinement}.")
        if self.kind == ProtocolKind.HYDROSTATIC and not (self.pressure > 0.0):
            raise ValueError(f"a hydrostatic test needs pressure > 0 Pa (compression positive); got {self.pressure}.")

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
        return self.kind == ProtocolKind.UNIAXIAL_TENSION

    def phases(self) -> list[Consolidation | Loading]:
        k = self.kind
        seat = [Consolidation("seating", self.seating_stress, axes=("z",))] if self.seating_stress > 0 else []
        if k == ProtocolKind.UNIAXIAL_COMPRESSION:
            return seat + [Loading("compression", 1.0, Lateral.OFF)]
        if k == ProtocolKind.UNIAXIAL_TENSION:
            return [Loading("tension", -1.0, Lateral.OFF)]
        if k == ProtocolKind.HYDROSTATIC:
            return [Consolidation("hydrostatic", self.pressure)]
        if k == ProtocolKind.TRIAXIAL_COMPRESSION:
            return [Consolidation("confinement", self.confinement), Loading("compression", 1.0, Lateral.STRESS)]
        if k == ProtocolKind.TRIAXIAL_EXTENSION:
            return [Consolidation("confinement", self.confinement), Loading("extension", -1.0, Lateral.STRESS)]
        return seat + [Loading("proportional", 1.0, Lateral.PROPORTIONAL)]
