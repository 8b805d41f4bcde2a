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


def _closed_by_edge_counts(t: np.ndarray, n: int) -> bool:
    """The definition, counted edge by edge in plain Python (independent of numpy's sorts)."""
    from collections import Counter

    directed = Counter()
    for a, b, c in t.tolist():
        for e in ((a, b), (b, c), (c, a)):
            directed[e] += 1
    undirected = Counter()
    for (a, b), k in directed.items():
        undirected[frozenset((a, b))] += k
    return bool(len(t)) and all(k == 1 for k in directed.values()) and all(
        k == 2 and len(e) == 2 for e, k in undirected.items()
    )


def test_is_closed_oriented_matches_the_edge_count_definition() -> None:
    from cgdsl.geometry.meshes import is_closed_oriented
    from cgdsl.geometry.primitives import cylinder, sphere

    rng = np.random.default_rng(3)
    for s in (sphere(1.0, fn=12), cylinder(h=2, r=1, fn=7)):
        t0 = np.asarray(s.triangles)
        n = len(s.vertices)
        variants = [
            t0,
            t0[1:],  # a hole
            np.concatenate([t0, t0[:1]]),  # a repeated triangle
            np.concatenate([t0[:1, ::-1], t0[1:]]),  # one triangle flipped
            t0[:, ::-1],  # all flipped: still closed and consistently oriented
            np.concatenate([t0, [[0, 1, 0]]]),  # a degenerate triangle (loop edge)
            np.concatenate([t0, t0[:2, ::-1], t0[:2]]),  # a doubled sheet
            t0[rng.permutation(len(t0))],
            np.zeros((0, 3), np.int64),
        ]
        for t in variants:
            assert is_closed_oriented(t, n) == _closed_by_edge_counts(t, n), t.shape
