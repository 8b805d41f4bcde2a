"""The Catmull-Clark topology split (every face of degree n becomes n quads) and vertex rings.

:func:`quad_split` writes the fine topology directly from the coarse arrays (twins and the
sorted edge list known combinatorially: no sort of the fine edges, no re-validation); its
arrays are built group by group on first use (:class:`.topology.LazyTopology`), and its
vertex rings are derived from the coarse rings. :func:`topology_unchecked` builds a
topology from faces that are valid by construction. Shared with :mod:`.dual_split`:
:func:`vertex_rings`, :func:`face_corner_pairs`.

Numpy, plus the optional compiled loops of :mod:`.cc_kernels` for the split of a closed
all-quad mesh (same integers); imports only :mod:`cgdsl.errors`, :mod:`cgdsl.kernel.arrays`,
:mod:`.topology` and :mod:`.cc_kernels`.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from functools import cached_property, partial

import numpy as np

from cgdsl.errors import BudgetError
from cgdsl.kernel.arrays import hugepage_madvise, read_only
from cgdsl.kernel.subdivision.topology import LazyTopology, Topology

try:  # optional compiled loops (setup.py); the numpy code gives the same integers
    import cgdsl.kernel.subdivision.cc_kernels as cc_kernels
except ImportError:  # pragma: no cover - not built
    cc_kernels = None

__all__ = [
    "defer_rings",
    "QuadSplitMaps",
    "quad_split",
    "vertex_rings",
    "face_corner_pairs",
    "all_quads",
    "quad_next",
]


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


def defer_rings(topology: Topology, build: Callable[[], tuple[np.ndarray, np.ndarray]]) -> None:
    """Say how to derive ``topology``'s vertex rings (from its parent's) when first asked.

    Used by both splits: the last level of a chain usually never needs its rings, so they
    are built only by :func:`vertex_rings`.
    """
    _PENDING_RINGS[topology] = build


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
    out = (read_only(offsets), read_only(ring))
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
        return read_only(np.arange(self.n_faces, dtype=np.int64))

    @cached_property
    def edge_point(self) -> np.ndarray:
        return read_only(self.n_faces + np.arange(self.n_edges, dtype=np.int64))

    @cached_property
    def vertex_point(self) -> np.ndarray:
        return read_only(self.n_faces + self.n_edges + np.arange(self.n_vertices, dtype=np.int64))

    @cached_property
    def fine_face_parent(self) -> np.ndarray:
        return self._coarse.corner_face

    @cached_property
    def fine_face_corner(self) -> np.ndarray:
        return read_only(np.arange(self._coarse.n_corners, dtype=np.int64))

    @cached_property
    def fine_vertex_kind(self) -> np.ndarray:
        F, E, V = self.n_faces, self.n_edges, self.n_vertices
        return read_only(np.repeat(np.array([0, 1, 2], np.int8), [F, E, V]))

    @cached_property
    def fine_vertex_parent(self) -> np.ndarray:
        F, E, V = self.n_faces, self.n_edges, self.n_vertices
        parent = np.concatenate([np.arange(F), np.arange(E), np.arange(V)])
        return read_only(parent.astype(np.int64))

    @cached_property
    def fine_edge_parent(self) -> np.ndarray:
        H = self._coarse.n_corners
        return read_only(
            np.concatenate([np.full(H, -1, np.int64), np.repeat(np.arange(self.n_edges), 2)])
        )


def _quad_group_a(t: Topology) -> dict[str, np.ndarray]:
    """Faces of the split: offsets and corner vertices (what an exporter reads)."""
    E, F, H = t.n_edges, t.n_faces, t.n_corners
    fine_fv = np.empty((H, 4), dtype=np.int64)
    np.add(t.face_vertices, F + E, out=fine_fv[:, 0])
    np.add(t.corner_edge, F, out=fine_fv[:, 1])
    if all_quads(t):  # corner faces and previous corners from the layout
        h = np.arange(H, dtype=np.int64)
        np.right_shift(h, 2, out=fine_fv[:, 2])
        np.add(t.corner_edge[(h & -4) | ((h + 3) & 3)], F, out=fine_fv[:, 3])
    else:
        fine_fv[:, 2] = t.corner_face
        np.add(t.corner_edge[t.corner_prev], F, out=fine_fv[:, 3])
    return {"face_vertices": read_only(fine_fv.ravel())}


def _quad_group_offsets(t: Topology) -> dict[str, np.ndarray]:
    """Face offsets of the split (every fine face a quad; refinement never reads them)."""
    return {"face_offsets": read_only(np.arange(0, 4 * t.n_corners + 1, 4, dtype=np.int64))}


def _quad_group_corners(t: Topology) -> dict[str, np.ndarray]:
    """Corner face / next / prev of the split (fine face h owns corners 4h..4h+3)."""
    H = t.n_corners
    base4 = (4 * np.arange(H, dtype=np.int64))[:, None]
    corner_face = np.empty((H, 4), dtype=np.int64)
    corner_face[:] = np.arange(H, dtype=np.int64)[:, None]
    return {
        "corner_face": read_only(corner_face.ravel()),
        "corner_next": read_only((base4 + np.array([1, 2, 3, 0], dtype=np.int64)).ravel()),
        "corner_prev": read_only((base4 + np.array([3, 0, 1, 2], dtype=np.int64)).ravel()),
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
    return {"corner_twin": read_only(fine_twin.ravel())}


def _interior_order(t: Topology) -> np.ndarray:
    """Order of the fine edges (face point, edge point) of the split: by (face, edge)."""
    F = t.n_faces
    ce = t.corner_edge
    if all_quads(t):
        # all quads: sort the four edges of each face along a short axis (much faster
        # than a global lexsort); faces are already in order.
        return (np.argsort(ce.reshape(F, 4), axis=1) + 4 * np.arange(F)[:, None]).ravel()
    return np.lexsort((ce, t.corner_face))


def all_quads(t: Topology) -> bool:
    """Whether every face of ``t`` is a quad (face f then owns corners 4f..4f+3)."""
    if isinstance(t, _QuadSplitTopology):
        return True
    return t.n_corners == 4 * t.n_faces and bool((t.face_sizes == 4).all())


def quad_next(h: np.ndarray) -> np.ndarray:
    """corner_next of corners ``h`` of an all-quad mesh (see :func:`all_quads`)."""
    return (h & -4) | ((h + 1) & 3)


def _quad_group_c(t: Topology, which: str) -> dict[str, np.ndarray]:
    """Corner edges or edge corners of the split (fine edge ids as in :func:`quad_split`).

    Built apart on a closed all-quad mesh (refinement needs only the edge corners of its
    last coarse level), by a compiled loop when it is built (same integers, see
    test_cc_kernels.py); else both at once by numpy.
    """
    E, H = t.n_edges, t.n_corners
    if cc_kernels is not None and t.is_closed and all_quads(t):
        empty = np.empty(0, dtype=np.int64)
        with hugepage_madvise(True):  # written once in order
            if which == "corner_edge":
                out, fine_ce, fine_ec = "corner_edge", np.empty((H, 4), np.int64), empty
            else:
                out, fine_ce, fine_ec = "edge_corners", empty, np.empty((H + 2 * E, 2), np.int64)
        edges = _c64(t.edges) if out == "corner_edge" else empty  # (not read otherwise)
        cc_kernels.quad_split_edges_closed(
            _c64(t.face_vertices), _c64(t.corner_edge), edges, _c64(t.edge_corners),
            fine_ce, fine_ec,
        )
        arr = fine_ce.ravel() if out == "corner_edge" else fine_ec
        return {out: read_only(arr)}
    fine_ce = np.empty((H, 4), dtype=np.int64)
    fine_ec = np.empty((H + 2 * E, 2), dtype=np.int64)
    _quad_group_c_numpy(t, fine_ce, fine_ec)
    return {"corner_edge": read_only(fine_ce.ravel()), "edge_corners": read_only(fine_ec)}


def _c64(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int64)


def _quad_group_c_numpy(t: Topology, fine_ce: np.ndarray, fine_ec: np.ndarray) -> None:
    """:func:`_quad_group_c` in numpy (the reference, and any mesh the loop does not take)."""
    H = t.n_corners
    fv, ce = t.face_vertices, t.corner_edge
    nxt, prv, edges = t.corner_next, t.corner_prev, t.edges
    h = np.arange(H, dtype=np.int64)
    e_prev = ce[prv]
    order = _interior_order(t)
    rank = np.empty(H, dtype=np.int64)
    rank[order] = h
    is_hi = (fv == edges[ce, 1]).astype(np.int64)  # v_h is the larger end of edge(h)
    is_hi_prev = (fv == edges[e_prev, 1]).astype(np.int64)
    fine_ce[:, 0] = H + 2 * ce + is_hi
    fine_ce[:, 1] = rank
    fine_ce[:, 2] = rank[prv]
    fine_ce[:, 3] = H + 2 * e_prev + is_hi_prev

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


def _quad_group_edges(t: Topology) -> dict[str, np.ndarray]:
    """Edges of the split, sorted by key (interior edges first, then the halves)."""
    E, F, H = t.n_edges, t.n_faces, t.n_corners
    order = _interior_order(t)
    fine_edges = np.empty((H + 2 * E, 2), dtype=np.int64)
    fine_edges[:H, 0] = order >> 2 if all_quads(t) else t.corner_face[order]
    np.add(t.corner_edge[order], F, out=fine_edges[:H, 1])
    fine_edges[H:, 0] = np.repeat(F + np.arange(E, dtype=np.int64), 2)
    np.add(t.edges.ravel(), F + E, out=fine_edges[H:, 1])
    return {"edges": read_only(fine_edges)}


_QUAD_GROUPS: dict[str, Callable[[Topology], dict[str, np.ndarray]]] = {
    "face_offsets": _quad_group_offsets,
    "face_vertices": _quad_group_a,
    "corner_face": _quad_group_corners,
    "corner_next": _quad_group_corners,
    "corner_prev": _quad_group_corners,
    "corner_twin": _quad_group_b,
    "corner_edge": partial(_quad_group_c, which="corner_edge"),
    "edges": _quad_group_edges,
    "edge_corners": partial(_quad_group_c, which="edge_corners"),
}


class _QuadSplitTopology(LazyTopology):
    """The :func:`quad_split` of a coarse topology, its arrays computed on first use.

    A :class:`Topology` in every respect (same fields, same values); the fields are
    built in four groups (faces; corner face/next/prev; twins; edges) only when read, so
    the last level of a refinement that only needs its faces builds nothing else. Holds a
    reference to the coarse topology until every group is built. Counts and
    closedness are known without building anything.
    """

    _groups = _QUAD_GROUPS

    def __init__(self, coarse: Topology):  # noqa: D107
        super().__init__(
            coarse,
            coarse.n_faces + coarse.n_edges + coarse.n_vertices,
            (2 * coarse.n_edges + coarse.n_corners, coarse.n_corners, 4 * coarse.n_corners),
            coarse.is_closed,
        )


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
        defer_rings(fine, partial(_fine_rings, t, coarse_rings))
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
    a = t.edge_corners[:, 0]
    b = t.edge_corners[:, 1]
    inner = b >= 0
    bs = np.where(inner, b, 0)
    if all_quads(t):  # next corners without building the corner arrays
        next_a, next_bs = quad_next(a), quad_next(bs)
    else:
        next_a, next_bs = t.corner_next[a], t.corner_next[bs]
    er = np.empty((E, 4), dtype=np.int64)
    er[:, 0] = np.where(inner, 4 * a + 1, 4 * next_a + 3)
    er[:, 1] = np.where(inner, 4 * next_bs + 3, 4 * a + 1)
    er[:, 2] = 4 * bs + 1
    er[:, 3] = 4 * next_a + 3
    ecount = np.where(inner, 4, 2)
    er_flat = er.ravel() if inner.all() else er[np.arange(4)[None, :] < ecount[:, None]]
    sizes = np.full(F, 4, dtype=np.int64) if all_quads(t) else t.face_sizes
    counts = np.concatenate([sizes, ecount, np.diff(c_off)])
    offsets = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    ring = np.concatenate([4 * np.arange(H, dtype=np.int64) + 2, er_flat, 4 * c_ring])
    assert len(ring) == 4 * H and F + E >= 0
    return read_only(offsets), read_only(ring)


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
        face_offsets=read_only(face_offsets.copy()),
        face_vertices=read_only(fv.copy()),
        corner_face=read_only(corner_face),
        corner_next=read_only(corner_next),
        corner_prev=read_only(corner_prev),
        corner_twin=read_only(corner_twin),
        corner_edge=read_only(corner_edge),
        edges=read_only(edges),
        edge_corners=read_only(edge_corners),
    )
