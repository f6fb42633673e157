"""Explicit 6-DOF motion (MODEL.md §5).

Leapfrog, the kick-drift form of velocity Verlet: velocities live at half steps,
v(t + dt/2) = v(t - dt/2) + dt F(t)/m, then u(t + dt) = u(t) + dt v(t + dt/2). Second order,
symplectic, and the shear increment K_s dt V_s uses exactly the mid-step velocity that moved
the spheres from t - dt to t. Cundall's local non-viscous damping removes damping |F| per
component against the sign of the velocity (predicted at t).
"""
import functools
from typing import Any

import warp as wp

from . import kernel
from .constants import DRIVEN_ROT, DRIVEN_X, HELD, STATUS_NONFINITE
from .precision import vec3_of


@wp.func
def sign_or_zero(x: wp.Float):
    if x > type(x)(0.0):
        return type(x)(1.0)
    if x < type(x)(0.0):
        return type(x)(-1.0)
    return type(x)(0.0)


@wp.func
def damped_kick(v: Any, f: Any, inv_m: wp.Float, damping: wp.Float, dt: wp.Float, driven_mask: int):
    """v + dt (F - damping |F| sign(v)) / m for every component not driven (bits 0-2)."""
    out = v
    for k in range(3):
        if (driven_mask & (DRIVEN_X << k)) == 0:
            fk = f[k]
            predicted = v[k] + type(dt)(0.5) * dt * fk * inv_m
            fk = fk - damping * wp.abs(fk) * sign_or_zero(predicted)
            out[k] = v[k] + dt * fk * inv_m
    return out


@functools.cache
def leapfrog_kernel(track_energy: bool = False, real=wp.float32):
    """The leapfrog update in precision ``real``; ``track_energy`` (compile-time) also sums per
    sphere the energy the local damping removes and the work the protocol does on driven
    degrees of freedom."""
    vec3 = vec3_of(real)

    @wp.func
    def damped_kick_work(v: vec3, f: vec3, inv_m: real, damping: real, dt: real, driven_mask: int):
        """Like damped_kick; also returns (damping dissipation, work of the driver) of the step."""
        out = v
        dissipated = real(0.0)
        driver = real(0.0)
        for k in range(3):
            fk = f[k]
            if (driven_mask & (DRIVEN_X << k)) == 0:
                predicted = v[k] + real(0.5) * dt * fk * inv_m
                damp = damping * wp.abs(fk) * sign_or_zero(predicted)
                out[k] = v[k] + dt * (fk - damp) * inv_m
                dissipated += damp * real(0.5) * (v[k] + out[k]) * dt
            else:
                driver -= fk * v[k] * dt   # the driver holds the velocity against the specimen's force
        return out, dissipated, driver

    @kernel(module="unique")
    def leapfrog(
        flags: wp.array(dtype=wp.int32), inv_mass: wp.array(dtype=real), inv_inertia: wp.array(dtype=real),
        force: wp.array(dtype=vec3), torque: wp.array(dtype=vec3), damping: real,
        dt_value: wp.array(dtype=real), rotations: int,
        u: wp.array(dtype=vec3), v: wp.array(dtype=vec3), w: wp.array(dtype=vec3),
        status: wp.array(dtype=float), damping_work: wp.array(dtype=wp.float64),
        driver_work: wp.array(dtype=wp.float64), clock: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        mask = flags[i]
        if (mask & HELD) != 0:
            return
        clock[i] = clock[i] + 1     # the step count the link laws stamp on a rupture (read in the next launch)
        dt = dt_value[i]
        lost = real(0.0)
        driven = real(0.0)
        vi = v[i]
        if wp.static(track_energy):
            vi, lost, driven = damped_kick_work(v[i], force[i], inv_mass[i], damping, dt, mask)
        else:
            vi = damped_kick(v[i], force[i], inv_mass[i], damping, dt, mask)
        ui = u[i] + dt * vi
        v[i] = vi
        u[i] = ui
        ok = wp.isfinite(ui) and wp.isfinite(vi)
        if rotations != 0:
            if (mask & DRIVEN_ROT) == 0:
                wi = w[i]
                if wp.static(track_energy):
                    wi, lost_r, unused = damped_kick_work(w[i], torque[i], inv_inertia[i], damping, dt, 0)
                    lost += lost_r
                else:
                    wi = damped_kick(w[i], torque[i], inv_inertia[i], damping, dt, 0)
                w[i] = wi
                ok = ok and wp.isfinite(wi)
            else:
                if wp.static(track_energy):
                    driven -= wp.dot(torque[i], w[i]) * dt
        if wp.static(track_energy):
            damping_work[i] = damping_work[i] + wp.float64(lost)
            driver_work[i] = driver_work[i] + wp.float64(driven)
        if not ok:
            wp.atomic_max(status, STATUS_NONFINITE, 1.0)

    return leapfrog
