"""Refinement machinery shared by every subdivision scheme: rules, tags, caching, stencils.

A scheme is a *weight rule*: a function of the coarse topology and its tags returning the
fine topology, the sparse subdivision matrix S (V_fine x V_coarse, rows sum to 1) and the
fine tags. Scheme modules register their rule with :func:`register_rule` when imported (this
module imports no scheme: :mod:`cgdsl.kernel.subdivision` imports them all).
:func:`refine` dispatches to the registered rule and caches the result keyed by the
topology's content, the scheme, its tags and its options, so that refining moved vertices
again costs only ``S @ X``. :func:`refine_levels` chains levels and caches the chain;
:func:`stencil_table` composes it into one matrix (cached too). Budgets are checked before
anything is allocated (:func:`check_budget`). The topology splits the rules use live in
:mod:`.quad_split` and :mod:`.dual_split`.

Refinement runs without numpy's huge-page advice (see :func:`_no_hugepage_madvise`), measured
to cut the cold cost of deep levels (bench/bench_subdivision.py, bench/bench_doo_sabin.py).

Pure numpy/scipy; imports nothing but :mod:`cgdsl.errors` and the topology modules.
"""

from __future__ import annotations

import hashlib
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from cgdsl.errors import BudgetError, ParameterError, TopologyError
from cgdsl.kernel.subdivision.sparse_util import SizedLRU
from cgdsl.kernel.subdivision.topology import Topology

__all__ = [
    "Tags",
    "RefineResult",
    "register_rule",
    "refine",
    "refine_levels",
    "subdivide_points",
    "stencil_table",
    "predict_size",
    "MAX_OUTPUT_VERTICES",
    "MAX_MATRIX_ENTRIES",
    "clear_cache",
]


#: Refuse refinements whose output would exceed this many vertices. Measured (peak RSS,
#: VmHWM, of a fresh process, bench/bench_doo_sabin.py): a cold level-7 torus chain (2.1 M
#: output vertices: topology of every level, matrices, positions) peaks at 642 MB with
#: Catmull-Clark and 412 MB with Doo-Sabin, about 0.3 kB per output vertex; so this is
#: ~1.5 GB, leaving room for the consumers of the mesh. (An earlier figure of 0.9 kB came
#: from ru_maxrss of a child of a large process, which inherits the parent's peak.)
MAX_OUTPUT_VERTICES = 5_000_000


#: Refuse one step whose matrix S would hold more entries than this (12 bytes each, 1.2
#: GB). Face-average rules give every corner of an n-gon n entries, so one huge face
#: costs n**2 entries while adding only n vertices: the vertex budget alone misses it.
MAX_MATRIX_ENTRIES = 100_000_000




@dataclass(frozen=True, eq=False)
class Tags:
    """Per-component subdivision tags aligned with a topology.

    Attributes:
        edge_sharpness: (E,) float >= 0 aligned with ``topology.edges`` (inf = sharp
            crease), or None for all smooth.
        vertex_sharpness: (V,) float >= 0 (corner sharpness, inf = sharp corner), or None.
        extra: scheme-specific per-component data (knot intervals, cutting parameters),
            arrays only; rules that do not know a key ignore it.
    """

    edge_sharpness: np.ndarray | None = None
    vertex_sharpness: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def digest(self) -> str:
        h = hashlib.blake2b(digest_size=16)
        for name, arr in (("e", self.edge_sharpness), ("v", self.vertex_sharpness)):
            h.update(name.encode())
            if arr is not None:
                a = np.asarray(arr)
                h.update(repr(a.shape).encode())
                if a.size and np.any(a != 0):
                    h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        for key in sorted(self.extra):
            h.update(key.encode())
            h.update(np.ascontiguousarray(self.extra[key]).tobytes())
        return h.hexdigest()


@dataclass(frozen=True, eq=False)
class RefineResult:
    """One refinement step: fine topology, S (CSR, V_fine x V_coarse), fine tags, maps.

    Unpacks as the contract's pair: ``fine_topology, S = refine(topology, scheme, tags)``.
    """

    topology: Topology
    matrix: sp.csr_matrix
    tags: Tags
    maps: Any = None

    def __iter__(self) -> Iterator[Any]:
        return iter((self.topology, self.matrix))


#: A weight rule: (topology, tags, options) -> RefineResult.
Rule = Callable[[Topology, Tags, dict[str, Any]], RefineResult]


#: (vertices, faces, corners) of one refinement, for the budget check before allocation.
SizeRule = Callable[[int, int, int, int], tuple[int, int, int, int]]


_RULES: dict[str, tuple[Rule, SizeRule]] = {}


def register_rule(name: str, rule: Rule, size_rule: SizeRule) -> None:
    """Register a scheme's weight rule under ``name`` (additive; later names override).

    ``size_rule(V, E, F, H) -> (V', E', F', H')`` predicts the fine counts so budgets are
    checked before anything is allocated.
    """
    _RULES[name] = (rule, size_rule)


def _quad_size(V: int, E: int, F: int, H: int) -> tuple[int, int, int, int]:
    return F + E + V, 2 * E + H, H, 4 * H


def _dual_size(V: int, E: int, F: int, H: int) -> tuple[int, int, int, int]:
    # Upper bounds (closed mesh): H vertices, F + E + V faces, 2H + ... corners.
    return H, 2 * E + H, F + E + V, H + 4 * E + H


QUAD_SIZE: SizeRule = _quad_size


DUAL_SIZE: SizeRule = _dual_size


def predict_size(topology: Topology, scheme: str, levels: int) -> list[int]:
    """Predicted fine vertex counts after 1..levels steps (no allocation)."""
    if scheme not in _RULES:
        raise ParameterError(f"unknown subdivision scheme {scheme!r}; known: {sorted(_RULES)}")
    size_rule = _RULES[scheme][1]
    counts = (topology.n_vertices, topology.n_edges, topology.n_faces, topology.n_corners)
    out = []
    for _ in range(levels):
        counts = size_rule(*counts)
        out.append(counts[0])
    return out


def check_budget(topology: Topology, scheme: str, levels: int) -> None:
    """Raise BudgetError if ``levels`` steps would exceed :data:`MAX_OUTPUT_VERTICES`."""
    if levels < 0:
        raise ParameterError(f"levels must be >= 0, got {levels}")
    if levels > 64:
        raise BudgetError(f"{levels} subdivision levels is absurd: the output would not fit")
    counts = predict_size(topology, scheme, levels)
    for k, n in enumerate(counts, start=1):
        if n > MAX_OUTPUT_VERTICES:
            raise BudgetError(
                f"{scheme}: level {k} would have {n:,} vertices, over the budget of "
                f"{MAX_OUTPUT_VERTICES:,} (ask for at most {k - 1} levels)"
            )


_TOPO_DIGESTS: weakref.WeakKeyDictionary[Topology, str] = weakref.WeakKeyDictionary()


def topology_digest(topology: Topology) -> str:
    """A content hash of the face lists (two equal meshes share cached matrices)."""
    d = _TOPO_DIGESTS.get(topology)
    if d is None:
        h = hashlib.blake2b(digest_size=16)
        h.update(np.int64(topology.n_vertices).tobytes())
        h.update(topology.face_offsets.tobytes())
        h.update(topology.face_vertices.tobytes())
        d = h.hexdigest()
        _TOPO_DIGESTS[topology] = d
    return d


# Refinement chains by (topology digest, scheme, tags, options), bounded by entries and
# by stored nonzeros (the newest entry is always kept).
_CACHE: SizedLRU[Any] = SizedLRU(max_entries=32, max_size=60_000_000)


def clear_cache() -> None:
    """Forget every cached refinement (benchmarks use it for cold runs)."""
    _CACHE.clear()


@contextmanager
def _no_hugepage_madvise() -> Iterator[None]:
    """Refine without numpy's transparent-huge-page madvise, restoring it afterwards.

    Refinement allocates many large arrays and touches each once. With the common kernel
    setting ``defrag=madvise`` every first touch of a hugepage-advised array may stall in
    direct memory compaction: measured on this machine, one level-7 quad_split took 1.9 s
    of CPU with the advice and 0.6 s without. Not thread-safe (a process-wide flag), like
    the numpy switch itself.
    """
    try:
        from numpy._core import multiarray as _ma
    except ImportError:  # pragma: no cover - numpy 1.x
        from numpy.core import multiarray as _ma  # type: ignore[no-redef]
    setter = getattr(_ma, "_set_madvise_hugepage", None)
    if setter is None:  # pragma: no cover
        yield
        return
    previous = setter(False)
    try:
        yield
    finally:
        setter(previous)


def _options_key(options: dict[str, Any]) -> tuple:
    return tuple(sorted((k, repr(v)) for k, v in options.items()))


def refine(
    topology: Topology, scheme: str = "catmull-clark", tags: Tags | None = None, **options: Any
) -> RefineResult:
    """One refinement step with the named scheme's weight rule (cached).

    Args:
        topology: the coarse topology.
        scheme: a registered rule name ("catmull-clark", "doo-sabin", ...).
        tags: sharpness and scheme data aligned with ``topology``.
        **options: scheme options (e.g. ``boundary="edge-and-corner"``).

    Returns:
        :class:`RefineResult` with S in CSR form (rows sum to 1).
    """
    if scheme not in _RULES:
        raise ParameterError(f"unknown subdivision scheme {scheme!r}; known: {sorted(_RULES)}")
    tags = tags or Tags()
    check_budget(topology, scheme, 1)
    key = ("step", topology_digest(topology), scheme, tags.digest(), _options_key(options))
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    with _no_hugepage_madvise():
        result = _RULES[scheme][0](topology, tags, options)
    _CACHE.put(key, result)
    return result


def refine_levels(
    topology: Topology,
    scheme: str = "catmull-clark",
    levels: int = 1,
    tags: Tags | None = None,
    **options: Any,
) -> tuple[RefineResult, ...]:
    """``levels`` refinement steps; the chain is cached as a whole.

    Returns:
        One :class:`RefineResult` per level (the last one holds the final topology).
        Apply them with :func:`subdivide_points`, or compose the matrices for a stencil
        table (``S_k @ ... @ S_1``).
    """
    tags = tags or Tags()
    check_budget(topology, scheme, levels)
    key = (
        "chain",
        topology_digest(topology),
        scheme,
        levels,
        tags.digest(),
        _options_key(options),
    )
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    steps = []
    topo, cur_tags = topology, tags
    with _no_hugepage_madvise():
        for _ in range(levels):
            # Intermediate levels are not cached one by one: the chain entry holds them.
            step = _RULES[scheme][0](topo, cur_tags, options)
            steps.append(step)
            topo, cur_tags = step.topology, step.tags
    out = tuple(steps)
    _CACHE.put(key, out)
    return out


def stencil_table(
    topology: Topology,
    scheme: str = "catmull-clark",
    levels: int = 1,
    tags: Tags | None = None,
    **options: Any,
) -> sp.csr_matrix:
    """The composed matrix S_levels @ ... @ S_1 (V_fine x V_coarse), cached.

    One product maps cage vertices straight to the last level (a stencil table, like
    OpenSubdiv's Far::StencilTable). Measured on the 16x8 torus (bench/bench_subdivision.py)
    applying the per-level matrices in sequence is about twice as fast as this composed
    table, whose rows are denser; the table is for repeated evaluation of a few rows or
    for callers that want one matrix.
    """
    steps = refine_levels(topology, scheme, levels, tags, **options)
    tags = tags or Tags()
    key = (
        "table",
        topology_digest(topology),
        scheme,
        levels,
        tags.digest(),
        _options_key(options),
    )
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    if not steps:
        table = sp.identity(topology.n_vertices, format="csr")
    else:
        table = steps[0].matrix
        for s in steps[1:]:
            table = s.matrix @ table
        table = table.tocsr()
    _CACHE.put(key, table)
    return table


def subdivide_points(steps: tuple[RefineResult, ...], points: np.ndarray) -> np.ndarray:
    """Apply a chain of refinement matrices to per-vertex data (V, d) in sequence."""
    x = np.asarray(points, dtype=np.float64)
    if steps and x.shape[0] != steps[0].matrix.shape[1]:
        raise TopologyError(
            f"{x.shape[0]} points given for a mesh of {steps[0].matrix.shape[1]} vertices"
        )
    with _no_hugepage_madvise():
        for s in steps:
            x = s.matrix @ x
    return x


def coo_to_csr(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, shape: tuple[int, int]):
    """Assemble a CSR matrix from COO triplets, summing duplicates, int32 where safe."""
    idx_dtype = np.int32 if max(shape) < 2**31 - 1 and len(rows) < 2**31 - 1 else np.int64
    m = sp.csr_matrix(
        (vals, (rows.astype(idx_dtype, copy=False), cols.astype(idx_dtype, copy=False))),
        shape=shape,
    )
    m.sum_duplicates()
    return m
