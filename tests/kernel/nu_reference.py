"""Independent references for the non-uniform subdivision tests (no cgdsl rule code).

* Boehm knot insertion on B-spline control polygons (any degree, any knot multiplicity
  up to the degree), written from the textbook recurrence.
* Midpoint insertion of every span of periodic, open and reflected-open curves, with the
  fine control points put in the order the subdivision schemes produce them.
* Tensor-product application to grids, grid meshes (torus / open), and an OCCT
  Geom_BSplineSurface built from a control grid and knot intervals.
"""

from __future__ import annotations

import numpy as np

from cgdsl.kernel.subdivision.topology import Topology, topology_from_faces


def boehm_insert(P: np.ndarray, t: np.ndarray, x: float, k: int, p: int):
    """Insert knot x into span [t_k, t_{k+1}] of the degree-p B-spline (P, t)."""
    n = len(P)
    Q = np.empty((n + 1,) + P.shape[1:])
    Q[: k - p + 1] = P[: k - p + 1]
    Q[k + 1 :] = P[k:]
    for i in range(k - p + 1, k + 1):
        den = t[i + p] - t[i]
        a = (x - t[i]) / den if den > 0 else 0.0
        Q[i] = (1 - a) * P[i - 1] + a * P[i]
    return Q, np.insert(t, k + 1, x)


def insert_all_midpoints(P: np.ndarray, span_d: np.ndarray, p: int, spans: range):
    """Knots from the span intervals (t_0 = 0); insert the midpoint of each span in
    ``spans`` (right to left, so the indices of the others stay valid)."""
    t = np.concatenate([[0.0], np.cumsum(span_d)])
    for k in sorted(spans, reverse=True):
        P, t = boehm_insert(P, t, 0.5 * (t[k] + t[k + 1]), k, p)
    return P, t


def refine_periodic(P: np.ndarray, d: np.ndarray, p: int) -> np.ndarray:
    """Midpoint insertion into every span of a periodic curve.

    p = 3: d[a] is the interval of edge (P_a, P_{a+1}); the result R has R[2a] = the new
    vertex point of P_a, R[2a+1] = the point of edge a.
    p = 2: d[a] is the interval of vertex P_a; R[2a], R[2a+1] are the two new points on
    edge (P_a, P_{a+1}) near P_a and near P_{a+1}.
    """
    m = len(P)
    L = 4
    U = np.concatenate([P[m - L :], P, P[:L]])
    N = len(U)
    ks = np.arange(N + p)
    if p == 3:
        span_d = d[(ks - 2 - L) % m]
        Q, _ = insert_all_midpoints(U, span_d, 3, range(3, N))
        j = np.arange(m) + L
        R = np.empty_like(P, shape=(2 * m,) + P.shape[1:])
        R[0::2] = Q[2 * j - 1]
        R[1::2] = Q[2 * j]
        return R
    span_d = d[(ks - 1 - L) % m]
    Q, _ = insert_all_midpoints(U, span_d, 2, range(2, N))
    j = np.arange(m) + L
    R = np.empty_like(P, shape=(2 * m,) + P.shape[1:])
    R[0::2] = Q[2 * j]
    R[1::2] = Q[2 * j + 1]
    return R


def refine_open_reflected(P: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Cubic, open polygon P_0..P_{m-1} with edge intervals d (m-1,), extended past each
    end by point reflection (P_{-k} = 2 P_0 - P_k) and mirrored intervals; returns the
    2m-1 real fine points (vertex, edge, vertex, ..., vertex)."""
    m = len(P)
    L = 4
    left = 2 * P[0] - P[1 : L + 1][::-1]
    right = 2 * P[-1] - P[-L - 1 : -1][::-1]
    U = np.concatenate([left, P, right])
    N = len(U)

    def edge_d(r: int) -> float:  # extended edge r = (P_r, P_{r+1}), mirrored
        while r < 0 or r > m - 2:
            r = -r - 1 if r < 0 else 2 * (m - 1) - r - 1
        return float(d[r])

    span_d = np.array([edge_d(k - 2 - L) for k in range(N + 3)])
    Q, _ = insert_all_midpoints(U, span_d, 3, range(3, N))
    j = L
    return Q[2 * j - 1 : 2 * j - 1 + 2 * m - 1]


def refine_open_quadratic(P: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Quadratic, open polygon with vertex intervals d (m,): insertion into every vertex
    span; the 2(m-1) fine points on the edges, in Chaikin's order. (One arbitrary pad
    point at each end makes every vertex span insertable; no kept point depends on it.)"""
    m = len(P)
    U = np.concatenate([P[:1] * 0 + 7.0, P, P[:1] * 0 - 5.0])
    span_d = np.concatenate([[1.0, 1.0], d, [1.0, 1.0]])  # span k <-> U_{k-1} = P_{k-2}
    Q, _ = insert_all_midpoints(U, span_d, 2, range(2, m + 2))
    a = np.arange(m - 1)
    R = np.empty((2 * (m - 1),) + P.shape[1:])
    R[0::2] = Q[2 * a + 2]
    R[1::2] = Q[2 * a + 3]
    return R


def tensor(P: np.ndarray, fu, fv) -> np.ndarray:
    """Apply curve refinement fu along axis 0 and fv along axis 1 of a grid (m, n, d)."""
    A = np.stack([fu(P[:, b]) for b in range(P.shape[1])], axis=1)
    return np.stack([fv(A[a]) for a in range(A.shape[0])], axis=0)


def grid_topology(m: int, n: int, periodic: bool) -> Topology:
    """Quads of an m x n grid, vertex (a, b) = a * n + b; doubly periodic (torus) or open."""
    if periodic:
        faces = [
            [a * n + b, ((a + 1) % m) * n + b, ((a + 1) % m) * n + (b + 1) % n, a * n + (b + 1) % n]
            for a in range(m)
            for b in range(n)
        ]
    else:
        faces = [
            [a * n + b, (a + 1) * n + b, (a + 1) * n + b + 1, a * n + b + 1]
            for a in range(m - 1)
            for b in range(n - 1)
        ]
    return topology_from_faces(faces=faces)


def grid_edge_intervals(topo: Topology, ids: np.ndarray, du: np.ndarray, dv: np.ndarray,
                        periodic: bool) -> np.ndarray:
    """Per-edge intervals of a grid mesh: u-edge (a,b)-(a+1,b) gets du[a], v-edge dv[b].

    ``ids`` (m, n) maps grid positions to vertex ids."""
    m, n = ids.shape
    d = np.full(topo.n_edges, np.nan)
    am = m if periodic else m - 1
    bn = n if periodic else n - 1
    for a in range(am):
        for b in range(n):
            e = topo.edge_index(np.array([[ids[a, b], ids[(a + 1) % m, b]]]))[0]
            d[e] = du[a]
    for a in range(m):
        for b in range(bn):
            e = topo.edge_index(np.array([[ids[a, b], ids[a, (b + 1) % n]]]))[0]
            d[e] = dv[b]
    assert not np.isnan(d).any()
    return d


def quad_split_ids(coarse: Topology, ids: np.ndarray, periodic) -> np.ndarray:
    """Grid positions of the fine vertices after one quad_split (F, E, V order).

    ``periodic``: a bool for both grid axes, or a pair (axis 0, axis 1)."""
    pa, pb = (periodic, periodic) if isinstance(periodic, bool) else periodic
    m, n = ids.shape
    F, E = coarse.n_faces, coarse.n_edges
    by_diagonal = {}  # a quad is found from either pair of opposite corners
    for f, face in enumerate(coarse.faces()):
        by_diagonal[frozenset((face[0], face[2]))] = f
        by_diagonal[frozenset((face[1], face[3]))] = f
    M = 2 * m if pa else 2 * m - 1
    N = 2 * n if pb else 2 * n - 1
    out = np.full((M, N), -1, dtype=np.int64)
    for a in range(M):
        for b in range(N):
            a0, b0 = a // 2, b // 2
            a1, b1 = (a0 + 1) % m, (b0 + 1) % n
            if a % 2 == 0 and b % 2 == 0:
                out[a, b] = F + E + ids[a0, b0]
            elif a % 2 == 1 and b % 2 == 0:
                out[a, b] = F + coarse.edge_index(np.array([[ids[a0, b0], ids[a1, b0]]]))[0]
            elif a % 2 == 0:
                out[a, b] = F + coarse.edge_index(np.array([[ids[a0, b0], ids[a0, b1]]]))[0]
            else:
                out[a, b] = by_diagonal[frozenset((int(ids[a0, b0]), int(ids[a1, b1])))]
    return out


def cubic_limit_periodic(P: np.ndarray, d: np.ndarray, eps: float = 1e-100) -> np.ndarray:
    """Points of a periodic cubic B-spline at the knots of its vertices (B-spline to
    Bezier in knot-interval form); d[i] = interval of edge (P_i, P_i+1). Zero intervals
    are taken as ``eps`` (the value is continuous in the knots)."""
    d = np.where(d == 0, eps, d)
    dm1, dm2, dp1 = np.roll(d, 1), np.roll(d, 2), np.roll(d, -1)
    Pm, Pp = np.roll(P, 1, axis=0), np.roll(P, -1, axis=0)
    ex = (slice(None),) + (None,) * (P.ndim - 1)
    R = (d[ex] * Pm + (dm2 + dm1)[ex] * P) / (dm2 + dm1 + d)[ex]
    L = ((d + dp1)[ex] * P + dm1[ex] * Pp) / (dm1 + d + dp1)[ex]
    return (d[ex] * R + dm1[ex] * L) / (dm1 + d)[ex]


def quadratic_knot_points_periodic(P: np.ndarray, d: np.ndarray, eps: float = 1e-100):
    """Points of a periodic quadratic B-spline at the knot between P_a's and P_a+1's
    spans: (d_a+1 P_a + d_a P_a+1) / (d_a + d_a+1); d[a] = interval of vertex a."""
    d = np.where(d == 0, eps, d)
    dp = np.roll(d, -1)
    ex = (slice(None),) + (None,) * (P.ndim - 1)
    return (dp[ex] * P + d[ex] * np.roll(P, -1, axis=0)) / (d + dp)[ex]


def ds_split_ids(topo: Topology, ids: np.ndarray, periodic) -> np.ndarray:
    """Grid positions of the fine vertices (= coarse corners) after one dual split.

    Fine position (2 a0 + da, 2 b0 + db): the corner at grid vertex (a0 + da, b0 + db) of
    the cell whose lowest corner is (a0, b0)."""
    pa, pb = (periodic, periodic) if isinstance(periodic, bool) else periodic
    m, n = ids.shape
    pos = {int(ids[a, b]): (a, b) for a in range(m) for b in range(n)}
    M = 2 * m if pa else 2 * (m - 1)
    N = 2 * n if pb else 2 * (n - 1)
    out = np.full((M, N), -1, dtype=np.int64)

    def low(values, size):  # the first of two cyclically consecutive grid indices
        x, y = sorted(set(values))
        return x if (x + 1) % size == y else y

    for f, face in enumerate(topo.faces()):
        a0 = low([pos[v][0] for v in face], m)
        b0 = low([pos[v][1] for v in face], n)
        for i, v in enumerate(face):
            a, b = pos[v]
            out[2 * a0 + (a != a0), 2 * b0 + (b != b0)] = topo.face_offsets[f] + i
    assert (out >= 0).all()
    return out


def occ_surface(P: np.ndarray, w: np.ndarray | None, du_span: np.ndarray, dv_span: np.ndarray,
                p: int, q: int):
    """OCCT Geom_BSplineSurface from a control grid (m, n, 3), optional weights (m, n) and
    the knot intervals of every span (m + p, n + q) (zeros become multiplicities)."""
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal, TColStd_Array2OfReal

    def knots(span):
        t = np.concatenate([[0.0], np.cumsum(span)])
        vals, mults = [], []
        for x in t:
            if vals and x - vals[-1] <= 0:
                mults[-1] += 1
            else:
                vals.append(float(x))
                mults.append(1)
        kv = TColStd_Array1OfReal(1, len(vals))
        km = TColStd_Array1OfInteger(1, len(vals))
        for i, (x, k) in enumerate(zip(vals, mults), start=1):
            kv.SetValue(i, x)
            km.SetValue(i, k)
        return kv, km, t

    m, n = P.shape[:2]
    poles = TColgp_Array2OfPnt(1, m, 1, n)
    for a in range(m):
        for b in range(n):
            poles.SetValue(a + 1, b + 1, gp_Pnt(*map(float, P[a, b])))
    ku, mu, tu = knots(du_span)
    kv, mv, tv = knots(dv_span)
    if w is None:
        s = Geom_BSplineSurface(poles, ku, kv, mu, mv, p, q)
    else:
        wa = TColStd_Array2OfReal(1, m, 1, n)
        for a in range(m):
            for b in range(n):
                wa.SetValue(a + 1, b + 1, float(w[a, b]))
        s = Geom_BSplineSurface(poles, wa, ku, kv, mu, mv, p, q)
    return s, tu, tv


def occ_eval(s, u: float, v: float) -> np.ndarray:
    pt = s.Value(float(u), float(v))
    return np.array([pt.X(), pt.Y(), pt.Z()])
