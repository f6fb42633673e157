"""Labelled volumes, synthetic mesostructures and the phase of each sphere (MODEL.md §2)."""
import numpy as np
import pytest

from dem_warp.specimen.mesostructure import (LabelVolume, assign_phases, link_repartition, read_volume, sphere_fractions,
                                    synthetic_volume)

H = 1e-4  # voxel size, m


def hand_volume():
    """x < 5 mm mortar (label 7), x >= 5 mm pore (label 3), one aggregate ball (label 12) in the mortar."""
    n = 100
    labels = np.full((n, n, n), 7, dtype=np.int16)
    labels[50:] = 3
    g = (np.arange(n) + 0.5) * H
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    labels[(x - 2.5e-3) ** 2 + (y - 5e-3) ** 2 + (z - 5e-3) ** 2 <= (1.5e-3) ** 2] = 12
    return LabelVolume(labels, H, np.zeros(3), mortar_label=7, pore_label=3)


def test_phase_assignment_on_a_hand_made_volume():
    vol = hand_volume()
    centers = np.array([[2.5e-3, 5e-3, 5e-3],     # in the ball
                        [1.0e-3, 1e-3, 1e-3],     # mortar
                        [8.0e-3, 5e-3, 5e-3],     # pore half-space
                        [4.9e-3, 9e-3, 9e-3],     # mostly mortar, a sliver across x = 5 mm
                        [2.5e-3, 5e-3, 6.3e-3]])  # mostly in the ball, reaching out
    radii = np.array([0.5e-3, 0.5e-3, 0.5e-3, 0.4e-3, 0.4e-3])
    phase, aggregate = assign_phases(centers, radii, vol)
    np.testing.assert_array_equal(phase, [1, 0, 2, 0, 1])
    np.testing.assert_array_equal(aggregate, [12, -1, -1, -1, 12])


def test_volume_must_cover_the_specimen_and_labels_must_be_known():
    vol = hand_volume()
    with pytest.raises(ValueError, match="does not cover the specimen: 1 spheres reach outside"):
        assign_phases(np.array([[9.8e-3, 5e-3, 5e-3]]), np.array([0.5e-3]), vol)
    with pytest.raises(ValueError, match=r"labels \[12\] are neither mortar"):
        LabelVolume(vol.labels, H, np.zeros(3), 7, 3, aggregate_labels=(13,))


@pytest.mark.parametrize("suffix", [".tif", ".npy", ".h5"])
def test_volume_file_round_trip(tmp_path, suffix):
    vol = hand_volume()
    vol.save(tmp_path / f"v{suffix}")
    back = read_volume(tmp_path / f"v{suffix}", H, mortar_label=7, pore_label=3)
    np.testing.assert_array_equal(back.labels, vol.labels)
    with pytest.raises(FileNotFoundError):
        read_volume(tmp_path / "none.npy", H)


def test_synthetic_volume_hits_the_fractions_and_is_reproducible():
    a = synthetic_volume([0, 0, 0], [0.015] * 3, voxel_size=H, seed=4)
    f = a.fractions()
    assert abs(f["aggregate"] - 0.332) <= 0.005 and abs(f["pore"] - 0.034) <= 0.005
    b = synthetic_volume([0, 0, 0], [0.015] * 3, voxel_size=H, seed=4)
    np.testing.assert_array_equal(a.labels, b.labels)
    # no two balls overlap (aggregates among themselves, pores with aggregates and each other)
    inc = a.inclusions
    c = np.vstack([inc["aggregate_center"], inc["pore_center"]])
    r = np.concatenate([inc["aggregate_radius"], inc["pore_radius"]])
    d = np.linalg.norm(c[:, None] - c[None], axis=2) - r[:, None] - r[None]
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 0.0
    assert len(inc["aggregate_radius"]) > 10
    assert np.all((inc["aggregate_radius"] >= 1e-3) & (inc["aggregate_radius"] <= 4e-3))


def test_link_repartition_counts_types():
    phase = np.array([0, 0, 1, 1, 1, 2])
    aggregate = np.array([-1, -1, 4, 4, 5, -1])
    a = np.array([0, 0, 2, 2, 5, 5])
    b = np.array([1, 2, 3, 4, 0, 5])
    rep = link_repartition(phase, aggregate, a, b)
    assert rep["mortar-mortar"] == pytest.approx(1 / 6) and rep["mortar-aggregate"] == pytest.approx(1 / 6)
    assert rep["aggregate-aggregate same"] == pytest.approx(1 / 6)
    assert rep["aggregate-aggregate different"] == pytest.approx(1 / 6)
    assert rep["pore-mortar"] == pytest.approx(1 / 6) and rep["pore-pore"] == pytest.approx(1 / 6)
    assert sphere_fractions(np.array([0, 1]), np.array([1.0, 1.0]))["aggregate"] == 0.5
