"""Peer run: YADE's CpmMat on the same assembly, one thread. Run by benchmarks/studies/cpu_vs_yade.py:

    yade -j1 -n -x benchmarks/studies/yade_cpm.py PACKING.npz STEPS OUT.json

PACKING.npz holds centers (N,3), radii (N,) and the interaction radius lambda that gives 12
links per sphere in dem-warp; the scene mirrors throughput.py (damping 0.2, same strain rate).
"""
import json
import sys
import time

import numpy as np
from yade import O, utils
from yade.wrapper import (CpmMat, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, InteractionLoop,
                          Ig2_Sphere_Sphere_ScGeom, Ip2_CpmMat_CpmMat_CpmPhys, Law2_ScGeom_CpmPhys_Cpm,
                          NewtonIntegrator, GlobalStiffnessTimeStepper)

path, steps, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
data = np.load(path)
centers, radii, lam = data["centers"], data["radii"], float(data["interaction_radius"])
mat = O.materials.append(CpmMat(young=19e9, poisson=0.1, frictionAngle=np.radians(6.0), density=2187.0,
                                sigmaT=9e6, epsCrackOnset=1e-4, relDuctility=10.0))
O.bodies.append([utils.sphere(tuple(c), float(r), material=mat) for c, r in zip(centers, radii)])
ig2 = Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=lam)
bo1 = Bo1_Sphere_Aabb(aabbEnlargeFactor=lam)
O.engines = [ForceResetter(), InsertionSortCollider([bo1]),
             InteractionLoop([ig2], [Ip2_CpmMat_CpmMat_CpmPhys()], [Law2_ScGeom_CpmPhys_Cpm()]),
             NewtonIntegrator(damping=0.2)]
O.dt = 0.5 * utils.PWaveTimeStep()
O.step()  # links made at the enlarged radius, then contacts only at touching distance
ig2.interactionDetectionFactor = 1.0
bo1.aabbEnlargeFactor = 1.0
links = sum(1 for i in O.interactions if i.isReal)
x = centers - centers.mean(axis=0)
rate = 1e-3 / (200 * O.dt)
rng = np.random.default_rng(1)
v = np.zeros_like(x)
v[:, 2] = rate * x[:, 2]
v += rng.normal(size=x.shape) * rate * radii.max() * 0.1
for b, vi in zip(O.bodies, v):
    b.state.vel = tuple(vi)
O.run(20, True)
t = time.perf_counter()
O.run(steps, True)
wall = time.perf_counter() - t
json.dump({"n_spheres": len(radii), "links_per_sphere": 2.0 * links / len(radii), "steps": steps, "wall_s": wall,
           "particle_steps_per_s": len(radii) * steps / wall}, open(out, "w"))
