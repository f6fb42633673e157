"""Many scenes in one launch: a batch packs B scenes into one Model and one State (MODEL.md §5).

A small specimen leaves a GPU idle between its launches; B of them stepped together make one
launch of B times the work. Each scene keeps everything a run alone has: its own specimen,
materials, protocol, loading device, servo, measurement, stop rules, time step, contact rows,
divergence guard, checkpoint and result folder. Only the stepping is shared:

- the batch's Model and State are the scenes' arrays end to end (spheres, then links), each
  scene in its own frame: sphere positions are relative to the scene's own origin, so a scene's
  floats are those of the same scene alone;
- each scene's :class:`~dem_warp.core.simulator.Simulator` works on views (slices) of the batch's
  arrays: its contact rows, skin test, guard, time step and loading device are its own, and the
  rows hold partners relative to the scene's first sphere (``Model.scene_base``);
- the time step and the step clock are per sphere (one value per scene), so each scene steps
  with its own dt;
- one step of the batch is the same :class:`~dem_warp.core.stepper.Stepper` over the packed
  Model and State: the link kernel, the contact kernel and the leapfrog over every sphere and
  link, with the loading devices that pack (``LoadingDevice.pack``: the walls of one shape, in one
  set) launched once for all their scenes and any other device per scene; each scene's runner is a
  generator of chunk lengths (:meth:`~dem_warp.loading.runner.Runner.steps`), and the batch launches
  up to the next chunk end of any scene, so every scene's host checks, records, rebuilds and
  phase changes fall on the steps they fall on alone.

On the CPU (one thread, the same summation order) a scene of a batch gives the curve it gives
alone, bit for bit; on CUDA within float32 round-off (atomics). A scene that diverges or fails is
reported and held (every kernel skips its spheres, links and contacts); its neighbours, which
share no link, contact or wall with it, go on. A scene that ends is held too: it costs a flag
test per sphere, link and contact in each step (about 3 % of a running scene on the CPU,
benchmarks/HISTORY.md) until a queued scene takes its place (:meth:`Batch.refill`).

What every scene of one batch must share, since the kernels take it once: the device, the
precision, the micro-macro constants, the law's readings and compaction law, damping,
rotations, contacts, their interaction radius, and energy tracking (:func:`batch_key`).
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from dem_warp.core.model import Model
from dem_warp.core.readback import ReadBack
from dem_warp.core.simulator import run_options
from dem_warp.core.state import State
from dem_warp.core.stepper import StepOptions, Stepper
from dem_warp.loading.run import make_run
from dem_warp.scene.params import LinkKernel, Solver
from dem_warp.kernels.constants import HELD, STATUS_NONFINITE
from dem_warp.kernels.reductions import BLOCK, reduction_threads
from dem_warp.kernels.skin import skin_kernels

# make_run's keyword arguments that do not change the step's kernels (the others are the [solver] and
# [physics] keys, compaction and law)
NOT_STEPPING = ("shape", "record_every", "on_record", "record_energy", "max_contact_capacity", "energy_growth",
                "use_graph")


def step_options(model, options: dict) -> StepOptions:
    """The StepOptions of a scene of make_run's keyword arguments ``options`` on ``model``."""
    given = {k: v for k, v in options.items() if k not in NOT_STEPPING}
    compaction, law, moments = given.pop("compaction", None), given.pop("law", None), given.pop("moment_law", None)
    solver, physics = run_options(None, None, law, given)
    return StepOptions.of(physics, solver.damping, solver.link_kernel, model.device, compaction, moments)


def batch_key(model, options: dict) -> tuple:
    """What scenes must have in common to share a batch, as (name, value) pairs: the device, the
    precision, the micro-macro constants and everything the step's kernels are made with
    (core.stepper.StepOptions); scenes with equal keys can be batched."""
    o = step_options(model, options)
    return (("device", str(model.device)), ("precision", model.precision), ("micro_macro", model.micro_macro),
            ("damping", o.damping), ("link_kernel", o.link_kernel), ("compaction", o.compaction),
            ("moment_law", o.moment_law)) + \
        tuple((k, v) for k, v in vars(o.physics).items())


def copy_model(model):
    """Another scene on the same model: its static arrays shared, its flags (which a loading
    device sets) its own. Copies made this way cost no memory until a batch packs them."""
    other = copy.copy(model)
    other.flags = wp.clone(model.flags)
    return other


@dataclass
class BatchScene:
    """One scene of a batch: its run (``make_run``'s objects on views), where its arrays are in
    the batch, and how it ended."""
    run: object
    spheres: tuple[int, int]
    links: tuple[int, int]
    name: str = ""
    active: bool = True
    summary: dict | None = None
    error: BaseException | None = None
    steps: object = None            # the runner's generator of chunk lengths
    left: int = 0                   # steps to the end of its current chunk
    on_end: object = None
    place: int = 0                  # its index in the batch (the rows of the batch's check arrays)

    @property
    def sim(self):
        return self.run.sim


@dataclass
class SceneSpec:
    """What a batch needs of one scene: a model (made on the batch's device), a protocol and
    the keyword arguments of ``dem_warp.loading.run.make_run``."""
    model: object
    protocol: object
    options: dict = field(default_factory=dict)
    name: str = ""


class Batch:
    """B scenes stepped together (see the module's docstring). ``run()`` runs them all to their
    ends; ``scenes[k].summary`` (or ``.error``) is each one's outcome, ``scenes[k].run`` its
    objects, as ``make_run`` gives them for a scene alone."""

    def __init__(self, specs: list[SceneSpec], read_ahead: bool = True):
        if not specs:
            raise ValueError("a batch needs at least one scene.")
        keys = [batch_key(s.model, s.options) for s in specs]
        for k, (spec, key) in enumerate(zip(specs, keys)):
            if key != keys[0]:
                diff = [a[0] for a, b in zip(key, keys[0]) if a != b]
                raise ValueError(f"scene {spec.name or k} cannot share a batch with scene {specs[0].name or 0}: "
                                 f"they differ in {diff} (the kernels take them once for the batch); run them in "
                                 "separate batches.")
        models = [s.model for s in specs]
        self.scene_models = list(models)
        self.model, spheres, links = Model.packed(models)
        self.options = step_options(self.model, specs[0].options)
        self.state = State(self.model, int(max(s.options.get("contact_capacity", Solver.contact_capacity)
                                               for s in specs)),
                           compaction=self.options.compaction is not None,
                           track_energy=self.options.physics.track_energy,
                           moment_law=self.options.moment_law is not None)
        # the scenes' own models now see the batch's flags (glued platens set them) and its
        # static floats (one copy in memory)
        for model, place in zip(models, spheres):
            model.view_spheres_of(self.model, place)
        self.key = keys[0]
        # the host checks of the scenes whose chunks end together wait once for all (off: once
        # each, as alone; benchmarks' batch case --read-ahead off)
        self.read_ahead = bool(read_ahead)
        self.readback = ReadBack(self.model.device)
        self.free: list[int] = []          # places whose scene ended, in the order they ended
        self.stepper = None
        self.scenes: list[BatchScene] = [self.scene_of(spec, sph, lk, k)
                                         for k, (spec, sph, lk) in enumerate(zip(specs, spheres, links))]
        self.stepper = Stepper(self.model, self.state, self.options)
        self.packs = self.pack_devices()
        self.stepper.set_devices(self.step_devices())
        # where a run's wall time goes (the benchmarks' batch case --parts): launches with the
        # packed status read that waits for them (of which ahead_s: launching the ending scenes'
        # check reductions and queueing their copies), and the scenes' own host work between launches
        self.timing = {"launches": 0, "steps": 0, "device_s": 0.0, "ahead_s": 0.0, "host_s": 0.0}
        self.check_ranges = None           # the places' sphere ranges of launch_checks' arrays

    def scene_of(self, spec: SceneSpec, spheres, links, place: int) -> BatchScene:
        """The scene of ``spec`` in ``place``: its run on views of the batch's arrays. Its own
        simulator steps nothing (the batch's stepper does), so its time step takes the per-sphere
        path, which needs no share buffers."""
        opts = dict(spec.options)
        opts.pop("contact_capacity", None)
        scene = BatchScene(None, spheres, links, spec.name, place=place)
        view = State.view(self.state, spheres, links, self.widen_rows)
        scene.run = make_run(spec.model, spec.protocol, state=view, contact_capacity=view.contact_capacity,
                             stepping=False, **{**opts, "link_kernel": LinkKernel.PER_SPHERE})
        scene.sim.on_invalidate = self.invalidate
        return scene

    # the loading devices ------------------------------------------------------------------------
    def pack_devices(self) -> list:
        """The scenes' devices that pack (LoadingDevice.pack_key), one set per key: [(packed set,
        the ids of its devices)]. Every other device steps on its own."""
        groups: dict = {}
        for scene in self.scenes:
            for device in scene.sim.loadings:
                key = device.pack_key()
                if key is not None:
                    groups.setdefault(key, []).append((scene.place, device, scene.spheres))
        return [(members[0][1].pack(members, self.model, self.state), {id(d) for _, d, _ in members})
                for members in groups.values()]

    def step_devices(self) -> list:
        """What the stepper launches for the devices: the packed sets, then the devices of the
        running scenes that step on their own."""
        packed = set().union(*(ids for _, ids in self.packs)) if self.packs else set()
        devices = [pack for pack, _ in self.packs]
        for scene in self.scenes:
            if scene.active:
                devices += [d for d in scene.sim.loadings if id(d) not in packed]
        return devices

    def fits(self, index: int, spec: SceneSpec) -> bool:
        """Whether ``spec`` can take the place of scene ``index`` (see :meth:`refill`)."""
        old, new = self.scene_models[index], spec.model
        return (batch_key(new, spec.options) == self.key and new.n_spheres == old.n_spheres
                and new.links.count == old.links.count and new.n_phases == old.n_phases
                and len(new.law_rows) == len(old.law_rows))

    def refill(self, index: int, spec: SceneSpec) -> BatchScene:
        """A new scene in the place of scene ``index``, which has ended: one of the same sphere,
        link, phase and law-row counts (a task of a sweep or campaign on the same specimen, its
        materials and protocol its own). Its floats, laws and link stiffnesses are copied into the
        packed arrays, its slice of the state starts from zero, and it runs from its first step
        while the others go on."""
        old = self.scenes[index]
        if old.active:
            raise ValueError(f"scene {old.name or index} is still running: only an ended scene's place is refilled.")
        if not self.fits(index, spec):
            raise ValueError(f"scene {spec.name} does not fit the place of scene {old.name or index} (its sphere, "
                             "link, phase or law-row counts, or the options the batch shares, differ).")
        (s0, s1), (l0, l1) = old.spheres, old.links
        row0 = sum(len(s.law_rows) for s in self.scene_models[:index])
        spec.model.place_into(self.model, old.spheres, old.links, row0)
        st, n = self.state, self.model.n_spheres
        for k in State.SPHERE + ("contact_other", "contact_shear"):
            whole = getattr(st, k)
            per = whole.shape[0] // n
            whole[s0 * per:s1 * per].zero_()
        for k in State.LINK + (("link_slip",) if st.compaction else ()) + (("link_moment",) if st.moment_law else ()):
            getattr(st, k)[l0:l1].zero_()
        if st.track_energy:
            for k in State.WORK:
                getattr(st, k)[s0:s1].zero_()
        self.scene_models[index] = spec.model
        scene = self.scene_of(spec, old.spheres, old.links, index)
        self.scenes[index] = scene
        # devices like the place's join the packed ones; the others step on their own
        for pack, ids in self.packs:
            joined = [d for d in scene.sim.loadings if pack.adopt(index, d, scene.spheres)]
            if joined:
                ids.add(id(joined[0]))
            else:
                pack.set_active(index, False)
        self.stepper.set_devices(self.step_devices())
        return scene

    # the packed arrays -------------------------------------------------------------------------
    def widen_rows(self, capacity: int) -> None:
        """Every scene's contact rows to ``capacity`` slots (the packed rows are one array); each
        scene's rows make their spare set again at their next rebuild."""
        if capacity <= self.state.contact_capacity:
            return
        self.state.grow_contact_rows(capacity)
        for scene in self.scenes:
            scene.sim.state.attach()
        self.invalidate()

    def invalidate(self) -> None:
        if self.stepper is not None:
            self.stepper.invalidate()

    def hold(self, scene: BatchScene) -> None:
        """A scene that ended or failed: its spheres, links and contacts are skipped by every
        kernel from now on (flag HELD), so its state stays as it ended, and its loading devices
        leave the step."""
        s0, s1 = scene.spheres
        flags = self.model.flags[s0:s1]
        flags.assign(flags.numpy() | int(HELD))
        scene.active = False
        index = self.scenes.index(scene)
        for pack, _ in self.packs:
            pack.set_active(index, False)
        self.free.append(index)
        self.stepper.set_devices(self.step_devices())

    # the loop ----------------------------------------------------------------------------------
    def launch_checks(self) -> list:
        """The kinetic energy and the skin test's motion of every place's scene in one launch
        (kernels.skin scene_checks), their two copies queued: what each ending scene's host
        check would otherwise launch and copy on its own (Simulator.shared_checks)."""
        ranges = tuple(scene.spheres for scene in self.scenes)
        if self.check_ranges != ranges:      # the first launch, or places refilled with new ranges
            self.check_ranges = ranges
            first, last = (np.array(r, dtype=np.int32) for r in zip(*ranges))
            dev = self.model.device
            self.check_first, self.check_last = wp.array(first, device=dev), wp.array(last, device=dev)
            self.check_energy = wp.zeros(len(ranges), dtype=wp.float64, device=dev)
            self.check_motion = wp.zeros(2 * len(ranges), dtype=wp.float64, device=dev)
            self.check_stride = reduction_threads(int(np.max(last - first)), dev)
        m, st = self.model, self.state
        self.check_energy.zero_()
        self.check_motion.zero_()
        wp.launch(skin_kernels(m.real).scene_checks, len(self.check_ranges) * self.check_stride,
                  inputs=[self.check_first, self.check_last, m.mass, m.inertia, st.v, st.w, m.flags, st.u,
                          st.u_build, st.u_chunk, self.check_energy, self.check_motion, self.check_stride],
                  device=m.device, block_dim=BLOCK)
        return self.readback.queue([self.check_energy, self.check_motion])

    def give_checks(self, shared: list, ending: list) -> None:
        """After the batch's wait: each ending scene's share of :meth:`launch_checks`."""
        energy, motion = (ReadBack.host(b) for b in shared)
        for scene in ending:
            if scene.sim.ahead is None:       # dropped (a non-finite value): it reads its own
                continue
            k = scene.place
            scene.sim.readback.give(scene.sim.shared_checks(), [energy[k:k + 1].copy(), motion[2 * k:2 * k + 2].copy()])

    def check_finite(self) -> None:
        """After a launch: a non-finite value anywhere is traced to its scenes, whose own guard
        then stops them; the others are left alone."""
        status = self.readback.read(self.state.status)[0]      # pinned on CUDA, as a scene's own check
        if status[STATUS_NONFINITE] <= 0:
            return
        for scene in self.scenes:
            if not scene.active:
                continue
            v = scene.sim.state
            if not all(np.all(np.isfinite(getattr(v, k).numpy())) for k in ("u", "v", "w")):
                mark = v.status.numpy()
                mark[STATUS_NONFINITE] = 1.0
                v.status.assign(mark)
                scene.sim.drop_ahead()       # its check reads the mark
        status[STATUS_NONFINITE] = 0.0
        self.state.status.assign(status)

    def advance(self, scene: BatchScene) -> None:
        """Resumes a scene's runner after its chunk: its host check, and its next chunk or its end."""
        try:
            scene.left = next(scene.steps)
        except StopIteration as done:
            scene.summary = done.value
            self.hold(scene)
            if scene.on_end is not None:
                scene.on_end(scene)
        except Exception as err:      # noqa: BLE001 - one scene's failure must not stop its neighbours
            scene.error = err
            self.hold(scene)
            if scene.on_end is not None:
                scene.on_end(scene)

    def run(self, queue: list | None = None, on_start=None) -> list[BatchScene]:
        """Runs every scene to its end. ``queue``: more scenes (SceneSpec) that take the places of
        ended ones as they free up (:meth:`refill`), in order; ``on_start(scene, spec)`` is called
        for each before its first step (outputs). Returns every scene run, in the order they
        started."""
        stepping = self.stepping(queue, on_start)
        while True:
            try:
                next(stepping)
            except StopIteration as done:
                return done.value

    def stepping(self, queue: list | None = None, on_start=None):
        """:meth:`run` one launch at a time: a generator that yields after each launch and the
        host work after it, and returns what ``run`` returns. Batches that cannot share one
        (different kernels: dem_warp.apps.batch.batch_key) run side by side by taking turns
        (dem_warp.apps.job.run_scenes_batched), so the longest of them sets the wall time, not their sum."""
        queue = list(queue or [])
        started = list(self.scenes)
        for scene in self.scenes:
            if scene.active and scene.steps is None:
                scene.steps = scene.run.runner.steps()
                self.advance(scene)
        while True:
            # places freed since the last launch take queued scenes; a place no queued scene fits
            # now fits none later (the queue only shrinks), so it is looked at once
            while self.free and queue:
                i = self.free.pop(0)
                k = next((k for k, spec in enumerate(queue) if self.fits(i, spec)), None)
                if k is None:
                    continue
                spec = queue.pop(k)
                fresh = self.refill(i, spec)
                started.append(fresh)
                if on_start is not None:
                    on_start(fresh, spec)
                fresh.steps = fresh.run.runner.steps()
                self.advance(fresh)
            live = [s for s in self.scenes if s.active]
            if not live:
                if queue:
                    raise ValueError(f"{len(queue)} queued scene(s) fit no place of this batch: run them in "
                                     "another batch.")
                return started
            n = min(s.left for s in live)
            t0 = time.perf_counter()
            self.stepper.launch_steps(n)
            ending = [scene for scene in live if scene.left == n]
            t_ahead = time.perf_counter()
            if self.read_ahead:      # their checks' read-backs queued: the status read waits once for all
                shared = self.launch_checks()
                for scene in ending:
                    scene.sim.read_ahead(shared=True)
            t_ahead = time.perf_counter() - t_ahead
            self.check_finite()
            if self.read_ahead:
                self.give_checks(shared, ending)
            t1 = time.perf_counter()
            for scene in live:
                scene.left -= n
            for scene in ending:
                self.advance(scene)
                scene.sim.drop_ahead()
            tm = self.timing
            tm["launches"] += 1
            tm["steps"] += n
            tm["device_s"] += t1 - t0
            tm["ahead_s"] += t_ahead
            tm["host_s"] += time.perf_counter() - t1
            yield
