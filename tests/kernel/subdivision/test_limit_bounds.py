"""cgdsl.kernel.subdivision.limit_bounds: per-vertex bounds on the distance to the limit surface.

Independent facts: a plain loop over the faces of every vertex (the definition), and
the distance of each vertex to the points of a much finer refinement.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from subd_meshes import CUBE, CUBE_POINTS, grid_faces

from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_limit_points
from cgdsl.kernel.subdivision.limit_bounds import vertex_limit_bound
from cgdsl.kernel.subdivision.refine import Tags, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces


def _loop_bound(t, X, ids, lim):
    """min over a vertex's faces with a known limit of |v - L_f|, else the nearest L."""
    faces = t.faces()
    known = dict(zip(ids.tolist(), lim))
    out = np.full(t.n_vertices, np.inf)
    for f, verts in enumerate(faces):
        if f in known:
            for v in verts:
                out[v] = min(out[v], np.linalg.norm(X[v] - known[f]))
    for v in np.flatnonzero(np.isinf(out)):
        out[v] = min(np.linalg.norm(X[v] - p) for p in lim)
    return out


def test_bound_is_the_definition_on_closed_and_open_meshes():
    rng = np.random.default_rng(3)
    for faces, X in ((CUBE, CUBE_POINTS + rng.normal(scale=0.1, size=(8, 3))),
                     (grid_faces(3, 2), rng.normal(size=(12, 3)))):
        t = topology_from_faces(faces=faces)
        st = refine_levels(t, "doo-sabin", 1, Tags())
        Y = subdivide_points(st, X)
        fine = st[-1].topology
        ids, lim = doo_sabin_limit_points(fine, Y)
        got = vertex_limit_bound(fine, Y, ids, lim)
        np.testing.assert_allclose(got, _loop_bound(fine, Y, ids, lim), rtol=0, atol=1e-15)
    # on the open grid some vertices have no interior face: the nearest known point is used
    assert len(ids) < fine.n_faces


def test_bound_holds_against_a_much_finer_level():
    """Every vertex of a level is within its bound of the surface: of the points of the
    same surface refined 5 more levels (themselves within 1/32 of that bound)."""
    rng = np.random.default_rng(11)
    t = topology_from_faces(faces=CUBE)
    X = CUBE_POINTS * [2.0, 1.0, 0.7] + rng.normal(scale=0.15, size=(8, 3))
    steps = refine_levels(t, "doo-sabin", 7, Tags())
    Y2 = subdivide_points(steps[:2], X)
    t2 = steps[1].topology
    ids, lim = doo_sabin_limit_points(t2, Y2)
    bound = vertex_limit_bound(t2, Y2, ids, lim)
    fine = subdivide_points(steps, X)
    dist = cKDTree(fine).query(Y2)[0]
    assert np.all(dist <= bound)
    assert dist.max() > 0.05 * bound.max()  # the surface is not trivially close


def test_no_known_point_gives_inf():
    t = topology_from_faces(faces=[[0, 1, 2, 3]])
    X = np.eye(4, 3)
    ids, lim = doo_sabin_limit_points(t, X)
    assert len(ids) == 0
    assert np.isinf(vertex_limit_bound(t, X, ids, lim)).all()
