"""Specimen files (HDF5 schema of the README) and the link rules of concrete (MODEL.md §2)."""
import h5py
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.specimen.concrete import concrete_model
from dem_warp.specimen.files import Specimen
from reference_runs import concrete_specimen as small_specimen   # 600 spheres, two aggregates, five pores


def test_round_trip(tmp_path):
    s = small_specimen()
    s.save(tmp_path / "s.h5")
    t = Specimen.load(tmp_path / "s.h5")
    for name in ("center", "radius", "phase", "aggregate", "domain_min", "domain_max"):
        np.testing.assert_array_equal(getattr(s, name), getattr(t, name))
    assert t.shape == "box" and t.attrs["seed"] == 2
    assert not (tmp_path / "s.h5.part").exists()


def test_a_file_written_by_hand_loads(tmp_path):
    with h5py.File(tmp_path / "hand.h5", "w") as f:
        f["spheres/center"] = np.array([[0.0, 0, 0], [2e-3, 0, 0], [1e-3, 1.8e-3, 0]])
        f["spheres/radius"] = np.full(3, 1e-3)
        f["spheres/phase"] = np.zeros(3, dtype=np.int8)
        f["spheres/aggregate"] = np.full(3, -1, dtype=np.int32)
        f.attrs["format"] = "dem-warp-specimen"
        f.attrs["version"] = 1
        f.attrs["shape"] = "box"
        f.attrs["domain_min"] = [-1e-3, -1e-3, -1e-3]
        f.attrs["domain_max"] = [3e-3, 3e-3, 1e-3]
    model = concrete_model(Specimen.load(tmp_path / "hand.h5"), interaction_radius=1.05)
    assert model.links.count == 3


@pytest.mark.parametrize("broken, message", [
    (lambda f: f.__delitem__("spheres/radius"), "dataset spheres/radius is missing"),
    (lambda f: f.attrs.__setitem__("format", "other"), "expected 'dem-warp-specimen'"),
    (lambda f: (f.__delitem__("spheres/phase"), f.__setitem__("spheres/phase", np.zeros(4, np.int8))),
     r"spheres/phase has shape \(4,\)"),
    (lambda f: f.attrs.__delitem__("domain_max"), "root attribute domain_max is missing"),
])
def test_bad_files(tmp_path, broken, message):
    small_specimen().save(tmp_path / "s.h5")
    with h5py.File(tmp_path / "s.h5", "a") as f:
        broken(f)
    with pytest.raises(ValueError, match=message):
        Specimen.load(tmp_path / "s.h5")
    with pytest.raises(FileNotFoundError):
        Specimen.load(tmp_path / "missing.h5")


def test_concrete_link_rules():
    """MODEL.md §2, the thesis' rule: the law of a link by the phases of its two spheres."""
    s = small_specimen()
    model = concrete_model(s, interface_zone=0.0, keep_pores=False)
    assert model.n_spheres == len(s.radius) - 5        # pores removed
    names = [row.name for row in model.law_rows]
    a, b = model.link_pairs()
    law = model.links.law.numpy()
    ph, agg = model.phase_host, model.aggregate
    def rows(mask):
        return {names[i] for i in np.unique(law[mask])}
    assert rows((ph[a] == 0) & (ph[b] == 0)) == {"mortar"}
    assert rows((ph[a] == 1) & (ph[b] == 1) & (agg[a] == agg[b])) == {"aggregate"}
    assert rows(ph[a] != ph[b]) == {"interface"}
    assert rows((ph[a] == 1) & (ph[b] == 1) & (agg[a] != agg[b])) == {"between aggregates"}
    row = model.law_rows[names.index("interface")]
    assert row.tensile_strength == pytest.approx(dw.MORTAR.tensile_strength / 3)
    assert row.cohesion == pytest.approx(dw.MORTAR.cohesion / 3)
    assert row.young == pytest.approx(0.5 * (dw.MORTAR.young + dw.ROCK.young))
    row = model.law_rows[names.index("between aggregates")]
    assert row.young == dw.MORTAR.young and row.tensile_strength == pytest.approx(dw.MORTAR.tensile_strength / 3)
    # stiffness of a same-aggregate link uses rock's E
    k = (ph[a] == 1) & (ph[b] == 1) & (agg[a] == agg[b])
    kn_rock = model.links.k_n.numpy()[k]
    d_eq = model.links.d_eq.numpy()[k]
    s_int = np.pi * np.minimum(model.radii[a[k]], model.radii[b[k]]) ** 2
    mm = model.micro_macro
    al, be, ga, E, nu = mm.alpha, mm.beta, mm.gamma, dw.ROCK.young, dw.ROCK.poisson
    np.testing.assert_allclose(kn_rock, E * s_int / d_eq * (1 + al) / (be * (1 + nu) + ga * (1 - al * nu)), rtol=1e-5)


def test_interface_zone_gives_the_mortar_links_near_an_aggregate_the_interface_law():
    """MODEL.md §2, interface thickness: the mortar-mortar links whose midpoint lies within h of
    an aggregate's spheres take the interface row; h = 0 leaves every row as before."""
    from dem_warp.core.model import near_aggregate
    s = small_specimen()
    base = concrete_model(s, interface_zone=0.0)
    h = 1.5 * float(s.radius.mean())
    zoned = concrete_model(s, interface_zone=h)
    names = [row.name for row in zoned.law_rows]
    a, b = zoned.link_pairs()
    law, base_law = zoned.links.law.numpy(), base.links.law.numpy()
    np.testing.assert_array_equal(a, base.link_pairs()[0])
    ph, agg, x, r = zoned.phase_host, zoned.aggregate, zoned.centers, zoned.radii
    mid = 0.5 * (x[a] + x[b])
    # the gap to every aggregate sphere, by brute force
    grains = np.flatnonzero(agg >= 0)
    gap = (np.linalg.norm(mid[:, None, :] - x[grains][None, :, :], axis=2) - r[grains][None, :]).min(axis=1)
    mortar = (ph[a] == 0) & (ph[b] == 0)
    inside = mortar & (gap < h)
    assert 0 < inside.sum() < mortar.sum()
    np.testing.assert_array_equal(near_aggregate(mid, x, r, agg, h) & mortar, inside)
    assert {names[i] for i in np.unique(law[inside])} == {"interface zone"}
    assert {names[i] for i in np.unique(law[mortar & ~inside])} == {"mortar"}
    np.testing.assert_array_equal(law[~inside], base_law[~inside])
    row = zoned.law_rows[names.index("interface zone")]
    assert row.young == dw.MORTAR.young and row.poisson == dw.MORTAR.poisson
    assert row.tensile_strength == pytest.approx(dw.MORTAR.tensile_strength / 3)
    assert row.cohesion == pytest.approx(dw.MORTAR.cohesion / 3)
    # a weaker law, the same stiffness: K_n of a zone link is the mortar's
    np.testing.assert_array_equal(zoned.links.k_n.numpy(), base.links.k_n.numpy())
    assert "interface zone" not in [row.name for row in base.law_rows]


def test_model_spheres_know_their_row_in_the_specimen_file():
    """Pores removed and spheres sorted along a Morton curve: specimen_rows maps each device
    sphere back to its row of the file (the snapshots' sphere_id)."""
    from dem_warp.specimen.files import PORE_PHASE
    rng = np.random.default_rng(5)
    idx = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3)
    center = idx * 2e-3 + rng.uniform(-1e-5, 1e-5, idx.shape)
    phase = np.where(rng.random(len(center)) < 0.1, PORE_PHASE, 0).astype(np.int8)
    spec = Specimen(center, np.full(len(center), 1e-3), phase, np.full(len(center), -1), "box",
                    center.min(0) - 1e-3, center.max(0) + 1e-3)
    model = concrete_model(spec, interaction_radius=1.05, keep_pores=False)
    rows = model.specimen_rows
    assert len(rows) == np.count_nonzero(phase != PORE_PHASE) and not np.any(phase[rows] == PORE_PHASE)
    assert np.array_equal(model.centers, spec.center[rows]) and len(set(rows.tolist())) == len(rows)


def test_the_interface_zone_with_pores_kept_is_the_scene_default_and_the_earlier_reading_is_selectable():
    """MODEL.md §2: INTERFACE_ZONE (0.5 mm, the thesis' factor) and the pore spheres kept as mortar
    are what a scene and concrete_model get without keys; the scene keys of INTERFACE_CALIBRATED
    and of THESIS_RULE_PORES_REMOVED reach the model as the direct arguments do."""
    from dem_warp.apps.job import Job
    from dem_warp.scene.materials import INTERFACE_CALIBRATED, INTERFACE_ZONE, THESIS_INTERFACE, THESIS_RULE_PORES_REMOVED
    from dem_warp.scene.params import ModelOptions, SpecimenOptions
    from dem_warp.scene.schema import scene_from_dict
    from dem_warp.apps.sweep import apply_overrides
    assert (ModelOptions().interface_factor, ModelOptions().interface_zone) == (INTERFACE_ZONE.factor, 5e-4)
    assert (THESIS_INTERFACE.factor, THESIS_INTERFACE.zone) == (3.0, 0.0) and SpecimenOptions().keep_pores
    s = small_specimen()
    base = {"specimen": {"file": "unused.h5"}, "protocol": {"kind": "uniaxial_compression"}}
    h = 1.5 * float(s.radius.mean())

    def job_model(overrides):
        return Job(scene_from_dict(apply_overrides(base, overrides)), s, "cpu").model
    default = job_model({})
    assert default.n_spheres == len(s.radius) == concrete_model(s).n_spheres       # the pores are mortar
    np.testing.assert_array_equal(default.links.law.numpy(), concrete_model(s).links.law.numpy())
    assert "interface zone" in [row.name for row in default.law_rows]
    earlier = job_model(THESIS_RULE_PORES_REMOVED)
    direct = concrete_model(s, interface_zone=0.0, keep_pores=False)
    assert earlier.n_spheres == len(s.radius) - 5 == direct.n_spheres
    np.testing.assert_array_equal(earlier.links.law.numpy(), direct.links.law.numpy())
    model = job_model({**INTERFACE_CALIBRATED.scene(), "model.interface_zone": h})
    direct = concrete_model(s, interface_factor=INTERFACE_CALIBRATED.factor, interface_zone=h)
    np.testing.assert_array_equal(model.links.law.numpy(), direct.links.law.numpy())
    names = [row.name for row in model.law_rows]
    for name in ("interface zone", "interface"):
        row = model.law_rows[names.index(name)]
        assert row.tensile_strength == pytest.approx(dw.MORTAR.tensile_strength / 2.5)
        assert row.cohesion == pytest.approx(dw.MORTAR.cohesion / 2.5)


def test_the_earlier_reading_gives_the_curves_it_gave_before_the_zone_became_the_default():
    """Selected, the thesis' interface rule with the pore spheres removed gives the curves of the
    code whose default it was (tests/data/thesis_interface_reference.npz, made with that code at
    commit 7ff3521 on this CPU backend), bit for bit; the default (zone, pores kept) does not."""
    from pathlib import Path
    from dem_warp.scene.protocol import Protocol
    from dem_warp.loading.run import make_run
    ref = np.load(Path(__file__).parent / "data" / "thesis_interface_reference.npz")
    s = small_specimen()

    def run(kind, **reading):
        r = make_run(concrete_model(s, **reading), Protocol(kind=kind, strain_rate=20.0, max_strain=1.0, peak_drop=0.0,
                                                            max_steps=3000), record_every=100, record_energy=False,
                     damping=0.4)
        r.runner.run()
        return r
    for name, kind in (("compression", "uniaxial_compression"), ("tension", "uniaxial_tension")):
        r = run(kind, interface_zone=0.0, keep_pores=False)
        for k in ("step", "axial_strain", "axial_stress", "lateral_strain", "broken_link_fraction"):
            assert np.array_equal(np.asarray(r.runner.curve[k]), ref[f"{name}/{k}"]), (name, k)
        assert np.array_equal(r.sim.state.u.numpy(), ref[f"{name}/u"]), name
    now = run("uniaxial_tension")
    assert now.sim.state.u.numpy().shape[0] == len(s.radius) != ref["tension/u"].shape[0]
    assert not np.array_equal(np.asarray(now.runner.curve["axial_stress"]), ref["tension/axial_stress"])