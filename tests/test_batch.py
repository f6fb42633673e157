"""Batches of scenes (dem_warp.apps.batch): each scene of a batch gives the curve it gives alone, bit
for bit on the CPU; a diverging scene is stopped without touching its neighbours."""
import numpy as np
import pytest

from dem_warp.apps.batch import Batch, SceneSpec, copy_model
from dem_warp.specimen.build import small_cube
from dem_warp.specimen.concrete import concrete_model
from dem_warp.scene.protocol import Protocol
from dem_warp.loading.run import make_run

OPTS = {"record_every": 100, "record_energy": True, "damping": 0.4}


def three_protocols():
    return [Protocol(strain_rate=20.0, max_strain=0.01, peak_drop=0.5),
            Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=0.004, peak_drop=0.5),
            Protocol(kind="triaxial_compression", confinement=20e6, stress_rate=1e12, strain_rate=20.0,
                     max_strain=0.006, peak_drop=0.8)]


def alone(model, protocol, **opts):
    run = make_run(model, protocol, **{**OPTS, **opts})
    run.runner.run()
    return run


def assert_same_run(a, b):
    assert a.sim.state.step == b.sim.state.step
    assert a.runner.rs.stops == b.runner.rs.stops
    for k in a.runner.curve:
        assert np.array_equal(np.asarray(a.runner.curve[k]), np.asarray(b.runner.curve[k])), k
    for k in ("u", "v", "w", "link_state", "link_broken_step", "contact_count"):
        assert np.array_equal(getattr(a.sim.state, k).numpy(), getattr(b.sim.state, k).numpy()), k


def test_three_protocols_on_three_specimens_give_their_curves_alone_bit_for_bit():
    protocols = three_protocols()
    solo = [alone(concrete_model(small_cube(seed)), p) for seed, p in enumerate(protocols)]
    batch = Batch([SceneSpec(concrete_model(small_cube(seed)), p, OPTS, f"seed {seed}")
                   for seed, p in enumerate(protocols)])
    assert batch.model.n_spheres == sum(r.model.n_spheres for r in solo)
    batch.run()
    for a, scene in zip(solo, batch.scenes):
        assert scene.error is None and scene.summary is not None
        assert scene.summary["stops"] == a.runner.summary()["stops"]
        assert_same_run(a, scene.run)
    # each scene kept its own time step (three packings, three critical estimates)
    assert len({s.sim.dt for s in batch.scenes}) == 3
    assert [s.sim.dt for s in batch.scenes] == [r.sim.dt for r in solo]


def test_a_diverging_scene_is_reported_and_stopped_without_touching_its_neighbours():
    model = concrete_model(small_cube(0))
    p = Protocol(strain_rate=20.0, max_strain=0.004, peak_drop=0.0)
    good = alone(copy_model(model), p)
    batch = Batch([SceneSpec(copy_model(model), p, OPTS, "left"),
                   SceneSpec(copy_model(model), p, {**OPTS, "time_step": 4.0 * good.sim.dt_critical}, "unstable"),
                   SceneSpec(copy_model(model), p, OPTS, "right")])
    batch.run()
    left, bad, right = batch.scenes
    from dem_warp.core.guard import DivergenceError
    assert isinstance(bad.error, DivergenceError) and bad.summary is None
    assert "time step too large" in str(bad.error)
    assert not bad.active and bad.sim.state.step < good.sim.state.step
    for scene in (left, right):
        assert scene.error is None
        assert_same_run(good, scene.run)


@pytest.mark.slow
def test_contact_rows_widened_for_one_scene_change_no_curve():
    """A scene whose contacts outgrow the rows widens every scene's rows (one packed array);
    no scene's curve moves."""
    p = Protocol(strain_rate=20.0, max_strain=0.03, peak_drop=0.0)
    tight = {**OPTS, "contact_capacity": 1}
    solo = [alone(concrete_model(small_cube(0)), p, contact_capacity=1),
            alone(concrete_model(small_cube(1)), p, contact_capacity=1)]
    assert solo[0].sim.state.contact_capacity > 1          # the rows did widen alone
    batch = Batch([SceneSpec(concrete_model(small_cube(0)), p, tight), SceneSpec(concrete_model(small_cube(1)), p, tight)])
    batch.run()
    assert batch.state.contact_capacity >= max(r.sim.state.contact_capacity for r in solo)
    for a, scene in zip(solo, batch.scenes):
        assert scene.error is None
        for k in a.runner.curve:
            assert np.array_equal(np.asarray(a.runner.curve[k]), np.asarray(scene.run.runner.curve[k])), k


def test_scenes_that_cannot_share_the_kernels_are_refused_with_what_differs():
    model = concrete_model(small_cube(0))
    p = Protocol(strain_rate=20.0, max_strain=0.002)
    with pytest.raises(ValueError, match="differ in .*damping"):
        Batch([SceneSpec(copy_model(model), p, {"damping": 0.4}), SceneSpec(copy_model(model), p, {"damping": 0.1})])
    with pytest.raises(ValueError, match="at least one scene"):
        Batch([])


def test_dem_warp_run_batch_writes_each_scenes_folder_as_the_scene_alone(tmp_path, capsys):
    """`dem-warp run A.toml B.toml --batch`: every folder holds the files of the scene run alone,
    and the curves are those of the scenes run one after the other, bit for bit."""
    import h5py
    from dem_warp.apps.cli import main
    from helpers import SMALL_SCENE
    tension = SMALL_SCENE.replace("uniaxial_compression", "uniaxial_tension")
    triaxial = SMALL_SCENE.replace('"uniaxial_compression"', '"triaxial_compression"\nconfinement = 10e6\n'
                                   'stress_rate = 1e12')
    files = []
    for name, text in (("compression", SMALL_SCENE), ("tension", tension), ("triaxial", triaxial)):
        files.append(tmp_path / f"{name}.toml")
        files[-1].write_text(text)
    assert main(["run", *map(str, files), "--out", str(tmp_path / "one_by_one"), "--quiet"]) == 0
    assert main(["run", *map(str, files), "--batch", "--out", str(tmp_path / "batched")]) == 0
    out = capsys.readouterr().out
    assert out.count("spheres,") == 6
    for name in ("compression", "tension", "triaxial"):
        a, b = tmp_path / "one_by_one" / name, tmp_path / "batched" / name
        assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
        with h5py.File(a / "result.h5") as fa, h5py.File(b / "result.h5") as fb:
            assert sorted(fa["curve"]) == sorted(fb["curve"])
            for k in fa["curve"]:
                assert np.array_equal(fa["curve"][k][()], fb["curve"][k][()]), (name, k)
            assert np.array_equal(fa["spheres/center"][()], fb["spheres/center"][()])
            # the fields of a scene of a batch are those of the scene alone (its own contacts, walls)
            for k in ("stress", "coordination"):
                assert np.allclose(fa[f"spheres/{k}"][()], fb[f"spheres/{k}"][()], rtol=1e-12, atol=0.0), (name, k)
            for k in ("sphere_a", "sphere_b", "normal_force"):
                assert np.array_equal(fa[f"links/{k}"][()], fb[f"links/{k}"][()]), (name, k)


def test_ended_scenes_make_room_for_queued_ones_which_give_their_curves_alone():
    """Two places, five scenes on one specimen (different protocols and materials): the queued
    ones take the places of ended ones while the others go on, each bit for bit as alone (a
    place's arrays are the next scene's once refilled: a scene's end state is read as it ends)."""
    from dem_warp.scene.materials import MORTAR
    model = concrete_model(small_cube(0))
    stronger = concrete_model(small_cube(0), mortar=MORTAR.with_(tensile_strength=12e6, cohesion=8e6))
    short = Protocol(kind="uniaxial_tension", strain_rate=20.0, max_strain=0.001, peak_drop=0.0)
    cases = [(model, three_protocols()[0]), (model, short), (stronger, short), (model, three_protocols()[2]),
             (stronger, three_protocols()[1])]
    solo = [alone(copy_model(m), p) for m, p in cases]
    specs = [SceneSpec(copy_model(m), p, OPTS, f"task {k}") for k, (m, p) in enumerate(cases)]
    batch = Batch(specs[:2])
    ends, started = {}, []

    def ended(scene):
        ends[scene.name] = {k: getattr(scene.sim.state, k).numpy().copy() for k in ("u", "v", "link_state")}

    def start(scene, spec):
        started.append(spec.name)
        scene.on_end = ended
    for scene in batch.scenes:
        scene.on_end = ended
    scenes = batch.run(queue=specs[2:], on_start=start)
    assert started == ["task 2", "task 3", "task 4"]
    assert [s.name for s in scenes] == ["task 0", "task 1", "task 2", "task 3", "task 4"]
    for scene in scenes:
        a = solo[int(scene.name.split()[1])]
        assert scene.error is None and a.sim.state.step == scene.sim.state.step
        for k in a.runner.curve:
            assert np.array_equal(np.asarray(a.runner.curve[k]), np.asarray(scene.run.runner.curve[k])), k
        for k, value in ends[scene.name].items():
            assert np.array_equal(getattr(a.sim.state, k).numpy(), value), (scene.name, k)


def test_a_killed_run_resumes_inside_a_batch_bit_for_bit(tmp_path):
    """A run stopped after a checkpoint continues as a scene of a batch (beside a fresh one) and
    ends with the curve of the same run never stopped."""
    import h5py
    from dem_warp.apps.job import run_scene, run_scenes_batched
    from dem_warp.scene.schema import parse_scene_text, scene_from_dict
    from helpers import SMALL_SCENE
    scene = scene_from_dict(parse_scene_text(SMALL_SCENE, "small"), None)
    other = scene_from_dict(parse_scene_text(SMALL_SCENE.replace("uniaxial_compression", "uniaxial_tension"),
                                             "small"), None)
    run_scene(scene, tmp_path / "whole", progress=False)
    stopped = run_scene(scene, tmp_path / "resumed", progress=False, stop_after_points=2)
    assert stopped["stopped_early"] and (tmp_path / "resumed" / "checkpoint.h5").exists()
    out = run_scenes_batched([(scene, tmp_path / "resumed", "", True, False),
                              (other, tmp_path / "fresh", "", False, False)])
    assert all("error" not in s for s in out)
    with h5py.File(tmp_path / "whole" / "result.h5") as a, h5py.File(tmp_path / "resumed" / "result.h5") as b:
        for k in a["curve"]:
            assert np.array_equal(a["curve"][k][()], b["curve"][k][()]), k


def test_a_batch_on_a_gpu_takes_as_many_scenes_as_its_free_memory_holds():
    """run_scenes_batched's packing: scenes of a group until 80 % of the free device memory is
    spent (the memory estimate, 25 % more for the search); at least one."""
    from types import SimpleNamespace
    from dem_warp.apps.job import scenes_that_fit
    from dem_warp.core.memory import device_bytes_per_sphere
    per = 1.25 * device_bytes_per_sphere(12.0, 8, "float32")
    gpu = SimpleNamespace(is_cuda=True, free_memory=100 * 10_000 * per / 0.8, total_memory=2**40)
    specs = [SceneSpec(SimpleNamespace(device=gpu, links_per_sphere=12.0, precision="float32", n_spheres=10_000),
                       None, {}) for _ in range(300)]
    assert scenes_that_fit(specs, list(range(300))) == 100
    gpu.free_memory = 1.0
    assert scenes_that_fit(specs, list(range(300))) == 1
    cpu = SimpleNamespace(is_cuda=False)
    assert scenes_that_fit([SceneSpec(SimpleNamespace(device=cpu), None, {})] * 7, list(range(7))) == 7


def test_graph_lengths_sum_to_the_steps_with_few_captured_lengths():
    """A batch's launches end at the nearest chunk end of any scene, so their lengths vary: past
    MAX_GRAPHS captured lengths, a launch is made of powers of two already captured or few."""
    from dem_warp.core.stepper import MAX_GRAPHS, graph_lengths
    captured = {}
    for steps in [500, 250, 7] + list(range(1, 1200, 37)):
        parts = graph_lengths(steps, captured)
        assert sum(parts) == steps
        assert len(parts) <= steps.bit_length()
        for n in parts:
            captured.setdefault(n, None)
    assert graph_lengths(500, captured) == [500]           # a captured length is launched whole
    assert len(captured) <= MAX_GRAPHS + 11                  # the powers of two up to 1024


def test_batches_of_different_kernels_take_turns_and_give_the_scenes_alone(tmp_path, capsys):
    """Scenes whose kernels differ (here the damping) cannot share a batch: `run --batch` makes
    one batch per kind and steps them in turns, each scene still bit for bit as alone."""
    import h5py
    from dem_warp.apps.cli import main
    from helpers import SMALL_SCENE
    texts = {"compression": SMALL_SCENE,
             "light": SMALL_SCENE + "\n[solver]\ndamping = 0.1\n",
             "tension": SMALL_SCENE.replace("uniaxial_compression", "uniaxial_tension") + "\n[solver]\ndamping = 0.1\n"}
    files = []
    for name, text in texts.items():
        files.append(tmp_path / f"{name}.toml")
        files[-1].write_text(text)
    assert main(["run", *map(str, files), "--out", str(tmp_path / "one_by_one"), "--quiet"]) == 0
    import dem_warp.apps.job as job
    seen = []
    real = job.run_scenes_batched

    def spy(*a, **k):
        k["timings"] = seen
        return real(*a, **k)
    job.run_scenes_batched = spy
    try:
        assert main(["run", *map(str, files), "--batch", "--out", str(tmp_path / "batched"), "--quiet"]) == 0
    finally:
        job.run_scenes_batched = real
    assert sorted(t["places"] for t in seen) == [1, 2]           # two kinds, two batches
    for name in texts:
        a, b = tmp_path / "one_by_one" / name, tmp_path / "batched" / name
        with h5py.File(a / "result.h5") as fa, h5py.File(b / "result.h5") as fb:
            for k in fa["curve"]:
                assert np.array_equal(fa["curve"][k][()], fb["curve"][k][()]), (name, k)
            assert np.array_equal(fa["spheres/center"][()], fb["spheres/center"][()])
            # the fields of a scene of a batch are those of the scene alone (its own contacts, walls)
            for k in ("stress", "coordination"):
                assert np.allclose(fa[f"spheres/{k}"][()], fb[f"spheres/{k}"][()], rtol=1e-12, atol=0.0), (name, k)
            for k in ("sphere_a", "sphere_b", "normal_force"):
                assert np.array_equal(fa[f"links/{k}"][()], fb[f"links/{k}"][()]), (name, k)


@pytest.mark.parametrize("compaction, moments", [(False, False), (True, False), (False, True)])
def test_every_state_array_of_a_scene_is_a_view_of_the_batch(compaction, moments):
    """A State array added later and forgotten in SceneState would leave a scene stepping an
    array the batch never sees: each one but the scene's own status lies inside the batch's."""
    from dem_warp.scene.materials import Compaction
    from dem_warp.core.state import State
    opts = dict(OPTS, compaction=Compaction() if compaction else None, track_energy=compaction, moment_law=moments)
    batch = Batch([SceneSpec(concrete_model(small_cube(seed)), three_protocols()[0], opts) for seed in (0, 1)])
    for scene in batch.scenes:
        mine = scene.sim.state
        for k in State.ARRAYS:
            a, whole = getattr(mine, k), getattr(batch.state, k)
            placeholder = ((k in ("link_slip", "friction_work", "damping_work", "driver_work") and not compaction)
                           or (k == "link_moment" and not moments))
            if k == "status" or placeholder:      # the scene's own; physics that is off
                continue
            end = whole.ptr + whole.shape[0] * whole.strides[0]
            assert whole.ptr <= a.ptr < end, k


def test_scenes_whose_chunks_end_together_wait_once_per_launch_and_give_the_same_bits():
    """Read ahead (Batch(read_ahead=True), the default): each scene's host check and record read
    back what it queued before the batch's one wait, so no scene reads (waits) on its own between
    launches, but for the second read of the skin test's affine fit (its field is solved on the
    host from the first); off, each does. Both give the same curves bit for bit."""
    import traceback

    from dem_warp.core.readback import ReadBack
    opts = {**OPTS, "record_energy": False}      # the energy terms are read as they are summed
    runs = {}
    for ahead in (True, False):
        batch = Batch([SceneSpec(concrete_model(small_cube(seed)), p, opts, f"seed {seed}")
                       for seed, p in enumerate(three_protocols())], read_ahead=ahead)
        own_reads, fit_reads, launched = [0], [0], [0]
        read, launch = ReadBack.read, batch.stepper.launch_steps

        def counted_read(readback, *arrays):
            if launched[0] and readback is not batch.readback:
                fit = any(f.name == "affine_skin_measure" for f in traceback.extract_stack(limit=4))
                (fit_reads if fit else own_reads)[0] += 1
            return read(readback, *arrays)

        def counted_launch(n):
            launched[0] += 1
            launch(n)
        ReadBack.read, batch.stepper.launch_steps = counted_read, counted_launch
        try:
            batch.run()
        finally:
            ReadBack.read = read
        assert all(s.error is None for s in batch.scenes)
        runs[ahead] = (batch, own_reads[0], launched[0], fit_reads[0])
    (on, reads_on, launches, fit_on), (off, reads_off, _, fit_off) = runs[True], runs[False]
    assert reads_on == 0 and fit_on == fit_off
    assert reads_off >= launches          # every launch ends some scene's chunk: its own wait
    for a, b in zip(on.scenes, off.scenes):
        assert_same_run(a.run, b.run)


def test_the_batch_check_launch_gives_each_scene_its_own_check_values_bit_for_bit():
    """One launch for every scene (Batch.launch_checks) against each scene's own reductions of
    its host check: the same kinetic energy and skin-test motion, bit for bit on the CPU, for
    three specimens of different sizes mid-run."""
    protocols = three_protocols()
    specs = [SceneSpec(concrete_model(small_cube(seed)), p, OPTS, f"seed {seed}") for seed, p in enumerate(protocols)]
    batch = Batch(specs)
    for k, _ in enumerate(batch.stepping()):
        if k == 30:
            break
    shared = [b.copy() for b in batch.launch_checks()]
    assert len({s.spheres[1] - s.spheres[0] for s in batch.scenes}) == 3
    for k, scene in enumerate(batch.scenes):
        sim = scene.sim
        own = sim.readback.read(*sim.check_arrays()[1:3])
        assert own[0][0] > 0.0 and own[1][0] > 0.0
        assert np.array_equal(own[0], shared[0][k:k + 1])
        assert np.array_equal(own[1], shared[1][2 * k:2 * k + 2])
