"""dem-warp: a mesoscale discrete element model of concrete on NVIDIA Warp.

The model follows ``MODEL.md`` (Verga 2010 thesis, Hentz 2003 micro-macro relation):
cohesive links within an interaction radius, Mohr-Coulomb sliding, tension softening,
frictional contacts after rupture, explicit 6-DOF integration.
"""
import warp as wp

wp.config.log_level = wp.LOG_WARNING  # no banner or module-load lines in users' output

from dem_warp.guard import ContactCapacityError, DivergenceError, QuasiStaticWarning  # noqa: E402
from dem_warp.materials import MORTAR, ROCK, Material, MicroMacro  # noqa: E402
from dem_warp.model import Model  # noqa: E402
from dem_warp.simulator import Simulator  # noqa: E402
from dem_warp.state import State  # noqa: E402

__all__ = ["Model", "State", "Simulator", "Material", "MicroMacro", "MORTAR", "ROCK", "DivergenceError",
           "ContactCapacityError", "QuasiStaticWarning"]
__version__ = "0.1.0"
