"""Meshes whose vertices lie on the limit surface: exact B-spline patches sampled.

Where a subdivision surface is a set of exact B-spline patches (every face of a
non-uniform or rational Catmull-Clark cage in tensor-product regions: the NURBS sphere
and torus), evaluating the patches on a parameter grid gives points ON the limit surface
(to rounding), unlike the refined control net, which lies off it (3.2e-3 of R outside
the rational sphere after 4 levels). The patches' grids are joined where their
boundary points coincide (shared boundary curves, collapsed pole rows).

Pure numerics (numpy, scipy); no I/O, no OCP.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cgdsl.kernel.bspline.splines import basis_matrix
from cgdsl.kernel.patches.exact import BSplinePatch

__all__ = ["patch_grid", "patches_limit_mesh"]


def _span_params(knots: np.ndarray, degree: int, per_span: int) -> np.ndarray:
    """Parameters dividing every non-empty knot span of the domain into ``per_span``."""
    lo, hi = knots[degree], knots[len(knots) - degree - 1]
    breaks = np.unique(knots[(knots >= lo) & (knots <= hi)])
    parts = [np.linspace(a, b, per_span + 1)[:-1] for a, b in zip(breaks[:-1], breaks[1:])]
    return np.concatenate(parts + [np.array([hi])])


def patch_grid(patch: BSplinePatch, per_span: int) -> np.ndarray:
    """(m, n, 3) points of the patch at ``per_span`` divisions of each knot span."""
    p, q = patch.degree
    Ku, Kv = np.asarray(patch.knots_u, float), np.asarray(patch.knots_v, float)
    Bu = basis_matrix(Ku, p, _span_params(Ku, p, per_span))
    Bv = basis_matrix(Kv, q, _span_params(Kv, q, per_span))
    P = np.asarray(patch.poles, dtype=float)
    if patch.weights is None:
        return np.einsum("ai,ijk,bj->abk", Bu, P, Bv)
    W = np.asarray(patch.weights, dtype=float)
    num = np.einsum("ai,ijk,bj->abk", Bu, P * W[..., None], Bv)
    den = np.einsum("ai,ij,bj->ab", Bu, W, Bv)
    return num / den[..., None]


def patches_limit_mesh(
    patches: Sequence[BSplinePatch], per_span: int, rel_weld: float = 1e-9
) -> tuple[np.ndarray, list[list[int]]]:
    """(points, faces): the patches' grids as one mesh, outward as the patches are.

    Points closer than ``rel_weld`` of the bounding-box diagonal are merged (patch
    boundaries evaluated from both sides, collapsed pole rows); quads that lose a corner
    become triangles, those that lose two are dropped.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    grids = [patch_grid(pt, per_span) for pt in patches]
    offsets = np.cumsum([0] + [g.shape[0] * g.shape[1] for g in grids])
    pts = np.concatenate([g.reshape(-1, 3) for g in grids])
    size = float(np.hypot.reduce(np.ptp(pts, axis=0))) or 1.0
    pairs = cKDTree(pts).query_pairs(rel_weld * size, output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    # Representative point of each merged class: the first of its members (stable).
    first = np.full(label.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, label, np.arange(n))
    order = np.argsort(first)
    new_index = np.empty_like(order)
    new_index[order] = np.arange(len(order))
    vid = new_index[label]
    faces: list[list[int]] = []
    for g, off in zip(grids, offsets[:-1]):
        m, k = g.shape[:2]
        idx = vid[off + np.arange(m * k).reshape(m, k)]
        quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1)
        for quad in quads.reshape(-1, 4).tolist():
            ring = [v for i, v in enumerate(quad) if v != quad[i - 1]]
            if len(ring) >= 3 and len(set(ring)) == len(ring):
                faces.append(ring)
    return pts[first[order]], faces
