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
