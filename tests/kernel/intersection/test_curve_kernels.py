"""The curve/curve kernels on Bezier pieces, and their compiled twin (cc_curves).

Independent facts: the blossomed Bezier pieces and their de Casteljau derivatives agree
with scipy's BSpline (homogeneous coordinates, quotient rule) on random curves of degree
1 to 5 with repeated knots, 2D and 3D, polynomial and rational. The compiled kernels give
the same bytes as the numpy reference on every case (seeds, Newton, projections, and
whole intersections: crossings, tangency, overlaps, 3D rational, mixed 2D/3D), and both
refuse an over-budget subdivision with the same message.
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from scipy.interpolate import BSpline

import cgdsl.kernel.intersection.curve_kernels as ck
from cgdsl.errors import BudgetError
from cgdsl.kernel.bspline.splines import BSplineCurve, bezier_curve
from cgdsl.kernel.intersection.curve_curve import intersect_curves


def random_curve(rng: np.random.Generator, degree: int, n: int, dim: int, rational: bool):
    inner = np.sort(rng.uniform(0.1, 0.9, n - degree - 1))
    if inner.size >= 2 and degree >= 2:
        inner[1] = inner[0]  # a double knot
    knots = np.r_[[0.0] * (degree + 1), inner, [1.0] * (degree + 1)]
    w = rng.uniform(0.4, 2.5, n) if rational else None
    return BSplineCurve(degree, knots, rng.normal(size=(n, dim)), w)


def scipy_derivatives(c: BSplineCurve, x: np.ndarray) -> list[np.ndarray]:
    w = np.ones(len(c.points)) if c.weights is None else c.weights
    hom = BSpline(c.knots, np.c_[c.points * w[:, None], w], c.degree)
    h = [hom(x, nu=k) if k <= c.degree else np.zeros((len(x), c.dim + 1)) for k in range(3)]
    A, W = [q[:, :-1] for q in h], [q[:, -1:] for q in h]
    p0 = A[0] / W[0]
    p1 = (A[1] - W[1] * p0) / W[0]
    p2 = (A[2] - 2 * W[1] * p1 - W[2] * p0) / W[0]
    return [p0, p1, p2]


CURVES = [(deg, n, dim, rat) for deg in (1, 2, 3, 5) for dim in (2, 3) for rat in (False, True)
          for n in (deg + 1, deg + 6)]


@pytest.mark.parametrize("deg, n, dim, rat", CURVES)
def test_pieces_and_derivatives_match_scipy(deg: int, n: int, dim: int, rat: bool) -> None:
    rng = np.random.default_rng(100 * deg + 10 * n + dim + rat)
    c = random_curve(rng, deg, n, dim, rat)
    pc = ck.pieces(c, dim)
    # pieces: Bernstein sums of each piece's homogeneous control points (written here)
    for k in range(len(pc.lo)):
        u = np.linspace(0, 1, 7)
        bern = np.stack([comb(deg, i) * u**i * (1 - u) ** (deg - i) for i in range(deg + 1)], 1)
        h = bern @ pc.ctrl[k]
        x = pc.lo[k] + u * (pc.hi[k] - pc.lo[k])
        assert np.allclose(h[:, :-1] / h[:, -1:], scipy_derivatives(c, x)[0], atol=1e-12)
    x = np.r_[np.linspace(0, 1, 41), np.unique(c.knots)]
    ours = ck.eval_pieces(pc, x, 2)
    ref = scipy_derivatives(c, x)
    for k in range(3):
        scale = max(1.0, np.abs(ref[k]).max())
        # one-sided derivatives at a knot: compare where the curve is smooth enough
        smooth = k < deg - 1 or ~np.isin(x, c.knots)
        assert np.allclose(ours[k][smooth], ref[k][smooth], atol=1e-9 * scale), k


def test_a_2d_curve_in_a_3d_pair_lies_in_z_0() -> None:
    c = random_curve(np.random.default_rng(4), 3, 7, 2, True)
    pc = ck.pieces(c, 3)
    x = np.linspace(0, 1, 11)
    p = ck.eval_pieces(pc, x, 0)[0]
    assert np.allclose(p[:, :2], c.evaluate(x)) and np.all(p[:, 2] == 0)


def wiggly(rng: np.random.Generator, n: int, offset: float) -> BSplineCurve:
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n - 2)[1:-1], [1.0] * 4]
    return BSplineCurve(3, knots, np.stack([np.linspace(0, 1, n), offset + 0.3 *
                                            rng.uniform(-1, 1, n)], 1))


def _pairs():
    rng = np.random.default_rng(15)
    yield "wiggly 16", wiggly(rng, 16, 0.0), wiggly(rng, 16, 0.02), 1e-6
    yield "wiggly 64", wiggly(rng, 64, 0.0), wiggly(rng, 64, 0.02), 1e-6
    r = np.random.default_rng(3)
    for k in range(6):
        c1 = random_curve(r, 3, 7, 3, k % 2 == 0)
        c2 = random_curve(r, 2, 6, 2 if k % 3 == 0 else 3, k % 3 == 1)
        if k % 3:  # make them meet: move curve 2 through a point of curve 1
            c2 = BSplineCurve(2, c2.knots, c2.points - c2.evaluate(0.6) + c1.evaluate(0.3),
                              c2.weights)
        yield f"random {k}", c1, c2, 1e-8
    yield "tangent", bezier_curve([[-1, 1], [0, -1], [1, 1]]), bezier_curve([[-2, 0], [2, 0]]), 1e-8
    c = wiggly(np.random.default_rng(2), 9, 0.0)
    yield "overlap", c, c.insert_knot(0.33), 1e-6
    yield "partial overlap", bezier_curve([[0, 0], [2, 2]]), bezier_curve([[1, 1], [3, 3]]), 1e-7
    yield "polylines", BSplineCurve(1, [0, 0, 0.3, 0.6, 1, 1], [[0, 0], [1, 2], [2, -1], [3, 1]]), \
        BSplineCurve(1, [0, 0, 0.5, 1, 1], [[0, 1], [1.5, 0], [3, 0.5]]), 1e-9
    w = np.sqrt(0.5)
    ring = BSplineCurve(2, [0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4], [[1, 0], [1, 1], [0, 1], [-1, 1],
                        [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]], [1, w, 1, w, 1, w, 1, w, 1])
    yield "circle seam", ring, bezier_curve([[-3, 0], [3, 0]]), 1e-9
    d5 = random_curve(np.random.default_rng(9), 5, 9, 2, True)
    yield "degree 5", d5, BSplineCurve(d5.degree, d5.knots, d5.points * [1, -1], d5.weights), 1e-9


PAIRS = list(_pairs())
compiled = pytest.mark.skipif(
    ck.cc_curves is None, reason="cc_curves not built (pip install -e . / make builds it)"
)


def _result_bytes(c1, c2, tol):
    r = intersect_curves(c1, c2, tol)
    return r.points.tobytes(), r.params.tobytes(), r.tangential.tobytes(), repr(r.overlaps)


@compiled
@pytest.mark.parametrize("case", PAIRS, ids=lambda c: c[0])
def test_compiled_equals_numpy(case, monkeypatch) -> None:
    _, c1, c2, tol = case
    dim = max(c1.dim, c2.dim)
    pc1, pc2 = ck.pieces(c1, dim), ck.pieces(c2, dim)
    s = np.linspace(0, 1, 37)
    t = np.linspace(1, 0, 37) ** 2

    def kernels():
        seeds = ck.leaf_seeds(pc1, pc2, 4, 3, 1e-3, 3e-3, 10**6)
        newton = ck.newton_pairs(pc1, pc2, s, t, 1e-15, 1e-15)
        proj = ck.project_points(pc1, pc2, s, t, 1e-15)
        return [a.tobytes() for a in (*seeds, *newton, *proj)], _result_bytes(c1, c2, tol)

    fast = kernels()
    monkeypatch.setattr(ck, "cc_curves", None)
    assert kernels() == fast


@compiled
def test_budget_refusal_is_the_same_in_both(monkeypatch) -> None:
    # a curve against itself (other knots): the pairs along the diagonal never separate
    c = wiggly(np.random.default_rng(2), 9, 0.0)
    pc1, pc2 = ck.pieces(c, 2), ck.pieces(c.insert_knot(0.5), 2)

    def message() -> str:
        with pytest.raises(BudgetError, match="more than 500 segment pairs at level") as e:
            ck.leaf_seeds(pc1, pc2, 8, 8, 1e-3, 3e-3, 500)
        return str(e.value)

    fast = message()
    monkeypatch.setattr(ck, "cc_curves", None)
    assert message() == fast
    ck.leaf_seeds(pc1, pc2, 8, 8, 1e-3, 3e-3, 10**6)  # a larger budget is enough
