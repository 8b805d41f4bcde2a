"""Catmull-Clark limits (cgdsl.kernel.limit) against repeated refinement and geometry."""

from __future__ import annotations

import numpy as np
import pytest
from subd_meshes import CUBE
from test_catmull_clark import local_matrix, star_mesh

from cgdsl.kernel.limit import limit_frames
from cgdsl.kernel.refine import refine, refine_levels, subdivide_points, vertex_rings
from cgdsl.kernel.topology import topology_from_faces


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7])
def test_limit_position_equals_many_levels_of_refinement(n):
    """(18.6.12) against 60 applications of the local matrix (well past 12 levels)."""
    t, X = star_mesh(n)
    off, ring = vertex_rings(t)
    C = ring[off[0] : off[1]]
    fv, nxt = t.face_vertices, t.corner_next
    local = np.concatenate([[0], fv[nxt[C]], fv[nxt[nxt[C]]]])
    V = X[local]
    M = np.linalg.matrix_power(local_matrix(n), 60)
    frames = limit_frames(t, X)
    assert np.abs(M @ V - frames.positions[0]).max() < 1e-12


@pytest.mark.parametrize("n", [3, 5, 6, 7])
def test_normal_is_spanned_by_the_subdominant_left_eigenvectors(n):
    """c2 x c3 of (18.6.13)-(18.6.15) against numpy's eigen-decomposition (Theorem 18.6.1)."""
    t, X = star_mesh(n)
    frames = limit_frames(t, X)
    off, ring = vertex_rings(t)
    C = ring[off[0] : off[1]]
    fv, nxt = t.face_vertices, t.corner_next
    V = X[np.concatenate([[0], fv[nxt[C]], fv[nxt[nxt[C]]]])]
    w, vl = np.linalg.eig(local_matrix(n).T)  # left eigenvectors of S
    order = np.argsort(-np.abs(w))
    L = np.real_if_close(vl[:, order[1:3]].T)  # the subdominant pair
    c = (L @ V).real
    nrm = np.cross(c[0], c[1])
    nrm /= np.linalg.norm(nrm)
    assert 1 - abs(nrm @ frames.normals[0]) < 1e-12
    # and the limit point is the dominant left eigenvector (normalized) applied to V
    l1 = vl[:, order[0]].real
    assert np.abs(l1 @ V / l1.sum() - frames.positions[0]).max() < 1e-12


def test_cube_normals_point_outward_and_are_symmetric():
    X = (
        np.array(
            [
                [0, 0, 0],
                [1, 0, 0],
                [1, 1, 0],
                [0, 1, 0],
                [0, 0, 1],
                [1, 0, 1],
                [1, 1, 1],
                [0, 1, 1],
            ],
            float,
        )
        - 0.5
    )
    t = topology_from_faces(faces=CUBE)
    steps = refine_levels(t, "catmull-clark", 2)
    P = subdivide_points(steps, X)
    fr = limit_frames(steps[-1].topology, P)
    radial = fr.positions / np.linalg.norm(fr.positions, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", fr.normals, radial) > 0.5).all()
    # at the 8 cube-corner vertices (valence 3) the normal is the diagonal direction
    corner_pts = [int(steps[1].maps.vertex_point[steps[0].maps.vertex_point[v]]) for v in range(8)]
    assert np.abs(fr.normals[corner_pts] - radial[corner_pts]).max() < 1e-12


def test_limit_of_a_level_matches_the_limit_of_the_next_level():
    t = topology_from_faces(faces=CUBE)
    X = np.random.default_rng(9).normal(size=(8, 3))
    r1 = refine(t, "catmull-clark")
    r2 = refine(r1.topology, "catmull-clark")
    P1 = r1.matrix @ X
    P2 = r2.matrix @ P1
    L1 = limit_frames(r1.topology, P1).positions
    L2 = limit_frames(r2.topology, P2).positions
    vp = r2.maps.vertex_point  # vertex points of level 1's vertices
    assert np.abs(L2[vp] - L1).max() < 1e-12
