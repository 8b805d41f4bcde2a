"""Subdivision intersection of B-spline surfaces (seed 11.7), and the linking of its segments.

Algorithm 11.7.1, run level-synchronously: both surfaces are cut into Bezier patches
(11.2); every pair whose control-net boxes meet is quartered with one batched de Casteljau
call per level until both reach the a-priori depth of (11.4.4) (rational: (11.9.18)); then
each pair of leaves is replaced by its two related quadrilaterals (11.3.3, parallelograms)
and their intersection segment is computed.

Linking uses the integer representation of 11.7: with a common depth l for all patches of
a surface, the leaf cells form a uniform grid; a point inside cell (i, j) is (2i+1, 2j+1),
on a cell edge one coordinate is even, a grid point has both even. A segment end point is
on the boundary of one of the two parallelograms, so its pair of integer representations
[l, k; g, h] identifies it exactly: end points are joined by integer equality, never by
comparing floats. (KERNEL.md: the initial boxes of Step 2 are [0, 2^(l+1); 0, 2^(l+1)] for
P and [0, 2^(h+1); 0, 2^(h+1)] for Q; with several Bezier pieces per B-spline surface the
grid simply has pieces * 2^l cells per direction.) Where rounding makes neighbouring
leaves disagree about which edge a line leaves by, a chain can break; such dangling ends
(never on a surface border) are joined to the nearest other dangling end within the
flatness tolerance, and the report counts how often that fallback was used.

Finally every vertex is moved onto the true intersection by minimum-norm Newton steps on
S1(u1, v1) - S2(u2, v2) = 0 (a point on a surface border keeps its border parameter), so
each returned point is within ``tol`` of both surfaces. Tangential contacts are found by
minimizing the distance from leaves that touched without crossing; coincident leaves are
reported as overlap cells.

The linking tools (:func:`link_chains`, :func:`join_dangling`, :func:`build_curves`,
:func:`cluster_points`, :func:`on_border`) are shared with the plane sections of
:mod:`.surface_plane` and the tangent points of :mod:`.surfaces`.

Pure numpy; no lark, trimesh, OCP, no I/O.
"""

from __future__ import annotations

import warnings

import numpy as np

from cgdsl.errors import CgdslWarning
from cgdsl.kernel.bspline.flatness import (
    related_quadrilateral,
)
from cgdsl.kernel.bspline.splines import (
    BSplineSurface,
)
from cgdsl.kernel.intersection.curve_curve import (
    IntersectionCurve,
    SurfaceIntersection,
    check_size,
    check_tolerance,
)
from cgdsl.kernel.intersection.patch_pairs import (
    PatchStack,
    apart_mask,
    bounding_diagonal,
    leaf_flatness,
    read_only_as,
    refine_pairs,
    subdivide_pairs,
    surface_stack,
    unique_rows,
)

__all__ = [
    "intersect_surfaces_subdivision",
]


def _parallelograms(stack: PatchStack, idx: np.ndarray):
    """Related quadrilateral frame of leaves: origin A', edge vectors e (u), f (v), normal."""
    c = stack.cartesian()[idx]
    a, b, cc, d = c[:, 0, 0], c[:, -1, 0], c[:, -1, -1], c[:, 0, -1]
    a2, b2, _, d2 = related_quadrilateral(a, b, cc, d)
    e, f = b2 - a2, d2 - a2
    return a2, e, f, np.cross(e, f)


def _affine_coords(x, origin, e, f, n):
    """(a, b) with x = origin + a e + b f for points x in the plane of the frame."""
    nn = np.einsum("...d,...d->...", n, n)
    rel = x - origin
    a = np.einsum("...d,...d->...", rel, np.cross(f, n)) / nn
    b = np.einsum("...d,...d->...", rel, np.cross(n, e)) / nn
    return a, b


# Each leaf cell is split along its diagonal (corner 0 to corner 2) into two triangles
# through its true corner points. Neighbouring cells then share their edges exactly, so
# the two approximating meshes are continuous and every crossing of an edge of one mesh
# with a triangle of the other is computed once, from that edge and that triangle only:
# the two triangle pairs that share it get the same point and the same integer key. (The
# related quadrilateral of 11.3.3 differs from these triangles by |Delta|, which (11.3.13)
# bounds by the twist term of (11.4.4); neighbouring parallelograms do not meet along
# shared edges, which makes linking by their segment ends unreliable.)
# Corners: 0 = (i, j), 1 = (i+1, j), 2 = (i+1, j+1), 3 = (i, j+1).


def _grid_corners(stack: PatchStack, idx: np.ndarray, jitter: float = 0.0, seed: int = 0):
    """Corner points, parameters and grid keys of leaves, one value per grid point.

    ``jitter`` moves every grid point by that distance in a pseudo-random direction that
    depends only on its integer key (so it is the same in every cell). It breaks exact
    degeneracies of symmetric inputs (an edge of one mesh exactly through an edge of the
    other), which the sign rules of the predicates cannot resolve consistently; the
    points are refined onto the true intersection afterwards, so it costs no accuracy.
    """
    # Work per distinct leaf, then per distinct grid point (one sort of scalar codes).
    leaves, back = np.unique(idx, return_inverse=True)
    back = back.ravel()
    ctrl = stack.ctrl[leaves]
    hom = np.stack([ctrl[:, 0, 0], ctrl[:, -1, 0], ctrl[:, -1, -1], ctrl[:, 0, -1]], 1)
    pts = hom[..., :3] / hom[..., 3:]
    ci, cj = stack.cell[leaves, 0], stack.cell[leaves, 1]
    keys = np.stack(
        [np.stack([ci + di, cj + dj], 1) for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1))], 1
    )
    code = keys[..., 0] * (stack.grid[1] + 1) + keys[..., 1]
    _, first, inv = np.unique(code.ravel(), return_index=True, return_inverse=True)
    grid_pts = pts.reshape(-1, 3)[first]
    if jitter > 0:
        gk = keys.reshape(-1, 2)[first]
        h = (gk[:, 0] * 0.7548776662 + gk[:, 1] * 0.5698402910 + seed * 0.31)[:, None]
        direction = np.sin(h * np.array([12.9898, 78.233, 37.719]) * 43.7585453)
        grid_pts = grid_pts + jitter * direction
    pts = grid_pts[inv.ravel()].reshape(-1, 4, 3)
    box = stack.box[leaves]
    uv = np.stack([box[:, [0, 2]], box[:, [1, 2]], box[:, [1, 3]], box[:, [0, 3]]], 1)
    return pts[back], uv[back], keys[back]


# Corner indices of a leaf's five mesh edges, each from the lower to the higher grid key:
# the sides (0, 1), (1, 2), the diagonal (0, 2), the sides (3, 2), (0, 3). Triangle 0 has
# edges 0, 1, 2 and triangle 1 edges 2, 3, 4 (as _TRI_EDGES).
_EDGES = np.array([[0, 1], [1, 2], [0, 2], [3, 2], [0, 3]])
_EDGES_OF_TRIANGLE = np.array([[0, 1, 2], [2, 3, 4]])
# Triangle corners in key order (p, q, r): (i, j) < (i+1, j) < (i+1, j+1) and
# (i, j) < (i, j+1) < (i+1, j+1) (keys compare by i, then j); and, as indices into
# _EDGES, the sides (p, q), (q, r), (p, r), each already in key order.
_SORTED_TRIANGLES = np.array([[0, 1, 2], [0, 3, 2]])
_SIDES_OF_TRIANGLE = np.array([[0, 1, 2], [4, 3, 2]])


def _cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    y0, y1, y2 = y[..., 0], y[..., 1], y[..., 2]
    return np.stack([x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0], -1)


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def _plucker(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plücker coordinates (direction b - a, moment a x b) of the five edges: (K, 5, 3)."""
    a, b = p[:, _EDGES[:, 0]], p[:, _EDGES[:, 1]]
    return b - a, _cross(a, b)


def _mesh_events(pa, uva, pb, uvb, lines_a, lines_b):
    """Crossings of the five edges of leaf A's mesh with the two triangles of leaf B.

    pa/uva, pb/uvb: (K, 4, 3) corner points and (K, 4, 2) parameters of the leaf pairs;
    lines_a, lines_b: their edges' Plücker coordinates. Returns valid (K, 5, 2) (edge,
    triangle), point (K, 5, 2, 3), edge-side (u, v) and triangle-side (u, v) (K, 5, 2, 2).
    Every predicate is computed from one corner and one triangle, or one edge and one
    edge, with the same operands in the same order whichever cell asks, so neighbouring
    cells agree on it (the meshes are continuous).
    """
    tri = pb[:, _SORTED_TRIANGLES]  # (K, 2, 3, 3): corners p, q, r of each triangle
    p = tri[:, :, 0]
    nrm = _cross(tri[:, :, 1] - p, tri[:, :, 2] - p)  # (K, 2, 3)
    # orient(p, q, r, corner) for every corner of A against each triangle: (K, 4, 2)
    s = _dot(nrm[:, None], pa[:, :, None] - p[:, None])
    sa, sb = s[:, _EDGES[:, 0]], s[:, _EDGES[:, 1]]  # (K, 5, 2)
    crosses = (sa >= 0) != (sb >= 0)  # zero counts as positive: a symbolic perturbation
    # orient(a, b, x, y) = det[b - a, x - a, y - a] for edge (a, b) of A and edge (x, y)
    # of B, as the permuted inner product of their Plücker coordinates: (K, 5, 5)
    (d, m), (dd, mm) = lines_a, lines_b
    side = _dot(d[:, :, None], mm[:, None]) + _dot(dd[:, None], m[:, :, None])
    w = side[:, :, _SIDES_OF_TRIANGLE]  # (K, 5, 2, 3): sides (p, q), (q, r), (p, r)
    pos = w >= 0
    valid = crosses & (pos[..., 0] == pos[..., 1]) & (pos[..., 1] != pos[..., 2])
    # Points and parameters only where an event is (a few per cent of the entries).
    k, e, t = np.nonzero(valid)
    wv = w[k, e, t]
    w_r, w_p, w_q = wv[:, 0], wv[:, 1], -wv[:, 2]
    sav, sbv = sa[k, e, t], sb[k, e, t]
    lam = (sav / (sav - sbv))[:, None]
    tot = w_p + w_q + w_r
    tot = np.where(tot == 0, 1.0, tot)
    pt = np.zeros(valid.shape + (3,))
    pt[k, e, t] = pa[k, _EDGES[e, 0]] + lam * d[k, e]
    ua, ub = uva[k, _EDGES[e, 0]], uva[k, _EDGES[e, 1]]
    uv_edge = np.zeros(valid.shape + (2,))
    uv_edge[k, e, t] = ua + lam * (ub - ua)
    tuv = uvb[k[:, None], _SORTED_TRIANGLES[t]]  # (n, 3, 2)
    uv_tri = np.zeros(valid.shape + (2,))
    uv_tri[k, e, t] = (
        (w_p / tot)[:, None] * tuv[:, 0] + (w_q / tot)[:, None] * tuv[:, 1]
        + (w_r / tot)[:, None] * tuv[:, 2]
    )
    return valid, pt, uv_edge, uv_tri


# The four triangle pairs (t1, t2) of a leaf pair, in output order, and the six events of
# each: edges of triangle t1 of leaf 1 against triangle t2 of leaf 2, then edges of t2
# against t1 (as indices into _EDGES).
_T1, _T2 = np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])
_EA, _EB = _EDGES_OF_TRIANGLE[_T1], _EDGES_OF_TRIANGLE[_T2]


def _leaf_segments(s1: PatchStack, s2: PatchStack, pairs: np.ndarray, jitter: float = 0.0):
    """Intersection segments of leaf pairs with integer end point keys (11.7).

    Each leaf pair is four triangle pairs; a segment joins the (generically two) events
    "edge of one triangle crosses the other triangle". An event's key is the pair of
    integer representations [l, k, z; g, h, z']: (l, k) is the 11.7 representation on
    each surface (odd/even for cell/edge), z tells the grid edges (0), the cell diagonal
    (1) and the two triangle interiors (2, 3) apart.
    """
    if s1.size != 1 or s2.size != 1:
        raise AssertionError("leaf segments need patches of the final depth")
    i, j = pairs[:, 0], pairs[:, 1]
    c1, uvc1, k1 = _grid_corners(s1, i, jitter, 1)
    c2, uvc2, k2 = _grid_corners(s2, j, jitter, 2)
    # One common origin for both meshes (the centre of their box) keeps the Plücker
    # moments small; it is the same for every cell, so shared edges stay identical.
    centre = 0.5 * (np.minimum(c1.min((0, 1)), c2.min((0, 1)))
                    + np.maximum(c1.max((0, 1)), c2.max((0, 1))))
    c1, c2 = c1 - centre, c2 - centre
    lines1, lines2 = _plucker(c1), _plucker(c2)
    v1, x1, e1, t1_uv = _mesh_events(c1, uvc1, c2, uvc2, lines1, lines2)
    v2, x2, e2, t2_uv = _mesh_events(c2, uvc2, c1, uvc1, lines2, lines1)
    # all four triangle pairs at once: (K, 4, 6) events
    valid = np.concatenate([v1[:, _EA, _T2[:, None]], v2[:, _EB, _T1[:, None]]], 2)
    count = valid.sum(2)
    odd = int((count % 2 == 1).sum())
    # Two triangles meet in one segment: its ends are the first two events. Output order:
    # by triangle pair, then by leaf pair.
    combo, rows = np.nonzero((count >= 2).T)
    if rows.size == 0:
        return {"keep": False, "odd": odd}, None
    order = np.argsort(~valid[rows, combo], axis=1, kind="stable")[:, :2]  # (R, 2)
    from_a = order < 3
    ev = np.where(from_a, order, order - 3)
    r2, c2_ = rows[:, None], combo[:, None]
    edge_a, edge_b = _EA[c2_, np.minimum(ev, 2)], _EB[c2_, np.minimum(ev, 2)]
    t1s, t2s = _T1[c2_], _T2[c2_]

    def pick(xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
        return np.where(from_a[..., None], xa[r2, edge_a, t2s], xb[r2, edge_b, t1s])

    pts = pick(x1, x2) + centre
    p1 = pick(e1, t2_uv)
    p2 = pick(t1_uv, e2)
    diag = (np.arange(5) == 2).astype(np.int64)
    rep1 = np.concatenate([k1[r2, _EDGES[edge_a, 0]] + k1[r2, _EDGES[edge_a, 1]],
                           diag[edge_a][..., None]], -1)
    rep2 = np.concatenate([k2[r2, _EDGES[edge_b, 0]] + k2[r2, _EDGES[edge_b, 1]],
                           diag[edge_b][..., None]], -1)
    cell1 = np.concatenate([np.broadcast_to(2 * s1.cell[i][r2] + 1, (len(rows), 2, 2)),
                            (2 + t1s)[..., None] + np.zeros((1, 2, 1), np.int64)], -1)
    cell2 = np.concatenate([np.broadcast_to(2 * s2.cell[j][r2] + 1, (len(rows), 2, 2)),
                            (2 + t2s)[..., None] + np.zeros((1, 2, 1), np.int64)], -1)
    fa = from_a[..., None]
    keys = np.concatenate([np.where(fa, rep1, cell1), np.where(fa, cell2, rep2)], -1)
    return {
        "keep": True,
        "pts": pts,
        "p1": p1,
        "p2": p2,
        "keys": keys,
        "pair_rows": rows,
        "odd": odd,
    }, None


def link_chains(keys: np.ndarray) -> tuple[list[np.ndarray], list[bool], np.ndarray, np.ndarray]:
    """Link segments (K, 2) of node ids into chains: (node sequences, closed flags)."""
    uniq, node = unique_rows(keys.reshape(-1, keys.shape[-1]))
    node = node.reshape(-1, 2)
    n_nodes = len(uniq)
    # Degenerate segments (both ends the same node) carry no topology.
    node = node[node[:, 0] != node[:, 1]]
    # Duplicate segments between the same two nodes are one segment.
    node = np.sort(node, axis=1)
    node = node[np.unique(node[:, 0] * max(n_nodes, 1) + node[:, 1], return_index=True)[1]]
    deg = np.bincount(node.ravel(), minlength=n_nodes)
    # Plain Python lists in the walk (numpy scalar indexing per step was most of it).
    node_l = node.tolist()
    deg_l = deg.tolist()
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n_nodes)]
    for sid, (a, b) in enumerate(node_l):
        adj[a].append((sid, b))
        adj[b].append((sid, a))
    used = bytearray(len(node_l))
    chains: list[np.ndarray] = []
    closed: list[bool] = []

    def walk(start: int) -> tuple[list[int], bool]:
        seq = [start]
        cur = start
        while True:
            for s, other in adj[cur]:
                if not used[s]:
                    used[s] = 1
                    cur = other
                    break
            else:
                return seq, False
            if cur == start:
                return seq, True
            seq.append(cur)
            if deg_l[cur] != 2:
                return seq, False

    for start in np.flatnonzero((deg != 2) & (deg > 0)).tolist():
        while any(not used[s] for s, _ in adj[start]):
            seq, _ = walk(start)
            chains.append(np.array(seq))
            closed.append(False)
    for sid in range(len(node_l)):
        if not used[sid]:
            seq, is_closed = walk(node_l[sid][0])
            chains.append(np.array(seq))
            closed.append(is_closed)
    return chains, closed, uniq, deg


def _min_distance(s1, s2, uv1, uv2, iters: int = 60):
    """Levenberg-Marquardt on |S1 - S2|^2 from many starts (tangential contacts)."""
    x = np.concatenate([uv1, uv2], axis=1).astype(float)
    (a1, b1), (c1, d1) = s1.domain
    (a2, b2), (c2, d2) = s2.domain
    lo, hi = np.array([a1, c1, a2, c2]), np.array([b1, d1, b2, d2])

    def fj(x):
        g1 = s1.derivatives(x[:, 0], x[:, 1], 1)
        g2 = s2.derivatives(x[:, 2], x[:, 3], 1)
        jac = np.stack([g1[(1, 0)], g1[(0, 1)], -g2[(1, 0)], -g2[(0, 1)]], axis=2)
        return g1[(0, 0)] - g2[(0, 0)], jac

    f, jac = fj(x)
    err = np.linalg.norm(f, axis=1)
    lam = np.full(len(x), 1e-6)
    # Starts drop out once settled: at a zero (the rounding floor), stalled (a step gains
    # almost nothing: a local minimum of the distance), or with the damping saturated.
    # Most starts sit next to a crossing and reach zero in a few steps; iterating all of
    # them 60 times was a fifth of a 16 x 16 intersection.
    floor = 1e-13 * (1.0 + bounding_diagonal(s1, s2))
    active = np.flatnonzero(err > floor)
    for _ in range(iters):
        if active.size == 0:
            break
        xa, fa, ja, la, ea = x[active], f[active], jac[active], lam[active], err[active]
        jtj = np.einsum("kiq,kir->kqr", ja, ja)
        g = np.einsum("kiq,ki->kq", ja, fa)
        damp = la[:, None, None] * (
            np.einsum("kqq->kq", jtj)[:, :, None] * np.eye(4) + 1e-12 * np.eye(4)
        )
        step = np.linalg.solve(jtj + damp, -g[..., None])[..., 0]
        xn = np.clip(xa + step, lo, hi)
        fn, jn = fj(xn)
        en = np.linalg.norm(fn, axis=1)
        better = en < ea
        x[active] = np.where(better[:, None], xn, xa)
        f[active] = np.where(better[:, None], fn, fa)
        jac[active] = np.where(better[:, None, None], jn, ja)
        err[active] = np.where(better, en, ea)
        lam[active] = la = np.clip(np.where(better, la * 0.3, la * 10), 1e-15, 1e8)
        settled = (err[active] <= floor) | (better & (ea - en <= 1e-9 * ea)) | (la >= 1e8)
        active = active[~settled]
    n1 = s1.normal(x[:, 0], x[:, 1]).reshape(-1, 3)
    n2 = s2.normal(x[:, 2], x[:, 3]).reshape(-1, 3)
    sin = np.linalg.norm(np.cross(n1, n2), axis=1)
    p = 0.5 * (
        s1.evaluate(x[:, 0], x[:, 1]).reshape(-1, 3) + s2.evaluate(x[:, 2], x[:, 3]).reshape(-1, 3)
    )
    return x[:, :2], x[:, 2:], p, err, sin


def cluster_points(p: np.ndarray, radius: float) -> np.ndarray:
    """Indices of one representative per cluster of points within ``radius``."""
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    cell = np.floor(p / max(radius, 1e-300)).astype(np.int64)
    _, first = np.unique(cell, axis=0, return_index=True)
    reps: list[int] = []
    for k in np.sort(first):
        if not reps or np.min(np.linalg.norm(p[reps] - p[k], axis=1)) > radius:
            reps.append(int(k))
    return np.array(reps, dtype=np.int64)


def on_border(keys: np.ndarray, grid1: tuple[int, int], grid2: tuple[int, int] | None):
    """(K, 4) bool: which of (u1, v1, u2, v2) sit on their surface's border."""
    g = [2 * grid1[0], 2 * grid1[1]] + ([2 * grid2[0], 2 * grid2[1]] if grid2 else [])
    # keys: (x, y) for a section; (x1, y1, z1, x2, y2, z2) for two surfaces.
    cols = [0, 1, 3, 4] if keys.shape[1] == 6 else [0, 1]
    out = np.zeros((len(keys), 4), bool)
    for c, col in enumerate(cols):
        out[:, c] = (keys[:, col] == 0) | (keys[:, col] == g[c])
    return out


def join_dangling(chains, closed, pos, border_end, radius, on_border: bool = False):
    """Join open chain ends to the nearest other end within ``radius``.

    With on_border False: the fallback for ends that are not on a surface border (broken
    links). With on_border True: ends on borders that meet in space, i.e. seams of closed
    surfaces (a sphere's u = 0 and u = 1) and borders shared by neighbouring surfaces.
    """
    joins = 0
    changed = True
    while changed:
        changed = False
        ends = [
            (c, e)
            for c in range(len(chains))
            if not closed[c] and len(chains[c])
            for e in (0, -1)
            if border_end(chains[c][e]) == on_border
        ]
        if len(ends) < 2:
            break
        pts = np.array([pos[chains[c][e]] for c, e in ends])
        best = None
        for a in range(len(ends)):
            d = np.linalg.norm(pts - pts[a], axis=1)
            d[a] = np.inf
            if ends[a][0] == ends[np.argmin(d)][0] and len(chains[ends[a][0]]) < 3:
                continue
            b = int(np.argmin(d))
            if d[b] <= radius and (best is None or d[b] < best[0]):
                best = (d[b], a, b)
        if best is None:
            break
        _, a, b = best
        (ca, ea), (cb, eb) = ends[a], ends[b]
        if ca == cb:
            closed[ca] = True
        else:
            seq_a = chains[ca] if ea == -1 else chains[ca][::-1]
            seq_b = chains[cb] if eb == 0 else chains[cb][::-1]
            chains[ca] = np.concatenate([seq_a, seq_b])
            chains[cb] = np.zeros(0, dtype=np.int64)
        joins += 1
        changed = True
    keep = [k for k in range(len(chains)) if len(chains[k])]
    return [chains[k] for k in keep], [closed[k] for k in keep], joins


def build_curves(chains, closed, pos, uv1, uv2, ok, min_extent, seam_tol, touching=None):
    """Polylines from node chains; chains that are a touching point become tangent points."""
    curves, tangent = [], []
    for seq, is_closed in zip(chains, closed):
        seq = seq[ok[seq]]
        if len(seq) == 0:
            continue
        pts = pos[seq]
        tiny = np.linalg.norm(pts.max(0) - pts.min(0)) <= min_extent
        if tiny or (touching is not None and touching[seq].all()):
            tangent.append(seq[len(seq) // 2])  # a loop shrunk to a point: a touching point
            continue
        if len(seq) < 2:
            continue
        # Consecutive duplicates come from joins across seams.
        keep = apart_mask(pts, seam_tol)
        seq, pts = seq[keep], pts[keep]
        if len(seq) > 2 and np.linalg.norm(pts[0] - pts[-1]) <= seam_tol:
            # Both ends at the same place: a loop across a closed surface's seam (or a
            # cycle that revisits its first node); drop the repeated point.
            seq, is_closed = seq[:-1], True
        curves.append(
            IntersectionCurve(
                read_only_as(pos[seq]),
                read_only_as(uv1[seq]),
                None if uv2 is None else read_only_as(uv2[seq]),
                bool(is_closed),
            )
        )
    return curves, tangent


def intersect_surfaces_subdivision(
    s1: BSplineSurface,
    s2: BSplineSurface,
    tol: float = 1e-6,
    flatness: float | None = None,
) -> SurfaceIntersection:
    """Intersection curves of two B-spline surfaces by algorithm 11.7.1 (see module doc).

    Args:
        s1, s2: 3D surfaces.
        tol: every returned point is within tol of both surfaces.
        flatness: leaf flatness (default max(tol, 0.002 * size of the pair)).
    """
    tol = check_tolerance(tol)
    diag = bounding_diagonal(s1, s2)
    check_size(tol, diag)
    eps = leaf_flatness(tol, diag, flatness)
    stats: dict[str, int] = {}
    st1, st2 = surface_stack(s1, eps), surface_stack(s2, eps)
    stats["depth1"], stats["depth2"] = st1.depth, st2.depth
    # Boxes of control points contain their patches (convex hull), and so the leaf
    # triangles through corner points: no flatness pad is needed, only tol (near
    # contacts) and the jitter of the corners. A pad of the flatness (larger than a leaf)
    # paired every leaf with its neighbours' neighbours and overflowed the budget on
    # large nets.
    jitter = 1e-9 * diag
    leaves1, leaves2, pairs = subdivide_pairs(st1, st2, tol + 4 * jitter, stats)
    seg, crossing = (
        _leaf_segments(leaves1, leaves2, pairs, jitter)
        if len(pairs)
        else ({"keep": False}, None)
    )
    curves: list[IntersectionCurve] = []
    tangent_idx: list[int] = []
    pos = uv1 = uv2 = None
    if seg["keep"] is True:
        keys = seg["keys"]
        chains, closed, uniq, _ = link_chains(keys)
        n_nodes = len(uniq)
        # Start values per node: average over the segment ends that map to it.
        _, node = unique_rows(keys.reshape(-1, keys.shape[-1]))
        cnt = np.bincount(node, minlength=n_nodes)[:, None]

        def avg(x: np.ndarray) -> np.ndarray:
            out = np.zeros((n_nodes, x.shape[-1]))
            np.add.at(out, node, x.reshape(-1, x.shape[-1]))
            return out / cnt

        uv1, uv2 = avg(seg["p1"]), avg(seg["p2"])
        border = on_border(uniq, st1.grid, st2.grid)
        uv1, uv2, pos, resid = refine_pairs(s1, s2, uv1, uv2, ~border)
        ok = resid <= tol
        stats["nodes"], stats["nodes_rejected"] = n_nodes, int((~ok).sum())
        if (~ok).any():
            warnings.warn(
                f"intersect: {int((~ok).sum())} of {n_nodes} curve points did not converge "
                f"to within tol = {tol} (worst {resid.max():.3g}) and were dropped",
                CgdslWarning,
                stacklevel=2,
            )

        def border_end(n: int) -> bool:
            return bool(border[n].any())

        valid_chains = [c[ok[c]] for c in chains]
        chains = [c for c in valid_chains if len(c)]
        closed = [cl for c, cl in zip(valid_chains, closed) if len(c)]
        chains, closed, joins = join_dangling(chains, closed, pos, border_end, 4 * eps)
        chains, closed, seams = join_dangling(chains, closed, pos, border_end, 10 * tol, True)
        stats["fallback_joins"], stats["seam_joins"] = joins, seams
        stats["odd_events"] = seg["odd"]
        # Nodes where the normals are (nearly) parallel: a chain made only of those is
        # the smeared-out image of a touching point, not a curve.
        nrm1 = s1.normal(uv1[:, 0], uv1[:, 1]).reshape(-1, 3)
        nrm2 = s2.normal(uv2[:, 0], uv2[:, 1]).reshape(-1, 3)
        touching = np.linalg.norm(np.cross(nrm1, nrm2), axis=1) < 1e-3
        curves, tangent_idx = build_curves(
            chains, closed, pos, uv1, uv2, ok, 10 * tol, 4 * tol, touching
        )
    # Tangential contacts and overlaps: leaves whose boxes met but whose parallelograms did
    # not cross (or were parallel).
    tp, tuv1, tuv2, overlaps = _touching(s1, s2, leaves1, leaves2, pairs, seg, tol, eps)
    if tangent_idx:
        # Converge the smeared touching points onto the contact (distance minimum).
        m1, m2, mp, merr, _ = _min_distance(s1, s2, uv1[tangent_idx], uv2[tangent_idx])
        good = merr <= tol
        tp = np.vstack([tp, mp[good]])
        tuv1 = np.vstack([tuv1, m1[good]])
        tuv2 = np.vstack([tuv2, m2[good]])
    if len(tp) and curves:
        near = np.array(
            [min(np.linalg.norm(c.points - p, axis=1).min() for c in curves) for p in tp]
        )
        far = near > 2 * eps
        tp, tuv1, tuv2 = tp[far], tuv1[far], tuv2[far]
    reps = cluster_points(tp, max(10 * tol, 1e-3 * eps))
    stats["curves"] = len(curves)
    del crossing
    return SurfaceIntersection(
        tuple(curves),
        read_only_as(tp[reps].reshape(-1, 3)),
        read_only_as(tuv1[reps].reshape(-1, 2)),
        read_only_as(tuv2[reps].reshape(-1, 2)),
        tuple(overlaps),
        "subdivision",
        stats,
    )


def _touching(s1, s2, l1: PatchStack, l2: PatchStack, pairs, seg, tol, eps):
    """Tangent points and overlap cells among leaf pairs that met without crossing."""
    empty = (np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2)), [])
    if len(pairs) == 0:
        return empty
    has_seg = np.zeros(len(pairs), bool)
    if seg["keep"] is True:
        has_seg[seg["pair_rows"]] = True
    cand = np.flatnonzero(~has_seg)
    if cand.size == 0:
        return empty

    # Two leaves can only touch (or coincide) where their normals are nearly parallel:
    # transversal near misses are dropped before any Newton work.
    def leaf_normals(stack: PatchStack, idx: np.ndarray) -> np.ndarray:
        h = stack.ctrl[idx][:, [0, -1, -1, 0], [0, 0, -1, -1]]  # corners only
        c = h[..., :3] / h[..., 3:]
        nrm = np.cross(c[:, 2] - c[:, 0], c[:, 3] - c[:, 1])
        return nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)

    n1 = leaf_normals(l1, pairs[cand, 0])
    n2 = leaf_normals(l2, pairs[cand, 1])
    cand = cand[np.linalg.norm(np.cross(n1, n2), axis=1) < 0.2]
    if cand.size == 0:
        return empty
    # Neighbouring candidates lead to the same contact: keep one per 4 x 4 block of cells.
    all_cand = cand
    block = np.concatenate([l1.cell[pairs[cand, 0]] // 4, l2.cell[pairs[cand, 1]] // 4], 1)
    _, first, block_id = unique_rows(block, return_index=True)
    block_id = block_id.ravel()
    order = np.sort(first)
    cand = cand[order]
    rep_block = block_id[order]
    if cand.size > 20_000:  # many near misses: sample evenly, contacts are found from several
        pick = np.linspace(0, cand.size - 1, 20_000).astype(np.int64)
        cand, rep_block = cand[pick], rep_block[pick]
    b1, b2 = l1.box[pairs[cand, 0]], l2.box[pairs[cand, 1]]
    c1 = np.stack([(b1[:, 0] + b1[:, 1]) / 2, (b1[:, 2] + b1[:, 3]) / 2], 1)
    c2 = np.stack([(b2[:, 0] + b2[:, 1]) / 2, (b2[:, 2] + b2[:, 3]) / 2], 1)
    # Only pairs whose control nets are close (within the flatness) can touch.
    uv1, uv2, p, err, sin = _min_distance(s1, s2, c1, c2)
    hit = err <= tol
    if not hit.any():
        return empty
    # Overlap: the distance vanishes right at the leaf centre (the surfaces coincide there).
    size1 = np.maximum(b1[:, 1] - b1[:, 0], b1[:, 3] - b1[:, 2])
    moved = np.linalg.norm(uv1 - c1, axis=1)
    o1 = s1.evaluate(c1[:, 0], c1[:, 1]).reshape(-1, 3)
    ov = hit & (sin <= 1e-6) & (moved <= 0.5 * size1)
    ov &= np.linalg.norm(o1 - p, axis=1) <= 0.5 * np.linalg.norm(
        s1.evaluate(b1[:, 1], b1[:, 3]).reshape(-1, 3)
        - s1.evaluate(b1[:, 0], b1[:, 2]).reshape(-1, 3),
        axis=1,
    )
    # Coincidence is regional: every near-parallel leaf pair of a block whose representative
    # coincides is an overlap cell.
    ov_pairs = all_cand[np.isin(block_id, rep_block[ov])]
    ob1, ob2 = l1.box[pairs[ov_pairs, 0]], l2.box[pairs[ov_pairs, 1]]
    overlaps = [
        (tuple(float(x) for x in ob1[k]), tuple(float(x) for x in ob2[k]))
        for k in range(len(ov_pairs))
    ]
    tang = hit & ~ov & (sin <= 1e-2)
    if ov.any() and tang.any():
        # Contacts inside (or next to) coincident cells belong to the overlap.
        ob = b1[ov]
        grow = 0.5 * size1[ov]
        t_uv = uv1[tang]
        inside = (
            (t_uv[:, None, 0] >= ob[None, :, 0] - grow)
            & (t_uv[:, None, 0] <= ob[None, :, 1] + grow)
            & (t_uv[:, None, 1] >= ob[None, :, 2] - grow)
            & (t_uv[:, None, 1] <= ob[None, :, 3] + grow)
        ).any(1)
        idx = np.flatnonzero(tang)
        tang[idx[inside]] = False
    return p[tang], uv1[tang], uv2[tang], overlaps
