"""Array kernels of curve/curve intersection on Bezier pieces, with an optional compiled twin.

Role: the inner loops of :func:`cgdsl.kernel.intersection.curve_curve.intersect_curves`,
written on the Bezier pieces of both curves (one knot-insertion-free extraction by
blossoming, then de Casteljau on arrays instead of per-point basis functions):

* :func:`pieces` - homogeneous Bezier control points and parameter intervals of a curve;
* :func:`leaf_seeds` - breadth-first subdivision of all segment pairs (algorithm 11.6.1)
  down to the a-priori depths, then the closest points of the leaf chords;
* :func:`newton_pairs` - damped Gauss-Newton on c1(s) - c2(t), each pair on its own;
* :func:`project_points` - distance from c1(s) to curve 2 by Newton projection.

Each kernel exists twice: here in numpy (the reference, and the fallback when the C
module is not built) and in :mod:`.cc_curves` (cc_curves.c, built by setup.py). Both
perform the same IEEE double operations in the same order (every dot product and norm
is written out component by component, no einsum, no fused multiply-add in the C build),
so they return byte-identical arrays; tests/kernel/intersection/test_curve_kernels.py
checks that. Each pair (and each projected point) iterates on its own until it settles,
so a result never depends on the other pairs of the batch.

Pure numpy (plus the optional extension); no lark, trimesh, OCP, no I/O. Must not import
from the surface intersection modules.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cgdsl.errors import BudgetError
from cgdsl.kernel.bspline.splines import BSplineCurve, split_curves

try:  # the optional compiled twin (setup.py); the numpy code below gives the same bytes
    import cgdsl.kernel.intersection.cc_curves as cc_curves
except ImportError:  # pragma: no cover - depends on the build
    cc_curves = None

__all__ = ["Pieces", "pieces", "leaf_seeds", "newton_pairs", "project_points", "eval_pieces"]


class Pieces(NamedTuple):
    """Bezier pieces of one curve: ctrl (m, p+1, D) homogeneous, lo/hi (m,) intervals."""

    ctrl: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    @property
    def degree(self) -> int:
        return int(self.ctrl.shape[1] - 1)

    @property
    def domain(self) -> tuple[float, float]:
        return float(self.lo[0]), float(self.hi[-1])


def pieces(curve: BSplineCurve, dim: int) -> Pieces:
    """The Bezier pieces of ``curve`` by blossoming (a 2D curve in a 3D pair gets z = 0).

    Control point k of the piece over [a, b] = [u_i, u_i+1] is the blossom
    f(a, .., a, b, .., b) (p - k times a), evaluated for all pieces and all k at once by
    de Boor's triangle; no knot is inserted.
    """
    knots = np.asarray(curve.knots, dtype=np.float64)
    p = curve.degree
    hom = curve.homogeneous
    if curve.dim < dim:
        hom = np.concatenate([hom[:, :-1], np.zeros((hom.shape[0], 1)), hom[:, -1:]], 1)
    n = hom.shape[0]
    spans = np.flatnonzero(knots[:-1] < knots[1:])
    spans = spans[(spans >= p) & (spans <= n - 1)]
    a, b = knots[spans], knots[spans + 1]
    k = np.arange(p + 1)
    d = hom[spans[:, None] - p + k[None, :]]  # (m, p+1, D): the poles of each span
    d = np.broadcast_to(d[:, None], (len(spans), p + 1, p + 1, hom.shape[1]))
    for r in range(1, p + 1):
        # argument r of the blossom for control point k: a while r <= p - k, else b
        x = np.where(r > p - k[None, :], b[:, None], a[:, None])  # (m, p+1)
        g = spans[:, None] - p + np.arange(r, p + 1)[None, :]  # knot index of each pole
        ug, uh = knots[g], knots[g + p + 1 - r]
        alpha = (x[:, :, None] - ug[:, None, :]) / (uh - ug)[:, None, :]
        d = (1 - alpha)[..., None] * d[:, :, :-1] + alpha[..., None] * d[:, :, 1:]
    ctrl = np.ascontiguousarray(d[:, :, 0])
    return Pieces(ctrl, np.ascontiguousarray(a), np.ascontiguousarray(b))


def _clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.where(x < lo, lo, np.where(x > hi, hi, x))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = a[:, 0] * b[:, 0]
    for c in range(1, a.shape[1]):
        out = out + a[:, c] * b[:, c]
    return out


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def eval_pieces(pc: Pieces, x: np.ndarray, order: int) -> list[np.ndarray]:
    """Cartesian point and derivatives up to ``order`` (<= 2) at parameters x: (n, d) each."""
    ctrl, lo, hi = pc
    m, p = ctrl.shape[0], ctrl.shape[1] - 1
    k = np.searchsorted(lo, x, side="right") - 1
    k = np.where(k < 0, 0, np.where(k > m - 1, m - 1, k))
    a = lo[k]
    dl = hi[k] - a
    u = ((x - a) / dl)[:, None, None]
    v = 1.0 - u
    b = ctrl[k]
    lv: dict[int, np.ndarray] = {p: b}
    for r in range(p, 0, -1):  # r = number of points left after this level, minus one
        b = v * b[:, :-1] + u * b[:, 1:]
        lv[r - 1] = b
    h = lv[0][:, 0]
    w = h[:, -1:]
    c = h[:, :-1] / w
    out = [c]
    if order >= 1:
        q = lv[1]
        h1 = (p * (q[:, 1] - q[:, 0])) / dl[:, None]
        w1 = h1[:, -1:]
        c1 = (h1[:, :-1] - w1 * c) / w
        out.append(c1)
        if order >= 2:
            if p >= 2:
                q = lv[2]
                h2 = ((p * (p - 1)) * (q[:, 2] - 2.0 * q[:, 1] + q[:, 0])) / (dl * dl)[:, None]
            else:
                h2 = np.zeros_like(h1)
            w2 = h2[:, -1:]
            out.append((h2[:, :-1] - (2.0 * w1) * c1 - w2 * c) / w)
    return out


def _chord_seeds(
    seg1: np.ndarray, lo1: np.ndarray, hi1: np.ndarray,
    seg2: np.ndarray, lo2: np.ndarray, hi2: np.ndarray,
    pairs: np.ndarray, keep_dist: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of the leaf chords; (s, t) of the pairs closer than keep_dist."""
    i, j = pairs[:, 0], pairs[:, 1]
    a1 = seg1[i, 0, :-1] / seg1[i, 0, -1:]
    b1 = seg1[i, -1, :-1] / seg1[i, -1, -1:]
    a2 = seg2[j, 0, :-1] / seg2[j, 0, -1:]
    b2 = seg2[j, -1, :-1] / seg2[j, -1, -1:]
    d1, d2, r = b1 - a1, b2 - a2, a1 - a2
    aa, ee, ff, cc, bb = _dot(d1, d1), _dot(d2, d2), _dot(d2, r), _dot(d1, r), _dot(d1, d2)
    den = aa * ee - bb * bb
    with np.errstate(divide="ignore", invalid="ignore"):
        s = _clip(np.where(den > 1e-300, (bb * ff - cc * ee) / den, 0.0), 0.0, 1.0)
        t = np.where(ee > 0, (bb * s + ff) / ee, 0.0)
        tc = _clip(t, 0.0, 1.0)
        s = np.where(t != tc, _clip(np.where(aa > 0, (bb * tc - cc) / aa, 0.0), 0.0, 1.0), s)
    t = tc
    dist = _norm(a1 + s[:, None] * d1 - a2 - t[:, None] * d2)
    keep = dist <= keep_dist
    i, j, s, t = i[keep], j[keep], s[keep], t[keep]
    return lo1[i] + s * (hi1[i] - lo1[i]), lo2[j] + t * (hi2[j] - lo2[j])


def _halve_paired(
    seg: np.ndarray, lo: np.ndarray, hi: np.ndarray, pairs: np.ndarray, side: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Halve the still-paired segments of one curve (left halves first, in index order)."""
    used, inv = np.unique(pairs[:, side], return_inverse=True)
    left, right = split_curves(seg[used])
    mid = 0.5 * (lo[used] + hi[used])
    to_left, to_right = pairs.copy(), pairs.copy()
    to_left[:, side], to_right[:, side] = inv, inv + len(used)
    return (
        np.concatenate([left, right]),
        np.r_[lo[used], mid],
        np.r_[mid, hi[used]],
        np.concatenate([to_left, to_right]),
    )


def _boxes(seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cart = seg[..., :-1] / seg[..., -1:]
    return cart.min(axis=1), cart.max(axis=1)


def _budget_error(level: int, max_pairs: int) -> BudgetError:
    return BudgetError(
        f"curve intersection needs more than {max_pairs} segment pairs at level "
        f"{level}: the curves overlap over a long stretch; use a larger tol"
    )


def leaf_seeds(
    pc1: Pieces, pc2: Pieces, r1: int, r2: int, pad: float, keep_dist: float, max_pairs: int
) -> tuple[np.ndarray, np.ndarray]:
    """Newton seeds (s, t) of algorithm 11.6.1 run breadth-first.

    Every level box-tests all surviving segment pairs (boxes padded by ``pad``), then
    halves curve 1's paired segments (while its level < r1) and curve 2's (level < r2).
    At the leaves the closest points of the two chords are kept where they are within
    ``keep_dist``. BudgetError when a level would hold more than ``max_pairs`` pairs.
    """
    if cc_curves is not None:
        status, level, s, t = cc_curves.leaf_seeds(
            pc1.ctrl, pc1.lo, pc1.hi, pc2.ctrl, pc2.lo, pc2.hi, pc1.ctrl.shape[1],
            pc2.ctrl.shape[1], pc1.ctrl.shape[2], r1, r2, pad, keep_dist, max_pairs,
        )
        if status == 1:
            raise _budget_error(level, max_pairs)
        if status != 0:
            raise MemoryError("curve intersection: out of memory")
        return np.frombuffer(s, dtype=np.float64), np.frombuffer(t, dtype=np.float64)
    seg1, lo1, hi1 = pc1
    seg2, lo2, hi2 = pc2
    n1, n2 = len(seg1), len(seg2)
    pairs = np.stack([np.repeat(np.arange(n1), n2), np.tile(np.arange(n2), n1)], 1)
    level1 = level2 = 0
    while True:
        bl1, bh1 = _boxes(seg1)
        bl2, bh2 = _boxes(seg2)
        i, j = pairs[:, 0], pairs[:, 1]
        hit = np.all((bl1[i] <= bh2[j] + pad) & (bl2[j] <= bh1[i] + pad), axis=1)
        pairs = pairs[hit]
        split1, split2 = level1 < r1, level2 < r2
        if not (split1 or split2) or pairs.size == 0:
            break
        if len(pairs) * (2 if split1 else 1) * (2 if split2 else 1) > max_pairs:
            raise _budget_error(max(level1, level2), max_pairs)
        if split1:
            seg1, lo1, hi1, pairs = _halve_paired(seg1, lo1, hi1, pairs, 0)
            level1 += 1
        if split2:
            seg2, lo2, hi2, pairs = _halve_paired(seg2, lo2, hi2, pairs, 1)
            level2 += 1
    if pairs.size == 0:
        return np.zeros(0), np.zeros(0)
    return _chord_seeds(seg1, lo1, hi1, seg2, lo2, hi2, pairs, keep_dist)


def newton_pairs(
    pc1: Pieces, pc2: Pieces, s: np.ndarray, t: np.ndarray, floor: float, width: float,
    iters: int = 40,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Damped Gauss-Newton (Levenberg-Marquardt) on c1(s) - c2(t), every pair on its own.

    A pair stops at the rounding ``floor`` of the coordinates, when its step no longer
    moves a parameter by more than ``width``, or after ``iters`` steps. A step is taken
    only when it does not increase |c1 - c2|.

    Returns:
        s, t, the midpoints of c1(s) and c2(t), the distances |c1(s) - c2(t)|, and the
        tangents c1'(s), c2'(t).
    """
    s = np.array(s, dtype=np.float64)
    t = np.array(t, dtype=np.float64)
    n, dim = len(s), pc1.ctrl.shape[2] - 1
    if cc_curves is not None:
        out = np.empty((n, 3 * dim + 1))
        cc_curves.newton_pairs(
            pc1.ctrl, pc1.lo, pc1.hi, pc2.ctrl, pc2.lo, pc2.hi, pc1.ctrl.shape[1],
            pc2.ctrl.shape[1], dim + 1, s, t, out, floor, width, iters,
        )
        return s, t, out[:, :dim], out[:, dim], out[:, dim + 1: 2 * dim + 1], out[:, 2 * dim + 1:]
    (a1, b1), (a2, b2) = pc1.domain, pc2.domain
    p1, d1 = eval_pieces(pc1, s, 1)
    p2, d2 = eval_pieces(pc2, t, 1)
    f = p1 - p2
    err = _norm(f)
    lam = np.full(n, 1e-9)
    act = np.flatnonzero(err > floor)
    for _ in range(iters):
        if act.size == 0:
            break
        e1, e2, fa = d1[act], d2[act], f[act]
        a11, a12, a22 = _dot(e1, e1), _dot(e1, e2), _dot(e2, e2)
        g1, g2 = _dot(e1, fa), _dot(e2, fa)
        scale = a11 + a22
        scale = np.where(scale > 1e-300, scale, 1e-300)
        mu = lam[act] * scale
        m11, m22 = a11 + mu, a22 + mu
        det = m11 * m22 - a12 * a12
        with np.errstate(divide="ignore", invalid="ignore"):
            ds = (a12 * g2 - g1 * m22) / det
            dt = (m11 * g2 - a12 * g1) / det
        sa, ta = s[act], t[act]
        sn, tn = _clip(sa + ds, a1, b1), _clip(ta + dt, a2, b2)
        go = (det > 0) & ((np.abs(sn - sa) > width) | (np.abs(tn - ta) > width))
        act, sn, tn = act[go], sn[go], tn[go]
        if act.size == 0:
            break
        q1, c1 = eval_pieces(pc1, sn, 1)
        q2, c2 = eval_pieces(pc2, tn, 1)
        fn = q1 - q2
        en = _norm(fn)
        better = en <= err[act]
        ok = act[better]
        s[ok], t[ok] = sn[better], tn[better]
        p1[ok], d1[ok], d2[ok] = q1[better], c1[better], c2[better]
        f[ok], err[ok] = fn[better], en[better]
        la = np.where(better, lam[act] * 0.3, lam[act] * 10.0)
        lam[act] = _clip(la, 1e-12, 1e6)
        act = act[err[act] > floor]
    return s, t, p1 - 0.5 * f, err, d1, d2


def project_points(
    pc1: Pieces, pc2: Pieces, s: np.ndarray, t_guess: np.ndarray, width: float,
    iters: int = 12,
) -> tuple[np.ndarray, np.ndarray]:
    """Distance from c1(s) to curve 2 by Newton projection from t_guess (each point on its
    own, until its step is at most ``width`` or after ``iters`` steps): (dist, t)."""
    s = np.ascontiguousarray(s, dtype=np.float64)
    t = np.array(t_guess, dtype=np.float64)
    if cc_curves is not None:
        dist = np.empty(len(s))
        cc_curves.project_points(
            pc1.ctrl, pc1.lo, pc1.hi, pc2.ctrl, pc2.lo, pc2.hi, pc1.ctrl.shape[1],
            pc2.ctrl.shape[1], pc1.ctrl.shape[2], s, t, dist, width, iters,
        )
        return dist, t
    a, b = pc2.domain
    p = eval_pieces(pc1, s, 0)[0]
    act = np.arange(len(s))
    for _ in range(iters):
        if act.size == 0:
            break
        q, dq, ddq = eval_pieces(pc2, t[act], 2)
        r = q - p[act]
        g = _dot(r, dq)
        h = _dot(dq, dq) + _dot(r, ddq)
        h = np.where(np.abs(h) > 1e-300, h, 1e-300)
        h = np.where(h > 0, h, np.abs(h) + 1e-12)
        tn = _clip(t[act] - g / h, a, b)
        settled = np.abs(tn - t[act]) <= width
        t[act] = tn
        act = act[~settled]
    dist = _norm(eval_pieces(pc2, t, 0)[0] - p)
    return dist, t
