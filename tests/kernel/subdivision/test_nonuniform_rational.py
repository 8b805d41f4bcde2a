"""Rational NU subdivision and zero knot intervals (cgdsl.kernel.subdivision.nonuniform, _shapes).

Independent facts: exact NURBS torus and sphere (analytic distance to the surface of the
limit points, computed from the refined net by the B-spline-to-Bezier formulas in
tests/kernel/nu_reference.py); zero intervals = repeated knots (Boehm insertion); a double
zero interval row is a crease whose curve is the NU cubic B-spline of that row.
"""

from __future__ import annotations

import nu_reference as ref  # noqa: E402  (sibling helper)
import numpy as np
import pytest

from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage, nurbs_torus_cage


def _homog(X, w):
    return np.hstack([X * w[:, None], w[:, None]])


def _along(f, G, axis):
    """Apply a periodic curve function f(P, d) along one grid axis of G (m, n, 4)."""
    if axis == 0:
        return f(G)
    return np.swapaxes(f(np.swapaxes(G, 0, 1)), 0, 1)


def _torus_dist(Y, R, r):
    return np.abs(np.hypot(np.hypot(Y[..., 0], Y[..., 1]) - R, Y[..., 2]) - r)


@pytest.mark.parametrize("levels", [1, 2])
def test_rational_nucc_torus_limit_is_exact(levels):
    R, r = 3.0, 1.2
    cage = nurbs_torus_cage(R, r, nu.NU_CC)
    nr, nc = 12, 12
    ids = np.arange(nr * nc).reshape(nr, nc)
    steps = nu.nu_refine(cage.topology, nu.NU_CC, cage.intervals, levels)
    X, w = nu.rational_subdivide(steps, cage.points, cage.weights)
    topo, dr, dc = cage.topology, np.tile([0.0, 1.0, 0.0], 4), np.tile([0.0, 1.0, 0.0], 4)
    for st in steps:
        ids = ref.quad_split_ids(topo, ids, True)
        topo = st.topology
        dr, dc = np.repeat(dr / 2, 2), np.repeat(dc / 2, 2)
    G = _homog(X, w)[ids]
    Lm = _along(lambda P: ref.cubic_limit_periodic(P, dr), G, 0)
    Lm = _along(lambda P: ref.cubic_limit_periodic(P, dc), Lm, 1)
    Y = Lm[..., :3] / Lm[..., 3:]
    assert _torus_dist(Y, R, r).max() < 1e-12
    # the refined control points themselves are not on the torus (so the test has teeth)
    assert _torus_dist(X, R, r).max() > 1e-3


@pytest.mark.parametrize("levels", [1, 2])
def test_rational_nuds_torus_limit_is_exact(levels):
    R, r = 2.5, 0.7
    cage = nurbs_torus_cage(R, r, nu.NU_DS)
    n8 = 8
    ids = np.arange(n8 * n8).reshape(n8, n8)
    steps = nu.nu_refine(cage.topology, nu.NU_DS, cage.intervals, levels)
    X, w = nu.rational_subdivide(steps, cage.points, cage.weights)
    topo = cage.topology
    d = np.tile([0.0, 1.0], 4)
    dr, dc = d.copy(), d.copy()

    def halves(d):
        return np.stack([d / 2, np.roll(d, -1) / 2], axis=1).ravel()

    for st in steps:
        ids = ref.ds_split_ids(topo, ids, True)
        topo = st.topology
        dr, dc = halves(dr), halves(dc)
    G = _homog(X, w)[ids]
    K = _along(lambda P: ref.quadratic_knot_points_periodic(P, dr), G, 0)
    K = _along(lambda P: ref.quadratic_knot_points_periodic(P, dc), K, 1)
    Y = K[..., :3] / K[..., 3:]
    assert _torus_dist(Y, R, r).max() < 1e-12
    assert _torus_dist(X, R, r).max() > 1e-3


def _mirror_pad(G, d, k=2):
    """Open axis 0: reflect k rows past each end (homogeneous), mirror the intervals."""
    top = 2 * G[0] - G[1 : k + 1][::-1]
    bot = 2 * G[-1] - G[-k - 1 : -1][::-1]
    dd = np.concatenate([d[:k][::-1], d, d[-k:][::-1]])
    return np.concatenate([top, G, bot]), dd


def test_rational_nucc_sphere_limit_is_exact():
    Rs = 1.7
    cage = nurbs_sphere_cage(Rs, nu.NU_CC)
    nr, nc = 7, 12
    ids = np.arange(nr * nc).reshape(nr, nc)
    steps = nu.nu_refine(cage.topology, nu.NU_CC, cage.intervals, 2)
    X, w = nu.rational_subdivide(steps, cage.points, cage.weights)
    topo = cage.topology
    dr, dc = np.array([0.0, 1, 0, 0, 1, 0]), np.tile([0.0, 1.0, 0.0], 4)
    for st in steps:
        ids = ref.quad_split_ids(topo, ids, (False, True))
        topo = st.topology
        dr, dc = np.repeat(dr / 2, 2), np.repeat(dc / 2, 2)
    G = _homog(X, w)[ids]
    # pole rows: every vertex exactly at the pole
    assert np.allclose(X[ids[0]], [0, 0, -Rs], atol=1e-15)
    assert np.allclose(X[ids[-1]], [0, 0, Rs], atol=1e-15)
    Gp, dp = _mirror_pad(G, dr)
    # the padded rows close cyclically through the pad, whose entries are dropped
    Lm = ref.cubic_limit_periodic(Gp, np.concatenate([dp, [1.0]]))[2:-2]
    Lm = _along(lambda P: ref.cubic_limit_periodic(P, dc), Lm, 1)
    Y = Lm[..., :3] / Lm[..., 3:]
    assert np.abs(np.linalg.norm(Y, axis=-1) - Rs).max() < 1e-12
    assert np.abs(np.linalg.norm(X, axis=-1) - Rs).max() > 1e-3


def test_rational_nuds_sphere_limit_is_exact():
    Rs = 0.9
    cage = nurbs_sphere_cage(Rs, nu.NU_DS)
    nr, nc = 5, 8
    ids = np.arange(nr * nc).reshape(nr, nc)
    steps = nu.nu_refine(cage.topology, nu.NU_DS, cage.intervals, 2, boundary="none")
    X, w = nu.rational_subdivide(steps, cage.points, cage.weights)
    topo = cage.topology
    dr, dc = np.array([0.0, 1, 0, 1, 0]), np.tile([0.0, 1.0], 4)

    def halves(d, periodic):
        nxt = np.roll(d, -1)
        h = np.stack([d / 2, nxt / 2], axis=1)
        return (h if periodic else h[:-1]).ravel()

    for st in steps:
        ids = ref.ds_split_ids(topo, ids, (False, True))
        topo = st.topology
        dr, dc = halves(dr, False), halves(dc, True)
    G = _homog(X, w)[ids]
    K = ref.quadratic_knot_points_periodic(G, dr)[:-1]  # last row pairs wrap round: drop
    K = _along(lambda P: ref.quadratic_knot_points_periodic(P, dc), K, 1)
    Y = K[..., :3] / K[..., 3:]
    assert np.abs(np.linalg.norm(Y, axis=-1) - Rs).max() < 1e-12
    # the refined control points themselves are not on the sphere (so the test has teeth)
    assert np.abs(np.linalg.norm(X, axis=-1) - Rs).max() > 1e-3


# ---------------------------------------------------------------- zero intervals


def _torus_grid(m, n, seed):
    rng = np.random.default_rng(seed)
    topo = ref.grid_topology(m, n, True)
    ids = np.arange(m * n).reshape(m, n)
    return topo, ids, rng.normal(size=(m, n, 3)), rng


@pytest.mark.parametrize(
    "zu, zv",
    [([0], []), ([1, 2], []), ([0, 3], [2]), ([2, 3], [1, 2]), ([0, 1, 3, 4], [0])],
)
def test_zero_intervals_are_repeated_knots(zu, zv):
    """Single and double zeros: one step is still Boehm insertion (knots of multiplicity
    2 and 3); this covers the vertex rule where (18.7.18) as printed (c = 1) fails."""
    m, n = 7, 6
    topo, ids, P, rng = _torus_grid(m, n, 5)
    du, dv = rng.uniform(0.3, 2.0, m), rng.uniform(0.3, 2.0, n)
    du[zu], dv[zv] = 0.0, 0.0
    d = ref.grid_edge_intervals(topo, ids, du, dv, True)
    st = nu.nu_catmull_clark_step(topo, d)
    G = (st.matrix @ P.reshape(-1, 3))[ref.quad_split_ids(topo, ids, True)]
    R1 = ref.tensor(P, lambda c: ref.refine_periodic(c, du, 3),
                    lambda c: ref.refine_periodic(c, dv, 3))
    np.testing.assert_allclose(G, R1, atol=1e-12, rtol=0)


def test_printed_vertex_rule_c1_would_fail_on_a_double_zero():
    """(18.7.18) as printed keeps P_0 (c = 1) when all m_i, f_ij vanish; with a double
    zero in u only, knot insertion moves the vertex along the column curve."""
    m, n = 6, 6
    topo, ids, P, rng = _torus_grid(m, n, 8)
    du, dv = rng.uniform(0.5, 2, m), rng.uniform(0.5, 2, n)
    du[[1, 2]] = 0.0  # vertex column a = 2 sits on a triple knot in u
    R1 = ref.tensor(P, lambda c: ref.refine_periodic(c, du, 3),
                    lambda c: ref.refine_periodic(c, dv, 3))
    moved = np.linalg.norm(R1[4, 0::2] - P[2], axis=-1)  # fine vertex points of column 2
    assert moved.min() > 1e-3
    d = ref.grid_edge_intervals(topo, ids, du, dv, True)
    st = nu.nu_catmull_clark_step(topo, d)
    G = (st.matrix @ P.reshape(-1, 3))[ref.quad_split_ids(topo, ids, True)]
    np.testing.assert_allclose(G[4, 0::2], R1[4, 0::2], atol=1e-12)


def test_double_zero_ring_is_a_crease_on_the_rings_nu_bspline():
    """Zero intervals on the two rings of edges on both sides of vertex row b0: the limit
    passes through the NU cubic B-spline curve of row b0 (with its own u-intervals) with a
    tangent break across it."""
    m, n, b0 = 8, 7, 3
    topo, ids, _, rng = _torus_grid(m, n, 13)
    ang = 2 * np.pi * np.arange(m) / m
    rad = 2 + 0.3 * rng.random(m)
    z = np.array([0.0, 0.4, 0.9, 1.5, 0.9, 0.4, 0.1])  # a ridge at row 3
    P = np.stack([np.cos(ang)[:, None] * (rad[:, None] + 0.2 * np.sin(np.arange(n))[None]),
                  np.sin(ang)[:, None] * rad[:, None] * np.ones(n)[None],
                  np.ones(m)[:, None] * z[None]], axis=-1)
    du, dv = rng.uniform(0.5, 2, m), rng.uniform(0.5, 2, n)
    dv[[b0 - 1, b0]] = 0.0
    d = ref.grid_edge_intervals(topo, ids, du, dv, True)
    levels = 3
    steps = nu.nu_refine(topo, nu.NU_CC, d, levels)
    X = nu.rational_subdivide(steps, P.reshape(-1, 3))[0]
    t, g = topo, ids
    for st in steps:
        g = ref.quad_split_ids(t, g, True)
        t = st.topology
    row = X[g[:, b0 * 2**levels]]
    curve = P[:, b0]
    cd = du.copy()
    for _ in range(levels):
        curve = ref.refine_periodic(curve, cd, 3)
        cd = np.repeat(cd / 2, 2)
    np.testing.assert_allclose(row, curve, atol=1e-12)
    # Tangent break: at a triple knot the one-sided tangents of each column curve run
    # along the coarse control legs; the refined net keeps the points next to the crease
    # on those legs (the first fine points that differ from the crease row).
    def u_refined(row):
        c, dd = P[:, row], du.copy()
        for _ in range(levels):
            c = ref.refine_periodic(c, dd, 3)
            dd = np.repeat(dd / 2, 2)
        return c

    k = b0 * 2**levels
    base = X[g[:, k]]
    legs = ((1, u_refined(b0 + 1) - u_refined(b0)), (-1, u_refined(b0 - 1) - u_refined(b0)))
    for sign, leg in legs:
        s = 1
        while np.linalg.norm(X[g[:, k + sign * s]] - base, axis=1).min() < 1e-9:
            s += 1
        step = X[g[:, k + sign * s]] - base
        cross = np.linalg.norm(np.cross(step, leg), axis=1)
        assert (cross / np.linalg.norm(step, axis=1) / np.linalg.norm(leg, axis=1)).max() < 1e-12
    up, down = P[:, b0 + 1] - P[:, b0], P[:, b0] - P[:, b0 - 1]
    cosang = np.sum(up * down, axis=1) / np.linalg.norm(up, axis=1) / np.linalg.norm(down, axis=1)
    assert np.degrees(np.arccos(cosang)).min() > 30.0  # a real crease, not a flat seam


def test_welding_the_sphere_poles_closes_it():
    from cgdsl.kernel.subdivision.nonuniform_shapes import weld_zero_edges

    cage = nurbs_sphere_cage(1.0, nu.NU_CC)
    assert not cage.topology.is_closed  # two boundary loops of coincident pole vertices
    X, topo, _, w = nu.nu_subdivide(cage.points, cage.topology, nu.NU_CC, cage.intervals, 2,
                                    weights=cage.weights)
    Xw, tw, ww, changed = weld_zero_edges(X, topo, w)
    assert changed and tw.is_closed and tw.euler_characteristic() == 2
    assert len(ww) == len(Xw) == tw.n_vertices
    # nothing else moved: every welded vertex is one of the refined points
    assert np.isin(Xw.view([("", Xw.dtype)] * 3), X.view([("", X.dtype)] * 3)).all()
    # a torus has no zero-length edges at level 0 -> unchanged
    t = nurbs_torus_cage(3, 1, nu.NU_DS)
    assert not weld_zero_edges(t.points, t.topology)[3]
