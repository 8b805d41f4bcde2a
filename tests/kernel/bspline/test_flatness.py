"""Heights, flatness tests and a-priori depths (11.3-11.5, 11.9) against measured heights."""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.errors import ParameterError
from cgdsl.kernel.bspline.flatness import (
    curve_depth,
    flat_curve,
    optimal_flatness_factor,
    point_line_distance,
    point_segment_distance,
    rational_curve_depth,
    rational_height_bound,
    related_quadrilateral,
    surface_depth,
)
from cgdsl.kernel.bspline.splines import (
    bernstein_matrix,
    eval_bezier_patches,
    split_curves,
    split_patches,
)


def subdivide_curves(ctrl: np.ndarray, levels: int) -> np.ndarray:
    for _ in range(levels):
        left, right = split_curves(ctrl)
        ctrl = np.concatenate([left, right])
    return ctrl


def measured_curve_heights(ctrl: np.ndarray, samples: int = 200) -> np.ndarray:
    """Height (11.3.1) by dense sampling: max distance of the curve to its chord segment."""
    b = bernstein_matrix(ctrl.shape[1] - 1, np.linspace(0, 1, samples))
    h = np.einsum("si,nid->nsd", b, ctrl)
    pts = h[..., :-1] / h[..., -1:]
    return point_segment_distance(pts, pts[:, :1], pts[:, -1:]).max(axis=1)


def test_curve_depth_never_too_small() -> None:
    rng = np.random.default_rng(0)
    for n in range(2, 6):
        for _ in range(20):
            pts = rng.normal(size=(1, n + 1, 3))
            eps = 10 ** rng.uniform(-3, -1)
            r = int(curve_depth(pts, eps)[0])
            hom = np.concatenate([pts, np.ones((1, n + 1, 1))], axis=2)
            assert measured_curve_heights(subdivide_curves(hom, r)).max() <= eps


def test_curve_depth_is_sharp_on_a_parabola() -> None:
    # A parabola has constant P'' so (11.3.11) is an equality: the formula's depth is the
    # smallest depth that works. A natural log, a missing /2 or a missing 8 would all fail.
    for h, eps in [(1.0, 1e-3), (3.0, 2e-4), (0.5, 0.07)]:
        pts = np.array([[[0.0, 0.0], [1.0, h], [2.0, 0.0]]])
        r = int(curve_depth(pts, eps)[0])
        hom = np.concatenate([pts, np.ones((1, 3, 1))], axis=2)
        assert measured_curve_heights(subdivide_curves(hom, r), 401).max() <= eps
        assert r == 0 or measured_curve_heights(subdivide_curves(hom, r - 1), 401).max() > eps


def measured_patch_deviation(ctrl: np.ndarray, samples: int = 11) -> np.ndarray:
    """max |r(u,v) - I2 r(u,v)|: distance to the related quadrilateral's affine map."""
    s = np.linspace(0, 1, samples)
    uu, vv = [x.ravel() for x in np.meshgrid(s, s, indexing="ij")]
    n = ctrl.shape[0]
    pts = eval_bezier_patches(np.repeat(ctrl, uu.size, 0), np.tile(uu, n), np.tile(vv, n))
    pts = (pts[:, :-1] / pts[:, -1:]).reshape(n, uu.size, -1)
    corners = ctrl[:, [0, -1, -1, 0], [0, 0, -1, -1]]
    corners = corners[..., :-1] / corners[..., -1:]
    a, b, c, d = related_quadrilateral(*(corners[:, k] for k in range(4)))
    wa, wb = ((1 - uu) * (1 - vv))[None, :, None], (uu * (1 - vv))[None, :, None]
    wc, wd = (uu * vv)[None, :, None], ((1 - uu) * vv)[None, :, None]
    flat = a[:, None] * wa + b[:, None] * wb + c[:, None] * wc + d[:, None] * wd
    return np.linalg.norm(pts - flat, axis=-1).max(axis=1)


def test_related_quadrilateral_is_planar_parallelogram() -> None:
    rng = np.random.default_rng(1)
    a, b, c, d = rng.normal(size=(4, 10, 3))
    a2, b2, c2, d2 = related_quadrilateral(a, b, c, d)
    assert np.allclose(a2 + c2, b2 + d2)  # diagonals bisect each other
    mid = [(a + b) / 2, (b + c) / 2, (c + d) / 2, (d + a) / 2]
    nrm = np.cross(b2 - a2, d2 - a2)
    for m in mid:  # the plane of the edge midpoints of ABCD
        assert np.allclose(np.einsum("nd,nd->n", m - a2, nrm), 0, atol=1e-12)


def test_surface_depth_never_too_small_and_sharp() -> None:
    rng = np.random.default_rng(2)
    for _ in range(12):
        m, n = rng.integers(1, 4, 2)
        pts = rng.normal(size=(1, m + 1, n + 1, 3))
        eps = 10 ** rng.uniform(-1.8, -0.5)
        r = int(surface_depth(pts, eps)[0])
        ctrl = np.concatenate([pts, np.ones((1, m + 1, n + 1, 1))], axis=3)
        for _ in range(r):
            ctrl = split_patches(ctrl).reshape(-1, *ctrl.shape[1:])
        assert measured_patch_deviation(ctrl).max() <= eps
    # Paraboloid z = c (u(1-u) + v(1-v)): every bound in (11.4.4) is attained at the centre.
    c, eps = 1.0, 1e-3
    g = np.array([0.0, 0.5, 1.0])
    uu, vv = np.meshgrid(g, g, indexing="ij")
    zb = np.array([0.0, 0.5, 0.0])
    z = c * (zb[:, None] + zb[None, :])
    pts = np.stack([uu, vv, z], axis=-1)[None]
    r = int(surface_depth(pts, eps)[0])
    ctrl = np.concatenate([pts, np.ones((1, 3, 3, 1))], axis=3)
    prev = ctrl
    for _ in range(r):
        prev, ctrl = ctrl, split_patches(ctrl).reshape(-1, 3, 3, 4)
    assert measured_patch_deviation(ctrl).max() <= eps
    assert measured_patch_deviation(prev).max() > eps


def test_optimal_flatness_is_attained() -> None:
    # Extremal curve of the proof of (11.5.4): P1..P_{n-1} collinear, parallel to P0 Pn,
    # equally spaced: the height at t = 1/2 equals (1 - 2^-(n-1)) d exactly.
    for n in range(2, 7):
        d = 0.7
        xs = np.linspace(0, n, n + 1)
        ys = np.r_[0.0, np.full(n - 1, d), 0.0]
        ctrl = np.stack([xs, ys, np.ones(n + 1)], axis=1)[None]
        b = bernstein_matrix(n, np.array([0.5]))
        top = np.einsum("si,nid->nsd", b, ctrl)[0, 0, 1]
        assert top == pytest.approx(optimal_flatness_factor(n) * d, rel=1e-12)
        assert flat_curve(ctrl[..., :2], top * 1.0001)[0]
        assert not flat_curve(ctrl[..., :2], top * 0.9999)[0]


def test_optimal_flatness_bounds_random_curves() -> None:
    rng = np.random.default_rng(3)
    for n in range(2, 6):
        pts = rng.normal(size=(50, n + 1, 3))
        hom = np.concatenate([pts, np.ones((50, n + 1, 1))], axis=2)
        b = bernstein_matrix(n, np.linspace(0, 1, 300))
        curve = np.einsum("si,nid->nsd", b, hom)[..., :3]
        h = point_line_distance(curve, pts[:, :1], pts[:, -1:]).max(axis=1)
        dmax = point_line_distance(pts[:, 1:-1], pts[:, :1], pts[:, -1:]).max(axis=1)
        assert np.all(h <= optimal_flatness_factor(n) * dmax + 1e-12)


def test_rational_height_bound_holds_and_reduces_to_polynomial() -> None:
    rng = np.random.default_rng(4)
    for n in range(2, 6):
        pts = rng.normal(size=(100, n + 1, 3))
        w = rng.uniform(0.2, 5.0, (100, n + 1))
        b = bernstein_matrix(n, np.linspace(0, 1, 400))
        hom = np.concatenate([pts * w[..., None], w[..., None]], axis=2)
        ch = np.einsum("si,nid->nsd", b, hom)
        curve = ch[..., :3] / ch[..., 3:]
        h = point_line_distance(curve, pts[:, :1], pts[:, -1:]).max(axis=1)
        assert np.all(h <= rational_height_bound(pts, w) + 1e-12)
        ones = np.ones((100, n + 1))
        dmax = point_line_distance(pts[:, 1:-1], pts[:, :1], pts[:, -1:]).max(axis=1)
        assert np.allclose(rational_height_bound(pts, ones), optimal_flatness_factor(n) * dmax)


def test_rational_depth_never_too_small() -> None:
    rng = np.random.default_rng(5)
    for _ in range(40):
        n = int(rng.integers(2, 5))
        pts = rng.normal(size=(1, n + 1, 2))
        w = rng.uniform(0.3, 3.0, (1, n + 1))
        eps = 10 ** rng.uniform(-3, -1)
        r = int(rational_curve_depth(pts, w, eps)[0])
        hom = np.concatenate([pts * w[..., None], w[..., None]], axis=2)
        pieces = subdivide_curves(hom, r)
        # distance of R(t) to the rational chord L(t) of (11.9.12) at the same t
        s = np.linspace(0, 1, 100)
        b = bernstein_matrix(n, s)
        ch = np.einsum("si,nid->nsd", b, pieces)
        lin = pieces[:, :1] * (1 - s)[None, :, None] + pieces[:, -1:] * s[None, :, None]
        dev = np.linalg.norm(ch[..., :2] / ch[..., 2:] - lin[..., :2] / lin[..., 2:], axis=-1)
        assert dev.max() < eps


@pytest.mark.parametrize("eps", [0.0, -1.0, float("nan")])
def test_bad_tolerance(eps: float) -> None:
    with pytest.raises(ParameterError):
        curve_depth(np.zeros((1, 3, 2)), eps)


def test_rational_surface_depth_never_too_small() -> None:
    # (11.9.17)-(11.9.19): after that many quarterings every rational sub-patch is within
    # eps of L = I2 P / I2 w, the related quadrilateral of the numerator over that of the
    # weight (11.3.18, 11.3.14), measured at sample points.
    from cgdsl.kernel.bspline.flatness import rational_surface_depth

    rng = np.random.default_rng(6)
    s = np.linspace(0, 1, 9)
    uu, vv = [x.ravel() for x in np.meshgrid(s, s, indexing="ij")]
    for _ in range(10):
        m, n = rng.integers(1, 4, 2)
        pts = rng.normal(size=(1, m + 1, n + 1, 3))
        w = rng.uniform(0.5, 2.0, (1, m + 1, n + 1))
        eps = 10 ** rng.uniform(-1.5, -0.5)
        r = int(rational_surface_depth(pts, w, eps)[0])
        ctrl = np.concatenate([pts * w[..., None], w[..., None]], axis=3)
        for _ in range(r):
            ctrl = split_patches(ctrl).reshape(-1, *ctrl.shape[1:])
        k = ctrl.shape[0]
        h = eval_bezier_patches(np.repeat(ctrl, uu.size, 0), np.tile(uu, k), np.tile(vv, k))
        h = h.reshape(k, uu.size, 4)
        corners = ctrl[:, [0, -1, -1, 0], [0, 0, -1, -1]]  # homogeneous A, B, C, D
        a, b, c, d = related_quadrilateral(*(corners[:, q] for q in range(4)))
        wa, wb = ((1 - uu) * (1 - vv))[None, :, None], (uu * (1 - vv))[None, :, None]
        wc, wd = (uu * vv)[None, :, None], ((1 - uu) * vv)[None, :, None]
        lin = a[:, None] * wa + b[:, None] * wb + c[:, None] * wc + d[:, None] * wd
        dev = np.linalg.norm(h[..., :3] / h[..., 3:] - lin[..., :3] / lin[..., 3:], axis=-1)
        assert dev.max() < eps


# ---- hand-computed values of the a-priori formulas (11.4.4), (11.9.15), (11.9.18)-(11.9.19)
# The nets below have their bounding-box centre at the origin, so r = max ||R_i|| is the
# printed (11.9.14) in the frame the code uses. Each value is written out from the text, not
# from the code; a sweep of eps around powers of 4 catches any factor that is misprinted.

_SWEEP = [(k, f) for k in range(5) for f in (1.05, 1.5, 2.2, 3.0, 3.9)]


def _depth_sweep(bound: float) -> list[tuple[float, int]]:
    """(eps, expected depth): 4^-r bound <= eps first holds at r = k + 1 for eps = bound/(4^k f)."""
    return [(bound / (4.0**k * f), k + 1) for k, f in _SWEEP] + [(bound / 0.9, 0)]


def test_surface_depth_hand_computed_bicubic() -> None:
    # z = a i^2 + c i j + b j^2 over the grid (i, j): second differences 2a (u), c (uv), 2b (v)
    a, b, c = 0.1, 0.05, 0.3
    i, j = np.meshgrid(np.arange(4.0), np.arange(4.0), indexing="ij")
    pts = np.stack([i, j, a * i * i + c * i * j + b * j * j], axis=-1)[None]
    # (11.4.4) with m = n = 3: [m(m-1) L1 + 2mn L2 + n(n-1) L3] / 8 = [6*0.2 + 18*0.3 + 6*0.1] / 8
    bound = (6 * 0.2 + 18 * 0.3 + 6 * 0.1) / 8
    assert bound == pytest.approx(0.9)
    for eps, want in _depth_sweep(bound):
        assert int(surface_depth(pts, eps)[0]) == want, eps


def test_surface_depth_hand_computed_biquadratic_by_cubic() -> None:
    # m = 2, n = 3: m(m-1) = 2, 2mn = 12, n(n-1) = 6; only the twist term: L2 = 0.25
    i, j = np.meshgrid(np.arange(3.0), np.arange(4.0), indexing="ij")
    pts = np.stack([i, j, 0.25 * i * j], axis=-1)[None]
    bound = 12 * 0.25 / 8
    for eps, want in _depth_sweep(bound):
        assert int(surface_depth(pts, eps)[0]) == want, eps


def test_rational_curve_interval_hand_computed() -> None:
    from cgdsl.kernel.bspline.flatness import rational_curve_interval

    # R = (-1,-1), (0,1), (1,-1), weights 1, 2, 0.5: box centre (0, 0), r = sqrt 2, w = 0.5
    pts = np.array([[[-1.0, -1.0], [0.0, 1.0], [1.0, -1.0]]])
    w = np.array([[1.0, 2.0, 0.5]])
    # Delta^2 (w R) = (-1,-1) - 2*2*(0,1) + 0.5*(1,-1) = (-0.5, -5.5); Delta^2 w = 1 - 4 + 0.5
    d = np.hypot(0.5, 5.5)
    dw = 2.5
    r = np.sqrt(2.0)
    eps = 0.01  # eps < r: the (r - eps) |Delta^2 w| term counts
    want = np.sqrt(8 * 0.5 * eps / (2 * 1 * (d + (r - eps) * dw)))
    assert rational_curve_interval(pts, w, eps)[0] == pytest.approx(want, rel=1e-12)
    eps = 1.5  # r <= eps < 2r: the weight term is dropped
    want = min(1.0, np.sqrt(8 * 0.5 * eps / (2 * d)))
    assert rational_curve_interval(pts, w, eps)[0] == pytest.approx(want, rel=1e-12)
    assert rational_curve_interval(pts, w, 2 * r + 1e-9)[0] == 1.0  # 2r <= eps


def test_rational_curve_interval_hand_computed_cubic_max_over_i() -> None:
    from cgdsl.kernel.bspline.flatness import rational_curve_interval

    # n = 3: the max runs over i = 0, 1 (both second differences), of ||D2(wR)|| + k |D2 w|
    pts = np.array([[[-2.0, 0.0], [-1.0, 1.0], [1.0, -1.0], [2.0, 0.0]]])
    w = np.array([[1.0, 3.0, 1.0, 0.25]])
    hom = pts[0] * w[0][:, None]
    r = np.sqrt(4.0)
    eps = 0.05
    terms = [
        np.linalg.norm(hom[i] - 2 * hom[i + 1] + hom[i + 2])
        + (r - eps) * abs(w[0, i] - 2 * w[0, i + 1] + w[0, i + 2])
        for i in (0, 1)
    ]
    # i = 0: ||(-2,0) - 6(-1,1) + (1,-1)|| = ||(5,-7)||, |1 - 6 + 1| = 4
    # i = 1: ||(-3,3) - 2(1,-1) + (0.5,0)|| = ||(-4.5,5)||, |3 - 2 + 0.25| = 1.25
    assert terms[0] == pytest.approx(np.hypot(5, 7) + 1.95 * 4)
    assert terms[1] == pytest.approx(np.hypot(4.5, 5) + 1.95 * 1.25)
    want = np.sqrt(8 * 0.25 * eps / (3 * 2 * max(terms)))
    assert rational_curve_interval(pts, w, eps)[0] == pytest.approx(want, rel=1e-12)


def test_rational_surface_depth_hand_computed() -> None:
    from cgdsl.kernel.bspline.flatness import rational_surface_depth

    # biquadratic, points (i-1, j-1, z_ij) with z symmetric about 0; box centre = origin
    z = np.array([[0.2, 0.0, -0.2], [0.0, 0.2, 0.0], [-0.2, 0.0, 0.2]])
    i, j = np.meshgrid(np.arange(3.0), np.arange(3.0), indexing="ij")
    pts = np.stack([i - 1, j - 1, z], axis=-1)[None]
    w = np.array([[[1.0, 1.5, 1.0], [0.8, 2.0, 0.8], [1.0, 3.0, 1.0]]])
    r = np.sqrt(1 + 1 + 0.2**2)
    hp = pts[0] * w[0][..., None]
    wn = w[0]

    def norm_max(arr):
        return max(np.linalg.norm(x) if np.ndim(x) else abs(x) for x in arr)

    def l1(f):  # second differences in u
        return norm_max([f[0, q] - 2 * f[1, q] + f[2, q] for q in range(3)])

    def l2(f):  # twists
        return norm_max(
            [f[p + 1, q + 1] - f[p + 1, q] - f[p, q + 1] + f[p, q] for p in (0, 1) for q in (0, 1)]
        )

    def l3(f):  # second differences in v
        return norm_max([f[p, 0] - 2 * f[p, 1] + f[p, 2] for p in range(3)])

    def bound(eps):
        k = r - eps if eps < r else 0.0  # (11.9.19): the weight term only while eps < r
        m = n = 2
        num = (
            m * (m - 1) * (l1(hp) + k * l1(wn))
            + 2 * m * n * (l2(hp) + k * l2(wn))
            + n * (n - 1) * (l3(hp) + k * l3(wn))
        )
        return num / (8 * 0.8)  # divided by 8 min w (min w = 0.8)

    checked = 0
    for eps0 in np.geomspace(1e-4, 1.0, 60):
        bd = bound(eps0)
        want = int(np.ceil(np.log2(bd / eps0) / 2)) if bd > eps0 else 0
        frac = np.log2(bd / eps0) / 2 % 1 if bd > eps0 else 0.5
        if min(frac, 1 - frac) < 1e-6:  # too close to a level boundary to be meaningful
            continue
        assert int(rational_surface_depth(pts, w, eps0)[0]) == want, eps0
        checked += 1
    assert checked > 50
    assert int(rational_surface_depth(pts, w, 2 * r + 1e-9)[0]) == 0  # 2r <= eps
