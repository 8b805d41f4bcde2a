"""Best-of-N wall-clock timing and fresh-process peak memory shared by the benchmarks.

The scripts run as ``.venv/bin/python bench/<script>.py``, so this folder is on sys.path
and they import this module as ``timing``. The minimum of several runs is the figure
least disturbed by other work on the machine (the cores are shared).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def best_time_and_result(
    fn: Callable[[], T], repeat: int = 3, clock: Callable[[], float] = time.perf_counter
) -> tuple[float, T]:
    """The shortest time in seconds (wall, or ``clock``: time.process_time for CPU) of
    ``repeat`` calls of ``fn`` (at least one) and the result of the last call."""
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out


def best_time(fn: Callable[[], object], repeat: int = 3) -> float:
    """The shortest wall time in seconds of ``repeat`` calls of ``fn``."""
    return best_time_and_result(fn, repeat)[0]


def fresh_peak_memory_mb(scheme: str, level: int) -> float:
    """Peak RSS (VmHWM, MB) of a fresh process refining the 16 x 8 torus cold.

    The child resets its high-water mark first: a child of a large process inherits the
    parent's peak in ru_maxrss, which would make every figure the parent's size.
    """
    here = str(Path(__file__).resolve().parent)
    code = (
        "open('/proc/self/clear_refs', 'w').write('5');"
        f"import sys; sys.path.insert(0, {here!r});"
        "from bench_subdivision import torus;"
        "from cgdsl.kernel.subdivision.refine import refine_levels, subdivide_points;"
        "from cgdsl.kernel.subdivision.topology import topology_from_faces;"
        "X, f = torus(); t = topology_from_faces(faces=f);"
        f"P = subdivide_points(refine_levels(t, {scheme!r}, {level}), X);"
        "print([ln.split()[1] for ln in open('/proc/self/status') if ln.startswith('VmHWM')][0])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1]) / 1024.0
