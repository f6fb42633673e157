"""Reference runs that pin the code's behaviour through its whole path (scene -> specimen -> model
-> run -> result file): scenes alone, the same scenes in batches (with places refilled), and a run
killed and resumed. ``tests/data/behaviour_reference.npz`` holds what an earlier commit wrote for
them (every dataset of each result.h5, its summary and its curve.csv); test_behaviour.py runs
them again and asks for the same bits on the CPU.

    python tests/reference_runs.py tests/data/behaviour_reference.npz     # (re)makes the file
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import h5py
import numpy as np

CUBE = """
[specimen]
size = 0.006
r_min = 0.25e-3
r_max = 0.75e-3
seed = {seed}
"""

# name -> (specimen section, the rest of the scene)
SCENES = {
    "compression": (CUBE.format(seed=0), """
[physics]
track_energy = true
[protocol]
kind = "uniaxial_compression"
strain_rate = 20.0
max_strain = 0.006
peak_drop = 0.5
[output]
record_every = 100
checkpoint_every = 2
plots = false
"""),
    "tension": (CUBE.format(seed=1), """
[physics]
track_energy = true
[protocol]
kind = "uniaxial_tension"
strain_rate = 20.0
max_strain = 0.003
peak_drop = 0.5
[output]
record_every = 100
plots = false
"""),
    "triaxial": (CUBE.format(seed=1), """
[physics]
track_energy = true
[protocol]
kind = "triaxial_compression"
confinement = 20e6
stress_rate = 1e12
strain_rate = 20.0
max_strain = 0.005
peak_drop = 0.8
[output]
record_every = 100
plots = false
"""),
    "slow_compression": (CUBE.format(seed=0), """
[physics]
track_energy = true
[protocol]
kind = "uniaxial_compression"
strain_rate = 10.0
max_strain = 0.003
peak_drop = 0.0
[output]
record_every = 150
plots = false
"""),
    "hydrostatic_compaction": (CUBE.format(seed=3), """
[physics]
compaction = true
[protocol]
kind = "hydrostatic"
pressure = 150e6
stress_rate = 2e12
[output]
record_every = 100
plots = false
"""),
    "cylinder_triaxial": ("""
[specimen]
shape = "cylinder"
size = 0.006
height = 0.009
r_min = 0.3e-3
r_max = 0.8e-3
""", """
[protocol]
kind = "triaxial_compression"
confinement = 10e6
stress_rate = 1e12
strain_rate = 20.0
max_strain = 0.004
peak_drop = 0.8
[output]
record_every = 100
plots = false
"""),
    "concrete_tension": ("""
[specimen]
file = "concrete.h5"
""", """
[protocol]
kind = "uniaxial_tension"
strain_rate = 20.0
max_strain = 0.004
peak_drop = 0.5
[output]
record_every = 100
plots = false
"""),
}
ALONE = list(SCENES)
# one batch group of four scenes on two places (two refills: each queued scene's specimen is that of
# one place), one of one scene beside it
BATCHED = ["compression", "tension", "triaxial", "slow_compression", "hydrostatic_compaction"]
RESUMED = "compression"


def concrete_specimen():
    """A 1 cm box of 600 spheres with two aggregates (the spheres of two balls) and five pores."""
    from dem_warp.specimen.packings import random_packing
    from dem_warp.specimen.files import Specimen
    c, r = random_packing(600, 0.01, polydispersity=0.3, seed=2)
    phase = np.zeros(len(r), np.int8)
    aggregate = np.full(len(r), -1, np.int32)
    for k, centre in enumerate(([0.0035, 0.005, 0.005], [0.0068, 0.005, 0.005])):
        inside = np.linalg.norm(c - centre, axis=1) < 0.0016
        phase[inside], aggregate[inside] = 1, k
    phase[:5] = 2
    return Specimen(c, r, phase, aggregate, "box", [0, 0, 0], [0.01, 0.01, 0.01], {"seed": 2})


def scene_of(name: str, root: Path) -> tuple[dict, str]:
    from dem_warp.scene.schema import parse_scene_text, scene_from_dict
    specimen, rest = SCENES[name]
    text = specimen + rest
    return scene_from_dict(parse_scene_text(text, name), root), text


def contents(out: Path) -> dict[str, np.ndarray]:
    """Every dataset of a run folder's result.h5 (its wall times left out), its summary and the
    hash of its curve.csv, flat."""
    got: dict[str, np.ndarray] = {}
    with h5py.File(out / "result.h5", "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and name != "scene":
                got[name] = np.asarray(obj[()])
        f.visititems(visit)
        summary = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f["summary"].attrs.items()
                   if k != "wall_time_s"}
        got["summary"] = np.array(json.dumps({k: str(v) for k, v in sorted(summary.items())}))
        # a specimen file's path is in the scene, so in its fingerprint and the scene as it ran: a
        # temporary folder's
        skip = ("wall_time_s", "device_name") + (("scene_hash", "scene_run") if "file =" in f["scene"][()].decode()
                                                 else ())
        got["attrs"] = np.array(json.dumps({k: str(f.attrs[k]) for k in sorted(f.attrs) if k not in skip}))
    got["curve.csv"] = np.array(hashlib.sha256((out / "curve.csv").read_bytes()).hexdigest())
    return got


def run_all(root: Path, names=None) -> dict[str, np.ndarray]:
    """Runs the reference scenes in ``root``: each alone, the batched ones in batches, the resumed one
    killed after three points and resumed. Returns every run's contents, keys 'how/scene/dataset'."""
    from dem_warp.apps.job import run_scene, run_scenes_batched
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    concrete_specimen().save(root / "concrete.h5")
    out: dict[str, np.ndarray] = {}

    def keep(how, name, folder):
        for k, v in contents(folder).items():
            out[f"{how}/{name}/{k}"] = v
    for name in names or ALONE:
        scene, text = scene_of(name, root)
        run_scene(scene, root / "alone" / name, scene_text=text, device="cpu", progress=False)
        keep("alone", name, root / "alone" / name)
    if names is None:
        items = [scene_of(n, root) for n in BATCHED]
        run_scenes_batched([(s, root / "batched" / n, t) for n, (s, t) in zip(BATCHED, items)], device="cpu",
                           max_scenes=2)
        for n in BATCHED:
            keep("batched", n, root / "batched" / n)
    if names is None:
        scene, text = scene_of(RESUMED, root)
        folder = root / "resumed"
        assert run_scene(scene, folder, scene_text=text, device="cpu", progress=False,
                         stop_after_points=3)["stopped_early"]
        run_scene(scene, folder, scene_text=text, device="cpu", progress=False, resume=True)
        keep("resumed", RESUMED, folder)
    return out


if __name__ == "__main__":
    import tempfile
    target = Path(sys.argv[1])
    with tempfile.TemporaryDirectory() as tmp:
        data = run_all(Path(tmp))
    np.savez_compressed(target, **data)
    print(f"{target}: {len(data)} arrays")
