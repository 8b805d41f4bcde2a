"""Refinement machinery shared by every subdivision scheme (cgdsl.kernel.refine).

Two topology splits, each computed once and vectorized over all faces:

* :func:`quad_split` -- the Catmull-Clark split: every face of degree n becomes n quads.
* :func:`dual_split` -- the Doo-Sabin / affine-frame split: one fine vertex per coarse
  face corner; faces from faces (F), from interior edges (E, quads) and from vertices (V).

A scheme is a *weight rule*: a function of the coarse topology and its tags returning the
fine topology, the sparse subdivision matrix S (V_fine x V_coarse, rows sum to 1) and the
fine tags. :func:`refine` dispatches to the registered rule and caches the result keyed by
the topology's content, the scheme, its tags and its options, so that refining moved
vertices again costs only ``S @ X``. :func:`refine_levels` chains levels and caches the
chain; :func:`stencil_table` composes it into one matrix (cached too).

The fine topologies of both splits are written directly from the coarse arrays (twins
and the sorted edge list known combinatorially: no sort of the fine edges, no
re-validation) and build their arrays group by group on first use; their vertex rings are
derived from the coarse rings. Refinement runs without numpy's huge-page advice (see
:func:`_no_hugepage_madvise`). All measured to cut the cold cost of deep levels
(bench/bench_subdivision.py, bench/bench_doo_sabin.py).

Pure numpy/scipy; imports nothing but :mod:`cgdsl.errors` and the topology module.
"""

from __future__ import annotations

import hashlib
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property, partial
from typing import Any

import numpy as np
import scipy.sparse as sp

from cgdsl.errors import BudgetError, ParameterError, TopologyError
from cgdsl.kernel.sparse_util import SizedLRU
from cgdsl.kernel.topology import Topology

__all__ = [
    "QuadSplitMaps",
    "DualSplitMaps",
    "Tags",
    "RefineResult",
    "quad_split",
    "dual_split",
    "vertex_rings",
    "face_corner_pairs",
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


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------
# Topology helpers
# --------------------------------------------------------------------------------------

#: Vertex rings per topology object (quad_split derives the fine rings from the coarse
#: ones in O(H) instead of walking them again).
_RINGS: weakref.WeakKeyDictionary[Topology, tuple[np.ndarray, np.ndarray]] = (
    weakref.WeakKeyDictionary()
)
#: Fine topologies whose rings can be derived from their parent's on demand (the last
#: level of a chain usually never needs them).
_PENDING_RINGS: weakref.WeakKeyDictionary[
    Topology, Callable[[], tuple[np.ndarray, np.ndarray]]
] = (
    weakref.WeakKeyDictionary()
)


def vertex_rings(topology: Topology) -> tuple[np.ndarray, np.ndarray]:
    """The corners around every vertex, in rotation order.

    The successor of corner h (at vertex v) is ``twin(prev(h))``: the corner of v in the
    face across the edge entering h. For a boundary vertex the ring starts at the corner
    whose outgoing edge is the boundary edge and ends at the corner whose incoming edge
    is the other boundary edge, so every ring is one fan with no gap inside.

    In ring order the outgoing neighbour of corner c_i is ``face_vertices[next(c_i)]`` and
    face(c_i) lies between the neighbours of c_i and c_{i+1}.

    Returns:
        (offsets (V+1,), corners (H,)): ring of vertex v is corners[offsets[v]:offsets[v+1]].
    """
    cached = _RINGS.get(topology)
    if cached is not None:
        return cached
    pending = _PENDING_RINGS.pop(topology, None)
    if pending is not None:
        out = pending()
        _RINGS[topology] = out
        return out
    t = topology
    H = t.n_corners
    V = t.n_vertices
    nf = t.vertex_face_count
    offsets = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(nf, out=offsets[1:])
    start = np.empty(V, dtype=np.int64)
    start[t.face_vertices] = np.arange(H, dtype=np.int64)
    bnd = np.flatnonzero(t.corner_twin < 0)
    start[t.face_vertices[bnd]] = bnd
    # Walk all rings at once, one step per ring position; vertices sorted by decreasing
    # face count so the still-active ones are a prefix (total work H, not V * max valence).
    order = np.argsort(-nf, kind="stable")
    counts = nf[order]
    succ = t.corner_twin[t.corner_prev]
    ring = np.empty(H, dtype=np.int64)
    cur = start[order]
    base = offsets[order]
    for k in range(int(counts[0]) if V else 0):
        active = int(np.searchsorted(-counts, -k, side="left"))  # counts > k
        cur = cur[:active]
        ring[base[:active] + k] = cur
        cur = succ[cur]
    out = (_ro(offsets), _ro(ring))
    _RINGS[topology] = out
    return out


def face_corner_pairs(topology: Topology) -> tuple[np.ndarray, np.ndarray]:
    """All ordered pairs (h, g) of corners of the same face, h-major.

    Length sum(n_f^2). Used to spread a face-point (face average) weight over the face's
    vertices without forming an intermediate matrix.
    """
    t = topology
    n_of_h = t.face_sizes[t.corner_face]
    h = np.repeat(np.arange(t.n_corners, dtype=np.int64), n_of_h)
    block_start = np.repeat(np.cumsum(n_of_h) - n_of_h, n_of_h)
    local = np.arange(len(h), dtype=np.int64) - block_start
    g = t.face_offsets[t.corner_face[h]] + local
    return h, g


# --------------------------------------------------------------------------------------
# Catmull-Clark split
# --------------------------------------------------------------------------------------


class QuadSplitMaps:
    """Where the fine vertices and faces of :func:`quad_split` come from.

    Fine vertex order: F face points (fine vertex f is the point of coarse face f), then
    E edge points (fine vertex F + e for coarse edge e), then V vertex points (fine vertex
    F + E + v for coarse vertex v).
    Fine face h (one per coarse corner h) is the quad
    ``[vertex point of v_h, edge point of edge(h), face point of face(h), edge point of
    edge(prev(h))]``, counter-clockwise like its parent.

    The index arrays are computed on first use (refinement itself never needs them).

    Attributes:
        face_point: (F,) fine index of each coarse face's point (= arange(F)).
        edge_point: (E,) fine index of each coarse edge's point.
        vertex_point: (V,) fine index of each coarse vertex's point.
        fine_face_parent: (H,) coarse face of each fine face.
        fine_face_corner: (H,) coarse corner of each fine face (= arange(H)).
        fine_vertex_kind: (V_fine,) int8, 0 = face point, 1 = edge point, 2 = vertex point.
        fine_vertex_parent: (V_fine,) index of the coarse face/edge/vertex it comes from.
        fine_edge_parent: (E_fine,) coarse edge of each fine edge (split halves), or -1
            for the fine edges inside a coarse face.
    """

    def __init__(self, coarse: Topology):
        self._coarse = coarse
        self.n_faces = coarse.n_faces
        self.n_edges = coarse.n_edges
        self.n_vertices = coarse.n_vertices

    @cached_property
    def face_point(self) -> np.ndarray:
        return _ro(np.arange(self.n_faces, dtype=np.int64))

    @cached_property
    def edge_point(self) -> np.ndarray:
        return _ro(self.n_faces + np.arange(self.n_edges, dtype=np.int64))

    @cached_property
    def vertex_point(self) -> np.ndarray:
        return _ro(self.n_faces + self.n_edges + np.arange(self.n_vertices, dtype=np.int64))

    @cached_property
    def fine_face_parent(self) -> np.ndarray:
        return self._coarse.corner_face

    @cached_property
    def fine_face_corner(self) -> np.ndarray:
        return _ro(np.arange(self._coarse.n_corners, dtype=np.int64))

    @cached_property
    def fine_vertex_kind(self) -> np.ndarray:
        F, E, V = self.n_faces, self.n_edges, self.n_vertices
        return _ro(np.repeat(np.array([0, 1, 2], np.int8), [F, E, V]))

    @cached_property
    def fine_vertex_parent(self) -> np.ndarray:
        F, E, V = self.n_faces, self.n_edges, self.n_vertices
        return _ro(np.concatenate([np.arange(F), np.arange(E), np.arange(V)]).astype(np.int64))

    @cached_property
    def fine_edge_parent(self) -> np.ndarray:
        H = self._coarse.n_corners
        return _ro(
            np.concatenate([np.full(H, -1, np.int64), np.repeat(np.arange(self.n_edges), 2)])
        )


def _quad_group_a(t: Topology) -> dict[str, np.ndarray]:
    """Faces of the split: offsets and corner vertices (what an exporter reads)."""
    E, F, H = t.n_edges, t.n_faces, t.n_corners
    fine_fv = np.empty((H, 4), dtype=np.int64)
    np.add(t.face_vertices, F + E, out=fine_fv[:, 0])
    np.add(t.corner_edge, F, out=fine_fv[:, 1])
    fine_fv[:, 2] = t.corner_face
    np.add(t.corner_edge[t.corner_prev], F, out=fine_fv[:, 3])
    return {
        "face_offsets": _ro(np.arange(0, 4 * H + 1, 4, dtype=np.int64)),
        "face_vertices": _ro(fine_fv.ravel()),
    }


def _quad_group_corners(t: Topology) -> dict[str, np.ndarray]:
    """Corner face / next / prev of the split (fine face h owns corners 4h..4h+3)."""
    H = t.n_corners
    base4 = (4 * np.arange(H, dtype=np.int64))[:, None]
    corner_face = np.empty((H, 4), dtype=np.int64)
    corner_face[:] = np.arange(H, dtype=np.int64)[:, None]
    return {
        "corner_face": _ro(corner_face.ravel()),
        "corner_next": _ro((base4 + np.array([1, 2, 3, 0], dtype=np.int64)).ravel()),
        "corner_prev": _ro((base4 + np.array([3, 0, 1, 2], dtype=np.int64)).ravel()),
    }


def _quad_group_b(t: Topology) -> dict[str, np.ndarray]:
    """Twins of the split's half-edges.

    4h+0 (v -> e(h)) twin 4*next(twin h)+3; 4h+1 (e(h) -> face) twin 4*next(h)+2;
    4h+2 (face -> e(prev)) twin 4*prev(h)+1; 4h+3 (e(prev) -> v) twin 4*twin(prev h).
    """
    H = t.n_corners
    nxt, prv, twin = t.corner_next, t.corner_prev, t.corner_twin
    fine_twin = np.empty((H, 4), dtype=np.int64)
    if t.is_closed:  # no boundary: skip the masking passes
        fine_twin[:, 0] = 4 * nxt[twin] + 3
        fine_twin[:, 3] = 4 * twin[prv]
    else:
        has_t = twin >= 0
        fine_twin[:, 0] = np.where(has_t, 4 * nxt[np.where(has_t, twin, 0)] + 3, -1)
        tp = twin[prv]
        fine_twin[:, 3] = np.where(tp >= 0, 4 * tp, -1)
    fine_twin[:, 1] = 4 * nxt + 2
    fine_twin[:, 2] = 4 * prv + 1
    return {"corner_twin": _ro(fine_twin.ravel())}


def _quad_group_c(t: Topology) -> dict[str, np.ndarray]:
    """Edges of the split (sorted by key), corner edges and edge corners."""
    E, F, H = t.n_edges, t.n_faces, t.n_corners
    fv, cf, ce = t.face_vertices, t.corner_face, t.corner_edge
    nxt, prv, edges = t.corner_next, t.corner_prev, t.edges
    h = np.arange(H, dtype=np.int64)
    e_prev = ce[prv]
    # Interior fine edges (face point, edge point), sorted by (face, edge).
    if H == 4 * F:
        # all quads: sort the four edges of each face along a short axis (much faster
        # than a global lexsort); faces are already in order.
        order = (np.argsort(ce.reshape(F, 4), axis=1) + 4 * np.arange(F)[:, None]).ravel()
    else:
        order = np.lexsort((ce, cf))
    rank = np.empty(H, dtype=np.int64)
    rank[order] = h
    is_hi = (fv == edges[ce, 1]).astype(np.int64)  # v_h is the larger end of edge(h)
    is_hi_prev = (fv == edges[e_prev, 1]).astype(np.int64)
    fine_ce = np.empty((H, 4), dtype=np.int64)
    fine_ce[:, 0] = H + 2 * ce + is_hi
    fine_ce[:, 1] = rank
    fine_ce[:, 2] = rank[prv]
    fine_ce[:, 3] = H + 2 * e_prev + is_hi_prev

    fine_edges = np.empty((H + 2 * E, 2), dtype=np.int64)
    fine_edges[:H, 0] = cf[order]
    np.add(ce[order], F, out=fine_edges[:H, 1])
    fine_edges[H:, 0] = np.repeat(F + np.arange(E, dtype=np.int64), 2)
    np.add(edges.ravel(), F + E, out=fine_edges[H:, 1])

    fine_ec = np.empty((H + 2 * E, 2), dtype=np.int64)
    # face -> edge point half-edge of corner h is 4*next(h)+2; the other is 4h+1.
    fine_ec[:H, 0] = (4 * nxt + 2)[order]
    fine_ec[:H, 1] = 4 * order + 1
    c0 = t.edge_corners[:, 0]
    c1 = t.edge_corners[:, 1]
    # half s=0 (to edges[e,0]): lo->hi half-edge (edge pt -> vertex pt) is 4*next(b)+3,
    # the other 4a+0. Half s=1 (to edges[e,1]): 4*next(a)+3 and 4b+0.
    if t.is_closed:
        # edge_corners[e, 0] runs lo -> hi whenever both half-edges exist
        a, b = c0, c1
        fine_ec[H::2, 0] = 4 * nxt[b] + 3
        fine_ec[H::2, 1] = 4 * a
        fine_ec[H + 1 :: 2, 0] = 4 * nxt[a] + 3
        fine_ec[H + 1 :: 2, 1] = 4 * b
    else:
        d0 = fv[c0] == edges[:, 0]
        a = np.where(d0, c0, c1)  # half-edge lo -> hi, or -1
        b = np.where(d0, c1, c0)  # half-edge hi -> lo, or -1
        a_ok, b_ok = a >= 0, b >= 0
        a_s, b_s = np.where(a_ok, a, 0), np.where(b_ok, b, 0)
        x0 = np.where(b_ok, 4 * nxt[b_s] + 3, -1)
        y0 = np.where(a_ok, 4 * a_s, -1)
        x1 = np.where(a_ok, 4 * nxt[a_s] + 3, -1)
        y1 = np.where(b_ok, 4 * b_s, -1)
        fine_ec[H::2, 0] = np.where(x0 >= 0, x0, y0)
        fine_ec[H::2, 1] = np.where(x0 >= 0, y0, -1)
        fine_ec[H + 1 :: 2, 0] = np.where(x1 >= 0, x1, y1)
        fine_ec[H + 1 :: 2, 1] = np.where(x1 >= 0, y1, -1)
    return {
        "corner_edge": _ro(fine_ce.ravel()),
        "edges": _ro(fine_edges),
        "edge_corners": _ro(fine_ec),
    }


_QUAD_GROUPS: dict[str, Callable[[Topology], dict[str, np.ndarray]]] = {
    "face_offsets": _quad_group_a,
    "face_vertices": _quad_group_a,
    "corner_face": _quad_group_corners,
    "corner_next": _quad_group_corners,
    "corner_prev": _quad_group_corners,
    "corner_twin": _quad_group_b,
    "corner_edge": _quad_group_c,
    "edges": _quad_group_c,
    "edge_corners": _quad_group_c,
}


def _lazy_field(name: str) -> property:
    """A Topology field built on first read by its group in ``type(self)._groups``."""

    def get(self: Topology) -> np.ndarray:
        store = self.__dict__
        if name not in store:
            groups = type(self)._groups  # type: ignore[attr-defined]
            store.update(groups[name](store["_source"]))
            if all(n in store for n in groups):
                del store["_source"]  # every array built: let the coarse level go
        return store[name]

    return property(get, doc=f"See :class:`Topology` ({name}); computed on first use.")


class _QuadSplitTopology(Topology):
    """The :func:`quad_split` of a coarse topology, its arrays computed on first use.

    A :class:`Topology` in every respect (same fields, same values); the fields are
    built in four groups (faces; corner face/next/prev; twins; edges) only when read, so
    the last level of a refinement that only needs its faces builds nothing else. Holds a
    reference to the coarse topology until every group is built. Counts and
    closedness are known without building anything.
    """

    _groups = _QUAD_GROUPS

    def __init__(self, coarse: Topology):  # noqa: D107 - frozen base: write the dict
        d = self.__dict__
        d["n_vertices"] = coarse.n_faces + coarse.n_edges + coarse.n_vertices
        d["_source"] = coarse
        d["_counts"] = (2 * coarse.n_edges + coarse.n_corners, coarse.n_corners)
        d["_closed"] = coarse.is_closed

    @property
    def n_edges(self) -> int:
        return self.__dict__["_counts"][0]

    @property
    def n_faces(self) -> int:
        return self.__dict__["_counts"][1]

    @property
    def n_corners(self) -> int:
        return 4 * self.__dict__["_counts"][1]

    @property
    def is_closed(self) -> bool:
        return self.__dict__["_closed"]

    face_offsets = _lazy_field("face_offsets")  # type: ignore[assignment]
    face_vertices = _lazy_field("face_vertices")  # type: ignore[assignment]
    corner_face = _lazy_field("corner_face")  # type: ignore[assignment]
    corner_next = _lazy_field("corner_next")  # type: ignore[assignment]
    corner_prev = _lazy_field("corner_prev")  # type: ignore[assignment]
    corner_twin = _lazy_field("corner_twin")  # type: ignore[assignment]
    corner_edge = _lazy_field("corner_edge")  # type: ignore[assignment]
    edges = _lazy_field("edges")  # type: ignore[assignment]
    edge_corners = _lazy_field("edge_corners")  # type: ignore[assignment]


def quad_split(topology: Topology) -> tuple[Topology, QuadSplitMaps]:
    """Split every face of degree n into n quads (Catmull-Clark topology).

    The fine :class:`Topology` is written directly from the coarse arrays (valid by
    construction, no re-validation), including twins and the sorted edge list, each
    group of arrays on first use:

    * fine edges 0..H-1 join a face point to an edge point (one per coarse corner h:
      face(h) -- edge(h)), sorted by (face, edge);
    * fine edges H + 2e + s are the halves of coarse edge e, from its point to the point
      of its end vertex edges[e, s].

    Returns:
        (fine_topology, maps); see :class:`QuadSplitMaps` for the vertex/face order.
    """
    t = topology
    if 4 * t.n_corners > np.iinfo(np.int64).max // 4:  # pragma: no cover - impossible sizes
        raise BudgetError("quad_split: mesh too large")
    fine = _QuadSplitTopology(t)
    coarse_rings = _RINGS.get(t)
    if coarse_rings is not None:
        _PENDING_RINGS[fine] = partial(_fine_rings, t, coarse_rings)
    return fine, QuadSplitMaps(t)


def _fine_rings(
    t: Topology, coarse: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Rings of the :func:`quad_split` mesh from the coarse rings (see vertex_rings).

    With the fine corners 4h+k of QuadSplitMaps: the ring of face point f is 4h+2 for the
    corners h of f in order; of the point of an interior edge with half-edges a, b it is
    [4a+1, 4 next(b)+3, 4b+1, 4 next(a)+3]; of a boundary edge [4 next(a)+3, 4a+1]; of a
    vertex point 4 * (the coarse ring), starting at the same (boundary) corner.
    """
    c_off, c_ring = coarse
    F, E, H = t.n_faces, t.n_edges, t.n_corners
    nxt = t.corner_next
    a = t.edge_corners[:, 0]
    b = t.edge_corners[:, 1]
    inner = b >= 0
    bs = np.where(inner, b, 0)
    er = np.empty((E, 4), dtype=np.int64)
    er[:, 0] = np.where(inner, 4 * a + 1, 4 * nxt[a] + 3)
    er[:, 1] = np.where(inner, 4 * nxt[bs] + 3, 4 * a + 1)
    er[:, 2] = 4 * bs + 1
    er[:, 3] = 4 * nxt[a] + 3
    ecount = np.where(inner, 4, 2)
    er_flat = er.ravel() if inner.all() else er[np.arange(4)[None, :] < ecount[:, None]]
    counts = np.concatenate([t.face_sizes, ecount, np.diff(c_off)])
    offsets = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    ring = np.concatenate([4 * np.arange(H, dtype=np.int64) + 2, er_flat, 4 * c_ring])
    assert len(ring) == 4 * H and F + E >= 0
    return _ro(offsets), _ro(ring)


def topology_unchecked(
    face_offsets: np.ndarray, face_vertices: np.ndarray, n_vertices: int
) -> Topology:
    """A :class:`Topology` from CSR faces that are valid by construction (no checks).

    Same arrays as :func:`topology_from_faces` (tested equal), without its validation
    passes (repeated vertices, orientation, fans, isolated vertices): one sort of the
    undirected half-edge keys instead of three sorts and a connected-components pass.
    Only for meshes a split produced from a validated one.
    """
    face_offsets = np.asarray(face_offsets, dtype=np.int64)
    fv = np.asarray(face_vertices, dtype=np.int64)
    F = len(face_offsets) - 1
    H = len(fv)
    sizes = np.diff(face_offsets)
    corner_face = np.repeat(np.arange(F, dtype=np.int64), sizes)
    idx = np.arange(H, dtype=np.int64)
    end = face_offsets[1:][corner_face]
    corner_next = idx + 1
    last = corner_next == end
    corner_next[last] = face_offsets[:-1][corner_face[last]]
    corner_prev = np.empty_like(corner_next)
    corner_prev[corner_next] = idx
    v1 = fv[corner_next]
    lo = np.minimum(fv, v1)
    hi = np.maximum(fv, v1)
    ukey = lo * n_vertices + hi
    uorder = np.argsort(ukey, kind="stable")
    us = ukey[uorder]
    new = np.empty(H, dtype=bool)
    new[0] = True
    np.not_equal(us[1:], us[:-1], out=new[1:])
    group_start = np.flatnonzero(new)
    counts = np.diff(np.append(group_start, H))
    E = len(group_start)
    corner_edge = np.empty(H, dtype=np.int64)
    corner_edge[uorder] = np.repeat(np.arange(E, dtype=np.int64), counts)
    first = uorder[group_start]
    edges = np.stack([lo[first], hi[first]], axis=1)
    second = np.where(counts == 2, uorder[np.minimum(group_start + 1, H - 1)], -1)
    swap = (second >= 0) & (fv[first] != edges[:, 0])
    edge_corners = np.stack([np.where(swap, second, first), np.where(swap, first, second)], 1)
    corner_twin = np.full(H, -1, dtype=np.int64)
    both = second >= 0
    corner_twin[first[both]] = second[both]
    corner_twin[second[both]] = first[both]
    return Topology(
        n_vertices=int(n_vertices),
        face_offsets=_ro(face_offsets.copy()),
        face_vertices=_ro(fv.copy()),
        corner_face=_ro(corner_face),
        corner_next=_ro(corner_next),
        corner_prev=_ro(corner_prev),
        corner_twin=_ro(corner_twin),
        corner_edge=_ro(corner_edge),
        edges=_ro(edges),
        edge_corners=_ro(edge_corners),
    )


# --------------------------------------------------------------------------------------
# Doo-Sabin split
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DualSplitMaps:
    """Where the fine vertices and faces of :func:`dual_split` come from.

    Fine vertex h is the point of coarse corner h (n_fine_vertices = H). Fine faces come
    in three blocks, in this order:

    * F-faces: one per coarse face f, the fine vertices of its corners in the same order;
    * E-faces: one per *interior* coarse edge e with half-edges a (v -> w) and b (w -> v):
      the quad ``[next(a), a, next(b), b]``;
    * V-faces: one per vertex with at least 3 faces around it, its corners in
      :func:`vertex_rings` order. Interior vertices give a closed n-gon; a boundary
      vertex with k >= 3 faces gives a k-gon whose closing edge lies on the new boundary.
      Boundary vertices with 1 or 2 faces give no V-face (the fine boundary runs through
      their corners directly).

    Attributes:
        corner_vertex: (H,) coarse vertex of each fine vertex.
        corner_face: (H,) coarse face of each fine vertex.
        n_face_faces, n_edge_faces, n_vertex_faces: block sizes.
        edge_face_edge: (n_edge_faces,) coarse edge of each E-face.
        vertex_face_vertex: (n_vertex_faces,) coarse vertex of each V-face.
        fine_face_kind: (F_fine,) int8, 0 = F-face, 1 = E-face, 2 = V-face.
        fine_face_parent: (F_fine,) coarse face / edge / vertex each fine face comes from.
    """

    corner_vertex: np.ndarray
    corner_face: np.ndarray
    n_face_faces: int
    n_edge_faces: int
    n_vertex_faces: int
    edge_face_edge: np.ndarray
    vertex_face_vertex: np.ndarray
    fine_face_kind: np.ndarray
    fine_face_parent: np.ndarray


def dual_split(topology: Topology) -> tuple[Topology, DualSplitMaps]:
    """Doo-Sabin topology: one fine vertex per coarse corner; F-, E- and V-faces.

    Orientation: the F-face of f runs its corners as f does; an E-face runs each F-face
    edge it shares backwards; a V-face runs corner h to ``twin(prev(h))``, the reverse of
    the E-face edges it shares. So a consistently oriented cage gives a consistently
    oriented fine mesh, and a closed cage a closed one.

    The fine :class:`Topology` is written directly from the coarse arrays (valid by
    construction; twins and the sorted edge list known combinatorially, see
    :class:`_DualPlan`), each group of arrays on first use, and its vertex rings are
    derived from the coarse ones when asked for. The maps are computed on first read too.

    Returns:
        (fine_topology, maps); see :class:`DualSplitMaps`.
    """
    t = topology
    nf = t.vertex_face_count
    on_boundary = np.zeros(t.n_vertices, dtype=bool)
    on_boundary[t.face_vertices[t.corner_twin < 0]] = True
    if np.any((nf == 2) & ~on_boundary):
        return _dual_split_generic(t)
    plan = _DualPlan(t)
    fine = _DualSplitTopology(plan)
    _PENDING_RINGS[fine] = partial(_dual_fine_rings, plan)
    return fine, _LazyDualSplitMaps(t)


def _dual_split_generic(t: Topology) -> tuple[Topology, DualSplitMaps]:
    """:func:`dual_split` through :func:`topology_unchecked` (the fine edges sorted).

    Used where the combinatorial construction of :class:`_DualSplitTopology` does not
    apply: a closed vertex with only two faces, whose two E-face edges coincide.
    """
    H = t.n_corners
    plan = _DualPlan(t)
    interior, vsel = plan.interior, plan.vsel
    a, b = plan.edge_a, plan.edge_b
    nxt = t.corner_next
    eface = np.stack([nxt[a], a, nxt[b], b], axis=1).ravel()
    face_vertices = np.concatenate([np.arange(H, dtype=np.int64), eface, plan.vface])
    sizes = np.concatenate([t.face_sizes, np.full(len(interior), 4, np.int64), plan.nf[vsel]])
    face_offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=face_offsets[1:])
    fine = topology_unchecked(face_offsets, face_vertices, H)
    return fine, _LazyDualSplitMaps(t)


class _DualPlan:
    """What the fine arrays of a :func:`dual_split` need from the coarse mesh, per corner.

    Fine corners: F-face corners 0..H-1 (= coarse corners), then E-face k (the k-th
    interior coarse edge, half-edges a = edge_corners[e, 0] and b = edge_corners[e, 1])
    owns H + 4k + (0, 1, 2, 3) at the fine vertices (next(a), a, next(b), b), then the
    V-face corners in :func:`vertex_rings` order.

    Each fine vertex h (coarse corner h) has at most four corners and four neighbours,
    kept in four *slots* in rotation order around it:

    ======  ============================  =================================================
    slot    neighbour (fine vertex)       corner of h whose half-edge runs to it
    ======  ============================  =================================================
    0 (F)   next(h)                       the F-face corner h
    1 (Ei)  prev(h)                       E-face of edge(prev h): corner 0 or 2, if interior
    2 (V)   twin(prev h), or on a         the V-face corner of h, if its vertex has >= 3
            boundary the ring's first     faces
            corner (closing edge)
    3 (Eo)  next(twin h), or on a         E-face of edge(h): corner 1 or 3, if interior
            boundary the ring's last
            corner (closing edge)
    ======  ============================  =================================================

    The neighbour in slot s sees h in slot ``_MIRROR[s]`` (0 <-> 1, 2 <-> 3), so the twin
    of the corner in (h, s) is the corner in (neighbour, mirror s), every fine edge is a
    (h, s) with neighbour > h, and the vertex ring of h is its slot corners in the cyclic
    order 0, 1, 2, 3 (each is the successor ``twin(prev(c))`` of the one before).
    Needs no interior vertex with two faces (:func:`_dual_split_generic` handles those).
    """

    def __init__(self, coarse: Topology):
        self.t = coarse
        self._waiting = {"twins", "edges", "rings"}

    def done(self, what: str) -> None:
        """``what`` is built; once twins, edges and rings are, drop the (H, 4) slots."""
        self._waiting.discard(what)
        if not self._waiting:
            for name in ("slot_corner", "slot_neighbour", "vface", "edge_order"):
                self.__dict__.pop(name, None)

    @cached_property
    def nf(self) -> np.ndarray:
        return self.t.vertex_face_count

    @cached_property
    def vsel(self) -> np.ndarray:
        return _ro(np.flatnonzero(self.nf >= 3))

    @cached_property
    def interior(self) -> np.ndarray:
        return _ro(np.flatnonzero(~self.t.edge_is_boundary))

    @cached_property
    def edge_a(self) -> np.ndarray:
        return self.t.edge_corners[self.interior, 0]

    @cached_property
    def edge_b(self) -> np.ndarray:
        return self.t.edge_corners[self.interior, 1]

    @cached_property
    def n_interior(self) -> int:
        # each boundary edge has one half-edge, each interior edge two
        return (self.t.n_corners - int(np.count_nonzero(self.t.corner_twin < 0))) // 2

    @cached_property
    def n_vface_corners(self) -> int:
        nf = self.nf
        return int(nf[nf >= 3].sum())

    @cached_property
    def rings(self) -> tuple[np.ndarray, np.ndarray]:
        return vertex_rings(self.t)

    @cached_property
    def vface(self) -> np.ndarray:
        """V-face corners: the rings of the vertices with >= 3 faces, concatenated."""
        offsets, ring = self.rings
        nf = self.nf
        if len(self.vsel) == self.t.n_vertices:
            return ring
        return ring[np.repeat(nf >= 3, nf)]

    @cached_property
    def slot_corner(self) -> np.ndarray:
        """(H, 4) fine corner in each slot of each fine vertex, -1 where none."""
        t = self.t
        H = t.n_corners
        base = H + 4 * self.n_interior
        nxt = t.corner_next
        a, b = self.edge_a, self.edge_b
        # E-face k = [next(a), a, next(b), b] owns corners H + 4k + (0, 1, 2, 3): scattered
        # from the interior edges' half-edges (no per-corner edge ids needed)
        e4 = H + 4 * np.arange(len(a), dtype=np.int64)
        out = np.empty((H, 4), dtype=np.int64)
        out[:, 0] = np.arange(H, dtype=np.int64)
        if not t.is_closed:
            out[:, 1] = -1
            out[:, 3] = -1
        out[nxt[a], 1] = e4
        out[nxt[b], 1] = e4 + 2
        out[a, 3] = e4 + 1
        out[b, 3] = e4 + 3
        vf = self.vface
        vpos = np.full(H, -1, dtype=np.int64) if len(vf) < H else np.empty(H, np.int64)
        vpos[vf] = base + np.arange(len(vf), dtype=np.int64)
        out[:, 2] = vpos
        return _ro(out)

    @cached_property
    def slot_neighbour(self) -> np.ndarray:
        """(H, 4) fine vertex in each slot of each fine vertex, -1 where none."""
        t = self.t
        H = t.n_corners
        twin, nxt, prv = t.corner_twin, t.corner_next, t.corner_prev
        out = np.empty((H, 4), dtype=np.int64)
        out[:, 0] = nxt
        out[:, 1] = prv
        if t.is_closed:
            out[:, 2] = twin[prv]
            out[:, 3] = nxt[twin]
            return _ro(out)
        tp = twin[prv]
        out[:, 2] = tp
        has_t = twin >= 0
        out[:, 3] = np.where(has_t, nxt[np.where(has_t, twin, 0)], -1)
        # closing edges of boundary V-faces: ring start (outgoing boundary) <-> ring end
        offsets, ring = self.rings
        fv = t.face_vertices
        nfh = self.nf[fv]
        first = np.flatnonzero((twin < 0) & (nfh >= 3))
        last = np.flatnonzero((tp < 0) & (nfh >= 3))
        out[first, 3] = ring[offsets[fv[first] + 1] - 1]
        out[last, 2] = ring[offsets[fv[last]]]
        return _ro(out)


_MIRROR = np.array([1, 0, 3, 2], dtype=np.int64)


def _dual_group_faces(p: _DualPlan) -> dict[str, np.ndarray]:
    """Face offsets and vertices: F-faces, E-faces [next(a), a, next(b), b], V-faces."""
    t = p.t
    F, H = t.n_faces, t.n_corners
    Ei = p.n_interior
    nxt = t.corner_next
    a, b = p.edge_a, p.edge_b
    vface = p.vface
    sizes_v = p.nf[p.vsel]
    Fv = len(sizes_v)
    H4 = H + 4 * Ei
    fv = np.empty(H4 + len(vface), dtype=np.int64)
    fv[:H] = np.arange(H, dtype=np.int64)
    ef = fv[H:H4].reshape(Ei, 4)
    np.take(nxt, a, out=ef[:, 0])
    ef[:, 1] = a
    np.take(nxt, b, out=ef[:, 2])
    ef[:, 3] = b
    fv[H4:] = vface
    offsets = np.empty(F + Ei + Fv + 1, dtype=np.int64)
    offsets[: F + 1] = t.face_offsets
    offsets[F + 1 : F + Ei + 1] = H + 4 * np.arange(1, Ei + 1, dtype=np.int64)
    np.cumsum(sizes_v, out=offsets[F + Ei + 1 :])
    offsets[F + Ei + 1 :] += H4
    return {"face_offsets": _ro(offsets), "face_vertices": _ro(fv)}


def _dual_group_corners(p: _DualPlan) -> dict[str, np.ndarray]:
    """Face, next and previous corner of every fine corner (blockwise arithmetic)."""
    t = p.t
    F, H = t.n_faces, t.n_corners
    Ei = p.n_interior
    sizes_v = p.nf[p.vsel]
    Fv = len(sizes_v)
    H4 = H + 4 * Ei
    Hf = H4 + int(sizes_v.sum())
    cface = np.empty(Hf, dtype=np.int64)
    cface[:H] = t.corner_face
    cface[H:H4].reshape(Ei, 4)[:] = np.arange(F, F + Ei, dtype=np.int64)[:, None]
    cnext = np.empty(Hf, dtype=np.int64)
    cprev = np.empty(Hf, dtype=np.int64)
    cnext[:H] = t.corner_next
    cprev[:H] = t.corner_prev
    e4 = (H + 4 * np.arange(Ei, dtype=np.int64))[:, None]
    np.add(e4, np.array([1, 2, 3, 0], dtype=np.int64), out=cnext[H:H4].reshape(Ei, 4))
    np.add(e4, np.array([3, 0, 1, 2], dtype=np.int64), out=cprev[H:H4].reshape(Ei, 4))
    k = int(sizes_v[0]) if Fv and (sizes_v == sizes_v[0]).all() else 0
    if k:  # every V-face has k corners (k = 4 on every refined regular mesh)
        cface[H4:].reshape(Fv, k)[:] = np.arange(F + Ei, F + Ei + Fv, dtype=np.int64)[:, None]
        vk = (H4 + k * np.arange(Fv, dtype=np.int64))[:, None]
        np.add(vk, np.roll(np.arange(k, dtype=np.int64), -1), out=cnext[H4:].reshape(Fv, k))
        np.add(vk, np.roll(np.arange(k, dtype=np.int64), 1), out=cprev[H4:].reshape(Fv, k))
    else:
        cface[H4:] = np.repeat(np.arange(F + Ei, F + Ei + Fv, dtype=np.int64), sizes_v)
        vend = H4 + np.cumsum(sizes_v)
        vi = np.arange(H4, Hf, dtype=np.int64)
        vn = vi + 1
        vn[vend - H4 - 1] = vend - sizes_v  # last corner of a V-face -> its first
        cnext[H4:] = vn
        cprev[vn] = vi
    return {"corner_face": _ro(cface), "corner_next": _ro(cnext), "corner_prev": _ro(cprev)}


def _dual_group_twins(p: _DualPlan) -> dict[str, np.ndarray]:
    """Twins, gathered block by block (the corner in the mirror slot of the neighbour).

    F corner h: the E-face corner of next(h) in slot 1; E-face [next(a), a, next(b), b]:
    a, V corner of next(b), b, V corner of next(a); V corner at h: the slot-3 (E-face)
    corner of twin(prev h), none on a boundary V-face's closing edge.
    """
    t = p.t
    H, Ei = t.n_corners, p.n_interior
    sc = p.slot_corner
    nxt, a, b, vface = t.corner_next, p.edge_a, p.edge_b, p.vface
    twin = np.empty(H + 4 * Ei + len(vface), dtype=np.int64)
    np.take(sc[:, 1], nxt, out=twin[:H])
    vpos = sc[:, 2]
    e = twin[H : H + 4 * Ei].reshape(Ei, 4)
    e[:, 0] = a
    e[:, 1] = vpos[nxt[b]]
    e[:, 2] = b
    e[:, 3] = vpos[nxt[a]]
    across = t.corner_twin[t.corner_prev[vface]]
    if t.is_closed:
        np.take(sc[:, 3], across, out=twin[H + 4 * Ei :])
    else:
        ok = across >= 0
        twin[H + 4 * Ei :] = np.where(ok, sc[:, 3][np.where(ok, across, 0)], -1)
    p.done("twins")
    return {"corner_twin": _ro(twin)}


_BIG = np.iinfo(np.int64).max


def _dual_edge_order(p: _DualPlan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per fine vertex, its slots whose neighbour is larger, in increasing neighbour order.

    Returns (order (H, 4) slots, sorted neighbours (H, 4) with _BIG where none, counts (H,)).
    Each row has at most four entries: sorting along the short axis puts the fine edges
    in (lo, hi) order without a global sort.
    """
    cached = p.__dict__.get("edge_order")
    if cached is not None:
        return cached
    sn = p.slot_neighbour
    lo_side = sn > np.arange(len(sn), dtype=np.int64)[:, None]  # listed in row h
    key = np.where(lo_side, sn, _BIG)
    order = np.argsort(key, axis=1)
    sorted_key = np.take_along_axis(key, order, axis=1)
    counts = np.bitwise_count(np.ascontiguousarray(lo_side).view(np.uint32)).ravel()
    out = (order, sorted_key, counts.astype(np.int64))
    p.__dict__["edge_order"] = out
    return out


def _mirror_flat(p: _DualPlan) -> np.ndarray:
    """(H, 4) flat index 4 * neighbour + mirror slot (0 where no neighbour)."""
    sn = p.slot_neighbour
    flat = 4 * sn + _MIRROR
    if not p.t.is_closed:
        flat[sn < 0] = 0
    return flat


def _dual_group_edges(p: _DualPlan) -> dict[str, np.ndarray]:
    """Edges sorted by (lo, hi) and their corners (lo -> hi first), from the slots."""
    sc = p.slot_corner
    order, sorted_key, counts = _dual_edge_order(p)
    listed = sorted_key != _BIG
    hi = sorted_key[listed]
    lo = np.repeat(np.arange(len(sc), dtype=np.int64), counts)
    flat = 4 * lo + order[listed]  # flat index of (lo, slot)
    edges = np.empty((len(hi), 2), dtype=np.int64)
    edges[:, 0] = lo
    edges[:, 1] = hi
    scf = sc.ravel()
    run_up = scf.take(flat)  # the half-edge lo -> hi, or -1
    run_down = scf.take(_mirror_flat(p).ravel().take(flat))  # the half-edge hi -> lo, or -1
    edge_corners = np.empty((len(hi), 2), dtype=np.int64)
    up = run_up >= 0
    if up.all():
        edge_corners[:, 0] = run_up
        edge_corners[:, 1] = run_down
    else:
        edge_corners[:, 0] = np.where(up, run_up, run_down)
        edge_corners[:, 1] = np.where(up, run_down, -1)
    p.done("edges")
    return {"edges": _ro(edges), "edge_corners": _ro(edge_corners)}


def _dual_group_corner_edge(p: _DualPlan) -> dict[str, np.ndarray]:
    """Edge of every fine half-edge: its slot's rank in the row of the edge's lower end.

    Not needed by Doo-Sabin chains (only by rules reading per-corner edge ids), so not
    counted in :meth:`_DualPlan.done`: the slots are rebuilt if it comes late.
    """
    sc = p.slot_corner
    H = len(sc)
    order, sorted_key, counts = _dual_edge_order(p)
    estart = np.cumsum(counts) - counts
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(4, dtype=np.int64)[None, :], axis=1)
    lo_id = estart[:, None] + rank
    lo_side = sorted_key != _BIG  # (sorted) -> back to slot order through the rank
    lo_side = np.take_along_axis(lo_side, rank, axis=1)
    edge_of_slot = np.where(lo_side, lo_id, lo_id.ravel().take(_mirror_flat(p)))
    corner_edge = np.empty(H + 4 * p.n_interior + p.n_vface_corners, dtype=np.int64)
    own = sc >= 0
    if own.all():
        corner_edge[sc.ravel()] = edge_of_slot.ravel()
    else:
        corner_edge[sc[own]] = edge_of_slot[own]
    return {"corner_edge": _ro(corner_edge)}


def _dual_fine_rings(p: _DualPlan) -> tuple[np.ndarray, np.ndarray]:
    """Rings of the :func:`dual_split` mesh from the slots (see :class:`_DualPlan`).

    The ring of fine vertex h is its slot corners in cyclic order 0, 1, 2, 3; the missing
    slots are consecutive, so a boundary ring starts right after them (at the corner
    whose outgoing edge is the boundary) and an interior ring at slot 2 (the V-face
    corner, the largest corner index, where :func:`vertex_rings` starts its walk).
    """
    sc = p.slot_corner
    H = len(sc)
    if p.t.is_closed and len(p.vsel) == p.t.n_vertices:
        ring = sc[:, [2, 3, 0, 1]].ravel()
        offsets = np.arange(0, 4 * H + 1, 4, dtype=np.int64)
    else:
        start = np.where(sc[:, 3] < 0, 0, np.where(sc[:, 2] < 0, 3, 2))
        rolled = np.take_along_axis(sc, (start[:, None] + np.arange(4)) % 4, axis=1)
        present = rolled >= 0
        offsets = np.zeros(H + 1, dtype=np.int64)
        np.cumsum(np.count_nonzero(present, axis=1), out=offsets[1:])
        ring = rolled[present]
    p.done("rings")
    return _ro(offsets), _ro(ring)


_DUAL_GROUPS: dict[str, Callable[[_DualPlan], dict[str, np.ndarray]]] = {
    "face_offsets": _dual_group_faces,
    "face_vertices": _dual_group_faces,
    "corner_face": _dual_group_corners,
    "corner_next": _dual_group_corners,
    "corner_prev": _dual_group_corners,
    "corner_twin": _dual_group_twins,
    "corner_edge": _dual_group_corner_edge,
    "edges": _dual_group_edges,
    "edge_corners": _dual_group_edges,
}


class _DualSplitTopology(Topology):
    """The :func:`dual_split` of a coarse topology, its arrays computed on first use.

    A :class:`Topology` in every respect (same fields, same values as
    :func:`topology_from_faces` of its faces, tested); built in five groups (faces;
    corner face/next/prev; twins; edges and edge corners; corner edges) from the slots of
    :class:`_DualPlan`, only when read, so an exporter reading the last level's faces
    builds only those, and a Doo-Sabin chain never builds the corner edges. Counts and
    closedness are known without building anything.
    """

    _groups = _DUAL_GROUPS

    def __init__(self, plan: _DualPlan):  # noqa: D107 - frozen base: write the dict
        t = plan.t
        d = self.__dict__
        d["n_vertices"] = t.n_corners
        d["_source"] = plan
        Ei = plan.n_interior
        fv = t.face_vertices
        n_closing = int(np.count_nonzero(plan.nf[fv[t.corner_twin < 0]] >= 3))
        d["_counts"] = (
            t.n_corners + 2 * Ei + n_closing,
            t.n_faces + Ei + len(plan.vsel),
            t.n_corners + 4 * Ei + plan.n_vface_corners,
        )
        d["_closed"] = t.is_closed  # (no vertex with two faces inside: dual_split checks)

    @property
    def n_edges(self) -> int:
        return self.__dict__["_counts"][0]

    @property
    def n_faces(self) -> int:
        return self.__dict__["_counts"][1]

    @property
    def n_corners(self) -> int:
        return self.__dict__["_counts"][2]

    @property
    def is_closed(self) -> bool:
        return self.__dict__["_closed"]

    face_offsets = _lazy_field("face_offsets")  # type: ignore[assignment]
    face_vertices = _lazy_field("face_vertices")  # type: ignore[assignment]
    corner_face = _lazy_field("corner_face")  # type: ignore[assignment]
    corner_next = _lazy_field("corner_next")  # type: ignore[assignment]
    corner_prev = _lazy_field("corner_prev")  # type: ignore[assignment]
    corner_twin = _lazy_field("corner_twin")  # type: ignore[assignment]
    corner_edge = _lazy_field("corner_edge")  # type: ignore[assignment]
    edges = _lazy_field("edges")  # type: ignore[assignment]
    edge_corners = _lazy_field("edge_corners")  # type: ignore[assignment]


class _LazyDualSplitMaps(DualSplitMaps):
    """:class:`DualSplitMaps` whose arrays are computed on first read."""

    def __init__(self, coarse: Topology):  # noqa: D107 - frozen base: write the dict
        self.__dict__["_coarse"] = coarse

    @property
    def corner_vertex(self) -> np.ndarray:  # type: ignore[override]
        return self._coarse.face_vertices

    @property
    def corner_face(self) -> np.ndarray:  # type: ignore[override]
        return self._coarse.corner_face

    @property
    def n_face_faces(self) -> int:  # type: ignore[override]
        return self._coarse.n_faces

    @property
    def n_edge_faces(self) -> int:  # type: ignore[override]
        return len(self.edge_face_edge)

    @property
    def n_vertex_faces(self) -> int:  # type: ignore[override]
        return len(self.vertex_face_vertex)

    @cached_property
    def edge_face_edge(self) -> np.ndarray:  # type: ignore[override]
        return _ro(np.flatnonzero(~self._coarse.edge_is_boundary))

    @cached_property
    def vertex_face_vertex(self) -> np.ndarray:  # type: ignore[override]
        return _ro(np.flatnonzero(self._coarse.vertex_face_count >= 3))

    @cached_property
    def fine_face_kind(self) -> np.ndarray:  # type: ignore[override]
        counts = [self.n_face_faces, self.n_edge_faces, self.n_vertex_faces]
        return _ro(np.repeat(np.array([0, 1, 2], np.int8), counts))

    @cached_property
    def fine_face_parent(self) -> np.ndarray:  # type: ignore[override]
        return _ro(
            np.concatenate(
                [
                    np.arange(self.n_face_faces, dtype=np.int64),
                    self.edge_face_edge,
                    self.vertex_face_vertex,
                ]
            )
        )


# --------------------------------------------------------------------------------------
# Tags, rules, refine and its cache
# --------------------------------------------------------------------------------------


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


def _ensure_rules() -> None:
    # The scheme modules register themselves on import; import lazily to avoid a cycle.
    if "catmull-clark" not in _RULES:
        import cgdsl.kernel.catmull_clark  # noqa: F401
    if "doo-sabin" not in _RULES:
        import cgdsl.kernel.doo_sabin  # noqa: F401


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
    _ensure_rules()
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
    _ensure_rules()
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
