"""A granular packing squeezed with two Verlet skins.

A granular packing (a specimen's spheres, no links) squeezed at a uniform strain rate on the
CPU, with skins of 0.2 and 1.0 R_min: run time, rebuilds, how wide the contact rows grew, the
time step reached, and how far the two runs end apart. Prints one JSON line per run:

    python -m benchmarks.studies.granular_skin specimen_fine_one_phase.h5 float64 200
"""
import json
import sys
import time

import numpy as np
import warp as wp

import dem_warp as dw
from dem_warp.specimen.files import Specimen


def main() -> None:
    wp.config.quiet = True
    spec = Specimen.load(sys.argv[1])
    prec, rate = sys.argv[2], float(sys.argv[3])
    # lambda 0.9: no links, a granular packing
    model = dw.Model.from_spheres(spec.center, spec.radius, interaction_radius=0.9, precision=prec)
    x = model.centers - model.centers.mean(axis=0)
    res = {}
    rows = []
    print(f"{'precision':9s} {'rate /s':>7s} {'skin':>4s} {'wall s':>7s} {'rebuilds':>8s} {'row slots':>9s} "
          f"{'pairs/sphere':>12s} {'max row':>7s} {'dt s':>10s} {'max |u| m':>10s}")
    for skin in (0.2, 1.0):
        sim = dw.Simulator(model, skin=skin, damping=0.2)
        sim.state.v.assign(-rate * x)
        t = time.perf_counter()
        sim.run(1000)
        wall = time.perf_counter() - t
        c = sim.state.contact_count.numpy()
        res[skin] = sim.state.u.numpy().astype(np.float64)
        r = {"precision": prec, "rate": rate, "skin": skin, "wall_s": wall, "rebuilds": sim.rebuilds,
             "capacity": sim.state.contact_capacity, "candidates_per_sphere": float(c.mean()), "max_row": int(c.max()),
             "dt": sim.dt, "u_max": float(np.abs(res[skin]).max())}
        rows.append(r)
        print(f"{prec:9s} {rate:7.0f} {skin:4.1f} {wall:7.2f} {r['rebuilds']:8d} {r['capacity']:9d} "
              f"{r['candidates_per_sphere']:12.3f} {r['max_row']:7d} {r['dt']:10.3e} {r['u_max']:10.3e}", flush=True)
    d = np.abs(res[0.2] - res[1.0]).max() / np.abs(res[1.0]).max()
    print(f"max |u(0.2) - u(1.0)| / max |u|: {d:.3e}")
    if len(sys.argv) > 4:
        with open(sys.argv[4], "a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
