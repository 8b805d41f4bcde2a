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

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import BSpline

from cgdsl.errors import GeometryError, ParameterError, TopologyError
from cgdsl.kernel.patches.knots import clamp_knots, clamp_uniform

if TYPE_CHECKING:
    pass

__all__ = [
    "BSplinePatch",
    "PatchLayout",
    "sharp_edge_mask",
    "catmull_clark_regular_faces",
    "catmull_clark_face_nets",
    "pack_regular_faces",
    "catmull_clark_patches",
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


def to_patch(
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


def corner_arrays(topology):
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
    fv, nxt, prv, twin, cedge = corner_arrays(t)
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
    fv, nxt, prv, twin, cedge = corner_arrays(t)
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
                to_patch(_block_net(nets, W, H), 3, fgrid, exact=True, knots_u=ku, knots_v=kv)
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
