"""Every default of a scene key is written once, in its declaration (dem_warp.scene.params): the
Python constructors that take an option named like a scene key default to the declared value, and
what they build with no option is what a scene with no key builds."""
import inspect

import numpy as np
import pytest

import dem_warp as dw
from dem_warp.core.memory import check_device_memory, device_bytes_per_sphere
from dem_warp.core.state import State
from dem_warp.loading.run import make_run
from dem_warp.loading.runner import Runner
from dem_warp.scene.materials import Compaction, Interface, LinkLaw, MicroMacro, interface_law, law_table
from dem_warp.scene.params import ModelOptions, Output, Physics, Solver, SpecimenOptions, declared
from dem_warp.scene.protocol import Protocol
from dem_warp.scene.schema import SCHEMA, scene_from_dict, simulator_options
from dem_warp.specimen.build import build_specimen
from dem_warp.specimen.concrete import concrete_model

SECTIONS = (SpecimenOptions, ModelOptions, Physics, Solver, Output)
DECLARED = {f.name: f.default for cls in SECTIONS for f in declared(cls)}
CONSTRUCTORS = (dw.Model.from_spheres, concrete_model, dw.Simulator.__init__, State.__init__, make_run, Runner.__init__,
                build_specimen, check_device_memory, device_bytes_per_sphere, interface_law, law_table)


@pytest.mark.parametrize("constructor", CONSTRUCTORS, ids=lambda c: c.__qualname__)
def test_a_constructors_option_named_like_a_scene_key_defaults_to_its_declaration(constructor):
    named = 0
    for name, p in inspect.signature(constructor).parameters.items():
        if name in DECLARED and p.default is not inspect.Parameter.empty:
            named += 1
            # None stands for a key's "none" value: compaction off, a height of 0 (the side), no mesostructure
            same = p.default == DECLARED[name] or (p.default is None and DECLARED[name] in (False, 0.0, ""))
            assert same, (constructor.__qualname__, name, p.default, DECLARED[name])
    assert named or constructor in (dw.Simulator.__init__,)      # the Simulator takes its options by name


def test_the_option_objects_default_to_the_scene_keys():
    """The dataclasses of the options are the scene's sections: their defaults are SCHEMA's, and
    the objects that reuse them (MicroMacro, LinkLaw, Interface, Compaction, Protocol) agree."""
    for section, cls in (("specimen", SpecimenOptions), ("model", ModelOptions), ("physics", Physics),
                         ("solver", Solver), ("output", Output), ("protocol", Protocol), ("compaction", Compaction)):
        obj = cls()
        for key, (default, _, _) in SCHEMA[section].items():
            assert getattr(obj, key) == default, (section, key)
    mo, ph = ModelOptions(), Physics()
    assert (MicroMacro().alpha, MicroMacro().beta, MicroMacro().gamma) == (mo.alpha, mo.beta, mo.gamma)
    assert (Interface().factor, Interface().zone) == (mo.interface_factor, mo.interface_zone)
    assert LinkLaw() == LinkLaw(ph.softening_shear, ph.shear_rupture)


def test_what_python_builds_with_no_option_is_what_an_empty_scene_builds(cube):
    """A Simulator, a run and a model made in Python with no option carry the options a scene with
    no key gives (the scene's [solver] and [physics] through simulator_options)."""
    scene = scene_from_dict({})
    model = concrete_model(cube)
    alone = dw.Simulator(model)
    from_scene = dw.Simulator(model, **simulator_options(scene))
    assert alone.solver == from_scene.solver == Solver()
    assert alone.options == from_scene.options
    assert alone.options.physics == Physics()
    assert alone.state.contact_capacity == Solver().contact_capacity
    run = make_run(model, Protocol())
    assert run.runner.record_every == Output().record_every
    assert run.runner.protocol == Protocol(**scene["protocol"])
    lam = dw.Model.from_spheres(cube.center, cube.radius, links_per_sphere=ModelOptions().links_per_sphere)
    assert np.array_equal(dw.Model.from_spheres(cube.center, cube.radius).links.a.numpy(), lam.links.a.numpy())
