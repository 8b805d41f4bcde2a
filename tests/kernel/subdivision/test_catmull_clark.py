"""Catmull-Clark (cgdsl.kernel.subdivision.catmull_clark) against independent facts.

Regular grids against scipy's B-spline evaluation, the local subdivision matrix against
the closed-form eigenvalues of 18.6.2 (as corrected in KERNEL.md), crease and boundary
curves against cubic B-spline curves, rows of S, Euler characteristic, watertightness,
and bad input.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.interpolate as si
from subd_meshes import CUBE, CUBE_POINTS, MESHES, MIXED, grid_faces, torus_faces

from cgdsl.errors import BudgetError, ParameterError
from cgdsl.kernel.subdivision.limit import a_n, limit_frames, subdominant_eigenvalue
from cgdsl.kernel.subdivision.quad_split import vertex_rings
from cgdsl.kernel.subdivision.refine import (
    Tags,
    check_budget,
    clear_cache,
    refine,
    refine_levels,
    subdivide_points,
)
from cgdsl.kernel.subdivision.topology import topology_from_faces


def grid_net(m: int, n: int, seed: int = 0):
    """A random height field on an (m+1) x (n+1) net and its (u, v) = (i, j) parameters."""
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(m + 1), np.arange(n + 1), indexing="ij")
    P = np.stack(
        [
            i + 0.2 * rng.normal(size=i.shape),
            j + 0.2 * rng.normal(size=i.shape),
            rng.normal(size=i.shape),
        ],
        axis=-1,
    )
    faces = [
        [a * (n + 1) + b, (a + 1) * (n + 1) + b, (a + 1) * (n + 1) + b + 1, a * (n + 1) + b + 1]
        for a in range(m)
        for b in range(n)
    ]
    params = np.stack([i.ravel(), j.ravel()], axis=1).astype(float)
    return P, faces, params


def bspline_surface(P: np.ndarray, k: int, u: np.ndarray, v: np.ndarray):
    """Uniform tensor B-spline of degree k whose basis N_i is centred at parameter i."""
    m1, n1 = P.shape[:2]
    tu = np.arange(m1 + k + 1) - (k + 1) / 2
    tv = np.arange(n1 + k + 1) - (k + 1) / 2
    Bu = si.BSpline.design_matrix(u, tu, k).toarray()
    Bv = si.BSpline.design_matrix(v, tv, k).toarray()
    S = np.einsum("pi,ijd,pj->pd", Bu, P, Bv)
    dBu = np.stack([si.BSpline(tu, np.eye(m1)[i], k).derivative()(u) for i in range(m1)], 1)
    dBv = np.stack([si.BSpline(tv, np.eye(n1)[j], k).derivative()(v) for j in range(n1)], 1)
    Su = np.einsum("pi,ijd,pj->pd", dBu, P, Bv)
    Sv = np.einsum("pi,ijd,pj->pd", Bu, P, dBv)
    return S, Su, Sv


@pytest.mark.parametrize("levels", [1, 2, 3])
def test_regular_grid_is_the_bicubic_bspline(levels):
    m, n = 8, 7
    P, faces, params = grid_net(m, n)
    t = topology_from_faces(faces=faces)
    steps = refine_levels(t, "catmull-clark", levels)
    X = subdivide_points(steps, P.reshape(-1, 3))
    # Catmull-Clark reproduces linear functions, so S maps parameters exactly.
    uv = subdivide_points(steps, params)
    frames = limit_frames(steps[-1].topology, X)
    # Away from the boundary rules (two coarse rings), every limit point lies on the spline.
    safe = (uv[:, 0] >= 2) & (uv[:, 0] <= m - 2) & (uv[:, 1] >= 2) & (uv[:, 1] <= n - 2)
    assert safe.sum() > 20
    S, Su, Sv = bspline_surface(P, 3, uv[safe, 0], uv[safe, 1])
    assert np.abs(frames.positions[safe] - S).max() < 1e-12
    nrm = np.cross(Su, Sv)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    assert np.abs(frames.normals[safe] - nrm).max() < 1e-9


def test_sharp_crease_is_the_cubic_bspline_of_its_polygon():
    m, n = 8, 6
    P, faces, params = grid_net(m, n, seed=3)
    t = topology_from_faces(faces=faces)
    row = 3  # crease along j = 3 (an interior row of edges)
    ids = [(i * (n + 1) + row, (i + 1) * (n + 1) + row) for i in range(m)]
    es = np.zeros(t.n_edges)
    es[t.edge_index(np.array(ids))] = np.inf
    steps = refine_levels(t, "catmull-clark", 2, Tags(edge_sharpness=es))
    X = subdivide_points(steps, P.reshape(-1, 3))
    uv = subdivide_points(steps, params)
    frames = limit_frames(steps[-1].topology, X, steps[-1].tags)
    on = (np.abs(uv[:, 1] - row) < 1e-12) & (uv[:, 0] >= 2) & (uv[:, 0] <= m - 2)
    assert on.sum() >= 9 and (frames.rule[on] == 2).all()
    poly = P[:, row]
    tk = np.arange(m + 1 + 4) - 2.0
    curve = si.BSpline(tk, poly, 3)(uv[on, 0])
    assert np.abs(frames.positions[on] - curve).max() < 1e-12


@pytest.mark.parametrize("boundary", ["edge-only", "edge-and-corner"])
def test_boundary_is_the_cubic_bspline_and_corners(boundary):
    m, n = 7, 5
    P, faces, params = grid_net(m, n, seed=5)
    t = topology_from_faces(faces=faces)
    steps = refine_levels(t, "catmull-clark", 2, boundary=boundary)
    X = subdivide_points(steps, P.reshape(-1, 3))
    uv = subdivide_points(steps, params)
    frames = limit_frames(steps[-1].topology, X, steps[-1].tags, boundary)
    on = (np.abs(uv[:, 1]) < 1e-12) & (uv[:, 0] >= 2) & (uv[:, 0] <= m - 2)
    tk = np.arange(m + 1 + 4) - 2.0
    curve = si.BSpline(tk, P[:, 0], 3)(uv[on, 0])
    assert np.abs(frames.positions[on] - curve).max() < 1e-12
    corner = 0  # follow the vertex point of cage vertex 0 (a corner of the net)
    for step in steps:
        corner = int(step.maps.vertex_point[corner])
    at_corner = np.abs(frames.positions[corner] - P[0, 0]).max() < 1e-12
    assert at_corner == (boundary == "edge-and-corner")


def local_matrix(n: int) -> np.ndarray:
    """The (2n+1) local matrix of 18.6.2 written from the rules: order v, e_1..e_n, f_1..f_n.

    f_j is the far vertex of the quad between e_j and e_{j+1}.
    """
    N = 2 * n + 1
    face = np.zeros((n, N))  # new face points F_j in terms of the old ring
    for j in range(n):
        face[j, [0, 1 + j, 1 + (j + 1) % n, 1 + n + j]] = 0.25
    S = np.zeros((N, N))
    S[0, 0] = (n - 2) / n
    S[0, 1 : n + 1] += 1 / n**2
    S[0] += face.sum(0) / n**2
    for j in range(n):
        S[1 + j, 0] += 0.25
        S[1 + j, 1 + j] += 0.25
        S[1 + j] += 0.25 * (face[j - 1] + face[j])
        S[1 + n + j] = face[j]
    return S


def printed_18_6_7(n: int) -> float:
    c = np.cos(2 * np.pi / n)
    return (5 + c + c * np.sqrt(9 * (2 + c))) / 16


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7, 8])
def test_local_matrix_eigenvalues_match_the_corrected_closed_form(n):
    ev = np.sort(np.abs(np.linalg.eigvals(local_matrix(n))))[::-1]
    assert abs(ev[0] - 1) < 1e-12
    lam = subdominant_eigenvalue(n)
    assert abs(ev[1] - lam) < 1e-12 and abs(ev[2] - lam) < 1e-12
    assert ev[3] < lam - 1e-6
    assert abs(lam - (a_n(n) + 4) / 16) < 1e-15
    # the formula as printed in (18.6.7) is not the subdominant eigenvalue (not even at n = 4)
    assert abs(printed_18_6_7(n) - lam) > 0.03


def test_known_values_of_the_subdominant_eigenvalue():
    want = {3: 0.410097, 4: 0.5, 5: 0.549988, 6: 0.579682}
    for n, v in want.items():
        assert abs(subdominant_eigenvalue(n) - v) < 1e-6


@pytest.mark.parametrize("n", [3, 5, 6])
def test_implemented_matrix_restricted_to_a_ring_is_the_local_matrix(n):
    # a quad disc: one vertex of valence n, ring of n quads, extended by a second ring
    t, X = star_mesh(n)
    S = refine(t, "catmull-clark").matrix.toarray()
    F, E = t.n_faces, t.n_edges
    off, ring = vertex_rings(t)
    C = ring[off[0] : off[1]]
    e_ids = t.corner_edge[C]
    e_v = t.face_vertices[t.corner_next[C]]
    f_v = t.face_vertices[t.corner_next[t.corner_next[C]]]
    rows = np.concatenate([[F + E + 0], F + e_ids, t.corner_face[C]])
    cols = np.concatenate([[0], e_v, f_v])
    local = S[np.ix_(rows, cols)]
    assert np.abs(local.sum(1) - 1).max() < 1e-12  # nothing outside the ring
    assert np.abs(local - local_matrix(n)).max() < 1e-15


def star_mesh(n: int):
    """A closed-ring quad disc around vertex 0 of valence n, with one extra ring of quads."""
    faces = []
    # vertex 0 centre; e_j = 1 + j; f_j = 1 + n + j; outer ring vertices 1 + 2n + ...
    for j in range(n):
        faces.append([0, 1 + j, 1 + n + j, 1 + (j + 1) % n])
    outer = 1 + 2 * n
    ring_pts = []
    for j in range(n):
        a, b, c = 1 + j, 1 + n + j, 1 + (j + 1) % n
        ring_pts.append((a, b, c))
    # outer quads around each f_j and e_j so that every ring vertex is interior-ish
    k = outer
    ext = {}
    for j in range(n):
        ext[("e", j)] = k
        ext[("f", j)] = k + 1
        k += 2
    for j in range(n):
        e, f, e1 = 1 + j, 1 + n + j, 1 + (j + 1) % n
        faces.append([e, ext[("e", j)], ext[("f", j)], f])
        faces.append([f, ext[("f", j)], ext[("e", (j + 1) % n)], e1])
    t = topology_from_faces(faces=faces)
    X = np.random.default_rng(n).normal(size=(t.n_vertices, 3))
    return t, X


@pytest.mark.parametrize("name", sorted(MESHES))
@pytest.mark.parametrize("boundary", ["edge-only", "edge-and-corner"])
def test_rows_sum_to_one_with_tags(name, boundary):
    t = topology_from_faces(faces=MESHES[name])
    rng = np.random.default_rng(7)
    tags = Tags(
        edge_sharpness=rng.choice([0, 0, 0.3, 1.0, 2.5, np.inf], size=t.n_edges),
        vertex_sharpness=rng.choice([0, 0, 0, 0.7, 3.0], size=t.n_vertices),
    )
    for step in refine_levels(t, "catmull-clark", 3, tags, boundary=boundary):
        assert np.abs(np.asarray(step.matrix.sum(axis=1)).ravel() - 1).max() < 1e-12
        assert step.matrix.shape == (step.topology.n_vertices, step.matrix.shape[1])


@pytest.mark.parametrize("name", sorted(MESHES))
def test_euler_characteristic_and_closedness_preserved(name):
    t = topology_from_faces(faces=MESHES[name])
    for step in refine_levels(t, "catmull-clark", 3):
        f = step.topology
        assert f.euler_characteristic() == t.euler_characteristic()
        assert f.is_closed == t.is_closed
        assert (f.face_sizes == 4).all()


def test_closed_cage_stays_watertight_and_outward():
    trimesh = pytest.importorskip("trimesh")
    X = CUBE_POINTS
    t = topology_from_faces(faces=CUBE)
    steps = refine_levels(t, "catmull-clark", 3)
    P = subdivide_points(steps, X)
    quads = steps[-1].topology.face_vertices.reshape(-1, 4)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    mesh = trimesh.Trimesh(P, tris, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # CUBE lists faces counter-clockwise seen from outside
    # genus 1 torus keeps Euler characteristic 0
    tt = topology_from_faces(faces=torus_faces(6, 4))
    assert refine_levels(tt, "catmull-clark", 2)[-1].topology.euler_characteristic() == 0


def test_semi_sharp_crease_equals_sharp_for_its_levels_then_smooth():
    t = topology_from_faces(faces=grid_faces(4, 4))
    e = t.edge_index(np.array([[6, 7], [7, 8]]))
    sharp = np.zeros(t.n_edges)
    sharp[e] = np.inf
    semi = np.zeros(t.n_edges)
    semi[e] = 2.0
    a = refine_levels(t, "catmull-clark", 3, Tags(edge_sharpness=sharp))
    b = refine_levels(t, "catmull-clark", 3, Tags(edge_sharpness=semi))
    for k in range(2):
        assert abs(a[k].matrix - b[k].matrix).max() < 1e-15
    assert abs(a[2].matrix - b[2].matrix).max() > 1e-3
    assert b[2].tags.edge_sharpness is None  # all decayed


def test_cache_returns_the_same_result_for_an_equal_mesh():
    clear_cache()
    t1 = topology_from_faces(faces=MIXED)
    t2 = topology_from_faces(faces=MIXED)
    r1 = refine(t1, "catmull-clark")
    r2 = refine(t2, "catmull-clark")
    assert r1 is r2
    r3 = refine(t2, "catmull-clark", boundary="edge-and-corner")
    assert r3 is not r1


def test_bad_input():
    t = topology_from_faces(faces=MIXED)
    with pytest.raises(ParameterError, match="sharpness must be >= 0"):
        refine(t, "catmull-clark", Tags(edge_sharpness=np.full(t.n_edges, np.nan)))
    with pytest.raises(ParameterError, match="one value per edge"):
        refine(t, "catmull-clark", Tags(edge_sharpness=np.zeros(3)))
    with pytest.raises(ParameterError, match="boundary must be one of"):
        refine(t, "catmull-clark", boundary="none")
    with pytest.raises(ParameterError, match="unknown subdivision scheme"):
        refine(t, "loop")
    with pytest.raises(BudgetError, match="budget"):
        check_budget(t, "catmull-clark", 12)
    with pytest.raises(BudgetError):
        refine_levels(t, "catmull-clark", 1000)
    with pytest.raises(ParameterError, match="all-quad"):
        limit_frames(t, np.zeros((t.n_vertices, 3)))
    with pytest.raises(ParameterError, match="finite"):
        limit_frames(
            refine(t, "catmull-clark").topology,
            np.full((refine(t, "catmull-clark").topology.n_vertices, 3), np.nan),
        )
