"""B-spline curves/surfaces against independent evaluators (OCCT, scipy) and knot facts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.kernel.bspline.splines import (
    BSplineCurve,
    BSplineSurface,
    bezier_surface,
    control_boxes,
    eval_bezier_curves,
    eval_bezier_patches,
    patch_normal_cones,
    split_curves,
    split_patches,
)

pytest.importorskip("OCP.Geom")
from isect_shapes import occ_curve, occ_surface  # noqa: E402  (sibling helper)
from OCP.gp import gp_Pnt, gp_Vec  # noqa: E402


def random_curve(rng: np.random.Generator, rational: bool, dim: int = 3) -> BSplineCurve:
    p = int(rng.integers(1, 5))
    n = int(rng.integers(p + 1, p + 8))
    inner = np.sort(rng.uniform(0, 1, n - p - 1))
    if inner.size >= 2 and p >= 2:
        inner[1] = inner[0]  # a double knot
    knots = np.r_[[0.0] * (p + 1), inner, [1.0] * (p + 1)]
    w = rng.uniform(0.3, 3.0, n) if rational else None
    return BSplineCurve(p, knots, rng.normal(size=(n, dim)), w)


def random_surface(rng: np.random.Generator, rational: bool) -> BSplineSurface:
    p, q = int(rng.integers(1, 4)), int(rng.integers(1, 4))
    nu, nv = int(rng.integers(p + 1, p + 5)), int(rng.integers(q + 1, q + 5))
    ku = np.r_[[0.0] * (p + 1), np.sort(rng.uniform(0, 1, nu - p - 1)), [1.0] * (p + 1)]
    kv = np.r_[[-1.0] * (q + 1), np.sort(rng.uniform(-1, 2, nv - q - 1)), [2.0] * (q + 1)]
    w = rng.uniform(0.3, 3.0, (nu, nv)) if rational else None
    return BSplineSurface(p, q, ku, kv, rng.normal(size=(nu, nv, 3)), w)


@pytest.mark.parametrize("rational", [False, True])
def test_curve_matches_occt(rational: bool) -> None:
    rng = np.random.default_rng(1 + rational)
    for _ in range(20):
        c = random_curve(rng, rational)
        ref = occ_curve(c)
        ts = np.linspace(0, 1, 13)
        ours = c.derivatives(ts, 2)
        for k, t in enumerate(ts):
            p, d1, d2 = gp_Pnt(), gp_Vec(), gp_Vec()
            ref.D2(float(t), p, d1, d2)
            assert np.allclose(ours[0, k], [p.X(), p.Y(), p.Z()], atol=1e-10)
            assert np.allclose(ours[1, k], [d1.X(), d1.Y(), d1.Z()], atol=1e-8)
            if c.degree >= 2 or rational:
                assert np.allclose(ours[2, k], [d2.X(), d2.Y(), d2.Z()], atol=1e-6)


def test_curve_matches_scipy_2d_unclamped() -> None:
    rng = np.random.default_rng(5)
    knots = np.arange(12, dtype=float)  # uniform, unclamped: domain [3, 8]
    pts = rng.normal(size=(8, 2))
    c = BSplineCurve(3, knots, pts)
    ref = BSpline(knots, pts, 3)
    ts = np.linspace(3, 8, 21)
    assert np.allclose(c.evaluate(ts), ref(ts), atol=1e-12)
    assert np.allclose(c.derivative(ts, 1), ref.derivative(1)(ts), atol=1e-10)


@pytest.mark.parametrize("rational", [False, True])
def test_surface_matches_occt(rational: bool) -> None:
    rng = np.random.default_rng(11 + rational)
    for _ in range(12):
        s = random_surface(rng, rational)
        ref = occ_surface(s)
        us = rng.uniform(0, 1, 9)
        vs = rng.uniform(-1, 2, 9)
        d = s.derivatives(us, vs, 1)
        for k in range(9):
            p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
            ref.D1(float(us[k]), float(vs[k]), p, du, dv)
            assert np.allclose(d[(0, 0)][k], [p.X(), p.Y(), p.Z()], atol=1e-10)
            assert np.allclose(d[(1, 0)][k], [du.X(), du.Y(), du.Z()], atol=1e-7)
            assert np.allclose(d[(0, 1)][k], [dv.X(), dv.Y(), dv.Z()], atol=1e-7)


def test_knot_insertion_keeps_curve_and_surface() -> None:
    rng = np.random.default_rng(3)
    c = random_curve(rng, True)
    ts = np.linspace(0, 1, 17)
    c2 = c.insert_knot(0.37, 2)
    assert len(c2.points) == len(c.points) + 2
    assert np.allclose(c2.evaluate(ts), c.evaluate(ts), atol=1e-12)
    s = random_surface(rng, True)
    us, vs = rng.uniform(0, 1, 20), rng.uniform(-1, 2, 20)
    s2 = s.insert_knot_u(0.41).insert_knot_v(0.2, 2)
    assert s2.points.shape[0] == s.points.shape[0] + 1
    assert np.allclose(s2.evaluate(us, vs), s.evaluate(us, vs), atol=1e-12)


def test_bezier_pieces_reproduce_curve() -> None:
    rng = np.random.default_rng(7)
    for rational in (False, True):
        c = random_curve(rng, rational)
        bz = c.bezier_pieces()
        assert bz.control.shape[1] == c.degree + 1
        s = np.linspace(0, 1, 7)
        for (a, b), cp in zip(bz.intervals, bz.control):
            h = eval_bezier_curves(np.repeat(cp[None], s.size, 0), s)
            assert np.allclose(h[:, :-1] / h[:, -1:], c.evaluate(a + (b - a) * s), atol=1e-11)
        # Pieces tile the domain.
        assert bz.intervals[0, 0] == 0 and bz.intervals[-1, 1] == 1
        assert np.all(bz.intervals[1:, 0] == bz.intervals[:-1, 1])


def test_bezier_patches_reproduce_surface_unclamped() -> None:
    rng = np.random.default_rng(8)
    pts = rng.normal(size=(6, 5, 3))
    s = BSplineSurface(3, 2, np.arange(10.0), np.arange(8.0), pts)  # uniform, unclamped
    bz = s.bezier_patches()
    assert bz.control.shape[:4] == (3, 3, 4, 3)
    u, v = rng.uniform(0, 1, 10), rng.uniform(0, 1, 10)
    for i, (a, b) in enumerate(bz.u_intervals):
        for j, (c, d) in enumerate(bz.v_intervals):
            h = eval_bezier_patches(np.repeat(bz.control[i, j][None], 10, 0), u, v)
            ref = s.evaluate(a + (b - a) * u, c + (d - c) * v)
            assert np.allclose(h[:, :3] / h[:, 3:], ref, atol=1e-11)


def test_de_casteljau_halves_and_boxes() -> None:
    rng = np.random.default_rng(9)
    ctrl = np.concatenate([rng.normal(size=(5, 4, 3)), rng.uniform(0.5, 2, (5, 4, 1))], axis=2)
    ctrl[..., :3] *= ctrl[..., 3:]
    left, right = split_curves(ctrl)
    t = rng.uniform(0, 1, 5)
    whole = eval_bezier_curves(ctrl, t / 2)
    assert np.allclose(
        eval_bezier_curves(left, t)[:, :3] / eval_bezier_curves(left, t)[:, 3:],
        whole[:, :3] / whole[:, 3:],
    )
    whole = eval_bezier_curves(ctrl, 0.5 + t / 2)
    hr = eval_bezier_curves(right, t)
    assert np.allclose(hr[:, :3] / hr[:, 3:], whole[:, :3] / whole[:, 3:])
    net = np.concatenate([rng.normal(size=(3, 4, 3, 3)), np.ones((3, 4, 3, 1))], axis=3)
    kids = split_patches(net)
    u, v = rng.uniform(0, 1, 3), rng.uniform(0, 1, 3)
    for c in range(4):
        ou, ov = (c % 2) / 2, (c // 2) / 2
        assert np.allclose(
            eval_bezier_patches(kids[:, c], u, v), eval_bezier_patches(net, ou + u / 2, ov + v / 2)
        )
    # Boxes contain sampled points (convex hull property).
    box = control_boxes(net)
    pts = eval_bezier_patches(net, u, v)[:, :3]
    assert np.all(pts >= box[:, 0] - 1e-12) and np.all(pts <= box[:, 1] + 1e-12)


def test_normal_cone_contains_normals() -> None:
    # Flat-ish nets (a unit grid with z noise 0.15 and xy noise 0.1) have a proper cone:
    # it must be narrower than a half-space and contain every sampled unit normal.
    rng = np.random.default_rng(10)
    grid = np.stack(np.meshgrid(np.arange(4.0), np.arange(4.0), [0.0], indexing="ij"), -1)[:, :, 0]
    for rational in (False, True):
        for _ in range(10):
            pts = grid + rng.normal(size=(4, 4, 3)) * [0.1, 0.1, 0.15]
            w = rng.uniform(0.5, 2, (4, 4)) if rational else None
            s = bezier_surface(pts, w)
            axis, half = patch_normal_cones(s.homogeneous[None])
            assert half[0] < np.pi / 2
            us, vs = rng.uniform(0, 1, 400), rng.uniform(0, 1, 400)
            der = s.derivatives(us, vs, 1)
            n = np.cross(der[(1, 0)], der[(0, 1)])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            ang = np.arccos(np.clip(n @ axis[0], -1, 1))
            assert ang.max() <= half[0] + 1e-9
            # the cone is not needlessly wide: it is within a factor of the normals' spread
            assert half[0] <= 2 * ang.max() + 0.05


@pytest.mark.parametrize(
    "call, err",
    [
        (lambda: BSplineCurve(3, [0, 0, 0, 0, 1, 1, 1], np.zeros((4, 3))), ParameterError),
        (lambda: BSplineCurve(2, [0, 0, 0, 1, 1, 1], np.zeros((3, 4))), GeometryError),
        (lambda: BSplineCurve(2, [0, 0, 0, 1, 1, 1], [[0, 0], [np.nan, 1], [2, 0]]), GeometryError),
        (lambda: BSplineCurve(2, [0, 0, 0, 1, 1, 1], np.zeros((3, 2)), [1, 0, 1]), ParameterError),
        (lambda: BSplineCurve(2, [0, 0, 0, 1, 1, 1], np.zeros((3, 2)), [1, -2, 1]), ParameterError),
        (lambda: BSplineCurve(2, [0, 0, 1, 0, 1, 1], np.zeros((3, 2))), ParameterError),
        (lambda: BSplineCurve(0, [0, 1], np.zeros((1, 2))), ParameterError),
        (
            lambda: BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1], np.zeros((2, 2, 3))),
            ParameterError,
        ),
        (lambda: BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], np.zeros((2, 3))), GeometryError),
    ],
)
def test_bad_input(call, err) -> None:
    with pytest.raises(err):
        call()


def test_out_of_domain_and_immutable() -> None:
    c = BSplineCurve(1, [0, 0, 1, 1], [[0, 0], [1, 1]])
    with pytest.raises(ParameterError):
        c.evaluate(1.5)
    with pytest.raises(AttributeError):
        c.degree = 2
    assert not c.points.flags.writeable


_KU = [0, 0, 1, 1]
_NET = np.stack(np.meshgrid([0.0, 1.0], [0.0, 1.0], [0.0], indexing="ij"), -1)[:, :, 0]


def _surface_with(points=None, weights=None, knots_u=None):
    pts = _NET if points is None else points
    return BSplineSurface(1, 1, _KU if knots_u is None else knots_u, _KU, pts, weights)


@pytest.mark.parametrize(
    "kwargs, err, message",
    [
        ({"points": np.where(_NET == 1.0, np.nan, _NET)}, GeometryError, "is not finite"),
        ({"weights": [[1, 1], [0, 1]]}, ParameterError, "weights[1, 0] = 0.0: weights must be > 0"),
        (
            {"weights": [[1, -0.5], [1, 1]]},
            ParameterError,
            "weights[0, 1] = -0.5: weights must be > 0",
        ),
        ({"weights": [1, 1, 1, 1]}, ParameterError, "weights must have shape (2, 2)"),
        ({"weights": [[1, np.nan], [1, 1]]}, ParameterError, "weights[0, 1] is not finite"),
        ({"knots_u": [0, 0, np.nan, 1]}, ParameterError, "knots_u[2] is not finite"),
    ],
)
def test_bad_surface_input_names_the_broken_invariant(kwargs, err, message) -> None:
    with pytest.raises(err) as info:
        _surface_with(**kwargs)
    assert message in str(info.value)


def test_nan_surface_points_name_the_point() -> None:
    pts = _NET.copy()
    pts[1, 0, 2] = np.nan
    with pytest.raises(GeometryError, match=r"points\[1, 0\] is not finite"):
        _surface_with(points=pts)


@pytest.mark.parametrize("tol", [0.0, -1e-6, float("nan"), float("inf")])
def test_surface_plane_section_refuses_bad_tol(tol: float) -> None:
    from cgdsl.kernel.intersection.surface_plane import intersect_surface_plane

    with pytest.raises(ParameterError, match="tol must be a finite number > 0"):
        intersect_surface_plane(_surface_with(), [0, 0, 0], [1, 0, 0], tol)
