"""Geometry of a pair (MODEL.md §1).

Links keep their reference branch vector d0 = G_b - G_a (computed in float64 when the link is
made, stored in float32) and spheres keep their displacement u from the reference position.
The stretch u_n = D_ab - D_eq is then formed without subtracting two nearly equal lengths:

    |d0 + du| - |d0| = (2 d0.du + du.du) / (|d0 + du| + |d0|)

so a strain of 1e-6 keeps about seven significant digits in float32.
"""
import warp as wp


@wp.func
def stretch(d0: wp.vec3, d_eq: float, du: wp.vec3, d: wp.vec3):
    """u_n = D_ab - D_eq for current branch d = d0 + du (positive = separation)."""
    dist = wp.length(d)
    return (2.0 * wp.dot(d0, du) + wp.dot(du, du)) / (dist + d_eq)


@wp.func
def contact_arms(d: wp.vec3, radius_a: float, radius_b: float):
    """Lever arms P_c - G_a and P_c - G_b, P_c = G_a + (R_a + (D - R_a - R_b)/2) n."""
    dist = wp.length(d)
    n = d / dist
    arm_a = (radius_a + 0.5 * (dist - radius_a - radius_b)) * n
    return n, arm_a, arm_a - d


@wp.func
def relative_velocity(v_a: wp.vec3, w_a: wp.vec3, arm_a: wp.vec3,
                      v_b: wp.vec3, w_b: wp.vec3, arm_b: wp.vec3):
    """Velocity of b relative to a at the contact point, rotations included (eq. 3.9)."""
    return (v_b + wp.cross(w_b, arm_b)) - (v_a + wp.cross(w_a, arm_a))


@wp.func
def step_geometry(d: wp.vec3, dv: wp.vec3, dt: float, radius_a: float, radius_b: float):
    """Normal of the previous step and the lever arms at mid-step.

    In leapfrog the relative velocity dv = v_b - v_a (at t - dt/2) carried the branch from
    d - dv dt to d. Rotational velocities are taken at the mid-step arms: with the arms of t the
    shear of a rigid rotation would grow by O(dtheta^2) per step; at mid-step it is O(dtheta^3).
    """
    n_old = wp.normalize(d - dv * dt)
    n_mid, mid_a, mid_b = contact_arms(d - 0.5 * dt * dv, radius_a, radius_b)
    return n_old, mid_a, mid_b
