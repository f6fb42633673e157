"""The critical time step (MODEL.md §5, thesis eq. 3.11): for each sphere and each of its six
directions an equivalent stiffness K_eq summed from what carries load on it (unbroken links,
touching contacts, revived links while they touch, loading devices); dt_crit = min sqrt(m / K_eq)
(rotations: inertia over rotational stiffness)."""
from __future__ import annotations

import warp as wp

from dem_warp.kernels.diagnostics import diagnostic_kernels, reduction_launch


class CriticalTimeStep:
    """Estimates dt_crit for a :class:`~dem_warp.core.simulator.Simulator`'s configuration; its
    buffers are allocated once, since it runs after every contact rebuild."""

    def __init__(self, model):
        self.model = model
        self.device = model.device
        self.D = diagnostic_kernels(model.real)
        n = model.n_spheres
        self.k_t = wp.zeros(n, dtype=model.vec3, device=self.device)
        self.k_r = wp.zeros(n, dtype=model.vec3, device=self.device)
        self._out = wp.zeros(1, dtype=model.real, device=self.device)

    def __call__(self, sim) -> float:
        """min over spheres and directions of sqrt(m / K_eq); inf when nothing is stiff."""
        m, s, D = self.model, sim.state, self.D
        n = m.n_spheres
        k_t, k_r = self.k_t, self.k_r
        L = m.links
        factor = 1.0 if sim.compaction is None else sim.compaction.tangent_factor
        if L.count and sim.link_kernel == "per_link_gather":
            # a thread per link into the step's share buffers (rewritten by the next step), then a
            # gather that writes each sphere's sum: no atomics, so dt repeats bit for bit
            incoming_first, incoming, share_t, share_ra, share_rb = sim.shares
            wp.launch(D.link_stiffness_shares, L.count,
                      inputs=[L.a, L.b, L.d0, L.d_eq, L.k_n, L.k_s, s.link_state, m.radius, s.u, factor, share_t,
                              share_ra, share_rb], device=self.device)
            wp.launch(D.link_stiffness_gather, n, inputs=[L.first, incoming_first, incoming, share_t, share_ra,
                                                          share_rb, k_t, k_r], device=self.device)
        else:
            k_t.zero_()
            k_r.zero_()
            if L.count:
                wp.launch(D.link_stiffness, n, inputs=[L.first, L.b, L.d0, L.d_eq, L.k_n, L.k_s, s.link_state, m.radius,
                                                       s.u, factor, k_t, k_r], device=self.device)
        if sim.contacts:
            mm = m.micro_macro
            wp.launch(D.contact_stiffness, n,
                      inputs=[s.contact_capacity, s.contact_other, s.contact_count, m.x0, s.u, m.radius, m.phase,
                              m.n_phases, m.pair_law, m.laws, sim.contact_radius, mm.alpha, mm.beta, mm.gamma,
                              k_t, k_r], device=self.device)
        for load in sim.loads:
            load.add_stiffness(sim, k_t)
        self._out.fill_(1.0e30)
        reduction_launch(D.critical_time_step, n, [m.mass, m.inertia, k_t, k_r, self._out], self.device)
        value = float(self._out.numpy()[0])
        return value if value < 1.0e29 else float("inf")
