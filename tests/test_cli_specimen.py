"""`dem-warp specimen` end to end on a small cube, with a synthetic mesostructure and the views."""
import numpy as np
import pyvista as pv

from dem_warp.apps.cli import main
from dem_warp.specimen.files import Specimen


def test_specimen_command(tmp_path, capsys):
    out = tmp_path / "s.h5"
    rc = main(["specimen", "--shape", "box", "--size", "0.012", "--mesostructure", "synthetic", "--seed", "3",
               "--out", str(out), "--vtk", str(tmp_path / "s.vtp"), "--slice-png", str(tmp_path / "s.png"),
               "--volume-out", str(tmp_path / "v.npy")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "links per sphere" in text and "sphere fractions" in text and "link repartition" in text
    spec = Specimen.load(out)
    assert set(np.unique(spec.phase)) <= {0, 1, 2} and (spec.phase == 1).any()
    assert np.all((spec.aggregate >= 0) == (spec.phase == 1))
    cloud = pv.read(tmp_path / "s.vtp")
    assert cloud.n_points == len(spec.radius)
    np.testing.assert_array_equal(cloud.point_data["phase"], spec.phase)
    np.testing.assert_allclose(cloud.point_data["radius"], spec.radius)
    png = (tmp_path / "s.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert np.load(tmp_path / "v.npy").shape == (120, 120, 120)
