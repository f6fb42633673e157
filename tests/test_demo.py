"""The built-in demo (uniaxial tension of mortar) runs end to end on a small specimen."""
import numpy as np

from dem_warp.demo import uniaxial_tension


def test_demo_tension_peaks_and_softens():
    out = uniaxial_tension(n_spheres=300, side=0.01, strain_rate_per_step=1e-7, max_strain=2e-3, progress=False)
    stress = np.array(out["curve"]["axial_stress"])
    assert out["peak_stress"] < 0                       # tension is negative (compression positive)
    assert out["peak_stress"] == stress.min()
    assert -out["peak_stress"] > 1e6                    # MPa range for mortar links of T = 9 MPa
    assert stress[-1] > 0.3 * out["peak_stress"] - 1e-9  # stopped after the post-peak drop
    strain = np.array(out["curve"]["axial_strain"])
    assert np.all(np.diff(strain) < 0)
