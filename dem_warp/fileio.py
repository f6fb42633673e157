"""Atomic writes and damaged-file messages, for every file dem-warp touches.

Every file dem-warp writes is written whole or not at all: to a temporary name beside it, then
renamed (:func:`atomic_file` and the helpers on it); a failure removes the temporary. A folder
that keeps a :class:`Ledger` (a run's result folder) records in its manifest every file written
into it and every temporary in flight, so that ``--overwrite`` and ``--resume`` touch only what a
run wrote, whatever a user names their own files. Files are read with one message for every way
they can be damaged (:func:`reading`).
"""
from __future__ import annotations

import hashlib
import io
import json
import os
from contextlib import contextmanager
from pathlib import Path

import h5py

NAME_MAX = 255          # bytes of one file name (Linux, macOS)
MANIFEST = ".dem-warp-files.json"
_LEDGERS: dict[Path, "Ledger"] = {}


def atomic_path(path: Path, suffix: str = "") -> Path:
    """The temporary name of ``path`` while it is written: ``.NAME.tmp-PID[SUFFIX]`` beside it (a
    name too long for that takes a hash of it)."""
    path = Path(path)
    name = f".{path.name}.tmp-{os.getpid()}{suffix}"
    if len(name.encode()) > NAME_MAX:
        digest = hashlib.sha1(path.name.encode()).hexdigest()[:16]
        name = f".{digest}.tmp-{os.getpid()}{suffix}"
    return path.with_name(name)


class Ledger:
    """The manifest of the files a run wrote into ``folder`` (``.dem-warp-files.json``): each file's
    name with its size and modification time when written, and the temporaries in flight with
    their process. A file is the run's own only while it is as the run left it."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.files: dict[str, list[int]] = {}
        self.pending: dict[str, int] = {}
        path = self.folder / MANIFEST
        if path.is_file() and not path.is_symlink():
            try:
                data = json.loads(path.read_text())
                files, pending = data.get("files", {}), data.get("pending", {})
                if isinstance(files, dict) and isinstance(pending, dict):
                    self.files = {str(k): [int(x) for x in v][:2] for k, v in files.items()
                                  if isinstance(v, list) and len(v) == 2}
                    self.pending = {str(k): int(v) for k, v in pending.items() if isinstance(v, int)}
            except (OSError, ValueError, TypeError):
                pass           # a damaged manifest owns nothing: every file there is left alone

    @property
    def exists(self) -> bool:
        return (self.folder / MANIFEST).is_file()

    def owns(self, name: str) -> bool:
        """Whether ``name`` is a file the run wrote and that nobody changed since."""
        stamp = self.files.get(name)
        path = self.folder / name
        if stamp is None or path.is_symlink() or not path.is_file():
            return False
        st = path.stat()
        return [st.st_size, st.st_mtime_ns] == stamp

    def temporaries(self) -> dict[str, int]:
        """The temporaries in flight recorded here: name -> the process that writes it."""
        return dict(self.pending)

    def begin(self, tmp: Path) -> None:
        self.pending[tmp.name] = os.getpid()
        self.save()

    def end(self, tmp: Path, final: Path | None) -> None:
        self.pending.pop(tmp.name, None)
        if final is not None:
            st = final.stat()
            self.files[final.name] = [st.st_size, st.st_mtime_ns]
        self.save()

    def forget(self, name: str) -> None:
        self.files.pop(name, None)
        self.pending.pop(name, None)
        self.save()

    def save(self) -> None:
        """Written whole (a temporary renamed), and never through a link."""
        path = self.folder / MANIFEST
        if path.is_symlink():
            path.unlink()
        tmp = path.with_name(f"{MANIFEST}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps({"format": "dem-warp-files", "version": 1, "files": self.files,
                                   "pending": self.pending}, indent=1))
        os.replace(tmp, path)


@contextmanager
def keeping(folder):
    """While the block runs, the writes into ``folder`` are recorded in its Ledger (made there)."""
    key = Path(folder).resolve()
    ledger = _LEDGERS[key] = Ledger(folder)
    try:
        yield ledger
    finally:
        _LEDGERS.pop(key, None)


def ledger_of(path: Path) -> Ledger | None:
    return _LEDGERS.get(Path(path).parent.resolve()) if _LEDGERS else None


@contextmanager
def atomic_file(path, suffix: str = ""):
    """Yields a temporary name beside ``path``; renamed to ``path`` when the block ends, removed
    when it fails (a full disk, a kill by exception), so no half file and no stray temporary. A
    link at ``path`` is replaced, never written through."""
    path = Path(path)
    tmp = atomic_path(path, suffix)
    ledger = ledger_of(path)
    if ledger is not None:
        ledger.begin(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if ledger is not None:
            ledger.end(tmp, None)
        if isinstance(err, OSError) and err.filename in (None, str(tmp), tmp):
            err.filename = str(path)       # (HDF5 names no file): the message names the one being written
        raise
    if ledger is not None:
        ledger.end(tmp, path)


def write_text(path, text: str) -> None:
    """``text`` into ``path``, whole or not at all."""
    with atomic_file(path) as tmp:
        Path(tmp).write_text(text)


def write_bytes(path, data: bytes) -> None:
    with atomic_file(path) as tmp:
        Path(tmp).write_bytes(data)


def save_figure(fig, path, **kw) -> Path:
    """A matplotlib figure saved whole into ``path`` (its format from the suffix)."""
    path = Path(path)
    with atomic_file(path, path.suffix) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or None, **kw)
    return path


def refuse_existing(path, overwrite: bool, what: str = "--out") -> None:
    """A file already at ``path`` stays unless ``overwrite``; a folder or a link there is never
    replaced."""
    path = Path(path)
    if path.is_symlink() or path.is_dir():
        raise FileExistsError(f"{what} {path} is a {'link' if path.is_symlink() else 'folder'}; give a file name.")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{what} {path} exists; pass --overwrite to replace it.")
    if len(path.name.encode()) > NAME_MAX:
        raise ValueError(f"{what} {path}: the name is {len(path.name.encode())} bytes long, more than the "
                         f"{NAME_MAX} a file name may have.")


@contextmanager
def atomic_h5(path):
    """An HDF5 file written whole or not at all: built in memory, then written with plain file
    I/O to a temporary name and renamed. A full disk or a file-size limit then fails as one
    OSError (the temporary removed), not inside HDF5 (whose error path can crash the process)."""
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        yield f
    with atomic_file(path) as tmp, open(tmp, "wb") as out:
        out.write(buffer.getbuffer())


@contextmanager
def reading(path, kind: str):
    """Turns what a damaged, truncated or foreign file raises inside h5py (OSError, KeyError,
    IndexError, TypeError) into one ValueError that names the file and what it should be."""
    try:
        yield
    except (OSError, KeyError, IndexError, TypeError) as err:
        if isinstance(err, FileNotFoundError):
            raise
        raise ValueError(f"{path} cannot be read as a dem-warp {kind} file ({type(err).__name__}: {err}); it may be "
                         "truncated, damaged or of another program.") from err


def file_format(path) -> str | None:
    """The ``format`` attribute of an HDF5 file of dem-warp (``dem-warp-result``,
    ``dem-warp-specimen``...), or None for any other file."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            if f.read(8) != b"\x89HDF\r\n\x1a\n":
                return None
        import h5py
        with h5py.File(path, "r") as f:
            value = f.attrs.get("format")
    except OSError:
        return None
    return value.decode() if isinstance(value, bytes) else (str(value) if value is not None else None)
