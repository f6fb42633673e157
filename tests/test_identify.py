"""Identification (MODEL.md §7): targets reached within 3 %, confirmed on another packing."""
import pytest

from dem_warp.specimen.build import small_cube
import dem_warp as dw
from dem_warp.apps.identify import Targets, identify
from dem_warp.scene.materials import MORTAR, WRITTEN_LAW


@pytest.mark.slow
def test_identification_reaches_every_target_within_three_percent():
    small, other = small_cube(seed=0), small_cube(seed=1)
    targets = Targets(young=15e9, poisson=0.10, tensile_strength=9e6, compressive_strength=50e6)
    # the law these targets were made for; on this 379-sphere cube, nu = 0.1 needs a micro nu of 0.22,
    # whose weak shear caps compression below 50 MPa once softening links lose their cohesion
    report = identify(other, targets, MORTAR, small=small, solver={"law": WRITTEN_LAW})
    assert set(report.residuals) == {"young", "poisson", "tensile_strength", "compressive_strength"}
    assert all(abs(v) <= 0.03 for v in report.residuals.values()), report.format()
    assert all(abs(v) <= 0.03 for v in report.confirmed.values()), report.format()
    m = report.material
    assert 0.0 < m.poisson < 1 / dw.MicroMacro().alpha and m.softening == MORTAR.softening
    assert {r.specimen for r in report.runs} == {"small", "full"}
    assert "identified: E =" in report.format()


def test_identify_command_on_elastic_targets(tmp_path, capsys):
    import json
    from dem_warp.apps.cli import main
    spec = small_cube()
    spec.save(tmp_path / "cube.h5")
    assert main(["identify", "--specimen", str(tmp_path / "cube.h5"), "--young", "12e9", "--poisson", "0.08",
                 "--out", str(tmp_path / "report.json")]) == 0
    assert "identified: E =" in capsys.readouterr().out
    report = json.loads((tmp_path / "report.json").read_text())
    assert abs(report["residuals"]["poisson"]) <= 0.03 and abs(report["residuals"]["young"]) <= 0.03
    assert all(r["test"] == "elastic" for r in report["runs"])
    with pytest.raises(SystemExit, match="does not exist"):
        main(["identify", "--specimen", str(tmp_path / "missing.h5"), "--young", "1e10", "--poisson", "0.1"])


@pytest.mark.slow
def test_identification_recovers_the_parameters_that_made_the_targets():
    """Targets measured with known micro parameters; identified from another start, the same
    parameters come back. T and C0 move both peaks (tension ~ T^0.66 C0^0.38, compression ~
    T^0.56 C0^0.46 on this cube with the law as written): the pair is ill-conditioned, so the
    targets are held to 0.5 %. (With the default reading, softening links losing their cohesion,
    the targets are met as closely but C0 comes back within 10 % on this 379-sphere cube: the
    compression peak moves less with C0 there.)"""
    from dem_warp.apps.identify import Tester
    spec = small_cube(seed=0)
    truth = MORTAR.with_(young=25e9, poisson=0.15, tensile_strength=6e6, cohesion=8e6)
    solver = {"law": WRITTEN_LAW}
    made = Tester(spec, "truth", solver=solver)
    elastic = made.run("elastic", truth)
    targets = Targets(young=elastic["young"], poisson=elastic["poisson"],
                      tensile_strength=made.run("tension", truth)["peak"],
                      compressive_strength=made.run("compression", truth)["peak"])
    report = identify(spec, targets, MORTAR, tol=0.005, solver=solver)
    m = report.material
    assert all(abs(v) <= 0.005 for v in report.residuals.values()), report.format()
    assert abs(m.young / truth.young - 1) <= 0.03, report.format()
    assert abs(m.poisson / truth.poisson - 1) <= 0.05, report.format()
    assert abs(m.tensile_strength / truth.tensile_strength - 1) <= 0.05, report.format()
    assert abs(m.cohesion / truth.cohesion - 1) <= 0.08, report.format()


@pytest.mark.slow
def test_strain_at_the_tension_peak_sets_the_modulus_when_no_modulus_is_given():
    """Concrete-style targets (MODEL.md §8): tension peak and its strain only; E and T come back."""
    from dem_warp.apps.identify import Tester
    spec = small_cube(seed=0)
    truth = MORTAR.with_(young=30e9, tensile_strength=5e6, softening=0.1)
    made = Tester(spec, "truth", tension_rate=5.0, record_every=10)
    tension = made.run("tension", truth)
    targets = Targets(None, None, tensile_strength=tension["peak"], tension_peak_strain=tension["strain_at_peak"])
    report = identify(spec, targets, MORTAR.with_(softening=0.1), tension_rate=5.0, record_every=10)
    assert set(report.residuals) == {"tensile_strength", "tension_peak_strain"}
    assert all(abs(v) <= 0.03 for v in report.residuals.values()), report.format()
    m = report.material
    assert abs(m.young / truth.young - 1) <= 0.06, report.format()
    assert abs(m.tensile_strength / truth.tensile_strength - 1) <= 0.06, report.format()
    assert m.poisson == MORTAR.poisson and m.cohesion == MORTAR.cohesion


def test_a_poisson_ratio_out_of_the_laws_reach_is_refused_with_the_range(tmp_path, capsys):
    import json
    from dem_warp.apps.cli import main
    from dem_warp.apps.identify import UnreachableTarget
    spec = small_cube()
    with pytest.raises(UnreachableTarget, match=r"macro nu = 0.3 is out of reach .* from 0.0\d+ to 0.1\d+") as err:
        identify(spec, Targets(young=None, poisson=0.3), MORTAR)
    assert len(err.value.runs) == 2                  # the two ends of the micro nu range were run
    spec.save(tmp_path / "cube.h5")
    with pytest.raises(SystemExit, match="out of reach"):
        main(["identify", "--specimen", str(tmp_path / "cube.h5"), "--poisson", "0.3", "--out", str(tmp_path / "r.json")])
    assert len(json.loads((tmp_path / "r.json").read_text())["runs"]) == 2    # what ran is kept


@pytest.mark.slow
def test_micro_macro_constants_identified_on_a_packing_give_its_interior_the_micro_modulus():
    """Hentz's relation with the thesis' alpha, beta, gamma makes the interior of our packings
    about 1.4 times stiffer than the micro E; the constants fitted to the packing's own elastic
    tests (interior gauges) bring it back to E, within a few per cent, and nu near the micro nu."""
    from dem_warp.apps.identify import elastic_interior, identify_micro_macro
    from dem_warp.scene.materials import THESIS_MICRO_MACRO
    spec = small_cube(seed=1)
    fit = identify_micro_macro(spec, MORTAR, strain_rate=2.0)
    thesis = {row["micro_poisson"]: row["young_ratio"] for row in fit.rows}
    assert all(ratio > 1.2 for ratio in thesis.values())
    out = elastic_interior(spec, MORTAR, fit.micro_macro, strain_rate=2.0)
    assert out["young"] == pytest.approx(MORTAR.young, rel=0.05)
    assert abs(out["poisson"] - MORTAR.poisson) < 0.03
    assert fit.micro_macro != THESIS_MICRO_MACRO and fit.micro_macro.alpha > 0


def test_trial_runs_stepped_together_give_the_runs_one_by_one():
    """Tester.run_many (one batch) gives what Tester.run gives for each pair, bit for bit (CPU)."""
    from dem_warp.apps.identify import Tester
    spec = small_cube(seed=0)
    pairs = [("tension", MORTAR), ("compression", MORTAR), ("tension", MORTAR.with_(tensile_strength=6e6)),
             ("elastic", MORTAR)]
    one, many = Tester(spec, "one"), Tester(spec, "many")
    alone = [one.run(t, m) for t, m in pairs]
    together = many.run_many(pairs)
    assert together == alone
    assert len(many.runs) == len(pairs)


@pytest.mark.slow
def test_batched_identification_recovers_the_parameters_in_a_few_rounds():
    """The strength stage as rounds of batched trial runs (finite-difference Newton): the same
    known parameters come back as with the sequential secants, in at most five rounds of three
    parameter points."""
    from dem_warp.apps.identify import Tester
    spec = small_cube(seed=0)
    truth = MORTAR.with_(tensile_strength=6e6, cohesion=8e6)
    made = Tester(spec, "truth")
    targets = Targets(None, None, tensile_strength=made.run("tension", truth)["peak"],
                      compressive_strength=made.run("compression", truth)["peak"])
    report = identify(spec, targets, MORTAR, tol=0.01, batched=True)
    assert all(abs(v) <= 0.01 for v in report.residuals.values()), report.format()
    m = report.material
    assert abs(m.tensile_strength / truth.tensile_strength - 1) <= 0.05, report.format()
    assert abs(m.cohesion / truth.cohesion - 1) <= 0.05, report.format()
    assert len(report.runs) <= 5 * 3 * 2, report.format()
