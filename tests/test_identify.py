"""Identification (MODEL.md §7): targets reached within 3 %, confirmed on another packing."""
import pytest

from dem_warp.build import small_cube
from dem_warp.identify import Targets, identify
from dem_warp.materials import MORTAR


@pytest.mark.slow
def test_identification_reaches_every_target_within_three_percent():
    small, other = small_cube(seed=0), small_cube(seed=1)
    targets = Targets(young=15e9, poisson=0.10, tensile_strength=9e6, compressive_strength=50e6)
    report = identify(other, targets, MORTAR, small=small)
    assert set(report.residuals) == {"young", "poisson", "tensile_strength", "compressive_strength"}
    assert all(abs(v) <= 0.03 for v in report.residuals.values()), report.format()
    assert all(abs(v) <= 0.03 for v in report.confirmed.values()), report.format()
    m = report.material
    assert 0.0 < m.poisson < 1 / 3.7 and m.softening == MORTAR.softening
    assert {r.specimen for r in report.runs} == {"small", "full"}
    assert "identified: E =" in report.format()


def test_identify_command_on_elastic_targets(tmp_path, capsys):
    import json
    from dem_warp.cli import main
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
