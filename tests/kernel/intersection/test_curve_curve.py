"""Curve/curve intersection (11.6.1): constructed crossings, tangency, overlap, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.kernel.bspline.splines import BSplineCurve, bezier_curve
from cgdsl.kernel.intersection.curve_curve import intersect_curves


def graph_curve(rng: np.random.Generator, n: int = 9, amp: float = 1.0) -> BSplineCurve:
    xs = np.linspace(0, 1, n)
    ys = amp * rng.normal(size=n)
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n - 2)[1:-1], [1.0] * 4]
    return BSplineCurve(3, knots, np.c_[xs, ys])


def mirror(c: BSplineCurve) -> BSplineCurve:
    return BSplineCurve(c.degree, c.knots, c.points * [1, -1], c.weights)


def test_curve_and_mirror_cross_exactly_at_the_zeros() -> None:
    # y(t) and -y(t) over the same x(t) cross exactly where y(t) = 0 (x(t) is monotone):
    # the crossings are found independently as sign changes of scipy's BSpline.
    from scipy.interpolate import BSpline
    from scipy.optimize import brentq

    rng = np.random.default_rng(0)
    for _ in range(8):
        c = graph_curve(rng)
        y = BSpline(c.knots, c.points[:, 1], 3)
        ts = np.linspace(0, 1, 4001)
        sv = y(ts)
        roots = [
            brentq(y, ts[k], ts[k + 1], xtol=1e-14)
            for k in np.flatnonzero(np.sign(sv[:-1]) * np.sign(sv[1:]) < 0)
        ]
        res = intersect_curves(c, mirror(c), tol=1e-9)
        assert res.count == len(roots)
        assert np.allclose(np.sort(res.params[:, 0]), roots, atol=1e-7)
        assert np.allclose(res.params[:, 0], res.params[:, 1], atol=1e-7)
        assert not res.tangential.any()
        assert res.overlaps == ()


def test_points_are_within_tol_of_both_curves_3d_rational() -> None:
    rng = np.random.default_rng(1)
    for _ in range(5):
        p1 = rng.normal(size=(6, 3))
        p2 = rng.normal(size=(5, 3))
        # make them cross: shift curve 2 so that one of its points is on curve 1
        c1 = BSplineCurve(3, [0, 0, 0, 0, 0.4, 0.6, 1, 1, 1, 1], p1, rng.uniform(0.5, 2, 6))
        c2 = BSplineCurve(2, [0, 0, 0, 0.5, 0.7, 1, 1, 1], p2, rng.uniform(0.5, 2, 5))
        target = c1.evaluate(0.37)
        c2 = BSplineCurve(2, c2.knots, c2.points - c2.evaluate(0.61) + target, c2.weights)
        res = intersect_curves(c1, c2, tol=1e-8)
        assert res.count >= 1
        d = np.linalg.norm(c1.evaluate(res.params[:, 0]) - c2.evaluate(res.params[:, 1]), axis=1)
        assert d.max() <= 1e-8
        assert np.min(np.abs(res.params[:, 0] - 0.37) + np.abs(res.params[:, 1] - 0.61)) < 1e-6


def test_tangential_contact_is_flagged() -> None:
    parabola = bezier_curve([[-1, 1], [0, -1], [1, 1]])  # y = x^2, touches y = 0 at 0
    line = bezier_curve([[-2, 0], [2, 0]])
    res = intersect_curves(parabola, line, tol=1e-8)
    assert res.count == 1
    assert res.tangential[0]
    assert np.allclose(res.points[0], [0, 0], atol=1e-4)


def test_overlap_reported_as_intervals() -> None:
    rng = np.random.default_rng(2)
    c = graph_curve(rng)
    same = c.insert_knot(0.33)  # the same curve, other control points
    res = intersect_curves(c, same, tol=1e-6)
    assert res.count == 0
    assert len(res.overlaps) == 1
    (s0, s1), (t0, t1) = res.overlaps[0]
    assert s0 == pytest.approx(0, abs=1e-9) and s1 == pytest.approx(1, abs=1e-9)
    # A partial overlap: the second half of a line against the whole line.
    a = bezier_curve([[0, 0], [2, 2]])
    b = bezier_curve([[1, 1], [3, 3]])
    res = intersect_curves(a, b, tol=1e-7)
    assert len(res.overlaps) == 1
    (s0, s1), (t0, t1) = res.overlaps[0]
    assert (s0, s1) == pytest.approx((0.5, 1.0), abs=1e-6)
    assert (t0, t1) == pytest.approx((0.0, 0.5), abs=1e-6)


def test_disjoint_curves() -> None:
    a = bezier_curve([[0, 0], [1, 1], [2, 0]])
    b = bezier_curve([[0, 2], [1, 3], [2, 2]])
    res = intersect_curves(a, b, tol=1e-6)
    assert res.count == 0 and res.overlaps == ()


@pytest.mark.parametrize("tol", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_tolerance(tol: float) -> None:
    a = bezier_curve([[0, 0], [1, 1]])
    with pytest.raises(ParameterError):
        intersect_curves(a, a, tol=tol)


def test_bad_arguments() -> None:
    with pytest.raises(GeometryError):
        intersect_curves("not a curve", bezier_curve([[0, 0], [1, 1]]))  # type: ignore[arg-type]


def test_tolerance_as_large_as_the_curves_is_refused() -> None:
    a = bezier_curve([[0, 0], [1, 1]])
    b = bezier_curve([[0, 1], [1, 0]])
    with pytest.raises(ParameterError):
        intersect_curves(a, b, tol=100.0)


def wiggly_pair(n: int, seed: int) -> tuple[BSplineCurve, BSplineCurve]:
    # Two graphs over the same x(t) (same knots, same x poles, x(t) increasing): they
    # cross exactly where (y1 - y2)(t) = 0, with s = t.
    rng = np.random.default_rng(seed)
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n - 2)[1:-1], [1.0] * 4]
    x = np.linspace(0, 1, n)
    return tuple(  # type: ignore[return-value]
        BSplineCurve(3, knots, np.c_[x, off + 0.3 * rng.uniform(-1, 1, n)]) for off in (0, 0.02)
    )


def scipy_roots(f, a: float, b: float, samples: int = 200_001) -> np.ndarray:
    from scipy.optimize import brentq

    ts = np.linspace(a, b, samples)
    sv = f(ts)
    ks = np.flatnonzero(np.sign(sv[:-1]) * np.sign(sv[1:]) < 0)
    return np.array([brentq(f, ts[k], ts[k + 1], xtol=1e-15) for k in ks])


@pytest.mark.parametrize("n, seed", [(16, 1), (16, 7), (64, 15), (64, 4), (128, 5), (256, 8)])
def test_many_crossings_match_scipy_roots(n: int, seed: int) -> None:
    from scipy.interpolate import BSpline

    c1, c2 = wiggly_pair(n, seed)
    dy = BSpline(c1.knots, c1.points[:, 1] - c2.points[:, 1], 3)
    roots = scipy_roots(dy, 0.0, 1.0)
    res = intersect_curves(c1, c2, tol=1e-6)
    assert res.count == len(roots) > 2
    assert np.allclose(res.params[:, 0], roots, atol=1e-9)
    assert np.allclose(res.params[:, 1], roots, atol=1e-9)
    d = np.linalg.norm(res.points - BSpline(c1.knots, c1.points, 3)(res.params[:, 0]), axis=1)
    assert d.max() <= 1e-6
    assert not res.tangential.any() and res.overlaps == ()


@pytest.mark.parametrize("n, seed", [(16, 15), (64, 15)])
def test_every_occt_intersection_is_found(n: int, seed: int) -> None:
    pytest.importorskip("OCP")
    from OCP.Geom2d import Geom2d_BSplineCurve
    from OCP.Geom2dAPI import Geom2dAPI_InterCurveCurve
    from OCP.gp import gp_Pnt2d
    from OCP.TColgp import TColgp_Array1OfPnt2d
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    def occ(c: BSplineCurve):
        poles = TColgp_Array1OfPnt2d(1, len(c.points))
        for i, p in enumerate(c.points):
            poles.SetValue(i + 1, gp_Pnt2d(float(p[0]), float(p[1])))
        vals, mult = np.unique(c.knots, return_counts=True)
        kv, km = TColStd_Array1OfReal(1, len(vals)), TColStd_Array1OfInteger(1, len(vals))
        for i, (v, m) in enumerate(zip(vals, mult)):
            kv.SetValue(i + 1, float(v))
            km.SetValue(i + 1, int(m))
        return Geom2d_BSplineCurve(poles, kv, km, c.degree)

    c1, c2 = wiggly_pair(n, seed)
    inter = Geom2dAPI_InterCurveCurve(occ(c1), occ(c2), 1e-6)
    theirs = np.array([[inter.Point(i).X(), inter.Point(i).Y()]
                       for i in range(1, inter.NbPoints() + 1)])
    res = intersect_curves(c1, c2, tol=1e-6)
    assert len(theirs) > 2
    for q in theirs:
        assert np.linalg.norm(res.points - q, axis=1).min() <= 1e-6


def circle(cx: float, cy: float, r: float) -> BSplineCurve:
    # the full circle as a rational quadratic with 9 poles
    w = np.sqrt(0.5)
    unit = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]])
    return BSplineCurve(2, [0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4], [cx, cy] + r * unit,
                        [1, w, 1, w, 1, w, 1, w, 1])


@pytest.mark.parametrize("c", [0.0, 0.3, -0.9, 1.5])
def test_circle_and_line_meet_at_the_analytic_points(c: float) -> None:
    # c = 0 meets the circle at its seam (s = 0 = 4): one point there, not two
    line = bezier_curve([[-3, c], [3, c]])
    for res in (intersect_curves(circle(0.0, 0.0, 1.5), line, tol=1e-9),
                intersect_curves(line, circle(0.0, 0.0, 1.5), tol=1e-9)):
        if abs(c) < 1.5:
            x = np.sqrt(1.5**2 - c * c)
            assert res.count == 2 and not res.tangential.any()
            assert np.allclose(np.sort(res.points[:, 0]), [-x, x], atol=1e-9)
            assert np.allclose(res.points[:, 1], c, atol=1e-9)
        else:  # the tangent y = r touches at (0, r)
            assert res.count == 1 and res.tangential[0]
            assert np.allclose(res.points[0], [0, 1.5], atol=1e-4)


def test_two_circles_meet_at_the_analytic_points() -> None:
    res = intersect_curves(circle(0, 0, 1), circle(1, 0, 1), tol=1e-10)
    assert res.count == 2
    pts = res.points[np.argsort(res.points[:, 1])]
    assert np.allclose(pts, [[0.5, -np.sqrt(0.75)], [0.5, np.sqrt(0.75)]], atol=1e-10)
    # tangent circles (external contact at (2, 0))
    res = intersect_curves(circle(0, 0, 1), circle(3, 0, 2), tol=1e-9)
    assert res.count == 1 and res.tangential[0]
    assert np.allclose(res.points[0], [1, 0], atol=1e-4)


def test_random_pairs_cover_occt_and_lie_on_both_curves() -> None:
    # Random 2D curves (degree 2-3, up to 11 poles, some rational) crossing each other
    # and themselves: every OCCT intersection is among ours, and each of ours lies on
    # both curves (evaluated by scipy) at distinct parameters. (OCCT misses some.)
    pytest.importorskip("OCP")
    from OCP.Geom2d import Geom2d_BSplineCurve
    from OCP.Geom2dAPI import Geom2dAPI_InterCurveCurve
    from OCP.gp import gp_Pnt2d
    from OCP.TColgp import TColgp_Array1OfPnt2d
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal
    from scipy.interpolate import BSpline

    def occ(c: BSplineCurve):
        poles = TColgp_Array1OfPnt2d(1, len(c.points))
        for i, p in enumerate(c.points):
            poles.SetValue(i + 1, gp_Pnt2d(float(p[0]), float(p[1])))
        vals, mult = np.unique(c.knots, return_counts=True)
        kv, km = TColStd_Array1OfReal(1, len(vals)), TColStd_Array1OfInteger(1, len(vals))
        for i, (v, m) in enumerate(zip(vals, mult)):
            kv.SetValue(i + 1, float(v))
            km.SetValue(i + 1, int(m))
        if c.weights is None:
            return Geom2d_BSplineCurve(poles, kv, km, c.degree)
        w = TColStd_Array1OfReal(1, len(c.points))
        for i, x in enumerate(c.weights):
            w.SetValue(i + 1, float(x))
        return Geom2d_BSplineCurve(poles, w, kv, km, c.degree)

    def on_curve(c: BSplineCurve, s: np.ndarray) -> np.ndarray:
        w = np.ones(len(c.points)) if c.weights is None else c.weights
        h = BSpline(c.knots, np.c_[c.points * w[:, None], w], c.degree)(s)
        return h[:, :2] / h[:, 2:]

    rng = np.random.default_rng(11)
    found = 0
    for _ in range(40):
        cs = []
        for _ in range(2):
            p = int(rng.integers(2, 4))
            n = int(rng.integers(p + 1, 12))
            knots = np.r_[[0.0] * (p + 1), np.sort(rng.uniform(0.05, 0.95, n - p - 1)),
                          [1.0] * (p + 1)]
            w = rng.uniform(0.5, 2, n) if rng.random() < 0.3 else None
            cs.append(BSplineCurve(p, knots, rng.normal(size=(n, 2)), w))
        res = intersect_curves(cs[0], cs[1], tol=1e-7)
        inter = Geom2dAPI_InterCurveCurve(occ(cs[0]), occ(cs[1]), 1e-7)
        for i in range(1, inter.NbPoints() + 1):
            q = [inter.Point(i).X(), inter.Point(i).Y()]
            assert np.linalg.norm(res.points - q, axis=1).min() <= 1e-6
        if res.count:
            p1, p2 = on_curve(cs[0], res.params[:, 0]), on_curve(cs[1], res.params[:, 1])
            assert np.linalg.norm(p1 - p2, axis=1).max() <= 1e-7
            assert np.linalg.norm(p1 - res.points, axis=1).max() <= 1e-7
            sep = np.abs(res.params[:, None] - res.params[None]).sum(-1) + np.eye(res.count)
            assert sep.min() > 1e-6
        found += res.count
    assert found > 100
