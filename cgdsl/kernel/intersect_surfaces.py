"""Subdivision intersection of B-spline surfaces (seed 11.7) and surface/plane sections (11.8).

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

Pure numpy; no lark, trimesh, OCP, no I/O.
"""

from __future__ import annotations

import warnings

import numpy as np

from cgdsl.errors import BudgetError, CgdslWarning, GeometryError, ParameterError
from cgdsl.kernel.bspline import (
    BSplineSurface,
    control_boxes,
    eval_bezier_patches,
    split_patches,
)
from cgdsl.kernel.flatness import rational_surface_depth, related_quadrilateral, surface_depth
from cgdsl.kernel.intersect import (
    MAX_PAIRS,
    IntersectionCurve,
    SurfaceIntersection,
    check_size,
    check_tolerance,
)

__all__ = [
    "intersect_surfaces",
    "intersect_surfaces_subdivision",
    "intersect_surface_plane",
    "refine_pairs",
    "densify",
    "PatchStack",
    "surface_stack",
]


def _ro(a: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


class PatchStack:
    """All sub-patches of one surface at one subdivision level (structure of arrays).

    Attributes:
        ctrl: (N, p+1, q+1, 4) homogeneous Bezier nets.
        box: (N, 4) parameter boxes u0, u1, v0, v1 on the B-spline surface.
        cell: (N, 2) int64 integer origin (i, j) in the finest grid (cells of size 1 at
            the final depth), so the integer representation of a point in leaf (i, j) is
            (2i+1, 2j+1).
        size: cells per side of each patch at this level (2^(depth - level)).
        depth: the final depth l of this surface.
        grid: (cells in u, cells in v) of the whole surface at the final depth.
    """

    def __init__(self, ctrl, box, cell, size: int, depth: int, grid: tuple[int, int]):
        self.ctrl, self.box, self.cell = ctrl, box, cell
        self.size, self.depth, self.grid = size, depth, grid

    def split(self, used: np.ndarray) -> PatchStack:
        """Quarter the patches ``used``; child c of patch k is at index 4k + c."""
        kids = split_patches(self.ctrl[used]).reshape(-1, *self.ctrl.shape[1:])
        box = self.box[used]
        um, vm = 0.5 * (box[:, 0] + box[:, 1]), 0.5 * (box[:, 2] + box[:, 3])
        half = self.size // 2
        new_box = np.empty((len(used), 4, 4))
        new_cell = np.empty((len(used), 4, 2), dtype=np.int64)
        for c in range(4):
            hu, hv = c % 2, c // 2
            new_box[:, c, 0] = np.where(hu, um, box[:, 0])
            new_box[:, c, 1] = np.where(hu, box[:, 1], um)
            new_box[:, c, 2] = np.where(hv, vm, box[:, 2])
            new_box[:, c, 3] = np.where(hv, box[:, 3], vm)
            new_cell[:, c, 0] = self.cell[used, 0] + hu * half
            new_cell[:, c, 1] = self.cell[used, 1] + hv * half
        return PatchStack(
            kids, new_box.reshape(-1, 4), new_cell.reshape(-1, 2), half, self.depth, self.grid
        )

    def cartesian(self) -> np.ndarray:
        return self.ctrl[..., :3] / self.ctrl[..., 3:]


def surface_stack(surface: BSplineSurface, eps: float) -> PatchStack:
    """The Bezier patches of ``surface`` with one common a-priori depth for tolerance eps."""
    if surface.dim != 3:
        raise GeometryError("surface intersection needs 3D surfaces")
    bz = surface.bezier_patches()
    ku, kv = bz.control.shape[:2]
    ctrl = np.array(bz.control).reshape(ku * kv, *bz.control.shape[2:])
    pts = ctrl[..., :3] / ctrl[..., 3:]
    if surface.rational:
        depth = int(rational_surface_depth(pts, ctrl[..., 3], eps).max())
    else:
        depth = int(surface_depth(pts, eps).max())
    iu, jv = np.meshgrid(np.arange(ku), np.arange(kv), indexing="ij")
    iu, jv = iu.ravel(), jv.ravel()
    box = np.stack(
        [
            bz.u_intervals[iu, 0],
            bz.u_intervals[iu, 1],
            bz.v_intervals[jv, 0],
            bz.v_intervals[jv, 1],
        ],
        axis=1,
    )
    size = 2**depth
    cell = np.stack([iu * size, jv * size], axis=1).astype(np.int64)
    return PatchStack(ctrl, box, cell, size, depth, (ku * size, kv * size))


def _diag(*surfaces: BSplineSurface) -> float:
    pts = np.concatenate([s.points.reshape(-1, 3) for s in surfaces])
    return float(np.linalg.norm(pts.max(0) - pts.min(0))) or 1.0


def _flatness(tol: float, diag: float, flatness: float | None) -> float:
    # The leaves only seed Newton, so they need not be as flat as tol: a coarser flatness
    # keeps the depth small; callers may ask for finer leaves (thin features).
    if flatness is not None:
        return check_tolerance(flatness, "flatness")
    return max(tol, 2e-3 * diag)


def _overlap(b1: np.ndarray, b2: np.ndarray, pad: float) -> np.ndarray:
    return np.all((b1[:, 0] <= b2[:, 1] + pad) & (b2[:, 0] <= b1[:, 1] + pad), axis=1)


def _subdivide_pairs(s1: PatchStack, s2: PatchStack, pad: float, stats: dict[str, int]):
    """Step 3 of algorithm 11.7.1, level by level; returns the leaf stacks and pairs."""
    n1, n2 = len(s1.ctrl), len(s2.ctrl)
    if n1 * n2 > MAX_PAIRS:
        raise BudgetError(f"{n1} x {n2} Bezier patches exceed {MAX_PAIRS} pairs")
    pairs = np.stack(np.meshgrid(np.arange(n1), np.arange(n2), indexing="ij"), -1).reshape(-1, 2)
    level1 = level2 = 0
    while True:
        b1, b2 = control_boxes(s1.ctrl), control_boxes(s2.ctrl)
        pairs = pairs[_overlap(b1[pairs[:, 0]], b2[pairs[:, 1]], pad)]
        stats["pairs_tested"] = stats.get("pairs_tested", 0) + len(pairs)
        split1, split2 = level1 < s1.depth, level2 < s2.depth
        if pairs.size == 0 or not (split1 or split2):
            break
        grow = (4 if split1 else 1) * (4 if split2 else 1)
        if len(pairs) * grow > MAX_PAIRS:
            raise BudgetError(
                f"surface intersection needs more than {MAX_PAIRS} patch pairs at level "
                f"{max(level1, level2)}: the surfaces nearly coincide over a large region; "
                "use a larger tol or flatness"
            )
        if split1:
            used, inv = np.unique(pairs[:, 0], return_inverse=True)
            s1 = s1.split(used)
            pairs = np.stack(
                [
                    np.repeat(inv * 4, 4) + np.tile(np.arange(4), len(inv)),
                    np.repeat(pairs[:, 1], 4),
                ],
                axis=1,
            )
            level1 += 1
        if split2:
            used, inv = np.unique(pairs[:, 1], return_inverse=True)
            s2 = s2.split(used)
            pairs = np.stack(
                [
                    np.repeat(pairs[:, 0], 4),
                    np.repeat(inv * 4, 4) + np.tile(np.arange(4), len(inv)),
                ],
                axis=1,
            )
            level2 += 1
    stats["leaf_pairs"] = len(pairs)
    return s1, s2, pairs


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
_TRIANGLES = np.array([[0, 1, 2], [0, 2, 3]])
# Triangle edges as corner pairs, each from the lower to the higher grid point (so both
# cells beside an edge use identical arithmetic); the diagonal 0-2 is flagged.
_TRI_EDGES = np.array([[[0, 1], [1, 2], [0, 2]], [[0, 2], [3, 2], [0, 3]]])


def _grid_corners(stack: PatchStack, idx: np.ndarray, jitter: float = 0.0, seed: int = 0):
    """Corner points, parameters and grid keys of leaves, one value per grid point.

    ``jitter`` moves every grid point by that distance in a pseudo-random direction that
    depends only on its integer key (so it is the same in every cell). It breaks exact
    degeneracies of symmetric inputs (an edge of one mesh exactly through an edge of the
    other), which the sign rules of the predicates cannot resolve consistently; the
    points are refined onto the true intersection afterwards, so it costs no accuracy.
    """
    cart = stack.cartesian()[idx]
    pts = np.stack([cart[:, 0, 0], cart[:, -1, 0], cart[:, -1, -1], cart[:, 0, -1]], 1)
    ci, cj = stack.cell[idx, 0], stack.cell[idx, 1]
    keys = np.stack(
        [np.stack([ci + di, cj + dj], 1) for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1))], 1
    )
    _, first, inv = np.unique(keys.reshape(-1, 2), axis=0, return_index=True, return_inverse=True)
    pts = pts.reshape(-1, 3)[first][inv.ravel()].reshape(-1, 4, 3)
    if jitter > 0:
        h = (keys[..., 0] * 0.7548776662 + keys[..., 1] * 0.5698402910 + seed * 0.31)[..., None]
        direction = np.sin(h * np.array([12.9898, 78.233, 37.719]) * 43.7585453)
        pts = pts + jitter * direction
    box = stack.box[idx]
    uv = np.stack([box[:, [0, 2]], box[:, [1, 2]], box[:, [1, 3]], box[:, [0, 3]]], 1)
    return pts, uv, keys


def _orient(a, b, c, d):
    """det[b - a, c - a, d - a] (six times the signed volume), broadcast."""
    return np.einsum("...d,...d->...", np.cross(b - a, c - a), d - a)


def _canonical(x, y, kx, ky):
    """Order two grid points by their integer keys (so shared edges use one direction)."""
    swap = (kx[..., 0] > ky[..., 0]) | ((kx[..., 0] == ky[..., 0]) & (kx[..., 1] > ky[..., 1]))
    s = swap[..., None]
    return np.where(s, y, x), np.where(s, x, y), swap


def _edge_triangle_events(pe, ke, uve, pt, kt, uvt):
    """Crossings of edges (K, 3, 2, .) of one mesh with triangles (K, 3, .) of the other.

    pe/ke/uve: edge end points, integer keys, parameters, already in canonical order.
    pt/kt/uvt: triangle corners. Returns valid (K, 3), point (K, 3, 3), edge-side (u, v)
    (K, 3, 2) and triangle-side (u, v) (K, 3, 2).
    """
    a, b = pe[:, :, 0], pe[:, :, 1]
    # Triangle corners in canonical (key) order: the plane test's zero rule then does not
    # depend on which cell asks.
    order = np.lexsort((kt[..., 1], kt[..., 0]), axis=-1)
    tp = np.take_along_axis(pt, order[..., None], axis=1)
    tk = np.take_along_axis(kt, order[..., None], axis=1)
    tuv = np.take_along_axis(uvt, order[..., None], axis=1)
    p, q, r = (tp[:, None, k] for k in range(3))
    sa, sb = _orient(p, q, r, a), _orient(p, q, r, b)
    crosses = (sa >= 0) != (sb >= 0)  # zero counts as positive: a symbolic perturbation

    def side(x, y, kx, ky):
        # orient(a, b, x, y) with (x, y) in canonical order, sign restored afterwards.
        lo, hi, swap = _canonical(x, y, kx, ky)
        val = _orient(a, b, lo, hi)
        pos = val >= 0
        return np.where(swap, -val, val), np.where(swap, ~pos, pos)

    kp, kq, kr = (tk[:, None, k] for k in range(3))
    w_r, pos_r = side(p, q, kp, kq)
    w_p, pos_p = side(q, r, kq, kr)
    w_q, pos_q = side(r, p, kr, kp)
    inside = (pos_r == pos_p) & (pos_p == pos_q)
    valid = crosses & inside
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(valid, sa / (sa - sb), 0.0)
        tot = w_p + w_q + w_r
        bary = np.stack([w_p, w_q, w_r], -1) / np.where(tot == 0, 1.0, tot)[..., None]
    x = a + lam[..., None] * (b - a)
    uv_edge = uve[:, :, 0] + lam[..., None] * (uve[:, :, 1] - uve[:, :, 0])
    uv_tri = np.einsum("kec,kcd->ked", bary, tuv)
    return valid, x, uv_edge, uv_tri


def _edge_reps(keys_a, keys_b, diagonal):
    """Integer representation (x, y, z) of points on edges: (sum of end keys, 0 or 1)."""
    rep = keys_a + keys_b
    z = np.broadcast_to(diagonal, rep.shape[:-1]).astype(np.int64)
    return np.concatenate([rep, z[..., None]], -1)


def _leaf_segments(s1: PatchStack, s2: PatchStack, pairs: np.ndarray, jitter: float = 0.0):
    """Intersection segments of leaf pairs with integer end point keys (11.7).

    Each leaf pair is four triangle pairs; a segment joins the (generically two) events
    "edge of one triangle crosses the other triangle". An event's key is the pair of
    integer representations [l, k, z; g, h, z']: (l, k) is the 11.7 representation on
    each surface (odd/even for cell/edge), z tells the grid edges (0), the cell diagonal
    (1) and the two triangle interiors (2, 3) apart.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    c1, uvc1, k1 = _grid_corners(s1, i, jitter, 1)
    c2, uvc2, k2 = _grid_corners(s2, j, jitter, 2)
    out_pts, out_p1, out_p2, out_keys, out_rows = [], [], [], [], []
    odd = 0
    for t1 in range(2):
        for t2 in range(2):
            # edges of triangle t1 of leaf 1 against triangle t2 of leaf 2, and back
            e1, e2 = _TRI_EDGES[t1], _TRI_EDGES[t2]
            tri1, tri2 = _TRIANGLES[t1], _TRIANGLES[t2]
            va, xa, ua_e, ua_t = _edge_triangle_events(
                c1[:, e1], k1[:, e1], uvc1[:, e1], c2[:, tri2], k2[:, tri2], uvc2[:, tri2]
            )
            vb, xb, ub_e, ub_t = _edge_triangle_events(
                c2[:, e2], k2[:, e2], uvc2[:, e2], c1[:, tri1], k1[:, tri1], uvc1[:, tri1]
            )
            diag1 = np.array([e[0] == 0 and e[1] == 2 for e in e1])
            diag2 = np.array([e[0] == 0 and e[1] == 2 for e in e2])
            rep_e1 = _edge_reps(k1[:, e1[:, 0]], k1[:, e1[:, 1]], diag1)  # (K, 3, 3)
            rep_e2 = _edge_reps(k2[:, e2[:, 0]], k2[:, e2[:, 1]], diag2)
            cell1 = np.concatenate([2 * s1.cell[i] + 1, np.full((len(i), 1), 2 + t1)], 1)
            cell2 = np.concatenate([2 * s2.cell[j] + 1, np.full((len(j), 1), 2 + t2)], 1)
            keys_a = np.concatenate([rep_e1, np.broadcast_to(cell2[:, None], rep_e1.shape)], -1)
            keys_b = np.concatenate([np.broadcast_to(cell1[:, None], rep_e2.shape), rep_e2], -1)
            valid = np.concatenate([va, vb], 1)  # (K, 6)
            pts = np.concatenate([xa, xb], 1)
            p1 = np.concatenate([ua_e, ub_t], 1)
            p2 = np.concatenate([ua_t, ub_e], 1)
            keys = np.concatenate([keys_a, keys_b], 1)
            count = valid.sum(1)
            odd += int((count % 2 == 1).sum())
            rows = np.flatnonzero(count >= 2)
            if rows.size == 0:
                continue
            # Two triangles meet in one segment: its ends are the first two events.
            order = np.argsort(~valid[rows], axis=1, kind="stable")[:, :2]
            rr = rows[:, None]
            out_pts.append(pts[rr, order])
            out_p1.append(p1[rr, order])
            out_p2.append(p2[rr, order])
            out_keys.append(keys[rr, order])
            out_rows.append(rows)
    if not out_rows:
        return {"keep": False, "odd": odd}, None
    return {
        "keep": True,
        "pts": np.concatenate(out_pts),
        "p1": np.concatenate(out_p1),
        "p2": np.concatenate(out_p2),
        "keys": np.concatenate(out_keys),
        "pair_rows": np.concatenate(out_rows),
        "odd": odd,
    }, None


def _chains(keys: np.ndarray) -> tuple[list[np.ndarray], list[bool], np.ndarray, np.ndarray]:
    """Link segments (K, 2) of node ids into chains: (node sequences, closed flags)."""
    uniq, node = np.unique(keys.reshape(-1, keys.shape[-1]), axis=0, return_inverse=True)
    node = node.reshape(-1, 2)
    n_nodes = len(uniq)
    # Degenerate segments (both ends the same node) carry no topology.
    node = node[node[:, 0] != node[:, 1]]
    # Duplicate segments between the same two nodes are one segment.
    node = np.unique(np.sort(node, axis=1), axis=0)
    deg = np.bincount(node.ravel(), minlength=n_nodes)
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n_nodes)]
    for sid, (a, b) in enumerate(node.tolist()):
        adj[a].append((sid, b))
        adj[b].append((sid, a))
    used = np.zeros(len(node), bool)
    chains: list[np.ndarray] = []
    closed: list[bool] = []

    def walk(start: int) -> tuple[list[int], bool]:
        seq = [start]
        cur = start
        while True:
            nxt = next(((s, o) for s, o in adj[cur] if not used[s]), None)
            if nxt is None:
                return seq, False
            used[nxt[0]] = True
            cur = nxt[1]
            if cur == start:
                return seq, True
            seq.append(cur)
            if deg[cur] != 2:
                return seq, False

    for start in np.flatnonzero((deg != 2) & (deg > 0)).tolist():
        while any(not used[s] for s, _ in adj[start]):
            seq, _ = walk(start)
            chains.append(np.array(seq))
            closed.append(False)
    for sid in range(len(node)):
        if not used[sid]:
            seq, is_closed = walk(int(node[sid, 0]))
            chains.append(np.array(seq))
            closed.append(is_closed)
    return chains, closed, uniq, deg


def _newton_solve(jac: np.ndarray, f: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Minimum-norm steps dx with J dx = -f using only the free columns (batched)."""
    jf = jac * free[:, None, :]
    jjt = np.einsum("kiq,kjq->kij", jf, jf)
    eye = np.eye(jjt.shape[1])[None]
    trace = np.trace(jjt, axis1=1, axis2=2)[:, None, None]
    y = np.linalg.solve(jjt + 1e-14 * trace * eye + 1e-300 * eye, -f[..., None])[..., 0]
    return np.einsum("kiq,ki->kq", jf, y)


def refine_pairs(
    s1: BSplineSurface,
    s2: BSplineSurface,
    uv1: np.ndarray,
    uv2: np.ndarray,
    free: np.ndarray | None = None,
    iters: int = 12,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Move parameter pairs onto S1(u1, v1) = S2(u2, v2) by minimum-norm Newton steps.

    Args:
        uv1, uv2: (K, 2) starting parameters.
        free: (K, 4) bool, False for parameters to keep (points on a surface border).

    Returns:
        uv1, uv2 refined, the midpoints (K, 3) and the residual |S1 - S2| (K,).
    """
    x = np.concatenate([uv1, uv2], axis=1).astype(float)
    free = np.ones_like(x, bool) if free is None else free
    (a1, b1), (c1, d1) = s1.domain
    (a2, b2), (c2, d2) = s2.domain
    lo = np.array([a1, c1, a2, c2])
    hi = np.array([b1, d1, b2, d2])
    for _ in range(iters):
        g1 = s1.derivatives(x[:, 0], x[:, 1], 1)
        g2 = s2.derivatives(x[:, 2], x[:, 3], 1)
        f = g1[(0, 0)] - g2[(0, 0)]
        jac = np.stack([g1[(1, 0)], g1[(0, 1)], -g2[(1, 0)], -g2[(0, 1)]], axis=2)
        x = np.clip(x + _newton_solve(jac, f, free), lo, hi)
    p1 = s1.evaluate(x[:, 0], x[:, 1]).reshape(-1, 3)
    p2 = s2.evaluate(x[:, 2], x[:, 3]).reshape(-1, 3)
    return x[:, :2], x[:, 2:], 0.5 * (p1 + p2), np.linalg.norm(p1 - p2, axis=1)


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
    for _ in range(iters):
        jtj = np.einsum("kiq,kir->kqr", jac, jac)
        g = np.einsum("kiq,ki->kq", jac, f)
        damp = lam[:, None, None] * (
            np.einsum("kqq->kq", jtj)[:, :, None] * np.eye(4) + 1e-12 * np.eye(4)
        )
        step = np.linalg.solve(jtj + damp, -g[..., None])[..., 0]
        xn = np.clip(x + step, lo, hi)
        fn, jn = fj(xn)
        en = np.linalg.norm(fn, axis=1)
        better = en < err
        x = np.where(better[:, None], xn, x)
        f = np.where(better[:, None], fn, f)
        jac = np.where(better[:, None, None], jn, jac)
        err = np.where(better, en, err)
        lam = np.clip(np.where(better, lam * 0.3, lam * 10), 1e-15, 1e8)
    n1 = s1.normal(x[:, 0], x[:, 1]).reshape(-1, 3)
    n2 = s2.normal(x[:, 2], x[:, 3]).reshape(-1, 3)
    sin = np.linalg.norm(np.cross(n1, n2), axis=1)
    p = 0.5 * (
        s1.evaluate(x[:, 0], x[:, 1]).reshape(-1, 3) + s2.evaluate(x[:, 2], x[:, 3]).reshape(-1, 3)
    )
    return x[:, :2], x[:, 2:], p, err, sin


def _cluster_points(p: np.ndarray, radius: float) -> np.ndarray:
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


def _on_border(keys: np.ndarray, grid1: tuple[int, int], grid2: tuple[int, int] | None):
    """(K, 4) bool: which of (u1, v1, u2, v2) sit on their surface's border."""
    g = [2 * grid1[0], 2 * grid1[1]] + ([2 * grid2[0], 2 * grid2[1]] if grid2 else [])
    # keys: (x, y) for a section; (x1, y1, z1, x2, y2, z2) for two surfaces.
    cols = [0, 1, 3, 4] if keys.shape[1] == 6 else [0, 1]
    out = np.zeros((len(keys), 4), bool)
    for c, col in enumerate(cols):
        out[:, c] = (keys[:, col] == 0) | (keys[:, col] == g[c])
    return out


def _join_dangling(chains, closed, pos, border_end, radius, on_border: bool = False):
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


def _build_curves(chains, closed, pos, uv1, uv2, ok, min_extent, seam_tol, touching=None):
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
        keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > seam_tol]
        seq, pts = seq[keep], pts[keep]
        if len(seq) > 2 and np.linalg.norm(pts[0] - pts[-1]) <= seam_tol:
            # Both ends at the same place: a loop across a closed surface's seam (or a
            # cycle that revisits its first node); drop the repeated point.
            seq, is_closed = seq[:-1], True
        curves.append(
            IntersectionCurve(
                _ro(pos[seq]),
                _ro(uv1[seq]),
                None if uv2 is None else _ro(uv2[seq]),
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
    diag = _diag(s1, s2)
    check_size(tol, diag)
    eps = _flatness(tol, diag, flatness)
    stats: dict[str, int] = {}
    st1, st2 = surface_stack(s1, eps), surface_stack(s2, eps)
    stats["depth1"], stats["depth2"] = st1.depth, st2.depth
    leaves1, leaves2, pairs = _subdivide_pairs(st1, st2, eps + tol, stats)
    seg, crossing = (
        _leaf_segments(leaves1, leaves2, pairs, 1e-9 * diag)
        if len(pairs)
        else ({"keep": False}, None)
    )
    curves: list[IntersectionCurve] = []
    tangent_idx: list[int] = []
    pos = uv1 = uv2 = None
    if seg["keep"] is True:
        keys = seg["keys"]
        chains, closed, uniq, _ = _chains(keys)
        n_nodes = len(uniq)
        # Start values per node: average over the segment ends that map to it.
        _, node = np.unique(keys.reshape(-1, keys.shape[-1]), axis=0, return_inverse=True)
        node = node.ravel()
        cnt = np.bincount(node, minlength=n_nodes)[:, None]

        def avg(x: np.ndarray) -> np.ndarray:
            out = np.zeros((n_nodes, x.shape[-1]))
            np.add.at(out, node, x.reshape(-1, x.shape[-1]))
            return out / cnt

        uv1, uv2 = avg(seg["p1"]), avg(seg["p2"])
        border = _on_border(uniq, st1.grid, st2.grid)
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
        chains, closed, joins = _join_dangling(chains, closed, pos, border_end, 4 * eps)
        chains, closed, seams = _join_dangling(chains, closed, pos, border_end, 10 * tol, True)
        stats["fallback_joins"], stats["seam_joins"] = joins, seams
        stats["odd_events"] = seg["odd"]
        # Nodes where the normals are (nearly) parallel: a chain made only of those is
        # the smeared-out image of a touching point, not a curve.
        nrm1 = s1.normal(uv1[:, 0], uv1[:, 1]).reshape(-1, 3)
        nrm2 = s2.normal(uv2[:, 0], uv2[:, 1]).reshape(-1, 3)
        touching = np.linalg.norm(np.cross(nrm1, nrm2), axis=1) < 1e-3
        curves, tangent_idx = _build_curves(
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
    reps = _cluster_points(tp, max(10 * tol, 1e-3 * eps))
    stats["curves"] = len(curves)
    del crossing
    return SurfaceIntersection(
        tuple(curves),
        _ro(tp[reps].reshape(-1, 3)),
        _ro(tuv1[reps].reshape(-1, 2)),
        _ro(tuv2[reps].reshape(-1, 2)),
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
        c = stack.cartesian()[idx]
        nrm = np.cross(c[:, -1, -1] - c[:, 0, 0], c[:, 0, -1] - c[:, -1, 0])
        return nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)

    n1 = leaf_normals(l1, pairs[cand, 0])
    n2 = leaf_normals(l2, pairs[cand, 1])
    cand = cand[np.linalg.norm(np.cross(n1, n2), axis=1) < 0.2]
    if cand.size == 0:
        return empty
    # Neighbouring candidates lead to the same contact: keep one per 4 x 4 block of cells.
    all_cand = cand
    block = np.concatenate([l1.cell[pairs[cand, 0]] // 4, l2.cell[pairs[cand, 1]] // 4], 1)
    _, first, block_id = np.unique(block, axis=0, return_index=True, return_inverse=True)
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


# ------------------------------------------------------------------------ surface / plane


def _plane_frame(origin, normal) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(origin, dtype=float).reshape(-1)
    n = np.asarray(normal, dtype=float).reshape(-1)
    if (
        o.shape != (3,)
        or n.shape != (3,)
        or not (np.all(np.isfinite(o)) and np.all(np.isfinite(n)))
    ):
        raise GeometryError(f"plane needs a finite 3D origin and normal, got {o} and {n}")
    ln = np.linalg.norm(n)
    if ln == 0:
        raise GeometryError("plane normal must not be the zero vector")
    return o, n / ln


def intersect_surface_plane(
    surface: BSplineSurface,
    origin,
    normal,
    tol: float = 1e-6,
    flatness: float | None = None,
) -> SurfaceIntersection:
    """Section of a B-spline surface by the plane through ``origin`` with ``normal`` (11.8).

    Algorithm 11.8.1: the plane becomes z = 0 (signed distances of the control points);
    the box test becomes "control values of both signs"; only the surface is subdivided.
    At the leaves the zero line is found on the cell edges from the signed distances of
    the grid points (one value per grid point, shared by the cells around it, so adjacent
    cells always agree), keyed by the integer representation of 11.7; every point is then
    moved onto the true section by Newton steps on n . (S(u, v) - origin) = 0.

    Returns:
        A :class:`SurfaceIntersection` whose curves have params2 None.
    """
    tol = check_tolerance(tol)
    o, n = _plane_frame(origin, normal)
    if not isinstance(surface, BSplineSurface):
        raise GeometryError("intersect_surface_plane needs a BSplineSurface")
    diag = _diag(surface)
    check_size(tol, diag)
    eps = _flatness(tol, diag, flatness)
    st = surface_stack(surface, eps)
    stats: dict[str, int] = {"depth1": st.depth}
    pad = tol
    for level in range(st.depth + 1):
        z = (st.cartesian() - o) @ n
        zf = z.reshape(len(z), -1)
        keep = (zf.min(1) <= pad) & (zf.max(1) >= -pad)
        st = PatchStack(st.ctrl[keep], st.box[keep], st.cell[keep], st.size, st.depth, st.grid)
        stats["patches_tested"] = stats.get("patches_tested", 0) + int(keep.size)
        if level == st.depth or len(st.ctrl) == 0:
            break
        if len(st.ctrl) * 4 > MAX_PAIRS:
            raise BudgetError(
                f"section needs more than {MAX_PAIRS} patches: the surface lies in the plane "
                "over a large region; use a larger tol"
            )
        st = st.split(np.arange(len(st.ctrl)))
    empty3, empty2 = np.zeros((0, 3)), np.zeros((0, 2))
    if len(st.ctrl) == 0:
        return SurfaceIntersection((), _ro(empty3), _ro(empty2), None, (), "subdivision", stats)
    # Leaves lying in the plane (every control point within tol): an overlap, not curves.
    in_plane = np.abs((st.cartesian() - o) @ n).reshape(len(st.ctrl), -1).max(1) <= tol
    overlaps = tuple((tuple(float(x) for x in b), None) for b in st.box[in_plane])
    stats["overlap_cells"] = int(in_plane.sum())
    st = PatchStack(
        st.ctrl[~in_plane], st.box[~in_plane], st.cell[~in_plane], st.size, st.depth, st.grid
    )
    if len(st.ctrl) == 0:
        return SurfaceIntersection(
            (), _ro(empty3), _ro(empty2), None, overlaps, "subdivision", stats
        )
    cart = st.cartesian()
    corners = np.stack([cart[:, 0, 0], cart[:, -1, 0], cart[:, -1, -1], cart[:, 0, -1]], 1)
    ci, cj = st.cell[:, 0], st.cell[:, 1]
    vkeys = np.stack(
        [
            np.stack([ci, cj], 1),
            np.stack([ci + 1, cj], 1),
            np.stack([ci + 1, cj + 1], 1),
            np.stack([ci, cj + 1], 1),
        ],
        1,
    )
    # One signed distance per grid point (first occurrence wins): neighbours agree exactly.
    uniq, first, inv = np.unique(
        vkeys.reshape(-1, 2), axis=0, return_index=True, return_inverse=True
    )
    zc = ((corners.reshape(-1, 3) - o) @ n)[first][inv.ravel()].reshape(-1, 4)
    box = st.box
    uvc = np.stack([box[:, [0, 2]], box[:, [1, 2]], box[:, [1, 3]], box[:, [0, 3]]], 1)
    sign = zc >= 0  # zero counts as positive: a consistent symbolic perturbation
    # Edge e joins corner e and e+1 (0: v = v0, 1: u = u1, 2: v = v1, 3: u = u0).
    a_idx, b_idx = np.arange(4), (np.arange(4) + 1) % 4
    cross = sign[:, a_idx] != sign[:, b_idx]
    za, zb = zc[:, a_idx], zc[:, b_idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(cross, za / (za - zb), 0.0)
    euv = uvc[:, a_idx] + lam[..., None] * (uvc[:, b_idx] - uvc[:, a_idx])
    ekey = np.stack(
        [
            np.stack([2 * ci + 1, 2 * cj], 1),
            np.stack([2 * ci + 2, 2 * cj + 1], 1),
            np.stack([2 * ci + 1, 2 * cj + 2], 1),
            np.stack([2 * ci, 2 * cj + 1], 1),
        ],
        1,
    )
    ncross = cross.sum(1)
    segs_a, segs_b = [], []
    two = np.flatnonzero(ncross == 2)
    if two.size:
        e_sorted = np.argsort(~cross[two], axis=1, kind="stable")[:, :2]
        segs_a.append(np.stack([two, e_sorted[:, 0]], 1))
        segs_b.append(np.stack([two, e_sorted[:, 1]], 1))
    four = np.flatnonzero(ncross == 4)
    if four.size:  # saddle: pair the crossings by the sign at the cell centre
        mid = eval_bezier_patches(st.ctrl[four], np.full(four.size, 0.5), np.full(four.size, 0.5))
        zmid = (mid[:, :3] / mid[:, 3:] - o) @ n
        same = (zmid >= 0) == sign[four, 0]
        first_pair = np.where(same[:, None], [[0, 1]], [[3, 0]])
        second_pair = np.where(same[:, None], [[2, 3]], [[1, 2]])
        for pr in (first_pair, second_pair):
            segs_a.append(np.stack([four, pr[:, 0]], 1))
            segs_b.append(np.stack([four, pr[:, 1]], 1))
    if not segs_a:
        curves: list[IntersectionCurve] = []
        pos = uv = None
        tangent_idx: list[int] = []
    else:
        sa, sb = np.concatenate(segs_a), np.concatenate(segs_b)
        keys = np.stack([ekey[sa[:, 0], sa[:, 1]], ekey[sb[:, 0], sb[:, 1]]], 1)
        chains, closed, uniq_nodes, _ = _chains(keys)
        _, node = np.unique(keys.reshape(-1, 2), axis=0, return_inverse=True)
        node = node.ravel()
        start_uv = np.zeros((len(uniq_nodes), 2))
        start_uv[node] = np.stack([euv[sa[:, 0], sa[:, 1]], euv[sb[:, 0], sb[:, 1]]], 1).reshape(
            -1, 2
        )
        border = _on_border(uniq_nodes, st.grid, None)[:, :2]
        uv, pos, resid = _refine_plane(surface, start_uv, ~border, o, n)
        ok = resid <= tol
        stats["nodes"], stats["nodes_rejected"] = len(uniq_nodes), int((~ok).sum())
        if (~ok).any():
            warnings.warn(
                f"section: {int((~ok).sum())} points did not converge to within tol = {tol}",
                CgdslWarning,
                stacklevel=2,
            )
        valid_chains = [c[ok[c]] for c in chains]
        chains = [c for c in valid_chains if len(c)]
        closed = [cl for c, cl in zip(valid_chains, closed) if len(c)]

        def border_end(k: int) -> bool:
            return bool(border[k].any())

        chains, closed, seams = _join_dangling(chains, closed, pos, border_end, 10 * tol, True)
        stats["seam_joins"] = seams
        curves, tangent_idx = _build_curves(chains, closed, pos, uv, None, ok, 10 * tol, 4 * tol)
    # Tangential contact: a critical point of the height n.(S - o) with |height| <= tol.
    crossed = ncross > 0
    cand = np.flatnonzero(~crossed)
    tp, tuv = np.zeros((0, 3)), np.zeros((0, 2))
    if cand.size:
        c_uv = np.stack([(box[cand, 0] + box[cand, 1]) / 2, (box[cand, 2] + box[cand, 3]) / 2], 1)
        t_uv, t_p, t_h, t_g = _plane_critical(surface, c_uv, o, n)
        hit = (np.abs(t_h) <= tol) & (t_g <= 1e-6 * max(diag, 1.0))
        tp, tuv = t_p[hit], t_uv[hit]
    if tangent_idx:
        tp, tuv = np.vstack([tp, pos[tangent_idx]]), np.vstack([tuv, uv[tangent_idx]])
    reps = _cluster_points(tp, max(10 * tol, 1e-3 * eps))
    stats["curves"] = len(curves)
    return SurfaceIntersection(
        tuple(curves),
        _ro(tp[reps].reshape(-1, 3)),
        _ro(tuv[reps].reshape(-1, 2)),
        None,
        overlaps,
        "subdivision",
        stats,
    )


def _refine_plane(surface, uv, free, o, n, iters: int = 12):
    (a, b), (c, d) = surface.domain
    lo, hi = np.array([a, c]), np.array([b, d])
    uv = uv.astype(float)
    for _ in range(iters):
        g = surface.derivatives(uv[:, 0], uv[:, 1], 1)
        h = (g[(0, 0)] - o) @ n
        jac = np.stack([g[(1, 0)] @ n, g[(0, 1)] @ n], 1)[:, None, :]
        step = _newton_solve(jac, h[:, None], free)
        uv = np.clip(uv + step, lo, hi)
    p = surface.evaluate(uv[:, 0], uv[:, 1]).reshape(-1, 3)
    return uv, p, np.abs((p - o) @ n)


def _plane_critical(surface, uv, o, n, iters: int = 30):
    """Newton on grad of h = n.(S - o): critical points (touching points of the plane)."""
    (a, b), (c, d) = surface.domain
    lo, hi = np.array([a, c]), np.array([b, d])
    uv = uv.astype(float)
    for _ in range(iters):
        g = surface.derivatives(uv[:, 0], uv[:, 1], 2)
        grad = np.stack([g[(1, 0)] @ n, g[(0, 1)] @ n], 1)
        hess = np.stack(
            [
                np.stack([g[(2, 0)] @ n, g[(1, 1)] @ n], 1),
                np.stack([g[(1, 1)] @ n, g[(0, 2)] @ n], 1),
            ],
            1,
        )
        det = np.linalg.det(hess)
        safe = np.abs(det) > 1e-300
        step = np.zeros_like(uv)
        step[safe] = -np.linalg.solve(hess[safe], grad[safe][..., None])[..., 0]
        uv = np.clip(uv + step, lo, hi)
    g = surface.derivatives(uv[:, 0], uv[:, 1], 1)
    grad = np.linalg.norm(np.stack([g[(1, 0)] @ n, g[(0, 1)] @ n], 1), axis=1)
    return uv, g[(0, 0)], (g[(0, 0)] - o) @ n, grad


METHODS = ("subdivision", "affine-frame", "difference")


def intersect_surfaces(
    s1: BSplineSurface,
    s2: BSplineSurface,
    tol: float = 1e-6,
    method: str = "subdivision",
    flatness: float | None = None,
) -> SurfaceIntersection:
    """Intersection curves of two B-spline surfaces.

    Args:
        s1, s2: 3D B-spline surfaces (polynomial or rational).
        tol: every returned point is within tol of both surfaces.
        method: "subdivision" (algorithm 11.7.1), "affine-frame" (11.11 with the loop
            detection of 11.12) or "difference" (the difference-matrix tracer of 11.10).
        flatness: leaf flatness of the subdivision / seed search (default
            max(tol, 0.002 * size)).
    """
    if not isinstance(s1, BSplineSurface) or not isinstance(s2, BSplineSurface):
        raise GeometryError("intersect_surfaces needs two BSplineSurface values")
    for k, s in enumerate((s1, s2), 1):
        if s.dim != 3:
            raise GeometryError(f"surface {k} is {s.dim}D; intersection needs 3D surfaces")
    check_tolerance(tol)
    if method == "subdivision":
        res = intersect_surfaces_subdivision(s1, s2, tol, flatness)
    elif method == "affine-frame":
        from cgdsl.kernel.intersect_march import intersect_surfaces_marching

        res = intersect_surfaces_marching(s1, s2, tol, flatness)
    elif method == "difference":
        from cgdsl.kernel.intersect_difference import intersect_surfaces_difference

        res = intersect_surfaces_difference(s1, s2, tol, flatness)
    else:
        raise ParameterError(f"unknown intersection method {method!r}; choose one of {METHODS}")
    return _with_tangent_points_on_curves(s1, s2, res, tol)


# Normals parallel within this angle (radians) at a point of both surfaces: a tangent point.
TANGENT_SIN = 1e-6


def _tangent_refine(s1, s2, uv1, uv2, iters: int = 30):
    """Levenberg-Marquardt on [S1 - S2, n1 x n2] (5 independent residuals, 4 unknowns).

    Converges to zero residual only where the surfaces meet *and* are tangent; at an
    ordinary crossing the normal term keeps the residual away from zero. The Jacobian
    is taken by central differences (the residual needs normals, i.e. first derivatives).
    """
    x = np.concatenate([uv1, uv2], axis=1).astype(float)
    (a1, b1), (c1, d1) = s1.domain
    (a2, b2), (c2, d2) = s2.domain
    lo, hi = np.array([a1, c1, a2, c2]), np.array([b1, d1, b2, d2])
    h = 1e-7 * (hi - lo)

    def point_normal(s, u, v):
        d = s.derivatives(u, v, 1)  # one evaluation gives the point and the normal
        n = np.cross(d[(1, 0)], d[(0, 1)])
        ln = np.linalg.norm(n, axis=1, keepdims=True)
        return d[(0, 0)], np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)

    def res(x):
        xc = np.clip(x, lo, hi)
        p1, n1 = point_normal(s1, xc[:, 0], xc[:, 1])
        p2, n2 = point_normal(s2, xc[:, 2], xc[:, 3])
        return np.concatenate([p1 - p2, np.cross(n1, n2)], axis=1)

    f = res(x)
    err = np.linalg.norm(f, axis=1)
    lam = np.full(len(x), 1e-6)
    # Candidates drop out once settled: the residual has stopped falling (an ordinary
    # crossing, where |n1 x n2| keeps it above zero, or a converged tangent point), or
    # the damping has saturated. Most candidates on transversal curves settle in a few
    # steps; iterating all of them 30 times cost 0.7 s of a 1 s intersection.
    active = np.ones(len(x), dtype=bool)
    e = np.eye(4) * h
    for _ in range(iters):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        xa, fa = x[idx], f[idx]
        # All eight offset points in one evaluation: the per-call cost of the B-spline
        # evaluator dominates for the few candidates of a typical curve.
        k = len(idx)
        fd = res(np.concatenate([xa + e[q] * sgn for q in range(4) for sgn in (1, -1)]))
        fd = fd.reshape(4, 2, k, -1)
        jac = np.stack([(fd[q, 0] - fd[q, 1]) / (2 * h[q]) for q in range(4)], axis=2)
        jtj = np.einsum("kiq,kir->kqr", jac, jac)
        g = np.einsum("kiq,ki->kq", jac, fa)
        diag = np.einsum("kqq->kq", jtj)[:, :, None] * np.eye(4)
        damp = lam[idx, None, None] * (diag + 1e-12 * np.eye(4))
        xn = np.clip(xa + np.linalg.solve(jtj + damp, -g[..., None])[..., 0], lo, hi)
        fn = res(xn)
        en = np.linalg.norm(fn, axis=1)
        better = en < err[idx]
        gain = err[idx] - en
        x[idx] = np.where(better[:, None], xn, xa)
        f[idx] = np.where(better[:, None], fn, fa)
        settled = (better & (gain <= 1e-9 * err[idx])) | (err[idx] == 0.0)
        err[idx] = np.minimum(en, err[idx])
        lam[idx] = np.clip(np.where(better, lam[idx] * 0.3, lam[idx] * 10), 1e-15, 1e8)
        active[idx] = ~(settled | (lam[idx] >= 1e8))
    dist = np.linalg.norm(f[:, :3], axis=1)
    sin = np.linalg.norm(f[:, 3:], axis=1)
    p1 = s1.evaluate(x[:, 0], x[:, 1]).reshape(-1, 3)
    p2 = s2.evaluate(x[:, 2], x[:, 3]).reshape(-1, 3)
    return x[:, :2], x[:, 2:], 0.5 * (p1 + p2), dist, sin


def _with_tangent_points_on_curves(s1, s2, res: SurfaceIntersection, tol: float):
    """Add the tangent points that lie *on* intersection curves, and merge duplicates.

    Where two intersection branches cross (the Steinmetz ellipses at (0, +-1, 0)) the
    surfaces are tangent: a singular point of the intersection, reported in
    ``tangent_points`` as well as lying on the curves, whatever the method. Candidates
    are the local minima of |n1 x n2| along each curve; each is refined on
    [S1 - S2, n1 x n2] and kept if both vanish (distance <= tol, normals parallel within
    TANGENT_SIN). Points within sqrt(tol * size) of each other are one contact (a
    tangent point is only located to about sqrt(tol * curvature radius) along the
    contact, so the tracers' sub-patch runs find the same point several times).
    """
    if res.tangent_params2 is None:
        return res
    c1, c2 = [np.zeros((0, 2))], [np.zeros((0, 2))]
    for c in res.curves:
        if c.params2 is None or len(c.points) < 3:
            continue
        n1 = s1.normal(c.params1[:, 0], c.params1[:, 1]).reshape(-1, 3)
        n2 = s2.normal(c.params2[:, 0], c.params2[:, 1]).reshape(-1, 3)
        sin = np.linalg.norm(np.cross(n1, n2), axis=1)
        if c.closed:
            prev, nxt = np.roll(sin, 1), np.roll(sin, -1)
        else:
            prev, nxt = np.r_[np.inf, sin[:-1]], np.r_[sin[1:], np.inf]
        cand = np.flatnonzero((sin <= prev) & (sin <= nxt) & (sin < 0.2))
        c1.append(c.params1[cand])
        c2.append(c.params2[cand])
    uv1, uv2 = np.concatenate(c1), np.concatenate(c2)
    if len(uv1) == 0 and len(res.tangent_points) <= 1:
        return res
    m1, m2, mp, dist, sin = _tangent_refine(s1, s2, uv1, uv2)
    ok = (dist <= tol) & (sin <= TANGENT_SIN)
    # Points the method itself reported stay (a touching point need not be a crossing).
    pts = np.vstack([np.reshape(res.tangent_points, (-1, 3)), mp[ok]])
    par1 = np.vstack([np.reshape(res.tangent_params1, (-1, 2)), m1[ok]])
    par2 = np.vstack([np.reshape(res.tangent_params2, (-1, 2)), m2[ok]])
    reps = _cluster_points(pts, float(np.sqrt(tol * _diag(s1, s2))))
    if len(reps) == len(res.tangent_points):
        return res
    stats = dict(res.stats)
    stats["tangent_points"] = len(reps)
    return SurfaceIntersection(
        res.curves,
        _ro(pts[reps]),
        _ro(par1[reps]),
        _ro(par2[reps]),
        res.overlaps,
        res.method,
        stats,
    )


def _frame_step(s: BSplineSurface, uv: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Parameter steps (du, dv) with S_u du + S_v dv closest to the 3D steps d."""
    g = s.derivatives(uv[:, 0], uv[:, 1], 1)
    jac = np.stack([g[(1, 0)], g[(0, 1)]], axis=2)  # (k, 3, 2)
    jtj = np.einsum("kiq,kir->kqr", jac, jac) + 1e-300 * np.eye(2)
    return np.linalg.solve(jtj, np.einsum("kiq,ki->kq", jac, d)[..., None])[..., 0]


def _clip_domain(s: BSplineSurface, uv: np.ndarray) -> np.ndarray:
    (a, b), (c, d) = s.domain
    return np.clip(uv, [a, c], [b, d])


def densify(
    result: SurfaceIntersection,
    s1: BSplineSurface,
    s2: BSplineSurface | None,
    sag: float,
    tol: float,
    plane: tuple[np.ndarray, np.ndarray] | None = None,
    max_rounds: int = 10,
) -> SurfaceIntersection:
    """Insert true curve points until every chord is within ``sag`` of the curve.

    The midpoint (in parameters) of every chord is moved onto the intersection (Newton
    steps, as for the vertices); where it lies farther than ``sag`` from the chord it is
    inserted and both halves are checked again. For drawings and CNC contours, whose
    accuracy is that of the chords, not only of the vertices.

    Args:
        result: an intersection result of s1 with s2 (or with ``plane`` = (origin, normal)).
        sag: largest allowed chord-to-curve distance (> 0).
        tol: inserted points are within tol of both surfaces, like the others.
    """
    sag = check_tolerance(sag, "sag")
    tol = check_tolerance(tol)
    curves = []
    for c in result.curves:
        pts, uv1 = np.array(c.points), np.array(c.params1)
        uv2 = None if c.params2 is None else np.array(c.params2)
        for _ in range(max_rounds):
            nxt = np.r_[np.arange(1, len(pts)), 0] if c.closed else np.arange(1, len(pts))
            cur = np.arange(len(nxt))
            a, b = pts[cur], pts[nxt]
            # Start values from the chord midpoint mapped through the tangent frame at the
            # chord's first vertex (not the parameter midpoint, which is wrong across the
            # seam of a closed surface).
            m1 = _clip_domain(s1, uv1[cur] + _frame_step(s1, uv1[cur], 0.5 * (b - a)))
            if plane is not None:
                m1, mp, res = _refine_plane(s1, m1, np.ones_like(m1, bool), *plane)
                m2 = None
            else:
                m2 = _clip_domain(s2, uv2[cur] + _frame_step(s2, uv2[cur], 0.5 * (b - a)))
                m1, m2, mp, res = refine_pairs(s1, s2, m1, m2)
            ab = b - a
            den = np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-300)
            t = np.clip(np.einsum("kd,kd->k", mp - a, ab) / den, 0, 1)
            dev = np.linalg.norm(mp - a - t[:, None] * ab, axis=1)
            # only points that converged next to their chord are inserted
            near = np.linalg.norm(mp - 0.5 * (a + b), axis=1) <= np.sqrt(den)
            far = (dev > sag) & near & (res <= tol)
            if not far.any():
                break
            if len(pts) + int(far.sum()) > 10_000_000:
                raise BudgetError(f"densify: sag {sag} needs more than 10,000,000 points")
            # insert midpoints after their chord's first vertex
            order = np.argsort(np.r_[np.arange(len(pts)), cur[far] + 0.5], kind="stable")
            pts = np.vstack([pts, mp[far]])[order]
            uv1 = np.vstack([uv1, m1[far]])[order]
            if uv2 is not None:
                uv2 = np.vstack([uv2, m2[far]])[order]
        curves.append(
            IntersectionCurve(_ro(pts), _ro(uv1), None if uv2 is None else _ro(uv2), c.closed)
        )
    return SurfaceIntersection(
        tuple(curves),
        result.tangent_points,
        result.tangent_params1,
        result.tangent_params2,
        result.overlaps,
        result.method,
        result.stats,
    )
