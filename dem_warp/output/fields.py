"""Mechanical fields of a state: the Love-Weber stress of each sphere, its invariants, the
coordination number, and the force of every link and contact (MODEL.md §6, "Fields").

The sums run on the device (kernels.stress, and the loading device's
``add_boundary_moments`` for the walls and the membrane); the host divides by the volumes and
takes the invariants. Compression positive, SI.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from dem_warp.kernels.constants import BROKEN, CONTACT, SOFTENING
from dem_warp.kernels.contacts import contact_rows, pair_law
from dem_warp.kernels.links import link_inputs
from dem_warp.kernels.stress import stress_kernels

# what each per-sphere field is (unit, meaning): the snapshots, the final state and the docs
SPHERE_FIELDS = {
    "stress": ("Pa", "Love-Weber stress tensor of the sphere, -1/V_i sum sym(arm (x) f), compression positive"),
    "mean_stress": ("Pa", "p = trace / 3, compression positive"),
    "von_mises": ("Pa", "q = sqrt(3/2 s:s) of the deviator s"),
    "principal_stress": ("Pa", "principal stresses, largest (most compressive) first"),
    "major_direction": ("1", "unit vector of the largest principal stress"),
    "coordination": ("1", "intact links and touching contacts of the sphere"),
}
# the state of a line of links.vtu (cell data ``state``)
LINE_STATES = {0: "cohesive", 1: "softening", 2: "contact (link broken, touching again)", 3: "contact"}
LINE_FIELDS = {
    "normal_force": ("N", "normal force, compression positive"),
    "shear_force": ("N", "magnitude of the shear force"),
    "state": ("1", "; ".join(f"{k} {v}" for k, v in LINE_STATES.items())),
    "link_type": ("1", "row of the link types (legend); -1 for contacts"),
}


@dataclass
class Fields:
    """The fields of one state, in the model's sphere order (device order) and link order."""
    moment: np.ndarray           # (N, 3, 3) sum of arm (x) f, N m (tension positive, as summed)
    coordination: np.ndarray     # (N,)
    volume: np.ndarray           # (N,) 4/3 pi R^3, m3
    link_force: np.ndarray       # (L, 3) force on the a end of every link, N (0 for broken links)
    link_normal: np.ndarray      # (L,) f_n, N, tension positive
    contacts: dict               # a, b (device rows), normal (f_n, N, tension positive), shear (N, 3)

    @property
    def stress(self) -> np.ndarray:
        """Love-Weber stress of each sphere (Pa, compression positive), symmetric."""
        m = 0.5 * (self.moment + np.swapaxes(self.moment, 1, 2))
        return -m / self.volume[:, None, None]

    def invariants(self) -> dict[str, np.ndarray]:
        """Mean stress, von Mises stress, principal stresses (largest first) and the major direction."""
        s = self.stress
        p = np.trace(s, axis1=1, axis2=2) / 3.0
        dev = s - p[:, None, None] * np.eye(3)
        q = np.sqrt(1.5 * np.einsum("nij,nij->n", dev, dev))
        values, vectors = np.linalg.eigh(s)
        return {"mean_stress": p, "von_mises": q, "principal_stress": values[:, ::-1],
                "major_direction": vectors[:, :, -1]}

    def per_sphere(self) -> dict[str, np.ndarray]:
        """Every field of ``SPHERE_FIELDS``, by device sphere."""
        return {"stress": self.stress, **self.invariants(), "coordination": self.coordination}

    def mean_stress_tensor(self, volume: float) -> np.ndarray:
        """sum_i V_i sigma_i / ``volume``: the specimen's stress by Love's identity (Pa,
        compression positive)."""
        m = self.moment.sum(axis=0)
        return -0.5 * (m + m.T) / volume


def compute_fields(sim, loading=None) -> Fields:
    """The fields of ``sim``'s current state (a Simulator), with the forces of ``loading`` (its
    loading device) on the boundary spheres."""
    model, state = sim.model, sim.state
    dev = model.device
    n = model.n_spheres
    moment = wp.zeros(n, dtype=wp.mat33d, device=dev)
    coordination = wp.zeros(n, dtype=wp.int32, device=dev)
    link_force = wp.zeros(max(model.links.count, 1), dtype=wp.vec3d, device=dev)
    link_moments, contact_moments = stress_kernels(model.real)
    if model.links.count:
        wp.launch(link_moments, n, inputs=[link_inputs(model, state), model.radius, state.u, moment, coordination,
                                           link_force], device=dev)
    cap = state.contact_capacity
    contact_normal = wp.zeros(max(n * cap, 1), dtype=model.real, device=dev)
    if cap:
        wp.launch(contact_moments, n, inputs=[contact_rows(state, model.real),
                                              pair_law(model, sim.options.physics.contact_interaction_radius), model.scene_base,
                                              model.flags, model.x0, state.u, moment, coordination, contact_normal],
                  device=dev)
    if loading is not None:
        loading.add_boundary_moments(moment)
    count = state.contact_count.numpy()
    used = np.arange(cap)[None, :] < count[:, None]
    fn = contact_normal.numpy()[:n * cap].reshape(n, cap) if cap else np.zeros((n, 0))
    touching = used & (fn != 0.0)
    a = np.nonzero(touching)[0]
    others = state.contact_other.numpy()[:n * cap].reshape(n, cap) if cap else np.zeros((n, 0), np.int32)
    base = model.scene_base.numpy()
    contacts = {"a": a, "b": base[a] + others[touching], "normal": fn[touching].astype(np.float64),
                "shear": state.contact_shear.numpy()[:n * cap].reshape(n, cap, 3)[touching].astype(np.float64)
                if cap else np.zeros((0, 3))}
    L = model.links.count
    return Fields(moment=moment.numpy(), coordination=coordination.numpy(),
                  volume=4.0 / 3.0 * np.pi * model.radii ** 3, link_force=link_force.numpy()[:L],
                  link_normal=state.link_f_n.numpy()[:L].astype(np.float64), contacts=contacts)


def line_table(model, state, fields: Fields) -> dict:
    """The intact links and touching contacts as lines between sphere centres (device rows
    ``a``, ``b``) with ``LINE_FIELDS`` (compression positive)."""
    link_state = state.link_state.numpy()
    keep = link_state != int(BROKEN)
    la, lb = model.link_pairs()
    fn = fields.link_normal[keep]
    # |F_s| from the force on a and f_n: F = f_n n - F_s with F_s normal to n
    shear = np.sqrt(np.maximum(np.einsum("ij,ij->i", fields.link_force[keep], fields.link_force[keep]) - fn ** 2, 0.0))
    codes = np.select([link_state[keep] == int(SOFTENING), link_state[keep] == int(CONTACT)], [1, 2], 0)
    c = fields.contacts
    return {"a": np.concatenate([la[keep], c["a"]]).astype(np.int64),
            "b": np.concatenate([lb[keep], c["b"]]).astype(np.int64),
            "normal_force": np.concatenate([-fn, -c["normal"]]),
            "shear_force": np.concatenate([shear, np.linalg.norm(c["shear"], axis=1)]),
            "state": np.concatenate([codes, np.full(len(c["a"]), 3)]).astype(np.int32),
            "link_type": np.concatenate([model.links.law.numpy()[keep], np.full(len(c["a"]), -1)]).astype(np.int32)}


# the final intact links and touching contacts in result.h5 (group ``links``, version 3)
LINK_COLUMNS = {
    "sphere_a": ("1", "specimen row of the a end"),
    "sphere_b": ("1", "specimen row of the b end"),
    **LINE_FIELDS,
}


def link_group(model, state, fields: Fields) -> dict[str, np.ndarray]:
    """:func:`line_table` with the ends as specimen rows (``LINK_COLUMNS``)."""
    table = line_table(model, state, fields)
    rows = np.asarray(getattr(model, "specimen_rows", model.order), dtype=np.int64)
    return {"sphere_a": rows[table.pop("a")], "sphere_b": rows[table.pop("b")], **table}
