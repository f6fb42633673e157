"""Parameter sweeps on dask.distributed: one scene, many variants, one result folder each.

A sweep is a base scene plus variants, given as a grid (every combination of the listed values)
or a list (each a set of overrides); keys are dotted scene paths such as
``protocol.strain_rate`` or ``materials.mortar.tensile_strength``. Each variant runs as one task
(``run_scene``) writing ``DIR/<task>/result.h5``; the sweep collects ``DIR/sweep.csv`` and
``DIR/sweep.h5``: the parameters and the derived quantities of every task. A failing task is
reported with its error and the others go on; rerunning a sweep skips the tasks whose result
exists. A LocalCluster is started unless a scheduler address is given; where CUDA devices are
visible, one worker per device, each task on its worker's device.
"""
from __future__ import annotations

import copy
import csv
import itertools
import json
import os
import re
import sys
import time
import traceback
from pathlib import Path

import numpy as np
from h5py import string_dtype

from dem_warp.apps.errors import Interrupted
from dem_warp.fileio import atomic_file, atomic_h5, keeping, write_text
from dem_warp.output.results import derived_quantities, peak_text, read_result
from dem_warp.scene.schema import SCHEMA, SceneError, scene_from_dict

DERIVED = ("peak_axial_stress", "peak_axial_strain", "peak_deviator", "young_modulus", "poisson_ratio", "bulk_modulus",
           "final_broken_link_fraction", "steps", "wall_time_s")


def variants_of(grid: dict | None = None, variants: list | None = None) -> list[dict]:
    """The overrides of every task: the cartesian product of ``grid``, then the ``variants``."""
    out = []
    if grid:
        keys = list(grid)
        for values in itertools.product(*(grid[k] if isinstance(grid[k], list) else [grid[k]] for k in keys)):
            out.append(dict(zip(keys, values)))
    out += [dict(v) for v in (variants or [])]
    if not out:
        raise SceneError("a sweep needs a [sweep.grid] or at least one [[sweep.variants]] entry.")
    return out


def apply_overrides(base: dict, overrides: dict) -> dict:
    """The raw scene dict with dotted keys set (validated later with the whole scene)."""
    data = copy.deepcopy(base)
    for key, value in overrides.items():
        parts = str(key).split(".")
        if not all(parts):
            raise SceneError(f"{key!r}: a key is SECTION.KEY, e.g. protocol.strain_rate.")
        node = data
        for k, p in enumerate(parts[:-1]):
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SceneError(f"{key!r}: {'.'.join(parts[:k + 1])} is a value, not a section.")
        node[parts[-1]] = value
    return data


# the thesis' symbols of the keys a sweep varies most, for folder names
SYMBOLS = {"tensile_strength": "T", "cohesion": "C0", "young": "E", "poisson": "nu", "softening": "zeta",
           "internal_friction_angle": "phi_i", "contact_friction_angle": "phi_c", "density": "rho",
           "strain_rate": "rate", "confinement": "conf", "pressure": "p", "stress_rate": "ramp",
           "links_per_sphere": "links", "interface_factor": "interface", "damping": "damping",
           "safety_factor": "p_dt"}


def readable(key: str, value) -> str:
    """``T=6MPa`` for materials.mortar.tensile_strength = 6e6; the kind's name alone for
    protocol.kind; a rock parameter prefixed ``rock_``."""
    parts = key.split(".")
    name = parts[-1]
    if name == "kind":
        return str(value)
    symbol = SYMBOLS.get(name, name)
    if len(parts) == 3 and parts[0] == "materials" and parts[1] != "mortar":
        symbol = f"{parts[1]}_{symbol}"
    unit = next((keys[name][1] for sec, keys in SCHEMA.items() if name in keys and key.startswith(sec.split(".")[0])),
                "-")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        shown = str(value)
    elif unit == "Pa" and abs(value) >= 1e9:
        shown = f"{value / 1e9:g}GPa"
    elif unit == "Pa" and abs(value) >= 1e3:
        shown = f"{value / 1e6:g}MPa"
    else:
        shown = f"{value:g}" + ("" if unit in ("-", "steps", "points") else
                                {"1/s": "s-1", "Pa/s": "Pa-s-1", "kg/m3": "kg-m-3"}.get(unit, unit))
    return f"{symbol}={shown}"


def task_name(index: int, overrides: dict) -> str:
    """Folder names such as ``task000_T=6MPa_rate=5s-1``: the thesis' symbols, engineering units."""
    label = "_".join(readable(k, v) for k, v in overrides.items())
    safe = "".join(ch if ch.isalnum() or ch in "=._-" else "-" for ch in label)[:80]
    return f"task{index:03d}_{safe}"


def run_task(base: dict, overrides: dict, out_dir: str, base_dir: str | None, device: str | None) -> dict:
    """One task (runs in a worker). Never raises: failures come back as a row with the error."""
    from dem_warp.apps.job import run_scene
    row = {"task": Path(out_dir).name, **{f"param:{k}": v for k, v in overrides.items()}}
    result_file = Path(out_dir) / "result.h5"
    try:
        if result_file.exists():
            row["status"] = "done (skipped)"
        else:
            if device is None:
                device = worker_device()
            scene = scene_from_dict(apply_overrides(base, overrides), Path(base_dir) if base_dir else None)
            resume = (Path(out_dir) / "checkpoint.h5").exists()     # a killed task continues
            run_scene(scene, out_dir, scene_text=json.dumps(apply_overrides(base, overrides), default=str),
                      device=device, overwrite=not resume, resume=resume, progress=False)
            write_variant(Path(out_dir), overrides)
            row["status"] = "done (resumed)" if resume else "done"
        row.update(derived_quantities(read_result(result_file)))
        row["error"] = ""
    except Interrupted:        # Ctrl-C or SIGTERM: the task wrote its checkpoint; the sweep stops here
        raise
    except Exception as err:   # a task's failure is data for the table, not the end of the sweep
        row["status"] = "failed"
        row["error"] = f"{type(err).__name__}: {err}"
        row["traceback"] = traceback.format_exc(limit=3)
    return row


def write_variant(folder: Path, overrides: dict) -> None:
    """The task's overrides beside its result (its folder's ledger owns the file, as the run's)."""
    with keeping(folder):
        write_text(folder / "variant.json", json.dumps(overrides, indent=1, default=str))


def worker_device() -> str:
    """The device of this worker: cuda:<worker index modulo the visible GPUs>, else cpu."""
    import warp as wp
    n = wp.get_cuda_device_count()
    if n == 0:
        return "cpu"
    try:
        from distributed import get_worker
        name = get_worker().name
        index = int(name) if str(name).isdigit() else abs(hash(name))
    except (ImportError, ValueError):
        index = 0
    return f"cuda:{index % n}"


def run_sweep(base: dict, tasks: list[dict], out_dir, *, base_dir=None, scheduler: str | None = None,
              workers: int | None = None, device: str | None = None, retries: int = 2,
              task=None, connect_timeout: float = 10.0) -> list[dict]:
    """Runs every task on dask.distributed and writes the table; returns its rows.

    ``device`` None: each worker uses its own GPU (one worker per visible GPU) or the CPU.
    A worker that dies takes only its running task with it: the scheduler reruns that task on
    another worker (``distributed.scheduler.allowed-failures`` times), and a task whose
    ``result.h5`` was written before is not run again. ``task``: the function run per task
    (default :func:`run_task`, same arguments), e.g. to wrap it with a per-task set-up.
    """
    task = task or run_task
    from distributed import Client, LocalCluster, as_completed
    import warp as wp
    scene_from_dict(base, Path(base_dir) if base_dir else None)       # the base must be valid itself
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cluster = None
    if scheduler:
        probe_scheduler(scheduler, connect_timeout)
        try:
            client = client_within(Client, scheduler, connect_timeout)
        except (OSError, TimeoutError) as err:
            raise SceneError(f"cannot reach the dask scheduler at {scheduler!r} within {connect_timeout:g} s ({err}); "
                             "check the address (tcp://HOST:PORT) and that the scheduler runs. Nothing was run; "
                             f"finished tasks in {out_dir} are kept.") from None
    else:
        if device is not None:
            from dem_warp.apps.job import resolve_device
            resolve_device(device)      # a device this host lacks: refused before any worker starts
        gpus = wp.get_cuda_device_count()
        n = workers or (gpus if gpus and device in (None, "cuda", "auto") else max(1, (os.cpu_count() or 1)))
        import importlib.util
        dashboard = ":0" if importlib.util.find_spec("bokeh") is not None else None    # the dashboard needs bokeh
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=dashboard)
        client = Client(cluster)
    progress = SweepProgress(len(tasks), len(client.scheduler_info().get("workers", {})) or 1)
    link = getattr(client, "dashboard_link", None) if (scheduler or dashboard) else None
    print(f"sweep: {len(tasks)} tasks on {progress.workers} workers"
          + (f"; dask dashboard at {link}" if link else "; no dask dashboard (install bokeh for one)"),
          file=sys.stderr, flush=True)
    try:
        futures = {}
        for i, overrides in enumerate(tasks):
            name = task_name(i, overrides)
            fut = client.submit(task, base, overrides, str(out_dir / name), str(base_dir) if base_dir else None,
                                device, key=f"{name}-{out_dir.resolve()}", retries=retries, pure=False)
            futures[fut] = i
        rows = [None] * len(tasks)
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                rows[i] = fut.result()
            except Exception as err:    # the worker itself was lost more often than ``retries``
                rows[i] = {"task": task_name(i, tasks[i]), "status": "failed", "error": f"worker lost: {err}",
                           **{f"param:{k}": v for k, v in tasks[i].items()}}
            progress.done(rows[i])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_table(rows, out_dir)
    return rows


class SweepProgress:
    """One line on stderr per finished task: tasks done, running, failed, and the time left."""

    def __init__(self, total: int, workers: int, stream=None):
        self.total, self.workers = total, max(1, workers)
        self.finished = self.failed = 0
        self.stream = stream if stream is not None else sys.stderr
        self._t0 = time.perf_counter()

    def done(self, row: dict) -> str:
        self.finished += 1
        self.failed += row.get("status") == "failed"
        left = self.total - self.finished
        elapsed = time.perf_counter() - self._t0
        eta = elapsed / self.finished * left
        peak = row.get("peak_axial_stress")
        shown = f", peak {peak_text(peak, row.get('peak_deviator'))}" if isinstance(peak, float) and peak == peak else ""
        line = (f"[{self.finished}/{self.total} done, {min(left, self.workers)} running, {self.failed} failed, "
                f"about {eta:.0f} s left] {row.get('task', '?')}: {row.get('status', '?')}{shown}")
        print(line, file=self.stream, flush=True)
        return line


def run_serial(base: dict, tasks: list[dict], out_dir, *, base_dir=None, device: str | None = None) -> list[dict]:
    """The same tasks and table as :func:`run_sweep`, one after the other in this process (a host
    without dask.distributed, or one device shared by all tasks)."""
    scene_from_dict(base, Path(base_dir) if base_dir else None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    progress = SweepProgress(len(tasks), 1)
    rows = []
    for i, t in enumerate(tasks):
        rows.append(run_task(base, t, str(out_dir / task_name(i, t)), str(base_dir) if base_dir else None, device))
        progress.done(rows[-1])
    write_table(rows, out_dir)
    return rows


def run_batched(base: dict, tasks: list[dict], out_dir, *, base_dir=None, device: str | None = None) -> list[dict]:
    """The same tasks and table as :func:`run_sweep`, as batches on one device (dem_warp.apps.batch):
    the tasks that can share the kernels are stepped together, as many at a time as the device
    holds, the others taking the places of ended ones. Done tasks are skipped, killed ones resume."""
    return run_batched_sweeps([(base, tasks, out_dir)], base_dir=base_dir, device=device)[0]


def run_batched_sweeps(sweeps: list[tuple], *, base_dir=None, device: str | None = None,
                       timings: list | None = None) -> list[list[dict]]:
    """Several sweeps (base scene, tasks, folder) whose tasks all share the batches: each sweep
    gets its folder and table as :func:`run_batched` gives it alone."""
    from dem_warp.apps.job import resolve_device, run_scenes_batched
    device = resolve_device(device or "auto")
    tables, todo = [], []
    for base, tasks, out_dir in sweeps:
        scene_from_dict(base, Path(base_dir) if base_dir else None)
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        rows = []
        for i, t in enumerate(tasks):
            folder = out_dir / task_name(i, t)
            rows.append({"task": folder.name, **{f"param:{k}": v for k, v in t.items()}})
            if (folder / "result.h5").exists():
                rows[-1]["status"] = "done (skipped)"
                continue
            raw = apply_overrides(base, t)
            try:
                scene = scene_from_dict(raw, Path(base_dir) if base_dir else None)
            except Exception as err:    # noqa: BLE001 - a bad task is a row of the table
                rows[-1].update(status="failed", error=f"{type(err).__name__}: {err}")
                continue
            again = (folder / "checkpoint.h5").exists()
            todo.append((rows[-1], t, (scene, folder, json.dumps(raw, default=str), again, not again)))
        tables.append((rows, out_dir))
    summaries = run_scenes_batched([item for _, _, item in todo], device=device, timings=timings) if todo else []
    for (row, task, item), summary in zip(todo, summaries):
        if "error" in summary:
            row.update(status="failed", error=summary["error"])
            continue
        write_variant(item[1], task)
        row["status"] = "done (resumed)" if item[3] else "done"
    for rows, out_dir in tables:
        for row in rows:
            if row.get("status", "").startswith("done"):
                row.update(derived_quantities(read_result(out_dir / row["task"] / "result.h5")))
                row["error"] = ""
        write_table(rows, out_dir)
    return [rows for rows, _ in tables]


def table_unit(column: str) -> str:
    """SI unit of a sweep-table column: a parameter's from the schema, a derived quantity's."""
    if column.startswith("param:"):
        key = column[len("param:"):]
        section, _, name = key.rpartition(".")
        unit = SCHEMA.get(section, {}).get(name, (None, "-"))[1]
        return "1" if unit == "-" else unit
    return {"peak_axial_stress": "Pa", "peak_deviator": "Pa", "young_modulus": "Pa", "bulk_modulus": "Pa",
            "wall_time_s": "s"}.get(column, "1")


def write_table(rows: list[dict], out_dir: Path) -> None:
    keys = []
    for r in rows:
        for k in r:
            if k not in keys and k != "traceback":
                keys.append(k)
    with atomic_file(out_dir / "sweep.csv") as tmp, open(tmp, "w", newline="") as f:
        # a column with a unit carries it after an underscore, as curve.csv's do
        w = csv.writer(f)
        w.writerow([k if table_unit(k) == "1" else f"{k}_{table_unit(k)}" for k in keys])
        w.writerows([[r.get(k, "") for k in keys] for r in rows])
    with atomic_h5(out_dir / "sweep.h5") as f:
        f.attrs["format"] = "dem-warp-sweep"
        f.attrs["version"] = 1
        for k in keys:
            values = [r.get(k, np.nan if k in DERIVED else "") for r in rows]
            if all(isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool) for v in values):
                d = f.create_dataset(k.replace("/", "_"), data=np.asarray(values, dtype=float))
            else:
                d = f.create_dataset(k.replace("/", "_"), data=np.asarray([str(v) for v in values], dtype=object),
                                     dtype=string_dtype())
            d.attrs["units"] = table_unit(k)


SCHEDULER_ADDRESS = re.compile(r"(?:(tcp|tls)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")


DASK_HANDSHAKE = b"pickle-protocol"     # a key of the handshake a dask comm sends on connecting


def probe_scheduler(address: str, timeout: float) -> None:
    """Refuses an address that is not HOST:PORT (tcp:// or tls://), a port nobody listens on,
    and a service that speaks another protocol. A dask scheduler may send its handshake first
    (distributed since 2022: a framed msgpack map with 'pickle-protocol' among its keys); anything
    else sent unasked is another protocol, whose bytes dask would read as frame lengths."""
    import socket
    found = SCHEDULER_ADDRESS.fullmatch(address.strip())
    if found is None or not 0 < int(found.group(3)) < 65536:
        raise SceneError(f"scheduler address {address!r} must be HOST:PORT or tcp://HOST:PORT (port 1-65535), "
                         "e.g. tcp://10.0.0.5:8786.")
    host, port = found.group(2).strip("[]"), int(found.group(3))
    try:
        with socket.create_connection((host, port), timeout=timeout) as conn:
            conn.settimeout(0.5)
            unasked = b""
            try:
                while len(unasked) < 512:
                    chunk = conn.recv(512)
                    if not chunk:
                        break
                    unasked += chunk
                    if DASK_HANDSHAKE in unasked:
                        break
            except (TimeoutError, socket.timeout):
                pass
    except OSError as err:
        raise SceneError(f"cannot reach the dask scheduler at {address!r} ({err}); check the address and that "
                         "the scheduler runs. Nothing was run.") from None
    if unasked and DASK_HANDSHAKE not in unasked:
        raise SceneError(f"{address!r} answers, but not as a dask scheduler (it sent {unasked[:16]!r} unasked); "
                         "check the port. Nothing was run.")


def client_within(client_class, address: str, timeout: float):
    """A dask Client of ``address``, or TimeoutError: a service that accepts the connection but
    never completes dask's handshake (an HTTP server, say) would otherwise hang the client."""
    import threading
    box: dict = {}

    def connect():
        try:
            box["client"] = client_class(address, timeout=timeout)
        except BaseException as err:      # noqa: BLE001 - handed to the caller
            box["error"] = err
    worker = threading.Thread(target=connect, daemon=True)
    worker.start()
    worker.join(timeout + 5.0)
    if "error" in box:
        raise box["error"]
    if "client" not in box:
        raise TimeoutError(f"no dask handshake from {address} within {timeout + 5.0:g} s: it does not speak the "
                           "dask protocol")
    return box["client"]


def load_sweep(path) -> tuple[dict, list[dict], Path]:
    """(base scene dict, task overrides, base folder) from a sweep TOML: ``[sweep] scene = FILE``
    (or the scene's sections inline), ``[sweep.grid]`` and/or ``[[sweep.variants]]``."""
    from dem_warp.scene.schema import read_scene_file
    path = Path(path)
    if not path.exists():
        raise SceneError(f"sweep file {path} does not exist.")
    data = read_scene_file(path)[0]
    sweep = data.pop("sweep", None)
    if sweep is None:
        raise SceneError(f"{path}: a sweep file needs a [sweep] section.")
    unknown = set(sweep) - {"scene", "grid", "variants"}
    if unknown:
        raise SceneError(f"unknown key(s) {sorted(unknown)} in [sweep] (valid: scene, grid, variants).")
    base, base_dir = data, path.parent
    if "scene" in sweep and not isinstance(sweep["scene"], str):
        raise SceneError(f"{path}: [sweep] scene = {sweep['scene']!r} must be the name of a scene file (a string).")
    if "scene" in sweep:
        scene_path = Path(sweep["scene"])
        scene_path = scene_path if scene_path.is_absolute() else path.parent / scene_path
        if not scene_path.exists():
            raise SceneError(f"[sweep] scene {scene_path} does not exist.")
        base = read_scene_file(scene_path)[0]
        base_dir = scene_path.parent
    grid, variants = sweep.get("grid"), sweep.get("variants")
    if grid is not None and not isinstance(grid, dict):
        raise SceneError(f"{path}: [sweep.grid] must be a table of KEY = [values], not {grid!r}.")
    if variants is not None and not (isinstance(variants, list) and all(isinstance(v, dict) for v in variants)):
        raise SceneError(f"{path}: [[sweep.variants]] must be tables of KEY = value, not {variants!r}.")
    for key, values in (grid or {}).items():
        if isinstance(values, dict):
            raise SceneError(f"{path}: [sweep.grid] {key} must be a list of values (write the key dotted: "
                             f"\"{key}.NAME\" = [...]).")
    tasks = variants_of(grid, variants)
    for t in tasks:        # every variant must make a valid scene before anything runs
        scene_from_dict(apply_overrides(base, t), base_dir)
    return base, tasks, base_dir
