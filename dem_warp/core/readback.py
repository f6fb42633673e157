"""Host copies of small device arrays: pinned buffers and the read-ahead queue.

Host copies of small device arrays (MODEL.md §5): what the host work between chunks reads (the
guard's energy, the skin test's motion, a curve point's sums, the walls' state).

On CUDA a copy goes into a pinned host buffer made once per array, queued and not waited for, so
that many reads wait once. :meth:`ReadBack.read` copies and waits at once; the read-ahead queue
(:meth:`ReadBack.queue_ahead`, :meth:`ReadBack.fetch`) lets a batch of scenes queue every scene's
reads after one launch and wait once for all of them. On the CPU a copy is the values themselves.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import warp as wp


class ReadBack:
    """The read-backs of one simulator (or of a batch's shared checks) on one device."""

    def __init__(self, device):
        self.device = wp.get_device(device)
        self.pinned: dict = {}         # id(array) -> (array, its pinned host buffer)
        self.ahead: dict = {}          # id(array) -> (array, queued copy or host value)

    def queue(self, arrays) -> list:
        """Copies of ``arrays`` queued into pinned host buffers, not waited for (on the CPU: copies of
        the values)."""
        if not self.device.is_cuda:
            return [a.numpy().copy() for a in arrays]
        buffers = []
        for a in arrays:
            entry = self.pinned.get(id(a))
            if entry is None or entry[0] is not a:
                entry = self.pinned[id(a)] = (a, wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=True))
            wp.copy(entry[1], a)
            buffers.append(entry[1])
        return buffers

    @staticmethod
    def host(buffer) -> np.ndarray:
        """A queued copy (:meth:`queue`) as a numpy array of its own, once the device is past it."""
        return buffer.numpy().copy() if isinstance(buffer, wp.array) else buffer

    def wait(self) -> None:
        """Waits for the device: every copy queued so far is on the host after it."""
        if self.device.is_cuda:
            wp.synchronize_device(self.device)

    def read(self, *arrays) -> list[np.ndarray]:
        """Host copies of small device arrays with one wait."""
        buffers = self.queue(arrays)
        self.wait()
        return [self.host(b) for b in buffers]

    # the read-ahead queue -----------------------------------------------------------------------
    def queue_ahead(self, *arrays) -> None:
        """Copies of ``arrays`` queued for the host work after this chunk (:meth:`fetch` takes them)."""
        for a, b in zip(arrays, self.queue(arrays)):
            self.ahead[id(a)] = (a, b)

    def give(self, arrays, values) -> None:
        """Host values of ``arrays`` read by someone else (a batch's shared checks), for :meth:`fetch`."""
        for a, value in zip(arrays, values):
            self.ahead[id(a)] = (a, value)

    def fetch(self, *arrays, launch: Callable[[], None] | None = None) -> list[np.ndarray]:
        """Host copies of ``arrays``: the ones queued ahead if all are (no wait), else ``launch()``
        (the kernel that fills them, if any) and one read."""
        entries = [self.ahead.pop(id(a), None) for a in arrays]
        if all(e is not None and e[0] is a for e, a in zip(entries, arrays)):
            return [self.host(e[1]) for e in entries]
        if launch is not None:
            launch()
        return self.read(*arrays)

    def drop_ahead(self) -> None:
        """Copies queued and not fetched: stale once the device steps again."""
        self.ahead.clear()
