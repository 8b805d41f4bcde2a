"""Tests of cgdsl.kernel.subdivision.sparse_util: the bounded LRU of refinement results."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from cgdsl.kernel.subdivision.refine import refine_levels
from cgdsl.kernel.subdivision.sparse_util import SizedLRU, stored_size
from cgdsl.kernel.subdivision.topology import topology_from_faces

CUBE_FACES = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def test_stored_size_counts_nonzeros_and_fine_corners() -> None:
    cube = topology_from_faces(faces=CUBE_FACES)
    (step,) = refine_levels(cube, "catmull-clark", 1)
    # one Catmull-Clark level of the cube: 24 quads, 96 corners
    assert step.topology.n_corners == 96
    assert stored_size(step) == step.matrix.nnz + 96
    assert stored_size((step, step)) == 2 * stored_size(step)
    assert stored_size(sp.identity(5, format="csr")) == 5
    assert stored_size(np.ones(3)) == 0


def test_lru_evicts_the_least_recently_used() -> None:
    cache: SizedLRU[int] = SizedLRU(max_entries=2, max_size=10**9, size=lambda v: 0)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # "a" is now newer than "b"
    cache.put("c", 3)
    assert list(cache.data) == ["a", "c"]
    assert cache.get("b") is None
    assert (cache.hits, cache.misses) == (1, 1)
    cache.clear()
    assert not cache.data and cache.hits == cache.misses == 0


def test_lru_size_bound_keeps_the_newest_entry() -> None:
    cache: SizedLRU[int] = SizedLRU(max_entries=10, max_size=5, size=lambda v: v)
    cache.put("small", 2)
    cache.put("medium", 3)
    assert list(cache.data) == ["small", "medium"]  # 5 <= 5
    cache.put("big", 100)  # over the bound alone: still kept, the others go
    assert list(cache.data) == ["big"]
