"""Corner-cutting curves (seed 18.1-18.2) against independent facts.

Independent references: scipy.interpolate.BSpline (Chaikin is the uniform quadratic
B-spline), the regular polygons of the square-to-circle schedule, the seed's corollaries
(points and segments on the limit, double vertices, straight pieces), the convex hull,
convexity, and the sharp G1 region. Distances are measured with a KD-tree on densely
sampled polylines (an over-estimate, so "measured <= bound" checks are conservative).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.spatial import ConvexHull, cKDTree

from cgdsl.errors import BudgetError, CgdslError, CgdslWarning, GeometryError, ParameterError
from cgdsl.kernel.curves.corner_cutting import (
    MAX_CURVE_POINTS,
    SQUARE_TO_CIRCLE,
    chaikin,
    corner_cut,
    corner_cut_result,
    error_bound_18_2_11,
    in_g1_region,
    levels_for_tolerance,
    limit_points,
    limit_segments,
    square_to_circle_parameter,
)

# Random parameters may leave the G1 region; that warning is tested on its own.
pytestmark = pytest.mark.filterwarnings("ignore::cgdsl.errors.CgdslWarning")

RNG = np.random.default_rng(18)
SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


def random_polygon(n: int, dim: int = 2) -> np.ndarray:
    return RNG.normal(size=(n, dim))


def sample_polyline(p: np.ndarray, closed: bool, per_edge: int) -> np.ndarray:
    q = np.concatenate([p, p[:1]]) if closed else p
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)
    pts = q[:-1, None, :] + t[None, :, None] * (q[1:] - q[:-1])[:, None, :]
    return np.concatenate([pts.reshape(-1, p.shape[1]), q[-1:]])


def hausdorff(coarse: np.ndarray, fine: np.ndarray, closed: bool, per_edge: int = 64) -> float:
    """Symmetric distance between a polyline and a much finer one.

    fine -> coarse: exact point-to-segment distances from the fine vertices (the fine
    polyline's edges are tiny, so its vertices carry its sup to within their spacing);
    coarse -> fine: dense samples of the coarse polyline against the fine vertices.
    """
    to_coarse = point_to_polyline(fine, coarse, closed).max()
    sa = sample_polyline(coarse, closed, per_edge)
    to_fine = cKDTree(fine).query(sa)[0].max()
    return float(max(to_coarse, to_fine))


def hausdorff_sampled(a: np.ndarray, b: np.ndarray, closed: bool, per_edge: int = 8) -> float:
    """Symmetric distance over-estimated by at most half a sample spacing (cheap; for
    "distance <= tol" checks this errs on the safe side)."""
    sa, sb = sample_polyline(a, closed, per_edge), sample_polyline(b, closed, per_edge)
    return float(max(cKDTree(sb).query(sa)[0].max(), cKDTree(sa).query(sb)[0].max()))


def point_to_polyline(x: np.ndarray, p: np.ndarray, closed: bool) -> np.ndarray:
    """Exact distance from each point of x to the polyline p (chunks of points)."""
    q = np.concatenate([p, p[:1]]) if closed else p
    a, b = q[:-1], q[1:]
    ab = b - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    ab2 = np.where(ab2 > 0, ab2, 1.0)  # zero-length segments: t = 0 (their start point)
    out = np.empty(len(x))
    step = max(1, 2_000_000 // len(a))
    for s in range(0, len(x), step):
        pt = x[s : s + step, None, :]
        t = np.clip(np.einsum("mij,ij->mi", pt - a, ab) / ab2, 0, 1)
        out[s : s + step] = np.linalg.norm(a + t[..., None] * ab - pt, axis=2).min(axis=1)
    return out


def random_params(count: int) -> list[tuple[float, float]]:
    out = []
    while len(out) < count:
        lam, mu = RNG.uniform(0.05, 0.6, size=2)
        if lam + mu < 0.95:
            out.append((float(lam), float(mu)))
    return out


# ------------------------------------------------------------------------------------
# The iteration itself


def test_one_level_is_formula_18_1_1_with_lam_towards_previous_vertex():
    p = random_polygon(5, 3)
    lam = RNG.uniform(0.1, 0.4, 5)
    mu = RNG.uniform(0.1, 0.4, 5)
    out = corner_cut(p, closed=True, lam=lam, mu=mu, levels=1)
    for i in range(5):  # seed: P_{2i-1} = (1 - lam_i) P_i + lam_i P_{i-1}, P_{2i} = ...
        assert np.allclose(out[2 * i], (1 - lam[i]) * p[i] + lam[i] * p[i - 1], atol=1e-15)
        nxt = p[(i + 1) % 5]
        assert np.allclose(out[2 * i + 1], mu[i] * nxt + (1 - mu[i]) * p[i], atol=1e-15)


def test_open_polygon_repeats_end_points():
    p = random_polygon(4)
    out = corner_cut(p, closed=False, lam=0.2, mu=0.3, levels=3)
    assert out.shape == (4 * 8, 2)
    assert np.array_equal(out[0], p[0]) and np.array_equal(out[-1], p[-1])


def test_chaikin_closed_is_uniform_quadratic_bspline():
    n = 9
    p = random_polygon(n)
    k = 4
    fine = chaikin(p, closed=True, levels=k).points
    # Periodic uniform quadratic B-spline: controls P_0..P_{n-1}, P_0, P_1; knots 0..n+4.
    spline = BSpline(np.arange(n + 5, dtype=float), np.concatenate([p, p[:2]]), 2)
    # Limit points (Cor. 18.2.1): midpoints of the edges of level k, at the knots of the
    # refined knot vector. Level k vertex 2^k i + 2^(k-1) - ... : match by position.
    mids = 0.5 * (fine + np.roll(fine, -1, axis=0))
    ts = 2.0 + np.arange(n * 2**k) / 2**k
    on_curve = spline(ts)
    # The midpoint of edge 0 of level 0 is the curve at t = 2 (start of the domain): find
    # the same point among the refined midpoints, then compare the whole cyclic sequence.
    start = int(np.argmin(np.linalg.norm(mids - on_curve[0], axis=1)))
    assert np.abs(np.roll(mids, -start, axis=0) - on_curve).max() < 1e-12


def test_chaikin_open_is_quadratic_bspline_of_doubled_end_polygon():
    n = 6
    p = random_polygon(n)
    k = 3
    fine = chaikin(p, closed=False, levels=k).points
    ext = np.concatenate([p[:1], p, p[-1:]])  # the seed's P_0 = P_1, P_{N+1} = P_N
    spline = BSpline(np.arange(len(ext) + 3, dtype=float), ext, 2)
    mids = 0.5 * (fine[:-1] + fine[1:])
    # refined: the same curve, knot spacing 2^-k; the midpoint of the edge between
    # extended controls j and j + 1 is the curve at knot 2 + j 2^-k (fine[i] is ext i + 1)
    ts = 2.0 + (np.arange(len(mids)) + 1) / 2**k
    assert np.abs(spline(ts) - mids).max() < 1e-12


# ------------------------------------------------------------------------------------
# Square to circle


def test_square_to_circle_parameter_formula():
    # k = 1: the octagon cut of a square of side 2 removes 2 - sqrt(2)... at each corner:
    # the cut length x satisfies x sqrt(2) = 2 - 2x, so lam = x / 2 = 1 / (2 + sqrt(2)).
    assert square_to_circle_parameter(1) == pytest.approx(1 / (2 + math.sqrt(2)), abs=1e-15)
    assert square_to_circle_parameter(60) == pytest.approx(0.25, abs=1e-15)


def test_square_to_circle_levels_are_regular_polygons():
    s2c = SQUARE_TO_CIRCLE
    for k in range(1, 7):
        q = corner_cut(SQUARE, closed=True, lam=s2c, mu=s2c, levels=k)
        assert len(q) == 2 ** (k + 2)
        r = np.linalg.norm(q, axis=1)
        edges = np.linalg.norm(np.roll(q, -1, axis=0) - q, axis=1)
        assert r.max() - r.min() < 1e-13
        assert edges.max() - edges.min() < 1e-13
        # inradius 1: the edge midpoints are on the unit circle
        mids = 0.5 * (q + np.roll(q, -1, axis=0))
        assert np.abs(np.linalg.norm(mids, axis=1) - 1).max() < 1e-13


def test_square_to_circle_spread_after_20_levels():
    res = corner_cut_result(
        SQUARE, closed=True, lam=SQUARE_TO_CIRCLE, mu=SQUARE_TO_CIRCLE, levels=20
    )
    r = np.linalg.norm(res.points, axis=1)
    assert len(r) == 4 * 2**20
    assert (r.max() - r.min()) < 1e-9 * 1.0
    assert abs(r.mean() - 1.0) < 1e-11  # converging to the inscribed circle, radius 1
    assert res.bound_guaranteed and res.error_bound >= r.max() - 1.0


# ------------------------------------------------------------------------------------
# Points and segments on the limit


@pytest.mark.parametrize("closed", [True, False])
def test_corollary_18_2_1_mu_lambda_points_lie_on_the_limit(closed):
    for lam, mu in random_params(3):
        p = random_polygon(6)
        for k in (0, 2):
            coarse = corner_cut(p, closed=closed, lam=lam, mu=mu, levels=k)
            q = np.concatenate([coarse, coarse[:1]]) if closed else coarse
            pts = (lam * q[:-1] + mu * q[1:]) / (lam + mu)  # (18.2.4)
            fine = corner_cut(coarse, closed=closed, lam=lam, mu=mu, levels=10)
            # on every later polygon (the proof's nested segments): distance ~ rounding
            assert point_to_polyline(pts, fine, closed).max() < 1e-12
            # and not a property of any point: the vertices are far from the limit
            assert point_to_polyline(coarse[1:-1], fine, closed).max() > 1e-4
    lp = limit_points(p, closed=True, lam=0.2, mu=0.3)
    assert np.allclose(lp, 0.4 * p + 0.6 * np.roll(p, -1, axis=0), atol=1e-15)


def test_limit_points_with_varying_schedule_are_on_the_limit():
    p = random_polygon(5)
    lam = [float(x) for x in RNG.uniform(0.15, 0.35, 40)]
    mu = [float(x) for x in RNG.uniform(0.15, 0.35, 40)]
    seg = limit_segments(p, closed=True, lam=lam, mu=mu)
    assert np.abs(seg[:, 0] - seg[:, 1]).max() < 1e-12  # sum of r diverges: one point
    fine = corner_cut(p, closed=True, lam=lam, mu=mu, levels=16)
    assert point_to_polyline(seg[:, 0], fine, True).max() < 1e-12


def test_corollary_18_2_2_double_vertex_is_on_the_curve_with_a_cusp():
    p = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    fine = corner_cut(p, closed=True, lam=0.25, mu=0.25, levels=10)
    at = np.flatnonzero(np.linalg.norm(fine - p[1], axis=1) < 1e-14)
    assert at.size >= 1  # the curve passes through the double vertex
    i = at[0]
    before = fine[i] - fine[i - 1]
    after = fine[(i + at.size) % len(fine)] - fine[i]
    cross = before[0] * after[1] - before[1] * after[0]
    angle = math.degrees(math.atan2(cross, before @ after))
    # the angle P_{i-1} P_i P_{i+2} is kept at every level: a 90 degree corner
    assert abs(angle - 90.0) < 1e-9
    # collinear neighbours: no cusp
    p2 = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.0], [4.0, 0.0], [2.0, 3.0]])
    fine2 = corner_cut(p2, closed=True, lam=0.25, mu=0.25, levels=10)
    j = int(np.flatnonzero(np.linalg.norm(fine2 - p2[1], axis=1) < 1e-14)[0])
    b2, a2 = fine2[j] - fine2[j - 1], fine2[j + 2] - fine2[j]
    assert abs(b2[0] * a2[1] - b2[1] * a2[0]) < 1e-12 * np.linalg.norm(b2) * np.linalg.norm(a2)


def test_corollary_18_2_3_three_collinear_vertices_give_a_straight_piece():
    lam, mu = 0.2, 0.3
    p = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [2.0, 2.0], [0.0, 1.5]])
    fine = corner_cut(p, closed=True, lam=lam, mu=mu, levels=10)
    q1 = (lam * p[0] + mu * p[1]) / (lam + mu)  # P_0^l on edge P_0 P_1
    q2 = (lam * p[1] + mu * p[2]) / (lam + mu)  # P_1^r on edge P_1 P_2
    on_line = np.abs(fine[:, 1]) < 1e-14
    xs = fine[on_line, 0]
    # the fine polygon contains the whole segment Q1 Q2 on the line y = 0
    assert xs.min() <= q1[0] + 1e-12 and xs.max() >= q2[0] - 1e-12
    inside = (fine[:, 0] > q1[0] + 1e-9) & (fine[:, 0] < q2[0] - 1e-9) & (fine[:, 1] < 0.5)
    assert np.all(np.abs(fine[inside, 1]) < 1e-14)


# ------------------------------------------------------------------------------------
# Error bound (18.2.11), levels from a tolerance (18.2.12), measured stopping


def test_bound_18_2_11_holds_on_random_polygons():
    worst = 0.0
    for lam, mu in random_params(12):
        closed = bool(RNG.integers(2))
        p = random_polygon(int(RNG.integers(3, 8)), int(RNG.integers(2, 4)))
        for k in (1, 3):
            res = corner_cut_result(p, closed=closed, lam=lam, mu=mu, levels=k)
            fine = corner_cut(res.points, closed=closed, lam=lam, mu=mu, levels=8)
            d = hausdorff(res.points, fine, closed)
            m = max(lam + mu, 1 - lam - mu)
            l0 = np.linalg.norm(
                np.diff(np.concatenate([p, p[:1]]) if closed else p, axis=0), axis=1
            ).max()
            assert res.error_bound == pytest.approx(m ** (k + 1) * l0 / (1 - m), rel=1e-12)
            assert d <= res.error_bound
            worst = max(worst, d / res.error_bound)
    assert worst > 1e-3  # the check measures something


def _random_schedule(kind: str, n: int):
    """Random parameters in the valid region with a contraction below 1: every value in
    [0.1, 0.45], so lam, mu > 0, mu_i + lam_(i+1) < 0.9 and B^(k) <= 0.8 at every level."""
    if kind == "per-vertex":
        return RNG.uniform(0.1, 0.45, n), RNG.uniform(0.1, 0.45, n)
    levels = int(RNG.integers(1, 4))
    return list(RNG.uniform(0.1, 0.45, levels)), list(RNG.uniform(0.1, 0.45, levels))


def _contraction_of(lam, mu) -> float:
    """An M >= B^(k) at every level, from the data alone: the largest of a + b and
    1 - a - b over every pair of a lam value and a mu value (whatever pairing the
    scheme's edges make, and per-vertex arrays or the last per-level entry carry over to
    every later level)."""
    lam, mu = np.atleast_1d(lam), np.atleast_1d(mu)
    a, b = lam[:, None], mu[None, :]
    return float(np.maximum(a + b, 1 - a - b).max())


@pytest.mark.parametrize("kind", ["per-vertex", "per-level"])
def test_bound_18_2_11_holds_for_varying_schedules(kind):
    # The reported bound for parameters that vary (per vertex, per level) is measured
    # against level k + 8 of the same schedule, computed from the original polygon.
    worst = 0.0
    for _ in range(10):
        closed = bool(RNG.integers(2))
        n = int(RNG.integers(3, 8))
        p = random_polygon(n, int(RNG.integers(2, 4)))
        lam, mu = _random_schedule(kind, n)
        for k in (1, 3):
            res = corner_cut_result(p, closed=closed, lam=lam, mu=mu, levels=k)
            fine = corner_cut(p, closed=closed, lam=lam, mu=mu, levels=k + 8)
            d = hausdorff(res.points, fine, closed)
            assert res.bound_guaranteed and math.isfinite(res.error_bound)
            assert d <= res.error_bound
            # and it is no looser than (18.2.11) with an M taken from the data
            m = _contraction_of(lam, mu)
            assert m < 1 and res.contraction <= m + 1e-15
            l0 = np.linalg.norm(
                np.diff(np.concatenate([p, p[:1]]) if closed else p, axis=0), axis=1
            ).max()
            assert res.error_bound <= error_bound_18_2_11(k, m, l0) * (1 + 1e-12)
            worst = max(worst, d / res.error_bound)
    assert worst > 1e-3  # the check measures something


def test_levels_for_tolerance_is_the_smallest_k_of_18_2_12():
    for m, l0, eps in ((0.5, 2.0, 1e-3), (0.7, 1.0, 1e-5), (0.55, 3.0, 0.1)):
        k = levels_for_tolerance(eps, m, l0)
        assert k + 1 >= math.log((1 - m) * eps / l0) / math.log(m) - 1e-9
        assert k == 0 or k < math.log((1 - m) * eps / l0) / math.log(m)
        assert error_bound_18_2_11(k, m, l0) <= eps
        assert k == 0 or error_bound_18_2_11(k - 1, m, l0) > eps


@pytest.mark.parametrize("stop", ["bound", "measured"])
def test_tolerance_is_met(stop):
    for lam, mu in ((0.25, 0.25), (0.2, 0.3), (0.3, 0.15)):
        p = random_polygon(6)
        res = corner_cut_result(p, closed=True, lam=lam, mu=mu, tol=1e-2, stop=stop)
        fine = corner_cut(
            res.points, closed=True, lam=lam, mu=mu, levels=3 if stop == "bound" else 5
        )
        # the bound rule lands far below tol (cheap sampled distance); the measured one
        # close to it (exact distance)
        d = (
            hausdorff_sampled(res.points, fine, True)
            if stop == "bound"
            else hausdorff(res.points, fine, True)
        )
        assert d <= 1e-2
        assert res.stop_rule.startswith(stop)
        if stop == "bound":
            assert res.error_bound <= 1e-2


def test_measured_rule_needs_fewer_levels_than_the_bound():
    p = random_polygon(8)
    a = chaikin(p, closed=True, tol=1e-3)
    b = chaikin(p, closed=True, tol=1e-3, stop="measured")
    assert b.levels < a.levels and b.error_estimate is not None and b.error_estimate <= 1e-3


# ------------------------------------------------------------------------------------
# Geometric properties (18.2.4)


def test_convex_hull_property():
    for lam, mu in random_params(5):
        p = random_polygon(7, 3)
        hull = ConvexHull(p)
        q = corner_cut(p, closed=False, lam=lam, mu=mu, levels=5)
        a, b = hull.equations[:, :-1], hull.equations[:, -1]
        assert (q @ a.T + b).max() < 1e-12


def test_convexity_preservation():
    ang = np.sort(RNG.uniform(0, 2 * np.pi, 9))
    p = np.c_[np.cos(ang) * 2, np.sin(ang)]  # convex (vertices on an ellipse, in order)
    for lam, mu in random_params(5):
        q = corner_cut(p, closed=True, lam=lam, mu=mu, levels=6)
        e = np.roll(q, -1, axis=0) - q
        cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        assert cross.min() >= -1e-15


# ------------------------------------------------------------------------------------
# G1 region (Theorem 18.2.3) is sharp


def _max_turn_after(lam: float, levels: int) -> list[float]:
    """Follow the sharpest corner: cut a window of 16 vertices around it, level by level
    (locality, Theorem 18.2.5), rescaled so 400 levels stay in floating point."""
    p = np.array([[0, 0], [3, 0], [3, 2], [1, 3], [-1, 1.0]])

    def turns(q: np.ndarray) -> np.ndarray:
        e = np.diff(q, axis=0)
        a = np.arctan2(e[:, 1], e[:, 0])
        return np.abs((np.diff(a) + np.pi) % (2 * np.pi) - np.pi)

    q = corner_cut(p, closed=True, lam=lam, mu=lam, levels=3)
    j = int(np.argmax(turns(np.concatenate([q[-1:], q, q[:1]]))))
    q = np.roll(q, 8 - j, axis=0)[:16]
    out = []
    for _ in range(levels):
        q = corner_cut(q, closed=False, lam=lam, mu=lam, levels=1)[1:-1]
        t = turns(q)
        j = int(np.argmax(t)) + 1
        lo = max(0, min(j - 8, len(q) - 16))
        q = q[lo : lo + 16]
        q = (q - q[8]) / np.linalg.norm(q[-1] - q[0])
        out.append(math.degrees(float(t.max())))
    return out


def test_g1_region_is_sharp():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CgdslWarning)
        outside = _max_turn_after(0.34, 400)
    boundary = _max_turn_after(1 / 3, 400)
    assert outside[-1] > 2.0 and abs(outside[-1] - outside[199]) < 0.01  # a corner stays
    assert boundary[-1] < 0.6 * boundary[199] and boundary[-1] < 0.5  # turning -> 0


def test_g1_warning_outside_region_only():
    p = random_polygon(5)
    with pytest.warns(CgdslWarning, match="G1 region"):
        corner_cut(p, closed=True, lam=0.34, mu=0.34, levels=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CgdslWarning)
        corner_cut(p, closed=True, lam=1 / 3, mu=1 / 3, levels=1)
        corner_cut(p, closed=True, lam=0.1, mu=0.45, levels=1)
    assert not in_g1_region(0.1, 0.46) and in_g1_region(0.1, 0.45)


# ------------------------------------------------------------------------------------
# Schedules: forms agree


def test_schedule_forms_agree():
    p = random_polygon(5)
    n = 5

    def vec(k, i):
        return 0.2 + 0.02 * k + 0.03 * (i % 3)

    def scalar(k, i):  # works only per scalar: triggers the per-vertex fallback
        if i % 3 == 0:
            return 0.2 + 0.02 * k
        return 0.2 + 0.02 * k + 0.03 * (i % 3)

    lists = [0.2 + 0.02 * k + 0.03 * (np.arange(n * 2 ** (k - 1)) % 3) for k in (1, 2, 3)]
    a = corner_cut(p, closed=True, lam=vec, mu=0.25, levels=3)
    with pytest.warns(CgdslWarning, match="once per vertex"):
        b = corner_cut(p, closed=True, lam=scalar, mu=0.25, levels=3)
    c = corner_cut(p, closed=True, lam=lists, mu=0.25, levels=3)
    assert np.abs(a - b).max() == 0 and np.abs(a - c).max() < 1e-15
    # a per-vertex array is inherited by the descendants
    arr = RNG.uniform(0.15, 0.3, n)
    d = corner_cut(p, closed=True, lam=arr, mu=0.25, levels=3)
    e = corner_cut(p, closed=True, lam=lambda k, i: arr[i >> (k - 1)], mu=0.25, levels=3)
    assert np.abs(d - e).max() == 0
    # a short per-level list repeats its last entry
    f = corner_cut(p, closed=True, lam=[0.2, 0.3], mu=0.25, levels=4)
    g = corner_cut(p, closed=True, lam=[0.2, 0.3, 0.3, 0.3], mu=0.25, levels=4)
    assert np.array_equal(f, g)


# ------------------------------------------------------------------------------------
# Bad input


@pytest.mark.parametrize(
    "points, closed",
    [
        ([[0, 0], [np.nan, 1], [1, 1]], True),
        ([[0, 0], [np.inf, 1]], False),
        ([[0, 0]], False),
        ([[0, 0], [1, 1]], True),
        ([[0, 0, 0, 0], [1, 1, 1, 1]], False),
        ("abc", False),
    ],
)
def test_bad_points(points, closed):
    with pytest.raises(GeometryError):
        corner_cut(points, closed=closed, levels=1)


def test_constraint_violation_names_level_edge_and_values():
    p = random_polygon(6)
    lam2 = np.full(12, 0.25)
    mu2 = np.full(12, 0.25)
    lam2[4], mu2[3] = 0.5, 0.6
    with pytest.raises(ParameterError, match=r"level 2, edge 3: mu_3 \+ lam_4 = 0.6 \+ 0.5 >= 1"):
        corner_cut(p, closed=True, lam=[0.25, lam2], mu=[0.25, mu2], levels=2)
    with pytest.raises(ParameterError, match=r"level 1, vertex 0: lam_0 = -0.1 must be > 0"):
        corner_cut(p, closed=True, lam=-0.1, mu=0.2, levels=1)
    with pytest.raises(ParameterError, match="not finite"):
        corner_cut(p, closed=True, lam=math.nan, mu=0.2, levels=1)


def test_schedule_failures():
    p = random_polygon(4)

    def boom(k, i):
        raise ZeroDivisionError("nope")

    with pytest.raises(ParameterError, match=r"level 1, vertex 0: schedule lam failed"):
        corner_cut(p, closed=True, lam=boom, mu=0.25, levels=2)
    with pytest.raises(ParameterError, match=r"level 1: schedule mu returned shape \(3,\)"):
        corner_cut(p, closed=True, mu=lambda k, i: np.ones(3) * 0.2, levels=2)
    with pytest.raises(ParameterError, match="not finite"):
        corner_cut(p, closed=True, mu=lambda k, i: np.nan, levels=2)
    with pytest.raises(ParameterError, match="returned"):
        corner_cut(p, closed=True, mu=lambda k, i: "x", levels=1)
    with pytest.raises(ParameterError, match="has 3 values"):
        corner_cut(p, closed=True, mu=np.full(3, 0.2), levels=1)

    class Mine(CgdslError):
        pass

    def script_error(k, i):
        raise Mine("from the script")

    with pytest.raises(Mine):
        corner_cut(p, closed=True, lam=script_error, levels=1)


def test_levels_tol_and_budget():
    p = random_polygon(4)
    with pytest.raises(ParameterError, match="exactly one"):
        corner_cut(p, closed=True, levels=2, tol=0.1)
    with pytest.raises(ParameterError, match="exactly one"):
        corner_cut(p, closed=True)
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(ParameterError):
            corner_cut(p, closed=True, levels=bad)
    for bad in (0, -1.0, math.nan, math.inf):
        with pytest.raises(ParameterError):
            corner_cut(p, closed=True, tol=bad)
    with pytest.raises(BudgetError, match="budget"):
        corner_cut(p, closed=True, levels=10**9)
    with pytest.raises(BudgetError, match="budget"):
        corner_cut(p, closed=True, levels=int(math.log2(MAX_CURVE_POINTS / 4)) + 1)
    with pytest.raises(ParameterError, match="contraction"):
        corner_cut(p, closed=True, lam=lambda k, i: 0.25, tol=0.01)
    res = corner_cut_result(p, closed=True, lam=lambda k, i: 0.25, tol=0.01, contraction=0.5)
    assert res.bound_guaranteed and res.error_bound <= 0.01
    with pytest.raises(BudgetError):
        corner_cut(p, closed=True, tol=1e-300)
    # a schedule's contraction only counts when it gives both parameters
    mixed = corner_cut_result(p, closed=True, lam=SQUARE_TO_CIRCLE, mu=lambda k, i: 0.2,
                              levels=2)
    assert not mixed.bound_guaranteed
    both = corner_cut_result(p, closed=True, lam=SQUARE_TO_CIRCLE, mu=SQUARE_TO_CIRCLE,
                             levels=2)
    assert both.bound_guaranteed and both.contraction == 0.5
