"""One factory for a run: a model and a protocol in, the simulator, loading device, measurement
and runner out, wired as every caller needs them (the command line, identification,
benchmarks, tests)."""
from __future__ import annotations

from dataclasses import dataclass

from dem_warp.loading.devices import GluedPlatens, Walls
from dem_warp.loading.measure import Measurement
from dem_warp.loading.runner import Protocol, Runner
from dem_warp.core.simulator import Simulator


@dataclass
class Run:
    """The objects of one run; ``runner.run()`` runs it."""
    sim: Simulator
    frame: object
    measurement: Measurement
    runner: Runner
    shape: str

    @property
    def model(self):
        return self.sim.model


def make_run(model, protocol: Protocol, *, shape: str = "box", record_every: int = 500, on_record=None,
             track_energy: bool = True, **solver) -> Run:
    """The run of ``protocol`` on ``model``: a :class:`~dem_warp.core.simulator.Simulator` made with
    ``solver`` (its keyword arguments), glued platens for tension and walls (a box, or platens
    and a membrane for ``shape='cylinder'``) otherwise, the measurement of MODEL.md §6 and a
    :class:`~dem_warp.loading.runner.Runner` recording every ``record_every`` steps."""
    protocol.check()
    sim = Simulator(model, **solver)
    frame = GluedPlatens(model) if protocol.needs_glued_platens else Walls(model, shape)
    sim.add_load(frame)
    measurement = Measurement(sim, frame, shape)
    runner = Runner(sim, protocol, frame, measurement, record_every=record_every, on_record=on_record,
                    track_energy=track_energy)
    return Run(sim, frame, measurement, runner, shape)
