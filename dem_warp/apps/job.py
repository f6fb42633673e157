"""Runs a scene end to end: specimen, model, simulator, protocol, outputs, checkpoints.

``run_scene`` is what ``dem-warp run SCENE.toml`` calls; it works the same from a notebook.
Outputs in ``out_dir``: ``result.h5`` (docs/REFERENCE.md, "Result file"), ``curve.csv``, the
plots, ``cracks.vtu`` (the broken links as discs, once one broke), ``specimen.h5`` (the specimen the run used),
``checkpoint.h5`` and, when asked, VTK snapshots ``snapshot_*.vtu`` and crack discs
``cracks_*.vtu``, each series with its ``.pvd``.
"""
from __future__ import annotations

import json
import re
import time
import warnings
from pathlib import Path

import numpy as np
import warp as wp

from dem_warp.output.checkpoint import restore_checkpoint, save_checkpoint
from dem_warp.apps.errors import Interrupted, StopSignals
from dem_warp.output.result_folder import OutputDir
from dem_warp.output.cracks import crack_table, write_discs
from dem_warp.output.fields import compute_fields, link_group
from dem_warp.output.results import VtkSeries, phase_legend, plot_result, sphere_table, write_csv, write_result
from dem_warp.scene.params import ModelOptions, Solver
from dem_warp.scene.schema import SceneError, materials_of, protocol_of, scene_hash, simulator_options
from dem_warp.loading.run import make_run
from dem_warp.specimen.concrete import concrete_model
from dem_warp.specimen.files import Specimen, check_packing

def resolve_device(name: str) -> str:
    """'cpu', 'cuda', 'cuda:N' or 'auto' (CUDA where one is visible) -> a Warp device name;
    a device this host does not have is refused with what it has."""
    count = wp.get_cuda_device_count()
    if name == "auto":
        return "cuda" if count > 0 else "cpu"
    if name == "cpu":
        return name
    found = re.fullmatch(r"cuda(?::(\d+))?", name)
    if found is None:
        raise SceneError(f"device {name!r} must be 'cpu', 'cuda', 'cuda:N' or 'auto'.")
    if count == 0:
        raise SceneError(f"device {name!r} does not exist here: no CUDA device is visible; use 'cpu' or 'auto'.")
    if int(found.group(1) or 0) >= count:
        raise SceneError(f"device {name!r} does not exist here: {count} CUDA device(s) visible, "
                         f"cuda:0 to cuda:{count - 1}.")
    return name


def precision_label(precision: str) -> str:
    """The precision a result file records: what ran in float64 besides the state."""
    return precision if precision == "float64" else "float32 (float64 reference branch vectors, walls and sums)"


def check_specimen_fits(scene: dict, device: str) -> None:
    """Before meshing: the sphere count the [specimen] section asks for (dem_warp.specimen.build's
    estimate) must fit the run's device memory (the host's is checked by the build itself)."""
    from dem_warp.specimen.build import estimated_spheres, specimen_volume
    from dem_warp.core.memory import check_device_memory
    sp = scene["specimen"]
    n = estimated_spheres(specimen_volume(sp["shape"], sp["size"], sp["height"] or None), sp["r_min"], sp["r_max"])
    if n < 2**40:
        check_device_memory(int(n), device, scene["model"]["links_per_sphere"], scene["solver"]["contact_capacity"],
                            scene["solver"]["precision"])


def specimen_of(scene: dict, out_dir: Path, resume: bool, stop=None) -> Specimen:
    sp = scene["specimen"]
    saved = out_dir / "specimen.h5"
    if resume and saved.exists():
        return Specimen.load(saved)
    if sp["file"]:
        if not Path(sp["file"]).exists():
            raise SceneError(f"[specimen] file {sp['file']} does not exist.")
        spec = Specimen.load(sp["file"])
        warning = check_packing(spec, f"[specimen] file {sp['file']}")
        if warning:
            warnings.warn(warning, stacklevel=2)
        return spec
    from dem_warp.specimen.build import build_specimen
    spec, _ = build_specimen(sp["shape"], sp["size"], sp["height"] or None, sp["r_min"], sp["r_max"], sp["k1"],
                             mesostructure=sp["mesostructure"] or None, seed=sp["seed"],
                             voxel_size=sp["voxel_size"], stop=stop)
    return spec


class Job:
    """The objects of one run, built from a validated scene (see :func:`run_scene`). With
    ``make=False`` only the model is built: a batch (dem_warp.apps.batch) makes the run on views of its
    arrays and hands it over with :meth:`attach`."""

    def __init__(self, scene: dict, specimen: Specimen, device: str, make: bool = True):
        self.scene = scene
        self.specimen = specimen
        self.device = device
        mortar, rock = materials_of(scene)
        self.model = concrete_model(specimen, mortar, rock, model=ModelOptions(**scene["model"]),
                                    keep_pores=scene["specimen"]["keep_pores"], device=device,
                                    precision=scene["solver"]["precision"])
        self.protocol = protocol_of(scene)
        self.shape = specimen.shape if specimen.shape in ("box", "cylinder") else "box"
        if make:
            self.attach(make_run(self.model, self.protocol, **self.run_options()))

    def run_options(self) -> dict:
        """make_run's keyword arguments of the scene (the Simulator's among them)."""
        return {"shape": self.shape, "record_every": self.scene["output"]["record_every"],
                **simulator_options(self.scene)}

    def attach(self, run) -> None:
        self.sim, self.loading, self.measurement, self.runner = run.sim, run.loading, run.measurement, run.runner


def prepare_scene(scene: dict, out_dir, *, device: str | None = None, overwrite: bool = False,
                  resume: bool = False, make: bool = True, force_unlock: bool = False,
                  stop=None) -> tuple["Job", OutputDir]:
    """The lock of the result folder, the checks, the specimen and the model of one scene's run
    (nothing written yet). The caller releases the folder (``target.release()``), also when this
    raises after the lock was taken (it releases it itself then)."""
    target = OutputDir(out_dir, overwrite=overwrite, resume=resume, force_unlock=force_unlock)
    device = resolve_device(device or scene["solver"]["device"])
    if not (scene["specimen"]["file"] or resume):
        check_specimen_fits(scene, device)
    target.acquire()               # before anything in the folder is looked at
    try:
        target.check()
        specimen = specimen_of(scene, target.work, resume, stop)
        job = Job(scene, specimen, device, make=make)
        target.check_overwrite()       # only now: the scene, specimen and model are good
    except BaseException:
        target.release()
        raise
    return job, target


def run_scene(scene: dict, out_dir, *, scene_text: str = "", device: str | None = None, overwrite: bool = False,
              resume: bool = False, progress: bool = True, stop_after_points: int | None = None,
              on_record=None, force_unlock: bool = False) -> dict:
    """Runs a validated scene (``dem_warp.scene.schema.load_scene``); returns the run summary.

    ``on_record(point, curve)`` is called after every curve point (a dict of this point's values,
    and the curve so far), e.g. to draw the curve as it grows in a notebook.
    ``stop_after_points`` ends the run early (as a kill would, after a checkpoint) - for tests.
    """
    with StopSignals() as signals:    # from the start: a signal during the build stops it, nothing written
        job, target = prepare_scene(scene, out_dir, device=device, overwrite=overwrite, resume=resume,
                                    force_unlock=force_unlock, stop=signals.stop_here)
        try:
            signals.stop_here()
            target.open()
            output = SceneOutput(job, target, scene_text, resume, progress, stop_after_points, on_record)
            output.signals = signals
            try:
                summary = job.runner.run()
            except _Stop:
                return {"stopped_early": True, "step": job.sim.state.step}
            except OSError as err:      # a full disk: the message says whether a checkpoint is there
                err.checkpoint = target.work / "checkpoint.h5"
                raise
            finally:
                output.close()
            signals.deferring = True     # the run has ended: its files are written whole first
            result = output.finish(summary)
            signals.stop_here(f"the run had ended; its files are written in {target.path}.")
            return result
        finally:
            target.release()


def run_scenes_batched(scenes: list[tuple], *, device: str | None = None, overwrite: bool = False,
                       resume: bool = False, progress: bool = False, max_scenes: int | None = None,
                       timings: list | None = None) -> list[dict]:
    """Runs scenes (validated scene, result folder, scene text[, resume[, overwrite]]) in batches
    (dem_warp.apps.batch): each folder gets what ``run_scene`` writes for that scene alone. Scenes
    that can share the kernels (dem_warp.apps.batch.batch_key) share a batch of as many as the
    device's free memory holds (``max_scenes`` at most); the others wait and take the places of
    ended scenes of the same counts as they free up. Returns one summary per scene, in order; a
    scene that failed has ``error`` (its message) and ``out`` instead. Ctrl-C and SIGTERM
    checkpoint every running scene. ``timings``, a list, gets each batch's ``Batch.timing`` with
    its size and spheres."""
    from dem_warp.apps.batch import Batch, SceneSpec, batch_key
    from dem_warp.apps.errors import user_message
    items = [(tuple(s) + (resume, overwrite)[len(s) - 3:])[:5] for s in scenes]
    jobs, failed, outputs = [], {}, {}
    errors, ran = [], []
    with StopSignals() as signals:    # from the start: a signal while scenes are built stops before any runs
        try:
            for k, (scene, out, _, again, replace) in enumerate(items):
                try:
                    jobs.append(prepare_scene(scene, out, device=device, overwrite=replace, resume=again, make=False,
                                              stop=signals.stop_here))
                except Exception as err:     # noqa: BLE001 - a scene that cannot start is its own failure
                    if len(items) == 1:
                        raise
                    jobs.append((None, None))
                    failed[k] = {"error": user_message(err) or f"{type(err).__name__}: {err}", "out": str(out)}
            signals.stop_here()
            specs = {k: SceneSpec(job.model, job.protocol, job.run_options(), str(k))
                     for k, (job, _) in enumerate(jobs) if job is not None}
            groups: dict = {}
            for k, spec in specs.items():
                groups.setdefault(batch_key(spec.model, spec.options), []).append(k)

            def start(scene, spec):
                k = int(spec.name)
                job, target = jobs[k]
                job.attach(scene.run)
                try:
                    target.open()
                    output = SceneOutput(job, target, items[k][2], items[k][3], progress, None, None)
                except BaseException:
                    target.release()
                    raise
                output.signals = signals
                outputs[k] = output
                scene.on_end = output.ended

            # every group's batch at once (each sized by the memory the ones before it left), stepped
            # in turns: groups of similar length then take the time of one, not of all in a row
            running = []
            for members in groups.values():
                room = min(len(members), max_scenes or len(members), scenes_that_fit(specs, members))
                batch = Batch([specs[k] for k in members[:room]])
                for scene, k in zip(batch.scenes, members[:room]):
                    start(scene, specs[k])
                running.append((batch, batch.stepping(queue=[specs[k] for k in members[room:]], on_start=start),
                                room, len(members)))
            while running:
                for entry in list(running):
                    batch, stepping, room, count = entry
                    try:
                        next(stepping)
                    except StopIteration as done:
                        ran += done.value
                        running.remove(entry)
                        if timings is not None:
                            timings.append(dict(batch.timing, places=room, scenes=count,
                                                spheres=batch.model.n_spheres))
        finally:
            for output in outputs.values():
                output.close()
            for job, target in jobs:
                if target is not None:
                    target.release()
        errors += [s.error for s in ran if isinstance(s.error, Interrupted)]   # refilled places too
        if errors:
            raise errors[0]
    return [failed[k] if k in failed else outputs[k].result if outputs[k].result is not None else
            {"error": user_message(outputs[k].error) or repr(outputs[k].error), "out": str(items[k][1])}
            for k in range(len(jobs))]


def scenes_that_fit(specs: list, members: list[int]) -> int:
    """How many of a group's scenes (the largest first) fit in the device's free memory at once."""
    from dem_warp.core.memory import device_bytes_per_sphere, free_bytes
    model = specs[members[0]].model
    if not model.device.is_cuda:
        return len(members)
    opts = specs[members[0]].options
    per = device_bytes_per_sphere(float(model.links_per_sphere), int(opts.get("contact_capacity", Solver.contact_capacity)),
                                  model.precision)
    room = 0.8 * free_bytes(model.device)
    sizes = sorted((specs[k].model.n_spheres for k in members), reverse=True)
    total, count = 0.0, 0
    for n in sizes:
        total += 1.25 * n * per
        if total > room:
            break
        count += 1
    return max(count, 1)


class SceneOutput:
    """What a run writes (MODEL.md §6; docs/REFERENCE.md "Result file"): the specimen, the
    progress bar, snapshots and crack discs, checkpoints, and at the end result.h5, curve.csv, the
    plots and cracks.vtu, all in the scene's OutputDir. Also the checkpoint restore of
    ``resume``. A run alone and each scene of a batch use one each."""

    def __init__(self, job, target, scene_text, resume, progress, stop_after_points, on_record):
        self.job, self.target, self.scene_text = job, target, scene_text
        self.stop_after_points, self.on_record = stop_after_points, on_record
        self.signals = None
        self.result = self.error = None
        scene, sim = job.scene, job.sim
        out_dir = target.work
        self.fingerprint = scene_hash(scene)
        out = scene["output"]
        self.vtk = VtkSeries(out_dir) if out["snapshot_every"] > 0 else None
        self.crack_vtk = VtkSeries(out_dir, "cracks") if out["snapshot_every"] > 0 else None
        self.link_vtk = VtkSeries(out_dir, "links") if out["snapshot_every"] > 0 and out["snapshot_links"] else None
        self.wall_before = 0.0
        if resume:
            extra = restore_checkpoint(out_dir / "checkpoint.h5", sim, job.runner, self.fingerprint)
            self.wall_before = extra.get("wall_time_s", 0.0)
            if self.vtk is not None:
                self.vtk.entries = [tuple(e) for e in extra.get("vtk", [])]
                self.crack_vtk.entries = [tuple(e) for e in extra.get("vtk_cracks", [])]
                if self.link_vtk is not None:
                    self.link_vtk.entries = [tuple(e) for e in extra.get("vtk_links", [])]
        else:
            job.specimen.save(out_dir / "specimen.h5")
        self.t0 = time.perf_counter()
        self.bar = None
        if progress:
            from dem_warp.output.progress import progress_bar
            self.bar = progress_bar(job.protocol.estimated_steps(sim.dt), sim.state.step, job.protocol.kind)
        self.points = 0
        job.runner.on_record = self.after_point
        job.runner.on_chunk = self.after_chunk

    def checkpoint(self, run) -> Path:
        """The run's checkpoint, written now (at a curve point, or mid-way for a signal)."""
        path = self.target.work / "checkpoint.h5"
        save_checkpoint(path, self.job.sim, run, self.fingerprint,
                        {"wall_time_s": self.wall_before + time.perf_counter() - self.t0,
                         "vtk": self.vtk.entries if self.vtk else [],
                         "vtk_cracks": self.crack_vtk.entries if self.vtk else [],
                         "vtk_links": self.link_vtk.entries if self.link_vtk else []})
        return path

    def after_chunk(self, run) -> None:
        """A signal is acted on at the end of the chunk it came in: checkpoint, then stop."""
        caught = self.signals.caught if self.signals is not None else None
        if caught is not None:
            raise Interrupted(caught, self.checkpoint(run), self.job.sim.state.step)

    def after_point(self, run, point):
        job, sim, out_dir = self.job, self.job.sim, self.target.work
        out = job.scene["output"]
        n = len(run.curve["step"])
        self.points += 1
        bar = self.bar
        if bar is not None:
            if point["step"] > bar.total:
                bar.total = point["step"]
            bar.update(point["step"] - bar.n)
            bar.set_postfix(strain=f"{point['axial_strain']:.2e}", stress=f"{point['axial_stress'] / 1e6:.1f}MPa")
        if self.vtk is not None and n % out["snapshot_every"] == 0:
            fields = compute_fields(sim, job.loading)
            self.vtk.write(job.model, sim.state, job.measurement.damage.per_sphere(sim.state), sim.state.time,
                           sim.state.step, fields)
            if self.link_vtk is not None:
                self.link_vtk.write_lines(job.model, sim.state, fields, job.measurement.damage.names, sim.state.time,
                                          sim.state.step)
            cracks = crack_table(sim)
            if len(cracks["step"]):      # meshio reads no empty VTK file: the series starts at the first crack
                self.crack_vtk.write_cracks(cracks, sim.state.time, sim.state.step)
        caught = self.signals.caught if self.signals is not None else None
        if (out["checkpoint_every"] and n % out["checkpoint_every"] == 0) or caught is not None:
            self.checkpoint(run)
        if caught is not None:
            raise Interrupted(caught, out_dir / "checkpoint.h5", sim.state.step)
        if self.on_record is not None:
            self.on_record(point, run.curve)
        if self.stop_after_points is not None and self.points >= self.stop_after_points:
            raise _Stop()

    def close(self) -> None:
        if self.bar is not None:
            from dem_warp.output.progress import finish_bar
            finish_bar(self.bar)
            self.bar = None

    def ended(self, scene) -> None:
        """A scene of a batch ended (dem_warp.apps.batch.BatchScene): its files, or its error."""
        self.close()
        if scene.error is not None:
            self.error = scene.error
            return
        try:
            self.result = self.finish(scene.summary)
        except Exception as err:      # noqa: BLE001 - a failed write is this scene's failure only
            self.error = err

    def finish(self, summary: dict) -> dict:
        job, sim, target = self.job, self.job.sim, self.target
        out_dir = target.work
        runner = job.runner
        wall = self.wall_before + time.perf_counter() - self.t0
        m = job.model
        attrs = {"protocol": job.protocol.kind, "n_spheres": m.n_spheres, "n_links": m.links.count,
                 "links_per_sphere": float(m.links_per_sphere), "dt": float(sim.dt), "device": str(m.device),
                 "device_name": wp.get_device(m.device).name,
                 "precision": precision_label(m.precision), "wall_time_s": wall,
                 "steps": sim.state.step, "interaction_radius": float(m.interaction_radius), "shape": job.shape,
                 "scene_hash": self.fingerprint, "specimen_spheres": len(job.specimen.radius),
                 "scene_run": json.dumps(job.scene, default=str)}
        curve = {k: np.asarray(v) for k, v in runner.curve.items()}
        cracks = crack_table(sim)
        fields = compute_fields(sim, job.loading)
        spheres = sphere_table(m, sim.state, job.measurement.damage.per_sphere(sim.state), fields)
        write_result(out_dir / "result.h5", curve, attrs, summary, self.scene_text, [p.name for p in runner.phases],
                     cracks=cracks, link_types=job.measurement.damage.names, spheres=spheres,
                     spheres_legend=phase_legend(m), links=link_group(m, sim.state, fields))
        write_csv(out_dir / "curve.csv", curve)
        files = [out_dir / "result.h5", out_dir / "curve.csv"]
        if len(cracks["step"]):
            write_discs(cracks, out_dir / "cracks.vtu")
            files.append(out_dir / "cracks.vtu")
        if job.scene["output"]["plots"]:
            from dem_warp.output.results import read_result
            files += plot_result(read_result(out_dir / "result.h5"), out_dir)
        if self.vtk is not None:
            files += [out_dir / "snapshot.pvd"] + ([out_dir / "cracks.pvd"] if self.crack_vtk.entries else []) + \
                ([out_dir / "links.pvd"] if self.link_vtk is not None and self.link_vtk.entries else [])
        target.finish()          # the new files replace the earlier run's
        files = [target.path / f.name for f in files]
        summary.update(files=[str(f) for f in files], wall_time_s=wall, steps=sim.state.step,
                       n_spheres=m.n_spheres, device=str(m.device), dt=float(sim.dt))
        return summary


class _Stop(Exception):
    pass
