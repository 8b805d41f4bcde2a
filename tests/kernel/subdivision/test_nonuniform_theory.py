"""Theorem 18.7.1, cache behaviour and bad input for cgdsl.kernel.subdivision.nonuniform."""

from __future__ import annotations

import numpy as np
import pytest
from subd_meshes import CUBE

from cgdsl.errors import BudgetError, GeometryError, ParameterError, TopologyError
from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.refine import Tags, refine
from cgdsl.kernel.subdivision.topology import topology_from_faces


def _flower(n: int):
    """An n-gon (vertices 0..n-1, face 0) with a ring of quads round it."""
    faces = [list(range(n))] + [[(i + 1) % n, i, n + i, n + (i + 1) % n] for i in range(n)]
    return topology_from_faces(faces=faces)


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7, 8])
def test_theorem_18_7_1_eigenvalues_of_nu_doo_sabin(n):
    """For positive intervals and valence < 9 the local NU Doo-Sabin matrix Q_n of a face
    (18.7.23) has eigenvalues 1 > 1/2 = 1/2 > |others|."""
    t = _flower(n)
    rng = np.random.default_rng(100 + n)
    for _ in range(200):
        slots = np.exp(rng.uniform(np.log(1e-2), np.log(1e2), (t.n_edges, 2)))
        st = nu.nu_doo_sabin_step(t, slots)
        Q = st.matrix[:n][:, :n].toarray()  # fine corners of face 0 from its vertices
        assert np.allclose(st.matrix[:n][:, n:].toarray(), 0)
        lam = np.linalg.eigvals(Q)
        lam = lam[np.argsort(-np.abs(lam))]
        assert abs(lam[0] - 1) < 1e-10
        assert abs(lam[1] - 0.5) < 1e-9 and abs(lam[2] - 0.5) < 1e-9
        if n > 3:
            assert np.abs(lam[3:]).max() < 0.5 - 1e-9


def test_uniform_eigenvalues_match_the_circulant_formula():
    """Equal intervals: Q_n is the uniform Doo-Sabin circulant, whose eigenvalues are
    1/4 + (3/4) [k = 0] + (1/4) [k = 1 or n - 1]: 1, 1/2, 1/2 and 1/4 (n - 3 times)."""
    for n in range(3, 9):
        t = _flower(n)
        st = nu.nu_doo_sabin_step(t, np.full((t.n_edges, 2), 2.0))
        lam = np.sort(np.abs(np.linalg.eigvals(st.matrix[:n][:, :n].toarray())))[::-1]
        expect = np.sort([1.0] + [0.5, 0.5] + [0.25] * (n - 3))[::-1]
        np.testing.assert_allclose(lam, expect, atol=1e-12)


def test_refine_registry_and_cache():
    t = _flower(5)
    d = np.linspace(0.5, 2, t.n_edges)
    a = refine(t, nu.NU_CC, Tags(extra={nu.EDGE_KEY: d}))
    b = nu.nu_catmull_clark_step(t, d)
    assert abs(a.matrix - b.matrix).max() == 0
    np.testing.assert_array_equal(a.tags.extra[nu.EDGE_KEY], b.intervals)
    nu.clear_nu_cache()
    s1 = nu.nu_refine(t, nu.NU_CC, d, 2)
    s2 = nu.nu_refine(t, nu.NU_CC, d.copy(), 2)
    assert s1 is s2 and nu._CACHE.hits == 1
    s3 = nu.nu_refine(t, nu.NU_CC, d * 1.5, 2)
    assert s3 is not s1


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("bad", [-1.0, np.nan, np.inf])
def test_bad_interval_values_name_the_edge(bad):
    t = topology_from_faces(faces=CUBE)
    d = np.ones(t.n_edges)
    d[5] = bad
    a, b = t.edges[5]
    with pytest.raises(ParameterError, match=rf"edge 5 \({a}, {b}\)"):
        nu.nu_catmull_clark_step(t, d)
    s = np.ones((t.n_edges, 2))
    s[5, 1] = bad
    with pytest.raises(ParameterError, match=rf"at vertex {b} along edge \({a}, {b}\)"):
        nu.nu_doo_sabin_step(t, s)


def test_wrong_shapes_are_refused():
    t = topology_from_faces(faces=CUBE)
    with pytest.raises(ParameterError, match="one per edge"):
        nu.nu_catmull_clark_step(t, np.ones(3))
    with pytest.raises(ParameterError, match=r"shape \(12, 2\)"):
        nu.nu_doo_sabin_step(t, np.ones(12))
    with pytest.raises(ParameterError, match="boundary must be"):
        nu.nu_catmull_clark_step(t, boundary="sharp")


def test_tearing_zero_patterns_are_refused():
    """Three zero intervals in a row (a knot of multiplicity 4) leave 0/0 in (18.7.15)."""
    faces = [[a * 6 + b, ((a + 1) % 6) * 6 + b, ((a + 1) % 6) * 6 + (b + 1) % 6,
              a * 6 + (b + 1) % 6] for a in range(6) for b in range(6)]
    t = topology_from_faces(faces=faces)
    d = np.ones(t.n_edges)
    for a in range(6):  # u-edges of columns 1, 2, 3 in every row
        for c in (1, 2, 3):
            d[t.edge_index(np.array([[c * 6 + a, (c + 1) * 6 + a]]))[0]] = 0.0
    with pytest.raises(ParameterError, match=r"(edge \d+ \(\d+, \d+\))|(face \d+)"):
        nu.nu_catmull_clark_step(t, d)
    # two zeros in a row are a triple knot: allowed
    for a in range(6):
        d[t.edge_index(np.array([[3 * 6 + a, 4 * 6 + a]]))[0]] = 1.0
    nu.nu_catmull_clark_step(t, d)
    # NU Doo-Sabin: both u-intervals of a cell zero = quadratic triple knot
    s = np.ones((t.n_edges, 2))
    col = t.edges // 6  # grid column of each slot's vertex
    s[(col == 2) | (col == 3)] = 0.0
    with pytest.raises(ParameterError, match=r"nu-doo-sabin: face \d+"):
        nu.nu_doo_sabin_step(t, s)


def test_weights_must_be_positive_and_finite():
    t = topology_from_faces(faces=CUBE)
    steps = nu.nu_refine(t, nu.NU_CC, None, 1)
    X = np.random.default_rng(0).normal(size=(8, 3))
    for w_bad, msg in ((0.0, "weight of vertex 3 is 0.0"), (-2.0, "is -2.0"), (np.nan, "nan")):
        w = np.ones(8)
        w[3] = w_bad
        with pytest.raises(ParameterError, match=msg):
            nu.rational_subdivide(steps, X, w)
    with pytest.raises(GeometryError, match="vertex 2"):
        X2 = X.copy()
        X2[2, 1] = np.nan
        nu.rational_subdivide(steps, X2, None)
    with pytest.raises(TopologyError, match="7 points"):
        nu.rational_subdivide(steps, X[:7], None)


def test_absurd_levels_and_unknown_scheme():
    t = topology_from_faces(faces=CUBE)
    with pytest.raises(BudgetError, match="budget"):
        nu.nu_refine(t, nu.NU_CC, None, 14)
    with pytest.raises(BudgetError):
        nu.nu_refine(t, nu.NU_DS, None, 1000)
    with pytest.raises(ParameterError, match="levels"):
        nu.nu_refine(t, nu.NU_CC, None, -1)
    with pytest.raises(ParameterError, match="unknown non-uniform scheme"):
        nu.nu_refine(t, "loop", None, 1)


def test_corner_vertex_out_of_range():
    t = topology_from_faces(faces=[[0, 1, 2, 3]])
    with pytest.raises(TopologyError, match="corner vertex 9"):
        nu.nu_catmull_clark_step(t, corners=[9])


def test_tagged_corner_stays_and_ends_the_boundary_curve():
    """A tagged boundary vertex is kept; the boundary edge next to it uses the mirrored
    interval: [(d0 + 2 d1) P_v + 3 d0 P_w] / [2 (2 d0 + d1)] (unit intervals: midpoint)."""
    rows, cols = 3, 6
    faces = [[j * cols + k, j * cols + (k + 1) % cols, (j + 1) * cols + (k + 1) % cols,
              (j + 1) * cols + k] for j in range(rows - 1) for k in range(cols)]
    t = topology_from_faces(faces=faces)
    rng = np.random.default_rng(77)
    X = rng.normal(size=(t.n_vertices, 3))
    d = rng.uniform(0.5, 2, t.n_edges)
    st = nu.nu_catmull_clark_step(t, d, corners=[2])
    Y = st.matrix @ X
    F, E = t.n_faces, t.n_edges
    np.testing.assert_allclose(Y[F + E + 2], X[2], atol=1e-15)
    e = t.edge_index(np.array([[2, 3]]))[0]
    e_next = t.edge_index(np.array([[3, 4]]))[0]
    d0, d1 = d[e], d[e_next]
    want = ((d0 + 2 * d1) * X[2] + 3 * d0 * X[3]) / (2 * (2 * d0 + d1))
    np.testing.assert_allclose(Y[F + e], want, atol=1e-13)


def test_cache_is_bounded_by_size():
    t = topology_from_faces(faces=CUBE)
    nu.clear_nu_cache()
    old = nu._CACHE.max_size
    try:
        nu._CACHE.max_size = 1  # every chain is "too big": only the newest is kept
        a = nu.nu_refine(t, nu.NU_CC, None, 2)
        b = nu.nu_refine(t, nu.NU_CC, np.full(t.n_edges, 2.0), 2)
        assert len(nu._CACHE.data) == 1
        assert nu.nu_refine(t, nu.NU_CC, np.full(t.n_edges, 2.0), 2) is b
        assert nu.nu_refine(t, nu.NU_CC, None, 2) is not a
    finally:
        nu._CACHE.max_size = old
        nu.clear_nu_cache()


def test_refine_levels_registry_path_takes_refined_zero_runs():
    """Through cgdsl.kernel.subdivision.refine.refine_levels (the registered rule) a triple knot is
    fine on every level, as through nu_refine."""
    from cgdsl.kernel.subdivision.refine import refine_levels

    faces = [[a * 6 + b, ((a + 1) % 6) * 6 + b, ((a + 1) % 6) * 6 + (b + 1) % 6,
              a * 6 + (b + 1) % 6] for a in range(6) for b in range(6)]
    t = topology_from_faces(faces=faces)
    d = np.ones(t.n_edges)
    for a in range(6):
        for c in (1, 2):
            d[t.edge_index(np.array([[c * 6 + a, (c + 1) * 6 + a]]))[0]] = 0.0
    chain = refine_levels(t, nu.NU_CC, 3, Tags(extra={nu.EDGE_KEY: d}))
    ours = nu.nu_refine(t, nu.NU_CC, d, 3)
    for a, b in zip(chain, ours):
        assert abs(a.matrix - b.matrix).max() == 0


MIXED = [
    CUBE,
    [[0, 3, 2, 1], [0, 1, 8], [1, 5, 8], [5, 4, 8], [4, 0, 8], [1, 2, 6, 5], [2, 3, 7, 6],
     [3, 0, 4, 7], [4, 5, 6, 7]],
    [[0, 1, 2, 3, 4], [0, 5, 6, 1], [1, 6, 7, 2], [2, 7, 8, 3], [3, 8, 9, 4], [4, 9, 5, 0],
     [5, 9, 8, 7, 6]],
]


@pytest.mark.parametrize("faces", MIXED)
def test_rules_do_not_depend_on_orientation_or_interval_scale(faces):
    """Reversing every face (mirror image of the rotation convention) and scaling all
    intervals leave every fine point where it was: the rules are symmetric in the two
    rotation senses and homogeneous of degree 0 in the intervals."""
    t = topology_from_faces(faces=faces)
    r = topology_from_faces(faces=[f[::-1] for f in faces])
    assert np.array_equal(t.edges, r.edges)
    rng = np.random.default_rng(len(faces))
    X = rng.normal(size=(t.n_vertices, 3))
    d = rng.uniform(0.2, 3.0, t.n_edges)
    a = nu.nu_catmull_clark_step(t, d)
    b = nu.nu_catmull_clark_step(r, d)
    c = nu.nu_catmull_clark_step(t, 7.5 * d)
    Fa = a.matrix @ X

    def by_parent(step, topo, Y):  # fine points keyed by what they come from
        F, E = topo.n_faces, topo.n_edges
        faces_key = [tuple(sorted(f)) for f in topo.faces()]
        face_pts = {faces_key[f]: Y[f] for f in range(F)}
        return face_pts, Y[F : F + E], Y[F + E :]

    fa, ea, va = by_parent(a, t, Fa)
    fb, eb, vb = by_parent(b, r, b.matrix @ X)
    for k in fa:
        np.testing.assert_allclose(fb[k], fa[k], atol=1e-13)
    np.testing.assert_allclose(eb, ea, atol=1e-13)
    np.testing.assert_allclose(vb, va, atol=1e-13)
    np.testing.assert_allclose(c.matrix @ X, Fa, atol=1e-13)
    s = rng.uniform(0.2, 3.0, (t.n_edges, 2))
    da = nu.nu_doo_sabin_step(t, s).matrix @ X
    db = nu.nu_doo_sabin_step(r, s).matrix @ X
    # fine vertex = corner (face, vertex); match corners through (sorted face, vertex)
    key_a = {(tuple(sorted(f)), v): i for i, (f, v) in enumerate(
        (t.faces()[t.corner_face[h]], t.face_vertices[h]) for h in range(t.n_corners))}
    for h in range(r.n_corners):
        k = (tuple(sorted(r.faces()[r.corner_face[h]])), r.face_vertices[h])
        np.testing.assert_allclose(db[h], da[key_a[k]], atol=1e-13)
