"""Checkpoints: everything a killed run needs to continue bit for bit (on CPU).

One HDF5 file, written to a temporary name and renamed, so a crash during the write leaves
the previous checkpoint intact. It holds the State arrays, the walls, the simulator's
adaptive scalars, the curve so far and the runner's phase, with the scene's fingerprint so a
checkpoint of another scene is refused.
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from dem_warp.fileio import atomic_h5, reading

FORMAT = "dem-warp-checkpoint"


def save_checkpoint(path, sim, runner, scene_fingerprint: str, extra: dict | None = None) -> None:
    path = Path(path)
    with atomic_h5(path) as f:
        f.attrs["format"] = FORMAT
        f.attrs["scene_hash"] = scene_fingerprint
        d = sim.state_dict()
        f.attrs["step"] = d["step"]
        f.attrs["time"] = d["time"]
        f.attrs["sim"] = json.dumps(d["scalars"])
        f.attrs["runner"] = json.dumps(runner.runner_state())
        f.attrs["extra"] = json.dumps(extra or {})
        g = f.create_group("state")
        for k, v in d["arrays"].items():
            g.create_dataset(k, data=v)
        w = f.create_group("loads")
        for i, load in enumerate(sim.loadings):
            for k, v in load.state_dict().items():
                w.create_dataset(f"{i}/{k}", data=v)
        c = f.create_group("curve")
        for k, v in runner.curve.items():
            c.create_dataset(k, data=np.asarray(v))
        c.attrs["columns"] = json.dumps(list(runner.curve))     # h5py lists them sorted


def read_checkpoint(path) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}: nothing to resume.")
    with reading(path, "checkpoint"):
        f = h5py.File(path, "r")
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise ValueError(f"{path} is not a dem-warp checkpoint.")
    return f


def restore_checkpoint(path, sim, runner, scene_fingerprint: str) -> dict:
    """Restores the run; refuses a checkpoint written by another scene. Returns its extras."""
    with read_checkpoint(path) as f, reading(path, "checkpoint"):
        if f.attrs["scene_hash"] != scene_fingerprint:
            raise ValueError(f"checkpoint {path} was written by a different scene (fingerprint "
                             f"{f.attrs['scene_hash']}, this scene {scene_fingerprint}); resume only with the scene "
                             "that started the run.")
        missing = [k for k in sim.state.ARRAYS if k not in f["state"] and k not in sim.state.ADDED]
        if missing:
            raise ValueError(f"checkpoint {path} lacks the state arrays {', '.join(missing)}.")
        sim.load_state_dict({"arrays": {k: f["state"][k][()] for k in sim.state.ARRAYS if k in f["state"]},
                             "step": f.attrs["step"], "time": f.attrs["time"], "scalars": json.loads(f.attrs["sim"])})
        for i, load in enumerate(sim.loadings):
            load.load_state_dict({k: f["loads"][f"{i}/{k}"][()] for k in _load_keys(f["loads"], i)})
        order = json.loads(f["curve"].attrs.get("columns", "[]")) or list(f["curve"])   # the run's column order
        curve = {k: f["curve"][k][()].tolist() for k in order}
        runner.restore(curve, json.loads(f.attrs["runner"]))
        return json.loads(f.attrs["extra"])


def _load_keys(group, i: int) -> list[str]:
    keys = []
    if str(i) not in group:
        return keys
    group[str(i)].visit(lambda name: keys.append(name) if isinstance(group[str(i)][name], h5py.Dataset) else None)
    return keys
