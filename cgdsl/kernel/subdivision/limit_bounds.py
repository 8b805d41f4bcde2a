"""Upper bounds on the distance of mesh vertices to a limit surface, from known limit points.

The dual schemes (Doo-Sabin, affine-frame cutting) have no closed-form limit at their
vertices, but every face without a boundary edge has an exact limit point (its centroid
for Doo-Sabin and one-ratio affine-frame cutting, Theorem 18.5.1; the fixed vector of the
face matrix for per-corner ratios). Any point of the surface bounds a vertex's distance to
the surface, so

    bound(v) = min over the faces f around v with a known limit L_f of |v - L_f|

is a guaranteed bound (not an estimate). Other known surface points (``extra_points``:
the corners of an open mesh, which both boundary rules keep fixed) are used for the
boundary vertices; a vertex with no known face around it (next to a boundary) takes the
nearest known point anywhere (a k-d tree query over faces and extra points), still a
bound. The bound falls about 2-fold per level (it is of the order of the face size),
slower than the true distance (about 4-fold): it is safe, not tight.

Pure numpy/scipy: no lark, trimesh, manifold3d or OCP, no I/O.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from cgdsl.kernel.subdivision.topology import Topology

__all__ = ["vertex_limit_bound"]


def vertex_limit_bound(
    topology: Topology,
    points: np.ndarray,
    face_ids: np.ndarray,
    face_limits: np.ndarray,
    extra_points: np.ndarray | None = None,
) -> np.ndarray:
    """Per-vertex upper bound on the distance to the limit surface.

    Args:
        topology: the mesh.
        points: (V, d) vertex positions (projected, for rational meshes).
        face_ids: (k,) faces whose limit point is known.
        face_limits: (k, d) those limit points (on the surface).
        extra_points: (m, d) other points known to lie on the surface, or None.

    Returns:
        (V,) bounds; all inf when no limit point is known.
    """
    t = topology
    x = np.asarray(points, dtype=np.float64)
    ids = np.asarray(face_ids, dtype=np.int64)
    lim = np.asarray(face_limits, dtype=np.float64)
    extra = np.zeros((0, x.shape[1])) if extra_points is None else np.asarray(
        extra_points, dtype=np.float64).reshape(-1, x.shape[1])
    best = np.full(t.n_vertices, np.inf)
    if len(ids) + len(extra) == 0:
        return best
    if len(ids):
        row = np.full(t.n_faces, -1, dtype=np.int64)
        row[ids] = np.arange(len(ids))
        r = row[t.corner_face]
        known = r >= 0
        v = t.face_vertices[known]
        d = np.linalg.norm(x[v] - lim[r[known]], axis=1)
        np.minimum.at(best, v, d)
    loose = ~np.isfinite(best)
    if len(extra):
        loose |= t.vertex_is_boundary
    loose = np.flatnonzero(loose)
    if len(loose):
        near = cKDTree(np.concatenate([lim.reshape(-1, x.shape[1]), extra])).query(x[loose])[0]
        best[loose] = np.minimum(best[loose], near)
    return best
