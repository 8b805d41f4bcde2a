"""B-spline curve subdivision by knot intervals: seed 18.6.1 (uniform cubic) and 18.7.1.

A :class:`KnotCurve` is a control polygon plus *knot intervals* (Sederberg et al. 1998):

* quadratic: one interval per **vertex**, d_i = the parameter length of the curve piece
  that P_i controls most (the segment whose middle control point is P_i);
* cubic: one interval per **edge**, d_i = the parameter length of the piece in the
  middle of edge P_i P_{i+1}.

One subdivision step inserts a knot at the middle of every interval:

* quadratic, (18.7.1): a corner cut with mu_i = d_i / (2 (d_i + d_{i+1})) and
  lam_{i+1} = d_{i+1} / (2 (d_i + d_{i+1})) on edge P_i P_{i+1} (Chaikin when all d are
  equal); both new points of vertex i get the interval d_i / 2;
* cubic, (18.7.2): edge points
  E_i = [(d_i + 2 d_{i+1}) P_i + (d_i + 2 d_{i-1}) P_{i+1}] / [2 (d_{i-1} + d_i + d_{i+1})]
  and vertex points V_i = [d_i E_{i-1} + (d_{i-1} + d_i) P_i + d_{i-1} E_i] / [2 (d_{i-1} + d_i)];
  the new polygon is V_0, E_0, V_1, E_1, ... and both halves of edge i get d_i / 2.
  With equal intervals this is (18.6.1): E_i = (P_i + P_{i+1}) / 2,
  V_i = (E_{i-1} + 2 P_i + E_i) / 4.

Zero intervals are repeated knots: a quadratic vertex with d_i = 0 (a double knot) is
interpolated with a corner (the cut points coincide with P_i: Corollary 18.2.2); for a
cubic, one zero edge interval is a double knot (C1, curvature jump) and two adjacent zero
intervals a triple knot: the curve passes through the vertex with a corner. Runs that
would make a knot of multiplicity degree + 1 (two adjacent zero vertex intervals,
quadratic; three adjacent zero edge intervals, cubic) break the curve and are refused.

Open polygons use the seed's convention of 18.1 (repeated end points, P_{-1} = P_0,
P_N = P_{N-1}) with zero intervals beyond the ends. The curve is then the clamped B-spline
whose control points are the polygon with both end points doubled: it starts at P_0 and
ends at P_{N-1}, tangent to the end edges, and every given interval is the length of one
curve piece (N for quadratic, N - 1 for cubic). The end points stay fixed under
subdivision. With ``d = 0`` at an open end the doubled end point drops out and the
curve becomes the usual clamped B-spline of the polygon there.

Rational curves (``weights``): the rules are linear, so they act on the homogeneous
points (w P, w) exactly as knot insertion does for NURBS; a quadratic with weights
sqrt(1/2) at square corners and zero intervals at the edge midpoints is an exact circle.

:func:`to_bspline` gives the explicit B-spline (degree, clamped knot vector, control
points) as a :class:`cgdsl.kernel.bspline.splines.BSplineCurve`. :func:`polygon_error_bound` gives
a guaranteed bound on the distance between the polygon and the curve: with the Greville
abscissae xi_j (control polygon L with L(xi_j) = P_j), C(t) - L(t) =
sum_j N_j(t) (P_j - l(xi_j)) for the affine l that equals L on the piece of t (linear
precision), so |C - L| <= max |P_j - l(xi_j)| over the control points active there.
For rational curves the same bound is taken in homogeneous space and carried to the
plane by the factor (1 + max |P|) / min w (see the function).

Pure numpy; no lark, OCP, trimesh, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cgdsl.errors import BudgetError, GeometryError, ParameterError
from cgdsl.kernel.bspline.splines import BSplineCurve
from cgdsl.kernel.curves.corner_cutting import (
    MAX_CURVE_POINTS,
    check_cut_levels,
    check_polygon,
    cut_once,
)

__all__ = [
    "KnotCurve",
    "knot_curve",
    "quadratic_step",
    "cubic_step",
    "uniform_cubic_step",
    "subdivide_knot_curve",
    "subdivide_to_tolerance",
    "to_bspline",
    "polygon_error_bound",
]


@dataclass(frozen=True, eq=False)
class KnotCurve:
    """A control polygon with knot intervals (read-only arrays).

    Attributes:
        degree: 2 (interval per vertex) or 3 (interval per edge).
        points: (N, d) control points.
        intervals: (N,) for degree 2; (N,) closed or (N - 1,) open for degree 3.
        closed: closed (periodic) or open (ends interpolated).
        levels: subdivision levels applied since the user's polygon.
        weights: (N,) positive rational weights, or None (a polynomial curve).
    """

    degree: int
    points: np.ndarray
    intervals: np.ndarray
    closed: bool
    levels: int = 0
    weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.points.setflags(write=False)
        self.intervals.setflags(write=False)
        if self.weights is not None:
            self.weights.setflags(write=False)

    def control(self) -> np.ndarray:
        """The control points, homogeneous (w P, w) when rational: (N, d) or (N, d + 1)."""
        if self.weights is None:
            return self.points
        return np.concatenate([self.points * self.weights[:, None], self.weights[:, None]], 1)


def _interval_count(degree: int, n: int, closed: bool) -> int:
    return n if (degree == 2 or closed) else n - 1


def _check_runs(degree: int, d: np.ndarray, closed: bool) -> None:
    """Refuse runs of zero intervals that make a knot of multiplicity degree + 1."""
    z = d == 0
    if z.all():
        raise ParameterError("all knot intervals are 0: the curve has no extent")
    run = degree  # zeros in a row that give multiplicity degree + 1 (interior)
    m = z.size
    if m < run:
        return
    if closed:
        zz = np.concatenate([z, z[: run - 1]])
        starts = np.arange(m)
    else:
        zz = z
        starts = np.arange(m - run + 1)
    ok = np.ones(starts.size, dtype=bool)
    for o in range(run):
        ok &= zz[starts + o]
    bad = np.flatnonzero(ok)
    if bad.size:
        s = int(starts[bad[0]])
        what = "vertices" if degree == 2 else "edges"
        ids = ", ".join(str((s + o) % m) for o in range(run))
        raise ParameterError(
            f"knot intervals of {what} {ids} are all 0: a knot of multiplicity "
            f"{degree + 1} > degree {degree} would break the curve"
        )


def knot_curve(
    points: Any, *, degree: int, closed: bool, intervals: Any = None, weights: Any = None
) -> KnotCurve:
    """Validate a control polygon and its knot intervals (default: all 1 = uniform).

    ``weights`` (one per point, > 0) make the curve rational: the rules then act on the
    homogeneous points (w P, w), exactly as knot insertion does for NURBS, so conics
    (circles) are exact.

    Raises:
        GeometryError: bad points. ParameterError: degree not 2 or 3, wrong interval
        count, negative or non-finite intervals, a zero run that breaks the curve, bad
        weights.
    """
    if degree not in (2, 3) or isinstance(degree, bool):
        raise ParameterError(f"degree must be 2 or 3, got {degree!r}")
    p = check_polygon(points, closed)
    if degree == 3 and not closed and p.shape[0] < 2:
        raise ParameterError("an open cubic needs at least 2 points")
    m = _interval_count(degree, p.shape[0], closed)
    if intervals is None:
        d = np.ones(m)
    else:
        try:
            d = np.array(intervals, dtype=np.float64).ravel()
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"knot intervals must be numbers ({exc})") from None
        if d.size != m:
            per = "vertex" if degree == 2 else "edge"
            raise ParameterError(
                f"degree {degree} {'closed' if closed else 'open'} polygon of {p.shape[0]} "
                f"points needs {m} knot intervals (one per {per}), got {d.size}"
            )
        if not np.all(np.isfinite(d)):
            i = int(np.flatnonzero(~np.isfinite(d))[0])
            raise ParameterError(f"knot interval {i} is not finite ({d[i]})")
        if np.any(d < 0):
            i = int(np.flatnonzero(d < 0)[0])
            raise ParameterError(f"knot interval {i} = {d[i]:g} is negative")
    _check_runs(degree, d, closed)
    w = None
    if weights is not None:
        try:
            w = np.array(weights, dtype=np.float64).ravel()
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"weights must be numbers ({exc})") from None
        if w.size != p.shape[0]:
            raise ParameterError(f"{p.shape[0]} points need {p.shape[0]} weights, got {w.size}")
        if not np.all(np.isfinite(w)) or np.any(w <= 0):
            i = int(np.flatnonzero(~(np.isfinite(w) & (w > 0)))[0])
            raise ParameterError(f"weight {i} = {w[i]:g} must be a finite number > 0")
    return KnotCurve(degree, p, d, closed, 0, w)


# --------------------------------------------------------------------------------------
# One step


def quadratic_step(
    points: np.ndarray, intervals: np.ndarray, closed: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(18.7.1): midpoint knot insertion for a quadratic, intervals per vertex.

    Returns the 2N new points (A_0, B_0, A_1, B_1, ... as in corner cutting) and their
    2N intervals.
    """
    p, d = points, intervals
    d_next = np.roll(d, -1)
    den = d + d_next  # per edge i = (P_i, P_{i+1})
    if not closed:
        den[-1] = 1.0  # no edge after the last vertex
    safe = np.where(den > 0, den, 1.0)
    mu = d / (2.0 * safe)  # cut on edge i from P_i
    lam = np.roll(d_next / (2.0 * safe), 1)  # cut on edge i-1 from P_i
    # The corner cut itself, on coordinates as rows (long 1-D numpy loops).
    out = cut_once(np.ascontiguousarray(p.T), closed, lam, mu)
    return np.ascontiguousarray(out.T), np.repeat(d / 2.0, 2)


def _cubic_points(
    x: np.ndarray, d: np.ndarray, d_before: np.ndarray, d_after: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Edge points of edges (x_i, x_{i+1}) and vertex points of x_1 .. x_{M-2}.

    ``x`` is (dim, M), coordinates as rows; ``d`` (M - 1,) are the edge intervals,
    ``d_before``/``d_after`` the intervals of the edge before the first / after the last
    (arrays of one value). Returns (dim, M - 1) and (dim, M - 2).
    """
    dm = np.concatenate([d_before, d[:-1]])  # d_{i-1}
    dp = np.concatenate([d[1:], d_after])  # d_{i+1}
    den = 2.0 * (dm + d + dp)
    deg = den == 0  # only on degenerate (zero-length) phantom edges: any weights do
    w0 = np.where(deg, 0.5, (d + 2.0 * dp) / np.where(deg, 1.0, den))
    w1 = np.where(deg, 0.5, (d + 2.0 * dm) / np.where(deg, 1.0, den))
    e = w0 * x[:, :-1] + w1 * x[:, 1:]
    # vertex points of x_1..x_{M-2}: between edges i-1 and i
    da, db = d[:-1], d[1:]  # d_{i-1}, d_i for vertex i = 1..M-2
    vden = 2.0 * (da + db)
    triple = vden == 0  # two zero intervals: a triple knot, V_i = P_i (then E = P_i too)
    vden_s = np.where(triple, 1.0, vden)
    v = (db / vden_s) * e[:, :-1] + ((da + db) / vden_s) * x[:, 1:-1] + (da / vden_s) * e[:, 1:]
    v = np.where(triple, x[:, 1:-1], v)
    return e, v


def cubic_step(
    points: np.ndarray, intervals: np.ndarray, closed: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(18.7.2): midpoint knot insertion for a cubic, intervals per edge.

    Returns the new points V_0, E_0, V_1, E_1, ... (closed: 2N; open: 2N - 1, ending
    with V_{N-1} = P_{N-1}) and the new intervals (two halves per edge).
    """
    p, d = points, intervals
    n, dim = p.shape
    r = np.ascontiguousarray(p.T)  # coordinates as rows
    if closed:
        # Wrap one vertex either side so every real vertex is inner.
        x = np.concatenate([r[:, -1:], r, r[:, :1], r[:, 1:2]], axis=1)
        dd = np.concatenate([d[-1:], d, d[:1]])
        e, v = _cubic_points(x, dd, d[-2:-1], d[1:2])
        # x = P_{-1}, P_0 .. P_{N-1}, P_0, P_1; edges of x: (P_{-1},P_0), (P_0,P_1), ...
        out = np.empty((dim, 2 * n))
        out[:, 0::2] = v[:, :n]
        out[:, 1::2] = e[:, 1 : n + 1]
    else:
        # Doubled end points with zero intervals beyond (module docstring).
        x = np.concatenate([r[:, :1], r, r[:, -1:]], axis=1)
        dd = np.concatenate([[0.0], d, [0.0]])
        e, v = _cubic_points(x, dd, np.zeros(1), np.zeros(1))
        out = np.empty((dim, 2 * n - 1))
        out[:, 0::2] = v  # V of P_0 .. P_{N-1}: the first and last equal the end points
        out[:, 1::2] = e[:, 1:-1]
        out[:, 0] = r[:, 0]
        out[:, -1] = r[:, -1]
    return np.ascontiguousarray(out.T), np.repeat(d / 2.0, 2)


def uniform_cubic_step(points: np.ndarray, closed: bool) -> np.ndarray:
    """(18.6.1): Q_{2i+1} = (P_i + P_{i+1}) / 2, Q_{2i} = (Q_{2i-1} + 2 P_i + Q_{2i+1}) / 4.

    Closed polygons only have the plain rule; open ones use (18.7.2) with unit intervals
    and the module's end convention.
    """
    if not closed:
        return cubic_step(points, np.ones(points.shape[0] - 1), False)[0]
    r = np.ascontiguousarray(points.T)
    e = 0.5 * (r + np.roll(r, -1, axis=1))
    out = np.empty((r.shape[0], 2 * r.shape[1]))
    out[:, 1::2] = e
    out[:, 0::2] = 0.25 * (np.roll(e, 1, axis=1) + 2.0 * r + e)
    return np.ascontiguousarray(out.T)


def _step(c: KnotCurve) -> KnotCurve:
    h = c.control()  # the rules are linear: rational curves step in homogeneous space
    if c.degree == 2:
        h, d = quadratic_step(h, c.intervals, c.closed)
    elif c.closed and np.all(c.intervals == c.intervals[0]):
        h, d = uniform_cubic_step(h, True), np.repeat(c.intervals / 2.0, 2)
    else:
        h, d = cubic_step(h, c.intervals, c.closed)
    if c.weights is None:
        return KnotCurve(c.degree, h, d, c.closed, c.levels + 1)
    w = np.ascontiguousarray(h[:, -1])
    pts = np.ascontiguousarray(h[:, :-1] / w[:, None])
    return KnotCurve(c.degree, pts, d, c.closed, c.levels + 1, w)


# Fastest decay of the bound per level assumed when predicting the levels a tol needs.
_FASTEST_DECAY = 0.125


# A knot curve keeps points, intervals and (for bounds) the homogeneous B-spline form:
# 50 M points (the corner-cutting budget) took over 3 GB; 10 M stay near 1 GB.
MAX_KNOT_CURVE_POINTS = min(MAX_CURVE_POINTS, 10_000_000)


def _budget(c: KnotCurve, levels: int) -> None:
    n = c.points.shape[0]
    if levels > 62 or n * 2**levels > MAX_KNOT_CURVE_POINTS:
        raise BudgetError(
            f"{levels} subdivision levels of a {n}-point polygon exceed the budget of "
            f"{MAX_KNOT_CURVE_POINTS:,} points; use fewer levels or a tol"
        )


def subdivide_knot_curve(curve: KnotCurve, levels: int = 1) -> KnotCurve:
    """``levels`` steps of midpoint knot insertion (the curve is unchanged, the polygon
    converges to it).

    Raises:
        ParameterError: bad levels. BudgetError: output beyond the point budget.
    """
    levels = check_cut_levels(levels)
    _budget(curve, levels)
    c = curve
    for _ in range(levels):
        c = _step(c)
    return c


def subdivide_to_tolerance(curve: KnotCurve, tol: float) -> tuple[KnotCurve, float]:
    """Subdivide until :func:`polygon_error_bound` <= tol; returns (curve, bound)."""
    if isinstance(tol, bool) or not (isinstance(tol, (int, float)) and math.isfinite(tol)) or (
        tol <= 0
    ):
        raise ParameterError(f"tol must be a number > 0, got {tol!r}")
    c = curve
    bound = polygon_error_bound(c)
    previous = math.inf
    while bound > tol:
        done = c.levels - curve.levels
        if not math.isfinite(bound):
            raise GeometryError(
                f"the polygon-to-curve bound overflowed ({bound}) after {done} levels: the "
                "coordinates are too large to subdivide to a tolerance; scale them down")
        _budget(curve, done + 1)
        if 0 < bound < previous and math.isfinite(previous):
            # refuse a tol out of reach now rather than after filling the point budget:
            # predict with a decay faster than the 1/4 per level of smooth B-splines
            # in logarithms: tol / bound underflows to 0 for a tol like 5e-324
            log_rate = min(math.log(bound) - math.log(previous), math.log(_FASTEST_DECAY))
            more = math.ceil((math.log(tol) - math.log(bound)) / log_rate)
            try:
                _budget(curve, done + more)
            except BudgetError:
                raise BudgetError(
                    f"tol = {tol:g} is out of reach: the bound is {bound:.3g} after {done} "
                    f"levels and falls by about {bound / previous:.3g} per level, so at "
                    f"least {more} more levels would be needed; use a larger tol"
                ) from None
        c = _step(c)
        previous, bound = bound, polygon_error_bound(c)
    return c, bound


# --------------------------------------------------------------------------------------
# Explicit B-spline and the polygon-to-curve bound


def _representation(c: KnotCurve, wrap: int) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Control points X (homogeneous when rational) and knots T of the curve (unclamped
    for closed curves).

    Closed: the periodic B-spline unrolled with ``wrap`` extra control points on each
    side beyond the p needed. Returns (X, T, a, b) with the domain [a, b].
    """
    p = c.degree
    pts, d = c.control(), c.intervals
    n = pts.shape[0]
    if c.closed:
        # Control j (j = 0..n+p-1) is P_{(j-1) mod n}, so that the domain [t_p, t_{n+p}]
        # starts with the piece of P_0 (quadratic) or of edge P_0 P_1 (cubic): a
        # subdivided polygon then keeps the parametrization. Knot interval q (t_{q+1} -
        # t_q) belongs to control q - 1 (quadratic) or to edge (q - 2, q - 1) (cubic).
        shift = p
        lo, hi = -wrap, n + p + wrap
        j = np.arange(lo, hi)
        x = pts[(j - 1) % n]
        m = x.shape[0]
        # knot intervals idx 0 .. m + p - 1 (relative to control lo)
        k_idx = np.arange(lo, lo + m + p)
        gaps = d[(k_idx - shift) % n]
        t = np.concatenate([[0.0], np.cumsum(gaps)])
        a, b = t[p + wrap], t[n + p + wrap]
        return x, t, float(a), float(b)
    x = np.concatenate([pts[:1], pts, pts[-1:]])
    if p == 2:
        gaps = np.concatenate([[0.0, 0.0], d, [0.0, 0.0]])
    else:
        gaps = np.concatenate([[0.0, 0.0, 0.0], d, [0.0, 0.0, 0.0]])
    t = np.concatenate([[0.0], np.cumsum(gaps)])
    return x, t, float(t[p]), float(t[x.shape[0]])


def _compress_zero_runs(curve: KnotCurve) -> KnotCurve:
    """Drop the duplicate vertices that subdividing a zero interval creates.

    Midpoint insertion into a zero interval raises that knot's multiplicity at every
    level (the curve is unchanged; the new control points coincide). A B-spline needs
    interior multiplicity <= degree, so runs longer than degree - 1 zero intervals are cut
    back by removing the coincident vertices inside them (knot removal is exact there).
    """
    p = curve.degree
    pts, d = curve.points, curve.intervals
    n = pts.shape[0]
    keep_run = p - 1  # zero intervals in a row that a B-spline can carry
    z = d == 0
    if not z.any() or z.all():
        return curve
    # Rotate a closed curve so that it starts with a non-zero interval (runs do not wrap).
    rot = int(np.flatnonzero(~z)[0]) if curve.closed else 0
    if rot:
        pts, d, z = np.roll(pts, -rot, axis=0), np.roll(d, -rot), np.roll(z, -rot)
    drop_vertex = np.zeros(n, dtype=bool)
    drop_interval = np.zeros(d.size, dtype=bool)
    edges = np.concatenate([[0], np.diff(z.astype(np.int8))])
    starts = np.flatnonzero(z & (edges == 1) | (z & (np.arange(z.size) == 0)))
    for s in starts.tolist():
        e = s
        while e < z.size and z[e]:
            e += 1
        length = e - s
        if length <= keep_run:
            continue
        # quadratic: vertices s..e-1 coincide, keep s; cubic: edges s..e-1, the
        # vertices s+1..e-1 coincide, keep s+1.
        first = s if p == 2 else s + 1
        extra = np.arange(first + 1, first + 1 + length - keep_run)
        ref = pts[first % n]
        scale = 1e-9 * max(1.0, float(np.abs(pts).max()))
        if np.any(np.linalg.norm(pts[extra % n] - ref, axis=1) > scale):
            raise ParameterError(
                f"knot intervals {s}..{e - 1} are 0 but their vertices differ: a knot of "
                f"multiplicity {length + p - 1} > degree {p}"
            )
        drop_vertex[extra % n] = True
        drop_interval[np.arange(s + keep_run, e)] = True
    pts = pts[~drop_vertex]
    d = d[~drop_interval]
    w = None
    if curve.weights is not None:
        w = np.ascontiguousarray((np.roll(curve.weights, -rot) if rot else curve.weights)
                                 [~drop_vertex])
    return KnotCurve(p, np.ascontiguousarray(pts), np.ascontiguousarray(d), curve.closed,
                     curve.levels, w)


def _curve(p: int, knots: np.ndarray, x: np.ndarray, rational: bool) -> BSplineCurve:
    """A BSplineCurve from (possibly homogeneous) control points."""
    if not rational:
        return BSplineCurve(p, knots, x)
    w = x[:, -1]
    return BSplineCurve(p, knots, x[:, :-1] / w[:, None], w)


def to_bspline(curve: KnotCurve) -> BSplineCurve:
    """The explicit B-spline: degree, clamped knot vector (multiplicity p + 1 at the
    ends), control points (and weights when rational). Same curve as the polygon's limit.
    """
    p = curve.degree
    rational = curve.weights is not None
    curve = _compress_zero_runs(curve)
    if curve.closed:
        # Clamp: raise the domain ends to multiplicity p, keep what lies between.
        x, t, a, b = _representation(curve, 1)
        c = _curve(p, t, x, rational)
        for end in (a, b):
            have = int(np.sum(c.knots == end))
            if have < p:
                c = c.insert_knot(end, p - have)
        kn = c.knots
        # With knot a of multiplicity p starting at index s, C(a) is control s - 1.
        first_a = int(np.flatnonzero(kn == a)[0])
        first_b = int(np.flatnonzero(kn == b)[0])
        keep = slice(first_a - 1, first_b)
        inner = kn[(kn > a) & (kn < b)]
        knots = np.concatenate([[a] * (p + 1), inner, [b] * (p + 1)])
        w = None if c.weights is None else c.weights[keep]
        return BSplineCurve(p, knots - a, c.points[keep], w)
    x, t, a, b = _representation(curve, 0)
    # Open: drop controls whose basis vanishes (end knots of multiplicity > p + 1).
    while t[p + 1] == t[0] and x.shape[0] > p + 1:
        x, t = x[1:], t[1:]
    while t[-p - 2] == t[-1] and x.shape[0] > p + 1:
        x, t = x[:-1], t[:-1]
    return _curve(p, t, x, rational)


def polygon_error_bound(curve: KnotCurve) -> float:
    """A guaranteed bound on the distance between the polygon and the curve (module doc).

    INF when the coordinates are too large for the bound to be computed (overflow).
    """
    with np.errstate(over="ignore", invalid="ignore"):
        return _polygon_error_bound(curve)


def _polygon_error_bound(curve: KnotCurve) -> float:
    p = curve.degree
    x, t, a, b = _representation(curve, p + 2)
    m = x.shape[0]
    # Greville abscissae xi_j = (t_{j+1} + ... + t_{j+p}) / p (summed term by term, not
    # by differences of a cumulative sum, which would lose digits on long knot vectors).
    xi = t[1 : m + 1].copy()
    for q in range(2, p + 1):
        xi += t[q : m + q]
    xi /= p
    i = np.arange(m - 1)
    width = xi[1:] - xi[:-1]
    live = (width > 0) & (xi[1:] > a) & (xi[:-1] < b)
    i = i[live]
    if i.size == 0:
        return 0.0
    rows = np.ascontiguousarray(x.T)  # coordinates as rows: long 1-D loops
    xi0, xi1 = xi[i], xi[i + 1]
    p0 = rows[:, i]
    slope = (rows[:, i + 1] - p0) / width[live]
    bound = 0.0
    for o in range(-p, p + 2):
        jc = np.clip(i + o, 0, m - 1)
        # Active: the support (t_j, t_{j+p+1}) of N_j meets the piece (xi_i, xi_{i+1}).
        ok = (i + o >= 0) & (i + o < m)
        ok &= (t[jc] < xi1) & (t[np.minimum(jc + p + 1, t.size - 1)] > xi0)
        if not ok.any():
            continue
        dev2 = np.zeros(i.size)
        offset = xi[jc] - xi0
        for c in range(rows.shape[0]):
            diff = rows[c, jc] - p0[c] - offset * slope[c]
            dev2 += diff * diff
        d = float(np.sqrt(dev2[ok].max()))
        # NaN (overflow at huge coordinates) must not be dropped by max(): no bound then
        bound = math.inf if math.isnan(d) else max(bound, d)
    if curve.weights is not None:
        # The bound above is in homogeneous space, |L_H(t) - C_H(t)| <= delta. Segments
        # project to segments, so the Cartesian polygon is the projection of L_H, and
        # |h1/w1 - h2/w2| <= (|h1 - h2| + |h2/w2| |w1 - w2|) / w1 gives
        # |L(t) - C(t)| <= delta (1 + max |P|) / min w (C lies in the hull of the P).
        radius = float(np.linalg.norm(curve.points, axis=1).max())
        bound *= (1.0 + radius) / float(curve.weights.min())
    return bound
