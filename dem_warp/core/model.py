"""The static model: spheres, links and the law table in structure-of-arrays form (MODEL.md §2-§5).

Precision (MODEL.md §1): sphere reference positions are kept in float64 on the host
(``Model.centers``) and, relative to ``Model.origin``, in the run's precision on the device
(``precision``: float32 by default, or float64); the time-varying displacement lives in
``State.u``. Each link stores its reference branch vector d0 = G_b - G_a, computed in float64,
so a link's stretch never subtracts two large positions (see kernels.geometry). Every device
array of floats of the model, the state and the kernels takes the run's precision.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp
from scipy.spatial import cKDTree

from dem_warp.core.linking import find_links
from dem_warp.core.memory import check_device_memory
from dem_warp.scene.materials import MORTAR, Material, MicroMacro, interface_law, law_table, validate_material
from dem_warp.scene.params import ModelOptions, Solver, options
from dem_warp.kernels.laws import interaction_law
from dem_warp.kernels.precision import numpy_of, real_of, vec3_of
from dem_warp.kernels.stiffness import micro_macro_kernel


def morton_order(centers: np.ndarray, bits: int = 10) -> np.ndarray:
    """Permutation that sorts points along a Z-order curve, so neighbours sit near in memory."""
    lo = centers.min(axis=0)
    span = np.maximum(centers.max(axis=0) - lo, 1e-300)
    q = np.minimum(((centers - lo) / span * (2 ** bits - 1)).astype(np.uint64), 2 ** bits - 1)
    code = np.zeros(len(centers), dtype=np.uint64)
    for bit in range(bits):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


def _check_inputs(centers: np.ndarray, radii: np.ndarray, phase: np.ndarray, n_materials: int) -> None:
    if centers.ndim != 2 or centers.shape[1] != 3:
        raise ValueError(f"centers must have shape (N, 3); got {centers.shape}.")
    if radii.shape != (centers.shape[0],):
        raise ValueError(f"radii must have shape ({centers.shape[0]},) to match centers; got {radii.shape}.")
    if phase.shape != radii.shape:
        raise ValueError(f"phase must have shape {radii.shape} to match radii; got {phase.shape}.")
    if len(radii) < 2:
        raise ValueError("a model needs at least two spheres.")
    if not np.all(np.isfinite(centers)):
        raise ValueError("centers contain non-finite values.")
    bad = np.flatnonzero(~(radii > 0.0) | ~np.isfinite(radii))
    if len(bad):
        raise ValueError(f"radius of sphere {bad[0]} is {radii[bad[0]]}: radii must be positive and finite "
                         f"({len(bad)} bad radii).")
    _, first, counts = np.unique(centers, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        i = int(first[np.argmax(counts > 1)])
        j = int(np.flatnonzero(np.all(centers == centers[i], axis=1))[1])
        raise ValueError(f"coincident sphere centres: spheres {i} and {j} are both at {centers[i].tolist()} m; "
                         "remove duplicate spheres from the specimen.")
    if phase.min() < 0 or phase.max() >= n_materials:
        raise ValueError(f"phase indices must be in [0, {n_materials - 1}] (one per material); "
                         f"got range [{phase.min()}, {phase.max()}].")


def _cat(arrays, dtype, device):
    return wp.array(np.concatenate([a.numpy() for a in arrays]), dtype=dtype, device=device)


@dataclass
class Links:
    """Link arrays on the device (SoA). State-dependent link arrays are in :class:`State`."""

    a: wp.array
    b: wp.array
    d0: wp.array        # reference branch vector G_b - G_a, m
    d_eq: wp.array      # D_eq, m
    k_n: wp.array       # N/m
    k_s: wp.array       # N/m
    s_int: wp.array     # m2
    law: wp.array       # row of the law table
    first: wp.array     # (N+1,) links of sphere a (as the a end) are first[a] .. first[a+1]-1

    @property
    def count(self) -> int:
        return self.a.shape[0]


def near_aggregate(points, centers, radii, aggregate, distance: float, candidates: int = 32) -> np.ndarray:
    """Whether each point lies within ``distance`` of an aggregate, the union of the spheres with
    ``aggregate >= 0``: the gap to a sphere is |x - c| - R, the least over the ``candidates``
    aggregate spheres whose centres are nearest (every sphere within distance + R_max of the point
    when fewer are)."""
    grains = np.flatnonzero(np.asarray(aggregate) >= 0)
    if not len(grains):
        return np.zeros(len(points), dtype=bool)
    k = min(candidates, len(grains))
    dist, idx = cKDTree(centers[grains]).query(points, k=k, distance_upper_bound=distance + radii[grains].max())
    dist, idx = dist.reshape(len(points), k), idx.reshape(len(points), k)
    gap = np.where(idx < len(grains), dist - radii[grains][np.minimum(idx, len(grains) - 1)], np.inf)
    return gap.min(axis=1) < distance


class Model:
    """Spheres, links and laws that do not change during a run.

    Build one with :meth:`from_spheres`. Sphere order on the device is Morton order;
    ``order[i]`` is the input index of device sphere i.
    """

    def __init__(self, *, centers, radii, phase, materials, micro_macro, link_set, compactness,
                 interface_factor, order, device, aggregate=None, precision: str = Solver.precision,
                 interface_zone: float = ModelOptions.interface_zone, phase_names=None):
        self.device = wp.get_device(device)
        self.precision = precision
        self.real = real = real_of(precision)
        self.vec3 = vec3 = vec3_of(real)
        fp = numpy_of(real)
        self.materials = list(materials)
        self.phase_names = list(phase_names) if phase_names is not None else [m.name for m in self.materials]
        self.micro_macro = micro_macro
        self.order = order
        self.centers = centers
        self.radii = radii
        self.phase_host = phase
        self.origin = 0.5 * (centers.min(axis=0) + centers.max(axis=0))
        self.compactness = compactness
        self.interaction_radius = link_set.interaction_radius
        self.links_per_sphere = link_set.links_per_sphere
        rows, pair = law_table(self.materials, interface_factor, self.phase_names)
        la, lb = link_set.a, link_set.b
        law = np.array(pair, dtype=np.int32)[phase[la], phase[lb]] if len(la) else np.zeros(0, np.int32)
        self.aggregate = aggregate

        def weak_first_phase(links, name):
            # the first phase's E, nu with its C0, T / interface_factor, for the links of ``links``
            if len(links):
                rows.append(interface_law(self.materials[0], self.materials[0], interface_factor).with_name(name))
                law[links] = len(rows) - 1
        if aggregate is not None and len(la):
            weak_first_phase(np.flatnonzero((aggregate[la] >= 0) & (aggregate[lb] >= 0)
                                            & (aggregate[la] != aggregate[lb])), "between aggregates")
            if interface_zone > 0.0:
                # a zone of fixed thickness instead of the one sphere layer the crossing links
                # make (docs/THESIS.md, "Resolution")
                mortar = np.flatnonzero((phase[la] == 0) & (phase[lb] == 0))
                mid = 0.5 * (centers[la[mortar]] + centers[lb[mortar]])
                weak_first_phase(mortar[near_aggregate(mid, centers, radii, aggregate, interface_zone)],
                                 "interface zone")
        for row in rows:
            validate_material(row, micro_macro)
        self.law_rows = rows
        n = len(radii)
        self.n_spheres = n
        self.r_min = float(radii.min())
        self.r_max = float(radii.max())
        dev = self.device
        volume = 4.0 / 3.0 * np.pi * radii ** 3
        rho = np.array([m.density for m in self.materials])[phase]
        mass = rho / compactness * volume
        inertia = 0.4 * mass * radii ** 2
        self.mass_host = mass
        self.x0 = wp.array((centers - self.origin).astype(fp), dtype=vec3, device=dev)
        self.radius = wp.array(radii.astype(fp), dtype=real, device=dev)
        self.mass = wp.array(mass.astype(fp), dtype=real, device=dev)
        self.inertia = wp.array(inertia.astype(fp), dtype=real, device=dev)
        self.inv_mass = wp.array((1.0 / mass).astype(fp), dtype=real, device=dev)
        self.inv_inertia = wp.array((1.0 / inertia).astype(fp), dtype=real, device=dev)
        self.phase = wp.array(phase.astype(np.int32), dtype=wp.int32, device=dev)
        self.flags = wp.zeros(n, dtype=wp.int32, device=dev)
        # index of the first sphere of each sphere's scene: contact rows hold partners relative to
        # it, so a batch of scenes (dem_warp.apps.batch) shares the contact kernel; 0 for one scene
        self.scene_base = wp.zeros(n, dtype=wp.int32, device=dev)
        self.n_phases = len(self.materials)
        self.pair_law = wp.array(np.array(pair, dtype=np.int32).ravel(), dtype=wp.int32, device=dev)
        InteractionLaw = interaction_law(real)
        laws = []
        for r in rows:
            s = InteractionLaw()
            s.young, s.poisson, s.cohesion = r.young, r.poisson, r.cohesion
            s.tensile_strength, s.softening = r.tensile_strength, r.softening
            s.tan_internal_friction = float(np.tan(np.radians(r.internal_friction_angle)))
            s.tan_contact_friction = float(np.tan(np.radians(r.contact_friction_angle)))
            laws.append(s)
        self.laws = wp.array(laws, dtype=InteractionLaw, device=dev)
        # links
        d0 = centers[lb] - centers[la]
        d_eq = np.linalg.norm(d0, axis=1)
        L = len(la)
        self.links = Links(
            a=wp.array(la, dtype=wp.int32, device=dev), b=wp.array(lb, dtype=wp.int32, device=dev),
            d0=wp.array(d0.astype(fp).reshape(-1, 3), dtype=vec3, device=dev),
            d_eq=wp.array(d_eq.astype(fp), dtype=real, device=dev),
            k_n=wp.zeros(L, dtype=real, device=dev), k_s=wp.zeros(L, dtype=real, device=dev),
            s_int=wp.zeros(L, dtype=real, device=dev), law=wp.array(law, dtype=wp.int32, device=dev),
            first=wp.array(np.searchsorted(la, np.arange(n + 1)).astype(np.int32), dtype=wp.int32, device=dev))
        self.assign_link_stiffness()
        # adjacency (CSR, both ends) so the contact search skips linked pairs
        ends = np.concatenate([la, lb])
        others = np.concatenate([lb, la])
        srt = np.lexsort((others, ends))
        offsets = np.zeros(n + 1, dtype=np.int32)
        np.add.at(offsets, ends + 1, 1)
        self.adj_offsets = wp.array(np.cumsum(offsets).astype(np.int32), dtype=wp.int32, device=dev)
        self.adj_other = wp.array(others[srt].astype(np.int32) if L else np.zeros(1, np.int32),
                                  dtype=wp.int32, device=dev)

    def assign_link_stiffness(self) -> None:
        """K_n, K_s, S_int of every link from the micro-macro relation (MODEL.md §4)."""
        if self.links.count == 0:
            return
        mm = self.micro_macro
        L = self.links
        wp.launch(micro_macro_kernel(self.real), L.count,
                  inputs=[L.a, L.b, L.d_eq, L.law, self.laws, self.radius, mm.alpha, mm.beta, mm.gamma,
                          L.k_n, L.k_s, L.s_int], device=self.device)

    @classmethod
    def from_spheres(cls, centers, radii, materials: list[Material] | tuple = (MORTAR,), phase=None, *,
                     model: ModelOptions | None = None, micro_macro: MicroMacro | None = None,
                     precision: str = Solver.precision, device: str = Solver.device, aggregate=None,
                     compactness: float | None = None, tolerance: float = 0.1, sort: bool = True,
                     phase_names=None, **keys) -> "Model":
        """Model of spheres (centres in m, radii in m) with links made at t = 0 (MODEL.md §3).

        ``model``: the [model] options (dem_warp.scene.params.ModelOptions: links per sphere, a fixed
        interaction radius lambda, the interface's factor and zone, the micro-macro constants);
        ``keys`` set any of its fields by name instead (``interaction_radius=None`` tunes lambda,
        as 0 does), and ``micro_macro`` the three constants at once. Lambda is searched so that the
        mean number of links per sphere is ``links_per_sphere`` within ``tolerance`` unless fixed.
        ``compactness`` c corrects masses (thesis eq. 3.12); by default it is the solid fraction of
        the spheres' bounding box. ``precision`` ('float32' or 'float64') is the type of every float
        array on the device (MODEL.md §1); ``device`` a Warp device, or 'auto' (the default: Warp's
        default device, CUDA where there is one; the tests set it to the CPU). With ``aggregate``, ``interface_zone`` (m) gives the interface law to
        the links of the first phase whose midpoint lies within that distance of an aggregate
        (MODEL.md §2); 0 keeps it to the links that cross a surface. ``phase_names`` name the
        phases (default: the materials' names) and the link types after them.
        """
        if keys.get("interaction_radius", 0.0) is None:
            keys["interaction_radius"] = 0.0
        if micro_macro is not None:
            keys.update(alpha=micro_macro.alpha, beta=micro_macro.beta, gamma=micro_macro.gamma)
        opts = options(ModelOptions, dict(vars(model or ModelOptions()), **keys))
        unknown = set(keys) - set(vars(opts))
        if unknown:
            raise TypeError(f"Model.from_spheres() got unknown options {sorted(unknown)}; the [model] options are "
                            f"{sorted(vars(opts))}.")
        micro_macro = MicroMacro(opts.alpha, opts.beta, opts.gamma)
        centers = np.ascontiguousarray(centers, dtype=np.float64)
        radii = np.ascontiguousarray(radii, dtype=np.float64)
        materials = list(materials)
        if not materials:
            raise ValueError("at least one material is needed.")
        phase = np.zeros(len(radii), dtype=np.int32) if phase is None else np.asarray(phase, dtype=np.int32)
        _check_inputs(centers, radii, phase, len(materials))
        for m in materials:
            validate_material(m, micro_macro)
        if compactness is None:
            extent = (centers + radii[:, None]).max(axis=0) - (centers - radii[:, None]).min(axis=0)
            compactness = float(np.sum(4.0 / 3.0 * np.pi * radii ** 3) / np.prod(extent))
        if not (0.0 < compactness <= 1.0):
            raise ValueError(f"compactness c = {compactness} must be in (0, 1].")
        real_of(precision)    # a bad name fails before any work
        dev = wp.get_device(None if device in (None, "auto") else device)
        check_device_memory(len(radii), dev, opts.links_per_sphere, precision=precision)
        order = morton_order(centers) if sort else np.arange(len(radii))
        centers, radii, phase = centers[order], radii[order], phase[order]
        if aggregate is not None:
            aggregate = np.asarray(aggregate, dtype=np.int64)
            if aggregate.shape != radii.shape:
                raise ValueError(f"aggregate must have shape {radii.shape} to match radii; got {aggregate.shape}.")
            aggregate = aggregate[order]
        x = wp.array((centers - 0.5 * (centers.min(0) + centers.max(0))).astype(np.float32), dtype=wp.vec3,
                     device=dev)
        r = wp.array(radii.astype(np.float32), dtype=float, device=dev)
        link_set = find_links(centers, radii, x, r, dev, opts.links_per_sphere, tolerance,
                              opts.interaction_radius or None)
        return cls(centers=centers, radii=radii, phase=phase, materials=materials, micro_macro=micro_macro,
                   link_set=link_set, compactness=compactness, interface_factor=opts.interface_factor, order=order,
                   device=dev, aggregate=aggregate, precision=precision, interface_zone=opts.interface_zone,
                   phase_names=phase_names)

    # batches ------------------------------------------------------------------------------------
    SPHERE_ARRAYS = ("x0", "radius", "mass", "inertia", "inv_mass", "inv_inertia", "flags")

    @classmethod
    def packed(cls, models: list) -> tuple["Model", list[tuple[int, int]], list[tuple[int, int]]]:
        """One Model of the scenes' models end to end (each in its own frame: positions relative to
        its own origin), with the sphere and link ranges of each scene (dem_warp.apps.batch). Only
        what the step kernels read is packed; each scene's own Model stays for everything else
        (loading devices, measurement, outputs)."""
        first = models[0]
        dev, real, vec3 = first.device, first.real, first.vec3
        m = cls.__new__(cls)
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
        for name in cls.SPHERE_ARRAYS:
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

    def view_spheres_of(self, packed: "Model", spheres: tuple[int, int]) -> None:
        """This model (a scene of a batch) reads its sphere arrays (floats and flags) from
        ``packed``'s, where its spheres lie (one copy in memory; glued platens set the flags)."""
        s0, s1 = spheres
        for name in self.SPHERE_ARRAYS:
            setattr(self, name, getattr(packed, name)[s0:s1])

    def place_into(self, packed: "Model", spheres: tuple[int, int], links: tuple[int, int], row0: int) -> None:
        """This model (a new scene of a batch, of the sphere, link and law-row counts of the place)
        copied into ``packed``'s place, then viewed there (:meth:`view_spheres_of`)."""
        s0, s1 = spheres
        l0, l1 = links
        for name in self.SPHERE_ARRAYS:
            getattr(packed, name)[s0:s1].assign(getattr(self, name).numpy())
        self.view_spheres_of(packed, spheres)
        for name in ("d0", "d_eq", "k_n", "k_s", "s_int"):
            getattr(packed.links, name)[l0:l1].assign(getattr(self.links, name).numpy())
        rows = packed.laws.numpy()
        rows[row0:row0 + len(self.law_rows)] = self.laws.numpy()
        packed.laws.assign(rows)

    # host-side views -------------------------------------------------------------------------
    def link_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        return self.links.a.numpy(), self.links.b.numpy()

    def summary(self) -> dict:
        return {"n_spheres": self.n_spheres, "n_links": self.links.count,
                "links_per_sphere": self.links_per_sphere, "interaction_radius": self.interaction_radius,
                "compactness": self.compactness, "r_min": self.r_min, "r_max": self.r_max,
                "device": str(self.device), "precision": self.precision}
