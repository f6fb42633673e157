"""The critical time step (thesis eq. 3.11) and dt with its history.

The time step (MODEL.md §5, thesis eq. 3.11): for each sphere and each of its six directions an
equivalent stiffness K_eq summed from what carries load on it (unbroken links, touching contacts,
revived links while they touch, loading devices); dt_crit = min sqrt(m / K_eq) (rotations:
inertia over rotational stiffness), and dt = p dt_crit or a fixed dt, with its history.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from dem_warp.kernels.contacts import contact_rows, pair_law
from dem_warp.kernels.precision import numpy_of
from dem_warp.kernels.reductions import reduction_launch
from dem_warp.kernels.time_step import time_step_kernels


class CriticalTimeStep:
    """Estimates dt_crit of a model's configuration; its buffers are allocated once, since it runs
    after every contact rebuild. ``k_t``, ``k_r``: each sphere's stiffness of the last estimate."""

    def __init__(self, model):
        self.model = model
        self.device = model.device
        self.kernels = time_step_kernels(model.real)
        n = model.n_spheres
        self.k_t = wp.zeros(n, dtype=model.vec3, device=self.device)
        self.k_r = wp.zeros(n, dtype=model.vec3, device=self.device)
        self.out = wp.zeros(1, dtype=model.real, device=self.device)

    def __call__(self, state, options, devices=(), shares=None) -> float:
        """min over spheres and directions of sqrt(m / K_eq) for ``state`` under ``options``
        (core.stepper.StepOptions) and ``devices``; inf when nothing is stiff. ``shares``: the
        stepper's gather buffers (kernels.links.LinkShares), scratch for the deterministic path."""
        m, s, K = self.model, state, self.kernels
        n = m.n_spheres
        k_t, k_r = self.k_t, self.k_r
        L = m.links
        factor = 1.0 if options.compaction is None else options.compaction.tangent_factor
        moments = options.moment_law
        rolling, twisting = (0.0, 0.0) if moments is None else (moments.rolling_stiffness, moments.twisting_stiffness)
        if L.count and options.link_kernel == "per_link_gather" and shares is not None:
            # a thread per link into the step's share buffers (rewritten by the next step), then a
            # gather that writes each sphere's sum: no atomics, so dt repeats bit for bit
            wp.launch(K.link_stiffness_shares, L.count,
                      inputs=[L.a, L.b, L.d0, L.d_eq, L.k_n, L.k_s, s.link_state, m.radius, s.u, factor, L.s_int,
                              rolling, twisting, shares.force, shares.torque_a, shares.torque_b], device=self.device)
            wp.launch(K.link_stiffness_gather, n, inputs=[L.first, shares.incoming_first, shares.incoming,
                                                          shares.force, shares.torque_a, shares.torque_b, k_t, k_r],
                      device=self.device)
        else:
            k_t.zero_()
            k_r.zero_()
            if L.count:
                wp.launch(K.link_stiffness, n, inputs=[L.first, L.b, L.d0, L.d_eq, L.k_n, L.k_s, s.link_state,
                                                       m.radius, s.u, factor, L.s_int, rolling, twisting, k_t, k_r],
                          device=self.device)
        if options.physics.contacts:
            wp.launch(K.contact_stiffness, n,
                      inputs=[contact_rows(s, m.real), pair_law(m, options.physics.contact_interaction_radius), m.x0,
                              s.u, k_t, k_r], device=self.device)
        for device in devices:
            device.add_stiffness(k_t)
        self.out.fill_(1.0e30)
        reduction_launch(K.critical_time_step, n, [m.mass, m.inertia, k_t, k_r, self.out], self.device)
        value = float(self.out.numpy()[0])
        return value if value < 1.0e29 else float("inf")


class TimeStep:
    """dt of the steps: ``safety_factor`` times the critical estimate, or ``fixed``; lowered (never
    raised) when a rebuild stiffens a sphere; ``history`` keeps (step, time, dt) of each change.
    dt lives on the device per sphere (``state.dt``: a batch's scenes step with their own)."""

    def __init__(self, state, real, safety_factor: float, fixed: float | None):
        self.state, self.safety_factor, self.fixed = state, float(safety_factor), fixed
        self.np_real = numpy_of(real)
        self.dt = 0.0
        self.critical = float("inf")
        self.history: list[tuple[int, float, float]] = []

    def follow(self, critical: float) -> None:
        """A new estimate taken as is (a start, a loading device added): dt = p times it, or the
        fixed dt."""
        self.critical = critical
        if self.fixed is None:
            self.set(self.safety_factor * critical)
        elif not self.history:
            self.set(float(self.fixed))

    def lower(self, critical: float) -> None:
        """A new estimate after a rebuild: dt lowered to p times it if that is smaller."""
        self.critical = critical
        if self.fixed is None and self.safety_factor * critical < self.dt:
            self.set(self.safety_factor * critical)

    def set(self, dt: float) -> None:
        """dt (s) for the steps from now on."""
        self.dt = float(dt)
        self.state.dt.fill_(self.np_real(self.dt))
        s, history = self.state, self.history
        if history and history[-1][0] == s.step:
            history.pop()
        if not history or history[-1][2] != self.dt:
            history.append((s.step, s.time, self.dt))

    def times_of(self, steps) -> np.ndarray:
        """The time (s) at the end of each of ``steps`` (step counts, as ``link_broken_step``),
        exact across time-step changes."""
        steps = np.asarray(steps, dtype=np.int64)
        start, t0, dt = (np.array(c) for c in zip(*self.history))
        i = np.clip(np.searchsorted(start, steps, side="left") - 1, 0, len(start) - 1)
        return t0[i] + (steps - start[i]) * dt[i]

    def state_dict(self) -> dict:
        return {"dt": self.dt, "dt_critical": self.critical, "dt_history": self.history}

    def load_state_dict(self, sc: dict) -> None:
        self.critical = float(sc["dt_critical"])
        self.set(float(sc["dt"]))
        if "dt_history" in sc:
            self.history = [(int(a), float(b), float(c)) for a, b, c in sc["dt_history"]]
