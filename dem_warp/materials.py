"""Materials, the micro-macro constants and the per-link-type law table (MODEL.md §2, §4, §7)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Material:
    """Local (micro) parameters of one phase. SI units, angles in degrees."""

    name: str
    young: float                  # E, Pa (micro value fed to the micro-macro relation)
    poisson: float                # nu
    density: float                # rho, kg/m3 (mass is corrected by compactness, MODEL.md §5)
    cohesion: float               # C0, Pa
    tensile_strength: float       # T, Pa
    softening: float              # zeta; 0 is brittle
    internal_friction_angle: float  # phi_i, degrees
    contact_friction_angle: float   # phi_c, degrees

    def with_(self, **changes) -> "Material":
        return replace(self, **changes)


# Thesis Table 4 (mortar MR30A7). Density from the composition of MODEL.md §8:
# sand 1464 + cement 440 + water 283 = 2187 kg/m3.
MORTAR = Material("mortar", 19e9, 0.1, 2187.0, 5.5e6, 9e6, 10.0, 6.0, 6.0)
# Thesis Table 3 (rock, silica aggregates), density 2630 kg/m3.
ROCK = Material("rock", 58e9, 0.02, 2630.0, 210e6, 63e6, 1e-4, 60.0, 60.0)


@dataclass(frozen=True)
class MicroMacro:
    """Constants of the Hentz micro-macro relation (thesis eq. 3.15, Rousseau 2009)."""

    alpha: float = 3.7
    beta: float = 2.198
    gamma: float = 3.79

    def check(self, poisson: float, what: str) -> None:
        if not (poisson <= 1.0 / self.alpha):
            raise ValueError(
                f"{what}: Poisson ratio nu = {poisson} exceeds 1/alpha = {1.0 / self.alpha:.4f} "
                f"(alpha = {self.alpha}); the micro-macro relation then gives K_s < 0. "
                f"Use nu <= {1.0 / self.alpha:.4f}.")
        if poisson <= -1.0:
            raise ValueError(f"{what}: Poisson ratio nu = {poisson} must be > -1.")


@dataclass(frozen=True)
class LawRow:
    """One row of the interaction-law table read by the kernels (kernels.laws.InteractionLaw)."""

    name: str
    young: float
    poisson: float
    cohesion: float
    tensile_strength: float
    softening: float
    internal_friction_angle: float
    contact_friction_angle: float

    def with_name(self, name: str) -> "LawRow":
        return replace(self, name=name)

    @classmethod
    def of(cls, m: Material, name: str | None = None) -> "LawRow":
        return cls(name or m.name, m.young, m.poisson, m.cohesion, m.tensile_strength, m.softening,
                   m.internal_friction_angle, m.contact_friction_angle)


def interface_law(weak: Material, strong: Material, strength_factor: float = 3.0) -> LawRow:
    """Interface between two phases (MODEL.md §2): mean E and nu; C0 and T of the weaker phase
    divided by ``strength_factor``; its softening and friction angles."""
    return LawRow(f"{weak.name}-{strong.name}", 0.5 * (weak.young + strong.young),
                  0.5 * (weak.poisson + strong.poisson), weak.cohesion / strength_factor,
                  weak.tensile_strength / strength_factor, weak.softening,
                  weak.internal_friction_angle, weak.contact_friction_angle)


def validate_material(m: Material | LawRow, micro_macro: MicroMacro) -> None:
    what = f"material '{m.name}'"
    for field in ("young", "cohesion", "tensile_strength"):
        value = getattr(m, field)
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{what}: {field} = {value} must be a positive finite number (SI units).")
    if not (m.softening >= 0.0 and math.isfinite(m.softening)):
        raise ValueError(f"{what}: softening zeta = {m.softening} must be >= 0 (0 is brittle).")
    for field in ("internal_friction_angle", "contact_friction_angle"):
        value = getattr(m, field)
        if not (0.0 <= value < 90.0):
            raise ValueError(f"{what}: {field} = {value} degrees must be in [0, 90).")
    if isinstance(m, Material) and not (m.density > 0.0):
        raise ValueError(f"{what}: density = {m.density} must be > 0 kg/m3.")
    micro_macro.check(m.poisson, what)


def law_table(materials: list[Material], strength_factor: float = 3.0) -> tuple[list[LawRow], list[list[int]]]:
    """Rows of the law table and the phase-pair -> row matrix.

    A pair of one phase uses that phase; a pair of two phases uses :func:`interface_law`
    with the phase of lower tensile strength as the weaker one.
    """
    rows = [LawRow.of(m) for m in materials]
    n = len(materials)
    pair = [[i if i == j else -1 for j in range(n)] for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            weak, strong = sorted((materials[i], materials[j]), key=lambda m: m.tensile_strength)
            rows.append(interface_law(weak, strong, strength_factor))
            pair[i][j] = pair[j][i] = len(rows) - 1
    return rows, pair


@dataclass(frozen=True)
class Compaction:
    """Compaction of links under high confinement (MODEL.md §4, thesis §3.2.3; kernels.compaction).

    The thesis gives the law but not its constants; these defaults are this project's choice
    (a stiffness loss from a link strain of 0.5 %, pores closing from 2 %, a tangent stiffness
    rising from 0.1 K_n to 3.1 K_n) and are meant to be identified on a hydrostatic test.
    """

    eps_max: float = 0.005     # compressive link strain where the slider slips
    eps_jeu: float = 0.02      # compressive link strain where the nonlinear spring engages
    a: float = 3.0             # slope at the end of compaction is (a + c) K_n
    b: float = 50.0            # curvature of the stiffening
    c: float = 0.1             # slope at the start of compaction, in units of K_n
    shear_cap: float = 300e6   # C1, Pa: |F_s| <= S_int C1

    def check(self) -> None:
        if not (self.eps_max > 0.0):
            raise ValueError(f"compaction eps_max = {self.eps_max} must be > 0 (a compressive link strain).")
        if not (self.eps_jeu >= 0.0):
            raise ValueError(f"compaction eps_jeu = {self.eps_jeu} must be >= 0 (a compressive link strain).")
        if not (self.c >= 0.0):
            raise ValueError(f"compaction c = {self.c} must be >= 0 (slope at the start, in units of K_n).")
        if not (self.a + self.c >= self.c):
            raise ValueError(f"compaction a + c = {self.a + self.c} < c = {self.c}: the slope at the end of "
                             "compaction must not be below the slope at its start (a >= 0).")
        if not (self.b > 0.0):
            raise ValueError(f"compaction b = {self.b} must be > 0 (curvature).")
        if not (self.shear_cap > 0.0):
            raise ValueError(f"compaction shear cap C1 = {self.shear_cap} must be > 0 Pa.")

    @property
    def tangent_factor(self) -> float:
        """Largest tangent normal stiffness over K_n: bounds the critical time step."""
        return 1.0 + self.a + self.c
