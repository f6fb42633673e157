"""How many steps run between two host checks.

How many steps run between two host checks (MODEL.md §5): the chunk asked for, halved while
the spheres move fast against the Verlet skin and doubled back when they slow.
"""
from __future__ import annotations


class ChunkLength:
    """The chunk length of a simulator: ``asked`` (a scene's [solver] chunk), and ``now``."""

    def __init__(self, steps: int):
        self.asked = self.now = int(steps)
        self.slow = 0

    def ask(self, steps: int) -> None:
        """A new chunk length, from now on."""
        self.asked = self.now = int(steps)

    def follow(self, growth: float, steps: int, skin: float) -> None:
        """After a chunk of ``steps`` in which the spheres moved ``growth`` (m) against the skin."""
        if growth > 0.25 * skin and self.now > 1:
            self.now = max(1, self.now // 2)
            self.slow = 0
        elif growth < 0.06 * skin and steps == self.now < self.asked:
            # the motion slowed (a load stopped, a rupture settled): after three such chunks in a
            # row, twice the chunk still moves well under the halving limit
            self.slow += 1
            if self.slow >= 3:
                self.now = min(self.asked, 2 * self.now)
                self.slow = 0
        else:
            self.slow = 0

    def state_dict(self) -> dict:
        return {"chunk": self.now, "chunk_max": self.asked, "slow_chunks": self.slow}

    def load_state_dict(self, sc: dict) -> None:
        self.now, self.asked, self.slow = int(sc["chunk"]), int(sc["chunk_max"]), int(sc["slow_chunks"])
