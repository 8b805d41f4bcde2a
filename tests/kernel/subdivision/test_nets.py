"""Rectangular-net cutting (seed 18.3, 18.4) against independent facts.

References written here, not imported from the program: a one-dimensional corner-cutting
loop, scipy's B-spline evaluator, cross products of the cells, convergence of many levels.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.interpolate import BSpline

from cgdsl.errors import BudgetError, CgdslWarning, GeometryError, ParameterError
from cgdsl.kernel.subdivision.nets import (
    NET_METHODS,
    cell_planarity,
    cross_cut_matrix,
    cut_net,
    make_net,
    net_refinement_matrix,
    net_topology,
    parallel_line_level,
    planar_quad_net,
)
from cgdsl.kernel.subdivision.nets_theory import (
    chaikin_net_bspline,
    check_net_smoothness,
    net_differences,
    net_error_bound,
    net_limit_normals,
    net_limit_points,
)

RNG = np.random.default_rng(20261212)


def cut_polygon_1d(P: np.ndarray, back: np.ndarray, fwd: np.ndarray, closed: bool) -> np.ndarray:
    """(18.1.1) by a plain loop: vertex k makes P_k + back_k (P_k-1 - P_k) and
    P_k + fwd_k (P_k+1 - P_k); open polygons repeat their end points."""
    n = len(P)
    out = []
    for k in range(n):
        prev = P[(k - 1) % n] if closed else P[max(k - 1, 0)]
        nxt = P[(k + 1) % n] if closed else P[min(k + 1, n - 1)]
        out.append(P[k] + back[k] * (prev - P[k]))
        out.append(P[k] + fwd[k] * (nxt - P[k]))
    return np.array(out)


def cut_rows_then_columns(P, lam_j, mu_j, sig_i, tau_i, closed_i=False, closed_j=False):
    """Tensor product reference: every polygon along j, then every polygon along i."""
    N, M = P.shape[:2]
    A = np.array([cut_polygon_1d(P[i], lam_j, mu_j, closed_j) for i in range(N)])
    B = np.array([cut_polygon_1d(A[:, j], tau_i, sig_i, closed_i) for j in range(2 * M)])
    return B.transpose(1, 0, 2)


def cut_columns_then_rows(P, lam_j, mu_j, sig_i, tau_i, closed_i=False, closed_j=False):
    N, M = P.shape[:2]
    A = np.array([cut_polygon_1d(P[:, j], tau_i, sig_i, closed_i) for j in range(M)])
    A = A.transpose(1, 0, 2)
    return np.array([cut_polygon_1d(A[i], lam_j, mu_j, closed_j) for i in range(2 * N)])


def uniform_params(N, M):
    lam = RNG.uniform(0.1, 0.3, M)
    mu = RNG.uniform(0.1, 0.3, M)
    sig = RNG.uniform(0.1, 0.3, N)
    tau = RNG.uniform(0.1, 0.3, N)
    return lam, mu, sig, tau


@pytest.mark.parametrize("closed", [(False, False), (True, False), (True, True)])
def test_cross_uniform_is_tensor_product_of_curve_rule(closed):
    N, M = 5, 6
    P = RNG.normal(size=(N, M, 3))
    lam, mu, sig, tau = uniform_params(N, M)
    ref = cut_rows_then_columns(P, lam, mu, sig, tau, *closed)
    ref2 = cut_columns_then_rows(P, lam, mu, sig, tau, *closed)
    # Uniform per row/column: the order of the two half-steps does not matter (18.3.2).
    np.testing.assert_allclose(ref, ref2, atol=1e-13)
    shape = (N, M)
    grid = lambda a, axis: np.broadcast_to(a[None, :] if axis else a[:, None], shape)  # noqa: E731
    net = make_net(P, *closed)
    got = cut_net(net, "cross", lam=grid(lam, 1), mu=grid(mu, 1), sigma=grid(sig, 0),
                  tau=grid(tau, 0), levels=1, check=False)
    np.testing.assert_allclose(got.points, ref, atol=1e-13)
    S = cross_cut_matrix(lam, mu, sig, tau, *closed)
    np.testing.assert_allclose((S @ P.reshape(-1, 3)).reshape(2 * N, 2 * M, 3), ref, atol=1e-13)


def test_cross_nonuniform_order_matters_and_we_cut_along_j_first():
    N, M = 4, 5
    P = RNG.normal(size=(N, M, 3))
    lam, mu, sig, tau = (RNG.uniform(0.1, 0.3, (N, M)) for _ in range(4))
    got = cut_net(make_net(P), "cross", lam, mu, sig, tau, levels=1, check=False).points
    # Reference: along j with each vertex's own ratios, then along i with the ratios of the
    # vertex each intermediate point came from.
    A = np.array([cut_polygon_1d(P[i], lam[i], mu[i], False) for i in range(N)])
    sig2, tau2 = np.repeat(sig, 2, axis=1), np.repeat(tau, 2, axis=1)
    B = np.array([cut_polygon_1d(A[:, j], tau2[:, j], sig2[:, j], False) for j in range(2 * M)])
    np.testing.assert_allclose(got, B.transpose(1, 0, 2), atol=1e-13)
    C = np.array([cut_polygon_1d(P[:, j], tau[:, j], sig[:, j], False) for j in range(M)])
    C = C.transpose(1, 0, 2)
    lam2, mu2 = np.repeat(lam, 2, axis=0), np.repeat(mu, 2, axis=0)
    D = np.array([cut_polygon_1d(C[i], lam2[i], mu2[i], False) for i in range(2 * N)])
    assert np.abs(D - got).max() > 1e-3


def test_printed_cross_matrix_18_3_2():
    """The 4x4 block of (18.3.2) for cell (i, j), in the seed's names: tau_i (from row i
    towards i+1) is our sigma_i, sigma_i+1 (from row i+1 towards i) our tau_i+1.
    The printed third and fourth rows say lambda_i+1; lambda is uniform per column j, so
    it must read lambda_j+1 (a misprint: with lambda_i+1 this test fails)."""
    N, M = 4, 5
    lam, mu, sig, tau = uniform_params(N, M)
    S = cross_cut_matrix(lam, mu, sig, tau).toarray()
    i, j = 1, 2
    t_i, s_i1, m_j, l_j1 = sig[i], tau[i + 1], mu[j], lam[j + 1]
    printed = np.array([
        [(1 - m_j) * (1 - t_i), (1 - m_j) * t_i, m_j * (1 - t_i), m_j * t_i],
        [(1 - m_j) * s_i1, (1 - m_j) * (1 - s_i1), m_j * s_i1, m_j * (1 - s_i1)],
        [l_j1 * (1 - t_i), l_j1 * t_i, (1 - l_j1) * (1 - t_i), (1 - l_j1) * t_i],
        [l_j1 * s_i1, l_j1 * (1 - s_i1), (1 - l_j1) * s_i1, (1 - l_j1) * (1 - s_i1)],
    ])
    M2 = 2 * M
    # Seed's P_2i,2j / P_2i+1,2j / P_2i,2j+1 / P_2i+1,2j+1 of the cell are our fine points
    # (2i+1, 2j+1), (2i+2, 2j+1), (2i+1, 2j+2), (2i+2, 2j+2).
    rows = [(2 * i + 1) * M2 + 2 * j + 1, (2 * i + 2) * M2 + 2 * j + 1,
            (2 * i + 1) * M2 + 2 * j + 2, (2 * i + 2) * M2 + 2 * j + 2]
    cols = [i * M + j, (i + 1) * M + j, i * M + j + 1, (i + 1) * M + j + 1]
    block = S[np.ix_(rows, cols)]
    np.testing.assert_allclose(block, printed, atol=1e-15)
    assert np.allclose(S[rows].sum(axis=1), 1) and np.allclose(block.sum(axis=1), 1)


def periodic_quadratic(c: np.ndarray, h: float, o: float) -> BSpline:
    """Uniform periodic quadratic B-spline: control point k spans [o + k h, o + (k+3) h]."""
    n = len(c)
    ext = c[np.arange(n + 2) % n]
    return BSpline(o + h * np.arange(n + 5), ext, 2)


def eval_tensor(P: np.ndarray, h: float, o: float, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Biquadratic periodic tensor-product B-spline surface at the grid u x v."""
    N, M, d = P.shape
    along_j = np.array([periodic_quadratic(P[i], h, o)(v) for i in range(N)])  # (N, len v, d)
    out = np.array([periodic_quadratic(along_j[:, k], h, o)(u) for k in range(len(v))])
    return out.transpose(1, 0, 2)


def test_chaikin_cross_cutting_is_biquadratic_bspline():
    N, M = 5, 6
    P = RNG.normal(size=(N, M, 3))
    net = make_net(P, closed_i=True, closed_j=True)
    fine = cut_net(net, "cross", 0.25, 0.25, 0.25, 0.25, levels=2).points
    u = np.linspace(2.0, N + 1.5, 11)
    v = np.linspace(2.0, M + 1.5, 13)
    coarse_s = eval_tensor(P, 1.0, 0.0, u, v)
    # Two midpoint knot insertions: spacing 1/4, offset 0.5 + 0.25 (one shift per level).
    fine_s = eval_tensor(fine, 0.25, 0.75, u, v)
    np.testing.assert_allclose(fine_s, coarse_s, atol=1e-12)
    # (18.4.7) with Chaikin ratios: the cell limit point is the surface at the knot (i+2, j+2).
    star = net_limit_points(net, 0.25, 0.25, 0.25, 0.25)
    knots = eval_tensor(P, 1.0, 0.0, np.arange(N) + 2.0, np.arange(M) + 2.0)
    np.testing.assert_allclose(star, knots, atol=1e-12)


def test_chaikin_normals_match_bspline_derivatives():
    N, M = 5, 5
    P = RNG.normal(size=(N, M, 3))
    net = make_net(P, closed_i=True, closed_j=True)
    n = net_limit_normals(net, 0.25, 0.25, 0.25, 0.25)
    u, v = np.arange(N) + 2.0, np.arange(M) + 2.0
    e = 1e-5
    Su = (eval_tensor(P, 1, 0, u + e, v) - eval_tensor(P, 1, 0, u - e, v)) / (2 * e)
    Sv = (eval_tensor(P, 1, 0, u, v + e) - eval_tensor(P, 1, 0, u, v - e)) / (2 * e)
    ref = np.cross(Sv, Su)  # T1 along j (v), T2 along i (u)
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    assert np.abs(np.einsum("ijk,ijk->ij", n, ref) - 1).max() < 1e-8


def chain(cell: np.ndarray, method: str, prm, levels: int) -> np.ndarray:
    """Refine a single cell and keep its new face (fine cell (1, 1)) each level: the cell's
    successor depends only on its four points, so this is the full refinement, locally."""
    X = cell
    for _ in range(levels):
        X = cut_net(make_net(X), method, *prm, levels=1, check=False).points[1:3, 1:3]
    return X


@pytest.mark.parametrize("method", ["affine-frame", "cross"])
def test_limit_point_18_4_7_vs_many_levels(method):
    prm = (0.2, 0.3, 0.15, 0.25)  # lam, mu, sigma, tau: all different, in the G1 region
    for _ in range(3):
        cell = RNG.normal(size=(2, 2, 3))
        X = chain(cell, method, prm, 45)
        star = net_limit_points(make_net(cell), *prm)[0, 0]
        assert np.abs(X - star).max() < 1e-9
        # Swapping the roles of sigma and tau (a plausible misprint) is far off.
        wrong = net_limit_points(make_net(cell), prm[0], prm[1], prm[3], prm[2])[0, 0]
        assert np.abs(wrong - star).max() > 1e-3


@pytest.mark.parametrize("method", ["affine-frame", "cross"])
def test_limit_normal_theorem_18_4_4_vs_refined_cells(method):
    prm = (0.2, 0.3, 0.15, 0.25)
    for _ in range(3):
        cell = RNG.normal(size=(2, 2, 3))
        X = chain(cell, method, prm, 40)
        # Finite differences of the refined net: the diagonals of the tiny cell, whose
        # corners run cyclically (P00, P01, P11, P10).
        fd = np.cross(X[1, 1] - X[0, 0], X[1, 0] - X[0, 1])
        fd /= np.linalg.norm(fd)
        n = net_limit_normals(make_net(cell), *prm)[0, 0]
        assert abs(fd @ n - 1) < 1e-7
        # The same with a neighbourhood: a 4x4 net refined 5 levels; the limit normal of
        # cell (1, 1) against the cell that descends from it.
    P = RNG.normal(size=(4, 4, 3)) * 0.2 + np.stack(np.meshgrid(
        np.arange(4.0), np.arange(4.0), [0.0], indexing="ij"), -1)[:, :, 0, :]
    fine = cut_net(make_net(P), method, *prm, levels=6, check=False).points
    c = 1
    for _ in range(6):
        c = 2 * c + 1
    q = fine[c:c + 2, c:c + 2]
    fd = np.cross(q[1, 1] - q[0, 0], q[1, 0] - q[0, 1])
    fd /= np.linalg.norm(fd)
    n = net_limit_normals(make_net(P), *prm)[1, 1]
    assert abs(fd @ n - 1) < 1e-5


def planar_net(N: int, M: int, rng: np.random.Generator = RNG) -> np.ndarray:
    """A generic net of planar quads (a discrete conjugate net): first row and column
    free, then each P_i+1,j+1 = P_ij + alpha (P_i,j+1 - P_ij) + beta (P_i+1,j - P_ij) in
    the plane of the other three, alpha and beta random, so the cells are neither
    parallelograms nor trapezoids."""
    P = np.zeros((N, M, 3))
    P[0] = np.cumsum(0.3 * rng.normal(size=(M, 3)) + [1.0, 0, 0], axis=0)
    P[1:, 0] = P[0, 0] + np.cumsum(0.3 * rng.normal(size=(N - 1, 3)) + [0, 1.0, 0.5], axis=0)
    for i in range(N - 1):
        for j in range(M - 1):
            al, be = rng.uniform(0.9, 1.15, 2)
            P[i + 1, j + 1] = P[i, j] + al * (P[i, j + 1] - P[i, j]) + be * (P[i + 1, j] - P[i, j])
    return P


def revolution_net(N: int, M: int) -> np.ndarray:
    r = np.linspace(1.0, 2.5, N) + RNG.uniform(0, 0.2, N)
    z = np.cumsum(RNG.uniform(0.3, 0.8, N))
    th = np.linspace(0, 2.0, M)
    return np.stack([r[:, None] * np.cos(th), r[:, None] * np.sin(th),
                     np.broadcast_to(z[:, None], (N, M))], axis=-1)


@pytest.mark.parametrize("maker", [planar_net, revolution_net])
def test_parallel_line_keeps_planar_cells_planar(maker):
    P = maker(4, 5)
    assert cell_planarity(P).max() < 1e-12
    with warnings.catch_warnings():
        warnings.simplefilter("error", CgdslWarning)
        fine = cut_net(make_net(P), "parallel-line", 0.2, 0.25, 0.2, 0.25, levels=3).points
    assert fine.shape == (32, 40, 3)
    # Independent planarity measure: determinant of the three edge vectors over size^3.
    p00, p01, p10, p11 = fine[:-1, :-1], fine[:-1, 1:], fine[1:, :-1], fine[1:, 1:]
    vol = np.abs(np.einsum("...k,...k->...", np.cross(p01 - p00, p10 - p00), p11 - p00))
    size = np.linalg.norm(p11 - p00, axis=-1)
    assert (vol / size**3).max() < 1e-12
    if maker is planar_net:
        # Cross cutting of a generic planar-quad net does not keep it planar.
        other = cut_net(make_net(P), "cross", 0.2, 0.25, 0.2, 0.25, levels=1).points
        assert cell_planarity(other).max() > 1e-4


def test_parallel_line_ratios_are_the_corrected_18_3_5():
    P = planar_net(3, 4)
    S, r = parallel_line_level(P, 0.2, 0.25, 0.2, 0.25)
    i, j = 0, 1
    a = P[i, j + 1] - P[i, j]
    a2 = P[i + 1, j + 1] - P[i + 1, j]
    b = P[i + 1, j] - P[i, j]
    c = P[i + 1, j + 1] - P[i, j + 1]
    tau_ratio = np.linalg.norm(np.cross(b, a)) / np.linalg.norm(np.cross(c, a))
    sig_ratio = np.linalg.norm(np.cross(b, a2)) / np.linalg.norm(np.cross(c, a2))
    # Our sigma[i] (near i on edge i..i+1) is the seed's tau_ij; our tau[i+1] its sigma_i+1,j.
    assert r["sigma"][i, j + 1] / r["sigma"][i, j] == pytest.approx(tau_ratio, rel=1e-12)
    assert r["tau"][i + 1, j + 1] / r["tau"][i + 1, j] == pytest.approx(sig_ratio, rel=1e-12)
    assert abs(tau_ratio - 1) > 0.01 and abs(sig_ratio - 1) > 0.01  # the test is not vacuous
    # The printed (18.3.5): the first line divides by |a' x a| (small: a and a' are nearly
    # parallel), the second multiplies by |a' x a'| = 0.
    printed_tau = np.linalg.norm(np.cross(b, a)) / np.linalg.norm(np.cross(a2, a))
    printed_sig = np.linalg.norm(np.cross(a2, a2)) / np.linalg.norm(np.cross(b, a2))
    assert printed_tau > 3 * tau_ratio and printed_sig == 0.0
    # On a trapezoid (surface of revolution) a is parallel to a': the printed tau blows up.
    T = revolution_net(2, 3)
    ta, ta2 = T[0, 1] - T[0, 0], T[1, 1] - T[1, 0]
    assert np.linalg.norm(np.cross(ta2, ta)) < 1e-6 * np.linalg.norm(
        np.cross(T[1, 0] - T[0, 0], ta))
    # The corrected ratios make the cut lines parallel to the net's edges.
    Q = (parallel_line_level(P, 0.2, 0.25, 0.2, 0.25)[0] @ P.reshape(-1, 3)).reshape(6, 8, 3)
    e_fine = Q[2 * i + 1, 2 * j + 2] - Q[2 * i + 1, 2 * j + 1]
    assert np.linalg.norm(np.cross(e_fine, a)) < 1e-12 * np.linalg.norm(a) * np.linalg.norm(e_fine)


def test_parallel_line_warns_on_non_planar_and_refuses_closed():
    P = planar_net(3, 4)
    P[1, 1] += [0.0, 0.3, 0.1]
    with pytest.warns(CgdslWarning, match="planar"):
        cut_net(make_net(P), "parallel-line", 0.2, 0.2, 0.2, 0.2, levels=1)
    with pytest.raises(ParameterError, match="open net"):
        cut_net(make_net(planar_net(3, 4), closed_j=True), "parallel-line", levels=1)


def test_parallel_line_propagated_ratio_violation_names_level_and_edge():
    # A cell narrowing along j: the cut lines keep their distance from the edges, so the
    # propagated ratios grow (0.3 / 0.3 = 1 at column 1) and the cuts cross.
    P = np.array([[[0, 0, 0], [1, 0, 0], [2, 0, 0]],
                  [[0, 1, 0], [1, 0.3, 0], [2, 0.1, 0]]], dtype=float)
    with pytest.raises(ParameterError, match=r"parallel-line cutting, level 0: .*\(0, 1\)"):
        cut_net(make_net(P), "parallel-line", 0.2, 0.2, 0.3, 0.3, levels=1)


def test_edge_constraint_violation_names_level_edge_values():
    net = make_net(RNG.normal(size=(3, 4, 3)))
    with pytest.raises(ParameterError, match=r"level 0.*\(0, 0\) and \(0, 1\).*mu = 0\.6.*0\.5"):
        cut_net(net, "affine-frame", lam=0.5, mu=0.6, levels=1)
    with pytest.raises(ParameterError, match=r"level 1.*sigma = 0\.7"):
        cut_net(net, "cross", sigma=[0.2, 0.7], tau=[0.2, 0.4], levels=2)
    tau = np.full((3, 4), 0.2)
    tau[2, 3] = 0.9
    with pytest.raises(ParameterError, match=r"\(1, 3\) and \(2, 3\)"):
        cut_net(net, "affine-frame", tau=tau, levels=1)


def test_bad_input_refused():
    net = make_net(RNG.normal(size=(3, 3, 3)))
    with pytest.raises(ParameterError, match="not finite"):
        cut_net(net, "cross", lam=float("nan"), levels=1)
    bad = np.zeros((3, 3, 3))
    bad[1, 2, 0] = np.nan
    with pytest.raises(GeometryError, match=r"\(1, 2\)"):
        make_net(bad)
    with pytest.raises(BudgetError):
        cut_net(net, "affine-frame", levels=40)
    with pytest.raises(BudgetError):
        cut_net(net, "parallel-line", levels=40)
    for absurd in (10**9, 1e300):  # refused at once, no size arithmetic on the count
        with pytest.raises(BudgetError):
            cut_net(net, "cross", levels=absurd)
    with pytest.raises(ParameterError):
        cut_net(net, "cross", levels=float("inf"))
    for lv in (-1, 2.5):
        with pytest.raises(ParameterError):
            cut_net(net, "cross", levels=lv)
    with pytest.raises(ParameterError, match="unknown"):
        cut_net(net, "zigzag")
    with pytest.raises(GeometryError):
        make_net(np.zeros((1, 4, 3)))


@pytest.mark.parametrize("method", ["affine-frame", "cross", "one-way"])
def test_open_boundary_is_the_curve_cut_of_the_boundary_polygon(method):
    N, M = 4, 5
    P = RNG.normal(size=(N, M, 3))
    lam, mu, sig, tau = 0.2, 0.3, 0.15, 0.25
    fine = cut_net(make_net(P), method, lam, mu, sig, tau, levels=1, check=False).points
    ref_row = cut_polygon_1d(P[0], np.full(M, lam), np.full(M, mu), False)
    np.testing.assert_allclose(fine[0], ref_row, atol=1e-14)
    if method != "one-way":
        ref_col = cut_polygon_1d(P[:, -1], np.full(N, tau), np.full(N, sig), False)
        np.testing.assert_allclose(fine[:, -1], ref_col, atol=1e-14)
        for a, b in ((0, 0), (0, -1), (-1, 0), (-1, -1)):
            np.testing.assert_allclose(fine[a, b], P[a, b], atol=1e-15)


@pytest.mark.parametrize("method", ["affine-frame", "cross", "one-way", "parallel-line"])
def test_rows_sum_to_one_and_topology(method):
    if method == "parallel-line":
        # its matrices depend on the points (propagated ratios): two levels on a planar net
        P = planar_net(3, 4)
        mats = []
        for level in range(2):
            S, ratios = parallel_line_level(P, 0.2, 0.3, 0.1, 0.25, level=level)
            mats.append(S)
            P = (S @ P.reshape(-1, 3)).reshape(2 * P.shape[0], 2 * P.shape[1], 3)
        # the propagated ratios differ from the given ones, so the rows are not trivial
        assert np.ptp(ratios["sigma"]) > 1e-3
    else:
        shape, mats = net_refinement_matrix((3, 4), method, 0.2, 0.3, 0.1, 0.25, levels=2,
                                            closed_j=True)
    for S in mats:
        np.testing.assert_allclose(np.asarray(S.sum(axis=1)).ravel(), 1.0, atol=1e-14)
    assert net_topology((5, 6)).euler_characteristic() == 1
    assert net_topology((5, 6), True, True).euler_characteristic() == 0
    assert net_topology((5, 6), True, True).is_closed


def test_quasi_g1_region_warnings_are_sharp():
    def warns(*prm, method="affine-frame"):
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            check_net_smoothness(*prm, method=method)
        return any(issubclass(w.category, CgdslWarning) for w in rec)

    third = 1 / 3
    assert not warns(0.25, 0.25, 0.25, 0.25)
    # Omega_1 is closed: lam + 2 mu = 1 is inside, a hair beyond is outside.
    assert not warns(third, third, 0.2, 0.2)
    assert warns(third, third + 1e-9, 0.2, 0.2)
    assert not warns(0.2, 0.4, 0.2, 0.2)
    assert warns(0.2, 0.4 + 1e-9, 0.2, 0.2)
    # Omega_2 is open: all four 1/3 gives R = r = 2/3 on the line R = 2(1 - r).
    assert warns(third, third, third, third)
    e = 1e-9
    assert not warns(third - e, third - e, third - e, third - e)
    # The tensor-product methods only need the curve region in each direction.
    assert not warns(third, third, third, third, method="cross")


def test_per_vertex_arrays_are_inherited_by_fine_points():
    N, M = 3, 3
    P = RNG.normal(size=(N, M, 3))
    mu = RNG.uniform(0.1, 0.3, (N, M))
    two = cut_net(make_net(P), "affine-frame", mu=mu, levels=2, check=False).points
    one = cut_net(make_net(P), "affine-frame", mu=mu, levels=1, check=False)
    again = cut_net(one, "affine-frame", mu=np.repeat(np.repeat(mu, 2, 0), 2, 1), levels=1,
                    check=False).points
    np.testing.assert_allclose(two, again, atol=1e-14)
    assert set(NET_METHODS) == {"one-way", "cross", "parallel-line", "affine-frame"}


def test_planar_quad_net_cells_are_flat_and_cut_flat():
    row = np.cumsum(0.3 * RNG.normal(size=(5, 3)) + [1, 0, 0], axis=0)
    col = row[0] + np.cumsum(0.3 * RNG.normal(size=(4, 3)) + [0, 1, 0], axis=0)
    col = np.concatenate([row[:1], col])
    net = planar_quad_net(row, col, RNG.uniform(0.95, 1.05, (4, 4)), 1.02)
    P = net.points
    np.testing.assert_allclose(P[0], row)
    np.testing.assert_allclose(P[:, 0], col)
    p00, p01, p10, p11 = P[:-1, :-1], P[:-1, 1:], P[1:, :-1], P[1:, 1:]
    vol = np.abs(np.einsum("...k,...k->...", np.cross(p01 - p00, p10 - p00), p11 - p00))
    assert (vol / np.linalg.norm(p11 - p00, axis=-1) ** 3).max() < 1e-13
    fine = cut_net(net, "parallel-line", 0.2, 0.2, 0.2, 0.2, levels=2).points
    assert cell_planarity(fine).max() < 1e-12


def test_printed_matrices_18_4_12_to_18_4_15_with_cyclic_F():
    """One affine-frame step maps the cell F = (P_ij, P_i,j+1, P_i+1,j+1, P_i+1,j) (the
    corrected cyclic (18.4.8)) to F + A dF = (I + A C) F with A, C as printed (18.4.12);
    B = I + C A is (18.4.13) and T D T^-1 (18.4.15). With the printed order of (18.4.8)
    the relation fails."""
    lam, mu, sig, tau = 0.2, 0.3, 0.15, 0.25
    C = np.array([[-1, 1, 0, 0], [0, -1, 1, 0], [0, 0, -1, 1], [1, 0, 0, -1]], float)
    A = np.array([[mu, 0, 0, -sig], [-lam, sig, 0, 0], [0, -tau, lam, 0], [0, 0, -mu, tau]])
    cell = RNG.normal(size=(2, 2, 3))
    fine = cut_net(make_net(cell), "affine-frame", lam, mu, sig, tau, levels=1,
                   check=False).points[1:3, 1:3]
    cyc = lambda Q: np.stack([Q[0, 0], Q[0, 1], Q[1, 1], Q[1, 0]])  # noqa: E731
    np.testing.assert_allclose(cyc(fine), (np.eye(4) + A @ C) @ cyc(cell), atol=1e-14)
    printed_order = np.stack([cell[0, 0], cell[0, 1], cell[1, 0], cell[1, 1]])
    fine_printed = np.stack([fine[0, 0], fine[0, 1], fine[1, 0], fine[1, 1]])
    assert np.abs(fine_printed - (np.eye(4) + A @ C) @ printed_order).max() > 1e-2
    B = np.array([[1 - mu - lam, sig, 0, sig], [lam, 1 - sig - tau, lam, 0],
                  [0, tau, 1 - mu - lam, tau], [mu, 0, mu, 1 - sig - tau]])
    np.testing.assert_allclose(np.eye(4) + C @ A, B, atol=1e-15)
    R = lam + mu
    T = np.array([[sig / tau, -sig * R / (mu * (sig + tau)), -1, 0],
                  [lam / tau, lam / mu, 0, -1],
                  [1, -tau * R / (mu * (sig + tau)), 1, 0],
                  [mu / tau, 1, 0, 1]])
    D = np.diag([1, 1 - R - sig - tau, 1 - R, 1 - sig - tau])
    np.testing.assert_allclose(B @ T, T @ D, atol=1e-14)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(B).real), np.sort(np.diag(D)),
                               atol=1e-14)


def edge_face_misalignment(prm, levels: int, seed: int = 7) -> np.ndarray:
    """1 - |cos| between the normal of a cell's successor and of the edge face above it,
    after 1..levels steps of a 3 x 2 block (closed under refinement: the fine rows 2..4,
    columns 1..2 only use the block's points)."""
    X = np.random.default_rng(seed).normal(size=(3, 2, 3))
    out = []
    for _ in range(levels):
        Y = cut_net(make_net(X), "affine-frame", *prm, levels=1, check=False).points
        X = Y[2:5, 1:3]
        X = (X - X[1, 0]) / np.abs(X - X[1, 0]).max()  # rescale: only directions matter
        n1 = np.cross(X[1, 1] - X[1, 0], X[2, 0] - X[1, 0])
        n3 = np.cross(X[1, 1] - X[1, 0], X[0, 0] - X[1, 0])
        out.append(1 - abs(n1 @ n3) / np.linalg.norm(n1) / np.linalg.norm(n3))
    return np.array(out)


def test_quasi_g1_theorem_18_4_3_inside_and_outside():
    # Inside Omega_1 / Omega_2: the cell and its edge face tend to one tangent plane.
    assert edge_face_misalignment((0.2, 0.3, 0.15, 0.25), 40)[-10:].max() < 1e-9
    assert edge_face_misalignment((0.1, 0.45, 0.2, 0.2), 40)[-10:].max() < 1e-9  # on x+2y=1
    # (tau, sigma) = (0.34, 0.34) is outside Omega_1 (tau > 1 - sigma - tau): the edge
    # face's own edge decays as tau^k, slower than the cell's (1 - r)^k, and keeps the
    # direction of its start: the kink tends to a non-zero limit instead of to 0.
    with pytest.warns(CgdslWarning, match="Omega_1"):
        check_net_smoothness(0.2, 0.2, 0.34, 0.34)
    for seed in range(3):
        m = edge_face_misalignment((0.2, 0.2, 0.34, 0.34), 45, seed)
        assert m[-1] > 1e-5 and m[-1] > 0.5 * m[-15]


def differences(P: np.ndarray, closed: bool) -> tuple[float, float]:
    """Delta (18.4.4) and nabla (18.4.5), written out again for the test."""
    Pi = np.concatenate([P, P[:1]], 0) if closed else P
    Pij = np.concatenate([Pi, Pi[:, :1]], 1) if closed else Pi
    d1 = np.linalg.norm(np.diff(Pij[:, : P.shape[1]], axis=0), axis=-1).max()
    d2 = np.linalg.norm(np.diff(Pij[: P.shape[0]], axis=1), axis=-1).max()
    tw = Pij[1:, 1:] - Pij[1:, :-1] - Pij[:-1, 1:] + Pij[:-1, :-1]
    return max(d1, d2), np.linalg.norm(tw, axis=-1).max()


def test_theorem_18_4_1_recurrences_and_error_bound():
    rng = np.random.default_rng(1841)
    worst_d = worst_n = 0.0
    for trial in range(60):
        lam, mu, sig, tau = rng.uniform(0.05, 0.45, 4)
        closed = bool(trial % 2)
        net = make_net(rng.normal(size=(5, 6, 3)), closed, closed)
        B = max(mu + lam, tau + sig, 1 - lam - mu, 1 - tau - sig)
        C = max(mu + lam, tau + sig, abs(1 - lam - mu - tau - sig))
        D0, N0 = differences(net.points, closed)
        assert (D0, N0) == pytest.approx(net_differences(net))
        for _ in range(4):
            net = cut_net(net, "affine-frame", lam, mu, sig, tau, levels=1, check=False)
            D1, N1 = differences(net.points, closed)
            worst_d = max(worst_d, D1 / (B * D0 + B * N0))
            worst_n = max(worst_n, N1 / (C * N0))
            D0, N0 = D1, N1
    assert worst_d <= 1 + 1e-12 and worst_n <= 1 + 1e-12
    # The bound: every point of a much finer net is within E of its ancestor vertex.
    prm = (0.2, 0.3, 0.15, 0.25)
    for closed in (False, True):
        coarse = cut_net(make_net(RNG.normal(size=(4, 5, 3)), closed, closed), "affine-frame",
                         *prm, levels=1, check=False)
        E = net_error_bound(coarse, *prm)
        h = 6
        fine = cut_net(coarse, "affine-frame", *prm, levels=h, check=False).points
        I, J = np.indices(fine.shape[:2])
        dist = np.linalg.norm(fine - coarse.points[I >> h, J >> h], axis=-1).max()
        assert dist <= E and dist > 0.05 * E  # valid, and not absurdly loose


def test_cut_to_tolerance():
    net = make_net(RNG.normal(size=(4, 4, 3)))
    prm = (0.2, 0.3, 0.15, 0.25)
    tol = 0.5
    out = cut_net(net, "affine-frame", *prm, levels=1, tol=tol)
    assert net_error_bound(out, *prm) <= tol
    k = int(np.log2(out.rows // 4))  # levels it took; one fewer does not reach tol
    prev = cut_net(net, "affine-frame", *prm, levels=k - 1, check=False)
    assert k > 1 and net_error_bound(prev, *prm) > tol
    with pytest.raises(ParameterError, match="tol"):
        cut_net(net, "cross", tol=0.1)
    with pytest.raises(BudgetError, match="tolerance"):  # refused early, not at the budget
        cut_net(net, "affine-frame", *prm, levels=1, tol=1e-12)


def tensor_bspline(ctrl: np.ndarray, h: float, o: float, u: np.ndarray, v: np.ndarray):
    """Uniform biquadratic B-spline, knots o + h k, evaluated by scipy on the grid u x v."""
    nu, nv = ctrl.shape[:2]
    ku, kv = o + h * np.arange(nu + 3), o + h * np.arange(nv + 3)
    along_v = np.array([BSpline(kv, ctrl[i], 2)(v) for i in range(nu)])
    return np.array([BSpline(ku, along_v[:, k], 2)(u) for k in range(len(v))]).transpose(1, 0, 2)


@pytest.mark.parametrize("closed", [False, True])
def test_chaikin_net_bspline_is_the_limit(closed):
    """Open directions: P_-1 = P_0 makes the doubled-end polygon, and each Chaikin step is
    midpoint knot insertion on it: the refined (doubled) net with knots 1 + k/2 (then
    1.5 + k/4) defines the same surface as the coarse one with knots k."""
    N, M = 4, 5
    P = RNG.normal(size=(N, M, 3))
    net = make_net(P, closed, closed)
    S = chaikin_net_bspline(net)
    (u0, u1), (v0, v1) = S.domain
    assert S.domain == ((2.0, N + 2.0), (2.0, M + 2.0))
    u = np.linspace(u0, u1, 9)
    v = np.linspace(v0, v1, 11)
    coarse = tensor_bspline(np.asarray(S.points), 1.0, 0.0, u, v)
    np.testing.assert_allclose(S.evaluate_grid(u, v), coarse, atol=1e-12)
    fine = cut_net(net, "cross", levels=2).points
    if closed:
        ext = fine[np.arange(4 * N + 2) % (4 * N)][:, np.arange(4 * M + 2) % (4 * M)]
        o = 0.75  # the periodic indexing shifts by h/2 per level
    else:
        ext = fine[np.r_[0, np.arange(4 * N), 4 * N - 1]][:, np.r_[0, np.arange(4 * M), 4 * M - 1]]
        o = 1.5  # o' = o + h per level for the doubled-end indexing
    np.testing.assert_allclose(tensor_bspline(ext, 0.25, o, u, v), coarse, atol=1e-12)
    # The boundary of an open net is the quadratic B-spline of the boundary polygon alone.
    if not closed:
        row = BSpline(np.arange(M + 5.0), P[0][np.r_[0, np.arange(M), M - 1]], 2)(v)
        np.testing.assert_allclose(coarse[0], row, atol=1e-12)


def test_one_way_two_step_algorithm_18_3_1():
    N, M = 3, 4
    P = RNG.normal(size=(N, M, 3))
    prm = (0.2, 0.3, 0.15, 0.25)
    one = cut_net(make_net(P), "one-way", *prm, levels=2, levels_i=1, check=False).points
    assert one.shape == (2 * N, 4 * M, 3)
    # Reference: k = 2 cuts of every row polygon (along j), then h = 1 of every column.
    rows = P
    for _ in range(2):
        rows = np.array([cut_polygon_1d(r, np.full(len(r), prm[0]), np.full(len(r), prm[1]),
                                        False) for r in rows])
    ref = np.array([cut_polygon_1d(rows[:, j], np.full(N, prm[3]), np.full(N, prm[2]), False)
                    for j in range(rows.shape[1])]).transpose(1, 0, 2)
    np.testing.assert_allclose(one, ref, atol=1e-14)
    # Constant ratios: k + k one-way cuts equal k cross cuts (the two directions commute).
    a = cut_net(make_net(P), "one-way", *prm, levels=2, check=False).points
    b = cut_net(make_net(P), "cross", *prm, levels=2, check=False).points
    np.testing.assert_allclose(a, b, atol=1e-14)


def test_parallel_line_balanced_anchor_is_flat_and_centred():
    # A strip whose width halves along j (in the plane z = 0.3 y): the cut lines keep their
    # distance, the seed's anchoring lets the ratios double and the cuts cross.
    j = np.arange(6.0)
    w = 1 - 0.1 * j
    net = make_net(np.stack([np.stack([j, 0 * j, 0 * j], 1),
                             np.stack([j, w, 0.3 * w], 1)]))
    with pytest.raises(ParameterError, match="cuts cross") as e:
        cut_net(net, "parallel-line", 0.28, 0.28, 0.28, 0.28, levels=1)
    assert "balanced" in e.value.hint
    fine = cut_net(net, "parallel-line", 0.28, 0.28, 0.28, 0.28, levels=1, anchor="balanced")
    assert fine.shape == (4, 12)
    _, r = parallel_line_level(net.points, 0.28, 0.28, 0.28, 0.28, anchor="balanced")
    s = r["sigma"][:-1]  # per edge row i: propagated along j, centred on 0.28
    np.testing.assert_allclose(np.sqrt(s.max(axis=1) * s.min(axis=1)), 0.28, rtol=1e-12)
    np.testing.assert_allclose(s.max() / s.min(), 2.0, rtol=1e-12)  # the width ratio
    # On a curved flat-quad net both anchorings keep the cells flat.
    P = planar_net(4, 5, np.random.default_rng(1))
    for anchor in ("first", "balanced"):
        f = cut_net(make_net(P), "parallel-line", 0.2, 0.25, 0.2, 0.25, levels=3, anchor=anchor)
        assert cell_planarity(f.points).max() < 1e-12
    with pytest.raises(ParameterError, match="anchor"):
        cut_net(net, "cross", anchor="balanced")


@pytest.mark.parametrize("scale", [1e300, 1e-300])
def test_parallel_line_at_extreme_scales(scale):
    P = planar_net(3, 4, np.random.default_rng(1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow / planarity warnings either
        big = cut_net(make_net(P * scale), "parallel-line", 0.2, 0.25, 0.2, 0.25, levels=2)
    ref = cut_net(make_net(P), "parallel-line", 0.2, 0.25, 0.2, 0.25, levels=2)
    np.testing.assert_allclose(big.points / scale, ref.points, rtol=1e-12, atol=1e-12)


def test_cut_to_tolerance_refuses_a_net_whose_error_bound_overflows():
    # coordinates near 1e300: the squared point differences overflow, so the bound is not
    # a number and no level count follows; the kernel says so (it gave NaN before)
    P = np.array([[[i * 1e300, j, 0.0] for j in range(4)] for i in range(4)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no raw numpy RuntimeWarning either
        with pytest.raises(GeometryError, match="too large for its error bound"):
            cut_net(make_net(P), tol=0.01)
    # the same net with levels is fine (affine combinations stay finite)
    out = cut_net(make_net(P), levels=1)
    assert np.isfinite(out.points).all()
