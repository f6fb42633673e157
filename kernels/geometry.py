"""Geometry of a pair (MODEL.md §1).

Links keep their reference branch vector d0 = G_b - G_a (computed in float64 when the link is
made, stored in the run's precision) and spheres keep their displacement u from the reference
position. The stretch u_n = D_ab - D_eq is then formed without subtracting two nearly equal
lengths:

    |d0 + du| - |d0| = (2 d0.du + du.du) / (|d0 + du| + |d0|)

so a strain of 1e-6 keeps about seven significant digits in float32 (fifteen in float64).
The functions are generic: they run in the precision of their arguments (kernels.precision).
"""
from typing import Any

import warp as wp


@wp.func
def stretch_at(d0: Any, d_eq: wp.Float, du: Any, dist: wp.Float):
    """u_n = D_ab - D_eq for current branch d = d0 + du of length dist (positive = separation)."""
    return (type(d_eq)(2.0) * wp.dot(d0, du) + wp.dot(du, du)) / (dist + d_eq)


@wp.func
def stretch(d0: Any, d_eq: wp.Float, du: Any, d: Any):
    """u_n = D_ab - D_eq for current branch d = d0 + du (positive = separation)."""
    return stretch_at(d0, d_eq, du, wp.length(d))


@wp.func
def arms_at(d: Any, dist: wp.Float, radius_a: wp.Float, radius_b: wp.Float):
    """Lever arms P_c - G_a and P_c - G_b, P_c = G_a + (R_a + (D - R_a - R_b)/2) n, for a
    branch d of length dist."""
    n = d / dist
    arm_a = (radius_a + type(dist)(0.5) * (dist - radius_a - radius_b)) * n
    return n, arm_a, arm_a - d


@wp.func
def contact_arms(d: Any, radius_a: wp.Float, radius_b: wp.Float):
    """Lever arms P_c - G_a and P_c - G_b, P_c = G_a + (R_a + (D - R_a - R_b)/2) n."""
    return arms_at(d, wp.length(d), radius_a, radius_b)


@wp.func
def relative_velocity(v_a: Any, w_a: Any, arm_a: Any, v_b: Any, w_b: Any, arm_b: Any):
    """Velocity of b relative to a at the contact point, rotations included (eq. 3.9)."""
    return (v_b + wp.cross(w_b, arm_b)) - (v_a + wp.cross(w_a, arm_a))


@wp.func
def step_geometry(d: Any, dv: Any, dt: wp.Float, radius_a: wp.Float, radius_b: wp.Float):
    """Normal of the previous step and the lever arms at mid-step.

    In leapfrog the relative velocity dv = v_b - v_a (at t - dt/2) carried the branch from
    d - dv dt to d. Rotational velocities are taken at the mid-step arms: with the arms of t the
    shear of a rigid rotation would grow by O(dtheta^2) per step; at mid-step it is O(dtheta^3).
    """
    n_old = wp.normalize(d - dv * dt)
    n_mid, mid_a, mid_b = contact_arms(d - type(dt)(0.5) * dt * dv, radius_a, radius_b)
    return n_old, mid_a, mid_b
