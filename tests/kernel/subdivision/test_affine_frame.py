"""Affine-frame cutting on arbitrary topology (seed 18.5) against independent facts:
numpy eigenvalues, exact invariants of the face iteration, convergence, Euler
characteristic, a plain-loop curve reference for the boundary, the rectangular-net
algorithm (18.3.7) on grids."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from cgdsl.errors import BudgetError, CgdslWarning, GeometryError, ParameterError
from cgdsl.kernel.subdivision.affine_frame import (
    affine_frame,
    affine_frame_g1_bound,
    check_affine_frame_g1,
    face_limit_normals,
    face_limit_points,
    nff_eigenvalues,
)
from cgdsl.kernel.subdivision.nets import cut_net, make_net, net_topology
from cgdsl.kernel.subdivision.nets_theory import net_limit_normals
from cgdsl.kernel.subdivision.topology import topology_from_faces

RNG = np.random.default_rng(185)


def prism(n: int):
    """Closed n-gon prism: two n-gon caps (faces 0 and 1) and n quads; valence 3."""
    bottom = list(range(n))
    top = list(range(n, 2 * n))
    faces = [bottom[::-1], top] + [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    ang = 2 * np.pi * np.arange(n) / n
    pts = np.concatenate([np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], 1),
                          np.stack([np.cos(ang), np.sin(ang), np.ones(n)], 1)])
    return topology_from_faces(faces=faces), pts + 0.05 * RNG.normal(size=pts.shape)


def torus(n: int = 6, m: int = 5):
    t = net_topology((n, m), True, True)
    u = 2 * np.pi * np.arange(n) / n
    v = 2 * np.pi * np.arange(m) / m
    U, W = np.meshgrid(u, v, indexing="ij")
    pts = np.stack([(2 + np.cos(W)) * np.cos(U), (2 + np.cos(W)) * np.sin(U), np.sin(W)], -1)
    return t, pts.reshape(-1, 3) + 0.03 * RNG.normal(size=(n * m, 3))


def tetra():
    faces = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    return topology_from_faces(faces=faces), pts


def face_points(t, X, f):
    return X[t.face_vertices[t.face_offsets[f]:t.face_offsets[f + 1]]]


@pytest.mark.parametrize("n", [3, 4, 5, 6, 8])
def test_nff_matrix_eigenvalues_are_corrected_closed_form(n):
    t, X = prism(n)
    mu = RNG.uniform(0.05, 0.45)
    _, _, mats = affine_frame(t, X, mu=mu, levels=1, check=False)
    S = mats[0].toarray()
    cap = t.face_vertices[t.face_offsets[1]:t.face_offsets[2]]  # top cap, an n-gon
    rows = np.arange(t.face_offsets[1], t.face_offsets[2])  # fine vertex = coarse corner
    B = S[np.ix_(rows, cap)]
    assert np.allclose(B.sum(axis=1), 1) and np.allclose(S[rows].sum(axis=1), 1)
    assert np.abs(S[np.ix_(rows, np.setdiff1d(np.arange(len(X)), cap))]).max() == 0
    # B = Cir(1 - 2mu, mu, 0, ..., 0, mu) (18.5.3)
    first = np.zeros(n)
    first[[0, 1, -1]] = [1 - 2 * mu, mu, mu]
    circ = np.array([np.roll(first, k) for k in range(n)])
    np.testing.assert_allclose(B, circ, atol=1e-15)
    ev = np.sort(np.linalg.eigvals(B).real)
    np.testing.assert_allclose(ev, np.sort(nff_eigenvalues(n, mu)), atol=1e-12)
    printed = 1 - 2 * mu * np.sin(np.arange(n) * np.pi / n) ** 2  # the seed's typo
    assert np.abs(np.sort(printed) - ev).max() > 0.01
    # The G1 bound (18.5.5) is where the subdominant eigenvalue meets mu.
    b = affine_frame_g1_bound(n)
    assert nff_eigenvalues(n, b)[1] == pytest.approx(b, abs=1e-14)


@pytest.mark.parametrize("mesh", [prism, torus])
def test_theorem_18_5_1_centroids_on_the_limit(mesh):
    t, X = mesh(5) if mesh is prism else mesh()
    mu = 0.2
    levels = 6
    ft, Y, _ = affine_frame(t, X, mu=mu, levels=levels, check=False)
    cent = np.array([face_points(t, X, f).mean(0) for f in range(t.n_faces)])
    np.testing.assert_allclose(face_limit_points(t, X, mu), cent, atol=1e-14)
    for f in range(t.n_faces):
        n = t.face_sizes[f]
        # The F-faces come first at every level: face f of level k descends from face f.
        Q = face_points(ft, Y, f)
        assert len(Q) == n
        np.testing.assert_allclose(Q.mean(0), cent[f], atol=1e-13)  # centroid kept
        d0 = np.linalg.norm(face_points(t, X, f) - cent[f])
        dk = np.linalg.norm(Q - cent[f])
        lam1 = nff_eigenvalues(n, mu)[1]
        assert dk <= lam1**levels * d0 * (1 + 1e-9)  # B is normal: exact contraction
        assert dk >= 0.1 * lam1**levels * d0  # and not faster: lam1 is the rate


def test_per_corner_ratios_face_limit_is_invariant_weighted_point():
    t, X = torus()
    H = t.n_corners
    mu = RNG.uniform(0.1, 0.3, H)
    lam = RNG.uniform(0.1, 0.3, H)
    lim = face_limit_points(t, X, mu, lam)
    ft, Y, _ = affine_frame(t, X, mu=mu, lam=lam, levels=5, check=False)
    for f in range(t.n_faces):
        Q = face_points(ft, Y, f)
        P = face_points(t, X, f)
        # Convergence of the shrinking face onto the predicted point.
        assert np.linalg.norm(Q - lim[f], axis=1).max() < 0.2 * np.linalg.norm(
            P - lim[f], axis=1).max()
    # Exact invariant: one step maps face f to the F-face f whose corners inherit the
    # ratios, and the predicted limit of that face is the same point.
    ft1, Y1, _ = affine_frame(t, X, mu=mu, lam=lam, levels=1, check=False)
    src = ft1.face_vertices  # fine vertex g is coarse corner g
    again = face_limit_points(ft1, Y1, mu[src], lam[src])[: t.n_faces]
    np.testing.assert_allclose(again, lim, atol=1e-13)
    # Unequal ratios: the limit is not the centroid.
    assert np.abs(lim - np.array([face_points(t, X, f).mean(0)
                                  for f in range(t.n_faces)])).max() > 1e-3


def test_grid_interior_matches_rectangular_affine_frame_18_3_7():
    N, M = 4, 5
    P = RNG.normal(size=(N, M, 3)) * 0.2 + np.stack(
        [*np.meshgrid(np.arange(N), np.arange(M), indexing="ij"), np.zeros((N, M))], -1)
    mu = 0.22
    rect = cut_net(make_net(P), "affine-frame", mu, mu, mu, mu, levels=1).points
    t = net_topology((N, M))
    ft, Y, _ = affine_frame(t, P.reshape(-1, 3), mu=mu, levels=1)
    checked = 0
    for i in range(N - 1):
        for j in range(M - 1):
            f = i * (M - 1) + j
            corners = range(t.face_offsets[f], t.face_offsets[f + 1])
            # Cell corners in order (i,j), (i,j+1), (i+1,j+1), (i+1,j) -> fine rect points
            targets = [(2 * i + 1, 2 * j + 1), (2 * i + 1, 2 * j + 2), (2 * i + 2, 2 * j + 2),
                       (2 * i + 2, 2 * j + 1)]
            for h, (a, b) in zip(corners, targets):
                if t.corner_twin[h] >= 0 and t.corner_twin[t.corner_prev[h]] >= 0:
                    np.testing.assert_allclose(Y[h], rect[a, b], atol=1e-14)
                    checked += 1
    assert checked > 20


def cut_closed_1d(P, lam, mu):
    n = len(P)
    out = []
    for k in range(n):
        out.append(P[k] + lam * (P[k - 1] - P[k]))
        out.append(P[k] + mu * (P[(k + 1) % n] - P[k]))
    return np.array(out)


def boundary_loop(t, X):
    """Boundary vertex loop in the direction of the boundary half-edges."""
    bh = np.flatnonzero(t.corner_twin < 0)
    nxt = {int(t.face_vertices[h]): int(t.face_vertices[t.corner_next[h]]) for h in bh}
    start = min(nxt)
    loop = [start]
    while nxt[loop[-1]] != start:
        loop.append(nxt[loop[-1]])
    return X[loop], loop


def test_open_mesh_boundary_is_the_curve_cut_of_the_boundary_polygon():
    n = 7
    ang = 2 * np.pi * np.arange(n) / n
    X = np.concatenate([[[0, 0, 0.5]], np.stack([np.cos(ang), np.sin(ang),
                                                   0.2 * RNG.normal(size=n)], 1)])
    faces = [[0, 1 + i, 1 + (i + 1) % n] for i in range(n)]  # a fan: no corner vertices
    t = topology_from_faces(faces=faces)
    lam, mu = 0.2, 0.3
    ft, Y, _ = affine_frame(t, X, mu=mu, lam=lam, levels=1, check=False)
    coarse, _ = boundary_loop(t, X)
    fine, _ = boundary_loop(ft, Y)
    ref = cut_closed_1d(coarse, lam, mu)
    # Same cyclic polygon: rotate the fine loop to start where the reference does.
    k = int(np.argmin(np.linalg.norm(fine - ref[0], axis=1)))
    np.testing.assert_allclose(np.roll(fine, -k, axis=0), ref, atol=1e-14)
    # The boundary does not depend on the interior, at any level.
    X2 = X.copy()
    X2[0] += [0.3, -0.2, 1.0]
    _, Y1, _ = affine_frame(t, X, mu=mu, lam=lam, levels=3, check=False)
    ft3, Y2, _ = affine_frame(t, X2, mu=mu, lam=lam, levels=3, check=False)
    _, loop = boundary_loop(ft3, Y2)
    np.testing.assert_allclose(Y1[loop], Y2[loop], atol=1e-14)
    assert np.abs(Y1 - Y2).max() > 0.1


def test_open_grid_keeps_corners_and_euler_characteristic():
    N, M = 4, 4
    P = RNG.normal(size=(N, M, 3))
    t = net_topology((N, M))
    ft, Y, mats = affine_frame(t, P.reshape(-1, 3), mu=0.2, levels=3)
    assert ft.euler_characteristic() == t.euler_characteristic() == 1
    for corner in (P[0, 0], P[0, -1], P[-1, 0], P[-1, -1]):
        assert np.linalg.norm(Y - corner, axis=1).min() < 1e-14
    for S in mats:
        np.testing.assert_allclose(np.asarray(S.sum(axis=1)).ravel(), 1, atol=1e-14)


@pytest.mark.parametrize("mesh", [prism, torus, tetra])
def test_closed_stays_closed_and_euler_characteristic_kept(mesh):
    t, X = mesh(5) if mesh is prism else mesh()
    ft, Y, mats = affine_frame(t, X, mu=0.2, levels=3, check=False)
    assert ft.is_closed
    assert ft.euler_characteristic() == t.euler_characteristic()
    assert Y.shape == (ft.n_vertices, 3)
    for S in mats:
        np.testing.assert_allclose(np.asarray(S.sum(axis=1)).ravel(), 1, atol=1e-14)


def warns(fn, *a, **k) -> bool:
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        fn(*a, **k)
    return any(issubclass(w.category, CgdslWarning) for w in rec)


def test_g1_bound_warnings_exactly_outside():
    assert affine_frame_g1_bound(3) == pytest.approx(0.25)
    assert affine_frame_g1_bound(4) == pytest.approx(1 / 3)
    assert affine_frame_g1_bound(5) == pytest.approx(1 / (4 * np.sin(np.pi / 5) ** 2 + 1))
    tt, _ = tetra()  # n = 3: closed end mu <= 1/4 is inside
    assert not warns(check_affine_frame_g1, tt, 0.25)
    assert warns(check_affine_frame_g1, tt, 0.25 + 1e-9)
    qt, _ = torus()  # n = 4: mu < 1/3 strictly (KERNEL.md correction)
    assert not warns(check_affine_frame_g1, qt, 1 / 3 - 1e-9)
    assert warns(check_affine_frame_g1, qt, 1 / 3)
    pt, _ = prism(6)  # valence 3 vertices: n = 3
    assert warns(check_affine_frame_g1, pt, 0.3)
    # Per-corner ratios: checked with the largest, and the message says so.
    mu = np.full(qt.n_corners, 0.2)
    mu[7] = 0.34
    with pytest.warns(CgdslWarning, match="largest"):
        check_affine_frame_g1(qt, mu)


def test_quad_normals_agree_with_theorem_18_4_4_and_refinement():
    t, X = torus()
    mu = 0.2
    n_af = face_limit_normals(t, X, mu)
    P = X.reshape(6, 5, 3)
    n_net = net_limit_normals(make_net(P, True, True), mu, mu, mu, mu).reshape(-1, 3)
    np.testing.assert_allclose(n_af, n_net, atol=1e-13)
    ft, Y, _ = affine_frame(t, X, mu=mu, levels=7, check=False)
    for f in range(t.n_faces):
        q = face_points(ft, Y, f)
        fd = np.cross(q[2] - q[0], q[3] - q[1])
        assert fd @ n_af[f] / np.linalg.norm(fd) > 1 - 1e-6


def test_bad_input_refused():
    t, X = torus()
    with pytest.raises(ParameterError, match="outside"):
        affine_frame(t, X, mu=float("nan"))
    bad = X.copy()
    bad[3, 1] = np.inf
    with pytest.raises(GeometryError, match="vertex 3"):
        affine_frame(t, bad)
    with pytest.raises(BudgetError):
        affine_frame(t, X, levels=30)
    with pytest.raises(BudgetError):
        affine_frame(t, X, levels=10**9)
    with pytest.raises(ParameterError):
        affine_frame(t, X, levels=-2)
    mu = np.full(t.n_corners, 0.3)
    lam = np.full(t.n_corners, 0.3)
    h = 10
    lam[t.corner_next[h]] = 0.75
    with pytest.raises(ParameterError, match=r"level 0: the cuts cross on edge \(\d+, \d+\) of "
                       r"face \d+: mu = 0\.3 \+ lam = 0\.75"):
        affine_frame(t, X, mu=mu, lam=lam)
    with pytest.raises(ParameterError, match="face corners"):
        affine_frame(t, X, mu=np.full(5, 0.2))


def nff_nef_misalignment(t, X, mu: float, levels: int) -> np.ndarray:
    """Per level: 1 - |cos| between the normal of face 0's successor (a triangle: its
    plane; a quad: its diagonals) and the worst of the edge faces (NEF quads) around it."""
    out = []
    for _ in range(levels):
        t, X, _ = affine_frame(t, X, mu=mu, levels=1, check=False)
        o = t.face_offsets
        P = X[t.face_vertices[o[0]:o[1]]]
        nf = np.cross(P[1] - P[0], P[2] - P[0]) if len(P) == 3 else np.cross(
            P[2] - P[0], P[3] - P[1])
        nf /= np.linalg.norm(nf)
        worst = 0.0
        for h in range(o[0], o[1]):
            g = t.corner_face[t.corner_twin[h]]
            q = X[t.face_vertices[o[g]:o[g + 1]]]
            ng = np.cross(q[2] - q[0], q[3] - q[1])
            worst = max(worst, 1 - abs(ng @ nf) / np.linalg.norm(ng))
        out.append(worst)
    return np.array(out)


def test_theorem_18_5_2_triangles_g1_iff_mu_at_most_a_quarter():
    t, X = tetra()
    X = X + 0.1 * np.random.default_rng(1).normal(size=X.shape)
    inside = nff_nef_misalignment(t, X, 0.15, 8)
    assert inside[-1] < 1e-7 and inside[-1] < 0.2 * inside[-3]
    edge = nff_nef_misalignment(t, X, 0.25, 8)  # the closed end: slow (1/k) but converging
    assert np.all(np.diff(edge) < 0) and edge[-1] < 0.05
    outside = nff_nef_misalignment(t, X, 0.3, 8)  # the kink at the face centre stays
    assert outside[-1] > 0.1 and outside[-1] > 0.95 * outside[-3]
    assert not warns(check_affine_frame_g1, t, 0.25) and warns(check_affine_frame_g1, t, 0.3)


def test_quads_mu_one_third_is_not_quasi_g1():
    """KERNEL.md's correction of the closing remark: for n = 4 the end point mu = 1/3 is
    excluded (the twist eigenvalue 1 - 4 mu = -1/3 matches the subdominant 1 - 2 mu)."""
    t, X = torus()
    X = X + 0.3 * np.random.default_rng(2).normal(size=X.shape)
    inside = nff_nef_misalignment(t, X, 0.3, 6)
    assert inside[-1] < 5e-3 and np.all(np.diff(inside) < 0)
    at_end = nff_nef_misalignment(t, X, 1 / 3, 6)
    assert at_end[-3:].max() > 0.05  # oscillates instead of converging
    ev = nff_eigenvalues(4, 1 / 3)
    assert ev[1] == pytest.approx(1 / 3) and ev[2] == pytest.approx(-1 / 3)
    assert warns(check_affine_frame_g1, t, 1 / 3) and not warns(check_affine_frame_g1, t, 0.3)


def test_boundary_rule_with_corners_and_a_three_face_boundary_vertex():
    """Half-disk fan: boundary vertex 0 has 3 faces (a V-face whose closing edge lies on
    the boundary), vertices 1 and 4 have one face (corners, kept), 2 and 3 have two."""
    ang = np.radians([0, 45, 100, 180])
    X = np.concatenate([[[0, 0, 0]], np.stack([np.cos(ang), np.sin(ang),
                                                 0.3 * RNG.normal(size=4)], 1)])
    t = topology_from_faces(faces=[[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    lam, mu = 0.2, 0.3
    ft, Y, _ = affine_frame(t, X, mu=mu, lam=lam, levels=1, check=False)
    coarse, loop = boundary_loop(t, X)
    n = len(loop)
    expected = []
    for k, v in enumerate(loop):
        u, w = X[loop[k - 1]], X[loop[(k + 1) % n]]
        if t.vertex_face_count[v] == 1:
            expected.append(X[v])
        else:
            expected += [X[v] + lam * (u - X[v]), X[v] + mu * (w - X[v])]
    fine, _ = boundary_loop(ft, Y)
    ref = np.array(expected)
    assert len(fine) == len(ref)
    k = int(np.argmin(np.linalg.norm(fine - ref[0], axis=1)))
    np.testing.assert_allclose(np.roll(fine, -k, axis=0), ref, atol=1e-14)
    assert ft.euler_characteristic() == 1


def test_face_normals_of_planar_ngons_and_their_successors():
    t, X = prism(6)
    X = X.copy()
    X[:6, 2] = 0.0  # planar caps (Theorem 18.5.2 asks for planar non-quads)
    X[6:, 2] = 1.0
    n = face_limit_normals(t, X, 0.2)
    np.testing.assert_allclose(n[0], [0, 0, -1], atol=1e-12)  # bottom cap faces down
    np.testing.assert_allclose(n[1], [0, 0, 1], atol=1e-12)
    ft, Y, _ = affine_frame(t, X, mu=0.2, levels=5, check=False)
    for f in range(t.n_faces):
        q = face_points(ft, Y, f)
        # Newell normal of the shrunken face (independent of the a x b formula).
        nw = np.cross(q, np.roll(q, -1, axis=0)).sum(0)
        assert nw @ n[f] / np.linalg.norm(nw) > 1 - 1e-6


@pytest.mark.parametrize("mu", [1e-45, 1e-308, 5e-324])
def test_face_limits_with_tiny_ratios_are_the_centroids(mu):
    # Theorem 18.5.1 holds for every mu in (0, 1/2): one ratio, the limit is the centroid.
    # B - I formed as B minus the identity lost such ratios (1 - 2 mu == 1 in floats): a
    # zero matrix and a LinAlgError.
    t, X = prism(5)
    cent = np.array([face_points(t, X, f).mean(0) for f in range(t.n_faces)])
    np.testing.assert_allclose(face_limit_points(t, X, mu), cent, atol=1e-14)


def _exact_fixed_vector(lam, mu):
    """The left fixed vector of a face matrix in exact rational arithmetic (Gaussian
    elimination on Fractions of the float ratios): no rounding to lose tiny ratios."""
    from fractions import Fraction

    n = len(lam)
    lm, mm = [Fraction(float(x)) for x in lam], [Fraction(float(x)) for x in mu]
    # rows: (B^T - I) w = 0 for the first n - 1 equations, then sum(w) = 1
    A = [[Fraction(0)] * n + [Fraction(0)] for _ in range(n)]
    for i in range(n):  # B[i, i] - 1 = -(lam_i + mu_i), B[i, i-1] = lam_i, B[i, i+1] = mu_i
        A[i][i] -= lm[i] + mm[i]
        A[(i - 1) % n][i] += lm[i]
        A[(i + 1) % n][i] += mm[i]
    A[n - 1] = [Fraction(1)] * n + [Fraction(1)]
    for c in range(n):
        r = next(r for r in range(c, n) if A[r][c] != 0)
        A[c], A[r] = A[r], A[c]
        for r in range(n):
            if r != c and A[r][c] != 0:
                f = A[r][c] / A[c][c]
                A[r] = [a - f * b for a, b in zip(A[r], A[c], strict=True)]
    return np.array([float(A[i][n] / A[i][i]) for i in range(n)])


@pytest.mark.parametrize("smallest", [-30, -300])
def test_face_limits_with_ratios_of_very_different_sizes_are_fixed_points(smallest):
    # per-corner ratios spread over 30 (300) orders of magnitude: the limit is w . P with
    # w the fixed vector of the face's matrix, here solved exactly with rationals (a
    # float solve of (B^T - I) w = 0 was 5e-4 off at 30 orders)
    t, X = torus()
    H = t.n_corners
    mu = 10 ** RNG.uniform(smallest, np.log10(0.4), H)
    lam = 10 ** RNG.uniform(smallest, np.log10(0.4), H)
    lim = face_limit_points(t, X, mu, lam)
    for f in range(t.n_faces):
        h = t.face_offsets[f] + np.arange(t.face_sizes[f])
        w = _exact_fixed_vector(lam[h], mu[h])
        np.testing.assert_allclose(lim[f], w @ face_points(t, X, f), atol=1e-12)
