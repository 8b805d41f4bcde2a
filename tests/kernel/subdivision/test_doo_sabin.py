"""Doo-Sabin (cgdsl.kernel.subdivision.doo_sabin): biquadratic B-spline on regular grids
(scipy), the
(18.6.18) weights, the Chaikin boundary rule, topology invariants and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from subd_meshes import CUBE, CUBE_POINTS, MESHES, MIXED
from test_catmull_clark import bspline_surface, grid_net

from cgdsl.errors import ParameterError
from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_limit_points, doo_sabin_weights
from cgdsl.kernel.subdivision.refine import Tags, refine, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces


@pytest.mark.parametrize("levels", [1, 2, 3])
def test_regular_grid_is_the_biquadratic_bspline(levels):
    m, n = 8, 7
    P, faces, params = grid_net(m, n, seed=11)
    t = topology_from_faces(faces=faces)
    steps = refine_levels(t, "doo-sabin", levels)
    X = subdivide_points(steps, P.reshape(-1, 3))
    uv = subdivide_points(steps, params)  # the interior rule reproduces linear functions
    fine = steps[-1].topology
    ids, lim = doo_sabin_limit_points(fine, X)
    _, uv_c = doo_sabin_limit_points(fine, uv)
    safe = (uv_c[:, 0] >= 2) & (uv_c[:, 0] <= m - 2) & (uv_c[:, 1] >= 2) & (uv_c[:, 1] <= n - 2)
    assert safe.sum() > 20
    S, _, _ = bspline_surface(P, 2, uv_c[safe, 0], uv_c[safe, 1])
    assert np.abs(lim[safe] - S).max() < 1e-12


def test_weights_of_18_6_18_reduce_to_18_6_16_on_quads():
    w = doo_sabin_weights(4)
    assert np.allclose(w[0], [9 / 16, 3 / 16, 1 / 16, 3 / 16], atol=1e-15)
    for n in range(3, 9):
        w = doo_sabin_weights(n)
        assert np.allclose(w.sum(0), 1, atol=1e-15) and np.allclose(w.sum(1), 1, atol=1e-15)


def chaikin_closed(poly: np.ndarray) -> np.ndarray:
    nxt = np.roll(poly, -1, axis=0)
    return np.stack([0.75 * poly + 0.25 * nxt, 0.25 * poly + 0.75 * nxt], 1).reshape(-1, 3)


def test_boundary_loops_follow_chaikin():
    # an open tube (cylinder of quads): two boundary loops, every boundary vertex has 2 faces
    nu, nv = 8, 3
    faces = [
        [
            i * (nv + 1) + j,
            ((i + 1) % nu) * (nv + 1) + j,
            ((i + 1) % nu) * (nv + 1) + j + 1,
            i * (nv + 1) + j + 1,
        ]
        for i in range(nu)
        for j in range(nv)
    ]
    t = topology_from_faces(faces=faces)
    rng = np.random.default_rng(2)
    X = rng.normal(size=(t.n_vertices, 3))
    loop0 = X[np.arange(nu) * (nv + 1)]
    steps = refine_levels(t, "doo-sabin", 2)
    Y = subdivide_points(steps, X)
    fine = steps[-1].topology
    bverts = np.unique(fine.edges[fine.edge_is_boundary])
    want = chaikin_closed(chaikin_closed(loop0))
    got = Y[bverts]
    # each Chaikin point of loop 0 is a fine boundary vertex
    d = np.linalg.norm(got[None, :, :] - want[:, None, :], axis=2).min(axis=1)
    assert d.max() < 1e-12
    assert len(bverts) == 2 * len(want)


def test_corner_of_a_single_face_is_kept():
    t = topology_from_faces(faces=[[0, 1, 2, 3]])
    X = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    Y = subdivide_points(refine_levels(t, "doo-sabin", 3), X)
    for p in X:
        assert np.linalg.norm(Y - p, axis=1).min() < 1e-15


@pytest.mark.parametrize("name", sorted(MESHES))
def test_topology_and_rows(name):
    t = topology_from_faces(faces=MESHES[name])
    for step in refine_levels(t, "doo-sabin", 2):
        f = step.topology
        assert f.euler_characteristic() == t.euler_characteristic()
        assert f.is_closed == t.is_closed
        assert np.abs(np.asarray(step.matrix.sum(1)).ravel() - 1).max() < 1e-12


def test_closed_cage_watertight():
    trimesh = pytest.importorskip("trimesh")
    X = CUBE_POINTS
    t = topology_from_faces(faces=CUBE)
    steps = refine_levels(t, "doo-sabin", 3)
    P = subdivide_points(steps, X)
    f = steps[-1].topology
    sizes = f.face_sizes
    first = np.repeat(f.face_offsets[:-1], sizes - 2)
    local = np.arange(int((sizes - 2).sum())) - np.repeat(
        np.cumsum(sizes - 2) - (sizes - 2), sizes - 2
    )
    tris = np.stack(
        [
            f.face_vertices[first],
            f.face_vertices[first + local + 1],
            f.face_vertices[first + local + 2],
        ],
        1,
    )
    mesh = trimesh.Trimesh(P, tris, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def test_face_centroids_are_invariant_on_closed_meshes():
    t = topology_from_faces(faces=CUBE)
    X = np.random.default_rng(4).normal(size=(8, 3))
    r = refine(t, "doo-sabin")
    Y = r.matrix @ X
    ids, c0 = doo_sabin_limit_points(t, X)
    ids1, c1 = doo_sabin_limit_points(r.topology, Y)
    assert np.abs(c1[: t.n_faces] - c0).max() < 1e-14  # F-faces come first


def test_creases_are_refused():
    t = topology_from_faces(faces=MIXED)
    with pytest.raises(ParameterError, match="no crease rule"):
        refine(t, "doo-sabin", Tags(edge_sharpness=np.ones(t.n_edges)))


@pytest.mark.parametrize("faces", [MIXED, MESHES["grid"]], ids=["mixed", "grid"])
def test_boundary_is_one_chaikin_step_with_corners_kept(faces):
    """Fine boundary vertices = Chaikin cuts of every coarse boundary edge, except that
    the two cuts next to a corner (a boundary vertex of a single face) become the corner."""
    t = topology_from_faces(faces=faces)
    X = np.random.default_rng(8).normal(size=(t.n_vertices, 3))
    r = refine(t, "doo-sabin")
    Y = r.matrix @ X
    fine = r.topology
    got = Y[np.unique(fine.edges[fine.edge_is_boundary])]
    corner = t.vertex_is_boundary & (t.vertex_face_count == 1)
    want = []
    for v, w in t.edges[t.edge_is_boundary]:
        want.append(X[v] if corner[v] else 0.75 * X[v] + 0.25 * X[w])
        want.append(X[w] if corner[w] else 0.25 * X[v] + 0.75 * X[w])
    want = np.unique(np.round(np.array(want), 12), axis=0)
    got = np.unique(np.round(got, 12), axis=0)
    assert want.shape == got.shape
    assert np.abs(want - got).max() < 1e-12
