"""Small meshes shared by the subdivision tests."""

import numpy as np

from cgdsl.kernel.subdivision.topology import Topology, topology_from_faces

#: The unit cube; faces counter-clockwise seen from outside (positive volume).
CUBE = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
CUBE_POINTS = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
    float,
)


def grid_faces(nx: int, ny: int) -> list[list[int]]:
    return [
        [j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i]
        for j in range(ny)
        for i in range(nx)
    ]


def torus_faces(nu: int, nv: int) -> list[list[int]]:
    return [
        [
            i * nv + j,
            ((i + 1) % nu) * nv + j,
            ((i + 1) % nu) * nv + (j + 1) % nv,
            i * nv + (j + 1) % nv,
        ]
        for i in range(nu)
        for j in range(nv)
    ]


def torus_cage(
    nu: int = 16, nv: int = 8, R: float = 3.0, r: float = 1.0
) -> tuple[np.ndarray, list[list[int]]]:
    """Points on a torus about z (vertex i * nv + j at angles 2 pi i / nu round the axis,
    2 pi j / nv round the tube) and the :func:`torus_faces` quads."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a, b = 2 * np.pi * i / nu, 2 * np.pi * j / nv
    P = np.stack(
        [(R + r * np.cos(b)) * np.cos(a), (R + r * np.cos(b)) * np.sin(a), r * np.sin(b)], -1
    ).reshape(-1, 3)
    return P, torus_faces(nu, nv)


# a mixed mesh: quads, a triangle, a pentagon, a boundary, an extraordinary vertex
MIXED = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8], [4, 8, 9, 10, 7], [5, 11, 8]]

MESHES = {
    "cube": CUBE,
    "grid": grid_faces(3, 2),
    "torus": torus_faces(4, 3),
    "mixed": MIXED,
    "tetra": [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]],
}


#: Every array of a Topology.
TOPOLOGY_FIELDS = (
    "face_offsets",
    "face_vertices",
    "corner_face",
    "corner_next",
    "corner_prev",
    "corner_twin",
    "corner_edge",
    "edges",
    "edge_corners",
)


def revalidated(t: Topology) -> Topology:
    """The same faces built again through the validating constructor."""
    return topology_from_faces(t.face_offsets, t.face_vertices, n_vertices=t.n_vertices)


def assert_same_topology(a: Topology, b: Topology) -> None:
    """Counts, closedness and every array (values and dtype) of two topologies agree."""
    assert a.n_vertices == b.n_vertices
    assert (a.n_faces, a.n_edges, a.n_corners) == (b.n_faces, b.n_edges, b.n_corners)
    assert a.is_closed == b.is_closed
    for name in TOPOLOGY_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
