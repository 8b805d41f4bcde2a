"""Small helpers shared by the refinement modules: a cache of sparse refinement results.

Refinement chains (one sparse matrix and one fine topology per level) are costly to build
and are asked for again and again with the same cage (levels, tolerance searches, limit
queries). :class:`SizedLRU` keeps the recent ones, bounded both by the number of entries
and by the stored size (matrix nonzeros plus fine face corners, see :func:`stored_size`),
so a sweep over many cages or interval sets cannot pile up gigabytes.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

import scipy.sparse as sp

__all__ = ["SizedLRU", "stored_size"]

V = TypeVar("V")


def stored_size(value: Any) -> int:
    """What a cached refinement value holds: nonzeros plus fine corners.

    A refinement step (anything with a sparse ``matrix`` and a ``topology``) counts its
    matrix nonzeros plus the fine topology's face corners; a tuple counts its items; a
    bare sparse matrix its nonzeros; anything else 0.
    """
    if isinstance(value, tuple):
        return sum(stored_size(v) for v in value)
    if sp.issparse(value):
        return int(value.nnz)
    matrix = getattr(value, "matrix", None)
    topology = getattr(value, "topology", None)
    if matrix is not None and topology is not None and sp.issparse(matrix):
        return int(matrix.nnz) + int(topology.n_corners)
    return 0


class SizedLRU(Generic[V]):
    """A least-recently-used cache bounded by entries and by total :func:`stored_size`.

    The newest entry is always kept, even when alone it is over ``max_size``: the caller
    has just built it and is about to use it. ``data``, ``hits`` and ``misses`` are public
    so tests can observe the cache.
    """

    def __init__(
        self,
        max_entries: int,
        max_size: int,
        size: Callable[[V], int] = stored_size,
    ) -> None:
        self.data: OrderedDict[Hashable, V] = OrderedDict()
        self.max_entries = max_entries
        self.max_size = max_size
        self.size = size
        self.hits = 0
        self.misses = 0

    def get(self, key: Hashable) -> V | None:
        """The cached value (now the most recent), or None."""
        v = self.data.get(key)
        if v is None:
            self.misses += 1
            return None
        self.hits += 1
        self.data.move_to_end(key)
        return v

    def put(self, key: Hashable, value: V) -> None:
        """Store ``value`` as the most recent entry, evicting the oldest while over a bound."""
        self.data[key] = value
        self.data.move_to_end(key)
        while len(self.data) > 1 and (
            len(self.data) > self.max_entries
            or sum(self.size(v) for v in self.data.values()) > self.max_size
        ):
            self.data.popitem(last=False)

    def clear(self) -> None:
        """Forget every entry and reset the hit counters."""
        self.data.clear()
        self.hits = self.misses = 0
