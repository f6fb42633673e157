"""Love-Weber stress of each sphere and coordination (MODEL.md §6, "Fields").

The stress of sphere i is the sum over the forces f_c acting on it at contact points P_c
(links, contacts, walls, the membrane) of the dyad of the arm and the force,

    sigma_i = -1/V_i  sum_c  sym((P_c - G_i) (x) f_c)        (compression positive)

with V_i = 4/3 pi R_i^3. Summed over all spheres, V_i sigma_i is the specimen's stress times its
volume for a specimen in equilibrium (Love's identity), which is what the platens measure.

The forces are the step's: a link's f_n and shear force as the link kernel stored them
(``State.link_f_n``, ``State.link_shear``), a contact's shear force from its row and its normal
force from the same law functions the contact kernel calls; nothing is integrated here. The
kernels add the sums ``sum_c (P_c - G_i) (x) f_c`` (N m, float64) into ``moment`` and count
intact links and touching contacts into ``coordination``; dem_warp.output.fields divides.
"""
import functools

import warp as wp

from . import kernel
from .constants import BROKEN, HELD
from .contacts import contact_types
from .geometry import arms_at
from .links import link_arrays
from .precision import name_of, vec3_of


@wp.func
def moment_of(arm: wp.vec3d, f: wp.vec3d):
    """The dyad arm (x) f, N m."""
    return wp.outer(arm, f)


@functools.cache
def stress_kernels(real=wp.float32):
    """The per-sphere moment kernels of precision ``real``: links (one thread per sphere a over
    its links a-b, adding b's share with an atomic) and contact rows (one thread per row)."""
    vec3 = vec3_of(real)
    LinkArrays = link_arrays(real)
    types = contact_types(real)
    ContactRows, PairLaw, contact_normal = types.ContactRows, types.PairLaw, types.contact_normal
    module = f"kernels.stress.{name_of(real)}"

    @kernel(module=module)
    def link_moments(L: LinkArrays, radius: wp.array(dtype=real), u: wp.array(dtype=vec3),
                     moment: wp.array(dtype=wp.mat33d), coordination: wp.array(dtype=wp.int32),
                     link_force: wp.array(dtype=wp.vec3d)):
        """Links that are not broken; writes the force on a of every link into ``link_force``
        (zero for broken ones), N."""
        ia = wp.tid()
        m = wp.mat33d()
        count = int(0)
        for l in range(L.first[ia], L.first[ia + 1]):
            if L.state[l] == BROKEN:
                link_force[l] = wp.vec3d()
                continue
            ib = L.b[l]
            d = L.d0[l] + (u[ib] - u[ia])
            n, arm_a, arm_b = arms_at(d, wp.length(d), radius[ia], radius[ib])
            f = L.f_n[l] * n - L.shear[l]          # on a; -f on b
            fd = wp.vec3d(f)
            link_force[l] = fd
            m += moment_of(wp.vec3d(arm_a), fd)
            wp.atomic_add(moment, ib, -moment_of(wp.vec3d(arm_b), fd))
            wp.atomic_add(coordination, ib, 1)
            count += 1
        wp.atomic_add(moment, ia, m)
        wp.atomic_add(coordination, ia, count)

    @kernel(module=module)
    def contact_moments(rows: ContactRows, pairs: PairLaw, base: wp.array(dtype=wp.int32),
                        flags: wp.array(dtype=wp.int32), x0: wp.array(dtype=vec3), u: wp.array(dtype=vec3),
                        moment: wp.array(dtype=wp.mat33d), coordination: wp.array(dtype=wp.int32),
                        normal_force: wp.array(dtype=real)):
        """Contacts that touch (kernels.contacts.contact_forces' law); writes each slot's normal
        force f_n (N, <= 0: compression) into ``normal_force`` (0 where not touching)."""
        a = wp.tid()
        if (flags[a] & HELD) != 0:
            return
        ra = pairs.radius[a]
        m = wp.mat33d()
        count = int(0)
        for k in range(rows.count[a]):
            s = a * rows.capacity + k
            b = base[a] + rows.other[s]
            rb = pairs.radius[b]
            d = (x0[b] - x0[a]) + (u[b] - u[a])
            d_c = pairs.contact_radius * (ra + rb)
            dist = wp.length(d)
            if dist >= d_c:
                normal_force[s] = real(0.0)
                continue
            law, k_n, f_n = contact_normal(pairs, a, b, ra, rb, d_c, dist)
            n, arm_a, arm_b = arms_at(d, dist, ra, rb)
            fd = wp.vec3d(f_n * n - rows.shear[s])
            normal_force[s] = f_n
            m += moment_of(wp.vec3d(arm_a), fd)
            wp.atomic_add(moment, b, -moment_of(wp.vec3d(arm_b), fd))
            wp.atomic_add(coordination, b, 1)
            count += 1
        if count > 0:
            wp.atomic_add(moment, a, m)
            wp.atomic_add(coordination, a, count)

    return link_moments, contact_moments
