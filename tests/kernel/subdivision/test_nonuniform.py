"""NU Catmull-Clark / NU Doo-Sabin (cgdsl.kernel.subdivision.nonuniform) against independent facts.

Reproduction (the defining property, seed 18.7): on regular grids whose intervals are
constant along rows and columns, one step is midpoint knot insertion of the non-uniform
bicubic / biquadratic tensor B-spline (Boehm insertion written in tests/kernel/
nu_reference.py), to 1e-12, over two levels (which also checks the interval update).
Uniform intervals give the uniform schemes of cgdsl.kernel.subdivision.catmull_clark / doo_sabin.
"""

from __future__ import annotations

import nu_reference as ref  # noqa: E402  (sibling helper, like subd_meshes)
import numpy as np
import pytest

from cgdsl.errors import ParameterError
from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.refine import Tags
from cgdsl.kernel.subdivision.topology import topology_from_faces

RNG = np.random.default_rng(18_7)


def _grid_case(m: int, n: int, periodic: bool, seed: int, zero_pattern=None):
    rng = np.random.default_rng(seed)
    topo = ref.grid_topology(m, n, periodic)
    ids = np.arange(m * n).reshape(m, n)
    P = rng.normal(size=(m, n, 3))
    ne_u = m if periodic else m - 1
    ne_v = n if periodic else n - 1
    du = rng.uniform(0.2, 3.0, ne_u)
    dv = rng.uniform(0.2, 3.0, ne_v)
    if zero_pattern is not None:
        du, dv = zero_pattern(du, dv)
    return topo, ids, P, du, dv


def _cc_two_levels(topo, ids, P, du, dv, periodic, boundary="edge-only"):
    d = ref.grid_edge_intervals(topo, ids, du, dv, periodic)
    steps = nu.nu_refine(topo, nu.NU_CC, d, 2, boundary=boundary)
    X = P.reshape(-1, 3)
    ids1 = ref.quad_split_ids(topo, ids, periodic)
    ids2 = ref.quad_split_ids(steps[0].topology, ids1, periodic)
    X1 = steps[0].matrix @ X
    X2 = steps[1].matrix @ X1
    return steps, X1[ids1], X2[ids2], ids1, ids2


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_nucc_periodic_grid_is_bicubic_midpoint_insertion(seed):
    m, n = 6, 5
    topo, ids, P, du, dv = _grid_case(m, n, True, seed)
    _, G1, G2, _, _ = _cc_two_levels(topo, ids, P, du, dv, True)

    def fu(c, d=du):
        return ref.refine_periodic(c, d, 3)

    def fv(c, d=dv):
        return ref.refine_periodic(c, d, 3)

    R1 = ref.tensor(P, fu, fv)
    np.testing.assert_allclose(G1, R1, atol=1e-12, rtol=0)
    du2, dv2 = np.repeat(du / 2, 2), np.repeat(dv / 2, 2)
    R2 = ref.tensor(R1, lambda c: ref.refine_periodic(c, du2, 3),
                    lambda c: ref.refine_periodic(c, dv2, 3))
    np.testing.assert_allclose(G2, R2, atol=1e-12, rtol=0)


def test_nucc_fine_intervals_are_halved_knot_intervals():
    m, n = 5, 4
    topo, ids, P, du, dv = _grid_case(m, n, True, 7)
    steps, _, _, ids1, _ = _cc_two_levels(topo, ids, P, du, dv, True)
    fine_expected = ref.grid_edge_intervals(
        steps[0].topology, ids1, np.repeat(du / 2, 2), np.repeat(dv / 2, 2), True
    )
    np.testing.assert_allclose(steps[0].intervals, fine_expected, atol=0, rtol=1e-15)


@pytest.mark.parametrize("seed", [4, 5])
def test_nucc_open_grid_is_insertion_of_reflected_bicubic(seed):
    """boundary="edge-and-corner": the open grid reproduces the B-spline extended past
    its border by point reflection with mirrored intervals, every fine point included."""
    m, n = 6, 5
    topo, ids, P, du, dv = _grid_case(m, n, False, seed)
    _, G1, G2, _, _ = _cc_two_levels(topo, ids, P, du, dv, False, boundary="edge-and-corner")
    R1 = ref.tensor(P, lambda c: ref.refine_open_reflected(c, du),
                    lambda c: ref.refine_open_reflected(c, dv))
    np.testing.assert_allclose(G1, R1, atol=1e-12, rtol=0)
    du2, dv2 = np.repeat(du / 2, 2), np.repeat(dv / 2, 2)
    R2 = ref.tensor(R1, lambda c: ref.refine_open_reflected(c, du2),
                    lambda c: ref.refine_open_reflected(c, dv2))
    np.testing.assert_allclose(G2, R2, atol=1e-12, rtol=0)


def test_nucc_edge_only_boundary_is_periodic_nu_cubic_of_the_boundary_loop():
    """edge-only: the fine boundary loop is one midpoint insertion of the periodic NU
    cubic B-spline of the coarse boundary loop with its edge intervals (18.7.2)."""
    m, n = 5, 4
    topo = ref.grid_topology(m, n, False)
    rng = np.random.default_rng(11)
    X = rng.normal(size=(m * n, 3))
    d = rng.uniform(0.3, 2.5, topo.n_edges)
    st = nu.nu_catmull_clark_step(topo, d)
    loop = [b for b in range(n)] + [a * n + n - 1 for a in range(1, m)]
    loop += [(m - 1) * n + b for b in range(n - 2, -1, -1)] + [a * n for a in range(m - 2, 0, -1)]
    loop = np.array(loop)
    k = len(loop)
    ld = d[topo.edge_index(np.stack([loop, np.roll(loop, -1)], axis=1))]
    R = ref.refine_periodic(X[loop], ld, 3)
    F, E = topo.n_faces, topo.n_edges
    edge_ids = topo.edge_index(np.stack([loop, np.roll(loop, -1)], axis=1))
    fine_ids = np.empty(2 * k, dtype=np.int64)
    fine_ids[0::2] = F + E + loop
    fine_ids[1::2] = F + edge_ids
    np.testing.assert_allclose((st.matrix @ X)[fine_ids], R, atol=1e-12, rtol=0)


def test_nucc_limit_is_occt_bspline_surface():
    """Two steps leave the surface unchanged: the OCCT surface of the coarse net and the
    one of the fine net with the fine intervals agree at random parameters."""
    m, n = 6, 5
    topo, ids, P, du, dv = _grid_case(m, n, True, 21)
    steps, _, G2, _, ids2 = _cc_two_levels(topo, ids, P, du, dv, True)

    def unrolled(P, du, dv):
        L = 3
        mm, nn = P.shape[:2]
        ia = np.arange(-L, mm + L) % mm
        ib = np.arange(-L, nn + L) % nn
        Pu = P[np.ix_(ia, ib)]
        su = du[(np.arange(len(ia) + 3) - 2 - L) % mm]
        sv = dv[(np.arange(len(ib) + 3) - 2 - L) % nn]
        return Pu, su, sv, L

    Pu, su, sv, L = unrolled(P, du, dv)
    s0, tu, tv = ref.occ_surface(Pu, None, su, sv, 3, 3)
    # fine intervals read from the scheme's own fine topology
    fd = steps[1].intervals
    ft = steps[1].topology
    M2, N2 = ids2.shape
    du2 = np.array([fd[ft.edge_index(np.array([[ids2[a, 0], ids2[(a + 1) % M2, 0]]]))[0]]
                    for a in range(M2)])
    dv2 = np.array([fd[ft.edge_index(np.array([[ids2[0, b], ids2[0, (b + 1) % N2]]]))[0]]
                    for b in range(N2)])
    Pf, sfu, sfv, Lf = unrolled(G2, du2, dv2)
    s1, tfu, tfv = ref.occ_surface(Pf, None, sfu, sfv, 3, 3)
    # parameter of coarse vertex (0, 0) in each: knot index L + 2
    rng = np.random.default_rng(3)
    for _ in range(40):
        x, y = rng.uniform(0, du.sum()), rng.uniform(0, dv.sum())
        p0 = ref.occ_eval(s0, tu[L + 2] + x, tv[L + 2] + y)
        p1 = ref.occ_eval(s1, tfu[Lf + 2] + x, tfv[Lf + 2] + y)
        np.testing.assert_allclose(p1, p0, atol=1e-12, rtol=0)


# ---------------------------------------------------------------- Doo-Sabin


def _ds_slots(topo, ids, du, dv, periodic):
    """Slot intervals: vertex (a, b) has du[a] along its u-edges, dv[b] along v-edges."""
    m, n = ids.shape
    slots = np.full((topo.n_edges, 2), np.nan)
    pos = {int(ids[a, b]): (a, b) for a in range(m) for b in range(n)}
    for e, (x, y) in enumerate(topo.edges):
        (ax, bx), (ay, by) = pos[int(x)], pos[int(y)]
        if bx == by:  # u-edge
            slots[e] = du[ax], du[ay]
        else:
            slots[e] = dv[bx], dv[by]
    assert not np.isnan(slots).any()
    return slots


@pytest.mark.parametrize("seed", [1, 2])
def test_nuds_periodic_grid_is_biquadratic_midpoint_insertion(seed):
    m, n = 6, 5
    topo, ids, P, du, dv = _grid_case(m, n, True, seed)
    du, dv = RNG.uniform(0.2, 3, m), RNG.uniform(0.2, 3, n)  # one per vertex row/column
    slots = _ds_slots(topo, ids, du, dv, True)
    steps = nu.nu_refine(topo, nu.NU_DS, slots, 2)
    X = P.reshape(-1, 3)
    ids1 = ref.ds_split_ids(topo, ids, True)
    X1 = steps[0].matrix @ X
    R1 = ref.tensor(P, lambda c: ref.refine_periodic(c, du, 2),
                    lambda c: ref.refine_periodic(c, dv, 2))
    np.testing.assert_allclose(X1[ids1], R1, atol=1e-12, rtol=0)
    # level 2 with the scheme's own fine intervals (18.7.10)
    ids2 = ref.ds_split_ids(steps[0].topology, ids1, True)
    X2 = steps[1].matrix @ X1
    # quadratic midpoint insertion: Q_2a owns half of P_a's span, Q_2a+1 half of P_a+1's

    def halves(d):
        return np.stack([d / 2, np.roll(d, -1) / 2], axis=1).ravel()

    du2, dv2 = halves(du), halves(dv)
    R2 = ref.tensor(R1, lambda c: ref.refine_periodic(c, du2, 2),
                    lambda c: ref.refine_periodic(c, dv2, 2))
    np.testing.assert_allclose(X2[ids2], R2, atol=1e-12, rtol=0)
    expect = _ds_slots(steps[0].topology, ids1, du2, dv2, True)
    np.testing.assert_allclose(steps[0].intervals, expect, atol=0, rtol=1e-15)


def test_nuds_open_grid_boundary_none_is_insertion_on_the_domain():
    m, n = 6, 5
    topo, ids, P, _, _ = _grid_case(m, n, False, 9)
    du, dv = RNG.uniform(0.2, 3, m), RNG.uniform(0.2, 3, n)
    slots = _ds_slots(topo, ids, du, dv, False)
    st = nu.nu_doo_sabin_step(topo, slots, boundary="none")
    X1 = st.matrix @ P.reshape(-1, 3)
    R1 = ref.tensor(P, lambda c: ref.refine_open_quadratic(c, du),
                    lambda c: ref.refine_open_quadratic(c, dv))
    np.testing.assert_allclose(X1[ref.ds_split_ids(topo, ids, False)], R1, atol=1e-12, rtol=0)


def test_nuds_chaikin_boundary_is_nu_quadratic_of_the_boundary():
    """The boundary corners become the NU Chaikin points (18.7.1) of the boundary edges."""
    m, n = 5, 4
    topo, ids, P, _, _ = _grid_case(m, n, False, 10)
    slots = RNG.uniform(0.2, 3, (topo.n_edges, 2))
    st = nu.nu_doo_sabin_step(topo, slots)
    X1 = st.matrix @ P.reshape(-1, 3)
    X = P.reshape(-1, 3)
    for h in np.flatnonzero(topo.corner_twin < 0):
        v, w = topo.face_vertices[h], topo.face_vertices[topo.corner_next[h]]
        e = topo.corner_edge[h]
        dv_, dw_ = slots[e, int(v == topo.edges[e, 1])], slots[e, int(w == topo.edges[e, 1])]
        if topo.corner_twin[topo.corner_prev[h]] >= 0:  # only the outgoing edge on the boundary
            q = ((dv_ + 2 * dw_) * X[v] + dv_ * X[w]) / (2 * (dv_ + dw_))
            np.testing.assert_allclose(X1[h], q, atol=1e-13)
        else:
            np.testing.assert_allclose(X1[h], X[v], atol=1e-13)


# ---------------------------------------------------------------- uniform = uniform


def _mixed_meshes():
    cube = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    # a pyramid-capped cube side: triangles, and a pentagon via a split face
    tri_quad = [[0, 3, 2, 1], [0, 1, 8], [1, 5, 8], [5, 4, 8], [4, 0, 8], [1, 2, 6, 5],
                [2, 3, 7, 6], [3, 0, 4, 7], [4, 5, 6, 7]]
    pent = [[0, 1, 2, 3, 4], [0, 5, 6, 1], [1, 6, 7, 2], [2, 7, 8, 3], [3, 8, 9, 4], [4, 9, 5, 0],
            [5, 9, 8, 7, 6]]
    grid = ref.grid_topology(4, 5, False)
    return [topology_from_faces(faces=f) for f in (cube, tri_quad, pent)] + [grid]


@pytest.mark.parametrize("k", range(4))
@pytest.mark.parametrize("scale", [1.0, 3.7])
def test_constant_intervals_give_uniform_catmull_clark(k, scale):
    from cgdsl.kernel.subdivision.catmull_clark import catmull_clark_step

    t = _mixed_meshes()[k]
    for boundary in ("edge-only", "edge-and-corner"):
        st = nu.nu_catmull_clark_step(t, np.full(t.n_edges, scale), boundary=boundary)
        uni = catmull_clark_step(t, Tags(), {"boundary": boundary})
        assert abs(st.matrix - uni.matrix).max() < 1e-15
        assert np.array_equal(st.topology.face_vertices, uni.topology.face_vertices)


@pytest.mark.parametrize("k", range(4))
def test_constant_intervals_give_uniform_doo_sabin(k):
    from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_step

    t = _mixed_meshes()[k]
    st = nu.nu_doo_sabin_step(t, np.full((t.n_edges, 2), 0.6))
    uni = doo_sabin_step(t, Tags(), {})
    assert abs(st.matrix - uni.matrix).max() < 1e-15
    # and the textbook weights (18.6.17)/(18.6.18) for the first face
    n = t.face_sizes[0]
    i = np.arange(n)
    w = (3 + 2 * np.cos(2 * np.pi * i / n)) / (4 * n)
    w[0] = (n + 5) / (4 * n)
    row = st.matrix[0].toarray().ravel()[t.faces()[0]]
    if not (t.corner_twin[0] < 0 or t.corner_twin[t.corner_prev[0]] < 0):
        np.testing.assert_allclose(row, w, atol=1e-15)


@pytest.mark.filterwarnings("ignore::cgdsl.errors.CgdslWarning")  # zeros at extraordinary vertices
def test_rows_sum_to_one_with_random_intervals_and_zeros():
    for t in _mixed_meshes():
        d = RNG.uniform(0, 2, t.n_edges)
        d[RNG.random(t.n_edges) < 0.2] = 0.0
        try:
            st = nu.nu_catmull_clark_step(t, d)
        except ParameterError:
            continue
        np.testing.assert_allclose(np.asarray(st.matrix.sum(axis=1)).ravel(), 1.0, atol=1e-13)
        sl = RNG.uniform(0.1, 2, (t.n_edges, 2))
        st = nu.nu_doo_sabin_step(t, sl)
        np.testing.assert_allclose(np.asarray(st.matrix.sum(axis=1)).ravel(), 1.0, atol=1e-13)


def _cylinder(rows: int, cols: int):
    faces = [[j * cols + k, j * cols + (k + 1) % cols, (j + 1) * cols + (k + 1) % cols,
              (j + 1) * cols + k] for j in range(rows - 1) for k in range(cols)]
    return topology_from_faces(faces=faces), np.arange(rows * cols).reshape(rows, cols)


def test_nuds_boundary_converges_to_the_nu_quadratic_of_the_boundary_loop():
    """Open cylinder (boundary loops without corners): two steps of the "chaikin" rule
    make the bottom loop two midpoint insertions of its periodic NU quadratic B-spline
    (the u-intervals of its vertices), so its limit is that curve."""
    rows, cols = 4, 7
    topo, ids = _cylinder(rows, cols)
    rng = np.random.default_rng(31)
    du, dv = rng.uniform(0.3, 2.5, cols), rng.uniform(0.3, 2.5, rows)
    j_of, k_of = np.divmod(topo.edges, cols)  # grid row / column of each slot's vertex
    along_u = (j_of[:, 0] == j_of[:, 1])[:, None]
    slots = np.where(along_u, du[k_of], dv[j_of])  # vertex intervals along u / along v
    P = rng.normal(size=(rows * cols, 3))
    steps = nu.nu_refine(topo, nu.NU_DS, slots, 2)
    X1 = steps[0].matrix @ P
    X2 = steps[1].matrix @ X1
    ids1 = ref.ds_split_ids(topo, ids, (False, True))
    ids2 = ref.ds_split_ids(steps[0].topology, ids1, (False, True))

    def halves(d):
        return np.stack([d / 2, np.roll(d, -1) / 2], axis=1).ravel()

    R1 = ref.refine_periodic(P[ids[0]], du, 2)
    R2 = ref.refine_periodic(R1, halves(du), 2)
    np.testing.assert_allclose(X1[ids1[0]], R1, atol=1e-12)
    np.testing.assert_allclose(X2[ids2[0]], R2, atol=1e-12)


def test_nucc_edge_only_boundary_two_levels_on_a_cylinder():
    rows, cols = 4, 6
    topo, ids = _cylinder(rows, cols)
    rng = np.random.default_rng(32)
    d = rng.uniform(0.3, 2.5, topo.n_edges)
    P = rng.normal(size=(rows * cols, 3))
    steps = nu.nu_refine(topo, nu.NU_CC, d, 2)
    loop = ids[0]
    ld = d[topo.edge_index(np.stack([loop, np.roll(loop, -1)], axis=1))]
    R2 = ref.refine_periodic(ref.refine_periodic(P[loop], ld, 3), np.repeat(ld / 2, 2), 3)
    ids1 = ref.quad_split_ids(topo, ids, (False, True))
    ids2 = ref.quad_split_ids(steps[0].topology, ids1, (False, True))
    X2 = steps[1].matrix @ (steps[0].matrix @ P)
    np.testing.assert_allclose(X2[ids2[0]], R2, atol=1e-12)


def test_nuds_quad_rule_is_18_7_3_and_18_7_4():
    """(18.7.3)/(18.7.4) on one quad A, B, D, C (B, C the neighbours of A, D diagonal):
    a = A's interval towards B, b = B's, c = A's towards C, d = C's; D has B's column
    and C's row, as on a tensor grid. F_A = (V + A)/2 + ac (B + C - A - D) / 4(ad+ac+bc+bd),
    V = (bd A + ad B + bc C + ac D) / (bd + ad + bc + ac)."""
    rng = np.random.default_rng(187)
    t = topology_from_faces(faces=[[0, 1, 3, 2]])  # A=0, B=1, D=3, C=2 counter-clockwise
    A, B, C, D = 0, 1, 2, 3
    for _ in range(20):
        a, b, c, d = rng.uniform(0.1, 3, 4)
        want = {(A, B): a, (B, A): b, (A, C): c, (C, A): d, (B, D): c, (D, B): d,
                (C, D): a, (D, C): b}
        slots = np.array([[want[(int(x), int(y))], want[(int(y), int(x))]] for x, y in t.edges])
        P = rng.normal(size=(4, 3))
        Q = nu.nu_doo_sabin_step(t, slots, boundary="none").matrix @ P
        s4 = b * d + a * d + b * c + a * c
        V = (b * d * P[A] + a * d * P[B] + b * c * P[C] + a * c * P[D]) / s4
        FA = (V + P[A]) / 2 + a * c * (P[B] + P[C] - P[A] - P[D]) / (4 * s4)
        np.testing.assert_allclose(Q[0], FA, atol=1e-13)  # fine vertex 0 = corner of A


def test_nuds_limit_is_occt_bspline_surface():
    """Two NU Doo-Sabin steps leave the biquadratic B-spline unchanged: OCCT evaluates the
    coarse net and the fine net (with the scheme's own fine intervals) alike."""
    m, n = 6, 5
    topo, ids, P, _, _ = _grid_case(m, n, True, 41)
    rng = np.random.default_rng(41)
    du, dv = rng.uniform(0.3, 2.5, m), rng.uniform(0.3, 2.5, n)
    steps = nu.nu_refine(topo, nu.NU_DS, _ds_slots(topo, ids, du, dv, True), 2)
    X = nu.rational_subdivide(steps, P.reshape(-1, 3))[0]
    g = ids
    t = topo
    for st in steps:
        g = ref.ds_split_ids(t, g, True)
        t = st.topology
    G2 = X[g]
    fs = steps[1].intervals
    ft = steps[1].topology

    def slot(x, y):  # interval at fine vertex x along the fine edge to y
        e = ft.edge_index(np.array([[x, y]]))[0]
        return fs[e, 0 if ft.edges[e, 0] == x else 1]

    M2, N2 = g.shape
    du2 = np.array([slot(g[a, 0], g[(a + 1) % M2, 0]) for a in range(M2)])
    dv2 = np.array([slot(g[0, b], g[0, (b + 1) % N2]) for b in range(N2)])

    def unrolled(P, du, dv, L=3):
        mm, nn = P.shape[:2]
        ia, ib = np.arange(-L, mm + L) % mm, np.arange(-L, nn + L) % nn
        su = du[(np.arange(len(ia) + 2) - 1 - L) % mm]  # span k <-> vertex k - 1
        sv = dv[(np.arange(len(ib) + 2) - 1 - L) % nn]
        return P[np.ix_(ia, ib)], su, sv

    Pu, su, sv = unrolled(P, du, dv)
    s0, tu, tv = ref.occ_surface(Pu, None, su, sv, 2, 2)
    Pf, sfu, sfv = unrolled(G2, du2, dv2)
    s1, tfu, tfv = ref.occ_surface(Pf, None, sfu, sfv, 2, 2)
    # fine vertex 0 owns the last quarter of coarse vertex 0's span (two midpoint splits)
    ou, ov = 0.75 * du[0], 0.75 * dv[0]
    for _ in range(40):
        x, y = rng.uniform(0, du.sum()), rng.uniform(0, dv.sum())
        # coarse vertex 0's span starts at knot L + 1 = 4 of the unrolled net
        p0 = ref.occ_eval(s0, tu[4] + ou + x, tv[4] + ov + y)
        p1 = ref.occ_eval(s1, tfu[4] + x, tfv[4] + y)
        np.testing.assert_allclose(p1, p0, atol=1e-12, rtol=0)


def test_boundaries_agree_with_the_curve_area_knot_curves():
    """Cross-area consistency: a closed boundary loop refines exactly as the curve area's
    knot-interval curve rules (cgdsl.kernel.curves.knot_curves, 18.7.1 / 18.7.2) refine it."""
    from cgdsl.kernel.curves.knot_curves import cubic_step, quadratic_step

    rows, cols = 4, 7
    topo, ids = _cylinder(rows, cols)
    rng = np.random.default_rng(51)
    P = rng.normal(size=(rows * cols, 3))
    loop = ids[0]
    d = rng.uniform(0.3, 2.5, topo.n_edges)
    st = nu.nu_catmull_clark_step(topo, d)
    ld = d[topo.edge_index(np.stack([loop, np.roll(loop, -1)], axis=1))]
    expect, _ = cubic_step(P[loop], ld, closed=True)
    got = (st.matrix @ P)[ref.quad_split_ids(topo, ids, (False, True))[0]]
    np.testing.assert_allclose(got, expect, atol=1e-12)
    du = rng.uniform(0.3, 2.5, cols)
    j_of, k_of = np.divmod(topo.edges, cols)
    slots = np.where((j_of[:, 0] == j_of[:, 1])[:, None], du[k_of], 1.0)
    sd = nu.nu_doo_sabin_step(topo, slots)
    got = (sd.matrix @ P)[ref.ds_split_ids(topo, ids, (False, True))[0]]
    expect, _ = quadratic_step(P[loop], du, closed=True)
    order = np.lexsort(got.T)
    np.testing.assert_allclose(got[order], expect[np.lexsort(expect.T)], atol=1e-12)


def test_huge_face_is_refused_before_allocating():
    """One n-gon costs n**2 matrix entries in NU Doo-Sabin: refused by the matrix budget."""
    from cgdsl.errors import BudgetError
    from cgdsl.kernel.subdivision.nu_doo_sabin import nu_doo_sabin_step
    from cgdsl.kernel.subdivision.refine import MAX_MATRIX_ENTRIES
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    n = int(MAX_MATRIX_ENTRIES**0.5) + 10
    t = topology_from_faces(faces=[list(range(n))])
    with pytest.raises(BudgetError, match="matrix would hold"):
        nu_doo_sabin_step(t)
