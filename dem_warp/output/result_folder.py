"""The result folder of a run: its files, its lock, overwrite and resume.

The result directory of a run: the files a run writes (listed once, here), its lock, and
an ``--overwrite`` that touches nothing else and keeps the previous result until the new one
is complete.

With ``--overwrite`` over an earlier run the new files go to ``OUT/.dem-warp-new/`` and replace
the old ones only when the run has ended; a run killed midway leaves the old result whole (and
``--resume`` continues the new run there). A lock file (``OUT/.dem-warp.lock``: pid, host,
start time) refuses a second run into a busy directory; a lock whose process is gone is
reported and taken over.
"""
from __future__ import annotations

import fnmatch
import json
import os
import re
import shutil
import socket
import sys
import tempfile
import time
from pathlib import Path

from dem_warp.scene.schema import SceneError

# every file a run (and `dem-warp view`) writes into its directory
RUN_FILES = ("result.h5", "curve.csv", "specimen.h5", "checkpoint.h5", "cracks.vtu", "cracks.pvd", "cracks_*.vtu",
             "snapshot.pvd", "snapshot_*.vtu", "stress_strain.*", "volumetric.*", "damage.*", "view_*.png",
             "view_damage.gif", "variant.json")
TEMPORARY = (".*.tmp-*", "*.part")       # written, then renamed (results.atomic_path, checkpoints)
LOCK = ".dem-warp.lock"
STAGING = ".dem-warp-new"


def is_run_file(name: str) -> bool:
    return any(fnmatch.fnmatch(name, p) for p in RUN_FILES + TEMPORARY)


def foreign_entries(directory: Path) -> list[str]:
    """Names in ``directory`` that no run writes (a user's files, folders)."""
    if not directory.is_dir():
        return []
    return sorted(e.name for e in directory.iterdir()
                  if e.name not in (LOCK, STAGING) and not (e.is_file() and is_run_file(e.name)))


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:      # another user's process
        return True
    return True


def check_writable(path: Path) -> None:
    """The directory, or the nearest folder above it that exists, must be a writable folder."""
    if path.exists() and not path.is_dir():
        raise SceneError(f"--out {path} is a file, not a directory: give a folder for the run's files.")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise SceneError(f"--out {path}: {probe} is a file, so the folder cannot be made there.")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise SceneError(f"--out {path}: no permission to write in {probe}; choose a folder you can write to.")
    try:        # permissions are not all: read-only mounts, /sys, immutable folders refuse a file
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as err:
        raise SceneError(f"--out {path}: cannot write in {probe} ({err.strerror}); choose a folder you can "
                         "write to.") from None


class OutputDir:
    """Where a run writes (``work``) and what happens to ``path`` before and after it."""

    def __init__(self, path, *, overwrite: bool = False, resume: bool = False):
        if resume and overwrite:
            raise SceneError("--resume and --overwrite exclude each other.")
        self.path = Path(path)
        self.overwrite, self.resume = overwrite, resume
        self.staging = self.path / STAGING
        self.work = self.path
        self._locked = False

    def check(self) -> None:
        """Before any work: a writable folder, and one that holds no run unless --overwrite or
        --resume is given (nothing is touched here)."""
        check_writable(self.path)
        if self.resume:
            for where in (self.staging, self.path):
                if (where / "checkpoint.h5").exists():
                    self.work = where
                    return
            raise SceneError(f"--resume: {self.path / 'checkpoint.h5'} does not exist; nothing to resume.")
        if self.path.exists() and any(e.name != LOCK for e in self.path.iterdir()) and not self.overwrite:
            raise SceneError(f"result directory {self.path} exists and is not empty; pass --overwrite to replace "
                             "its run or --resume to continue it.")

    def check_overwrite(self) -> None:
        """With --overwrite, after the scene, specimen and model are checked: refuses a folder
        that holds anything a run does not write; the new run goes to the staging folder when an
        earlier one is there."""
        if not (self.overwrite and self.path.exists()):
            return
        foreign = foreign_entries(self.path)
        if foreign:
            shown = ", ".join(foreign[:8]) + (f" and {len(foreign) - 8} more" if len(foreign) > 8 else "")
            raise SceneError(f"--overwrite replaces only a run's own files, and {self.path} also holds {shown}: "
                             "move them, or choose another --out.")
        if any(is_run_file(e.name) for e in self.path.iterdir() if e.is_file()):
            self.work = self.staging

    def acquire(self) -> None:
        """Takes the lock of ``path`` (made if missing); refuses a directory another live run holds."""
        self.path.mkdir(parents=True, exist_ok=True)
        lock = self.path / LOCK
        mine = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                           "started": time.strftime("%Y-%m-%d %H:%M:%S")})
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                other = self._read_lock(lock)
                if other.get("host") == socket.gethostname() and pid_alive(int(other.get("pid", -1))):
                    raise SceneError(f"result directory {self.path} is busy: the run of pid {other['pid']} "
                                     f"(started {other.get('started', '?')}) writes into it; wait for it to end "
                                     "or choose another --out.") from None
                print(f"dem-warp: taking over a stale lock in {self.path} (pid {other.get('pid', '?')}, started "
                      f"{other.get('started', '?')}, no longer running)", file=sys.stderr)
                lock.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as f:
                f.write(mine)
            self._locked = True
            break
        if self.work != self.path:
            if not self.resume:
                shutil.rmtree(self.staging, ignore_errors=True)    # a killed overwrite's leftovers: ours
            self.staging.mkdir(exist_ok=True)
        remove_temporary(self.work)

    @staticmethod
    def _read_lock(lock: Path) -> dict:
        try:
            return json.loads(lock.read_text())
        except (OSError, ValueError):
            return {}

    def finish(self) -> None:
        """The run is complete: its files replace the earlier run's (only those), then the lock goes."""
        if self.work != self.path:
            for e in self.path.iterdir():
                if e.is_file() and is_run_file(e.name):
                    e.unlink()
            for e in self.staging.iterdir():
                os.replace(e, self.path / e.name)
            self.staging.rmdir()
            self.work = self.path

    def release(self) -> None:
        if self._locked:
            (self.path / LOCK).unlink(missing_ok=True)
            self._locked = False


def remove_temporary(directory: Path) -> None:
    """Temporary files of writes that never finished (a kill or a full disk mid-write)."""
    if not directory.is_dir():
        return
    for e in directory.iterdir():
        if e.is_file() and any(fnmatch.fnmatch(e.name, p) for p in TEMPORARY):
            pid = re.match(r"\d*", e.name.rsplit(".tmp-", 1)[-1]).group()
            if not (pid and int(pid) != os.getpid() and pid_alive(int(pid))):
                e.unlink(missing_ok=True)
