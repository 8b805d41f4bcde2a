"""Array helpers shared by every kernel package.

Kernel values are immutable: arrays handed out are marked read-only. Large buffers
written once in order may ask for transparent huge pages (:func:`hugepage_madvise`).
Imports only numpy.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

__all__ = ["hugepage_madvise", "read_only"]


def read_only(a: np.ndarray) -> np.ndarray:
    """Mark ``a`` read-only in place and return it (kernel arrays are immutable values)."""
    a.setflags(write=False)
    return a


@contextmanager
def hugepage_madvise(on: bool) -> Iterator[None]:
    """numpy's transparent-huge-page advice for the arrays allocated inside, then restored.

    Refinement allocates many large arrays and touches each once. With the common kernel
    setting ``defrag=madvise`` every first touch of a hugepage-advised array may stall in
    direct memory compaction: measured on this machine, one level-7 quad_split took 1.9 s
    of CPU with the advice and 0.6 s without, and a cold level-7 Doo-Sabin chain varies
    between 0.14 and 0.47 s with it (0.26 s without). So refinement runs without it
    (``refine``), and a rule turns it on only for the few large buffers
    it writes in one sequential pass (the Catmull-Clark CSR arrays: a cold level-7 torus
    chain 0.25 s of CPU without the advice, 0.12-0.2 s with it everywhere). Not
    thread-safe (a process-wide flag), like the numpy switch itself.
    """
    try:
        from numpy._core import multiarray as _ma
    except ImportError:  # pragma: no cover - numpy 1.x
        from numpy.core import multiarray as _ma  # type: ignore[no-redef]
    setter = getattr(_ma, "_set_madvise_hugepage", None)
    if setter is None:  # pragma: no cover
        yield
        return
    previous = setter(on)
    try:
        yield
    finally:
        setter(previous)
