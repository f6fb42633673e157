"""What the command line tells a user when something expected goes wrong, and how a run stops.

Every end of a command goes one way (dem_warp.apps.cli.main): a signal (SIGINT, SIGTERM, SIGHUP)
is noted by :class:`StopSignals` and acted on at a safe point (a run writes its checkpoint
first), a failure becomes one line naming the file or key, the cause and the remedy
(:func:`user_message`), and the exit status says which (:data:`EXIT_STATUS`: 128 + the signal;
1 for an expected failure; 2 for a usage error).
"""
from __future__ import annotations

import errno
import signal
import threading
from pathlib import Path

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
EXIT_STATUS = {s: 128 + int(s) for s in STOP_SIGNALS}      # 130, 143, 129


class Interrupted(Exception):
    """A command stopped by a signal at a safe point. ``checkpoint``: the checkpoint a run wrote
    (None where none was due: nothing to resume, or the run had ended and its files are written)."""

    def __init__(self, signum: int, checkpoint=None, step: int | None = None, done: str = ""):
        self.signum, self.checkpoint, self.step = signum, checkpoint, step
        self.exit_status = EXIT_STATUS.get(signum, 128 + int(signum))
        name = signal.Signals(signum).name
        if checkpoint is not None:
            text = (f"stopped by {name} at step {step:,}; checkpoint written to {checkpoint}: continue with the "
                    "same command and --resume.")
        else:
            text = f"stopped by {name}" + (f": {done}" if done else ": nothing was written.")
        super().__init__(text)


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP while a command works (main thread only): noted, so that the
    command stops at its next safe point (a run: its next curve point or chunk, after a
    checkpoint); a second one stops at once. ``defer()`` holds them back while files are written."""

    def __init__(self):
        self.caught: int | None = None
        self.old: dict = {}
        self.deferring = False

    def note(self, signum, frame):
        if self.caught is not None and not self.deferring:
            raise KeyboardInterrupt
        self.caught = self.caught or signum

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self.old[s] = signal.signal(s, self.note)
        return self

    def __exit__(self, *exc):
        for s, handler in self.old.items():
            signal.signal(s, handler)
        self.old = {}
        return False

    def stop_here(self, done: str = "") -> None:
        """Raises Interrupted where a noted signal may stop the command (nothing half done)."""
        if self.caught is not None:
            raise Interrupted(self.caught, done=done)


def user_message(err: BaseException, command: str = "") -> str | None:
    """The one-paragraph message of an expected failure of ``command``, or None for a bug (its
    traceback is shown)."""
    from dem_warp.core.guard import DivergenceError
    from dem_warp.scene.schema import SceneError
    if isinstance(err, (SceneError, DivergenceError, FileNotFoundError, FileExistsError, IsADirectoryError,
                        NotADirectoryError)):
        return str(err)
    if isinstance(err, PermissionError):
        return f"no permission for {err.filename or 'a file'}: {err.strerror or err}."
    if isinstance(err, OSError):
        where = err.filename or "the output"
        if err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            text = f"writing {where} failed: {err.strerror} (disk full, quota or file size limit)"
            checkpoint = getattr(err, "checkpoint", None)
            if checkpoint is not None and Path(checkpoint).is_file():
                return text + f"; the last good checkpoint {checkpoint} is kept: free space and continue with --resume."
            return text + "; nothing of it was kept: free space and run it again."
        return f"{err.filename + ': ' if err.filename else ''}{err.strerror or err}"
    if isinstance(err, ValueError):
        return str(err)
    if isinstance(err, MemoryError):
        return str(err) or "out of memory: take a smaller specimen, larger radii, or a machine with more memory."
    if isinstance(err, ImportError) and "memory" in str(err).lower():
        return f"a library could not be loaded for lack of memory ({err}); raise the memory limit (ulimit -v)."
    return None
