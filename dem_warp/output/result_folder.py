"""The result folder of a run: what it owns, its lock, overwrite and resume.

A run owns only the files it wrote: each is recorded, with its size and time, in the folder's
manifest (``.dem-warp-files.json``, dem_warp.fileio.Ledger) as it is written, and a file is the
run's only while it is as the run left it. ``--overwrite`` and ``--resume`` replace or remove only
those; any other file, whatever its name, is left and named. Folders written before the manifest
existed own the exact names a run writes (``LEGACY_FILES``).

With ``--overwrite`` over an earlier run the new files go to ``OUT/.dem-warp-new/`` (made by the
run, never followed through a link) and replace the old ones only when the run has ended; a run
killed midway leaves the old result whole (and ``--resume`` continues the new run there). The
lock (``OUT/.dem-warp.lock``: pid, host, start time) is taken before anything in the folder is
looked at and held to the end; a second run into a busy folder is refused; a lock whose process
is gone on this host is reported and taken over; one of another host is taken over only with
``--force-unlock``.
"""
from __future__ import annotations

import json
import os
import re
import socket
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path

from dem_warp.fileio import MANIFEST, Ledger, keeping
from dem_warp.scene.schema import SceneError

LOCK = ".dem-warp.lock"
STAGING = ".dem-warp-new"
# what a run (and `dem-warp view`) wrote into its folder before the manifest: exact names
LEGACY_FILES = re.compile(r"(result\.h5|curve\.csv|specimen\.h5|checkpoint\.h5|cracks\.vtu|cracks\.pvd|"
                          r"cracks_\d+\.vtu|snapshot\.pvd|snapshot_\d+\.vtu|(stress_strain|volumetric|damage)"
                          r"\.(png|svg|pdf)|view_(damage|phases|cracks|cracks_by_type)\.png|view_damage\.gif|"
                          r"variant\.json)")
TEMPORARY = re.compile(r"\.(.+)\.tmp-(\d+)(\.[a-z0-9]+)?")


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):      # another user's process; no pid at all
        return pid > 0
    return True


def check_writable(path: Path) -> None:
    """The directory, or the nearest folder above it that exists, must be a writable folder."""
    if path.is_symlink():
        raise SceneError(f"--out {path} is a link; give the folder itself.")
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


def read_lock(lock: Path) -> dict | None:
    """The lock's holder {'pid', 'host', 'started'}, or None for a file that is no lock of ours."""
    try:
        data = json.loads(lock.read_text()[:4096])
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not (isinstance(data, dict) and isinstance(data.get("pid"), int) and isinstance(data.get("host"), str)):
        return None
    return {"pid": data["pid"], "host": data["host"], "started": str(data.get("started", "?"))}


@contextmanager
def writing_into(folder, names, overwrite: bool = False):
    """A command (``plot``, ``view``) writes ``names`` into ``folder``: a file there that no
    dem-warp command wrote (the folder's ledger says which) stays unless ``overwrite``; what the
    block writes joins the ledger."""
    folder = Path(folder)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise FileExistsError(f"{folder} is a link or a file; give a folder for the pictures.")
    folder.mkdir(parents=True, exist_ok=True)
    ledger = Ledger(folder)
    taken = [n for n in names if (folder / n).exists() and not ledger.owns(n)]
    if taken and not overwrite:
        raise FileExistsError(f"{folder} holds {', '.join(taken)}, which dem-warp did not write (or which "
                              "changed since): move them, or pass --overwrite to replace them.")
    with keeping(folder):
        yield


class OutputDir:
    """Where a run writes (``work``) and what happens to ``path`` before and after it."""

    def __init__(self, path, *, overwrite: bool = False, resume: bool = False, force_unlock: bool = False):
        if resume and overwrite:
            raise SceneError("--resume and --overwrite exclude each other.")
        self.path = Path(path)
        self.overwrite, self.resume, self.force_unlock = overwrite, resume, force_unlock
        self.staging = self.path / STAGING
        self.work = self.path
        self.locked = False
        self.made = False                 # the folder was made by this run
        self.keep = ExitStack()           # the ledger of ``work`` while the run writes

    # what the folder holds ------------------------------------------------------------------------
    def ledger(self, where: Path | None = None) -> Ledger:
        return Ledger(where or self.path)

    def owned(self, name: str, ledger: Ledger) -> bool:
        """A file of the folder that a run wrote and nobody changed since (the manifest's; a
        folder without one: the exact names a run writes)."""
        path = self.path / name
        if path.is_symlink() or not path.is_file():
            return False
        return ledger.owns(name) if ledger.exists else bool(LEGACY_FILES.fullmatch(name))

    def foreign_entries(self) -> list[str]:
        """Names in the folder that no run of it wrote (a user's files, folders, links)."""
        if not self.path.is_dir():
            return []
        ledger = self.ledger()
        ours = {LOCK, STAGING, MANIFEST} | set(self.temporaries(self.path, ledger))
        return sorted(e.name for e in self.path.iterdir() if e.name not in ours and not self.owned(e.name, ledger))

    @staticmethod
    def temporaries(folder: Path, ledger: Ledger) -> dict[str, int]:
        """The temporaries of unfinished writes in ``folder``: name -> pid (the manifest's; without
        one, those of the exact names a run writes)."""
        if ledger.exists:
            return ledger.temporaries()
        out = {}
        for e in folder.iterdir() if folder.is_dir() else ():
            found = TEMPORARY.fullmatch(e.name)
            if found and LEGACY_FILES.fullmatch(found.group(1)):
                out[e.name] = int(found.group(2))
        return out

    # the steps of a run -----------------------------------------------------------------------------
    def acquire(self) -> None:
        """Takes the lock of ``path`` (the folder made if missing) before anything in it is looked
        at; refuses a folder another live run holds."""
        check_writable(self.path)
        if not self.path.exists():
            self.path.mkdir(parents=True)
            self.made = True
        lock = self.path / LOCK
        mine = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                           "started": time.strftime("%Y-%m-%d %H:%M:%S")})
        for _ in range(2):
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0), 0o644)
            except FileExistsError:
                self.judge_lock(lock)
                lock.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as f:
                f.write(mine)
            self.locked = True
            return
        raise SceneError(f"result directory {self.path}: its lock {lock} came back while it was taken over; "
                         "another run is starting there: choose another --out.")

    def judge_lock(self, lock: Path) -> None:
        """Whether an existing lock may be taken over (else the SceneError that says why not)."""
        other = read_lock(lock)
        if self.force_unlock:
            print(f"dem-warp: --force-unlock: taking over the lock of {self.path} "
                  f"({'held by pid %s on %s' % (other['pid'], other['host']) if other else 'not a dem-warp lock'})",
                  file=sys.stderr)
            return
        if other is None:
            raise SceneError(f"result directory {self.path}: {lock} is not a dem-warp lock (it holds no pid and "
                             "host); if no run uses the folder, remove it or pass --force-unlock.")
        if other["host"] != socket.gethostname():
            raise SceneError(f"result directory {self.path} is locked by pid {other['pid']} on host {other['host']} "
                             f"(started {other['started']}), which cannot be checked from here; if that run is "
                             "gone, pass --force-unlock.")
        if pid_alive(other["pid"]):
            raise SceneError(f"result directory {self.path} is busy: the run of pid {other['pid']} "
                             f"(started {other['started']}) writes into it; wait for it to end or choose another "
                             "--out.")
        print(f"dem-warp: taking over a stale lock in {self.path} (pid {other['pid']}, started {other['started']}, "
              "no longer running)", file=sys.stderr)

    def check(self) -> None:
        """With the lock held: a folder that holds no run unless --overwrite or --resume is given
        (nothing is touched here)."""
        if self.resume:
            for where in (self.staging, self.path):
                if (where / "checkpoint.h5").is_file() and not where.is_symlink():
                    self.work = where
                    return
            raise SceneError(f"--resume: {self.path / 'checkpoint.h5'} does not exist; nothing to resume.")
        if any(e.name != LOCK for e in self.path.iterdir()) and not self.overwrite:
            raise SceneError(f"result directory {self.path} exists and is not empty; pass --overwrite to replace "
                             "its run or --resume to continue it.")

    def check_overwrite(self) -> None:
        """With --overwrite, after the scene, specimen and model are checked: refuses a folder that
        holds anything its runs did not write; the new run goes to the staging folder when an
        earlier one is there."""
        if not self.overwrite:
            return
        foreign = self.foreign_entries()
        if foreign:
            shown = ", ".join(foreign[:8]) + (f" and {len(foreign) - 8} more" if len(foreign) > 8 else "")
            raise SceneError(f"--overwrite replaces only a run's own files, and {self.path} also holds {shown} "
                             "(files no run wrote, or changed since): move them, or choose another --out.")
        ledger = self.ledger()
        if any(self.owned(e.name, ledger) for e in self.path.iterdir()):
            self.work = self.staging

    def open(self) -> None:
        """The run starts writing: the staging folder made (never through a link), the temporaries
        of earlier runs that died removed, the ledger of ``work`` kept."""
        if self.work == self.staging:
            if self.staging.is_symlink() or (self.staging.exists() and not self.staging.is_dir()):
                raise SceneError(f"{self.staging} is a link or a file, not this run's staging folder: remove it.")
            if self.staging.is_dir() and not self.resume:
                self.clear_staging()
            self.staging.mkdir(exist_ok=True)
        self.remove_temporaries(self.work)
        self.keep.enter_context(keeping(self.work))

    def clear_staging(self) -> None:
        """A killed overwrite's staging folder: its own files go; anything else there is refused."""
        ledger = Ledger(self.staging)
        others = [e.name for e in self.staging.iterdir() if e.name != MANIFEST
                  and not ledger.owns(e.name) and e.name not in ledger.temporaries()]
        if others:
            raise SceneError(f"{self.staging} holds {', '.join(sorted(others)[:8])}, which no run wrote: move them.")
        for e in self.staging.iterdir():
            e.unlink()
        self.staging.rmdir()

    def remove_temporaries(self, folder: Path) -> None:
        """Temporaries of writes that never finished (a kill or a full disk mid-write), of runs
        no longer alive."""
        ledger = Ledger(folder)
        for name, pid in self.temporaries(folder, ledger).items():
            if pid == os.getpid() or not pid_alive(pid):
                (folder / name).unlink(missing_ok=True)
                if ledger.exists:
                    ledger.forget(name)

    def finish(self) -> None:
        """The run is complete: its files replace the earlier run's (only those, as the earlier
        run left them), the manifest follows them."""
        if self.work == self.path:
            return
        self.keep.close()
        old = self.ledger()
        for e in list(self.path.iterdir()):
            if e.name not in (LOCK, STAGING, MANIFEST) and self.owned(e.name, old):
                e.unlink()
                old.forget(e.name)
        moved = {}
        for e in self.staging.iterdir():
            if e.name == MANIFEST:
                continue
            os.replace(e, self.path / e.name)          # a rename keeps the size and the time
            st = (self.path / e.name).stat()
            moved[e.name] = [st.st_size, st.st_mtime_ns]
        old.files.update(moved)
        old.save()
        (self.staging / MANIFEST).unlink(missing_ok=True)
        self.staging.rmdir()
        self.work = self.path

    def release(self) -> None:
        """The lock goes, and a folder this run made and left empty."""
        self.keep.close()
        if self.locked:
            (self.path / LOCK).unlink(missing_ok=True)
            self.locked = False
            if self.made and self.path.is_dir() and not any(self.path.iterdir()):
                self.path.rmdir()
