"""Topology construction and validation (cgdsl.kernel.subdivision.topology)."""

import numpy as np
import pytest
from subd_meshes import CUBE

from cgdsl.errors import TopologyError
from cgdsl.kernel.subdivision.topology import topology_from_faces


def test_cube_is_closed_with_euler_2():
    t = topology_from_faces(faces=CUBE)
    assert (t.n_vertices, t.n_edges, t.n_faces) == (8, 12, 6)
    assert t.is_closed
    assert t.euler_characteristic() == 2
    assert (t.vertex_valence == 3).all()


def test_twins_are_reversed_half_edges():
    t = topology_from_faces(faces=CUBE)
    h = np.arange(t.n_corners)
    tw = t.corner_twin
    assert (tw >= 0).all()
    assert (tw[tw] == h).all()
    assert (t.face_vertices[tw] == t.face_vertices[t.corner_next]).all()
    assert (t.corner_edge[tw] == t.corner_edge).all()


def test_open_strip_boundary():
    t = topology_from_faces(faces=[[0, 1, 2, 3], [3, 2, 4, 5]])
    assert t.edge_is_boundary.sum() == 6
    assert t.vertex_is_boundary.all()
    assert t.euler_characteristic() == 1


def test_edge_index_lookup():
    t = topology_from_faces(faces=CUBE)
    e = t.edge_index(np.array([[1, 0], [0, 6], [7, 3]]))
    assert e[1] == -1
    assert tuple(t.edges[e[0]]) == (0, 1) and tuple(t.edges[e[2]]) == (3, 7)


@pytest.mark.parametrize(
    "faces, message",
    [
        ([[0, 1, 5]], "out of range"),
        ([[0, 1]], "at least 3"),
        ([[0, 1, 1, 2]], "degenerate"),
        ([[0, 1, 2], [0, 1, 3]], "inconsistent orientation"),
        ([[0, 1, 2], [1, 0, 3], [0, 1, 4]], "non-manifold edge"),
        (
            [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2],
             [0, 4, 5], [0, 5, 6], [0, 6, 4], [4, 6, 5]],
            "non-manifold vertex 0",
        ),
    ],
)
def test_validation_names_the_problem(faces, message):
    n = 5 if message == "out of range" else None
    with pytest.raises(TopologyError, match=message):
        topology_from_faces(faces=faces, n_vertices=n)


def test_isolated_vertex():
    with pytest.raises(TopologyError, match="vertex 3 is isolated"):
        topology_from_faces(faces=[[0, 1, 2]], n_vertices=4)
    t = topology_from_faces(faces=[[0, 1, 2]], n_vertices=4, allow_isolated=True)
    assert t.n_vertices == 4


def test_face_fan_areas_and_zero_area_check():
    from cgdsl.errors import GeometryError
    from cgdsl.kernel.subdivision.topology import check_face_areas, face_fan_areas

    # a unit square, a non-planar (skew) quad, and a quad whose corners lie on one line
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                  [0, 0, 1], [1, 0, 2], [1, 1, 1], [0, 1, 2],
                  [0, 0, 3], [1, 0, 3], [2, 0, 3], [3, 0, 3]], dtype=float)
    t = topology_from_faces(faces=[[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11]])
    a = face_fan_areas(p, t)
    assert a[0] == pytest.approx(1.0)
    # skew quad: the definition summed triangle by triangle from the centroid; its
    # projection on xy is the unit square, so its area exceeds 1
    c = np.array([0.5, 0.5, 1.5])
    q = p[4:8]
    by_hand = sum(0.5 * np.linalg.norm(np.cross(q[k] - c, q[(k + 1) % 4] - c)) for k in range(4))
    assert a[1] == pytest.approx(by_hand) and a[1] > 1.0
    assert a[2] == 0.0
    with pytest.raises(GeometryError, match="face 2 has zero area"):
        check_face_areas(p, t)
    check_face_areas(p[:8], topology_from_faces(faces=[[0, 1, 2, 3], [4, 5, 6, 7]]))
