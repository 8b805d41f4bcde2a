"""Atomic file writing for every writer in cgdsl.geometry.

A file is written to a temporary name in the same folder and renamed over the target
only when complete, so a failed or interrupted export never leaves a truncated file
behind (and a reader never sees half a file).
"""

from __future__ import annotations

import contextlib
import os
import pathlib
import tempfile
from collections.abc import Iterator
from typing import BinaryIO

from cgdsl.errors import ExportError

__all__ = ["atomic_writer", "atomic_write_bytes", "atomic_temp_path"]

# mkstemp creates files 0600; give finished files the mode a plain open() would.
_UMASK = os.umask(0)
os.umask(_UMASK)
_FILE_MODE = 0o666 & ~_UMASK


@contextlib.contextmanager
def atomic_temp_path(path: pathlib.Path) -> Iterator[pathlib.Path]:
    """A temporary path beside ``path``; renamed onto ``path`` when the block succeeds.

    For libraries that insist on writing a file by name themselves (OCP, ezdxf).
    """
    path = pathlib.Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix="." + path.name + ".", suffix=".tmp" + path.suffix, dir=path.parent
        )
        os.close(fd)
    except OSError as exc:
        raise ExportError(f"cannot write {path}: {exc.strerror or exc}") from None
    tmp_path = pathlib.Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():
            os.chmod(tmp_path, _FILE_MODE)
        os.replace(tmp_path, path)
    except OSError as exc:
        raise ExportError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


@contextlib.contextmanager
def atomic_writer(path: pathlib.Path) -> Iterator[BinaryIO]:
    """Open a binary stream whose content replaces ``path`` atomically on success."""
    with atomic_temp_path(path) as tmp:
        try:
            f = open(tmp, "wb")  # noqa: SIM115 - closed below before the rename
        except OSError as exc:
            raise ExportError(f"cannot write {path}: {exc.strerror or exc}") from None
        try:
            yield f
        finally:
            f.close()


def atomic_write_bytes(path: pathlib.Path, data: bytes) -> None:
    with atomic_writer(path) as f:
        f.write(data)
