"""The sensitivity statements of thesis §4.1 (from Rousseau 2009), as tests of the model on a
small cube (379 spheres, 6 mm): which local parameter moves which peak. Where the chosen law does
not follow a statement, docs/THESIS.md says so with the measurement and the reading that does."""
import functools

import pytest

from dem_warp.specimen.build import small_cube
from dem_warp.specimen.concrete import concrete_model
from dem_warp.scene.materials import MORTAR, WRITTEN_LAW, LinkLaw
from dem_warp.scene.protocol import Protocol
from dem_warp.loading.run import make_run


@functools.cache
def peak(test: str, law: LinkLaw = LinkLaw(), **changes) -> float:
    """|peak axial stress| of a tension or compression test of the thesis' mortar, Pa."""
    p = (Protocol(kind="uniaxial_tension", strain_rate=5.0, max_strain=0.005, peak_drop=0.7) if test == "tension"
         else Protocol(strain_rate=5.0, max_strain=0.02, peak_drop=0.8))
    run = make_run(concrete_model(small_cube(), mortar=MORTAR.with_(**changes)), p, record_every=50,
                   record_energy=False, damping=0.4, law=law)
    return abs(run.runner.run()["peak_axial_stress"])


@pytest.mark.slow
def test_tensile_strength_moves_tension_more_than_compression():
    """"Instead in compression only some links are in traction so increasing tension strength
    parameter, increase the peak of the curve but not as much as for traction test." """
    t = MORTAR.tensile_strength
    tension = peak("tension", tensile_strength=1.5 * t) / peak("tension")
    compression = peak("compression", tensile_strength=1.5 * t) / peak("compression")
    assert tension > 1.2 and 1.0 < compression < tension


def test_contact_friction_does_not_move_tension():
    """"This parameter does not reveal any influence over the tensile behavior": contacts form
    only after rupture."""
    assert peak("tension", contact_friction_angle=30.0) == pytest.approx(peak("tension"), rel=1e-6)


def test_softening_raises_both_peaks():
    """"Increasing it we can observe in traction an increase of the peak ... The same behavior
    can be observed in compression test too." (zeta 10 against 1, measured on this cube: tension
    +16 %.)"""
    assert peak("tension") > 1.1 * peak("tension", softening=1.0)
    assert peak("compression") > 1.05 * peak("compression", softening=1.0)


def test_cohesion_moves_compression():
    """"In compression we have a modification of the curve, that is, an increase of the peak." """
    assert peak("compression", cohesion=2 * MORTAR.cohesion) > 1.2 * peak("compression")


def test_cohesion_does_not_move_tension():
    """"Increasing the value of C0 we observe that the behavior in traction tests is not affected
    at all." The default reading (a softening link loses its cohesion) follows it to a few per
    cent; the law as written does not (inclined softening links slide on their cohesion:
    docs/THESIS.md, +32 % on a 1 cm cube for C0 x 2), which is why it is not the default."""
    reading = peak("tension", cohesion=2 * MORTAR.cohesion) / peak("tension")
    written = peak("tension", WRITTEN_LAW, cohesion=2 * MORTAR.cohesion) / peak("tension", WRITTEN_LAW)
    assert abs(reading - 1.0) < 0.1
    assert written > 1.15 and abs(reading - 1.0) < 0.5 * (written - 1.0)
