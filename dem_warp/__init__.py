"""dem-warp: a mesoscale discrete element model of concrete on NVIDIA Warp.

The model follows ``MODEL.md`` (Verga 2010 thesis, Hentz 2003 micro-macro relation):
cohesive links within an interaction radius, Mohr-Coulomb sliding, tension softening,
frictional contacts after rupture, explicit 6-DOF integration.
"""
import importlib
import importlib.abc
import importlib.util
import sys
from pathlib import Path


class _SourceKernels(importlib.abc.MetaPathFinder):
    """The Warp code lives in the top-level folder ``kernels/`` of a source checkout and installs
    as ``dem_warp/kernels``; run from a checkout, ``dem_warp.kernels`` is that folder (found on
    import, so that importing the package imports no Warp)."""

    source = Path(__file__).resolve().parent.parent / "kernels" / "__init__.py"

    def find_spec(self, name, path, target=None):
        if name != "dem_warp.kernels" or not self.source.is_file():
            return None
        return importlib.util.spec_from_file_location(name, self.source,
                                                      submodule_search_locations=[str(self.source.parent)])


# first in line: an editable install of another checkout maps dem_warp.kernels to its own folder
if not (Path(__file__).resolve().parent / "kernels").is_dir():
    sys.meta_path.insert(0, _SourceKernels())

from dem_warp.core.guard import ContactCapacityError, DivergenceError, QuasiStaticWarning  # noqa: E402
from dem_warp.scene.materials import MORTAR, ROCK, Compaction, LinkLaw, Material, MicroMacro, MomentLaw  # noqa: E402
from dem_warp.scene.params import ModelOptions, Output, Physics, Solver, SpecimenOptions  # noqa: E402
from dem_warp.scene.protocol import Protocol  # noqa: E402

# what needs Warp loads on first use, so that reading a scene or a file imports no Warp
_LAZY = {"Model": "dem_warp.core.model", "Simulator": "dem_warp.core.simulator", "State": "dem_warp.core.state",
         "make_run": "dem_warp.loading.run", "Walls": "dem_warp.loading.walls",
         "GluedPlatens": "dem_warp.loading.platens", "build_specimen": "dem_warp.specimen.build",
         "concrete_model": "dem_warp.specimen.concrete", "Specimen": "dem_warp.specimen.files",
         "run_scene": "dem_warp.apps.job", "load_scene": "dem_warp.scene.schema",
         "open_result": "dem_warp.output.opened", "Result": "dem_warp.output.opened",
         "render": "dem_warp.output.pictures", "vtu_texts": "dem_warp.output.results",
         "compute_fields": "dem_warp.output.fields", "specimen_picture": "dem_warp.output.pictures",
         "slice_png": "dem_warp.output.specimen_views", "format_report": "dem_warp.specimen.report",
         "scene_from_dict": "dem_warp.scene.schema", "identify": "dem_warp.apps.identify",
         "Targets": "dem_warp.apps.identify", "run_sweep": "dem_warp.apps.sweep"}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'dem_warp' has no attribute {name!r}")


__all__ = ["Model", "State", "Simulator", "make_run", "Walls", "GluedPlatens", "build_specimen", "concrete_model",
           "Specimen", "run_scene", "load_scene", "open_result", "Result", "render", "vtu_texts", "compute_fields",
           "specimen_picture", "slice_png", "format_report", "scene_from_dict", "identify", "Targets", "run_sweep",
           "Material", "MicroMacro", "LinkLaw", "Compaction", "MomentLaw", "MORTAR", "ROCK",
           "Protocol", "SpecimenOptions", "ModelOptions", "Physics", "Solver", "Output",
           "DivergenceError", "ContactCapacityError", "QuasiStaticWarning"]
__version__ = "0.1.0"
