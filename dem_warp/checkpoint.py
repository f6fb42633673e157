"""Checkpoints: everything a killed run needs to continue bit for bit (on CPU).

One HDF5 file, written to a temporary name and renamed, so a crash during the write leaves
the previous checkpoint intact. It holds the State arrays, the walls, the simulator's
adaptive scalars, the curve so far and the runner's phase, with the scene's fingerprint so a
checkpoint of another scene is refused.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from dem_warp.results import atomic_path

FORMAT = "dem-warp-checkpoint"
SIM_SCALARS = ("dt", "dt_critical", "_chunk", "_chunk_max", "_slow_chunks", "_last_energy", "_growth_strikes",
               "rebuilds", "_need_rebuild", "_last_fit")


def save_checkpoint(path, sim, runner, scene_fingerprint: str, extra: dict | None = None) -> None:
    path = Path(path)
    tmp = atomic_path(path)
    with h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["scene_hash"] = scene_fingerprint
        f.attrs["step"] = sim.state.step
        f.attrs["time"] = sim.state.time
        f.attrs["sim"] = json.dumps({k: getattr(sim, k) for k in SIM_SCALARS})
        f.attrs["runner"] = json.dumps(runner.runner_state())
        f.attrs["extra"] = json.dumps(extra or {})
        g = f.create_group("state")
        for k, v in sim.state.arrays().items():
            g.create_dataset(k, data=v)
        w = f.create_group("loads")
        for i, load in enumerate(sim.loads):
            if hasattr(load, "arrays"):
                for k, v in load.arrays().items():
                    w.create_dataset(f"{i}/{k}", data=v)
            if hasattr(load, "speed"):
                w.attrs[f"{i}/speed"] = load.speed
        c = f.create_group("curve")
        for k, v in runner.curve.items():
            c.create_dataset(k, data=np.asarray(v))
    os.replace(tmp, path)


def read_checkpoint(path) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}: nothing to resume.")
    f = h5py.File(path, "r")
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise ValueError(f"{path} is not a dem-warp checkpoint.")
    return f


def restore_checkpoint(path, sim, runner, scene_fingerprint: str) -> dict:
    """Restores the run; refuses a checkpoint written by another scene. Returns its extras."""
    with read_checkpoint(path) as f:
        if f.attrs["scene_hash"] != scene_fingerprint:
            raise ValueError(f"checkpoint {path} was written by a different scene (fingerprint "
                             f"{f.attrs['scene_hash']}, this scene {scene_fingerprint}); resume only with the scene "
                             "that started the run.")
        sim.state.restore({k: f["state"][k][()] for k in f["state"]})
        sim.state.step = int(f.attrs["step"])
        sim.state.time = float(f.attrs["time"])
        for k, v in json.loads(f.attrs["sim"]).items():
            setattr(sim, k, tuple(v) if isinstance(v, list) else v)
        sim.restored()
        sim.set_time_step(sim.dt)
        for i, load in enumerate(sim.loads):
            if hasattr(load, "restore"):
                load.restore({k: f["loads"][f"{i}/{k}"][()] for k in _load_keys(f["loads"], i)})
            if f"{i}/speed" in f["loads"].attrs:
                load.speed = float(f["loads"].attrs[f"{i}/speed"])
        curve = {k: f["curve"][k][()].tolist() for k in f["curve"]}
        runner.restore(curve, json.loads(f.attrs["runner"]))
        sim.invalidate_graph()
        return json.loads(f.attrs["extra"])


def _load_keys(group, i: int) -> list[str]:
    keys = []
    if str(i) not in group:
        return keys
    group[str(i)].visit(lambda name: keys.append(name) if isinstance(group[str(i)][name], h5py.Dataset) else None)
    return keys
