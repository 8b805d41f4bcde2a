"""Difference-matrix tracing intersection of B-spline surfaces (seed 11.10).

Each Bezier piece of each surface is divided uniformly into k x k cells (k = 2^l with l
the a-priori depth of (11.4.4), so every cell is flat within eps). A piece's difference
matrix at the origin is D = H1 P H2^T (11.10.13), H1 = (Delta^i B_j^m(0)) with step
1/k; the difference matrix of a neighbouring cell follows by E shifts
D_{i+d, j+e} = E^d D_ij (E^e)^T (11.10.10/11.10.20), E being (m+1) x (m+1) upper
bidiagonal (KERNEL.md: with that size (11.10.11) is right), and the four corners of a cell
are read off its matrix by (11.10.9). Only cells the curve passes through are ever formed.

Tracing (algorithm 11.10.1): from a seed point B (the seeds of the affine-frame tracer:
boundary points of loop-free patch pairs, so closed loops are not missed, 11.12), the
cells of both surfaces that contain B are located; the candidate cell pairs "HXP" are
all pairs of cells that contain B (1, 2 or 4 per surface, depending on whether B is
inside a cell, on an edge or at a grid point); each candidate pair's related
quadrilaterals (11.3.3) are intersected and the segment that starts at B and leads away
from the last step is followed to its other end C; C replaces B. A trace stops at a
surface border or back at its start. The vertices are finally moved onto the true
intersection by Newton steps, so every returned point is within tol of both surfaces.

Pure numpy; no lark, trimesh, OCP, no I/O.
"""

from __future__ import annotations

from math import comb

import numpy as np

from cgdsl.kernel.arrays import read_only
from cgdsl.kernel.bspline.flatness import (
    rational_surface_depth,
    related_quadrilateral,
    surface_depth,
)
from cgdsl.kernel.bspline.splines import BSplineSurface
from cgdsl.kernel.intersection.curve_curve import (
    IntersectionCurve,
    SurfaceIntersection,
    check_tolerance,
)
from cgdsl.kernel.intersection.marching import (
    delegate_to_subdivision,
    finish_traced,
    join_polylines,
    midpoints,
    near_polyline,
    refine_seeds,
    seed_candidates,
)
from cgdsl.kernel.intersection.patch_pairs import bounding_diagonal, leaf_flatness, refine_pairs

__all__ = ["DifferenceGrid", "shift_matrix", "difference_operator", "intersect_surfaces_difference"]

# A trace never visits more cell pairs than this (a runaway guard).
MAX_TRACE_CELLS = 1_000_000
_EDGE_EPS = 1e-9


def shift_matrix(size: int) -> np.ndarray:
    """E of (11.10.11): ones on the diagonal and the superdiagonal, (size x size)."""
    return np.eye(size) + np.eye(size, k=1)


def difference_operator(degree: int, steps: int) -> np.ndarray:
    """H = (Delta^i B_j^n(0)) with step 1/steps, (n+1) x (n+1) (11.10.14)."""
    n = degree
    h = np.zeros((n + 1, n + 1))
    x = np.arange(n + 1) / steps  # 0, du, 2 du, ...
    for j in range(n + 1):
        vals = comb(n, j) * x**j * (1 - x) ** (n - j)  # B_j^n at u = r du
        for i in range(n + 1):
            # i-th forward difference at 0: sum_r (-1)^(i-r) C(i, r) f(r du)
            h[i, j] = sum((-1) ** (i - r) * comb(i, r) * vals[r] for r in range(i + 1))
    return h


class DifferenceGrid:
    """The cells of one B-spline surface: pieces x (k x k), corners by difference matrices.

    Attributes:
        pieces: (ku, kv, m+1, n+1, 4) homogeneous Bezier nets.
        u_int, v_int: piece parameter intervals.
        k: cells per piece side.
        d0: (ku, kv, m+1, n+1, 4) difference matrices at each piece's origin.
    """

    def __init__(self, surface: BSplineSurface, eps: float) -> None:
        bz = surface.bezier_patches()
        self.pieces = np.array(bz.control)
        self.u_int, self.v_int = np.array(bz.u_intervals), np.array(bz.v_intervals)
        ku, kv, m1, n1, _ = self.pieces.shape
        flat = self.pieces.reshape(ku * kv, m1, n1, 4)
        pts = flat[..., :3] / flat[..., 3:]
        if surface.rational:
            depth = int(rational_surface_depth(pts, flat[..., 3], eps).max())
        else:
            depth = int(surface_depth(pts, eps).max())
        self.depth = depth
        self.k = 2**depth
        h1 = difference_operator(m1 - 1, self.k)
        h2 = difference_operator(n1 - 1, self.k)
        self.d0 = np.einsum("ia,uvabd,jb->uvijd", h1, self.pieces, h2)
        self.eu, self.ev = shift_matrix(m1), shift_matrix(n1)
        self.eu_inv, self.ev_inv = np.linalg.inv(self.eu), np.linalg.inv(self.ev)
        self.grid = (ku * self.k, kv * self.k)
        self._cache: dict[tuple[int, int], np.ndarray] = {}

    def cell_matrix(self, ci: int, cj: int) -> np.ndarray:
        """Difference matrix of global cell (ci, cj), by E shifts from a cached neighbour."""
        key = (ci, cj)
        got = self._cache.get(key)
        if got is not None:
            return got
        pu, i = divmod(ci, self.k)
        pv, j = divmod(cj, self.k)
        # (11.10.20): from a cached neighbour in the same piece when there is one.
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nb = self._cache.get((ci - di, cj - dj))
            if nb is not None and (ci - di) // self.k == pu and (cj - dj) // self.k == pv:
                eu = self.eu if di == 1 else self.eu_inv if di == -1 else np.eye(len(self.eu))
                ev = self.ev if dj == 1 else self.ev_inv if dj == -1 else np.eye(len(self.ev))
                d = np.einsum("ia,abd,jb->ijd", eu, nb, ev)
                break
        else:  # (11.10.10) from the piece origin: E^i D (E^j)^T
            eu_i = np.linalg.matrix_power(self.eu, i)
            ev_j = np.linalg.matrix_power(self.ev, j)
            d = np.einsum("ia,abd,jb->ijd", eu_i, self.d0[pu, pv], ev_j)
        self._cache[key] = d
        return d

    def corners(self, ci: int, cj: int) -> np.ndarray:
        """(11.10.9): the 4 corners (u0v0, u1v0, u1v1, u0v1) of a cell, Cartesian (4, 3)."""
        d = self.cell_matrix(ci, cj)
        h = np.stack(
            [d[0, 0], d[0, 0] + d[1, 0], d[0, 0] + d[1, 0] + d[0, 1] + d[1, 1], d[0, 0] + d[0, 1]]
        )
        return h[:, :3] / h[:, 3:]

    def cell_box(self, ci: int, cj: int) -> tuple[float, float, float, float]:
        pu, i = divmod(ci, self.k)
        pv, j = divmod(cj, self.k)
        (a, b), (c, d) = self.u_int[pu], self.v_int[pv]
        du, dv = (b - a) / self.k, (d - c) / self.k
        return a + i * du, a + (i + 1) * du, c + j * dv, c + (j + 1) * dv

    def locate(self, uv: np.ndarray) -> tuple[int, int]:
        """The global cell containing parameters uv."""
        pu = int(np.clip(np.searchsorted(self.u_int[:, 1], uv[0]), 0, len(self.u_int) - 1))
        pv = int(np.clip(np.searchsorted(self.v_int[:, 1], uv[1]), 0, len(self.v_int) - 1))
        (a, b), (c, d) = self.u_int[pu], self.v_int[pv]
        i = int(np.clip(np.floor((uv[0] - a) / (b - a) * self.k), 0, self.k - 1))
        j = int(np.clip(np.floor((uv[1] - c) / (d - c) * self.k), 0, self.k - 1))
        return pu * self.k + i, pv * self.k + j

    def frame(self, ci: int, cj: int):
        """Related quadrilateral of a cell: origin A', e (u edge), f (v edge)."""
        a, b, c, d = self.corners(ci, cj)
        a2, b2, _, d2 = related_quadrilateral(a, b, c, d)
        return a2, b2 - a2, d2 - a2

    def inside(self, ci: int, cj: int) -> bool:
        return 0 <= ci < self.grid[0] and 0 <= cj < self.grid[1]


def _clip(f1, f2):
    """Segment of two parallelograms: (x_lo, x_hi, coords_lo (4,), coords_hi (4,)) or None."""
    (o1, e1, g1), (o2, e2, g2) = f1, f2
    n1, n2 = np.cross(e1, g1), np.cross(e2, g2)
    t = np.cross(n1, n2)
    if np.linalg.norm(t) <= 1e-12 * np.linalg.norm(n1) * np.linalg.norm(n2):
        return None
    m = np.stack([n1, n2, t])
    x0 = np.linalg.solve(m, np.array([n1 @ o1, n2 @ o2, t @ o1]))
    c0, ct = [], []
    for o, e, g, n in ((o1, e1, g1, n1), (o2, e2, g2, n2)):
        nn = n @ n
        ge, gf = np.cross(g, n) / nn, np.cross(n, e) / nn
        c0 += [(x0 - o) @ ge, (x0 - o) @ gf]
        ct += [t @ ge, t @ gf]
    c0, ct = np.array(c0), np.array(ct)
    lo, hi = -np.inf, np.inf
    for k in range(4):
        if abs(ct[k]) < 1e-300:
            if not (0 <= c0[k] <= 1):
                return None
            continue
        s0, s1 = -c0[k] / ct[k], (1 - c0[k]) / ct[k]
        lo, hi = max(lo, min(s0, s1)), min(hi, max(s0, s1))
    if not lo < hi:
        return None
    return x0 + lo * t, x0 + hi * t, np.clip(c0 + lo * ct, 0, 1), np.clip(c0 + hi * ct, 0, 1)


def _neighbours(coords: np.ndarray) -> list[tuple[int, int]]:
    """Cell offsets that contain a point with cell coordinates (a, b) (HXP of 11.10.3)."""
    a, b = coords
    du = [0] + ([-1] if a <= _EDGE_EPS else []) + ([1] if a >= 1 - _EDGE_EPS else [])
    dv = [0] + ([-1] if b <= _EDGE_EPS else []) + ([1] if b >= 1 - _EDGE_EPS else [])
    return [(x, y) for x in du for y in dv]


def _params(grid: DifferenceGrid, cell, coords) -> np.ndarray:
    u0, u1, v0, v1 = grid.cell_box(*cell)
    return np.array([u0 + coords[0] * (u1 - u0), v0 + coords[1] * (v1 - v0)])


def _trace(
    g1: DifferenceGrid,
    g2: DifferenceGrid,
    cell1,
    cell2,
    b_pt,
    b_c1,
    b_c2,
    direction,
    link: float,
    first_link: float,
    stats,
):
    """Follow the curve from B through candidate cell pairs; returns (params1, params2,
    points, closed)."""
    out_p, out_1, out_2 = [], [], []
    start = (cell1, cell2, b_pt.copy())
    prev_dir = direction
    closed = False
    ring = [(x, y) for x in (-1, 0, 1) for y in (-1, 0, 1)]
    for _ in range(MAX_TRACE_CELLS):
        best = None
        at_border = False
        for widen in (False, True):
            if best is not None or (widen and at_border):
                break
            # HXP: the cells that contain B; if none continues the curve (neighbouring
            # related quadrilaterals do not quite meet), the cells around them.
            off1 = ring if widen else _neighbours(b_c1)
            off2 = ring if widen else _neighbours(b_c2)
            cands = []
            for d1 in off1:
                for d2 in off2:
                    if d1 == (0, 0) and d2 == (0, 0) and out_p:
                        continue  # the pair we just left
                    c1 = (cell1[0] + d1[0], cell1[1] + d1[1])
                    c2 = (cell2[0] + d2[0], cell2[1] + d2[1])
                    if g1.inside(*c1) and g2.inside(*c2):
                        cands.append((c1, c2))
                    elif not widen:
                        at_border = True
            stats["candidate_pairs"] = stats.get("candidate_pairs", 0) + len(cands)
            best = _best_continuation(g1, g2, cands, b_pt, prev_dir, out_p, link, first_link)
        if best is None:
            break  # a border, or the curve ends (tangency)
        _, cell1, cell2, b_pt, kb, prev_dir = best
        b_c1, b_c2 = kb[:2], kb[2:]
        out_p.append(b_pt)
        out_1.append(_params(g1, cell1, b_c1))
        out_2.append(_params(g2, cell2, b_c2))
        if len(out_p) > 2 and cell1 == start[0] and cell2 == start[1]:
            # Back in the start pair: the point just added is the far end of its segment,
            # which the first step already produced.
            closed = True
            out_p.pop()
            out_1.pop()
            out_2.pop()
            break
    return out_1, out_2, out_p, closed


def _best_continuation(g1, g2, cands, b_pt, prev_dir, out_p, link, first_link):
    """The candidate pair whose segment continues the curve from B (or None)."""
    best = None
    for c1, c2 in cands:
        seg = _clip(g1.frame(*c1), g2.frame(*c2))
        if seg is None:
            continue
        x_lo, x_hi, k_lo, k_hi = seg
        # the end near B is where we come from; the other end C is where we go
        for xa, xb, kb in ((x_lo, x_hi, k_hi), (x_hi, x_lo, k_lo)):
            # B lies inside the first pair's segment; later it is an end point
            if np.linalg.norm(xa - b_pt) > (link if out_p else first_link):
                continue
            step = xb - b_pt
            ln = np.linalg.norm(step)
            if ln <= 1e-14 or step @ prev_dir <= 0:
                continue
            # The continuation that starts nearest B, and among those about as near
            # the straightest one: near a branch point several pairs qualify and
            # the smooth one stays on its branch (the others are traced from their
            # own seeds).
            score = np.linalg.norm(xa - b_pt) / link - 4.0 * (step @ prev_dir) / ln
            if best is None or score < best[0]:
                best = (score, c1, c2, xb, kb, step / ln)
    return best


def intersect_surfaces_difference(
    s1: BSplineSurface,
    s2: BSplineSurface,
    tol: float = 1e-6,
    flatness: float | None = None,
) -> SurfaceIntersection:
    """Intersection curves by the difference-matrix tracer (see the module docstring)."""
    tol = check_tolerance(tol)
    diag = bounding_diagonal(s1, s2)
    eps = leaf_flatness(tol, diag, flatness)
    g1, g2 = DifferenceGrid(s1, eps), DifferenceGrid(s2, eps)
    stats: dict[str, int] = {"depth1": g1.depth, "depth2": g2.depth}
    cand, regions = seed_candidates(s1, s2, tol, eps, flatness, stats)
    if regions is None:  # the surfaces (nearly) coincide over a large region
        return delegate_to_subdivision(s1, s2, tol, flatness)
    curves: list[IntersectionCurve] = []
    seeds1 = seeds2 = np.zeros((0, 2))
    if cand is not None:
        seeds1, seeds2 = refine_seeds(s1, s2, cand, np.arange(len(cand[0])), tol)
    stats["seeds"] = len(seeds1)
    sp = midpoints(s1, s2, seeds1, seeds2)
    todo = np.ones(len(seeds1), bool)
    cell_size = diag / max(g1.grid + g2.grid)
    # Neighbouring related quadrilaterals do not meet exactly: accept a continuation that
    # starts within this distance of B (a few flatness tolerances or half a cell).
    link = max(4 * eps, 0.5 * cell_size)
    for k in range(len(seeds1)):
        if not todo[k]:
            continue
        cell1, cell2 = g1.locate(seeds1[k]), g2.locate(seeds2[k])
        seg = _clip(g1.frame(*cell1), g2.frame(*cell2))
        if seg is None:
            todo[k] = False
            continue
        # Start on the initial pair's segment at the point nearest the seed.
        x_lo, x_hi, k_lo, k_hi = seg
        ab = x_hi - x_lo
        lam = float(np.clip((sp[k] - x_lo) @ ab / max(ab @ ab, 1e-300), 0, 1))
        b0 = x_lo + lam * ab
        kc = k_lo + lam * (k_hi - k_lo)
        first = link + np.linalg.norm(ab)
        fw = _trace(g1, g2, cell1, cell2, b0, kc[:2], kc[2:], ab, link, first, stats)
        if fw[3]:
            p1, p2, pts, closed = (
                [_params(g1, cell1, kc[:2])] + fw[0],
                [_params(g2, cell2, kc[2:])] + fw[1],
                [b0] + fw[2],
                True,
            )
        else:
            bw = _trace(g1, g2, cell1, cell2, b0, kc[:2], kc[2:], -ab, link, first, stats)
            p1 = bw[0][::-1] + [_params(g1, cell1, kc[:2])] + fw[0]
            p2 = bw[1][::-1] + [_params(g2, cell2, kc[2:])] + fw[1]
            pts = bw[2][::-1] + [b0] + fw[2]
            closed = bw[3]
        todo[k] = False
        if len(pts) < 2:
            continue
        # Newton onto the true intersection (border points keep their border parameter).
        uv1, uv2 = np.array(p1), np.array(p2)
        (a1, b1), (c1, d1) = s1.domain
        (a2, b2), (c2, d2) = s2.domain
        free = ~np.stack(
            [
                np.isclose(uv1[:, 0], a1) | np.isclose(uv1[:, 0], b1),
                np.isclose(uv1[:, 1], c1) | np.isclose(uv1[:, 1], d1),
                np.isclose(uv2[:, 0], a2) | np.isclose(uv2[:, 0], b2),
                np.isclose(uv2[:, 1], c2) | np.isclose(uv2[:, 1], d2),
            ],
            1,
        )
        if not closed:
            # An open trace ends where a candidate cell left a surface: snap each end onto
            # the nearest border within two cells (held there during Newton).
            lo = np.array([a1, c1, a2, c2])
            hi = np.array([b1, d1, b2, d2])
            cells = np.array([g1.grid[0], g1.grid[1], g2.grid[0], g2.grid[1]], float)
            width = 2 * (hi - lo) / cells
            for end in (0, -1):
                x = np.r_[uv1[end], uv2[end]]
                gap = np.minimum(x - lo, hi - x)
                col = int(np.argmin(gap / width))
                if gap[col] <= width[col]:
                    x[col] = lo[col] if x[col] - lo[col] < hi[col] - x[col] else hi[col]
                    uv1[end], uv2[end] = x[:2], x[2:]
                    free[end, col] = False
        uv1, uv2, pos, res = refine_pairs(s1, s2, uv1, uv2, free)
        ok = res <= tol
        stats["nodes_rejected"] = stats.get("nodes_rejected", 0) + int((~ok).sum())
        uv1, uv2, pos = uv1[ok], uv2[ok], pos[ok]
        keep = np.r_[True, np.linalg.norm(np.diff(pos, axis=0), axis=1) > tol]
        uv1, uv2, pos = uv1[keep], uv2[keep], pos[keep]
        if len(pos) < 2:
            continue
        if closed and len(pos) > 2 and np.linalg.norm(pos[0] - pos[-1]) <= 4 * tol:
            uv1, uv2, pos = uv1[:-1], uv2[:-1], pos[:-1]
        poly_c = np.vstack([pos, pos[:1]]) if closed else pos
        todo &= ~near_polyline(sp, poly_c, max(20 * tol, 2 * eps))
        curves.append(
            IntersectionCurve(read_only(pos), read_only(uv1), read_only(uv2), bool(closed)))
    curves, joins = join_polylines(curves, max(10 * tol, cell_size))
    stats["seam_joins"] = joins
    return finish_traced(curves, regions, "difference", stats, max(20 * tol, 2 * eps))
