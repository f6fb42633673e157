"""Device memory per sphere and link, and refusals before allocation.

Device memory: what a run needs per sphere and per link, and the refusals, before any
allocation, of what the GPU's free memory cannot hold (a specimen, the gathered link kernel's
shares, widened contact rows).
"""
from __future__ import annotations

import warp as wp

from dem_warp.scene.params import ModelOptions, Solver


def share_bytes_per_link(link_kernel: str, precision: str = "float32") -> int:
    """Device memory per link of a gathered link kernel's shares: force and torque at b, the
    torque at a for 'per_link_gather', and the link's place in the CSR of b ends; 0 otherwise."""
    vectors = {"gather": 2, "per_link_gather": 3}.get(link_kernel, 0)
    return vectors * 3 * (8 if precision == "float64" else 4) + 4 if vectors else 0


def device_bytes_per_sphere(links_per_sphere: float = ModelOptions.links_per_sphere,
                            contact_capacity: int = Solver.contact_capacity, precision: str = Solver.precision,
                            link_kernel: str = Solver.link_kernel) -> float:
    """Device memory of one sphere in a run, B: Model, State, contact rows (two sets), the
    hash grid and the links (links_per_sphere / 2 per sphere, both ends in the adjacency), with
    the shares of a gathered link kernel ('auto': the one CUDA runs, per_link_gather).
    A float64 run doubles every float array (the hash grid keeps float32 positions)."""
    f = 2 if precision == "float64" else 1
    shares = share_bytes_per_link("per_link_gather" if link_kernel == "auto" else link_kernel, precision)
    sphere = 24 * f + 20 + 4 + 4                    # x0, radius, masses, inertias; phase, flags, offsets; scene base
    state = (60 + 24 + 4) * f + 4 + 4 + (4 + 12 * f) * contact_capacity     # u v w force torque, u_build u_chunk,
    #                                                                  dt; count, clock; rows
    search = 12 + 8 + 4 + (4 + 12 * f) * contact_capacity            # positions, grid, rebuild rows
    link = (28 + 24) * f + 12 + 4 + 8 + shares       # static, history (floats; ids, state, break step), adjacency
    return sphere + state + search + link * links_per_sphere / 2.0


def check_device_memory(n: int, device, links_per_sphere: float = ModelOptions.links_per_sphere,
                        contact_capacity: int = Solver.contact_capacity, precision: str = Solver.precision) -> None:
    """Refuses, before any allocation, a specimen that cannot fit in the GPU's free memory."""
    dev = device if hasattr(device, "is_cuda") else wp.get_device(device)   # a device, or its name
    if not dev.is_cuda:
        return
    per_sphere = device_bytes_per_sphere(links_per_sphere, contact_capacity, precision)
    need = 1.25 * n * per_sphere   # + link search buffers
    free = free_bytes(dev)
    if need > free:
        raise MemoryError(
            f"{n:,} spheres need about {need / 2**30:.1f} GiB on {dev.alias} ({per_sphere:.0f} B per sphere in "
            f"{precision} with {links_per_sphere:g} links per sphere and {contact_capacity} contact slots, plus 25 % "
            f"for the link search); {free / 2**30:.1f} GiB are free of {dev.total_memory / 2**30:.1f} GiB. Use fewer spheres, "
            f"a smaller contact_capacity, or a larger GPU.")


def free_bytes(device) -> float:
    return float(getattr(device, "free_memory", device.total_memory))


def check_row_memory(n_spheres: int, old_capacity: int, capacity: int, precision: str, device) -> None:
    """Refuses, before allocation, contact rows widened past what the GPU's free memory holds
    (the wider rows and the rebuild's spare set, allocated while the old ones still live)."""
    if not device.is_cuda:
        return
    need = 2.0 * n_spheres * capacity * (4 + 3 * (8 if precision == "float64" else 4))
    free = free_bytes(device)
    if need > free:
        raise MemoryError(f"the contacts need {capacity} slots per sphere (rows of {old_capacity} now): "
                          f"{need / 2**30:.2f} GiB on {device.alias} for {n_spheres:,} spheres, {free / 2**30:.2f} GiB "
                          f"are free. Use fewer spheres or a larger GPU.")


def check_share_memory(n_links: int, n_spheres: int, link_kernel: str, precision: str, device) -> None:
    """Refuses, before allocation, the per-link shares of a gathered link kernel (force and
    torque at b, and the torque at a for 'per_link_gather', plus the index of the b ends) where
    the GPU's free memory cannot hold them."""
    if not device.is_cuda:
        return
    need = n_links * share_bytes_per_link(link_kernel, precision) + 4 * (n_spheres + 1)
    free = free_bytes(device)
    if need > free:
        raise MemoryError(f"link_kernel = {link_kernel!r} needs {need / 2**30:.2f} GiB more on {device.alias} for "
                          f"the shares of {n_links:,} links; {free / 2**30:.2f} GiB are free. Use link_kernel = "
                          f"'per_sphere' (no extra memory) or fewer spheres.")


