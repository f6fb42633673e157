"""The time-varying state: sphere kinematics, link history and contact rows (SoA on the device)."""
from __future__ import annotations

import numpy as np
import warp as wp

from dem_warp.scene.params import Solver
from dem_warp.kernels.constants import STATUS_SIZE


def widened_rows(values: np.ndarray, old: int, capacity: int) -> np.ndarray:
    """Flat contact rows of ``old`` slots per sphere given ``capacity`` slots, the new ones empty."""
    n = len(values) // old
    wider = np.zeros((n, capacity) + values.shape[1:], dtype=values.dtype)
    wider[:, :old] = values.reshape((n, old) + values.shape[1:])
    return wider.reshape((n * capacity,) + values.shape[1:])


class State:
    ARRAYS = ("u", "v", "w", "force", "torque", "link_state", "link_shear", "link_u_max", "link_f_n", "link_slip",
              "contact_other", "contact_shear", "contact_count", "u_build", "u_chunk", "dt", "status",
              "friction_work", "damping_work", "driver_work", "link_broken_step", "clock", "link_moment")
    # arrays a checkpoint of an older version may lack: restored as zeros, the clock as ``step``
    ADDED = ("link_broken_step", "clock", "link_moment")

    """Everything that changes during a run. All arrays live on the model's device.

    Spheres: displacement ``u`` from the reference position (m), velocity ``v`` at the half
    step (m/s), angular velocity ``w`` (rad/s), ``force`` and ``torque`` of the last step.
    Links: ``link_state`` (kernels.constants), ``link_shear`` F_s (N, on b), ``link_u_max``
    the softening memory (largest stretch reached, m), ``link_f_n`` (N, tension positive) and
    ``link_broken_step``, the step at which the link broke (0 while it holds; MODEL.md §6,
    cracks). ``clock`` counts the steps on the device (it equals ``step``).
    Contacts: ``contact_capacity`` slots per sphere with partner, shear force and count.
    Floats are in the model's precision (``model.real``); the energy sums are float64.
    With ``compaction``, ``link_slip`` is the slip of each link's slider (m); with ``moment_law``,
    ``link_moment`` the moment of each link on its a end (N m, kernels.moment_law); with
    ``track_energy``, per-sphere float64 sums of the energy dissipated by sliding, removed by
    damping and done by the protocol on driven degrees of freedom.
    """

    # the arrays of a scene of a batch that are views of the batch's state (:meth:`view`)
    SPHERE = ("u", "v", "w", "force", "torque", "contact_count", "u_build", "u_chunk", "dt", "clock")
    LINK = ("link_state", "link_shear", "link_u_max", "link_f_n", "link_broken_step")
    WORK = ("friction_work", "damping_work", "driver_work")

    def __init__(self, model, contact_capacity: int = Solver.contact_capacity, *, compaction: bool = False,
                 track_energy: bool = False, moment_law: bool = False):
        if not (isinstance(contact_capacity, int) and contact_capacity >= 1):
            raise ValueError(f"contact_capacity = {contact_capacity} must be an integer >= 1.")
        dev = model.device
        real, vec3 = model.real, model.vec3
        n = model.n_spheres
        L = model.links.count
        self.device = dev
        self.u = wp.zeros(n, dtype=vec3, device=dev)
        self.v = wp.zeros(n, dtype=vec3, device=dev)
        self.w = wp.zeros(n, dtype=vec3, device=dev)
        self.force = wp.zeros(n, dtype=vec3, device=dev)
        self.torque = wp.zeros(n, dtype=vec3, device=dev)
        self.link_state = wp.zeros(L, dtype=wp.int32, device=dev)
        self.link_shear = wp.zeros(L, dtype=vec3, device=dev)
        self.link_u_max = wp.zeros(L, dtype=real, device=dev)
        self.link_f_n = wp.zeros(L, dtype=real, device=dev)
        self.link_broken_step = wp.zeros(L, dtype=wp.int32, device=dev)
        self.clock = wp.zeros(n, dtype=wp.int32, device=dev)    # per sphere, as dt: a batch's scenes count apart
        # physics a scene may switch off: a one-element placeholder when off (never read)
        self.compaction = compaction
        self.track_energy = track_energy
        self.link_slip = wp.zeros(L if compaction else 1, dtype=real, device=dev)
        self.moment_law = moment_law
        self.link_moment = wp.zeros(L if moment_law else 1, dtype=vec3, device=dev)
        work_n = n if track_energy else 1
        self.friction_work = wp.zeros(work_n, dtype=wp.float64, device=dev)   # J dissipated by sliding, per sphere
        self.damping_work = wp.zeros(work_n, dtype=wp.float64, device=dev)    # J removed by local damping
        self.driver_work = wp.zeros(work_n, dtype=wp.float64, device=dev)     # J done by the protocol on driven dofs
        self.contact_capacity = contact_capacity
        self.contact_other = wp.zeros(n * contact_capacity, dtype=wp.int32, device=dev)
        self.contact_shear = wp.zeros(n * contact_capacity, dtype=vec3, device=dev)
        self.contact_count = wp.zeros(n, dtype=wp.int32, device=dev)
        self.u_build = wp.zeros(n, dtype=vec3, device=dev)   # u at the last contact rebuild
        self.u_chunk = wp.zeros(n, dtype=vec3, device=dev)   # u at the start of the chunk
        self.status = wp.zeros(STATUS_SIZE, dtype=float, device=dev)
        self.dt = wp.zeros(n, dtype=real, device=dev)       # s, per sphere: a batch of scenes has one dt each
        self.step = 0
        self.time = 0.0
        self.whole = self.widen = None      # a view's (see :meth:`view`)

    @classmethod
    def view(cls, whole: "State", spheres: tuple[int, int], links: tuple[int, int], widen) -> "State":
        """The State of one scene of a batch (dem_warp.apps.batch): every array a view (slice) of
        ``whole``'s, except the status (the scene's own guard and contact-row overflow) and the
        placeholders of physics that is off; ``step`` and ``time`` its own. The rows of every scene
        share one width, so ``widen(capacity)`` (the batch's) widens them all."""
        view = cls.__new__(cls)
        view.whole, view.spheres, view.links, view.widen = whole, spheres, links, widen
        view.device = whole.device
        view.compaction, view.track_energy, view.moment_law = whole.compaction, whole.track_energy, whole.moment_law
        view.status = wp.zeros(STATUS_SIZE, dtype=float, device=whole.device)
        view.step, view.time = 0, 0.0
        view.attach()
        return view

    def attach(self) -> None:
        """(Again) a view's slices of the whole state, after its contact rows were widened."""
        whole = self.whole
        (s0, s1), (l0, l1) = self.spheres, self.links
        for k in self.SPHERE:
            setattr(self, k, getattr(whole, k)[s0:s1])
        for k in self.LINK:
            setattr(self, k, getattr(whole, k)[l0:l1])
        self.link_slip = whole.link_slip[l0:l1] if whole.compaction else wp.zeros(1, dtype=whole.link_slip.dtype,
                                                                                  device=self.device)
        self.link_moment = whole.link_moment[l0:l1] if whole.moment_law else \
            wp.zeros(1, dtype=whole.link_moment.dtype, device=self.device)
        for k in self.WORK:
            setattr(self, k, getattr(whole, k)[s0:s1] if whole.track_energy else
                    wp.zeros(1, dtype=wp.float64, device=self.device))
        cap = whole.contact_capacity
        self.contact_capacity = cap
        self.contact_other = whole.contact_other[s0 * cap:s1 * cap]
        self.contact_shear = whole.contact_shear[s0 * cap:s1 * cap]

    def grow_contact_rows(self, capacity: int) -> None:
        """Gives every contact row ``capacity`` slots, keeping what the rows hold (new arrays:
        launches recorded with the old ones must be recorded again)."""
        if self.whole is not None:
            self.widen(capacity)
            return
        old = self.contact_capacity
        if capacity <= old:
            return
        for name in ("contact_other", "contact_shear"):
            setattr(self, name, wp.array(widened_rows(getattr(self, name).numpy(), old, capacity),
                                         dtype=getattr(self, name).dtype, device=self.device))
        self.contact_capacity = capacity

    # views for users (float64 on the host) -----------------------------------------------------
    def positions(self, model) -> np.ndarray:
        """Current centres in m, float64: reference + displacement."""
        return model.centers + self.u.numpy().astype(np.float64)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array of the state, copied to the host (checkpoints, determinism checks)."""
        return {k: getattr(self, k).numpy().copy() for k in self.ARRAYS}

    def restore(self, arrays: dict) -> None:
        """Inverse of :meth:`arrays` (checkpoints): every array must match in shape, except the
        contact rows: the wider of the checkpoint's and the run's is kept (empty slots added)."""
        n = self.contact_count.shape[0]
        if n:
            saved = len(arrays["contact_other"]) // n
            self.grow_contact_rows(saved)
            if saved < self.contact_capacity:
                arrays = {**arrays, **{k: widened_rows(np.asarray(arrays[k]), saved, self.contact_capacity)
                                       for k in ("contact_other", "contact_shear")}}
        for k in self.ARRAYS:
            target = getattr(self, k)
            if k in self.ADDED and k not in arrays:
                target.zero_()
                continue
            value = np.asarray(arrays[k])
            if k in ("dt", "clock") and value.shape == (1,):     # a version with one value for all spheres
                value = np.full(target.shape, value[0], dtype=value.dtype)
            if value.shape != target.numpy().shape:
                raise ValueError(f"checkpoint array {k} has shape {value.shape}, the run needs {target.shape}.")
            target.assign(value)
