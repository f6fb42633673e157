"""Atomic writes and damaged-file messages, for every file dem-warp touches.

Files written whole or not at all, and files read with one message for every way they can be
damaged: the helpers every writer and reader of dem-warp uses (specimens, results, checkpoints,
crack and VTK files).
"""
from __future__ import annotations

import io
import os
from contextlib import contextmanager
from pathlib import Path

import h5py


def atomic_path(path: Path, suffix: str = "") -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}{suffix}")


@contextmanager
def atomic_file(path, suffix: str = ""):
    """Yields a temporary name beside ``path``; renamed to ``path`` when the block ends, removed
    when it fails (a full disk, a kill by exception), so no half file and no stray temporary."""
    path = Path(path)
    tmp = atomic_path(path, suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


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
