"""Verlet contact rows: rebuilds, widening, the skin test.

Verlet contact rows between unlinked spheres (MODEL.md §3): the rebuild with a hash grid,
rows widened when a sphere needs more slots, and the skin test after each chunk that decides
when to rebuild, with its affine fit (README "Design decisions", Contacts).
"""
from __future__ import annotations

import numpy as np
import warp as wp

from dem_warp.core.guard import ContactCapacityError
from dem_warp.kernels.constants import STATUS_CONTACT_OVERFLOW
from dem_warp.kernels.contacts import search_kernels
from dem_warp.kernels.reductions import reduction_launch
from dem_warp.kernels.skin import skin_kernels
from dem_warp.core.linking import grid_dims
from dem_warp.core.memory import check_row_memory


class ContactRows:
    """Rows of contact candidates of every sphere (partners b > a within lambda_c (R_a + R_b) +
    skin), kept in the :class:`~dem_warp.core.state.State`.

    ``rebuild()`` searches them again, ``reductions()`` and ``check(host, steps)`` are the skin
    test after a chunk (it sets ``need_rebuild``), ``state_dict()`` is what a checkpoint keeps.
    ``on_widen`` is called when the rows get new arrays (recorded launches must be made again).
    """

    def __init__(self, model, state, *, contact_radius: float, skin: float, max_capacity: int, on_widen):
        self.model, self.state = model, state
        self.device = model.device
        self.contact_radius = contact_radius
        self.skin = skin                      # m
        self.max_capacity = int(max_capacity)
        self.on_widen = on_widen
        self.kernels = skin_kernels(model.real)
        n = model.n_spheres
        dims = grid_dims(n)
        self.grid = wp.HashGrid(dims, dims, dims, device=self.device)
        # float32 positions for the hash grid (its only type), rebuilt with the rows
        self.x = wp.zeros(n, dtype=wp.vec3f, device=self.device)
        self.rebuilds = 0
        self.need_rebuild = True
        # second set of rows for rebuilds, allocated once
        self.spare = self.spare_rows()
        # max |u - u_build|, max |u - u_chunk|: the skin test's read-back (a batch's shared checks fill it)
        self.motion = wp.zeros(2, dtype=wp.float64, device=self.device)
        self._moments = wp.zeros(24, dtype=wp.float64, device=self.device)
        self._nonaffine = wp.zeros(1, dtype=wp.float64, device=self.device)
        self._last_fit = (0, 0.0)    # (step, value) of the last affine skin measure
        self._fit_used = False         # the last check fitted: sum the moments with its first read-back

    def spare_rows(self) -> tuple:
        """A second set of rows, for the rebuilds (made again when the state's rows are widened)."""
        s = self.state
        return wp.zeros_like(s.contact_other), wp.zeros_like(s.contact_shear), wp.zeros_like(s.contact_count)

    # rebuilds ----------------------------------------------------------------------------------
    def rebuild(self) -> None:
        """Search the rows again, carrying the shear of pairs that stay; widen them (and search
        again) when a sphere needs more slots than they have."""
        m, s = self.model, self.state
        n = m.n_spheres
        current_positions, build_contact_rows = search_kernels(m.real)
        wp.launch(current_positions, n, inputs=[m.x0, s.u, self.x], device=self.device)
        reach = self.contact_radius * 2.0 * m.r_max + self.skin
        self.grid.build(self.x, reach)
        cap = s.contact_capacity
        if self.spare[0].shape != s.contact_other.shape:     # the rows were widened by a restore or a batch
            self.widen(cap)
        new_other, new_shear, new_count = self.spare
        wp.launch(build_contact_rows, n,
                  inputs=[self.grid.id, self.x, m.radius, m.r_max, self.contact_radius, self.skin, m.adj_offsets,
                          m.adj_other, cap, s.contact_other, s.contact_shear, s.contact_count, new_other, new_shear,
                          new_count, s.status], device=self.device)
        status = s.status.numpy()
        needed = int(status[STATUS_CONTACT_OVERFLOW])
        if needed > 0:
            if needed > self.max_capacity:
                raise ContactCapacityError(
                    f"a sphere has {needed} contact candidates but contact_capacity is {cap} and the rows widen "
                    f"to max_contact_capacity = {self.max_capacity} at most; rerun with contact_capacity "
                    f">= {int(needed * 1.25) + 1} (nothing was dropped: the run stopped at step {s.step}).")
            status[STATUS_CONTACT_OVERFLOW] = 0.0
            s.status.assign(status)
            self.widen(min(self.max_capacity, int(needed * 1.25) + 1))
            self.rebuild()
            return
        # copy (not swap) so a captured graph keeps pointing at the same arrays
        wp.copy(s.contact_other, new_other)
        wp.copy(s.contact_shear, new_shear)
        wp.copy(s.contact_count, new_count)
        wp.copy(s.u_build, s.u)
        self._last_fit = (s.step, 0.0)
        self.rebuilds += 1
        self.need_rebuild = False

    def widen(self, capacity: int) -> None:
        """More slots in every row; the recorded step refers to the old arrays."""
        s = self.state
        if capacity > s.contact_capacity:
            check_row_memory(self.model.n_spheres, s.contact_capacity, capacity, self.model.precision, self.device)
        s.grow_contact_rows(capacity)     # nothing to do when a restore has widened them already
        self.spare = self.spare_rows()
        self.on_widen()

    def restored(self) -> None:
        """After the state's arrays were replaced (a checkpoint): the positions of the last
        rebuild, which the skin test fits against, follow u_build again."""
        current_positions, _ = search_kernels(self.model.real)
        wp.launch(current_positions, self.model.n_spheres, inputs=[self.model.x0, self.state.u_build, self.x],
                  device=self.device)

    # the skin test -----------------------------------------------------------------------------
    def reductions(self, motion: bool = True) -> list:
        """Launches the reductions of the skin test; the arrays to read back after the chunk.
        ``motion=False``: the motion's (``motion``) is a batch's, for all its scenes at once."""
        s = self.state
        if motion:
            self.motion.zero_()
            reduction_launch(self.kernels.max_displacements, self.model.n_spheres,
                             [s.u, s.u_build, s.u_chunk, self.motion], self.device)
        if self._fit_used:
            self._launch_moments()
            return [self.motion, self._moments]
        return [self.motion]

    def check(self, host: list, steps: int, read) -> float:
        """The skin test on the read-back of :meth:`reductions` (``read`` reads more device
        arrays when a fit needs them): sets ``need_rebuild`` and returns this chunk's motion
        against the skin, which the simulator's chunk length follows."""
        s = self.state
        fit_now = self._fit_used
        since_build, this_chunk = (float(x) for x in host[0])
        motion, growth = since_build, this_chunk
        self._fit_used = since_build + 1.5 * this_chunk > 0.5 * self.skin or this_chunk > 0.25 * self.skin
        if self._fit_used:
            # the plain test fails: most of a fast load's motion is affine, and an affine
            # field closes a gap by at most |A| times the pair's distance, so bound what the
            # fitted field leaves (its growth per chunk from the last fit)
            fitted = self.affine_skin_measure(host[1] if fit_now else None, read)
            fit_step, fit_value = self._last_fit
            fitted_growth = max(fitted - fit_value, 0.0) * steps / max(s.step - fit_step, steps)
            self._last_fit = (s.step, fitted)
            if fitted + 1.5 * fitted_growth < since_build + 1.5 * this_chunk:
                motion, growth = fitted, fitted_growth
        # rebuild while even a chunk 1.5x faster than this one keeps every pair within the skin
        if motion + 1.5 * growth > 0.5 * self.skin:
            self.need_rebuild = True
        return growth

    def affine_skin_measure(self, moments: np.ndarray | None = None, read=None) -> float:
        """A bound on half the closing of any gap since the last rebuild, as max |u - u_build| is.

        With u - u_build = A x + shift + r (x the positions at the rebuild, A and shift a
        least-squares fit), a pair at distance D closes by at most |A| D + 2 max |r|. A pair
        outside the rows had D > lambda_c (R_a + R_b) + skin, so none is missed while
        max |r| + |A| (skin / 2 + lambda_c R_max) < skin / 2 (|A| in the Frobenius norm).
        """
        m, s = self.model, self.state
        n = m.n_spheres
        read = read or (lambda *arrays: [a.numpy() for a in arrays])
        if moments is None:        # not summed with the check's first read-back
            self._launch_moments()
            moments = read(self._moments)[0]
        v = moments
        mean_y, mean_d = v[0:3] / n, v[12:15] / n
        spread = v[3:12].reshape(3, 3) / n - np.outer(mean_y, mean_y)
        if n < 4 or not np.all(np.isfinite(v)) or np.linalg.cond(spread) > 1e8:
            return float("inf")      # a flat or tiny assembly: no fit
        A = np.linalg.solve(spread, v[15:24].reshape(3, 3) / n - np.outer(mean_y, mean_d)).T
        shift = mean_d - A @ mean_y
        self._nonaffine.zero_()
        reduction_launch(self.kernels.nonaffine_motion, n,
                         [self.x, s.u, s.u_build, wp.mat33d(*A.ravel()), wp.vec3d(*shift), self._nonaffine],
                         self.device)
        residual = float(read(self._nonaffine)[0][0])
        return residual + float(np.linalg.norm(A)) * (0.5 * self.skin + self.contact_radius * m.r_max)

    def _launch_moments(self) -> None:
        s = self.state
        self._moments.zero_()
        reduction_launch(self.kernels.motion_moments, self.model.n_spheres, [self.x, s.u, s.u_build, self._moments],
                         self.device)

    # checkpoints -------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"rebuilds": self.rebuilds, "need_rebuild": self.need_rebuild, "last_fit": list(self._last_fit)}

    def load_state_dict(self, d: dict) -> None:
        self.rebuilds = int(d["rebuilds"])
        self.need_rebuild = bool(d["need_rebuild"])
        step, value = d["last_fit"]
        self._last_fit = (int(step), float(value))
        self.restored()
