"""Materials, the micro-macro constants and the per-link-type law table (MODEL.md §2, §4, §7)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from dem_warp.scene.params import SOFTENING_SHEAR, Checked, ModelOptions, Physics, check, param


@dataclass(frozen=True)
class Material:
    """Local (micro) parameters of one phase. SI units, angles in degrees."""

    name: str
    young: float = param(unit="Pa", doc="micro Young's modulus E", lo=0.0, lo_open=True)
    poisson: float = param(unit="-", doc="micro Poisson ratio nu (<= 1/alpha)", lo=-1.0, lo_open=True)
    density: float = param(unit="kg/m3", doc="density rho (mass corrected by compactness)", lo=0.0, lo_open=True)
    cohesion: float = param(unit="Pa", doc="cohesion C0", lo=0.0, lo_open=True)
    tensile_strength: float = param(unit="Pa", doc="tensile strength T", lo=0.0, lo_open=True)
    softening: float = param(unit="-", doc="softening zeta (0: brittle)", lo=0.0)
    internal_friction_angle: float = param(unit="deg", doc="internal friction angle phi_i", lo=0.0, hi=90.0,
                                           hi_open=True)
    contact_friction_angle: float = param(unit="deg", doc="contact friction angle phi_c", lo=0.0, hi=90.0,
                                          hi_open=True)

    def with_(self, **changes) -> "Material":
        return replace(self, **changes)


# Thesis Table 4 (mortar MR30A7). Density from the composition of MODEL.md §8:
# sand 1464 + cement 440 + water 283 = 2187 kg/m3.
MORTAR = Material("mortar", 19e9, 0.1, 2187.0, 5.5e6, 9e6, 10.0, 6.0, 6.0)
# Thesis Table 3 (rock, silica aggregates), density 2630 kg/m3.
ROCK = Material("rock", 58e9, 0.02, 2630.0, 210e6, 63e6, 1e-4, 60.0, 60.0)
# The local parameters that give the thesis' values with the default law (softening links lose
# their cohesion) on the coarse thesis cube (10,157 spheres), identified by dem_warp.apps.identify in
# the thesis' order (T on a tension test, then C0 on a compression test; E, nu, zeta and the
# friction angles of Tables 3-4 kept): mortar tension 9.0 MPa and compression 59.5 MPa, rock
# tension 23.0 MPa (docs/THESIS.md, "The identified parameters").
MORTAR_IDENTIFIED = MORTAR.with_(tensile_strength=5.10e6, cohesion=14.38e6)
ROCK_IDENTIFIED = ROCK.with_(tensile_strength=15.79e6)


@dataclass(frozen=True)
class Interface:
    """The mortar-aggregate interface of MODEL.md §2: its C0 and T are the mortar's divided by
    ``factor``; with ``zone`` (m) > 0 the mortar links whose midpoint lies within it of an
    aggregate take that law too. The defaults are the scene keys' ``[model] interface_factor,
    interface_zone`` (declared in dem_warp.scene.params): the interface zone with the thesis' factor."""
    factor: float = ModelOptions.interface_factor
    zone: float = ModelOptions.interface_zone

    def scene(self) -> dict:
        """The scene overrides (dotted keys) that select this interface."""
        return {"model.interface_factor": self.factor, "model.interface_zone": self.zone}


# The default: a zone 0.5 mm thick with the thesis' factor 3; with the pore spheres kept as
# mortar (as Sdec kept them, the scene default specimen.keep_pores) 37.1 / 39.3 / 40.3 / 39.2 MPa
# in compression on the 2.5 cm cubes of 10k to 1M spheres, Table 4 (docs/THESIS.md).
INTERFACE_ZONE = Interface()
# The thesis' rule (its §2.4.3): factor 3, only the links that cross an aggregate's surface (one
# sphere thick); 38.7 to 52.2 MPa on the same cubes with the pores removed.
THESIS_INTERFACE = Interface(zone=0.0)
# The zone with the factor identified on the thesis' 37 MPa with the pores removed (with it,
# specimen.keep_pores = false): 34.9 / 37.0 / 37.1 / 35.8 MPa on the same cubes (docs/THESIS.md,
# "The zone on the 2.5 cm cubes").
INTERFACE_CALIBRATED = Interface(factor=2.5, zone=5e-4)
# The concrete's reading before the zone became the default (the first tables of docs/THESIS.md,
# `thesis.py --law written`, every "written" variant): the thesis' rule, the pore spheres removed.
THESIS_RULE_PORES_REMOVED = {**THESIS_INTERFACE.scene(), "specimen.keep_pores": False}


@dataclass(frozen=True)
class MicroMacro:
    """Constants of the Hentz micro-macro relation (thesis eq. 3.15). The defaults (declared with
    the scene keys in dem_warp.scene.params) are the thesis' own, from Rousseau (2009); those
    identified on this project's packings are :data:`PACKING_MICRO_MACRO`."""

    alpha: float = ModelOptions.alpha
    beta: float = ModelOptions.beta
    gamma: float = ModelOptions.gamma

    def check(self, poisson: float, what: str) -> None:
        if not (poisson <= 1.0 / self.alpha):
            raise ValueError(
                f"{what}: Poisson ratio nu = {poisson} exceeds 1/alpha = {1.0 / self.alpha:.4f} "
                f"(alpha = {self.alpha}); the micro-macro relation then gives K_s < 0. "
                f"Use nu <= {1.0 / self.alpha:.4f}.")
        if poisson <= -1.0:
            raise ValueError(f"{what}: Poisson ratio nu = {poisson} must be > -1.")


# the constants the thesis uses (Rousseau 2009, identified on Sdec's packings): the default
THESIS_MICRO_MACRO = MicroMacro()
# alpha, beta, gamma identified on this project's Jerier packings (elastic tests, interior gauges:
# dem_warp.apps.identify.identify_micro_macro; docs/THESIS.md): with them the interior modulus and
# Poisson ratio of a packing tuned to 12 links per sphere are the micro E and nu; the thesis'
# constants give 1.38-1.41 x E there, and about E between frictionless platens, as the thesis
# measures it. Selectable ([model] alpha, beta, gamma), not the default: docs/THESIS.md.
PACKING_MICRO_MACRO = MicroMacro(alpha=2.850, beta=2.399, gamma=4.329)


@dataclass(frozen=True)
class LinkLaw:
    """The readings of the cohesive link law that the thesis leaves open (MODEL.md §4, §9),
    compile-time switches of the link kernels. The default (declared with the scene keys in
    dem_warp.scene.params) is the reading the experiments of docs/THESIS.md support: a softening link
    loses its cohesion, so that C0 does not move the tension peak (thesis §4.1);
    :data:`WRITTEN_LAW` is the law exactly as the thesis writes it.

      softening_shear  shear of a softening link: 'kept' (full K_s and C0), 'cohesion_scaled' (C0
                       times the remaining normal capacity f_env(u_max) / (S_int T)), 'scaled'
                       (C0 and K_s times it), 'cohesion_lost' (C0 = 0 once the link softens)
      shear_rupture    a link whose shear reaches the Mohr-Coulomb limit breaks (then a
                       frictional contact where it touches) instead of sliding on the limit
    """

    softening_shear: str = Physics.softening_shear
    shear_rupture: bool = Physics.shear_rupture

    def check(self) -> None:
        if self.softening_shear not in SOFTENING_SHEAR:
            raise ValueError(f"softening_shear = {self.softening_shear!r} must be one of "
                             f"{', '.join(map(repr, SOFTENING_SHEAR))}.")


# the cohesive law exactly as the thesis writes it (eq. 3.18-3.21): full K_s and C0 while a link
# softens, rupture in tension only
WRITTEN_LAW = LinkLaw(softening_shear="kept", shear_rupture=False)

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


def interface_law(weak: Material, strong: Material, interface_factor: float = ModelOptions.interface_factor) -> LawRow:
    """Interface between two phases (MODEL.md §2): mean E and nu; C0 and T of the weaker phase
    divided by ``interface_factor``; its softening and friction angles."""
    return LawRow(f"{weak.name}-{strong.name}", 0.5 * (weak.young + strong.young),
                  0.5 * (weak.poisson + strong.poisson), weak.cohesion / interface_factor,
                  weak.tensile_strength / interface_factor, weak.softening,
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


def law_table(materials: list[Material], interface_factor: float = ModelOptions.interface_factor,
              names: list[str] | None = None) -> tuple[list[LawRow], list[list[int]]]:
    """Rows of the law table and the phase-pair -> row matrix; each row is named by the link
    type it is (MODEL.md §2): a pair of one phase by the phase's name (``names``, default the
    materials'), a pair of two phases "interface" (with more than two phases, "interface a-b").

    A pair of one phase uses that phase; a pair of two phases uses :func:`interface_law`
    with the phase of lower tensile strength as the weaker one.
    """
    names = list(names) if names is not None else [m.name for m in materials]
    rows = [LawRow.of(m, name) for m, name in zip(materials, names)]
    n = len(materials)
    pair = [[i if i == j else -1 for j in range(n)] for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            weak, strong = sorted((materials[i], materials[j]), key=lambda m: m.tensile_strength)
            name = "interface" if n == 2 else f"interface {names[i]}-{names[j]}"
            rows.append(interface_law(weak, strong, interface_factor).with_name(name))
            pair[i][j] = pair[j][i] = len(rows) - 1
    return rows, pair


@dataclass(frozen=True)
class Compaction(Checked):
    """Compaction of links under high confinement (MODEL.md §4, thesis §3.2.3; kernels.compaction).

    The thesis gives the law but not its constants; these defaults are this project's choice
    (a stiffness loss from a link strain of 0.5 %, pores closing from 2 %, a tangent stiffness
    rising from 0.1 K_n to 3.1 K_n) and are meant to be identified on a hydrostatic test.
    """

    eps_max: float = param(0.005, "-", "compressive link strain where the slider slips", lo=0.0, lo_open=True)
    eps_jeu: float = param(0.02, "-", "compressive link strain where the nonlinear spring engages", lo=0.0)
    a: float = param(3.0, "-", "stiffening amplitude: end slope (a + c) K_n", lo=0.0)
    b: float = param(50.0, "-", "curvature of the stiffening", lo=0.0, lo_open=True)
    c: float = param(0.1, "-", "slope at the start of compaction, in K_n", lo=0.0)
    shear_cap: float = param(300e6, "Pa", "shear cap C1: |F_s| <= S_int C1", lo=0.0, lo_open=True)

    def check(self) -> None:
        check(self)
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


@dataclass(frozen=True)
class MomentLaw(Checked):
    """Rolling and twisting resistance of the links (MODEL.md §4, "Moment law"; kernels.moment_law).

    Each link carries a moment, incremented by the relative rotation of its spheres (rolling:
    across the link, twisting: along it) with stiffnesses beta K_s R^2 (R = sqrt(S_int / pi), the
    link's section radius), and capped at eta R times the force that holds the link: its bond
    S_int T plus its compression. The thesis names the law (Sdec's "moment/rotation law in 3D",
    Plassiard et al. 2007) but not its constants; these defaults are this project's starting point
    for the factorial of docs/THESIS.md.
    """

    rolling_stiffness: float = param(1.0, "-", "beta_r: rolling stiffness k_r = beta_r K_s R^2", lo=0.0)
    twisting_stiffness: float = param(1.0, "-", "beta_t: twisting stiffness k_t = beta_t K_s R^2", lo=0.0)
    rolling_limit: float = param(1.0, "-", "eta_r: |M_r| <= eta_r R (S_int T + compression) (0: no moment "
                                           "beyond the elastic step)", lo=0.0)
    twisting_limit: float = param(1.0, "-", "eta_t: |M_t| <= eta_t R (S_int T + compression)", lo=0.0)

    def check(self) -> None:
        check(self)

    @classmethod
    def of(cls, value) -> "MomentLaw | None":
        """A run's moment law from what a caller gave: a MomentLaw, True (the defaults), or
        False / None (off)."""
        if isinstance(value, cls) or value is None:
            return value
        if isinstance(value, bool):
            return cls() if value else None
        raise TypeError(f"moment_law = {value!r}: a MomentLaw, True or False.")
