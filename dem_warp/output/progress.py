"""Progress of a run: a terminal bar, a notebook widget, a log.

Progress of a run: a bar on a terminal, a widget in a notebook, and in a log (stderr not a
terminal) one line every tenth of the way, so that batch logs do not fill with redraws.
"""
from __future__ import annotations

import sys
import time


def in_notebook() -> bool:
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    ip = shell.get_ipython() if hasattr(shell, "get_ipython") else None
    return ip is not None and type(ip).__name__ == "ZMQInteractiveShell"


class LogProgress:
    """The calls of a tqdm bar that the runs use, printing a line each ``every`` of the total."""

    def __init__(self, total: int, initial: int = 0, desc: str = "", unit: str = "step", stream=None,
                 every: float = 0.1):
        self.total, self.n, self.desc, self.unit = total, initial, desc, unit
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.postfix = ""
        self._t0, self._n0 = time.perf_counter(), initial
        self._next = self._fraction() + every

    def _fraction(self) -> float:
        return self.n / self.total if self.total else 0.0

    def set_postfix(self, **values) -> None:
        self.postfix = ", ".join(f"{k} {v}" for k, v in values.items())

    def update(self, n: int = 1) -> None:
        self.n += n
        if self._fraction() >= self._next:
            while self._next <= self._fraction():
                self._next += self.every
            self._line()

    def _line(self) -> None:
        elapsed = time.perf_counter() - self._t0
        rate = (self.n - self._n0) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.n) / rate if rate > 0 else float("nan")
        print(f"{self.desc}: {100 * self._fraction():3.0f} % ({self.n:,} of at most {self.total:,} {self.unit}s, "
              f"{rate:,.0f} {self.unit}/s, at most {left:,.0f} s left){', ' + self.postfix if self.postfix else ''}",
              file=self.stream, flush=True)

    def close(self) -> None:
        if self.n > self._n0 and self._fraction() < 1.0:
            self._line()

    def refresh(self) -> None:
        self._line()


def finish_bar(bar) -> None:
    """Ends a bar at the step the run ended on: a run that stops on its rules before the most
    steps it could take shows 100 %, not the fraction of that bound."""
    if bar.n and bar.n < bar.total:
        bar.total = bar.n
        bar.refresh()
    bar.close()


def progress_bar(total: int, initial: int = 0, desc: str = ""):
    """A tqdm bar on a terminal, a notebook widget in Jupyter, else a :class:`LogProgress`."""
    if in_notebook():
        from tqdm.auto import tqdm
        return tqdm(total=total, unit="step", desc=desc, initial=initial)
    if sys.stderr.isatty():
        from tqdm import tqdm
        return tqdm(total=total, unit="step", desc=desc, dynamic_ncols=True, initial=initial, mininterval=1.0)
    return LogProgress(total, initial, desc)
