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
- one step of the batch is the link kernel, the contact kernel and the leapfrog over every
  sphere and link, with the walls of every walled scene packed in one set (:class:`PackedWalls`)
  and any other loading device launched per scene between them; each scene's runner is a
  generator of chunk lengths (:meth:`~dem_warp.loading.runner.Runner.steps`), and the batch launches
  up to the next chunk end of any scene, so every scene's host checks, records, rebuilds and
  phase changes fall on the steps they fall on alone.

On the CPU (one thread, the same summation order) a scene of a batch gives the curve it gives
alone, bit for bit; on CUDA within float32 round-off (atomics). A scene that diverges or fails is
reported and held (every kernel skips its spheres, links and contacts); its neighbours, which
share no link, contact or wall with it, go on. A scene that ends is held too: it costs a flag
test per sphere, link and contact in each step (about 3 % of a running scene on the CPU,
benchmarks/RESULTS.md) until a queued scene takes its place (:meth:`Batch.refill`).

What every scene of one batch must share, since the kernels take it once: the device, the
precision, the micro-macro constants, the law's readings and compaction law, damping,
rotations, contacts, their interaction radius, and work tracking (:func:`batch_key`).
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from dem_warp.kernels import recorded_launch
from dem_warp.kernels.constants import HELD, STATUS_NONFINITE, STATUS_SIZE
from dem_warp.kernels.diagnostics import BLOCK, reduction_threads
from dem_warp.core.model import Links, Model
from dem_warp.core.simulator import Simulator
from dem_warp.core.state import State

# Simulator options every scene of a batch must share (the kernels take them once)
SHARED = ("damping", "rotations", "contacts", "contact_interaction_radius", "compaction", "track_work", "law",
          "link_kernel")


def batch_key(model, solver: dict) -> tuple:
    """What scenes must have in common to share a batch (device, precision, micro-macro
    constants and the shared Simulator options); scenes with equal keys can be batched."""
    return (str(model.device), model.precision, model.micro_macro) + tuple(
        (k, repr(solver.get(k))) for k in SHARED)


def copy_model(model):
    """Another scene on the same model: its static arrays shared, its flags (which a loading
    device sets) its own. Copies made this way cost no memory until a batch packs them."""
    other = copy.copy(model)
    other.flags = wp.clone(model.flags)
    return other


# ---------------------------------------------------------------------------------------------
# the packed model and state

def _cat(arrays, dtype, device):
    return wp.array(np.concatenate([a.numpy() for a in arrays]), dtype=dtype, device=device)


def packed_model(models: list) -> tuple[Model, list[tuple[int, int]], list[tuple[int, int]]]:
    """One Model of the scenes' models end to end (each in its own frame), with the sphere and
    link ranges of each scene. Only what the step kernels read is packed; each scene's own
    Model stays for everything else (loading devices, measurement, outputs)."""
    first = models[0]
    dev, real, vec3 = first.device, first.real, first.vec3
    m = Model.__new__(Model)
    m.device, m.precision, m.real, m.vec3 = dev, first.precision, real, vec3
    m.micro_macro = first.micro_macro
    spheres, links, n, nl = [], [], 0, 0
    for s in models:
        spheres.append((n, n + s.n_spheres))
        links.append((nl, nl + s.links.count))
        n, nl = n + s.n_spheres, nl + s.links.count
    m.n_spheres = n
    m.radii = np.concatenate([s.radii for s in models])
    m.r_min, m.r_max = float(m.radii.min()), float(m.radii.max())
    m.materials = [mat for s in models for mat in s.materials]
    m.law_rows = [r for s in models for r in s.law_rows]
    for name in ("x0", "radius", "mass", "inertia", "inv_mass", "inv_inertia", "flags"):
        a = getattr(first, name)
        setattr(m, name, _cat([getattr(s, name) for s in models], a.dtype, dev))
    m.scene_base = wp.array(np.concatenate([np.full(s.n_spheres, lo, np.int32) for s, (lo, _) in zip(models, spheres)]),
                            dtype=wp.int32, device=dev)
    # phases and law rows are numbered per scene: offset them, and make the pair table block-diagonal
    phase, law, pair_blocks, phase0, row0 = [], [], [], 0, 0
    for s in models:
        phase.append(s.phase.numpy() + phase0)
        law.append(s.links.law.numpy() + row0)
        pair_blocks.append(s.pair_law.numpy().reshape(s.n_phases, s.n_phases) + row0)
        phase0 += s.n_phases
        row0 += len(s.law_rows)
    m.n_phases = phase0
    pair = np.zeros((phase0, phase0), np.int32)
    p0 = 0
    for block in pair_blocks:
        k = len(block)
        pair[p0:p0 + k, p0:p0 + k] = block
        p0 += k
    m.phase = wp.array(np.concatenate(phase).astype(np.int32), dtype=wp.int32, device=dev)
    m.pair_law = wp.array(pair.ravel(), dtype=wp.int32, device=dev)
    m.laws = _cat([s.laws for s in models], first.laws.dtype, dev)
    La = [s.links for s in models]
    a = np.concatenate([L.a.numpy() + lo for L, (lo, _) in zip(La, spheres)]).astype(np.int32)
    b = np.concatenate([L.b.numpy() + lo for L, (lo, _) in zip(La, spheres)]).astype(np.int32)
    csr = np.concatenate([L.first.numpy()[:-1] + l0 for L, (l0, _) in zip(La, links)] + [np.array([nl])])
    m.links = Links(a=wp.array(a, dtype=wp.int32, device=dev), b=wp.array(b, dtype=wp.int32, device=dev),
                    d0=_cat([L.d0 for L in La], vec3, dev), d_eq=_cat([L.d_eq for L in La], real, dev),
                    k_n=_cat([L.k_n for L in La], real, dev), k_s=_cat([L.k_s for L in La], real, dev),
                    s_int=_cat([L.s_int for L in La], real, dev),
                    law=wp.array(np.concatenate(law).astype(np.int32), dtype=wp.int32, device=dev),
                    first=wp.array(csr.astype(np.int32), dtype=wp.int32, device=dev))
    return m, spheres, links


class SceneState(State):
    """The State of one scene of a batch: every array a view (slice) of the batch's, except the
    status (the scene's own guard and contact-row overflow), and the placeholders of physics
    that is off. ``step`` and ``time`` are the scene's own."""

    SPHERE = ("u", "v", "w", "force", "torque", "contact_count", "u_build", "u_chunk", "dt", "clock")
    LINK = ("link_state", "link_shear", "link_u_max", "link_f_n", "link_broken_step")

    def __init__(self, batch: "Batch", spheres: tuple[int, int], links: tuple[int, int]):
        self.batch, self.spheres, self.links = batch, spheres, links
        whole = batch.state
        self.device = whole.device
        self.compaction, self.track_work = whole.compaction, whole.track_work
        self.status = wp.zeros(STATUS_SIZE, dtype=float, device=whole.device)
        self.step, self.time = 0, 0.0
        self.attach()

    def attach(self) -> None:
        """(Again) the views of the batch's arrays, after the batch's contact rows were widened."""
        whole = self.batch.state
        (s0, s1), (l0, l1) = self.spheres, self.links
        for k in self.SPHERE:
            setattr(self, k, getattr(whole, k)[s0:s1])
        for k in self.LINK:
            setattr(self, k, getattr(whole, k)[l0:l1])
        self.link_slip = whole.link_slip[l0:l1] if whole.compaction else wp.zeros(1, dtype=whole.link_slip.dtype,
                                                                                  device=self.device)
        for k in ("friction_work", "damping_work", "driver_work"):
            setattr(self, k, getattr(whole, k)[s0:s1] if whole.track_work else
                    wp.zeros(1, dtype=wp.float64, device=self.device))
        cap = whole.contact_capacity
        self.contact_capacity = cap
        self.contact_other = whole.contact_other[s0 * cap:s1 * cap]
        self.contact_shear = whole.contact_shear[s0 * cap:s1 * cap]

    def grow_contact_rows(self, capacity: int) -> None:
        """The rows of every scene share one width: the batch widens them all."""
        self.batch.widen_rows(capacity)


class PackedWalls:
    """The walls of every scene that has them (dem_warp.loading.devices.Walls, one shape), in one
    WallSet: one sphere-wall launch and one wall-update launch per step for the whole batch,
    instead of two per scene. Each scene's Walls keeps its host logic (control, servo targets,
    measurement, checkpoints) on views of these arrays."""

    def __init__(self, batch: "Batch"):
        from dem_warp.kernels.walls import WallSet, wall_kernels
        from dem_warp.loading.devices import FIELDS_F64, FIELDS_I32, Walls
        self.fields = FIELDS_F64 + FIELDS_I32
        m = batch.model
        dev = m.device
        self.groups: dict[int, int] = {}       # scene index -> group
        self.members: list[tuple] = []         # (scene index, Walls, first wall)
        shape = None
        for k, scene in enumerate(batch.scenes):
            walls = [load for load in scene.sim.loads if isinstance(load, Walls)]
            if len(walls) != 1 or (shape is not None and walls[0].shape != shape):
                continue
            shape = walls[0].shape
            self.groups[k] = len(self.members)
            self.members.append((k, walls[0], sum(w.n for _, w, _ in self.members)))
        self.count = len(self.members)
        if not self.count:
            return
        total = self.members[-1][2] + self.members[-1][1].n
        self.W = WallSet()
        for key in self.fields:
            first_walls = self.members[0][1]
            dtype = getattr(first_walls.W, key).dtype
            size = self.count if key == "radius" else total
            setattr(self.W, key, wp.zeros(size, dtype=dtype, device=dev))
        self.W.shape = self.members[0][1].W.shape
        self.first = wp.array(np.array([w0 for _, _, w0 in self.members] + [total], np.int32), dtype=wp.int32,
                              device=dev)
        self.dt_index = wp.array(np.array([batch.scenes[k].spheres[0] for k, _, _ in self.members], np.int32),
                                 dtype=wp.int32, device=dev)
        self.active = wp.array(np.ones(self.count, np.int32), dtype=wp.int32, device=dev)
        group = np.full(m.n_spheres, -1, np.int32)
        for g, (k, _, _) in enumerate(self.members):
            s0, s1 = batch.scenes[k].spheres
            group[s0:s1] = g
        self.group = wp.array(group, dtype=wp.int32, device=dev)
        self.wall_k = wp.zeros(m.n_spheres, dtype=m.real, device=dev)
        for g, (k, walls, _) in enumerate(self.members):
            self.adopt(g, batch.scenes[k], walls)
        self.kernels = wall_kernels(m.real, batched=True)

    def adopt(self, g: int, scene, walls) -> None:
        """Walls ``walls`` of ``scene`` move into group g: their values copied in, then viewed."""
        k, _, w0 = self.members[g]
        self.members[g] = (k, walls, w0)
        w1 = w0 + walls.n
        for key in self.fields:
            whole = getattr(self.W, key)
            view = whole[g:g + 1] if key == "radius" else whole[w0:w1]
            view.assign(getattr(walls.W, key).numpy())
            setattr(walls.W, key, view)
        s0, s1 = scene.spheres
        view = self.wall_k[s0:s1]
        view.assign(walls.wall_k.numpy())
        walls.wall_k = view

    def set_active(self, k: int, on: bool) -> None:
        g = self.groups.get(k)
        if g is not None:
            self.active[g:g + 1].fill_(1 if on else 0)

    def packed(self, load) -> bool:
        return any(load is walls for _, walls, _ in self.members)

    def force_commands(self, batch: "Batch") -> list:
        m, s = batch.model, batch.state
        return [recorded_launch(self.kernels.wall_contacts, m.n_spheres,
                                [self.W, m.x0, s.u, m.radius, self.wall_k, s.force, self.group, self.first, m.flags,
                                 self.active], m.device)] if self.count else []

    def update_commands(self, batch: "Batch") -> list:
        return [recorded_launch(self.kernels.update_walls, self.count,
                                [self.W, batch.state.dt, self.first, self.dt_index, self.active],
                                batch.model.device)] if self.count else []


class BatchStepper(Simulator):
    """The shared step of a batch: the link, contact and leapfrog kernels over every sphere and
    link of the packed model, the packed walls and any other loading device between them. It
    only steps; each scene's own Simulator does everything else (its __init__ is not run: the
    packed model has no contact rows or time step of its own)."""

    def __init__(self, batch: "Batch", model, state, like: Simulator, link_kernel: str):
        self.batch = batch
        self.model, self.state, self.device = model, state, model.device
        for k in ("rotations", "track_work", "compaction", "compaction_law", "law", "contacts", "contact_radius",
                  "damping", "D", "_np_real"):
            setattr(self, k, getattr(like, k))
        self.link_kernel = link_kernel
        self.use_graph = self.device.is_cuda
        self.loads, self.on_invalidate = [], None
        self._graphs, self._commands, self._pinned = {}, None, {}
        self.launches = 0
        self.shares = self._link_shares()

    def _load_commands(self, which: str) -> list:
        """The loading devices' launches: the packed walls once, every other device per running
        scene (a packed Walls' membrane among them)."""
        walls = self.batch.walls
        cmds = getattr(walls, which)(self.batch)
        for scene in self.batch.scenes:
            if not scene.active:
                continue
            for load in scene.sim.loads:
                if not walls.packed(load):
                    cmds += getattr(load, which)(scene.sim)
                elif which == "force_commands":
                    cmds += load.membrane_commands(scene.sim)
        return cmds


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
                diff = [a[0] if isinstance(a, tuple) else a for a, b in zip(key, keys[0]) if a != b]
                raise ValueError(f"scene {spec.name or k} cannot share a batch with scene {specs[0].name or 0}: "
                                 f"they differ in {diff} (the kernels take them once for the batch); run them in "
                                 "separate batches.")
        models = [s.model for s in specs]
        self.scene_models = list(models)
        self.model, spheres, links = packed_model(models)
        first = specs[0].options
        self.state = State(self.model, int(max(s.options.get("contact_capacity", 8) for s in specs)),
                           compaction=first.get("compaction") is not None, track_work=bool(first.get("track_work")))
        # the scenes' own models now see the batch's flags (glued platens set them) and its
        # static floats (one copy in memory)
        for model, (s0, s1) in zip(models, spheres):
            for name in ("x0", "radius", "mass", "inertia", "inv_mass", "inv_inertia", "flags"):
                setattr(model, name, getattr(self.model, name)[s0:s1])
        self.key = keys[0]
        # the host checks of the scenes whose chunks end together wait once for all (off: once
        # each, as alone; benchmarks/batch.py --read-ahead off)
        self.read_ahead = bool(read_ahead)
        self._free: list[int] = []          # places whose scene ended, in the order they ended
        self.scenes: list[BatchScene] = [self._scene(spec, sph, lk, k)
                                         for k, (spec, sph, lk) in enumerate(zip(specs, spheres, links))]
        self.walls = PackedWalls(self)
        kernel = first.get("link_kernel", "auto")
        if kernel == "auto":
            kernel = "per_link_gather" if self.model.device.is_cuda else "per_sphere"
        self.stepper = BatchStepper(self, self.model, self.state, self.scenes[0].sim, kernel)
        # where a run's wall time goes (benchmarks/batch.py --parts): launches with the packed
        # status read that waits for them (of which ahead_s: launching the ending scenes' check
        # reductions and queueing their copies), and the scenes' own host work between launches
        self.timing = {"launches": 0, "steps": 0, "device_s": 0.0, "ahead_s": 0.0, "host_s": 0.0}
        self._check_ranges = None           # the places' sphere ranges of _launch_checks' arrays

    def _scene(self, spec: SceneSpec, spheres, links, place: int) -> BatchScene:
        from dem_warp.loading.run import make_run
        opts = dict(spec.options)
        opts.pop("contact_capacity", None)
        scene = BatchScene(None, spheres, links, spec.name, place=place)
        view = SceneState(self, spheres, links)
        # the scene's own simulator steps nothing: the per-sphere kernel needs no shares
        scene.run = make_run(spec.model, spec.protocol, state=view, contact_capacity=view.contact_capacity,
                             use_graph=False, **{**opts, "link_kernel": "per_sphere"})
        scene.sim.on_invalidate = self.invalidate_graph
        return scene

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
        m, new = self.model, spec.model
        row0 = sum(len(s.law_rows) for s in self.scene_models[:index])
        for name in ("x0", "radius", "mass", "inertia", "inv_mass", "inv_inertia", "flags"):
            getattr(m, name)[s0:s1].assign(getattr(new, name).numpy())
            setattr(new, name, getattr(m, name)[s0:s1])
        for name in ("d0", "d_eq", "k_n", "k_s", "s_int"):
            getattr(m.links, name)[l0:l1].assign(getattr(new.links, name).numpy())
        rows = m.laws.numpy()
        rows[row0:row0 + len(new.law_rows)] = new.laws.numpy()
        m.laws.assign(rows)
        st = self.state
        for k in SceneState.SPHERE + ("contact_other", "contact_shear"):
            whole = getattr(st, k)
            per = whole.shape[0] // m.n_spheres
            whole[s0 * per:s1 * per].zero_()
        for k in SceneState.LINK + (("link_slip",) if st.compaction else ()):
            getattr(st, k)[l0:l1].zero_()
        if st.track_work:
            for k in ("friction_work", "damping_work", "driver_work"):
                getattr(st, k)[s0:s1].zero_()
        self.scene_models[index] = new
        scene = self._scene(spec, old.spheres, old.links, index)
        self.scenes[index] = scene
        g = self.walls.groups.get(index)
        if g is not None:       # walls like the place's join the packed ones; others launch their own
            from dem_warp.loading.devices import Walls
            walls = next((load for load in scene.sim.loads if isinstance(load, Walls)), None)
            like = self.walls.members[g][1]
            fits = walls is not None and walls.shape == like.shape and walls.n == like.n
            if fits:
                self.walls.adopt(g, scene, walls)
            self.walls.set_active(index, fits)
        self.invalidate_graph()
        return scene

    # the packed arrays -------------------------------------------------------------------------
    def widen_rows(self, capacity: int) -> None:
        """Every scene's contact rows to ``capacity`` slots (the packed rows are one array)."""
        if capacity <= self.state.contact_capacity:
            return
        self.state.grow_contact_rows(capacity)
        for scene in self.scenes:
            view = scene.sim.state
            view.attach()
            rows = scene.sim.contact_rows
            if rows is not None:
                rows._new_rows = rows._spare_rows()
        self.invalidate_graph()

    def invalidate_graph(self) -> None:
        if hasattr(self, "stepper"):
            self.stepper._graphs.clear()
            self.stepper._commands = None

    def hold(self, scene: BatchScene) -> None:
        """A scene that ended or failed: its spheres, links and contacts are skipped by every
        kernel from now on (flag HELD), so its state stays as it ended, and its loading device
        leaves the step."""
        s0, s1 = scene.spheres
        flags = self.model.flags[s0:s1]
        flags.assign(flags.numpy() | int(HELD))
        scene.active = False
        index = self.scenes.index(scene)
        self.walls.set_active(index, False)
        self._free.append(index)
        self.invalidate_graph()

    # the loop ----------------------------------------------------------------------------------
    def _launch_checks(self) -> list:
        """The kinetic energy and the skin test's motion of every place's scene in one launch
        (kernels.diagnostics scene_checks), their two copies queued: what each ending scene's
        host check would otherwise launch and copy on its own (Simulator.shared_checks)."""
        ranges = tuple(scene.spheres for scene in self.scenes)
        if self._check_ranges != ranges:      # the first launch, or places refilled with new ranges
            self._check_ranges = ranges
            first, last = (np.array(r, dtype=np.int32) for r in zip(*ranges))
            dev = self.model.device
            self._check_first, self._check_last = wp.array(first, device=dev), wp.array(last, device=dev)
            self._check_energy = wp.zeros(len(ranges), dtype=wp.float64, device=dev)
            self._check_motion = wp.zeros(2 * len(ranges), dtype=wp.float64, device=dev)
            self._check_stride = reduction_threads(int(np.max(last - first)), dev)
        m, st = self.model, self.state
        self._check_energy.zero_()
        self._check_motion.zero_()
        wp.launch(self.stepper.D.scene_checks, len(self._check_ranges) * self._check_stride,
                  inputs=[self._check_first, self._check_last, m.mass, m.inertia, st.v, st.w, m.flags, st.u,
                          st.u_build, st.u_chunk, self._check_energy, self._check_motion, self._check_stride],
                  device=m.device, block_dim=BLOCK)
        return self.stepper._queue([self._check_energy, self._check_motion])

    def _give_checks(self, shared: list, ending: list) -> None:
        """After the batch's wait: each ending scene's share of :meth:`_launch_checks`."""
        energy, motion = (Simulator._host(b) for b in shared)
        for scene in ending:
            if not scene.sim.ahead_pending:       # dropped (a non-finite value): it reads its own
                continue
            k = scene.place
            scene.sim.give_ahead([energy[k:k + 1].copy(), motion[2 * k:2 * k + 2].copy()])

    def _check_finite(self) -> None:
        """After a launch: a non-finite value anywhere is traced to its scenes, whose own guard
        then stops them; the others are left alone."""
        status = self.stepper._read(self.state.status)[0]      # pinned on CUDA, as a scene's own check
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

    def _advance(self, scene: BatchScene) -> None:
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
                self._advance(scene)
        while True:
            # places freed since the last launch take queued scenes; a place no queued scene fits
            # now fits none later (the queue only shrinks), so it is looked at once
            while self._free and queue:
                i = self._free.pop(0)
                k = next((k for k, spec in enumerate(queue) if self.fits(i, spec)), None)
                if k is None:
                    continue
                spec = queue.pop(k)
                fresh = self.refill(i, spec)
                started.append(fresh)
                if on_start is not None:
                    on_start(fresh, spec)
                fresh.steps = fresh.run.runner.steps()
                self._advance(fresh)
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
                shared = self._launch_checks()
                for scene in ending:
                    scene.sim.read_ahead(shared=True)
            t_ahead = time.perf_counter() - t_ahead
            self._check_finite()
            if self.read_ahead:
                self._give_checks(shared, ending)
            t1 = time.perf_counter()
            for scene in live:
                scene.left -= n
            for scene in ending:
                self._advance(scene)
                scene.sim.drop_ahead()
            tm = self.timing
            tm["launches"] += 1
            tm["steps"] += n
            tm["device_s"] += t1 - t0
            tm["ahead_s"] += t_ahead
            tm["host_s"] += time.perf_counter() - t1
            yield
