"""Stress, strain, damage and energy as the thesis measures them (MODEL.md §6).

Stresses come from the forces on the platens or walls over the current area. Axial strain
comes from the platens; lateral (radial) strain from least-squares fits of the displacements of
gauge spheres at mid-height, away from the faces and from the centre (thesis §3.1.7, fig. 19).
An axial gauge (the middle half of the height, away from the lateral faces) measures the axial
strain inside the specimen too: between walls the faces are softer than the bulk (one contact
per face sphere, fewer links), so the platen strain is larger than the gauge's.
Everything reported is compression positive; extension of a gauge is therefore negative strain.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from dem_warp.kernels.compaction import compaction_inputs
from dem_warp.kernels.contacts import contact_rows, pair_law
from dem_warp.kernels.energy import energy_kernels
from dem_warp.kernels.measurement import (GAUGE_AXIAL, GAUGE_RADIAL, GAUGE_SUMS, GAUGE_X, GAUGE_Y, broken_by_law,
                                          measurement_kernels)
from dem_warp.kernels.reductions import reduction_launch, sum_float64


def gauge_mask(model, shape: str = "box", inner: float = 0.25, band: float = 0.5, edge: float | None = None):
    """Gauge spheres: within the middle ``band`` of the height, and laterally between ``inner``
    of the half-width from the axis and ``edge`` (default 2 R_max) from the faces; the axial
    gauge: the same band of height, at least ``edge`` from every lateral face."""
    x = model.centers - model.origin
    r = model.radii
    lo = (x - r[:, None]).min(axis=0)
    hi = (x + r[:, None]).max(axis=0)
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    edge = 2.0 * model.r_max if edge is None else edge
    rel = x - mid
    mid_height = np.abs(rel[:, 2]) <= band * half[2]
    mask = np.zeros(model.n_spheres, dtype=np.int32)
    if shape == "cylinder":
        radius = float(np.max(np.hypot(rel[:, 0], rel[:, 1]) + r))
        rr = np.hypot(rel[:, 0], rel[:, 1])
        sel = mid_height & (rr >= inner * radius) & (rr <= radius - edge)
        mask[sel] |= int(GAUGE_RADIAL)
        mask[mid_height & (rr <= radius - edge)] |= int(GAUGE_AXIAL)
    else:
        for axis, bit in ((0, GAUGE_X), (1, GAUGE_Y)):
            other = 1 - axis
            sel = (mid_height & (np.abs(rel[:, axis]) >= inner * half[axis])
                   & (np.abs(rel[:, axis]) <= half[axis] - edge) & (np.abs(rel[:, other]) <= half[other] - edge))
            mask[sel] |= int(bit)
        inside = mid_height & (np.abs(rel[:, 0]) <= half[0] - edge) & (np.abs(rel[:, 1]) <= half[1] - edge)
        mask[inside] |= int(GAUGE_AXIAL)
    return mask


class Gauge:
    """Least-squares lateral and axial strains of gauge spheres, from one small reduction on the
    device."""

    def __init__(self, model, shape: str = "box", **kw):
        self.model = model
        self.shape = shape
        mask = gauge_mask(model, shape, **kw)
        if shape == "cylinder":
            need = [("radial", int(GAUGE_RADIAL))]
        else:
            need = [("x", int(GAUGE_X)), ("y", int(GAUGE_Y))]
        need.append(("axial", int(GAUGE_AXIAL)))
        for name, bit in need:
            if np.count_nonzero(mask & bit) < 4:
                raise ValueError(f"the {name} strain gauge has {np.count_nonzero(mask & bit)} spheres: the specimen "
                                 "is too small to measure lateral strain away from its faces and centre.")
        self.counts = {name: int(np.count_nonzero(mask & bit)) for name, bit in need}
        self.mask = wp.array(mask, dtype=wp.int32, device=model.device)
        self._out = wp.zeros(GAUGE_SUMS, dtype=wp.float64, device=model.device)

    def launch(self, u: wp.array) -> wp.array:
        """The gauges' sums of displacement ``u``, launched; the array they are summed into."""
        self._out.zero_()
        reduction_launch(measurement_kernels(self.model.real).gauge_sums, self.model.n_spheres,
                         [self.mask, self.model.x0, u, self._out], self.model.device)
        return self._out

    def extensions(self, u: wp.array, readback=None) -> dict[int, float]:
        """Fitted extension (positive when the gauge lengthens) per axis: {0: e_x, 1: e_y} or
        {3: e_r}, and {2: e_z} (axial) in both. With ``readback`` (core.readback.ReadBack), the
        sums it read ahead."""
        s = readback.fetch(self._out, launch=lambda: self.launch(u))[0] if readback is not None else \
            self.launch(u).numpy()

        def fit(cnt, sx, su, sxu, sxx):
            return (sxu - sx * su / cnt) / (sxx - sx * sx / cnt)
        axial = {2: float(fit(*s[17:22]))}
        if self.shape == "cylinder":
            n_r = s[10]
            cov = s[11] - (s[13] * s[15] + s[14] * s[16]) / n_r
            var = s[12] - (s[13] ** 2 + s[14] ** 2) / n_r
            return {3: float(cov / var), **axial}
        return {0: float(fit(*s[0:5])), 1: float(fit(*s[5:10])), **axial}


class Damage:
    """Broken-link fractions overall and per link type (law row); per sphere on request."""

    def __init__(self, model):
        self.model = model
        n = len(model.law_rows)
        self.names = [r.name for r in model.law_rows]
        self._broken = wp.zeros(n, dtype=wp.int32, device=model.device)
        self._total = wp.zeros(n, dtype=wp.int32, device=model.device)

    def launch(self, state) -> tuple[wp.array, wp.array]:
        """The broken and total links per law row, counted; the two arrays."""
        L = self.model.links
        self._broken.zero_()
        self._total.zero_()
        wp.launch(broken_by_law, L.count, inputs=[state.link_state, L.law, self._broken, self._total],
                  device=self.model.device)
        return self._broken, self._total

    def by_type(self, state, readback=None) -> tuple[float, dict[str, float]]:
        """Broken-link fraction overall and per law row; with ``readback``, the counts it read ahead."""
        L = self.model.links
        if L.count == 0:
            return 0.0, {}
        if readback is not None:
            b, t = readback.fetch(self._broken, self._total, launch=lambda: self.launch(state))
        else:
            b, t = (a.numpy() for a in self.launch(state))
        per = {name: float(b[k] / t[k]) for k, name in enumerate(self.names) if t[k] > 0}
        return float(b.sum() / max(t.sum(), 1)), per

    def per_sphere(self, state) -> np.ndarray:
        """Broken links over initial links of each sphere (input order of the device arrays)."""
        a, b = self.model.link_pairs()
        n = self.model.n_spheres
        broken = state.link_state.numpy() >= 2
        total = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
        nb = np.bincount(a, weights=broken, minlength=n) + np.bincount(b, weights=broken, minlength=n)
        return np.where(total > 0, nb / np.maximum(total, 1), 0.0)


class Measurement:
    """Samples the curve point of a run (stresses, strains, damage) and the energies (MODEL.md §6)
    of a simulator and its loading device."""

    def __init__(self, sim, loading, shape: str = "box", gauge: Gauge | None = None):
        self.sim = sim
        self.loading = loading
        self.shape = shape
        self.gauge = gauge if gauge is not None else Gauge(sim.model, shape)
        self.damage = Damage(sim.model)
        m = sim.model
        x = m.centers - m.origin
        r = m.radii
        self.extent0 = (x + r[:, None]).max(axis=0) - (x - r[:, None]).min(axis=0)
        self.radius0 = float(np.max(np.hypot(x[:, 0], x[:, 1]) + r)) if shape == "cylinder" else 0.0
        # links: elastic, softening, slider; contacts; loading devices; kinetic; damping, friction, driver
        self.energy_sums = wp.zeros(9, dtype=wp.float64, device=m.device)
        sim.record_reads.append(self.read_ahead)

    def read_ahead(self) -> None:
        """What :meth:`sample` reads from the device, launched and queued (Simulator.read_ahead:
        a scene of a batch waits once with the others)."""
        sim = self.sim
        sim.readback.queue_ahead(self.gauge.launch(sim.state.u))
        if sim.model.links.count:
            sim.readback.queue_ahead(*self.damage.launch(sim.state))
        self.loading.read_ahead()

    def sample(self) -> dict:
        sim, loading = self.sim, self.loading
        ext = self.gauge.extensions(sim.state.u, sim.readback)
        point = {"step": sim.state.step, "time": sim.state.time}
        if self.shape == "cylinder":
            lateral = {"lateral_strain": -ext[3]}
            area_factor = (1.0 + ext[3]) ** 2
            axial_area = np.pi * self.radius0 ** 2
        else:
            lateral = {"lateral_strain_x": -ext[0], "lateral_strain_y": -ext[1],
                       "lateral_strain": -0.5 * (ext[0] + ext[1])}
            area_factor = (1.0 + ext[0]) * (1.0 + ext[1])
            axial_area = self.extent0[0] * self.extent0[1]
        point.update(loading.measure(ext, axial_area * area_factor))
        point.update(lateral)
        point["gauge_axial_strain"] = -ext[2]
        if self.shape == "cylinder":
            point["volumetric_strain"] = point["axial_strain"] + 2.0 * point["lateral_strain"]
        else:
            point["volumetric_strain"] = point["axial_strain"] + point["lateral_strain_x"] + point["lateral_strain_y"]
        overall, per = self.damage.by_type(sim.state, sim.readback)
        point["broken_link_fraction"] = overall
        for name, value in per.items():
            point["broken_" + name.replace(" ", "_").replace("-", "_")] = value
        return point

    def energies(self) -> dict[str, float]:
        """Stored, kinetic and dissipated energies and the work done on the specimen (J), with the
        balance residual W_ext - (E_el + E_kin + D_damping + D_friction + D_softening + D_slider).

        The damping, friction and driver terms exist only when the run tracks work
        ([physics] track_energy). Every sum is launched into one float64 buffer and read with one
        synchronisation.
        """
        sim = self.sim
        m, s, o = sim.model, sim.state, sim.options
        dev = m.device
        buf = self.energy_sums
        buf.zero_()
        L = m.links
        K = energy_kernels(m.real)
        comp = o.compaction is not None
        if L.count:
            wp.launch(K.link_energies, L.count,
                      inputs=[L.a, L.b, L.d0, L.d_eq, L.k_n, L.k_s, L.s_int, L.law, m.laws, s.link_state, s.link_shear,
                              s.link_f_n, s.link_u_max, s.link_slip, int(comp), compaction_inputs(m.real, o.compaction),
                              s.u, buf[0:3]], device=dev)
        if o.physics.contacts:
            wp.launch(K.contact_energy, m.n_spheres,
                      inputs=[contact_rows(s, m.real), pair_law(m, o.physics.contact_interaction_radius), m.x0, s.u,
                              buf[3:4]], device=dev)
        self.loading.elastic_energy(buf[4:5])
        sim.launch_kinetic_energy(False, buf[5:6])
        tracked = o.physics.track_energy
        if tracked:
            for k, a in enumerate((s.damping_work, s.friction_work, s.driver_work)):
                reduction_launch(sum_float64, a.shape[0], [a, buf[6 + k:7 + k]], dev)
        e_links, d_soft, d_slider, e_contacts, e_walls, kinetic, damping, friction, driver = (
            float(x) for x in sim.readback.read(buf)[0])
        terms = {"elastic": e_links + e_contacts + e_walls, "kinetic": kinetic, "softening": d_soft, "slider": d_slider}
        w_walls = self.loading.external_work()
        if tracked:
            terms.update(damping=damping, friction=friction)
            external = w_walls + driver
            terms["external_work"] = external
            lost = terms["damping"] + terms["friction"] + d_soft + d_slider
            terms["residual"] = external - terms["elastic"] - terms["kinetic"] - lost
        return terms
