"""Reading input files (scripts, meshes, knot files) without blocking or exhausting memory.

Only regular files are read: a named pipe (FIFO) blocks a reader forever and a device
such as ``/dev/zero`` never ends, so both are refused before opening. The size is bounded
(checked on ``stat`` and again while reading, for files that grow). Every failure is an
:class:`~cgdsl.errors.ImportFailed` (or :class:`~cgdsl.errors.BudgetError` for size) that
names the file; no OSError, RuntimeError (a symlink loop) or MemoryError escapes.

Imports only :mod:`cgdsl.errors` (every layer that reads files may use it).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cgdsl.errors import BudgetError, ImportFailed

__all__ = ["read_regular_bytes", "MAX_INPUT_BYTES"]

#: Largest input file read (scripts and knot files; mesh files have their own limit).
MAX_INPUT_BYTES = 256 << 20


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


def read_regular_bytes(path: Path, max_bytes: int = MAX_INPUT_BYTES, what: str = "file"
                       ) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Raises:
        ImportFailed: missing, not a regular file, unreadable (message names the path).
        BudgetError: larger than ``max_bytes``.
    """
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ImportFailed(f"{path}: no such file") from None
    except (OSError, RuntimeError, ValueError) as exc:  # ELOOP, ENAMETOOLONG, NUL byte
        raise ImportFailed(f"{path}: cannot read ({_why(exc)})") from None
    if stat.S_ISDIR(info.st_mode):
        raise ImportFailed(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(info.st_mode):
        raise ImportFailed(f"{path}: not a regular file (a pipe or a device); "
                           f"only regular files are read")
    if info.st_size > max_bytes:
        raise BudgetError(f"{path}: {info.st_size:,} bytes is more than the {max_bytes:,} "
                          f"bytes a {what} may have")
    try:
        # O_NONBLOCK: should the file have been swapped for a FIFO since the stat
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except (OSError, RuntimeError, ValueError) as exc:
        raise ImportFailed(f"{path}: cannot read ({_why(exc)})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ImportFailed(f"{path}: not a regular file (a pipe or a device)")
        chunks: list[bytes] = []
        total = 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > max_bytes:
                raise BudgetError(f"{path}: more than the {max_bytes:,} bytes a {what} may have")
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise ImportFailed(f"{path}: cannot read ({_why(exc)})") from None
    finally:
        os.close(fd)
