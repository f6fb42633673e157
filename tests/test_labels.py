"""What the user reads is what ran: titles, moduli, signs, units and names (the label defects
of the fields issue, each with the check that would fail again)."""
import io
import json

import numpy as np
import pytest

import dem_warp as dw
from dem_warp.apps.cli import main
from dem_warp.output.progress import LogProgress, finish_bar
from dem_warp.output.results import derived_quantities, describe, peak_text, plot_result, read_result

from helpers import SMALL_SCENE


@pytest.fixture(scope="module")
def hydrostatic(tmp_path_factory):
    """A hydrostatic run of the small cube whose pressure was set on the command line."""
    d = tmp_path_factory.mktemp("hydro")
    text = (SMALL_SCENE.replace('kind = "uniaxial_compression"', 'kind = "hydrostatic"\npressure = 50e6\n'
                                                                 'stress_rate = 2e11')
            .replace("checkpoint_every = 2", "checkpoint_every = 0"))
    (d / "scene.toml").write_text(text)
    assert main(["run", str(d / "scene.toml"), "--out", str(d / "out"), "--quiet",
                 "--set", "protocol.pressure=2e7"]) == 0
    return d / "out"


def test_the_title_says_the_pressure_that_ran_not_the_one_in_the_scene_text(hydrostatic):
    r = read_result(hydrostatic / "result.h5")
    assert "pressure = 50e6" in r["scene"]                       # the text as given
    assert json.loads(r["attrs"]["scene_run"])["protocol"]["pressure"] == 2e7
    assert describe(r).startswith("hydrostatic to 20 MPa")


def test_a_hydrostatic_test_gives_a_bulk_modulus_not_a_young_modulus(hydrostatic, tmp_path):
    r = read_result(hydrostatic / "result.h5")
    d = derived_quantities(r)
    assert np.isnan(d["young_modulus"]) and np.isnan(d["poisson_ratio"])
    c = r["curve"]
    load = c["phase"] == c["phase"].max()
    p = (c["axial_stress"] + 2 * c["lateral_stress"]) / 3
    secant = p[load][-1] / c["volumetric_strain"][load][-1]
    assert d["bulk_modulus"] == pytest.approx(secant, rel=0.2)       # the 10-40 % fit against the end's secant
    plot_result(r, tmp_path)
    assert (tmp_path / "stress_strain.png").exists()


def test_peaks_read_the_same_everywhere():
    assert peak_text(-11.62e6) == "11.62 MPa tensile" and peak_text(60.0e6) == "60.00 MPa compressive"
    assert peak_text(60.0e6, 60.0e6) == "60.00 MPa compressive"
    assert peak_text(265e6, 215e6) == "sigma_1 265.00 MPa compressive, q 215.00 MPa"      # a triaxial


def test_a_progress_bar_ends_at_the_step_the_run_ended_on():
    out = io.StringIO()
    bar = LogProgress(100_000, desc="uniaxial_tension", stream=out)
    bar.update(26_000)
    finish_bar(bar)
    assert out.getvalue().strip().splitlines()[-1].startswith("uniaxial_tension: 100 % (26,000 of at most 26,000")


def test_concrete_link_types_and_phases_have_one_name_each():
    spec = dw.build_specimen("box", 0.006, r_min=0.25e-3, r_max=0.75e-3, mesostructure="synthetic", seed=3,
                             voxel_size=1e-4)[0]
    model = dw.concrete_model(spec, device="cpu")
    names = [r.name for r in model.law_rows]
    assert names[:3] == ["mortar", "aggregate", "interface"] and model.phase_names == ["mortar", "aggregate"]
    assert not any("rock" in n for n in names)


def test_a_tension_curve_is_drawn_tension_positive(tmp_path):
    """The stress-strain plot of a tension test lies in the first quadrant with a positive peak
    label (the file keeps compression positive)."""
    from matplotlib.figure import Figure
    drawn = {}
    original = Figure.savefig

    def keep(fig, *a, **k):
        drawn.setdefault("figs", []).append(fig)
        return original(fig, *a, **k)
    n = 51
    strain = -np.linspace(0, 1e-3, n)
    stress = -1e10 * np.minimum(-strain, 1e-3 + strain)      # a 5 MPa tensile peak at 0.05 %
    curve = {"step": np.arange(n), "time": np.arange(n) * 1e-6, "axial_strain": strain, "axial_stress": stress,
             "lateral_strain": -0.2 * strain, "lateral_stress": np.zeros(n), "volumetric_strain": 0.6 * strain,
             "broken_link_fraction": np.zeros(n), "phase": np.zeros(n, int)}
    result = {"attrs": {"protocol": "uniaxial_tension", "n_spheres": 10, "wall_time_s": 1.0}, "curve": curve,
              "summary": {"stops": ["tension: load fell"]}, "scene": ""}
    Figure.savefig = keep
    try:
        plot_result(result, tmp_path)
    finally:
        Figure.savefig = original
    ax = drawn["figs"][0].axes[0]
    x, y = ax.lines[0].get_data()
    assert x.max() > 0 and y.max() > 0 and x.min() >= 0 and "tension positive" in ax.get_xlabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("peak 5.00 MPa at 0.05 %") for t in labels), labels
