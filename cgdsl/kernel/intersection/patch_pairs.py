"""Stacks of Bezier patches and pairs of them: the shared tools of every surface/surface method.

A :class:`PatchStack` is a surface cut into Bezier patches (11.2) with their control
boxes and parameter boxes; :func:`boxes_overlap` tests boxes pairwise, and
:func:`refine_pairs` moves point pairs onto the true intersection by minimum-norm Newton
steps on S1(u1, v1) - S2(u2, v2) = 0. :func:`bounding_diagonal` and :func:`leaf_flatness`
give the size and the default leaf flatness every method uses; :func:`clip_to_domain`
keeps parameters inside a surface's domain. Used by :mod:`.surface_surface` (11.7),
:mod:`.marching` (11.11-11.12) and :mod:`.difference` (11.10).

Pure numpy; imports only :mod:`cgdsl.errors`, :mod:`cgdsl.kernel.bspline` and
:mod:`.curve_curve`.
"""

from __future__ import annotations

import numpy as np

from cgdsl.errors import BudgetError, GeometryError
from cgdsl.kernel.bspline.flatness import (
    rational_surface_depth,
    surface_depth,
)
from cgdsl.kernel.bspline.splines import (
    BSplineSurface,
    split_patches,
)
from cgdsl.kernel.intersection.curve_curve import (
    MAX_PAIRS,
    check_tolerance,
)

__all__ = [
    "apart_mask",
    "unique_rows",
    "overlapping_pairs",
    "refine_pairs",
    "PatchStack",
    "surface_stack",
]


def read_only_as(a: np.ndarray, dtype: type = np.float64) -> np.ndarray:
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


def bounding_diagonal(*surfaces: BSplineSurface) -> float:
    pts = np.concatenate([s.points.reshape(-1, 3) for s in surfaces])
    return float(np.linalg.norm(pts.max(0) - pts.min(0))) or 1.0


def leaf_flatness(tol: float, diag: float, flatness: float | None) -> float:
    # The leaves only seed Newton, so they need not be as flat as tol: a coarser flatness
    # keeps the depth small; callers may ask for finer leaves (thin features).
    if flatness is not None:
        return check_tolerance(flatness, "flatness")
    return max(tol, 2e-3 * diag)


def boxes_overlap(b1: np.ndarray, b2: np.ndarray, pad: float) -> np.ndarray:
    """Row-wise: do boxes b1[k] and b2[k] ((K, 2, D) min/max corners) meet within pad?"""
    ok = np.ones(len(b1), dtype=bool)
    for d in range(b1.shape[2]):  # per axis: a reduction over 3 columns is slower
        ok &= b1[:, 0, d] <= b2[:, 1, d] + pad
        ok &= b2[:, 0, d] <= b1[:, 1, d] + pad
    return ok


def net_boxes(ctrl_h: np.ndarray) -> np.ndarray:
    """The boxes of :func:`control_boxes` ((N, 2, D-1) of homogeneous nets), found per
    coordinate by a running minimum and maximum over the control points (3-4x faster
    than a reduction over the middle axis of an (N, 16, 3) array)."""
    n, dim = ctrl_h.shape[0], ctrl_h.shape[-1] - 1
    flat = ctrl_h.reshape(n, -1, dim + 1)
    w = flat[:, :, dim]
    out = np.empty((n, 2, dim))
    for d in range(dim):
        x = flat[:, :, d] / w
        lo, hi = x[:, 0].copy(), x[:, 0].copy()
        for k in range(1, x.shape[1]):
            np.minimum(lo, x[:, k], out=lo)
            np.maximum(hi, x[:, k], out=hi)
        out[:, 0, d], out[:, 1, d] = lo, hi
    return out


#: Candidate pairs tested at once by :func:`overlapping_pairs` (bounds its memory).
SWEEP_CHUNK = 1 << 21


def overlapping_pairs(
    b1: np.ndarray, b2: np.ndarray, pad: float, limit: int = MAX_PAIRS
) -> np.ndarray:
    """The (K, 2) index pairs (i, j) whose boxes b1[i] and b2[j] overlap within ``pad``.

    The pairs :func:`boxes_overlap` keeps of all n1 x n2, in the same (i, j) order, found
    without forming all of them: the boxes of b2 are sorted along the axis of largest
    extent, each box of b1 takes the run of them that can reach it (a sweep), and only
    those candidates are tested, a bounded chunk at a time. The budget ``limit`` applies
    to the overlapping pairs, so large nets whose patches meet only along the curve fit.

    Args:
        b1, b2: (n, 2, D) min/max corners (as :func:`control_boxes` returns them).

    Raises:
        BudgetError: more than ``limit`` pairs overlap (the surfaces are within the pad of
            each other over a large region, or the nets are very large).
    """
    n1, n2 = len(b1), len(b2)
    if n1 == 0 or n2 == 0:
        return np.zeros((0, 2), dtype=np.int64)
    extent = np.maximum(b1[:, 1].max(0), b2[:, 1].max(0)) - np.minimum(
        b1[:, 0].min(0), b2[:, 0].min(0))
    axis = int(np.argmax(extent))
    lo2 = b2[:, 0, axis]
    order = np.argsort(lo2, kind="stable")
    lo2 = lo2[order]
    longest = float((b2[:, 1, axis] - b2[:, 0, axis]).max())
    slack = 1e-9 * (float(np.abs(extent).max()) + abs(pad) + 1.0)  # superset despite rounding
    start = np.searchsorted(lo2, b1[:, 0, axis] - pad - longest - slack, "left")
    stop = np.searchsorted(lo2, b1[:, 1, axis] + pad + slack, "right")
    counts = np.maximum(stop - start, 0)
    ends = np.cumsum(counts)
    found: list[np.ndarray] = []
    total = 0
    i0 = 0
    while i0 < n1:
        base = int(ends[i0 - 1]) if i0 else 0
        i1 = max(i0 + 1, int(np.searchsorted(ends, base + SWEEP_CHUNK, "right")))
        c = counts[i0:i1]
        rows = np.repeat(np.arange(i0, i1), c)
        within = np.arange(len(rows)) - np.repeat(np.cumsum(c) - c, c)
        cols = order[np.repeat(start[i0:i1], c) + within]
        keep = boxes_overlap(b1[rows], b2[cols], pad)
        total += int(keep.sum())
        if total > limit:
            raise BudgetError(
                f"surface intersection needs more than {limit} overlapping patch pairs (the "
                "surfaces are within tol of each other over a large region, or the nets are "
                "very large); use a larger tol or flatness")
        found.append(np.stack([rows[keep], cols[keep]], axis=1))
        i0 = i1
    pairs = np.concatenate(found).astype(np.int64, copy=False)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _children(stack: PatchStack, index: np.ndarray, split: bool) -> tuple[PatchStack, np.ndarray]:
    """Split the patches ``index`` refers to (when ``split``): the new stack and, per entry
    of ``index``, its children's indices in it ((K, 4), or (K, 1) unsplit)."""
    if not split:
        return stack, index[:, None]
    used, inv = np.unique(index, return_inverse=True)
    return stack.split(used), inv[:, None] * 4 + np.arange(4)[None, :]


def subdivide_pairs(s1: PatchStack, s2: PatchStack, pad: float, stats: dict[str, int]):
    """Step 3 of algorithm 11.7.1, level by level; returns the leaf stacks and pairs.

    The pair budget (MAX_PAIRS) applies to the pairs whose boxes overlap: the children of
    each level's pairs are culled a bounded chunk at a time, so a large net costs memory
    in proportion to the patches near the intersection, not to all pairs.
    """
    pairs = overlapping_pairs(net_boxes(s1.ctrl), net_boxes(s2.ctrl), pad)
    level1 = level2 = 0
    while True:
        stats["pairs_tested"] = stats.get("pairs_tested", 0) + len(pairs)
        split1, split2 = level1 < s1.depth, level2 < s2.depth
        if pairs.size == 0 or not (split1 or split2):
            break
        s1, kids1 = _children(s1, pairs[:, 0], split1)
        s2, kids2 = _children(s2, pairs[:, 1], split2)
        b1, b2 = net_boxes(s1.ctrl), net_boxes(s2.ctrl)
        k1, k2 = kids1.shape[1], kids2.shape[1]
        step = max(1, SWEEP_CHUNK // (k1 * k2))
        found: list[np.ndarray] = []
        total = 0
        for i0 in range(0, len(pairs), step):
            # children of each parent pair, those of surface 1 outer, as (p, c1, c2)
            c1 = np.repeat(kids1[i0:i0 + step], k2, axis=1).ravel()
            c2 = np.tile(kids2[i0:i0 + step], (1, k1)).ravel()
            keep = boxes_overlap(b1[c1], b2[c2], pad)
            total += int(keep.sum())
            if total > MAX_PAIRS:
                raise BudgetError(
                    f"surface intersection needs more than {MAX_PAIRS} overlapping patch "
                    f"pairs at level {max(level1, level2) + 1} (the surfaces are within tol "
                    "of each other over a large region, or the nets are very large); use "
                    "a larger tol or flatness"
                )
            found.append(np.stack([c1[keep], c2[keep]], axis=1))
        pairs = np.concatenate(found)
        level1 += split1
        level2 += split2
    stats["leaf_pairs"] = len(pairs)
    return s1, s2, pairs


def newton_solve(jac: np.ndarray, f: np.ndarray, free: np.ndarray) -> np.ndarray:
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
    p1 = np.zeros((len(x), 3))
    p2 = np.zeros((len(x), 3))
    # Points drop out once |S1 - S2| is at the rounding floor (Newton converges
    # quadratically: most points need 3-5 of the 12 steps); their points are those of
    # the evaluation that found them converged (x no longer moves).
    floor = 1e-13 * (1.0 + bounding_diagonal(s1, s2))
    active = np.arange(len(x))
    for _ in range(iters):
        if active.size == 0:
            break
        xa = x[active]
        g1 = s1.derivatives(xa[:, 0], xa[:, 1], 1)
        g2 = s2.derivatives(xa[:, 2], xa[:, 3], 1)
        f = g1[(0, 0)] - g2[(0, 0)]
        done = np.einsum("kd,kd->k", f, f) <= floor * floor
        if done.any():
            p1[active[done]], p2[active[done]] = g1[(0, 0)][done], g2[(0, 0)][done]
            go = ~done
            active, xa, f = active[go], xa[go], f[go]
            g1 = {k: g[go] for k, g in g1.items()}
            g2 = {k: g[go] for k, g in g2.items()}
            if active.size == 0:
                break
        jac = np.stack([g1[(1, 0)], g1[(0, 1)], -g2[(1, 0)], -g2[(0, 1)]], axis=2)
        x[active] = np.clip(xa + newton_solve(jac, f, free[active]), lo, hi)
    if active.size:
        xa = x[active]
        p1[active] = s1.evaluate(xa[:, 0], xa[:, 1]).reshape(-1, 3)
        p2[active] = s2.evaluate(xa[:, 2], xa[:, 3]).reshape(-1, 3)
    return x[:, :2], x[:, 2:], 0.5 * (p1 + p2), np.linalg.norm(p1 - p2, axis=1)


def unique_rows(
    rows: np.ndarray, return_index: bool = False
) -> tuple[np.ndarray, ...]:
    """np.unique(rows, axis=0, return_inverse=True) (and return_index) for integer rows,
    in numeric lexicographic order.

    Non-negative rows whose column ranges multiply to less than 2^62 are coded as one
    integer each (mixed radix), which sorts 10-20x faster than the row-wise unique;
    others take np.unique(axis=0) (then the order is numpy's).
    """
    rows = np.asarray(rows)
    if rows.ndim != 2 or rows.shape[0] == 0 or rows.min() < 0:
        out = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        inv = out[2].ravel()
        return (out[0], out[1], inv) if return_index else (out[0], inv)
    radix = [int(m) + 1 for m in rows.max(0)]
    if int(np.prod([float(r) for r in radix])) >= 2**62:
        out = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        inv = out[2].ravel()
        return (out[0], out[1], inv) if return_index else (out[0], inv)
    code = rows[:, 0].astype(np.int64)
    for c in range(1, rows.shape[1]):
        code = code * radix[c] + rows[:, c]
    _, first, inv = np.unique(code, return_index=True, return_inverse=True)
    uniq = rows[first]
    return (uniq, first, inv.ravel()) if return_index else (uniq, inv.ravel())


def apart_mask(pts: np.ndarray, gap: float) -> np.ndarray:
    """Mask of the points kept when each one closer than ``gap`` to the last kept one is
    dropped (the first is always kept).

    Measured from the last *kept* point, not the previous one: nodes spaced closer than
    ``gap`` along a whole curve (a coarse tol on a fine leaf grid) thin out to one every
    ``gap`` instead of all collapsing onto the first, which turned loops into single
    points and long curves into a few chords far off the surfaces.
    """
    keep = np.ones(len(pts), dtype=bool)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1) > gap
    if step.all():
        return keep  # the usual case: nothing to drop
    # Between drops the last kept point is the previous point, so only the runs that
    # start at a short step need the distance to the last kept point.
    resume = 1
    for i in (np.flatnonzero(~step) + 1).tolist():
        if i < resume:
            continue
        last = pts[i - 1]  # points resume .. i-1 were kept (their steps are long)
        keep[i] = False
        j = i + 1
        while j < len(pts) and np.linalg.norm(pts[j] - last) <= gap:
            keep[j] = False
            j += 1
        resume = j + 1
    return keep


def clip_to_domain(s: BSplineSurface, uv: np.ndarray) -> np.ndarray:
    (a, b), (c, d) = s.domain
    return np.clip(uv, [a, c], [b, d])
