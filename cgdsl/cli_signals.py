"""SIGTERM for the command line: the default action while scripts are evaluated, an
exception while files are written (so staging folders and temporary files are removed).

A Python signal handler cannot run while manifold3d holds the GIL (measured: 133-200 s
before a handler ran), so the handler is installed only around writing. Imports only the
standard library.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["Terminated", "on_sigterm", "sigterm_cleans_up"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread (a BaseException: no handler swallows it)."""


def on_sigterm(signum: int, frame: Any) -> None:
    """The SIGTERM handler used while writing: raise :class:`Terminated`."""
    raise Terminated()


@contextmanager
def sigterm_cleans_up() -> Iterator[None]:
    """While writing: SIGTERM raises (cleanup runs) instead of ending the process."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
