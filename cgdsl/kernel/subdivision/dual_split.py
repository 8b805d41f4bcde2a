"""The Doo-Sabin / affine-frame topology split: one fine vertex per coarse face corner.

Faces from faces (F), from interior edges (E, quads) and from vertices (V). As in
:mod:`.quad_split`, the fine topology is written directly from the coarse arrays and its
arrays are built group by group on first use.

Pure numpy; imports only :mod:`cgdsl.errors`, :mod:`.topology` and :mod:`.quad_split`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property, partial

import numpy as np

from cgdsl.kernel.arrays import read_only
from cgdsl.kernel.subdivision.quad_split import (
    defer_rings,
    topology_unchecked,
    vertex_rings,
)
from cgdsl.kernel.subdivision.topology import LazyTopology, Topology

__all__ = [
    "DualSplitMaps",
    "dual_split",
]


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
    defer_rings(fine, partial(_dual_fine_rings, plan))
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
        return read_only(np.flatnonzero(self.nf >= 3))

    @cached_property
    def interior(self) -> np.ndarray:
        return read_only(np.flatnonzero(~self.t.edge_is_boundary))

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
        return read_only(out)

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
            return read_only(out)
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
        return read_only(out)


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
    return {"face_offsets": read_only(offsets), "face_vertices": read_only(fv)}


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
    return {"corner_face": read_only(cface), "corner_next": read_only(cnext),
            "corner_prev": read_only(cprev)}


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
    return {"corner_twin": read_only(twin)}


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
    return {"edges": read_only(edges), "edge_corners": read_only(edge_corners)}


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
    return {"corner_edge": read_only(corner_edge)}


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
    return read_only(offsets), read_only(ring)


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


class _DualSplitTopology(LazyTopology):
    """The :func:`dual_split` of a coarse topology, its arrays computed on first use.

    A :class:`Topology` in every respect (same fields, same values as
    :func:`topology_from_faces` of its faces, tested); built in five groups (faces;
    corner face/next/prev; twins; edges and edge corners; corner edges) from the slots of
    :class:`_DualPlan`, only when read, so an exporter reading the last level's faces
    builds only those, and a Doo-Sabin chain never builds the corner edges. Counts and
    closedness are known without building anything.
    """

    _groups = _DUAL_GROUPS

    def __init__(self, plan: _DualPlan):  # noqa: D107
        t = plan.t
        Ei = plan.n_interior
        fv = t.face_vertices
        n_closing = int(np.count_nonzero(plan.nf[fv[t.corner_twin < 0]] >= 3))
        counts = (
            t.n_corners + 2 * Ei + n_closing,
            t.n_faces + Ei + len(plan.vsel),
            t.n_corners + 4 * Ei + plan.n_vface_corners,
        )
        # (no vertex with two faces inside: dual_split checks, so closedness carries over)
        super().__init__(plan, t.n_corners, counts, t.is_closed)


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
        return read_only(np.flatnonzero(~self._coarse.edge_is_boundary))

    @cached_property
    def vertex_face_vertex(self) -> np.ndarray:  # type: ignore[override]
        return read_only(np.flatnonzero(self._coarse.vertex_face_count >= 3))

    @cached_property
    def fine_face_kind(self) -> np.ndarray:  # type: ignore[override]
        counts = [self.n_face_faces, self.n_edge_faces, self.n_vertex_faces]
        return read_only(np.repeat(np.array([0, 1, 2], np.int8), counts))

    @cached_property
    def fine_face_parent(self) -> np.ndarray:  # type: ignore[override]
        return read_only(
            np.concatenate(
                [
                    np.arange(self.n_face_faces, dtype=np.int64),
                    self.edge_face_edge,
                    self.vertex_face_vertex,
                ]
            )
        )
