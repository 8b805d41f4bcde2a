"""Staging folders of a build: created per build, removed after it, and cleaned up after a
build that was killed (SIGKILL, power loss) left one behind.

A build writes every export into ``OUT/.cgdsl-staging-<pid>-<random>/`` and renames them into
place only when all succeeded (:mod:`cgdsl.eval.build`). The folder holds a lock file on which
the building process keeps an exclusive ``flock``; the kernel drops the lock when the process
ends, however it ends. So the next build in the same output folder removes every staging
folder whose lock can be taken (its builder is gone), or, before the lock file exists, whose
pid is not a running process. Folders of running builds are left alone. Folders named by
cgdsl versions before the lock (``.cgdsl-staging-<random>``) are removed when older than
an hour. No export is ever written into an existing staging folder: each build makes a new
one, and export names and output folders inside one are refused (:func:`is_staging_path`).

Part of eval's build step (file I/O only); imports nothing of cgdsl but the error types.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path, PurePath

try:
    import fcntl
except ImportError:  # pragma: no cover  (Windows: the pid test alone)
    fcntl = None  # type: ignore[assignment]

__all__ = ["PREFIX", "LOCK_NAME", "is_staging_path", "remove_stale", "staging_folder"]

PREFIX = ".cgdsl-staging-"
#: The lock file inside a staging folder (no export can have this name: it has no suffix
#: of a known format).
LOCK_NAME = ".cgdsl-lock"
_NAME = re.compile(re.escape(PREFIX) + r"(\d+)-")
_LEGACY_AGE_S = 3600.0


def is_staging_path(path: PurePath) -> bool:
    """Whether any component of ``path`` is named like a staging folder."""
    return any(part.startswith(PREFIX) for part in path.parts)


def _pid_running(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    except (OverflowError, OSError):
        return False
    return True


def _try_lock(fd: int) -> bool:
    """Take the exclusive lock on ``fd`` without waiting; False when another holds it."""
    if fcntl is None:  # pragma: no cover
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def _remove_if_stale(folder: Path) -> bool:
    try:
        st = os.lstat(folder)
    except OSError:
        return False
    import stat

    if not stat.S_ISDIR(st.st_mode):
        return False  # never follow a link named like a staging folder
    match = _NAME.match(folder.name)
    lock = folder / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDWR | getattr(os, "O_NOFOLLOW", 0))
    except FileNotFoundError:
        fd = -1
    except OSError:
        return False
    try:
        if fd >= 0 and fcntl is not None:
            stale = _try_lock(fd)  # held: a running build
        elif match:
            stale = not _pid_running(int(match.group(1)))
        else:  # an older cgdsl's folder: no pid, no lock
            stale = time.time() - st.st_mtime > _LEGACY_AGE_S
        if stale:
            shutil.rmtree(folder, ignore_errors=True)
        return stale
    finally:
        if fd >= 0:
            os.close(fd)


def remove_stale(root: Path) -> list[Path]:
    """Remove the staging folders in ``root`` left by builds that are no longer running;
    returns the folders removed (errors are ignored: a folder that cannot be removed stays)."""
    removed: list[Path] = []
    try:
        entries = [e for e in os.listdir(root) if e.startswith(PREFIX)]
    except OSError:
        return removed
    for name in sorted(entries):
        folder = Path(root) / name
        if _remove_if_stale(folder):
            removed.append(folder)
    return removed


@contextmanager
def staging_folder(root: Path) -> Iterator[Path]:
    """A new staging folder in ``root``, locked by this process, removed on exit.

    Stale staging folders in ``root`` are removed first. Raises OSError when the folder
    cannot be made.
    """
    remove_stale(root)
    folder = Path(tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-", dir=root))
    fd = -1
    try:
        # locked under another name first, then renamed: a cleaner never finds the lock
        # file unlocked while this build runs (before the rename the pid test applies)
        fd = os.open(folder / (LOCK_NAME + ".new"), os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o600)
        _try_lock(fd)
        os.rename(folder / (LOCK_NAME + ".new"), folder / LOCK_NAME)
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
        if fd >= 0:
            os.close(fd)
