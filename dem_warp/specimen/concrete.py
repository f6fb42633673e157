"""Models of concrete from a specimen: the link laws by phase pair of MODEL.md §2."""
from __future__ import annotations

import numpy as np

from dem_warp.scene.materials import MORTAR, ROCK
from dem_warp.core.model import Model
from dem_warp.scene.params import Solver, SpecimenOptions
from dem_warp.specimen.files import AGGREGATE_PHASE, PORE_PHASE, Specimen


# the phases of a concrete model and the link types named after them (MODEL.md §2): "mortar",
# "aggregate" (links within one aggregate, of rock), "interface" (mortar-aggregate), "between
# aggregates", "interface zone"
PHASES = ("mortar", "aggregate")


def concrete_model(specimen: Specimen, mortar=None, rock=None, *, keep_pores: bool = SpecimenOptions.keep_pores,
                   device: str = Solver.device, **options):
    """Model of a specimen with the link rules of MODEL.md §2; ``options`` go to
    Model.from_spheres (``model=ModelOptions(...)`` or its fields by name, ``precision``...).

    mortar-mortar ("mortar" links): mortar; same aggregate ("aggregate"): rock; mortar-aggregate
    ("interface"): mean E and nu, mortar C0 and
    T / interface_factor; different aggregates: mortar E and nu, mortar C0 and T /
    interface_factor; with ``interface_zone`` > 0 (m) also the mortar-mortar links whose midpoint
    lies within that distance of an aggregate: mortar E and nu, C0 and T / interface_factor. Pore
    spheres are mortar (``keep_pores``, as Sdec kept them) or, with ``keep_pores=False``, voids,
    removed. The defaults are the scene's (dem_warp.scene.params): the interface zone of 0.5 mm, the
    pores kept. ``interface_zone=0.0, keep_pores=False`` is the reading before it (the scene keys
    of dem_warp.scene.materials.THESIS_RULE_PORES_REMOVED).
    """
    mortar = mortar or MORTAR
    rock = rock or ROCK
    keep = np.ones(len(specimen.radius), dtype=bool) if keep_pores else specimen.phase != PORE_PHASE
    phase = np.where(specimen.phase[keep] == AGGREGATE_PHASE, 1, 0)
    aggregate = np.where(phase == 1, specimen.aggregate[keep], -1)
    model = Model.from_spheres(specimen.center[keep], specimen.radius[keep], [mortar, rock], phase,
                               aggregate=aggregate, device=device, phase_names=PHASES, **options)
    model.specimen_rows = np.flatnonzero(keep)[model.order]    # device sphere -> row of the specimen file
    return model
