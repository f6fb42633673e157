"""Identification of the local parameters from macroscopic targets (MODEL.md §7).

The thesis' order, automated: the micro nu that gives the macro nu (elastic test; root
finding), then the micro E (secant steps on the elastic test; for one material the response is
linear in E and the first step is exact), then T on the tension peak, then C0 on the
compression peak, then optionally C0 on a triaxial peak. Where no elastic modulus is known but
the strain at the tension peak is (concrete, MODEL.md §8), the micro E is found from that strain
instead. Each strength-stage parameter first gets secant steps on the logarithm of its own
target; then Newton steps move all of them at once, with a Jacobian fitted to the runs made so
far, because T and C0 both move both peaks (C0 the tension peak through the Mohr-Coulomb cap).
zeta is kept unless the strains at both peaks are targets (then E takes the compression one
and zeta the tension one). Each step can run on a small specimen first and then be confirmed,
with one more correction, on the full one.

``batched``: the strength stage runs as rounds of trial runs stepped together
(dem_warp.apps.batch): each round runs the current parameters and one finite-difference step of
each parameter, for every test, in one batch, and takes a Newton step on the logarithms: a few
rounds of one run's wall time each on a GPU, instead of some thirty runs one after another.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace

import numpy as np
from scipy.optimize import brentq, least_squares

from dem_warp.scene.materials import MORTAR, Material, MicroMacro
from dem_warp.loading.runner import Protocol
from dem_warp.loading.run import make_run
from dem_warp.specimen.concrete import concrete_model


@dataclass
class Targets:
    """Macroscopic values to reach (SI, compression positive; strengths as positive numbers).
    None: not a target (the start material's value is kept)."""
    young: float | None
    poisson: float | None
    tensile_strength: float | None = None
    compressive_strength: float | None = None
    triaxial: tuple[float, float] | None = None      # (confinement, peak axial stress), Pa
    tension_peak_strain: float | None = None         # axial (platen) strain at the tension peak
    compression_peak_strain: float | None = None     # axial (platen) strain at the compression peak


class UnreachableTarget(ValueError):
    """A target no value of its parameter reaches; ``runs`` holds the runs made before."""

    def __init__(self, message: str, runs: list):
        super().__init__(message)
        self.runs = list(runs)


@dataclass
class TrialRun:
    """One run of the identification: the test, its specimen, the material tried, what it gave."""
    test: str
    specimen: str
    material: dict
    result: dict
    seconds: float


@dataclass
class Report:
    material: Material
    residuals: dict
    runs: list = field(default_factory=list)
    confirmed: dict = field(default_factory=dict)
    tol: float = 0.03

    @property
    def unreached(self) -> list[str]:
        """Targets off by more than the tolerance on the specimen that counts (the full one)."""
        final = self.confirmed or self.residuals
        return [k for k, v in final.items() if abs(v) > self.tol]

    @property
    def seconds(self) -> float:
        return sum(r.seconds for r in self.runs)

    def format(self) -> str:
        m = self.material
        both = {"tension_peak_strain", "compression_peak_strain"} <= set(self.residuals)   # zeta among the unknowns
        lines = [f"identified: E = {m.young / 1e9:.3f} GPa, nu = {m.poisson:.4f}, T = {m.tensile_strength / 1e6:.3f} MPa, "
                 f"C0 = {m.cohesion / 1e6:.3f} MPa, zeta = {m.softening:g} ({'identified' if both else 'kept'})"]
        for name, res in (("small specimen", self.residuals), ("full specimen", self.confirmed)):
            if res:
                lines.append(f"residuals on the {name}: " + ", ".join(f"{k} {100 * v:+.2f} %" for k, v in res.items()))
        if self.unreached:
            lines.append(f"NOT reached within {100 * self.tol:g} %: " + ", ".join(self.unreached) +
                         " (the parameter barely moves that target, or the targets conflict)")
        lines.append(f"{len(self.runs)} runs, {self.seconds:.1f} s")
        return "\n".join(lines)


class Tester:
    """Macroscopic tests of one specimen (no files): elastic, tension, compression, triaxial."""

    def __init__(self, specimen, name: str, strain_rate: float = 20.0, damping: float = 0.4, device: str = "cpu",
                 record_every: int = 100, tension_rate: float | None = None, model_options: dict | None = None,
                 solver: dict | None = None):
        self.specimen, self.name = specimen, name
        # keyword arguments of concrete_model (micro_macro, rock, ...) and of the Simulator (law, ...)
        self.model_options, self.solver = dict(model_options or {}), dict(solver or {})
        self.strain_rate, self.damping, self.device, self.record_every = strain_rate, damping, device, record_every
        self.tension_rate = tension_rate or strain_rate      # a brittle tension peak comes early: load it slower
        self.runs: list[TrialRun] = []
        self._done: dict = {}

    def run(self, test: str, material: Material) -> dict:
        """The test's result; a test already run with the same material is not run again."""
        key = (test, material)
        if key in self._done:
            return self._done[key]
        t = time.perf_counter()
        model, mat, protocol = self._setup(test, material)
        runner = make_run(model, protocol, **self._options()).runner
        summary = runner.run()
        return self._keep(test, material, mat, runner, summary, time.perf_counter() - t)

    def run_many(self, pairs) -> list[dict]:
        """The results of several (test, material) pairs, the ones not run yet stepped together
        in one batch (dem_warp.apps.batch; each gives what :meth:`run` gives, bit for bit on the CPU)."""
        from dem_warp.apps.batch import Batch, SceneSpec
        todo = list(dict.fromkeys(p for p in pairs if p not in self._done))
        if len(todo) > 1:
            t = time.perf_counter()
            setups = [self._setup(test, material) for test, material in todo]
            batch = Batch([SceneSpec(model, protocol, self._options()) for model, _, protocol in setups])
            batch.run()
            share = (time.perf_counter() - t) / len(todo)      # the batch's wall time, shared out
            for (test, material), (_, mat, _), scene in zip(todo, setups, batch.scenes):
                if scene.error is not None:
                    raise scene.error
                self._keep(test, material, mat, scene.run.runner, scene.summary, share)
        return [self.run(test, material) for test, material in pairs]

    def _options(self) -> dict:
        return {"record_every": self.record_every, "record_energy": False, "damping": self.damping, **self.solver}

    def _setup(self, test: str, material: Material):
        """(model, material as run, protocol) of one test."""
        if test == "elastic":      # strengths out of reach: only the elastic response is measured
            mat = material.with_(tensile_strength=1e3 * material.tensile_strength, cohesion=1e3 * material.cohesion)
            protocol = Protocol(strain_rate=self.strain_rate, max_strain=4e-4, peak_drop=0.0)
        elif test == "tension":
            mat = material
            protocol = Protocol(kind="uniaxial_tension", strain_rate=self.tension_rate, max_strain=0.01, peak_drop=0.7)
        elif test == "compression":
            mat = material
            protocol = Protocol(strain_rate=self.strain_rate, max_strain=0.03, peak_drop=0.8)
        else:
            mat = material
            protocol = Protocol(kind="triaxial_compression", confinement=float(test.split(":")[1]),
                                stress_rate=1e12, strain_rate=self.strain_rate, max_strain=0.05, peak_drop=0.9)
        return concrete_model(self.specimen, mortar=mat, device=self.device, **self.model_options), mat, protocol

    def _keep(self, test: str, material: Material, mat: Material, runner, summary: dict, seconds: float) -> dict:
        """The measured values of a finished test, kept for :meth:`results`."""
        c = {k: np.asarray(v) for k, v in runner.curve.items()}
        load = c["phase"] == c["phase"].max()
        out = {"peak": abs(summary.get("peak_axial_stress", np.nan))}
        if "peak_axial_strain" in summary:    # post-peak: mean slope from the peak to the end
            i = int(np.argmax(np.abs(c["axial_stress"])))
            d_strain = abs(c["axial_strain"][-1] - c["axial_strain"][i])
            out["strain_at_peak"] = abs(float(summary["peak_axial_strain"]))          # platens
            out["gauge_strain_at_peak"] = abs(float(c["gauge_axial_strain"][i]))      # inside (MODEL.md §6)
            out["post_peak_slope"] = float((abs(c["axial_stress"][-1]) - out["peak"]) / d_strain) if d_strain else np.nan
        if test == "elastic":
            ea, sa, el = c["axial_strain"][load], c["axial_stress"][load], c["lateral_strain"][load]
            keep = ea > 0.25 * ea.max()
            out["young"] = float(np.polyfit(ea[keep], sa[keep], 1)[0])
            out["poisson"] = float(-np.polyfit(ea[keep], el[keep], 1)[0])
        self.runs.append(TrialRun(test, self.name, {"young": mat.young, "poisson": mat.poisson,
                                               "tensile_strength": mat.tensile_strength, "cohesion": mat.cohesion,
                                               "softening": mat.softening}, out, seconds))
        self._done[(test, material)] = out
        return out

    def results(self):
        """(test, material) and result of every test run so far."""
        return self._done.items()


def _secant_log(f, x0: float, target: float, tol: float, max_iter: int = 8) -> tuple[float, float, bool]:
    """x with f(x) within tol of target, by secant steps on (log x, log f); f increasing.

    Returns (best x, its f, reached). Stops early, unreached, when f does not respond to x
    (less than 1 % of log-slope): that target is not controlled by this parameter.
    """
    xs, ys = [x0], [f(x0)]
    while abs(ys[-1] / target - 1.0) > tol and len(xs) < max_iter:
        if len(xs) == 1:
            x = xs[-1] * target / ys[-1]          # first step: proportional
        else:
            slope = (math.log(ys[-1]) - math.log(ys[-2])) / (math.log(xs[-1]) - math.log(xs[-2]) or 1e-12)
            if slope < 0.01:
                break
            x = xs[-1] * math.exp((math.log(target) - math.log(ys[-1])) / slope)
        xs.append(x)
        ys.append(f(x))
    i = int(np.argmin([abs(y / target - 1.0) for y in ys]))
    return xs[i], ys[i], abs(ys[i] / target - 1.0) <= tol


def _strength_goals(targets: Targets) -> list[tuple[str, str, str]]:
    """(parameter, test, measured key) of each strength-stage target, in the thesis' order.

    A strain at a peak is set by E (stiffer links, earlier peak). With both strains as targets,
    E takes the compression one and the softening zeta the tension one: zeta moves the tension
    peak's strain (the links' post-elastic stretch) far more than the compression peak's, which
    sliding sets."""
    goals = []
    if targets.compression_peak_strain:
        goals.append(("young", "compression", "inverse_strain"))
        if targets.tension_peak_strain:
            goals.append(("softening", "tension", "strain"))
    elif targets.tension_peak_strain:
        goals.append(("young", "tension", "inverse_strain"))
    if targets.tensile_strength:
        goals.append(("tensile_strength", "tension", "peak"))
    if targets.compressive_strength:
        goals.append(("cohesion", "compression", "peak"))
    return goals


def _goal_value(targets: Targets, key: str, test: str) -> float:
    strain = targets.tension_peak_strain if test == "tension" else targets.compression_peak_strain
    if key == "inverse_strain":
        return 1.0 / strain
    if key == "strain":
        return strain
    return targets.tensile_strength if test == "tension" else targets.compressive_strength


def _value(out: dict, key: str) -> float:
    if key == "inverse_strain":
        return 1.0 / out["strain_at_peak"]
    return out["strain_at_peak"] if key == "strain" else out.get("peak")


def _measure(tester: Tester, test: str, key: str, material: Material) -> float:
    return _value(tester.run(test, material), key)


def _label(test: str, key: str) -> str:
    """The residual's name: the target a (test, key) goal aims at."""
    if key == "peak":
        return "tensile_strength" if test == "tension" else "compressive_strength"
    return f"{test}_peak_strain"


def _joint_newton(tester: Tester, mat: Material, targets: Targets, goals, tol: float, max_iter: int = 6) -> Material:
    """Newton steps on the logarithms of the parameters for all targets at once.

    T and C0 both move both peaks (T^0.66 C0^0.38 in tension, T^0.56 C0^0.46 in compression on
    the test cube): alternating secants converge slowly on such a pair. The Jacobian is fitted
    (least squares, log-log) to the runs already made with the other parameters unchanged, the
    nearest ones first; every step is a pair of new runs that enlarges that set.
    """
    names = [g[0] for g in goals]
    fixed = {f.name for f in fields(Material)} - set(names) - {"name"}

    def samples(test, key):
        xs, ys = [], []
        for (t, m), out in tester.results():
            if t == test and all(getattr(m, f) == getattr(mat, f) for f in fixed):
                y = _value(out, key)
                if y and y > 0 and math.isfinite(y):
                    xs.append([math.log(getattr(m, n)) for n in names])
                    ys.append(math.log(y))
        return np.asarray(xs), np.asarray(ys)

    for _ in range(max_iter):
        here = np.array([math.log(getattr(mat, n)) for n in names])
        gap = np.array([math.log(_goal_value(targets, key, test)) - math.log(_measure(tester, test, key, mat))
                        for _, test, key in goals])
        if np.all(np.abs(np.expm1(gap)) <= tol):
            break
        jac = np.zeros((len(goals), len(names)))
        for row, (_, test, key) in enumerate(goals):
            xs, ys = samples(test, key)
            near = np.argsort(np.linalg.norm(xs - here, axis=1))[:2 * len(names) + 2]
            a = np.column_stack([np.ones(len(near)), xs[near] - here])
            coef = np.linalg.lstsq(a, ys[near], rcond=1e-6)[0]     # min-norm where a direction is unexplored
            jac[row] = coef[1:]
        try:
            step = np.linalg.solve(jac, gap)
        except np.linalg.LinAlgError:
            break
        step = np.clip(step, -0.5, 0.5)        # at most a factor 1.65 per step
        mat = mat.with_(**{n: float(math.exp(h + d)) for n, h, d in zip(names, here, step)})
    return mat


def _batched_newton(tester: Tester, mat: Material, targets: Targets, goals, tol: float, max_rounds: int = 8,
                    h: float = 0.1) -> Material:
    """Newton steps on the logarithms of the parameters, each round one batch: every test at the
    current parameters and at one step of ``h`` (in log) of each parameter, so the Jacobian is
    a finite difference measured in the same round."""
    names = [g[0] for g in goals]
    tests = list(dict.fromkeys(g[1] for g in goals))
    for _ in range(max_rounds):
        here = np.array([math.log(getattr(mat, n)) for n in names])
        points = [mat] + [mat.with_(**{n: float(math.exp(x + h))}) for n, x in zip(names, here)]
        tester.run_many([(test, p) for p in points for test in tests])
        y0 = np.array([math.log(_measure(tester, test, key, mat)) for _, test, key in goals])
        gap = np.array([math.log(_goal_value(targets, key, test)) for _, test, key in goals]) - y0
        if np.all(np.abs(np.expm1(gap)) <= tol):
            break
        jac = np.array([[(math.log(_measure(tester, test, key, p)) - y) / h for p in points[1:]]
                        for (_, test, key), y in zip(goals, y0)])
        try:
            step = np.linalg.lstsq(jac, gap, rcond=1e-6)[0]
        except np.linalg.LinAlgError:
            break
        step = np.clip(step, -0.5, 0.5)        # at most a factor 1.65 per round
        mat = mat.with_(**{n: float(math.exp(x + d)) for n, x, d in zip(names, here, step)})
    return mat


def identify_on(tester: Tester, targets: Targets, start: Material, tol: float = 0.03,
                micro_macro: MicroMacro = MicroMacro(), batched: bool = False) -> tuple[Material, dict]:
    """One specimen: returns the identified material and the relative residual of each target."""
    mat = start
    residuals = {}
    micro_macro = tester.model_options.get("micro_macro", micro_macro)
    if targets.poisson is not None:
        # nu: macro nu depends on micro nu only (K_s / K_n); brentq on the micro nu
        nu_max = 1.0 / micro_macro.alpha - 1e-4

        def nu_gap(nu):
            return tester.run("elastic", mat.with_(poisson=nu))["poisson"] - targets.poisson
        lo, hi = 0.0, nu_max
        g_lo, g_hi = nu_gap(lo), nu_gap(hi)
        if g_lo * g_hi > 0:
            reach = sorted((g_lo + targets.poisson, g_hi + targets.poisson))
            raise UnreachableTarget(
                f"macro nu = {targets.poisson:g} is out of reach on this specimen: micro nu from 0 to 1/alpha = "
                f"{nu_max:.4f} (K_s >= 0, MODEL.md §4) gives macro nu from {reach[0]:.4f} to {reach[1]:.4f}. "
                "Choose a target in that range, or another micro-macro relation (alpha).", tester.runs)
        else:
            nu = brentq(nu_gap, lo, hi, xtol=1e-4, rtol=1e-3, maxiter=12)
        mat = mat.with_(poisson=float(nu))
    if targets.young is not None:
        e, _, _ = _secant_log(lambda x: tester.run("elastic", mat.with_(young=x))["young"], mat.young,
                              targets.young, tol / 2)
        mat = mat.with_(young=e)
        check = tester.run("elastic", mat)          # measured, not assumed
        residuals["young"] = check["young"] / targets.young - 1.0
        if targets.poisson is not None:
            residuals["poisson"] = (check["poisson"] - targets.poisson) / targets.poisson
    # strengths (and E from the strain at the tension peak): one pass of secants, each parameter
    # on its own target, then joint Newton steps (the parameters move every target)
    goals = _strength_goals(targets)
    if batched and goals:
        mat = _batched_newton(tester, mat, targets, goals, tol / 2)
        goals_left = []
    else:
        goals_left = goals
    for name, test, key in goals_left:
        value, _, _ = _secant_log(lambda x: _measure(tester, test, key, mat.with_(**{name: x})), getattr(mat, name),
                                  _goal_value(targets, key, test), tol / 2)
        mat = mat.with_(**{name: value})
    if len(goals_left) > 1:
        mat = _joint_newton(tester, mat, targets, goals, tol / 2)
    for name, test, key in goals:
        label = _label(test, key)
        residuals[label] = _measure(tester, test, key, mat) / _goal_value(targets, key, test) - 1.0
        if key == "inverse_strain":
            residuals[label] = 1.0 / (1.0 + residuals[label]) - 1.0      # reported on the strain itself
    if targets.triaxial:
        conf, peak_target = targets.triaxial
        c0, peak, _ = _secant_log(lambda x: tester.run(f"triaxial:{conf}", mat.with_(cohesion=x))["peak"],
                                  mat.cohesion, peak_target, tol / 2)
        mat = mat.with_(cohesion=c0)
        residuals["triaxial_peak"] = peak / peak_target - 1.0
    return mat, residuals


def confirm(tester: Tester, targets: Targets, mat: Material, batched: bool = False) -> dict:
    """The identified material on another specimen: the residual of every target."""
    res = {}
    if batched:           # the tests it needs, stepped together
        tests = (["elastic"] if targets.young is not None or targets.poisson is not None else []) + \
            (["tension"] if targets.tensile_strength or targets.tension_peak_strain else []) + \
            (["compression"] if targets.compressive_strength or targets.compression_peak_strain else []) + \
            ([f"triaxial:{targets.triaxial[0]}"] if targets.triaxial else [])
        tester.run_many([(t, mat) for t in tests])
    if targets.young is not None or targets.poisson is not None:
        e = tester.run("elastic", mat)
        if targets.young is not None:
            res["young"] = e["young"] / targets.young - 1.0
        if targets.poisson is not None:
            res["poisson"] = e["poisson"] / targets.poisson - 1.0
    if targets.tensile_strength:
        res["tensile_strength"] = tester.run("tension", mat)["peak"] / targets.tensile_strength - 1.0
    if targets.tension_peak_strain:
        res["tension_peak_strain"] = tester.run("tension", mat)["strain_at_peak"] / targets.tension_peak_strain - 1.0
    if targets.compressive_strength:
        res["compressive_strength"] = tester.run("compression", mat)["peak"] / targets.compressive_strength - 1.0
    if targets.compression_peak_strain:
        res["compression_peak_strain"] = (tester.run("compression", mat)["strain_at_peak"] /
                                          targets.compression_peak_strain - 1.0)
    if targets.triaxial:
        conf, peak = targets.triaxial
        res["triaxial_peak"] = tester.run(f"triaxial:{conf}", mat)["peak"] / peak - 1.0
    return res


def identify(specimen, targets: Targets, start: Material = MORTAR, *, small=None, tol: float = 0.03,
             strain_rate: float = 20.0, device: str = "cpu", record_every: int = 100,
             tension_rate: float | None = None, model_options: dict | None = None,
             solver: dict | None = None, batched: bool = False) -> Report:
    """Identifies the local parameters (on ``small`` first when given, then confirmed on
    ``specimen``, and the identification rerun there from the small specimen's values, E first
    corrected by the measured ratio, if any target is still off by more than ``tol``).
    ``record_every``: steps between curve points (a strain target needs them dense);
    ``tension_rate``: strain rate of the tension tests (default ``strain_rate``);
    ``model_options`` and ``solver``: keyword arguments of the model (micro-macro constants, the
    rock) and of the simulator (the law's readings, damping) of every test run; ``batched``: the
    strength stage in rounds of trial runs stepped together (the module's docstring)."""
    kw = {"device": device, "record_every": record_every, "tension_rate": tension_rate,
          "model_options": model_options, "solver": solver}
    first = Tester(small if small is not None else specimen, "small" if small is not None else "full", strain_rate,
                   **kw)
    mat, residuals = identify_on(first, targets, start, tol, batched=batched)
    runs = list(first.runs)
    confirmed = {}
    if small is not None:
        full = Tester(specimen, "full", strain_rate, **kw)
        confirmed = confirm(full, targets, mat, batched)
        if any(abs(v) > tol for v in confirmed.values()):
            again = replace(mat, young=mat.young / (1.0 + confirmed["young"])) if "young" in confirmed else mat
            mat, _ = identify_on(full, targets, again, tol, batched=batched)
            confirmed = confirm(full, targets, mat, batched)
        runs += full.runs
    return Report(mat, residuals, runs, confirmed, tol)


@dataclass
class MicroMacroFit:
    """alpha, beta, gamma identified on one packing (MODEL.md §4, "micro-macro constants"), with
    the elastic tests they come from: micro nu, r = K_s / K_n, the interior modulus over
    K_n D_eq / S_int (g) and the interior Poisson ratio, each measured by the gauges."""
    micro_macro: MicroMacro
    rows: list

    def format(self) -> str:
        mm = self.micro_macro
        lines = [f"alpha = {mm.alpha:.4f}, beta = {mm.beta:.4f}, gamma = {mm.gamma:.4f}"]
        for r in self.rows:
            lines.append(f"  micro nu {r['micro_poisson']:.3f}: r = K_s/K_n {r['r']:.4f}, interior E / micro E "
                         f"{r['young_ratio']:.4f}, interior nu {r['poisson']:.4f}, g {r['g']:.4f} "
                         f"({r['seconds']:.1f} s)")
        return "\n".join(lines)


def elastic_interior(specimen, material: Material, micro_macro: MicroMacro = MicroMacro(), *,
                     strain_rate: float = 1.0, max_strain: float = 2e-4, damping: float = 0.4,
                     device: str = "cpu", record_every: int = 100) -> dict:
    """Interior modulus and Poisson ratio (gauges, MODEL.md §6) of a simple compression between
    frictionless walls with the strengths out of reach: the elastic response of the packing."""
    mat = material.with_(tensile_strength=1e3 * material.tensile_strength, cohesion=1e3 * material.cohesion)
    model = concrete_model(specimen, mortar=mat, device=device, micro_macro=micro_macro)
    protocol = Protocol(strain_rate=strain_rate, max_strain=max_strain, peak_drop=0.0)
    run = make_run(model, protocol, record_every=record_every, record_energy=False, damping=damping)
    run.runner.run()
    c = {k: np.asarray(v) for k, v in run.runner.curve.items()}
    gauge, stress, lateral = c["gauge_axial_strain"], c["axial_stress"], c["lateral_strain"]
    load = c["phase"] == c["phase"].max()
    keep = load & (stress > 0.3 * stress[load].max())
    return {"young": float(np.polyfit(gauge[keep], stress[keep], 1)[0]),
            "poisson": float(-np.polyfit(gauge[keep], lateral[keep], 1)[0]),
            "platen_young": float(np.polyfit(c["axial_strain"][keep], stress[keep], 1)[0])}


def identify_micro_macro(specimen, material: Material = MORTAR, poissons=(0.02, 0.1, 0.2), *,
                         start: MicroMacro = MicroMacro(), **kw) -> MicroMacroFit:
    """alpha, beta, gamma of Hentz's relation for one packing, so that the interior modulus and
    Poisson ratio equal the micro E and nu (as the relation intends; thesis §3.2.1).

    Each elastic test (micro nu in ``poissons``, constants ``start``) fixes r = K_s / K_n and
    K_n D_eq / S_int = E kappa; it measures g = E_int / (E kappa) and nu_int. Hentz's form is
    g = (beta + gamma r) / (alpha + r) and nu_int = (1 - r) / (alpha + r); the three constants are
    fitted to both by least squares on their relative misfits (the Poisson ratio's with a floor of
    0.05, as a disordered packing keeps nu_int > 0 at r = 1, which the form cannot give). The
    response is linear in E, so E itself is any value; the defaults span the thesis' rock (0.02)
    and mortar (0.1)."""
    rows = []
    for nu in poissons:
        t = time.perf_counter()
        mm = start
        kappa = (1 + mm.alpha) / (mm.beta * (1 + nu) + mm.gamma * (1 - mm.alpha * nu))
        r = (1 - mm.alpha * nu) / (1 + nu)
        out = elastic_interior(specimen, material.with_(poisson=float(nu)), mm, **kw)
        rows.append({"micro_poisson": float(nu), "r": r, "kappa": kappa, "young_ratio": out["young"] / material.young,
                     "g": out["young"] / (material.young * kappa), "poisson": out["poisson"],
                     "platen_young_ratio": out["platen_young"] / material.young,
                     "seconds": time.perf_counter() - t})
    r = np.array([row["r"] for row in rows])
    nu_int = np.array([row["poisson"] for row in rows])
    g = np.array([row["g"] for row in rows])

    def misfit(p):      # relative misfit of the modulus and of the Poisson ratio (floor 0.05)
        a, b, c = p
        return np.concatenate([(b + c * r) / (a + r) / g - 1.0, ((1 - r) / (a + r) - nu_int) / np.maximum(nu_int, 0.05)])
    alpha, beta, gamma = least_squares(misfit, [start.alpha, start.beta, start.gamma],
                                       bounds=([0.5, 0.0, 0.0], [50.0, 50.0, 50.0])).x
    alpha, beta, gamma = float(alpha), float(beta), float(gamma)
    return MicroMacroFit(MicroMacro(alpha, float(beta), float(gamma)), rows)
