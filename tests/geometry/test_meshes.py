"""Triangulation of polygon faces (cgdsl.geometry.meshes)."""

from __future__ import annotations

import numpy as np
import trimesh

from cgdsl.geometry.meshes import polygon_faces_to_triangles
from cgdsl.kernel.subdivision.topology import topology_from_faces


def _areas(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])


def test_collinear_corners_give_no_sliver_triangles() -> None:
    # A 2 x 1 x 1 box whose top and front faces carry the midpoint (4) of edge 0-1: the fan
    # from corner 0 of the front face would hold the zero-area triangle (0, 4, 1).
    p = np.array(
        [[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0],
         [1, 0, 0],
         [0, 0, 1], [2, 0, 1], [2, 1, 1], [0, 1, 1]], dtype=float,
    )
    faces = [
        [0, 3, 2, 1, 4],          # bottom (z = 0), outward -z, with the midpoint
        [0, 4, 1, 6, 5],          # front (y = 0), with the midpoint
        [1, 2, 7, 6],
        [2, 3, 8, 7],
        [3, 0, 5, 8],
        [5, 6, 7, 8],
    ]
    topo = topology_from_faces(faces=faces)
    plain = polygon_faces_to_triangles(topo.face_offsets, topo.face_vertices)
    assert (np.linalg.norm(_areas(p, plain), axis=1) < 1e-12).any()  # the trap exists
    tris = polygon_faces_to_triangles(topo.face_offsets, topo.face_vertices, p)
    assert len(tris) == len(plain)
    a = _areas(p, tris)
    assert (np.linalg.norm(a, axis=1) > 1e-3).all()
    mesh = trimesh.Trimesh(p, tris, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert abs(mesh.volume - 2.0) < 1e-12  # outward, closed, the box's volume
    # Every face is covered exactly: triangle areas sum to the face's area, same normal.
    assert abs(np.linalg.norm(a, axis=1).sum() / 2 - 2 * (2 + 2 + 1)) < 1e-12


def test_faces_without_collinear_corners_keep_the_plain_fan() -> None:
    rng = np.random.default_rng(3)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 7))
    p = np.c_[np.cos(ang), np.sin(ang), np.zeros(7)]
    topo = topology_from_faces(faces=[list(range(7))])
    plain = polygon_faces_to_triangles(topo.face_offsets, topo.face_vertices)
    assert (polygon_faces_to_triangles(topo.face_offsets, topo.face_vertices, p) == plain).all()
