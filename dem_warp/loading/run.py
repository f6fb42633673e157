"""make_run: a model and a protocol in, a wired run out.

One factory for a run: a model and a protocol in, the simulator, loading device, measurement
and runner out, wired as every caller needs them (the command line, identification, batches,
benchmarks, tests).
"""
from __future__ import annotations

from dataclasses import dataclass

from dem_warp.core.simulator import Simulator
from dem_warp.loading.measure import Measurement
from dem_warp.loading.platens import GluedPlatens
from dem_warp.loading.runner import Runner
from dem_warp.loading.walls import Walls
from dem_warp.scene.params import Output, Shape
from dem_warp.scene.protocol import Protocol


@dataclass
class Run:
    """The objects of one run; ``runner.run()`` runs it."""
    sim: Simulator
    loading: object
    measurement: Measurement
    runner: Runner
    shape: str

    @property
    def model(self):
        return self.sim.model


def make_run(model, protocol: Protocol, *, shape: str = Shape.BOX, record_every: int = Output.record_every,
             on_record=None, record_energy: bool = True, state=None, **solver) -> Run:
    """The run of ``protocol`` on ``model``: a :class:`~dem_warp.core.simulator.Simulator` made with
    ``solver`` (its keyword arguments: the [solver] and [physics] keys, ``compaction``, ``law``...)
    and ``state``, glued platens for tension and walls (a box, or platens and a membrane for
    ``shape='cylinder'``) otherwise, the measurement of MODEL.md §6 and a
    :class:`~dem_warp.loading.runner.Runner` recording every ``record_every`` steps."""
    protocol.check()
    sim = Simulator(model, state, **solver)
    loading = GluedPlatens(model) if protocol.needs_glued_platens else Walls(model, shape)
    sim.add_loading(loading)
    measurement = Measurement(sim, loading, shape)
    runner = Runner(sim, protocol, loading, measurement, record_every=record_every, on_record=on_record,
                    record_energy=record_energy)
    return Run(sim, loading, measurement, runner, shape)
