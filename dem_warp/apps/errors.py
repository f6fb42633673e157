"""What the command line tells a user when something expected goes wrong (dem_warp.apps.cli.main)."""
from __future__ import annotations

import errno
import signal

EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}


class Interrupted(Exception):
    """A run stopped by Ctrl-C or SIGTERM after writing its checkpoint."""

    def __init__(self, signum: int, checkpoint, step: int):
        self.signum, self.checkpoint, self.step = signum, checkpoint, step
        self.exit_status = EXIT_STATUS.get(signum, 128 + int(signum))
        super().__init__(f"stopped by {signal.Signals(signum).name} at step {step:,}; checkpoint written to "
                         f"{checkpoint}: continue with the same command and --resume.")


def user_message(err: BaseException) -> str | None:
    """The one-paragraph message of an expected failure, or None for a bug (its traceback is shown)."""
    from dem_warp.core.guard import DivergenceError
    from dem_warp.scene.schema import SceneError
    if isinstance(err, (SceneError, DivergenceError, FileNotFoundError, IsADirectoryError, NotADirectoryError)):
        return str(err)
    if isinstance(err, PermissionError):
        return f"no permission for {err.filename or 'a file'}: {err.strerror or err}."
    if isinstance(err, OSError):
        if err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            return (f"writing {err.filename or 'a file'} failed: {err.strerror} (disk full, quota or file size "
                    "limit); the last good checkpoint is kept, free space and continue with --resume.")
        where = f"{err.filename}: " if err.filename else ""
        return f"{where}{err.strerror or err}"
    if isinstance(err, ValueError):
        return str(err)
    if isinstance(err, MemoryError):
        return str(err) or "out of memory: take a smaller specimen, larger radii, or a machine with more memory."
    return None
