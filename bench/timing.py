"""Best-of-N wall-clock timing shared by the benchmark scripts.

The scripts run as ``.venv/bin/python bench/<script>.py``, so this folder is on sys.path
and they import this module as ``timing``. The minimum of several runs is the figure
least disturbed by other work on the machine (the cores are shared).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def best_time_and_result(fn: Callable[[], T], repeat: int = 3) -> tuple[float, T]:
    """The shortest wall time in seconds of ``repeat`` calls of ``fn`` (at least one)
    and the result of the last call."""
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def best_time(fn: Callable[[], object], repeat: int = 3) -> float:
    """The shortest wall time in seconds of ``repeat`` calls of ``fn``."""
    return best_time_and_result(fn, repeat)[0]
