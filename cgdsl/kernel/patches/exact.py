"""Exact B-spline patches of subdivision limit surfaces, and their packing into big faces.

Away from extraordinary vertices a Catmull-Clark limit surface *is* a uniform bicubic
B-spline: every face whose one-ring is a regular 4x4 grid of quads is the patch of that
16-point control net (and Doo-Sabin: every valence-4 vertex whose four faces are quads is
the centre of a 3x3 biquadratic net). This module finds those nets, fills in the *phantom*
points that boundary and infinitely sharp crease edges imply (reflection ``2 A - B``
across the sharp edge, the corner points only after the edge points: OpenSubdiv issue
#1079/#1195 shows what goes wrong otherwise), packs neighbouring regular faces that form a
rectangular grid into one B-spline (C2 joins: their nets overlap, one knot structure),
and converts the uniform (unclamped) B-splines to clamped form by knot insertion, which
is what CAD exchange formats expect.

Parametrisation: a packed patch covering a W x H block of cage faces has the domain
[0, W] x [0, H], one unit per face; face (a, b) of the block is [a, a+1] x [b, b+1], its
corner 0 (``rotation``) at (a, b) and the corners following counter-clockwise. With
non-uniform knot intervals (:func:`catmull_clark_patches` ``edge_intervals``) the knots
are the cumulative intervals instead (Sederberg's convention: the edge between poles j
and j+1 spans knots j+2..j+3), continued by reflection past a boundary.

Faces without an exact patch (next to extraordinary vertices, darts, semi-sharp
creases) are fitted by :func:`catmull_clark_limit_patches` to exact limit samples with
a measured deviation and normal gap (see there). Doo-Sabin regular vertices are packed
the same way in the vertex lattice (:func:`pack_regular_vertices`).

Pure numpy/scipy (no OCP, no I/O). Positions may be Cartesian (V, 3) or homogeneous
(V, 4) (x w, y w, z w, w): all the operations are linear, so rational cages go through
unchanged and are projected at the end.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import BSpline

from cgdsl.errors import GeometryError, ParameterError, TopologyError

if TYPE_CHECKING:
    from cgdsl.kernel.subdivision.topology import Topology

__all__ = [
    "BSplinePatch",
    "PatchLayout",
    "sharp_edge_mask",
    "catmull_clark_regular_faces",
    "catmull_clark_face_nets",
    "pack_regular_faces",
    "catmull_clark_patches",
    "doo_sabin_regular_vertices",
    "doo_sabin_vertex_nets",
    "pack_regular_vertices",
    "doo_sabin_patches",
    "insert_knot",
    "clamp_uniform",
    "clamp_knots",
    "uniform_knots",
    "limit_positions_cc",
    "limit_positions_sharp",
    "graded_knots",
    "LimitPatches",
    "catmull_clark_limit_patches",
    "doo_sabin_dual_domains",
    "doo_sabin_limit_patches",
]

#: Sharpness at or above this is infinite (OpenSubdiv Sdc, as in catmull_clark.py).
SHARPNESS_INFINITE = 10.0

# Grid position of face corner k in the 4x4 net, and the outward normal of edge k
# (edge k runs from corner k to corner k+1, counter-clockwise).
_CORNER = np.array([[1, 1], [2, 1], [2, 2], [1, 2]])
_OUT = np.array([[0, -1], [1, 0], [0, 1], [-1, 0]])


@dataclass(frozen=True, eq=False)
class BSplinePatch:
    """A tensor-product B-spline surface piece (clamped, possibly rational).

    Attributes:
        degree: (p, q) degrees in u and v.
        knots_u: flat knot vector in u, (nu + p + 1,), clamped (end multiplicity p + 1).
        knots_v: flat knot vector in v, (nv + q + 1,).
        poles: (nu, nv, 3) Cartesian control points.
        weights: (nu, nv) positive weights, or None for a polynomial patch.
        faces: (W, H) cage faces the patch covers (block position -> face id), or an
            empty array for a fitted patch.
        exact: True when the patch *is* the limit surface (no approximation).
    """

    degree: tuple[int, int]
    knots_u: np.ndarray
    knots_v: np.ndarray
    poles: np.ndarray
    weights: np.ndarray | None = None
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    exact: bool = True

    @property
    def domain(self) -> tuple[tuple[float, float], tuple[float, float]]:
        p, q = self.degree
        return (
            (float(self.knots_u[p]), float(self.knots_u[-p - 1])),
            (float(self.knots_v[q]), float(self.knots_v[-q - 1])),
        )

    def evaluate(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Points at parameter pairs (u[i], v[i]): (k, 3). Independent of OCCT."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        v = np.atleast_1d(np.asarray(v, dtype=float))
        (u0, u1), (v0, v1) = self.domain
        p, q = self.degree
        bu = BSpline.design_matrix(np.clip(u, u0, u1), self.knots_u, p).toarray()
        bv = BSpline.design_matrix(np.clip(v, v0, v1), self.knots_v, q).toarray()
        hom = self.homogeneous_poles()
        out = np.einsum("ki,ijd,kj->kd", bu, hom, bv)
        return out[:, :3] / out[:, 3:4]

    def homogeneous_poles(self) -> np.ndarray:
        """(nu, nv, 4) poles times weights, with the weights as last coordinate."""
        w = np.ones(self.poles.shape[:2]) if self.weights is None else self.weights
        return np.concatenate([self.poles * w[..., None], w[..., None]], axis=2)


@dataclass(frozen=True, eq=False)
class PatchLayout:
    """The exact part of a limit surface and what is left to approximate.

    Attributes:
        patches: the exact patches (packed), each covering a block of cage faces.
        irregular_faces: (k,) cage faces with no exact patch (extraordinary vertex in
            their one-ring, non-quad, semi-sharp crease, dart...).
        face_patch: (F,) index into ``patches`` per cage face, -1 if irregular.
    """

    patches: tuple[BSplinePatch, ...]
    irregular_faces: np.ndarray
    face_patch: np.ndarray


# --------------------------------------------------------------------------------------
# Knot vectors


def uniform_knots(n_poles: int, degree: int) -> np.ndarray:
    """Flat uniform (unclamped) knots ``k - degree``: domain [0, n_poles - degree]."""
    return np.arange(n_poles + degree + 1, dtype=float) - degree


def insert_knot(knots: np.ndarray, poles: np.ndarray, degree: int, t: float):
    """Boehm's knot insertion of ``t`` once, along axis 0 of ``poles``.

    Returns (new_knots, new_poles); the curve (or each column of a net) is unchanged.
    """
    p = degree
    n = len(knots) - p - 1
    if not (knots[p] <= t <= knots[n]):
        raise ParameterError(f"knot {t} outside the domain [{knots[p]}, {knots[n]}]")
    # Span k with knots[k] <= t <= knots[k+1]; at t == knots[k+1] both neighbouring spans
    # give the same poles, so clipping to the last span is safe.
    k = int(np.clip(np.searchsorted(knots, t, side="right") - 1, p, n - 1))
    i = np.arange(k - p + 1, k + 1)
    denom = knots[i + p] - knots[i]
    alpha = np.where(denom > 0, (t - knots[i]) / np.where(denom > 0, denom, 1.0), 0.0)
    shape = (-1,) + (1,) * (poles.ndim - 1)
    alpha = alpha.reshape(shape)
    mid = (1 - alpha) * poles[i - 1] + alpha * poles[i]
    new_poles = np.concatenate([poles[: k - p + 1], mid, poles[k:]], axis=0)
    new_knots = np.concatenate([knots[: k + 1], [t], knots[k + 1 :]])
    return new_knots, new_poles


def clamp_uniform(poles: np.ndarray, degree: int, axis: int = 0):
    """Clamp a uniform B-spline (knots ``uniform_knots``) along ``axis``.

    Inserts the domain ends until they have multiplicity ``degree`` and drops the poles
    that no longer influence the domain. Returns (clamped flat knots, poles), the knots
    spanning [0, n - degree] with end multiplicity degree + 1.
    """
    P = np.moveaxis(np.asarray(poles, dtype=float), axis, 0)
    n = P.shape[0]
    p = degree
    if n <= p:
        raise ParameterError(f"a degree-{p} B-spline needs more than {p} poles, got {n}")
    T = uniform_knots(n, p)
    lo, hi = 0.0, float(n - p)
    for _ in range(p - 1):
        T, P = insert_knot(T, P, p, lo)
    for _ in range(p - 1):
        T, P = insert_knot(T, P, p, hi)
    # Now lo and hi have multiplicity p: the first and last p - 1 poles lie outside.
    P = P[p - 1 : P.shape[0] - (p - 1)]
    T = T[p - 1 : len(T) - (p - 1)]
    T = T.copy()
    T[0] = lo
    T[-1] = hi
    return T, np.moveaxis(P, 0, axis)


def clamp_knots(knots: np.ndarray, poles: np.ndarray, degree: int, axis: int = 0):
    """Clamp any B-spline along ``axis``: domain ends to multiplicity ``degree`` + 1.

    Knot insertion at the domain ends (knots[p] and knots[n]) until each has
    multiplicity ``degree``, then the poles and knots outside the domain are dropped.
    The surface/curve over the domain is unchanged.
    """
    P = np.moveaxis(np.asarray(poles, dtype=float), axis, 0)
    T = np.asarray(knots, dtype=float).copy()
    p = degree
    n = P.shape[0]
    if len(T) != n + p + 1:
        raise ParameterError(f"{n} poles of degree {p} need {n + p + 1} knots, got {len(T)}")
    lo, hi = float(T[p]), float(T[n])
    if not hi > lo:
        raise GeometryError("B-spline with an empty parameter domain (all knot intervals 0)")
    while int(np.sum(T == lo)) < p:
        T, P = insert_knot(T, P, p, lo)
    while int(np.sum(T == hi)) < p:
        T, P = insert_knot(T, P, p, hi)
    j = int(np.flatnonzero(T == lo)[-1])  # first span of the domain is [T[j], T[j+1]]
    P = P[j - p :]
    T = T[j - p :].copy()
    j2 = int(np.flatnonzero(T == hi)[0])  # last span is [T[j2-1], T[j2]]
    P = P[:j2]
    T = T[: j2 + p + 1].copy()
    T[: p + 1] = lo
    T[-p - 1 :] = hi
    return T, np.moveaxis(P, 0, axis)


def _to_patch(
    net_h: np.ndarray,
    degree: int,
    faces: np.ndarray,
    exact: bool,
    knots_u: np.ndarray | None = None,
    knots_v: np.ndarray | None = None,
) -> BSplinePatch:
    """Homogeneous net (nu, nv, 4) with flat knots (default uniform) -> clamped patch."""
    if knots_u is None:
        ku, net = clamp_uniform(net_h, degree, axis=0)
    else:
        ku, net = clamp_knots(knots_u, net_h, degree, axis=0)
    if knots_v is None:
        kv, net = clamp_uniform(net, degree, axis=1)
    else:
        kv, net = clamp_knots(knots_v, net, degree, axis=1)
    w = net[..., 3]
    if not (w > 0).all():
        raise GeometryError("rational patch with a non-positive weight")
    rational = not np.allclose(w, 1.0, rtol=0, atol=1e-14)
    poles = net[..., :3] / w[..., None]
    return BSplinePatch(
        degree=(degree, degree),
        knots_u=ku,
        knots_v=kv,
        poles=poles,
        weights=w.copy() if rational else None,
        faces=np.asarray(faces, dtype=np.int64),
        exact=exact,
    )


def _straight_edges(
    topology, h: np.ndarray, before: int, after: int, corners_sharp: bool = False
) -> np.ndarray | None:
    """Edges of the straight line through half-edge h[0]: ``before`` edges before its
    start and ``after`` past its end, across interior valence-4 vertices.

    At a boundary vertex the line is continued by reflection: the edges beyond it mirror
    the edges on this side of it (nearest first). The non-uniform scheme extends a
    B-spline past a boundary that way, its phantom edges carrying the intervals of the
    edges opposite. A line running along the boundary follows the boundary polygon (round
    a corner too, unless ``corners_sharp``), as the scheme's boundary curve does.
    Returns (1, before+1+after) edge ids, or None where the line crosses an interior
    vertex of valence other than 4 or is too short to reflect.
    """
    t = topology
    nxt, prv, tw, ce = t.corner_next, t.corner_prev, t.corner_twin, t.corner_edge
    val, fv, bnd = t.vertex_valence, t.face_vertices, t.vertex_is_boundary
    h0 = int(h[0])

    def walk(n: int, forward: bool) -> tuple[list[int], bool] | None:
        """Up to n edges beyond h0; (edges, stopped at the boundary to reflect)."""
        out: list[int] = []
        cur = h0
        for _ in range(n):
            v = fv[nxt[cur]] if forward else fv[cur]
            if bnd[v]:
                if tw[cur] >= 0:
                    return out, True  # the line crosses the boundary: reflect
                # The line runs along the boundary: it follows the boundary polygon,
                # round corners too unless they are sharp (edge-and-corner).
                if val[v] == 2:
                    if corners_sharp:
                        return out, True
                    cur = nxt[cur] if forward else prv[cur]
                elif val[v] == 3:
                    cur = nxt[tw[nxt[cur]]] if forward else prv[tw[prv[cur]]]
                else:
                    return None
            else:
                if val[v] != 4:
                    return None
                cur = nxt[tw[nxt[cur]]] if forward else prv[tw[prv[cur]]]
            out.append(int(ce[cur]))
        return out, False

    extra = before + after + 1
    back = walk(before + extra, False)
    ahead = walk(after + extra, True)
    if back is None or ahead is None:
        return None
    (b_edges, b_stop), (a_edges, a_stop) = back, ahead
    line = b_edges[::-1] + [int(ce[h0])] + a_edges
    centre = len(b_edges)
    need_b = before - len(b_edges)
    need_a = after - len(a_edges)
    if (need_b > 0 and not b_stop) or (need_a > 0 and not a_stop):
        return None
    if need_b > 0:
        if need_b > len(line):
            return None
        line = line[:need_b][::-1] + line
        centre += need_b
    if need_a > 0:
        if need_a > len(line):
            return None
        line = line + line[-need_a:][::-1]
    return np.array([line[centre - before : centre + after + 1]])


def _block_nu_knots(topology, fgrid, rgrid, d, corners_sharp):
    """(u knots, v knots) of a block of regular faces under knot intervals ``d``, or
    None when the block is not one tensor product (the interval lists of its vertex
    rows, or of its vertex columns, differ, as next to an edge-only corner where the
    boundary curve turns round the corner) or a line cannot be followed."""
    off = topology.face_offsets
    W, H = fgrid.shape

    def he(a, b, k):  # half-edge at frame position k of block face (a, b)
        return int(off[fgrid[a, b]] + (rgrid[a, b] + k) % 4)

    def line(hs: list[int], reverse: bool):
        first = _straight_edges(topology, np.array(hs[:1]), 2, 0, corners_sharp)
        last = _straight_edges(topology, np.array(hs[-1:]), 0, 2, corners_sharp)
        if first is None or last is None:
            return None
        vals = np.concatenate(
            [d[first[0, :2]], d[topology.corner_edge[np.array(hs)]], d[last[0, 1:]]]
        )
        return vals[::-1] if reverse else vals

    rows = [line([he(a, b, 0) for a in range(W)], False) for b in range(H)]
    rows.append(line([he(a, H - 1, 2) for a in reversed(range(W))], True))
    cols = [line([he(a, b, 3) for b in reversed(range(H))], True) for a in range(W)]
    cols.append(line([he(W - 1, b, 1) for b in range(H)], False))
    if any(x is None for x in rows + cols):
        return None
    if any(not np.array_equal(rows[0], x) for x in rows[1:]):
        return None
    if any(not np.array_equal(cols[0], x) for x in cols[1:]):
        return None
    return _nu_knots(rows[0]), _nu_knots(cols[0])


def _nu_knots(intervals: np.ndarray) -> np.ndarray:
    """Flat cubic knots from the intervals of the edges -2 .. W+1 of a block row.

    Convention (Sederberg et al. 1998, as in :mod:`cgdsl.kernel.subdivision.nonuniform`): the edge
    between poles j and j+1 has interval t[j+3] - t[j+2]; the outermost knots do not
    affect the domain and are set one unit further out.
    """
    spans = np.concatenate([[1.0], intervals, [1.0]])
    return np.concatenate([[0.0], np.cumsum(spans)])


# --------------------------------------------------------------------------------------
# Tags


def sharp_edge_mask(topology, crease_edges=None, crease_sharpness=None):
    """(E,) bool: edges the limit surface treats as boundaries.

    Boundary edges and infinitely sharp creases. Also returns (E,) bool of *semi*-sharp
    creases (finite positive sharpness), whose faces get no exact patch.
    """
    sharp = topology.edge_is_boundary.copy()
    semi = np.zeros(topology.n_edges, dtype=bool)
    if crease_edges is not None and len(crease_edges):
        ce = np.asarray(crease_edges, dtype=np.int64).reshape(-1, 2)
        cs = np.asarray(crease_sharpness, dtype=float).reshape(-1)
        if len(cs) != len(ce):
            raise ParameterError(f"{len(ce)} crease edges but {len(cs)} sharpness values")
        eid = topology.edge_index(ce)
        if (eid < 0).any():
            i = int(np.flatnonzero(eid < 0)[0])
            raise TopologyError(f"crease edge {tuple(ce[i])} is not an edge of the mesh")
        # OpenSubdiv's convention: sharpness >= 10 is infinitely sharp.
        inf = cs >= SHARPNESS_INFINITE
        sharp[eid[inf]] = True
        semi[eid[~inf & (cs > 0)]] = True
    return sharp, semi


def _corner_arrays(topology):
    t = topology
    return t.face_vertices, t.corner_next, t.corner_prev, t.corner_twin, t.corner_edge


def catmull_clark_regular_faces(
    topology,
    sharp: np.ndarray,
    semi: np.ndarray | None = None,
    corner_vertices: np.ndarray | None = None,
    boundary: str = "edge-only",
) -> np.ndarray:
    """(F,) bool: faces whose Catmull-Clark limit is exactly one bicubic B-spline patch.

    A face qualifies when it is a quad, none of its edges is semi-sharp, and at each of
    its four corners (v, the corner's vertex) one of these holds:
      * v is smooth (no sharp edge): valence 4, every face at v a quad;
      * v lies on a regular sharp line (exactly two sharp edges at v, boundary or crease)
        and the sector of faces between them that holds this face has two quads;
      * v is a sharp corner (an explicit infinitely sharp corner, >= 3 sharp edges, or a
        boundary vertex with one face) and both face edges at v are sharp.
    Darts (one sharp edge) and every other configuration are irregular.
    """
    t = topology
    fv, nxt, prv, twin, cedge = _corner_arrays(t)
    F = t.n_faces
    quad = t.face_sizes == 4
    if semi is None:
        semi = np.zeros(t.n_edges, dtype=bool)
    # Per-vertex facts.
    n_sharp = np.bincount(t.edges[sharp].ravel(), minlength=t.n_vertices)
    face_quad_at_corner = quad[t.corner_face]
    all_quads_at_v = np.bincount(fv, weights=~face_quad_at_corner, minlength=t.n_vertices) == 0
    is_corner_v = n_sharp >= 3
    if corner_vertices is not None and len(corner_vertices):
        is_corner_v = is_corner_v.copy()
        is_corner_v[np.asarray(corner_vertices, dtype=np.int64)] = True
    if boundary == "edge-and-corner":
        # One face at a boundary vertex = a corner (both its edges are boundary edges);
        # under "edge-only" it is a crease vertex whose sector has one face: irregular.
        is_corner_v = is_corner_v | ((t.vertex_face_count == 1) & t.vertex_is_boundary)

    # Per corner h (vertex fv[h] of face corner_face[h]): its two face edges.
    e_out = sharp[cedge]  # edge from v to next
    e_in = sharp[cedge[prv]]  # edge from prev to v
    v = fv
    smooth_ok = (n_sharp[v] == 0) & (t.vertex_valence[v] == 4) & all_quads_at_v[v]
    # Regular sharp line: exactly one of this face's edges at v is sharp, and across
    # the other edge lies one quad whose other edge at v is sharp.
    one_sharp = e_out ^ e_in
    # Across the non-sharp edge: if e_out is sharp, cross e_in (edge of prev(h)):
    # twin(prev(h)) leaves v in the neighbour; its "in" edge at v is prev(twin(prev h)).
    tp = twin[prv]
    nb_in = np.where(tp >= 0, cedge[prv[np.maximum(tp, 0)]], 0)
    # If e_in is sharp, cross e_out (edge of h): twin(h) ends at v; the neighbour's
    # corner at v is next(twin(h)), whose out edge is cedge[next(twin(h))].
    th = twin
    nb_out = np.where(th >= 0, cedge[nxt[np.maximum(th, 0)]], 0)
    nb_face_in = np.where(tp >= 0, t.corner_face[np.maximum(tp, 0)], 0)
    nb_face_out = np.where(th >= 0, t.corner_face[nxt[np.maximum(th, 0)]], 0)
    line_ok = (n_sharp[v] == 2) & ~is_corner_v[v] & one_sharp & np.where(
        e_out, (tp >= 0) & sharp[nb_in] & quad[nb_face_in], False
    ) | (
        (n_sharp[v] == 2)
        & ~is_corner_v[v]
        & one_sharp
        & np.where(e_in, (th >= 0) & sharp[nb_out] & quad[nb_face_out], False)
    )
    corner_ok = is_corner_v[v] & e_out & e_in
    ok = smooth_ok | line_ok | corner_ok
    ok &= ~semi[cedge]
    # A corner explicitly tagged sharp is never "smooth".
    if corner_vertices is not None and len(corner_vertices):
        ok &= ~(is_corner_v[v] & ~(e_out & e_in))
    bad_per_face = np.bincount(t.corner_face, weights=~ok, minlength=F)
    return quad & (bad_per_face == 0)


def catmull_clark_face_nets(
    topology,
    points: np.ndarray,
    faces: np.ndarray,
    rotation: np.ndarray,
    sharp: np.ndarray,
) -> np.ndarray:
    """The 4x4 bicubic B-spline nets of regular faces: (k, 4, 4, d).

    Args:
        topology: the quad-dominant cage topology.
        points: (V, d) positions (d = 3, or 4 for homogeneous).
        faces: (k,) regular face ids (see :func:`catmull_clark_regular_faces`).
        rotation: (k,) which corner (0..3) of each face sits at the patch's (0, 0).
        sharp: (E,) bool sharp edges (boundary or infinitely sharp crease).

    Net index [i, j]: i along u (corner 0 -> corner 1), j along v; the face occupies
    the cell between [1, 1] and [2, 2]. Points across sharp edges are phantoms: first
    the edge points ``2 A - B`` (A on the sharp edge, B the next one inwards), then the
    diagonal corner points from those (the order OpenSubdiv #1079 is about).
    """
    t = topology
    fv, nxt, prv, twin, cedge = _corner_arrays(t)
    faces = np.asarray(faces, dtype=np.int64)
    k = len(faces)
    P = np.asarray(points, dtype=float)
    d = P.shape[1]
    G = np.full((k, 4, 4, d), np.nan)
    h = np.empty((k, 4), dtype=np.int64)
    h[:, 0] = t.face_offsets[faces] + np.asarray(rotation, dtype=np.int64)
    for c in range(1, 4):
        h[:, c] = nxt[h[:, c - 1]]
    for c in range(4):
        i, j = _CORNER[c]
        G[:, i, j] = P[fv[h[:, c]]]
    edge_sharp = sharp[cedge[h]]  # (k, 4)
    # Points across each non-sharp edge c.
    for c in range(4):
        c1 = (c + 1) % 4
        tw = twin[h[:, c]]
        has = (tw >= 0) & ~edge_sharp[:, c]
        tws = np.maximum(tw, 0)
        near_c = P[fv[nxt[nxt[tws]]]]
        near_c1 = P[fv[prv[tws]]]
        a = _CORNER[c] + _OUT[c]
        b = _CORNER[c1] + _OUT[c]
        G[has, a[0], a[1]] = near_c[has]
        G[has, b[0], b[1]] = near_c1[has]
    # Diagonal points at corners whose two edges are both non-sharp.
    for c in range(4):
        cp = (c - 1) % 4
        has = ~edge_sharp[:, c] & ~edge_sharp[:, cp]
        tw = np.maximum(twin[h[:, c]], 0)
        s = np.maximum(twin[nxt[tw]], 0)
        dpos = _CORNER[c] + _OUT[c] + _OUT[cp]
        G[has, dpos[0], dpos[1]] = P[fv[prv[s]]][has]
    # Phantom edge points: reflect the inner row across each sharp edge.
    for c in range(4):
        c1 = (c + 1) % 4
        m = edge_sharp[:, c]
        for corner in (c, c1):
            a = _CORNER[corner]
            outside = a + _OUT[c]
            inside = a - _OUT[c]
            G[m, outside[0], outside[1]] = 2 * G[m, a[0], a[1]] - G[m, inside[0], inside[1]]
    # Phantom corner points, only now that every edge point exists.
    for c in range(4):
        cp = (c - 1) % 4
        dpos = _CORNER[c] + _OUT[c] + _OUT[cp]
        m_c = edge_sharp[:, c]
        m_p = edge_sharp[:, cp] & ~m_c
        # Edge c sharp: reflect across it, in the column/row beyond edge cp's side.
        a = _CORNER[c] + _OUT[cp]
        G[m_c, dpos[0], dpos[1]] = (
            2 * G[m_c, a[0], a[1]] - G[m_c, (a - _OUT[c])[0], (a - _OUT[c])[1]]
        )
        a = _CORNER[c] + _OUT[c]
        G[m_p, dpos[0], dpos[1]] = (
            2 * G[m_p, a[0], a[1]] - G[m_p, (a - _OUT[cp])[0], (a - _OUT[cp])[1]]
        )
    if np.isnan(G).any():
        bad = int(faces[np.flatnonzero(np.isnan(G).any(axis=(1, 2, 3)))[0]])
        raise TopologyError(f"face {bad} has no complete regular one-ring")
    return G


# --------------------------------------------------------------------------------------
# Packing


def _face_neighbours(topology, sharp: np.ndarray):
    """For each corner h: the face across its edge and that face's aligned corner.

    Returns (nb_face (H,), nb_corner (H,)), -1 where the edge is sharp or a boundary.
    ``nb_corner`` is the corner of the neighbour that plays the role of ``h`` in the
    neighbour's own frame when the grid continues straight across the edge.
    """
    t = topology
    tw = t.corner_twin
    ok = (tw >= 0) & ~sharp[t.corner_edge]
    tws = np.maximum(tw, 0)
    nb_face = np.where(ok, t.corner_face[tws], -1)
    # Crossing edge c (corner h) of face f into g via twin t: in g's aligned frame t is
    # the edge opposite to c, i.e. g's corner c + 2 is t.
    nb_corner = np.where(ok, tws, -1)
    return nb_face, nb_corner


def pack_regular_faces(
    topology,
    regular: np.ndarray,
    sharp: np.ndarray,
    max_span: int | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Group regular faces into rectangular blocks: [(face_grid (W, H), rotation (W, H))].

    Greedy: from the lowest unused regular face, grow a row along u while the next face
    (across a non-sharp edge) is regular, unused and in the row, then add rows along v
    while the whole next row is. Rows that would close on themselves (a ring around a
    torus) stop at half the ring, so no face is bounded by its own seam. The loop runs
    per block row/column, each step vectorized over a row, not per face.
    """
    t = topology
    F = t.n_faces
    nb_face, nb_corner = _face_neighbours(t, sharp)
    used = ~np.asarray(regular, dtype=bool).copy()
    off = t.face_offsets
    blocks: list[tuple[np.ndarray, np.ndarray]] = []
    cap = max_span if max_span is not None else F

    def step(faces_row: np.ndarray, rot_row: np.ndarray, c: int):
        """Neighbours of a row of faces across their edge c (0..3 in their own frame)."""
        h = off[faces_row] + (rot_row + c) % 4
        g = nb_face[h]
        tw = nb_corner[h]
        # In g, tw is the corner at position c + 2 (opposite edge): rotation of g.
        rot = np.where(g >= 0, (tw - off[np.maximum(g, 0)] - (c + 2)) % 4, 0)
        return g, rot

    def ring_length(f0: int, r0: int, c: int) -> int | None:
        """Length of the closed strip of faces through f0 along direction c, if any."""
        f, r = np.array([f0]), np.array([r0])
        for n in range(1, F + 1):
            f, r = step(f, r, c)
            if f[0] < 0:
                return None
            if f[0] == f0:
                return n
        return None

    def grow(seed: int, rot0: int) -> tuple[np.ndarray, np.ndarray]:
        """The block grown from ``seed`` with frame rotation ``rot0`` (reads ``used``)."""
        taken = used.copy()
        # Row along u (direction: edge 1 of the face, towards +u).
        row_f = [seed]
        row_r = [rot0]
        taken[seed] = True
        lim_u = cap
        ring = ring_length(seed, rot0, 1)
        if ring is not None:
            lim_u = min(lim_u, (ring + 1) // 2)
        while len(row_f) < lim_u:
            g, r = step(np.array([row_f[-1]]), np.array([row_r[-1]]), 1)
            gi = int(g[0])
            if gi < 0 or taken[gi]:
                break
            row_f.append(gi)
            row_r.append(int(r[0]))
            taken[gi] = True
        rows_f = [np.array(row_f)]
        rows_r = [np.array(row_r)]
        lim_v = cap
        ring = ring_length(seed, rot0, 2)
        if ring is not None:
            lim_v = min(lim_v, (ring + 1) // 2)
        while len(rows_f) < lim_v:
            g, r = step(rows_f[-1], rows_r[-1], 2)
            if (g < 0).any() or taken[g].any() or len(np.unique(g)) < len(g):
                break
            # The new row must itself run straight along u: each face's +u neighbour
            # is the next face of the row.
            if len(g) > 1:
                g2, r2 = step(g[:-1], r[:-1], 1)
                if not (np.array_equal(g2, g[1:]) and np.array_equal(r2, r[1:])):
                    break
            rows_f.append(g)
            rows_r.append(r)
            taken[g] = True
        return np.stack(rows_f, axis=1), np.stack(rows_r, axis=1)

    for seed in range(F):
        if used[seed]:
            continue
        # Try the four frames of the seed face and keep the largest block.
        best = max((grow(seed, r0) for r0 in range(4)), key=lambda b: b[0].size)
        used[best[0].ravel()] = True
        blocks.append(best)
    return blocks


def _block_net(nets: np.ndarray, W: int, H: int) -> np.ndarray:
    """Assemble per-face 4x4 nets (W*H, 4, 4, d) laid out (a, b) into a (W+3, H+3) net."""
    d = nets.shape[-1]
    g = nets.reshape(W, H, 4, 4, d)
    out = np.empty((W + 3, H + 3, d))
    # Each face contributes its full net; overlapping entries agree for a valid block.
    for i in range(4):
        for j in range(4):
            out[i : i + W, j : j + H] = g[:, :, i, j]
    return out


def catmull_clark_patches(
    topology,
    points: np.ndarray,
    crease_edges: np.ndarray | None = None,
    crease_sharpness: np.ndarray | None = None,
    corner_vertices: np.ndarray | None = None,
    corner_sharpness: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    max_span: int | None = None,
    boundary: str = "edge-only",
    edge_intervals: np.ndarray | None = None,
) -> PatchLayout:
    """The exact bicubic patches of a Catmull-Clark limit surface, packed.

    Args:
        topology: cage topology (any face degrees; non-quads are irregular).
        points: (V, 3) cage positions.
        crease_edges, crease_sharpness: tagged creases (inf = sharp; finite = semi-sharp,
            whose faces are left to approximation).
        corner_vertices, corner_sharpness: tagged corners (inf sharp ones are corners).
        weights: (V,) rational weights or None.
        max_span: largest block side in faces (None: unlimited).
        boundary: Catmull-Clark boundary option, "edge-only" (one-face boundary
            vertices are crease vertices: their faces are irregular) or
            "edge-and-corner" (they are sharp corners: corner patches).
        edge_intervals: (E,) knot intervals of non-uniform Catmull-Clark, or None. Exact
            non-uniform patches need tensor-product intervals (every quad's opposite
            edges equal, so intervals are constant along each strip) and a closed,
            crease-free region around each block (two rings of valence-4 vertices):
            faces where that fails are reported irregular.

    Returns:
        :class:`PatchLayout` with clamped patches and the irregular faces.
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] != topology.n_vertices:
        raise ParameterError(f"points must be ({topology.n_vertices}, 3), got {P.shape}")
    if not np.isfinite(P).all():
        raise GeometryError(
            f"vertex {int(np.flatnonzero(~np.isfinite(P).all(axis=1))[0])} is not finite"
        )
    w = np.ones(len(P)) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (len(P),) or not np.isfinite(w).all() or (w <= 0).any():
        raise ParameterError("weights must be one positive finite number per vertex")
    Ph = np.concatenate([P * w[:, None], w[:, None]], axis=1)
    sharp, semi = sharp_edge_mask(topology, crease_edges, crease_sharpness)
    cv = None
    if corner_vertices is not None and len(corner_vertices):
        cvs = np.asarray(corner_sharpness, dtype=float)
        inf_v = cvs >= SHARPNESS_INFINITE
        cv = np.asarray(corner_vertices, dtype=np.int64)[inf_v]
        # Semi-sharp corners: their faces are approximated.
        semi_v = np.asarray(corner_vertices, dtype=np.int64)[~inf_v & (cvs > 0)]
    else:
        semi_v = np.zeros(0, np.int64)
    regular = catmull_clark_regular_faces(topology, sharp, semi, cv, boundary)
    if len(semi_v):
        touch = np.isin(topology.face_vertices, semi_v)
        regular &= np.bincount(topology.corner_face, weights=touch, minlength=topology.n_faces) == 0
    d = None
    if edge_intervals is not None:
        d = np.asarray(edge_intervals, dtype=float)
        if d.shape != (topology.n_edges,) or not np.isfinite(d).all() or (d < 0).any():
            raise ParameterError(
                f"edge_intervals must be {topology.n_edges} finite numbers >= 0, got shape "
                f"{d.shape}"
            )
        # Tensor-product intervals: a quad's opposite edges carry the same interval.
        quad = topology.face_sizes == 4
        ce = topology.corner_edge
        o = topology.face_offsets[:-1]
        opp_ok = np.zeros(topology.n_faces, dtype=bool)
        q = np.flatnonzero(quad)
        opp_ok[q] = (d[ce[o[q]]] == d[ce[o[q] + 2]]) & (d[ce[o[q] + 1]] == d[ce[o[q] + 3]])
        regular = regular.copy()
        if not opp_ok[quad].all():
            regular = np.zeros_like(regular)  # not a tensor product anywhere: no exact patch
        if (sharp & ~topology.edge_is_boundary).any():
            # Tagged creases with knot intervals: not handled exactly (zero intervals are
            # the non-uniform way to make creases, and those are exact).
            regular = np.zeros_like(regular)
    patches: list[BSplinePatch] = []
    face_patch = np.full(topology.n_faces, -1, dtype=np.int64)
    corners_sharp = boundary == "edge-and-corner"
    todo = regular.copy()
    # Two rounds for non-uniform cages: a block that is not one tensor product as a
    # whole is split into its faces; the faces that pass on their own are packed again.
    for _round in range(2 if d is not None else 1):
        blocks = pack_regular_faces(topology, todo, sharp, max_span)
        retry = np.zeros(topology.n_faces, dtype=bool)
        for fgrid, rgrid in blocks:
            W, H = fgrid.shape
            ku = kv = None
            if d is not None:
                knots = _block_nu_knots(topology, fgrid, rgrid, d, corners_sharp)
                if knots is None and fgrid.size > 1:
                    for a in range(W):
                        for b in range(H):
                            one = _block_nu_knots(
                                topology,
                                fgrid[a : a + 1, b : b + 1],
                                rgrid[a : a + 1, b : b + 1],
                                d,
                                corners_sharp,
                            )
                            if one is not None:
                                retry[fgrid[a, b]] = True
                            else:
                                regular[fgrid[a, b]] = False
                    continue
                if knots is None:
                    regular[fgrid.ravel()] = False
                    continue
                ku, kv = knots
                if ku[W + 3] - ku[3] <= 0 or kv[H + 3] - kv[3] <= 0:
                    continue  # a degenerate block (zero width): no surface area to write
            nets = catmull_clark_face_nets(topology, Ph, fgrid.ravel(), rgrid.ravel(), sharp)
            face_patch[fgrid.ravel()] = len(patches)
            patches.append(
                _to_patch(_block_net(nets, W, H), 3, fgrid, exact=True, knots_u=ku, knots_v=kv)
            )
        if not retry.any():
            break
        todo = retry
    if d is not None and retry.any():
        regular[retry & (face_patch < 0)] = False
    return PatchLayout(
        patches=tuple(patches),
        irregular_faces=np.flatnonzero(~regular),
        face_patch=face_patch,
    )


# --------------------------------------------------------------------------------------
# Doo-Sabin


def doo_sabin_regular_vertices(topology) -> np.ndarray:
    """(V,) bool: interior vertices of valence 4 whose four faces are quads.

    Around such a vertex the Doo-Sabin limit is one biquadratic B-spline patch with the
    3x3 net of the vertex and its eight neighbours in the four quads.
    """
    t = topology
    quad_corner = (t.face_sizes == 4)[t.corner_face]
    all_quads = np.bincount(t.face_vertices, weights=~quad_corner, minlength=t.n_vertices) == 0
    return (~t.vertex_is_boundary) & (t.vertex_valence == 4) & all_quads


def doo_sabin_vertex_nets(
    topology, points: np.ndarray, vertices: np.ndarray, corners: np.ndarray | None = None
):
    """3x3 nets around regular vertices: (k, 3, 3, d), vertex at [1, 1].

    ``corners`` (k,) picks each vertex's frame: the corner's face holds net points
    [1,1], [2,1], [2,2], [1,2] (u along the corner's edge); default the first corner.
    """
    t = topology
    fv, nxt, prv, twin, _ = _corner_arrays(t)
    P = np.asarray(points, dtype=float)
    vertices = np.asarray(vertices, dtype=np.int64)
    if corners is None:
        first = np.full(t.n_vertices, -1, dtype=np.int64)
        first[fv[::-1]] = np.arange(len(fv))[::-1]
        h = first[vertices]
    else:
        h = np.asarray(corners, dtype=np.int64)
    G = np.empty((len(vertices), 3, 3, P.shape[1]))
    # The four faces around v counter-clockwise (next face's corner = twin(prev(h))):
    # the corner's next / opposite / previous vertices map to net cells rotating by 90
    # degrees each step.
    cells = [
        ((2, 1), (2, 2), (1, 2)),
        ((1, 2), (0, 2), (0, 1)),
        ((0, 1), (0, 0), (1, 0)),
        ((1, 0), (2, 0), (2, 1)),
    ]
    G[:, 1, 1] = P[vertices]
    cur = h
    for k in range(4):
        a, b, c = cells[k]
        G[:, a[0], a[1]] = P[fv[nxt[cur]]]
        G[:, b[0], b[1]] = P[fv[nxt[nxt[cur]]]]
        G[:, c[0], c[1]] = P[fv[prv[cur]]]
        cur = twin[prv[cur]]
    return G


def pack_regular_vertices(
    topology, regular: np.ndarray, max_span: int | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Group Doo-Sabin-regular vertices into rectangular grids of the vertex lattice.

    Returns [(vertex grid (W, H), frame corner grid (W, H))]. A vertex's frame is one of
    its corners (u along the corner's edge, v towards the face's previous vertex); the
    next vertex along +u has frame next(twin(next h)), along +v twin(next(next h)).
    Greedy like :func:`pack_regular_faces` (rings stop at half their length); the
    blocks partition the regular vertices, so their patches tile the regular region.
    """
    t = topology
    fv, nxt, prv, tw, _ = _corner_arrays(t)
    V = t.n_vertices
    used = ~np.asarray(regular, dtype=bool).copy()
    first = np.full(V, -1, dtype=np.int64)
    first[fv[::-1]] = np.arange(len(fv))[::-1]
    cap = max_span if max_span is not None else V

    def step(h: np.ndarray, direction: int) -> np.ndarray:
        """Frame corners of the next vertices along +u (0) or +v (1); -1 if none."""
        if direction == 0:
            a = tw[nxt[h]]
            return np.where(a >= 0, nxt[np.maximum(a, 0)], -1)
        return tw[nxt[nxt[h]]]

    def ring(h0: int, direction: int) -> int | None:
        h = np.array([h0])
        for n in range(1, V + 1):
            h = step(h, direction)
            if h[0] < 0 or used[fv[h[0]]] and fv[h[0]] != fv[h0]:
                return None
            if fv[h[0]] == fv[h0]:
                return n
        return None

    def grow(h0: int) -> np.ndarray:
        """The block of frame corners grown from h0 (``used`` is only read)."""
        taken = used.copy()
        row = [h0]
        taken[fv[h0]] = True
        lim = cap
        r = ring(h0, 0)
        if r is not None:
            lim = min(lim, (r + 1) // 2)
        while len(row) < lim:
            nh = int(step(np.array([row[-1]]), 0)[0])
            if nh < 0 or taken[fv[nh]]:
                break
            row.append(nh)
            taken[fv[nh]] = True
        rows = [np.array(row)]
        lim = cap
        r = ring(h0, 1)
        if r is not None:
            lim = min(lim, (r + 1) // 2)
        while len(rows) < lim:
            nh = step(rows[-1], 1)
            if (nh < 0).any():
                break
            vs = fv[nh]
            if taken[vs].any() or len(np.unique(vs)) < len(vs):
                break
            if len(nh) > 1 and not np.array_equal(step(nh[:-1], 0), nh[1:]):
                break
            rows.append(nh)
            taken[vs] = True
        return np.stack(rows, axis=1)

    blocks: list[tuple[np.ndarray, np.ndarray]] = []
    for seed in range(V):
        if used[seed]:
            continue
        # Try the seed's four frames and keep the largest block.
        h, best = int(first[seed]), None
        for _ in range(int(t.vertex_face_count[seed])):
            cand = grow(h)
            if best is None or cand.size > best.size:
                best = cand
            h = int(tw[prv[h]])
            if h < 0:
                break
        used[fv[best]] = True
        blocks.append((fv[best], best))
    return blocks


def doo_sabin_patches(topology, points: np.ndarray, max_span: int | None = None) -> PatchLayout:
    """Exact biquadratic patches of a Doo-Sabin limit surface, packed.

    Around a regular vertex (interior, valence 4, four quads) the limit is the
    biquadratic B-spline of its 3x3 net; vertices forming a grid share one patch with
    the (W+2) x (H+2) net (C1 joins). ``faces`` of a patch holds its vertex grid,
    ``face_patch`` is per *vertex*, ``irregular_faces`` lists the irregular *vertices*.
    """
    P = np.asarray(points, dtype=float)
    if not np.isfinite(P).all():
        raise GeometryError("cage has non-finite vertices")
    reg = doo_sabin_regular_vertices(topology)
    Ph = np.concatenate([P, np.ones((len(P), 1))], axis=1)
    patches = []
    vp = np.full(topology.n_vertices, -1, dtype=np.int64)
    for vgrid, cgrid in pack_regular_vertices(topology, reg, max_span):
        W, H = vgrid.shape
        nets = doo_sabin_vertex_nets(topology, Ph, vgrid.ravel(), cgrid.ravel())
        g = nets.reshape(W, H, 3, 3, 4)
        net = np.empty((W + 2, H + 2, 4))
        for i in range(3):
            for j in range(3):
                net[i : i + W, j : j + H] = g[:, :, i, j]
        vp[vgrid.ravel()] = len(patches)
        patches.append(_to_patch(net, 2, vgrid, exact=True))
    return PatchLayout(patches=tuple(patches), irregular_faces=np.flatnonzero(~reg), face_patch=vp)


# --------------------------------------------------------------------------------------
# Limit positions


def limit_positions_cc(topology, points: np.ndarray) -> np.ndarray:
    """Catmull-Clark limit positions of the vertices of an all-quad closed mesh.

    (18.6.12): c1 = (n^2 v + 4 sum e_j + sum f_j) / (n (n + 5)), e_j the neighbours,
    f_j the diagonal vertices of the quads at v. Vectorized over corners.
    """
    t = topology
    if not (t.face_sizes == 4).all():
        raise TopologyError("limit_positions_cc needs an all-quad mesh (refine once first)")
    if not t.is_closed:
        raise TopologyError("limit_positions_cc handles closed meshes only")
    P = np.asarray(points, dtype=float)
    fv, nxt, prv, _, _ = _corner_arrays(t)
    n = t.vertex_valence.astype(float)
    acc = (n**2)[:, None] * P
    # Each corner contributes its next vertex (an edge neighbour, once per edge since the
    # mesh is closed) and its diagonal vertex.
    np.add.at(acc, fv, 4 * P[fv[nxt]] + P[fv[nxt[nxt]]])
    return acc / (n * (n + 5))[:, None]


# --------------------------------------------------------------------------------------
# Limit positions with sharp features, and the approximation of irregular regions


def limit_positions_sharp(
    topology, points: np.ndarray, edge_sharp: np.ndarray, vertex_corner: np.ndarray
) -> np.ndarray:
    """Catmull-Clark limit positions of an all-quad mesh with infinitely sharp features.

    Smooth vertices and darts (fewer than two sharp edges): (18.6.12). Crease vertices
    (exactly two sharp edges, boundary edges included): the cubic B-spline curve limit
    (a + 4 v + b) / 6 along the two sharp edges. Corners (tagged, or three or more sharp
    edges): the vertex itself.
    """
    t = topology
    if not (t.face_sizes == 4).all():
        raise TopologyError("limit positions need an all-quad mesh (refine once first)")
    P = np.asarray(points, dtype=float)
    fv, nxt, _, _, _ = _corner_arrays(t)
    n = t.vertex_valence.astype(float)
    smooth = (n**2)[:, None] * P
    np.add.at(smooth, fv, 4 * P[fv[nxt]] + P[fv[nxt[nxt]]])
    # On a boundary the corner walk misses the edge whose only face is on the other side;
    # those vertices use the crease/corner rules below, so the smooth value is unused.
    smooth /= (n * (n + 5))[:, None]
    se = t.edges[edge_sharp]
    n_sharp = np.bincount(se.ravel(), minlength=t.n_vertices)
    crease_sum = np.zeros_like(P)
    np.add.at(crease_sum, se[:, 0], P[se[:, 1]])
    np.add.at(crease_sum, se[:, 1], P[se[:, 0]])
    crease = (crease_sum + 4 * P) / 6
    out = np.where((n_sharp == 2)[:, None], crease, smooth)
    corner = vertex_corner | (n_sharp >= 3)
    return np.where(corner[:, None], P, out)


def _basis(knots: np.ndarray, degree: int, x: np.ndarray, nu: int = 0) -> np.ndarray:
    """Dense B-spline basis (len(x), n) (or its nu-th derivative) at x."""
    n = len(knots) - degree - 1
    return BSpline(knots, np.eye(n), degree, extrapolate=False)(x, nu)


def graded_knots(segments: int, grading: float = 2.0) -> np.ndarray:
    """Clamped cubic knots on [0, 1], symmetric, denser towards both ends.

    Near an extraordinary vertex the limit surface, as a function of the Catmull-Clark
    parameter, behaves like r^(log2(1/lambda)) (lambda the subdominant eigenvalue), which
    a polynomial matches badly; grading the knots like x^grading near the ends makes
    the cells there small. Symmetric, so neighbouring patches sharing an edge (in either
    direction) have the same knots and their boundary curves can be identical.
    """
    s = np.linspace(0.0, 1.0, segments + 1)
    g = np.where(s <= 0.5, 0.5 * (2 * s) ** grading, 1 - 0.5 * (2 * (1 - s)) ** grading)
    g[0], g[-1] = 0.0, 1.0
    return np.concatenate([[0.0] * 3, g, [1.0] * 3])


@dataclass(frozen=True, eq=False)
class LimitPatches:
    """Exact and fitted B-spline patches covering a Catmull-Clark limit surface.

    Attributes:
        exact: packed exact patches (parameter domain: faces of the *base* mesh).
        fitted: one fitted bicubic patch per irregular base face, domain [0, 1]^2
            (rational when the cage has weights).
        fitted_faces: (k,) the base face of each fitted patch.
        base_levels: Catmull-Clark steps from the cage to the base mesh (0, or 1 when the
            cage has non-quad faces).
        sample_levels: further steps used to sample the true limit over irregular faces.
        segments: knot spans per direction of each fitted patch.
        max_deviation: largest distance between a fitted patch and the true limit over
            the check points (exact limit positions at dyadic parameters and exact
            evaluations of the regular sub-patches); 0 when nothing is fitted.
        max_normal_gap_deg: largest angle between a fitted patch's normal and the true
            limit normal along its boundary (bounds the G1 gap to its neighbour).
        check_points: how many points the deviation was measured at.
    """

    exact: tuple[BSplinePatch, ...]
    fitted: tuple[BSplinePatch, ...]
    fitted_faces: np.ndarray
    base_levels: int
    sample_levels: int
    segments: int
    max_deviation: float
    max_normal_gap_deg: float
    check_points: int


def _tags_for(topology, crease_edges, crease_sharpness, corner_vertices, corner_sharpness):
    from cgdsl.kernel.subdivision.refine import Tags

    es = None
    if crease_edges is not None and len(crease_edges):
        es = np.zeros(topology.n_edges)
        eid = topology.edge_index(np.asarray(crease_edges, dtype=np.int64))
        if (eid < 0).any():
            raise TopologyError("a crease edge is not an edge of the mesh")
        es[eid] = np.asarray(crease_sharpness, dtype=float)
    vs = None
    if corner_vertices is not None and len(corner_vertices):
        vs = np.zeros(topology.n_vertices)
        vs[np.asarray(corner_vertices, dtype=np.int64)] = np.asarray(corner_sharpness, dtype=float)
    return Tags(edge_sharpness=es, vertex_sharpness=vs)


def _crease_lists(topology, tags):
    """Tags -> (crease_edges, crease_sharpness, corner_vertices, corner_sharpness)."""
    ce = cs = cv = cvs = None
    if tags.edge_sharpness is not None:
        m = tags.edge_sharpness > 0
        ce, cs = (
            topology.edges[m],
            np.where(tags.edge_sharpness[m] >= 10, np.inf, tags.edge_sharpness[m]),
        )
    if tags.vertex_sharpness is not None:
        m = tags.vertex_sharpness > 0
        cv = np.flatnonzero(m)
        cvs = np.where(tags.vertex_sharpness[m] >= 10, np.inf, tags.vertex_sharpness[m])
    return ce, cs, cv, cvs


def _track_grids(steps, base_topology, faces: np.ndarray):
    """Follow base faces through refinement steps.

    Returns (vertex grid (k, n+1, n+1) of fine vertex ids, cell faces (k, n, n), cell
    rotations (k, n, n)) at the last level, n = 2^levels; grid [a, b] is the point at
    parameter (a / n, b / n) of the base face (corner 0 at (0, 0), counter-clockwise).
    """
    t = base_topology
    k = len(faces)
    off = t.face_offsets
    fv = t.face_vertices
    G = np.empty((k, 2, 2), dtype=np.int64)
    h0 = off[faces]
    G[:, 0, 0] = fv[h0]
    G[:, 1, 0] = fv[h0 + 1]
    G[:, 1, 1] = fv[h0 + 2]
    G[:, 0, 1] = fv[h0 + 3]
    cell = faces.reshape(k, 1, 1).astype(np.int64)
    rot = np.zeros((k, 1, 1), dtype=np.int64)
    topo = t
    # Sub-cell (i, j) of a cell with rotation r is the child of corner r + c, and its own
    # corner 0 sits at the sub-cell's grid position given by child_rot (quad_split order:
    # child of corner h = [vertex, edge(h), face, edge(prev h)]).
    sub = [((0, 0), 0, 0), ((1, 0), 1, 3), ((1, 1), 2, 2), ((0, 1), 3, 1)]
    for step in steps:
        m = step.maps
        n = G.shape[1] - 1
        N = 2 * n
        G2 = np.empty((k, N + 1, N + 1), dtype=np.int64)
        G2[:, ::2, ::2] = m.vertex_point[G]
        a = np.stack([G[:, :-1, :], G[:, 1:, :]], axis=-1).reshape(-1, 2)
        G2[:, 1::2, ::2] = m.edge_point[topo.edge_index(a)].reshape(k, n, n + 1)
        b = np.stack([G[:, :, :-1], G[:, :, 1:]], axis=-1).reshape(-1, 2)
        G2[:, ::2, 1::2] = m.edge_point[topo.edge_index(b)].reshape(k, n + 1, n)
        G2[:, 1::2, 1::2] = m.face_point[cell]
        cell2 = np.empty((k, N, N), dtype=np.int64)
        rot2 = np.empty((k, N, N), dtype=np.int64)
        o = topo.face_offsets[cell]
        for (i, j), c, cr in sub:
            cell2[:, i::2, j::2] = o + (rot + c) % 4
            rot2[:, i::2, j::2] = cr
        G, cell, rot = G2, cell2, rot2
        topo = step.topology
    return G, cell, rot


#: Largest face degree or vertex valence the limit-patch fitting takes (see
#: catmull_clark_limit_patches): beyond it the fit's memory and time explode.
MAX_FIT_DEGREE = 16


def _fit_inputs(topology, points, tol, max_segments) -> tuple[np.ndarray, float]:
    """Checked (V, 3) points and the tolerance (default 1e-3 of the bounding-box
    diagonal) for the limit-patch fitters."""
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) != topology.n_vertices:
        raise ParameterError(f"points must be ({topology.n_vertices}, 3), got {P.shape}")
    if not np.isfinite(P).all():
        bad = int(np.flatnonzero(~np.isfinite(P).all(axis=1))[0])
        raise GeometryError(f"vertex {bad} is not finite")
    if tol is None:
        # hypot: the diagonal of a 1e300 cage does not overflow to INF
        tol = 1e-3 * float(np.hypot.reduce(P.max(axis=0) - P.min(axis=0)))
    if not (np.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a positive number, got {tol}")
    if max_segments < 1 or max_segments > 256:
        raise ParameterError(f"max_segments must be in 1..256, got {max_segments}")
    return P, float(tol)


def _refuse_high_degree(topology) -> None:
    """Fitting cost grows with the size of the extraordinary neighbourhoods (measured: a
    40-valent fan took 32 s and 3.6 GB before failing): refuse such cages up front."""
    worst_face = int(topology.face_sizes.max())
    worst_valence = int(topology.vertex_valence.max())
    if worst_face > MAX_FIT_DEGREE or worst_valence > MAX_FIT_DEGREE:
        what = (
            f"a face of {worst_face} corners"
            if worst_face > MAX_FIT_DEGREE
            else f"a vertex of valence {worst_valence}"
        )
        raise GeometryError(
            f"exact STEP: the cage has {what}; fitting limit patches is limited to "
            f"{MAX_FIT_DEGREE}; export it with faceted=true (or faceted_fallback=true)"
        )


def catmull_clark_limit_patches(
    topology,
    points: np.ndarray,
    crease_edges: np.ndarray | None = None,
    crease_sharpness: np.ndarray | None = None,
    corner_vertices: np.ndarray | None = None,
    corner_sharpness: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    boundary: str = "edge-only",
    tol: float | None = None,
    max_span: int | None = None,
    sample_levels: int | None = None,
    max_segments: int = 32,
    max_angle_deg: float = 1.0,
    best_effort: bool = False,
) -> LimitPatches:
    """B-spline patches for the whole Catmull-Clark limit surface of a cage.

    Regular faces give exact packed patches (:func:`catmull_clark_patches`). Irregular
    faces (next to extraordinary vertices, semi-sharp creases, darts, edge-only
    corners) are each fitted with one clamped bicubic patch with uniform knots:

    * samples: a submesh of the irregular faces plus two rings is refined
      ``sample_levels`` (L) times; the exact limit positions of its vertices (dyadic
      parameters) and exact points and tangents of its regular sub-patches are the
      data (``tests`` check that padding does not change them);
    * boundary curves first, one per cage edge and shared by the faces on both sides
      (so neighbours meet without gaps; along an edge between two valence-4 vertices
      the true curve is one cubic and the fit reproduces it to rounding), then the
      interior poles by least squares to the points and tangents, boundary fixed;
    * checks: the deviation is measured one level deeper (L + 1), at dyadic limit
      points and at other offsets in the regular sub-patches, so the cells at the
      extraordinary corners are measured inside too; the normal angle to the true limit
      is measured along every fitted face's boundary.

    Knot spans double (at most half the sample cells a side) until the deviation is at
    most ``tol`` (default 1e-3 of the cage's bounding-box diagonal) and the boundary
    normal angle at most ``max_angle_deg`` (best effort: only the distance is a hard
    requirement); if the spans run out, L grows (up to 6). When the cage has non-quad
    faces, one Catmull-Clark step first makes the base mesh. A rational cage
    (``weights``) is sampled and fitted in homogeneous 4D (rational Catmull-Clark is
    Catmull-Clark on (w P, w), projected): the fitted patches are rational bicubics
    (positive weights, else a GeometryError), boundary curves along edges between
    valence-4 vertices reproduce the exact rational neighbours', and the deviation and
    normal angle are measured in 3D. With ``best_effort`` an
    unreached tolerance returns the best fit (its ``max_deviation`` says how far it is)
    instead of raising: for queries that add that distance to their error bound.

    Raises:
        ParameterError: bad arguments (shapes, tol, weights, levels);
        GeometryError: the tolerance was not reached (the message says what was) and
            ``best_effort`` is false.
    """
    from cgdsl.kernel.subdivision.refine import refine_levels

    P, tol = _fit_inputs(topology, points, tol, max_segments)
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (len(P),) or not np.isfinite(w).all() or (w <= 0).any():
            raise ParameterError("weights must be one positive finite number per vertex")
    _refuse_high_degree(topology)
    tags = _tags_for(topology, crease_edges, crease_sharpness, corner_vertices, corner_sharpness)
    base_t, base_tags, base_levels = topology, tags, 0
    Ph = P if weights is None else np.concatenate([P * w[:, None], w[:, None]], axis=1)
    if not (topology.face_sizes == 4).all():
        (step0,) = refine_levels(topology, "catmull-clark", 1, tags, boundary=boundary)
        base_t, base_tags, base_levels = step0.topology, step0.tags, 1
        Ph = step0.matrix @ Ph
    ce, cs, cv, cvs = _crease_lists(base_t, base_tags)
    Pb = Ph[:, :3] / Ph[:, 3:4] if Ph.shape[1] == 4 else Ph
    bw = None if Ph.shape[1] == 3 else Ph[:, 3]
    layout = catmull_clark_patches(
        base_t, Pb, ce, cs, cv, cvs, weights=bw, max_span=max_span, boundary=boundary
    )
    irr = layout.irregular_faces
    if len(irr) == 0:
        return LimitPatches(
            layout.patches, (), np.zeros(0, np.int64), base_levels, 0, 0, 0.0, 0.0, 0
        )
    # Sharpness decays by one per level: sample deeper than the largest finite one.
    finite = cs[np.isfinite(cs)] if cs is not None else np.zeros(0)
    # Rational cages are sampled and fitted in homogeneous 4D (x w, y w, z w, w): the
    # refinement, the limit stencils and the regular sub-cell nets are all linear, so
    # the 4D data are the exact Catmull-Clark limit of the homogeneous cage, and a
    # polynomial bicubic fit of them is a rational bicubic patch in 3D.
    sub_t, sub_P, sub_tags, sub_irr = _padded_submesh(base_t, Ph, base_tags, irr)
    if sample_levels is None:
        # 16 x 16 sample cells per irregular face (checked on 32 x 32) unless the padded
        # submesh is large: its check level would have sub_faces * 4^(L+1) faces.
        L = 4 if sub_t.n_faces * 4**5 <= 2_000_000 else 3
        if len(finite):
            L = max(L, int(np.ceil(finite.max())) + 1)
    else:
        L = int(sample_levels)
        if not 1 <= L <= 8:
            raise ParameterError(f"sample_levels must be in 1..8, got {sample_levels}")
    k = len(irr)
    # Deeper levels only while the check level stays within a few million faces.
    max_level = max(L, min(6, int(np.log(8e6 / sub_t.n_faces) / np.log(4)) - 1))
    fitted, dev, gap, segments, L, n_checks = _fit_to_tol(
        lambda lv: _sample_irregular(sub_t, sub_P, sub_tags, boundary, sub_irr, lv),
        base_t, irr, L, max_level, tol, max_segments, max_angle_deg,
    )
    if not _positive_weights(fitted):
        # The limit's w is positive (a convex combination of the cage's weights), but
        # with weights of very different sizes the fit of it need not be: such a patch
        # would have poles, so it is refused even with best_effort.
        lo = min(float(p.weights.min()) for p in fitted)
        raise GeometryError(
            f"the rational fit of the {k} irregular faces has a non-positive pole weight "
            f"({lo:.3g}) at {segments} knot spans on {L} sample levels: the cage's weights "
            f"range from {float(w.min()):.3g} to {float(w.max()):.3g}; use weights closer "
            "to each other, or export this surface faceted"
        )
    if dev > tol and not best_effort:
        raise GeometryError(
            f"could not approximate the {k} irregular faces to tol {tol:.3g}: "
            f"{segments} knot spans on {L} sample levels reach {dev:.3g}; raise tol, or "
            "export this surface faceted (the limit is singular at sharp corners tagged on "
            "smooth edges, |p - v| ~ r^0.6, which bicubic patches follow only slowly)"
        )
    return LimitPatches(
        exact=layout.patches,
        fitted=tuple(fitted),
        fitted_faces=irr,
        base_levels=base_levels,
        sample_levels=L,
        segments=segments,
        max_deviation=float(dev),
        max_normal_gap_deg=float(gap),
        check_points=n_checks,
    )


def _fit_to_tol(sample, fit_t, irr, L, max_level, tol, max_segments, max_angle_deg):
    """Fit the domains ``irr`` of ``fit_t`` (quads: their sides are its edges) until the
    deviation is at most ``tol``; ``sample(levels)`` gives the exact limit data
    (:class:`_Samples`) over the domains after that many refinement levels.

    Knot spans double while the deviation or the boundary normal angle is too large (at
    most half the sample cells a side, at most ``max_segments``); then the sample level
    grows, up to ``max_level``. Returns (patches, deviation, normal gap in degrees,
    spans, sample level, number of check points); the caller decides whether the
    deviation is good enough.
    """
    # The check level of one round is the fit level of the next: sample it once.
    cache: dict[int, _Samples] = {}

    def at(levels: int) -> _Samples:
        if levels not in cache:
            for old in [x for x in cache if x < levels - 1]:
                del cache[old]
            cache[levels] = sample(levels)
        return cache[levels]

    while True:
        fit_s = at(L)
        # Independent check points one level deeper: dyadic limit points of level L + 1
        # (inside the cells at extraordinary corners too, which have no interior
        # samples at level L) and exact points of its regular cells at other offsets.
        chk_s = at(L + 1)
        # A few samples per knot span suffice; keep the least-squares systems small on
        # deep levels (N = 32 cells a side already give 4 cells per span).
        fit_off = np.linspace(0.0, 1.0, 4) if fit_s.N <= 16 else np.array([0.5])
        chk_off = np.array([1 / 6, 1 / 2, 5 / 6]) if chk_s.N <= 16 else np.array([0.5])
        samples, tangents = fit_s.samples(fit_off, with_grid=True)
        checks, _ = chk_s.samples(chk_off, with_grid=True)
        normals = chk_s.boundary_normals()
        segments = 2
        while True:
            fitted, dev = _fit_domains(fit_t, irr, samples, checks, segments, tangents)
            # A rational fit with a non-positive pole weight is no patch: refine on.
            positive = _positive_weights(fitted)
            gap = _normal_gap(fitted, normals) if positive else np.inf
            good = dev <= tol and gap <= max_angle_deg
            # A non-finite deviation of a valid fit (coordinates near the float range)
            # does not improve.
            hopeless = positive and not np.isfinite(dev)
            # At most half as many spans as sample cells: every span then holds exact
            # samples of regular cells, also next to an extraordinary corner.
            if good or 2 * segments > min(max_segments, fit_s.N // 2) or hopeless:
                break
            segments *= 2
        # More sample levels only for the distance: the angle target is best effort.
        if dev <= tol or L >= max_level or hopeless:
            break
        L += 1
    return fitted, dev, gap, segments, L, int(sum(len(c[0]) for c in checks))


# --------------------------------------------------------------------------------------
# Doo-Sabin: the irregular regions


def _positive_weights(patches) -> bool:
    """Every rational patch has positive pole weights (so its w > 0 everywhere)."""
    return all(p.weights is None or bool((p.weights > 0).all()) for p in patches)


def _ring_next(topology, corners: np.ndarray) -> np.ndarray:
    """The corner after each of ``corners`` counter-clockwise round its vertex
    (``twin(prev(h))``), -1 past a boundary."""
    return topology.corner_twin[topology.corner_prev[corners]]


def _first_corners(topology) -> np.ndarray:
    """(V,) the lowest corner at each vertex."""
    first = np.full(topology.n_vertices, -1, dtype=np.int64)
    first[topology.face_vertices[::-1]] = np.arange(topology.n_corners)[::-1]
    return first


def _vertex_rings4(topology, corners: np.ndarray) -> np.ndarray:
    """(k, 4) the four corners round valence-4 vertices, from ``corners`` on (ccw)."""
    ring = [np.asarray(corners, dtype=np.int64)]
    for _ in range(3):
        ring.append(_ring_next(topology, ring[-1]))
    return np.stack(ring, axis=1)


def doo_sabin_dual_domains(topology) -> Topology:
    """The quad mesh whose faces are the patch domains of a Doo-Sabin base mesh.

    Every vertex v of a closed mesh whose vertices all have valence 4 owns one
    biquadratic-like patch; its domain is a quad whose corners are the limit points of
    v's four faces (their centroids) and whose sides are v's four edges, shared with the
    patches at the other ends. So the domains form the dual mesh: dual face v =
    ``[face(h), face(next h), face(next^2 h), face(next^3 h)]``, h the first corner at v
    and next the counter-clockwise ring step; dual vertex = base face, dual edge = base
    edge. Corner c of dual face v sits at parameter (0,0), (1,0), (1,1), (0,1).
    """
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    if not topology.is_closed or not (topology.vertex_valence == 4).all():
        raise TopologyError(
            "the Doo-Sabin patch domains need a closed base mesh of valence-4 vertices "
            "(refine once first)"
        )
    ring = _vertex_rings4(topology, _first_corners(topology))
    V = topology.n_vertices
    return topology_from_faces(
        np.arange(0, 4 * V + 1, 4, dtype=np.int64),
        topology.corner_face[ring].ravel(),
        n_vertices=topology.n_faces,
    )


def _ds_track_cells(topology, steps, corners: np.ndarray) -> np.ndarray:
    """Follow Doo-Sabin domains through refinement steps: (k, N, N) frame corners.

    A domain is a valence-4 vertex with a frame corner c (its face at the domain's
    (0, 0), the next ones counter-clockwise at (1, 0), (1, 1), (0, 1)). One
    :func:`dual_split` step makes its four corners c_j = next^j(c) fine vertices (fine
    vertex h is coarse corner h), tiling quadrant j; the fine F-face of face(c_j) holds
    the domain corner j (same centroid), and the ring of fine vertex h starts at its
    F-face corner, fine corner h; so the frame of child j is next^(-j mod 4) of fine
    corner c_j. Cell [a, b] at level L covers [a, a+1] x [b, b+1] / 2^L.
    """
    C = np.asarray(corners, dtype=np.int64).reshape(-1, 1, 1)
    k = C.shape[0]
    quadrant = [(0, 0), (1, 0), (1, 1), (0, 1)]
    topo = topology
    for step in steps:
        fine = step.topology
        n = C.shape[1]
        C2 = np.empty((k, 2 * n, 2 * n), dtype=np.int64)
        cj = C
        for j, (a, b) in enumerate(quadrant):
            fc = cj
            for _ in range((-j) % 4):
                fc = _ring_next(fine, fc)
            C2[:, a::2, b::2] = fc
            cj = _ring_next(topo, cj)
        if (C2 < 0).any():
            raise TopologyError("a Doo-Sabin domain reaches the boundary of the mesh")
        C, topo = C2, fine
    return C


def _sample_doo_sabin(topology, points, corners: np.ndarray, levels: int) -> _Samples:
    """Refine ``levels`` Doo-Sabin steps; exact limit data over the domains of the
    valence-4 vertices with frame ``corners``: face centroids on the (N+1)^2 dyadic grid
    and the biquadratic nets of the regular fine vertices."""
    from cgdsl.kernel.subdivision.refine import refine_levels

    steps = refine_levels(topology, "doo-sabin", levels)
    fine_t = steps[-1].topology
    X = np.asarray(points, dtype=float)
    for st in steps:
        X = st.matrix @ X
    C = _ds_track_cells(topology, steps, corners)
    k, N = C.shape[0], C.shape[1]
    fv, cf = fine_t.face_vertices, fine_t.corner_face
    off = fine_t.face_offsets
    # Every centroid of a face without a boundary edge is a limit point.
    centroid = np.add.reduceat(X[fv], off[:-1], axis=0) / fine_t.face_sizes[:, None]
    c1 = _ring_next(fine_t, C)
    c2 = _ring_next(fine_t, c1)
    c3 = _ring_next(fine_t, c2)
    G = np.empty((k, N + 1, N + 1), dtype=np.int64)
    G[:, :-1, :-1] = cf[C]
    G[:, 1:, :-1] = cf[c1]
    G[:, 1:, 1:] = cf[c2]
    G[:, :-1, 1:] = cf[c3]
    reg = doo_sabin_regular_vertices(fine_t)[fv[C]].ravel()
    # doo_sabin_vertex_nets puts its corner's face at net [1..2, 1..2] (+u, +v): the
    # cell's face at (1, 1), next^2 of the frame corner.
    nets = doo_sabin_vertex_nets(fine_t, X, fv[C].ravel()[reg], c2.ravel()[reg])
    ci, cj = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    return _Samples(
        N=N,
        grid=centroid[G],
        nets=nets,
        ci=np.broadcast_to(ci, (k, N, N)).ravel()[reg],
        cj=np.broadcast_to(cj, (k, N, N)).ravel()[reg],
        dom=np.repeat(np.arange(k), N * N)[reg],
        degree=2,
    )


def doo_sabin_limit_patches(
    topology,
    points: np.ndarray,
    tol: float | None = None,
    max_span: int | None = None,
    sample_levels: int | None = None,
    max_segments: int = 32,
    max_angle_deg: float = 1.0,
    best_effort: bool = False,
) -> LimitPatches:
    """B-spline patches for the whole Doo-Sabin limit surface of a closed cage.

    After one Doo-Sabin step (none when every vertex already has valence 4) every
    vertex v of the base mesh has valence 4 and owns one patch: its domain is a quad
    with corners at the centroids of v's four faces (limit points) and sides along
    v's four edges (:func:`doo_sabin_dual_domains`). Regular vertices (four quads)
    give exact packed biquadratic patches (:func:`doo_sabin_patches`); the others
    (next to an n-gon of the base mesh, whose centroid is an extraordinary point) are
    fitted with clamped bicubic patches exactly as Catmull-Clark's irregular faces are
    (:func:`catmull_clark_limit_patches`), on the dual mesh: samples are the
    centroids of the fine faces on the domain's (2^L + 1)^2 dyadic grid (exact limit
    points) and exact points and tangents of the regular fine vertices' biquadratic
    patches; boundary curves are fitted once per base edge and shared; knot spans
    double until the deviation, measured one level deeper, is at most ``tol``
    (default 1e-3 of the bounding-box diagonal).

    Returns:
        :class:`LimitPatches`; ``fitted_faces`` are base *vertices*, ``base_levels``
        the Doo-Sabin steps to the base mesh.

    Raises:
        ParameterError: bad arguments; GeometryError: the tolerance was not reached,
        an open cage with irregular vertices (its boundary patches are not fitted),
        a face or valence above :data:`MAX_FIT_DEGREE`.
    """
    from cgdsl.kernel.subdivision.refine import Tags, refine_levels

    P, tol = _fit_inputs(topology, points, tol, max_segments)
    if sample_levels is not None and not 1 <= int(sample_levels) <= 8:
        raise ParameterError(f"sample_levels must be in 1..8, got {sample_levels}")
    regular = doo_sabin_regular_vertices(topology)
    if regular.all():
        layout = doo_sabin_patches(topology, P, max_span)
        return LimitPatches(layout.patches, (), np.zeros(0, np.int64), 0, 0, 0, 0.0, 0.0, 0)
    if not topology.is_closed:
        v = int(np.flatnonzero(~regular)[0])
        raise GeometryError(
            f"exact STEP of Doo-Sabin: the cage is open and {int((~regular).sum())} vertices "
            f"(first: vertex {v}) have no exact patch; only closed Doo-Sabin cages are fitted "
            "so far (export with faceted=true)"
        )
    _refuse_high_degree(topology)
    base_t, Pb, base_levels = topology, P, 0
    if not (topology.vertex_valence == 4).all():
        (step0,) = refine_levels(topology, "doo-sabin", 1)
        base_t, Pb, base_levels = step0.topology, step0.matrix @ P, 1
    layout = doo_sabin_patches(base_t, Pb, max_span)
    irr = layout.irregular_faces  # base vertices without an exact patch
    dual_t = doo_sabin_dual_domains(base_t)
    frame = _first_corners(base_t)[irr]
    ring = _vertex_rings4(base_t, frame)
    cf = base_t.corner_face
    # The limit over a domain depends on the vertex's four faces; two more rings keep
    # the submesh's own boundary rule away from them (as for Catmull-Clark).
    sel = np.concatenate([cf[frame], cf[ring].ravel()])
    sub_t, sub_P, _, sub_sel = _padded_submesh(base_t, Pb, Tags(), sel)
    k = len(irr)
    sub_frame = sub_t.face_offsets[sub_sel[:k]] + (frame - base_t.face_offsets[cf[frame]])
    if sample_levels is None:
        L = 4 if sub_t.n_faces * 4**5 <= 2_000_000 else 3
    else:
        L = int(sample_levels)
    max_level = max(L, min(6, int(np.log(8e6 / sub_t.n_faces) / np.log(4)) - 1))
    fitted, dev, gap, segments, L, n_checks = _fit_to_tol(
        lambda lv: _sample_doo_sabin(sub_t, sub_P, sub_frame, lv),
        dual_t, irr, L, max_level, tol, max_segments, max_angle_deg,
    )
    if dev > tol and not best_effort:
        raise GeometryError(
            f"could not approximate the {k} irregular Doo-Sabin patches to tol {tol:.3g}: "
            f"{segments} knot spans on {L} sample levels reach {dev:.3g}; raise tol, or "
            "export this surface faceted"
        )
    return LimitPatches(
        exact=layout.patches,
        fitted=tuple(fitted),
        fitted_faces=irr,
        base_levels=base_levels,
        sample_levels=L,
        segments=segments,
        max_deviation=float(dev),
        max_normal_gap_deg=float(gap),
        check_points=n_checks,
    )


def _padded_submesh(topology, points, tags, faces: np.ndarray, rings: int = 2):
    """The faces plus ``rings`` rings of neighbouring faces, as a mesh of its own.

    The limit over a face depends on its one-ring only; refining a submesh whose
    artificial boundary lies two rings away keeps the boundary rules' influence (which
    spreads one fine ring per level, a geometric series) outside the faces. Returns
    (topology, points, tags, the faces' ids in the submesh); face corner order kept.
    """
    from cgdsl.kernel.subdivision.refine import Tags
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    t = topology
    keep = np.zeros(t.n_faces, dtype=bool)
    keep[faces] = True
    for _ in range(rings):
        vmark = np.zeros(t.n_vertices, dtype=bool)
        vmark[t.face_vertices[keep[t.corner_face]]] = True
        keep = np.bincount(t.corner_face, weights=vmark[t.face_vertices], minlength=t.n_faces) > 0
    if keep.all():
        return topology, points, tags, np.asarray(faces, dtype=np.int64)
    kept = np.flatnonzero(keep)
    corners = keep[t.corner_face]
    used = np.unique(t.face_vertices[corners])
    remap = np.full(t.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    sizes = t.face_sizes[kept]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    sub = topology_from_faces(offsets, remap[t.face_vertices[corners]])
    face_new = np.full(t.n_faces, -1, dtype=np.int64)
    face_new[kept] = np.arange(len(kept))
    es = vs = None
    if tags.edge_sharpness is not None:
        es = np.zeros(sub.n_edges)
        e_old = np.flatnonzero((tags.edge_sharpness > 0) & (remap[t.edges] >= 0).all(axis=1))
        e_new = sub.edge_index(remap[t.edges[e_old]])
        ok = e_new >= 0
        es[e_new[ok]] = tags.edge_sharpness[e_old[ok]]
    if tags.vertex_sharpness is not None:
        vs = tags.vertex_sharpness[used].copy()
    return sub, points[used], Tags(edge_sharpness=es, vertex_sharpness=vs), face_new[faces]


@dataclass(frozen=True, eq=False)
class _Samples:
    """Exact limit data over the irregular domains after ``N = 2^levels`` subdivision.

    grid: (k, N+1, N+1, d) limit positions at the dyadic parameters of each domain
    (d = 3, or 4 for homogeneous (x w, y w, z w, w) data of a rational cage).
    nets: (m, degree+1, degree+1, d) uniform B-spline nets of the regular fine cells
    (bicubic for Catmull-Clark, biquadratic for Doo-Sabin); ci, cj, dom their cell
    position and domain (0..k-1), dom sorted.
    """

    N: int
    grid: np.ndarray
    nets: np.ndarray
    ci: np.ndarray
    cj: np.ndarray
    dom: np.ndarray
    degree: int = 3

    def samples(self, offsets: np.ndarray, with_grid: bool):
        """Per face: (U, V, points) and (U, V, d/du, d/dv) at cell offsets."""
        N = self.N
        dim = self.grid.shape[-1]
        basis, deriv = _UNIFORM_BASIS[self.degree]
        uu, vv = np.meshgrid(offsets, offsets, indexing="ij")
        bu, bv = basis(uu.ravel()), basis(vv.ravel())
        ev = functools.partial(np.einsum, "si,kijd,sj->ksd", optimize=True)
        pts = ev(bu, self.nets, bv)
        du = N * ev(deriv(uu.ravel()), self.nets, bv)
        dv = N * ev(bu, self.nets, deriv(vv.ravel()))
        su = (self.ci[:, None] + uu.ravel()[None]) / N
        sv = (self.cj[:, None] + vv.ravel()[None]) / N
        g = np.arange(N + 1) / N
        gu, gv = np.meshgrid(g, g, indexing="ij")
        out, tan = [], []
        # Cells are grouped by face (dom is sorted): slice instead of masking per face.
        bounds = np.searchsorted(self.dom, np.arange(len(self.grid) + 1))
        for d in range(len(self.grid)):
            m = slice(bounds[d], bounds[d + 1])
            U, V, Y = su[m].ravel(), sv[m].ravel(), pts[m].reshape(-1, dim)
            tan.append((U, V, du[m].reshape(-1, dim), dv[m].reshape(-1, dim)))
            if with_grid:
                U = np.concatenate([gu.ravel(), U])
                V = np.concatenate([gv.ravel(), V])
                Y = np.concatenate([self.grid[d].reshape(-1, dim), Y])
            out.append((U, V, Y))
        return out, tan

    def boundary_normals(self):
        return _boundary_normal_samples(
            self.nets, self.ci, self.cj, self.dom, self.N, len(self.grid), self.degree
        )


def _sample_irregular(topology, points, tags, boundary, faces, levels) -> _Samples:
    """Refine ``levels`` times and collect exact limit data over ``faces``."""
    from cgdsl.kernel.subdivision.catmull_clark import effective_sharpness
    from cgdsl.kernel.subdivision.refine import refine_levels

    steps = refine_levels(topology, "catmull-clark", levels, tags, boundary=boundary)
    fine_t = steps[-1].topology
    X = np.asarray(points, dtype=float)
    for st in steps:
        X = st.matrix @ X
    fse, fsv = effective_sharpness(fine_t, steps[-1].tags, boundary)
    f_sharp = np.isinf(fse)
    f_corner = np.isinf(fsv)
    limit = limit_positions_sharp(fine_t, X, f_sharp, f_corner)
    G, cell, rot = _track_grids(steps, topology, faces)
    k, N = len(faces), G.shape[1] - 1
    semi_f = np.isfinite(fse) & (fse > 0)
    reg_f = catmull_clark_regular_faces(
        fine_t, f_sharp, semi_f, np.flatnonzero(f_corner), boundary=boundary
    )
    cflat, rflat = cell.ravel(), rot.ravel()
    creg = reg_f[cflat]
    nets = catmull_clark_face_nets(fine_t, X, cflat[creg], rflat[creg], f_sharp)
    ci, cj = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    return _Samples(
        N=N,
        grid=limit[G],
        nets=nets,
        ci=np.broadcast_to(ci, (k, N, N)).ravel()[creg],
        cj=np.broadcast_to(cj, (k, N, N)).ravel()[creg],
        dom=np.repeat(np.arange(k), N * N)[creg],
    )


def _uniform_cubic_basis(s: np.ndarray) -> np.ndarray:
    """The four uniform cubic B-spline basis functions on [0, 1]: (len(s), 4)."""
    s = np.asarray(s, dtype=float)
    r = 1 - s
    return np.stack([r**3, 3 * s**3 - 6 * s**2 + 4, -3 * s**3 + 3 * s**2 + 3 * s + 1, s**3], 1) / 6


def _uniform_cubic_deriv(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    return np.stack([-3 * (1 - s) ** 2, 9 * s**2 - 12 * s, -9 * s**2 + 6 * s + 3, 3 * s**2], 1) / 6


def _uniform_quadratic_basis(s: np.ndarray) -> np.ndarray:
    """The three uniform quadratic B-spline basis functions on [0, 1]: (len(s), 3)."""
    s = np.asarray(s, dtype=float)
    return np.stack([(1 - s) ** 2, -2 * s**2 + 2 * s + 1, s**2], 1) / 2


def _uniform_quadratic_deriv(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    return np.stack([s - 1, 1 - 2 * s, s], 1)


#: degree -> (basis, derivative) of the uniform B-spline on one span.
_UNIFORM_BASIS = {
    2: (_uniform_quadratic_basis, _uniform_quadratic_deriv),
    3: (_uniform_cubic_basis, _uniform_cubic_deriv),
}


def _boundary_normal_samples(nets, ci, cj, dom, N, k, degree=3):
    """(domain, u, v, exact unit normal) on the domain boundary from regular cells."""
    basis, deriv = _UNIFORM_BASIS[degree]
    out = []
    s = np.array([0.25, 0.5, 0.75])
    for side in range(4):
        if side == 0:
            m = cj == 0
            cu, cv = s, np.zeros(3)
        elif side == 1:
            m = ci == N - 1
            cu, cv = np.ones(3), s
        elif side == 2:
            m = cj == N - 1
            cu, cv = s, np.ones(3)
        else:
            m = ci == 0
            cu, cv = np.zeros(3), s
        if not m.any():
            continue
        du = np.einsum("si,kijd,sj->ksd", deriv(cu), nets[m], basis(cv))
        dv = np.einsum("si,kijd,sj->ksd", basis(cu), nets[m], deriv(cv))
        if nets.shape[-1] == 4:
            pt = np.einsum("si,kijd,sj->ksd", basis(cu), nets[m], basis(cv))
            nrm = _projected_normals(pt, du, dv)
        else:
            nrm = np.cross(du, dv)
        nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
        U = (ci[m][:, None] + cu[None]) / N
        V = (cj[m][:, None] + cv[None]) / N
        out.append((np.repeat(dom[m], 3), U.ravel(), V.ravel(), nrm.reshape(-1, 3)))
    if not out:
        return None
    return tuple(np.concatenate([o[i] for o in out]) for i in range(4))


def _projected_normals(h: np.ndarray, hu: np.ndarray, hv: np.ndarray) -> np.ndarray:
    """Unnormalised 3D normals of a rational surface from its homogeneous point ``h`` =
    (X, w) and partials (..., 4): p = X / w has p_u = (X_u w - X w_u) / w^2, so the cross
    product of the numerators is w^4 (p_u x p_v), the same direction (w > 0)."""
    w, wu, wv = h[..., 3:4], hu[..., 3:4], hv[..., 3:4]
    a = hu[..., :3] * w - h[..., :3] * wu
    b = hv[..., :3] * w - h[..., :3] * wv
    return np.cross(a, b)


def _projected(h: np.ndarray) -> np.ndarray:
    """(k, 3) Cartesian points of (k, 3) points or (k, 4) homogeneous ones."""
    return h if h.shape[-1] == 3 else h[..., :3] / h[..., 3:4]


def _normal_gap(fitted, checks) -> float:
    if checks is None:
        return 0.0
    dom, U, V, nrm = checks
    order = np.argsort(dom, kind="stable")
    dom, U, V, nrm = dom[order], U[order], V[order], nrm[order]
    bounds = np.searchsorted(dom, np.arange(len(fitted) + 1))
    worst = 0.0
    for d in range(len(fitted)):
        m = slice(bounds[d], bounds[d + 1])
        if bounds[d] == bounds[d + 1]:
            continue
        p = fitted[d]
        bu = _basis(p.knots_u, 3, U[m])
        bv = _basis(p.knots_v, 3, V[m])
        net = p.poles if p.weights is None else p.homogeneous_poles()
        du = np.einsum("ki,ijd,kj->kd", _basis(p.knots_u, 3, U[m], 1), net, bv)
        dv = np.einsum("ki,ijd,kj->kd", bu, net, _basis(p.knots_v, 3, V[m], 1))
        if p.weights is None:
            n = np.cross(du, dv)
        else:
            n = _projected_normals(np.einsum("ki,ijd,kj->kd", bu, net, bv), du, dv)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        c = np.clip(np.abs(np.einsum("kd,kd->k", n, nrm[m])), -1, 1)
        worst = max(worst, float(np.degrees(np.arccos(c)).max()))
    return worst


def _fit_domains(base_t, irr, samples, checks, segments, tangents=None, edge_alias=None):
    """Fit every irregular base face with shared boundary curves; returns (patches, dev).

    ``dev`` is the largest distance to the exact samples and check points. Homogeneous
    (d = 4) data are fitted as 4D points (all four coordinates by the same linear least
    squares) and give rational patches; their deviation is measured in 3D, between the
    projected fit and the projected samples. ``edge_alias`` = (root (E,), flip (E,)):
    base edge e uses the curve of edge root[e] (reversed where flip[e]); None: every
    edge its own curve (the uniform schemes).
    """
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    cache: dict = {}

    T = graded_knots(segments, 1.0)
    n = len(T) - 4
    k = len(irr)
    fv = base_t.face_vertices
    off = base_t.face_offsets
    # Sides v=0, u=1, v=1, u=0 of a face: (corner at s=0, corner at s=1), s the side's
    # own parameter (u on the v sides, v on the u sides).
    corners = [(0, 1), (1, 2), (3, 2), (0, 3)]
    sides = []
    for c0, c1 in corners:
        a = fv[off[irr] + c0]
        b = fv[off[irr] + c1]
        e = base_t.edge_index(np.stack([a, b], 1))
        rv = a != base_t.edges[e, 0]
        if edge_alias is not None:  # edges that share one curve (NU zero-width strips)
            e, rv = edge_alias[0][e], rv ^ edge_alias[1][e]
        sides.append((e, rv))
    curves: dict[int, np.ndarray] = {}
    for d in range(k):
        U, V, Y = samples[d]
        on_side = [V == 0.0, U == 1.0, V == 1.0, U == 0.0]
        par = [U, V, U, V]
        for side in range(4):
            ed = int(sides[side][0][d])
            if ed in curves:
                continue
            m = on_side[side]
            s = par[side][m]
            if sides[side][1][d]:
                s = 1.0 - s  # parametrise from edges[e, 0] to edges[e, 1]
            curves[ed] = _fit_curve_fixed_ends(_basis(T, 3, s), s, Y[m])
    patches = []
    dev = 0.0
    dim = samples[0][2].shape[1] if k else 3
    for d in range(k):
        poles = np.full((n, n, dim), np.nan)
        for side in range(4):
            ed, rv = int(sides[side][0][d]), bool(sides[side][1][d])
            c = curves[ed][::-1] if rv else curves[ed]
            if side == 0:
                poles[:, 0] = c
            elif side == 1:
                poles[-1, :] = c
            elif side == 2:
                poles[:, -1] = c
            else:
                poles[0, :] = c
        U, V, Y = samples[d]
        fixed = ~np.isnan(poles[..., 0]).ravel()
        pf = poles.reshape(n * n, dim).copy()
        has_t = tangents is not None and len(tangents[d][0]) > 0
        tu, tv, du, dv = tangents[d] if has_t else (U[:0], V[:0], Y[:0], Y[:0])
        # Faces whose sample layout is the same (same extraordinary corner, same sharp
        # features) share their design matrices and factorization: build them once.
        key = (U.tobytes(), V.tobytes(), tu.tobytes(), tv.tobytes())
        if key not in cache:
            A = _tensor_design(T, U, V)
            lam = 0.5 / segments
            # Tangent rows, weighted so that a derivative error over one knot span
            # counts like a position error.
            M = sp.vstack(
                [
                    A,
                    lam * _tensor_design(T, tu, tv, du_order=1),
                    lam * _tensor_design(T, tu, tv, dv_order=1),
                ]
            ).tocsc()
            Mf = M[:, ~fixed]
            NtN = (Mf.T @ Mf).tocsc()
            reg = 1e-12 * max(float(NtN.diagonal().max()), 1e-300)
            lu = splu(NtN + reg * sp.identity(NtN.shape[0], format="csc"))
            cache[key] = (A, M, Mf, lu, lam)
        A, M, Mf, lu, lam = cache[key]
        if (~fixed).any():
            rhs = np.concatenate([Y, lam * du, lam * dv]) - M[:, fixed] @ pf[fixed]
            pf[~fixed] = lu.solve(np.asarray(Mf.T @ rhs))
        weights = None if dim == 3 else pf[:, 3].reshape(n, n)
        if weights is not None and not (weights > 0).all():
            # Not a valid rational patch (its w may vanish): the caller refines further
            # and refuses if that does not help (_positive_weights).
            dev = np.inf
        else:
            res = _projected(A @ pf) - _projected(Y)
            dev = max(dev, float(np.linalg.norm(res, axis=1).max()))
        cu, cv, cy = checks[d]
        if len(cu) and np.isfinite(dev):
            ck = ("check", cu.tobytes(), cv.tobytes())
            if ck not in cache:
                cache[ck] = _tensor_design(T, cu, cv)
            fit_c = _projected(cache[ck] @ pf)
            dev = max(dev, float(np.linalg.norm(fit_c - _projected(cy), axis=1).max()))
        pf = pf.reshape(n, n, dim)
        patches.append(
            BSplinePatch(
                degree=(3, 3),
                knots_u=T,
                knots_v=T,
                poles=_projected(pf),
                weights=None if weights is None else weights.copy(),
                exact=False,
            )
        )
    return patches, dev


def _tensor_design(
    T: np.ndarray, U: np.ndarray, V: np.ndarray, du_order: int = 0, dv_order: int = 0
):
    """Sparse (len(U), n*n) tensor-product cubic design matrix (16 entries a row)."""
    import scipy.sparse as sp

    n = len(T) - 4
    rows = np.arange(len(U))

    def local(x: np.ndarray, order: int):
        b = _basis(T, 3, x, order)
        span = np.clip(np.searchsorted(T, x, side="right") - 1, 3, n - 1)
        idx = span[:, None] - 3 + np.arange(4)[None]
        return idx, np.take_along_axis(b, idx, axis=1)

    iu, bu = local(U, du_order)
    iv, bv = local(V, dv_order)
    cols = (iu[:, :, None] * n + iv[:, None, :]).reshape(len(U), 16)
    vals = (bu[:, :, None] * bv[:, None, :]).reshape(len(U), 16)
    return sp.csr_matrix((vals.ravel(), (np.repeat(rows, 16), cols.ravel())), shape=(len(U), n * n))


def _fit_curve_fixed_ends(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares cubic B-spline poles whose end poles are the samples at s = 0, 1."""
    n = B.shape[1]
    c = np.empty((n, y.shape[1]))
    c[0] = y[np.argmin(s)]
    c[-1] = y[np.argmax(s)]
    rhs = y - np.outer(B[:, 0], c[0]) - np.outer(B[:, -1], c[-1])
    sol, *_ = np.linalg.lstsq(B[:, 1:-1], rhs, rcond=None)
    c[1:-1] = sol
    return c
