"""Knot-interval B-spline curve subdivision (18.6.1, 18.7.1, 18.7.2) against independent facts.

References written here, not taken from the module: a Boehm knot-insertion routine, the
B-spline of a polygon built from the definition of the intervals (quadratic: the piece
whose middle control point is P_i has length d_i; cubic: the piece in the middle of edge
P_i P_{i+1} has length d_i; open polygons: clamped, end points doubled as in 18.1)
evaluated with scipy.interpolate.BSpline, and the limit-point rules of uniform B-splines.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.spatial import cKDTree

from cgdsl.errors import BudgetError, GeometryError, ParameterError
from cgdsl.kernel.curves.corner_cutting import corner_cut
from cgdsl.kernel.curves.knot_curves import (
    cubic_step,
    knot_curve,
    polygon_error_bound,
    quadratic_step,
    subdivide_knot_curve,
    subdivide_to_tolerance,
    to_bspline,
    uniform_cubic_step,
)

RNG = np.random.default_rng(187)


def reference(points: np.ndarray, d: np.ndarray, p: int, closed: bool):
    """(scipy BSpline, domain length): the curve the intervals define, from the definition."""
    if closed:
        n, w = len(points), 3
        ctrl = points[np.arange(-w, n + w) % n]
        m = np.arange(len(ctrl) + p)  # knot interval m = t_{m+1} - t_m
        gaps = d[(m - w - (1 if p == 2 else 2)) % n]
        t = np.concatenate([[0.0], np.cumsum(gaps)])
        start = w + 1 if p == 2 else w + 2  # the piece of P_0 / of edge P_0 P_1
        t = t - t[start]
        return BSpline(t, ctrl, p), float(d.sum())
    ctrl = np.concatenate([points[:1], points, points[-1:]])
    c = np.cumsum(d)
    t = np.concatenate([np.zeros(p + 1), c[:-1], np.full(p + 1, c[-1])])
    return BSpline(t, ctrl, p), float(c[-1])


def boehm(t: np.ndarray, ctrl: np.ndarray, p: int, u: float) -> tuple[np.ndarray, np.ndarray]:
    """Insert knot u once (Boehm 1980), any existing multiplicity."""
    k = int(np.searchsorted(t, u, side="right") - 1)
    n = len(ctrl)
    new = np.empty((n + 1, ctrl.shape[1]))
    for i in range(n + 1):
        if i <= k - p:
            a = 1.0
        elif i >= k + 1:
            a = 0.0
        else:
            den = t[i + p] - t[i]
            a = 0.0 if u == t[i] else (u - t[i]) / den
        prev = ctrl[i - 1] if i >= 1 else ctrl[0]
        cur = ctrl[i] if i < n else ctrl[-1]
        new[i] = (1 - a) * prev + a * cur
    return np.insert(t, k + 1, u), new


def intervals_for(p: int, n: int, closed: bool, lo: float = 0.2, hi: float = 3.0) -> np.ndarray:
    m = n if (p == 2 or closed) else n - 1
    return RNG.uniform(lo, hi, m)


# ------------------------------------------------------------------------------------
# One step = midpoint knot insertion


@pytest.mark.parametrize(
    "p, zeros",
    # two adjacent zero vertex intervals (quadratic) are refused: multiplicity 3
    [(2, ()), (2, (3,)), (3, ()), (3, (3,)), (3, (3, 4))],
)
def test_open_step_equals_boehm_midpoint_insertion(p, zeros):
    for _ in range(5):
        n = 8
        pts = RNG.normal(size=(n, int(RNG.integers(2, 4))))
        d = intervals_for(p, n, False)
        d[list(zeros)] = 0.0
        ref, _ = reference(pts, d, p, False)
        t, ctrl = ref.t, ref.c
        c = np.cumsum(np.concatenate([[0.0], d]))
        for u in ((c[:-1] + c[1:]) / 2)[::-1]:  # right to left: indices stay valid
            t, ctrl = boehm(t, ctrl, p, float(u))
        step = (quadratic_step if p == 2 else cubic_step)(pts, d, False)[0]
        ext = np.concatenate([step[:1], step, step[-1:]])
        assert ext.shape == ctrl.shape
        assert np.abs(ext - ctrl).max() < 1e-12


@pytest.mark.parametrize("p", [2, 3])
@pytest.mark.parametrize("closed", [True, False])
def test_subdivided_polygon_defines_the_same_curve(p, closed):
    for zeros in ((), (2,)):
        n = 7
        pts = RNG.normal(size=(n, 2))
        d = intervals_for(p, n, closed)
        d[list(zeros)] = 0.0
        ref, length = reference(pts, d, p, closed)
        c1 = subdivide_knot_curve(knot_curve(pts, degree=p, closed=closed, intervals=d), 1)
        assert np.allclose(c1.intervals, np.repeat(d / 2, 2))
        ref1, length1 = reference(c1.points, c1.intervals, p, closed)
        ts = np.linspace(0, length, 301)
        assert length1 == pytest.approx(length)
        assert np.abs(ref(ts) - ref1(ts)).max() < 1e-12


def test_uniform_quadratic_is_chaikin():
    for closed in (True, False):
        pts = RNG.normal(size=(6, 3))
        c = subdivide_knot_curve(knot_curve(pts, degree=2, closed=closed), 4)
        assert np.abs(c.points - corner_cut(pts, closed=closed, levels=4)).max() < 1e-14


def test_nonuniform_quadratic_is_corner_cutting_with_interval_ratios():
    # (18.7.1) is the cut (18.1.1) with mu_i = d_i / (2 (d_i + d_{i+1})) and
    # lam_{i+1} = d_{i+1} / (2 (d_i + d_{i+1})) on every edge
    for closed in (True, False):
        pts = RNG.normal(size=(6, 2))
        d = RNG.uniform(0.2, 3.0, 6)
        dn = np.roll(d, -1)
        mu = d / (2 * (d + dn))
        lam = np.roll(dn / (2 * (d + dn)), 1)
        if not closed:
            mu[-1], lam[0] = 0.25, 0.25  # unused at the ends
        ref = corner_cut(pts, closed=closed, lam=lam, mu=mu, levels=1)
        assert np.abs(quadratic_step(pts, d, closed)[0] - ref).max() < 1e-15


def test_uniform_cubic_rule_18_6_1_and_limit_points():
    n = 8
    pts = RNG.normal(size=(n, 2))
    q = uniform_cubic_step(pts, True)
    for i in range(n):  # (18.6.1) written out
        e_prev = (pts[i - 1] + pts[i]) / 2
        e = (pts[i] + pts[(i + 1) % n]) / 2
        assert np.allclose(q[2 * i + 1], e, atol=1e-15)
        assert np.allclose(q[2 * i], (e_prev + 2 * pts[i] + e) / 4, atol=1e-15)
    k = 3
    fine = pts
    for _ in range(k):
        fine = uniform_cubic_step(fine, True)
    # uniform cubic B-spline: the curve at the knot of vertex j is (P_{j-1} + 4 P_j + P_{j+1}) / 6
    lim = (np.roll(fine, 1, axis=0) + 4 * fine + np.roll(fine, -1, axis=0)) / 6
    ref, _ = reference(pts, np.ones(n), 3, True)
    # edge 0's piece starts at t = 0, so vertex j of level k (the knot between the
    # pieces of edges j - 1 and j) is at t = j 2^-k
    at_knots = ref(np.arange(len(fine)) / 2**k)
    assert np.abs(lim - at_knots).max() < 1e-12
    # the generic path (unit intervals) is the same rule
    c = subdivide_knot_curve(knot_curve(pts, degree=3, closed=True), k)
    assert np.abs(c.points - fine).max() < 1e-14


def test_step_formulas_as_printed():
    # (18.7.1) and (18.7.2) written out index by index (closed polygon)
    n = 6
    pts = RNG.normal(size=(n, 2))
    d = RNG.uniform(0.3, 2, n)
    q, _ = quadratic_step(pts, d, True)
    for i in range(n):
        j = (i + 1) % n
        den = 2 * (d[i] + d[j])
        assert np.allclose(q[2 * i + 1], ((d[i] + 2 * d[j]) * pts[i] + d[i] * pts[j]) / den)
        assert np.allclose(
            q[(2 * i + 2) % (2 * n)], (d[j] * pts[i] + (2 * d[i] + d[j]) * pts[j]) / den
        )
    c, _ = cubic_step(pts, d, True)
    for i in range(n):
        j, h = (i + 1) % n, (i - 1) % n
        e = ((d[i] + 2 * d[j]) * pts[i] + (d[i] + 2 * d[h]) * pts[j]) / (2 * (d[h] + d[i] + d[j]))
        assert np.allclose(c[2 * i + 1], e)
        g = (i - 2) % n
        e_prev = ((d[h] + 2 * d[i]) * pts[h] + (d[h] + 2 * d[g]) * pts[i]) / (
            2 * (d[g] + d[h] + d[i])
        )
        v = (d[i] * e_prev + (d[h] + d[i]) * pts[i] + d[h] * e) / (2 * (d[h] + d[i]))
        assert np.allclose(c[2 * i], v)


# ------------------------------------------------------------------------------------
# Zero intervals: corners and cusps


def _turn_at(poly: np.ndarray, x: np.ndarray) -> float:
    i = int(np.argmin(np.linalg.norm(poly - x, axis=1)))
    j = i
    while j + 1 < len(poly) and np.linalg.norm(poly[j + 1] - x) < 1e-13:
        j += 1
    a, b = poly[i] - poly[i - 1], poly[(j + 1) % len(poly)] - poly[j]
    return math.degrees(abs(math.atan2(a[0] * b[1] - a[1] * b[0], a @ b)))


def test_zero_interval_quadratic_gives_a_corner_at_the_vertex():
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    d = np.array([1.0, 0.0, 1.0, 1.0])
    c = subdivide_knot_curve(knot_curve(pts, degree=2, closed=True, intervals=d), 8)
    assert np.min(np.linalg.norm(c.points - pts[1], axis=1)) == 0.0  # interpolated
    assert _turn_at(c.points, pts[1]) == pytest.approx(90.0, abs=1e-9)  # the corner stays
    b = to_bspline(c)
    assert np.abs(b.evaluate(1.0) - pts[1]).max() < 1e-14  # the double knot is at t = 1


def test_zero_intervals_cubic_one_is_smooth_two_make_a_corner():
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [-1.0, 1.0]])
    two = knot_curve(pts, degree=3, closed=True, intervals=[1.0, 0.0, 0.0, 1.0, 1.0])
    c = subdivide_knot_curve(two, 8)
    assert np.min(np.linalg.norm(c.points - pts[2], axis=1)) < 1e-14  # through P_2
    assert _turn_at(c.points, pts[2]) == pytest.approx(90.0, abs=1e-6)
    one = subdivide_knot_curve(
        knot_curve(pts, degree=3, closed=True, intervals=[1.0, 0.0, 1.0, 1.0, 1.0]), 10
    )
    e = one.points[1:] - one.points[:-1]
    e = e[np.linalg.norm(e, axis=1) > 1e-14]
    ang = np.degrees(
        np.abs(
            np.arctan2(
                e[:-1, 0] * e[1:, 1] - e[:-1, 1] * e[1:, 0], np.einsum("ij,ij->i", e[:-1], e[1:])
            )
        )
    )
    assert ang.max() < 2.0  # a double knot of a cubic is C1: no corner anywhere


# ------------------------------------------------------------------------------------
# Explicit B-spline and the polygon bound


@pytest.mark.parametrize("p", [2, 3])
@pytest.mark.parametrize("closed", [True, False])
def test_to_bspline_is_the_reference_curve(p, closed):
    for zeros in ((), (0,), (3,)):
        n = 7
        pts = RNG.normal(size=(n, 3))
        d = intervals_for(p, n, closed)
        d[list(zeros)] = 0.0
        curve = knot_curve(pts, degree=p, closed=closed, intervals=d)
        ref, length = reference(pts, d, p, closed)
        # (scipy evaluates the right end of a repeated zero-length span as 0: stay inside)
        ts = np.linspace(0, length * (1 - 1e-13), 257)
        for c in (curve, subdivide_knot_curve(curve, 4)):
            b = to_bspline(c)
            assert b.degree == p
            assert np.all(b.knots[: p + 1] == b.knots[0]) and np.all(
                b.knots[-p - 1 :] == b.knots[-1]
            )
            assert b.domain == pytest.approx((0.0, length))
            assert np.abs(b.evaluate(ts) - ref(ts)).max() < 1e-11
            # and scipy agrees on the returned knots/points
            assert np.abs(BSpline(b.knots, b.points, p)(ts) - ref(ts)).max() < 1e-11


@pytest.mark.parametrize("p", [2, 3])
def test_polygon_error_bound_holds(p):
    worst = 0.0
    for trial in range(12):
        closed = bool(trial % 2)
        n = int(RNG.integers(4, 9))
        pts = RNG.normal(size=(n, 2))
        d = intervals_for(p, n, closed, 0.1, 5.0)
        if trial % 3 == 0:
            d[1] = 0.0
        curve = knot_curve(pts, degree=p, closed=closed, intervals=d)
        for levels in (0, 2):
            c = subdivide_knot_curve(curve, levels)
            bound = polygon_error_bound(c)
            ref, length = reference(pts, d, p, closed)
            dense = ref(np.linspace(0, length, 4000))
            poly = np.concatenate([c.points, c.points[:1]]) if closed else c.points
            seg = np.linspace(0, 1, 40)[:, None, None]
            samples = (poly[:-1] + seg * (poly[1:] - poly[:-1])).reshape(-1, 2)
            dist = max(
                cKDTree(dense).query(samples)[0].max(), cKDTree(samples).query(dense)[0].max()
            )
            assert dist <= bound + 1e-3 * bound  # samples over-estimate by ~1e-3
            worst = max(worst, dist / bound)
    assert worst > 0.05  # the bound is not vacuous


def test_subdivide_to_tolerance():
    pts = RNG.normal(size=(6, 2))
    c, bound = subdivide_to_tolerance(knot_curve(pts, degree=3, closed=True), 1e-4)
    assert bound <= 1e-4 and c.levels >= 1
    assert (
        polygon_error_bound(
            subdivide_knot_curve(knot_curve(pts, degree=3, closed=True), c.levels - 1)
        )
        > 1e-4
    )


# ------------------------------------------------------------------------------------
# Bad input


def test_bad_input():
    pts = RNG.normal(size=(5, 2))
    with pytest.raises(ParameterError, match="needs 4 knot intervals"):
        knot_curve(pts, degree=3, closed=False, intervals=[1, 1, 1])
    with pytest.raises(ParameterError, match="negative"):
        knot_curve(pts, degree=2, closed=True, intervals=[1, -1, 1, 1, 1])
    with pytest.raises(ParameterError, match="not finite"):
        knot_curve(pts, degree=2, closed=True, intervals=[1, math.nan, 1, 1, 1])
    with pytest.raises(ParameterError, match="multiplicity 3"):
        knot_curve(pts, degree=2, closed=True, intervals=[0, 1, 1, 1, 0])  # wraps
    with pytest.raises(ParameterError, match="multiplicity 4"):
        knot_curve(pts, degree=3, closed=False, intervals=[1, 0, 0, 0])
    with pytest.raises(ParameterError, match="degree"):
        knot_curve(pts, degree=4, closed=True)
    with pytest.raises(GeometryError):
        knot_curve([[0, 0], [math.inf, 1], [1, 1]], degree=2, closed=True)
    with pytest.raises(BudgetError):
        subdivide_knot_curve(knot_curve(pts, degree=2, closed=True), 10**6)
    with pytest.raises(ParameterError):
        subdivide_to_tolerance(knot_curve(pts, degree=2, closed=True), 0.0)


# ------------------------------------------------------------------------------------
# Rational curves: the rules on homogeneous points


def _circle() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = math.sqrt(0.5)
    pts = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1.0]])
    weights = np.array([1, s, 1, s, 1, s, 1, s])
    # the edge midpoints carry zero intervals: double knots, the curve passes through them
    intervals = np.array([0, 1, 0, 1, 0, 1, 0, 1.0])
    return pts, weights, intervals


def test_rational_quadratic_circle_is_exact_at_every_level():
    pts, w, d = _circle()
    c = knot_curve(pts, degree=2, closed=True, intervals=d, weights=w)
    ts = np.linspace(0, 4, 1001)
    for levels in (0, 1, 5):
        f = subdivide_knot_curve(c, levels)
        b = to_bspline(f)
        assert b.rational
        assert np.abs(np.linalg.norm(b.evaluate(ts), axis=1) - 1).max() < 1e-12
        # the polygon is within its bound of the circle (vertices and edge midpoints)
        bound = polygon_error_bound(f)
        q = f.points
        mids = 0.5 * (q + np.roll(q, -1, axis=0))
        dev = np.abs(np.linalg.norm(np.r_[q, mids], axis=1) - 1).max()
        assert dev <= bound
        assert bound <= 4.5 * 4.0**-levels  # second order: a quarter per level
    # independent: homogeneous points through scipy, then divided by the weight
    ref, _ = reference(np.c_[pts * w[:, None], w], d, 2, True)
    h = ref(ts[:-1])
    assert np.abs(h[:, :2] / h[:, 2:] - to_bspline(c).evaluate(ts[:-1])).max() < 1e-12


def test_rational_cubic_matches_homogeneous_reference():
    n = 6
    pts = RNG.normal(size=(n, 3))
    w = RNG.uniform(0.5, 2.0, n)
    for closed in (True, False):
        d = intervals_for(3, n, closed)
        c = knot_curve(pts, degree=3, closed=closed, intervals=d, weights=w)
        ref, length = reference(np.c_[pts * w[:, None], w], d, 3, closed)
        ts = np.linspace(0, length * (1 - 1e-13), 301)
        h = ref(ts)
        for f in (c, subdivide_knot_curve(c, 3)):
            assert np.abs(to_bspline(f).evaluate(ts) - h[:, :3] / h[:, 3:]).max() < 1e-11


def test_bad_weights():
    pts, w, d = _circle()
    with pytest.raises(ParameterError, match="weights"):
        knot_curve(pts, degree=2, closed=True, intervals=d, weights=w[:3])
    with pytest.raises(ParameterError, match="weight 1"):
        knot_curve(pts, degree=2, closed=True, intervals=d, weights=[1, 0, 1, 1, 1, 1, 1, 1])


# ------------------------------------------------------------------------------------
# The explicit B-spline is a valid OCCT curve (what the exact STEP writer hands on)


def _occ(b):
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array1OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    pts = np.c_[b.points, np.zeros(len(b.points))] if b.dim == 2 else b.points
    poles = TColgp_Array1OfPnt(1, len(pts))
    for i, q in enumerate(pts, start=1):
        poles.SetValue(i, gp_Pnt(*map(float, q)))
    values, mults = np.unique(b.knots, return_counts=True)
    kn = TColStd_Array1OfReal(1, len(values))
    mu = TColStd_Array1OfInteger(1, len(values))
    for i, (v, m) in enumerate(zip(values, mults), start=1):
        kn.SetValue(i, float(v))
        mu.SetValue(i, int(m))
    if b.weights is None:
        return Geom_BSplineCurve(poles, kn, mu, b.degree)
    w = TColStd_Array1OfReal(1, len(pts))
    for i, x in enumerate(b.weights, start=1):
        w.SetValue(i, float(x))
    return Geom_BSplineCurve(poles, w, kn, mu, b.degree)


def test_explicit_bspline_is_a_valid_occt_curve():
    pytest.importorskip("OCP.Geom")
    pts, w, d = _circle()
    curves = [
        knot_curve(pts, degree=2, closed=True, intervals=d, weights=w),
        knot_curve(
            RNG.normal(size=(7, 3)), degree=3, closed=True, intervals=[1, 2, 0, 0, 1, 0.5, 1]
        ),
        knot_curve(RNG.normal(size=(6, 2)), degree=2, closed=False, intervals=[1, 0, 1, 2, 0, 1]),
    ]
    for curve in curves:
        # the reference works on homogeneous points when the curve is rational
        h = curve.control()
        ref, length = reference(h, curve.intervals, curve.degree, curve.closed)
        ts = np.linspace(0, length * (1 - 1e-13), 97)
        want = ref(ts)
        if curve.weights is not None:
            want = want[:, :-1] / want[:, -1:]
        for c in (curve, subdivide_knot_curve(curve, 2)):
            occ = _occ(to_bspline(c))
            got = np.array([[occ.Value(float(t)).Coord(k) for k in (1, 2, 3)] for t in ts])
            assert np.abs(got[:, : want.shape[1]] - want).max() < 1e-11
            assert occ.IsClosed() == curve.closed
