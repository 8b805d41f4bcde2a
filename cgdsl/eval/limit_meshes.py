"""Meshes on the limit surface for the schemes without closed-form vertex limits.

``limit = true`` (``--limit``) of a non-uniform Catmull-Clark surface: the refined
(welded) mesh's vertices are moved to their closest points on the limit surface's
B-spline patches, and the mesh carries the surface normals there
(:func:`cgdsl.kernel.patches.projection.project_to_patches`). Where the cage is a
tensor product (NURBS nets: the rational sphere and torus, NU grids) the patches are
the *exact* NU bicubic patches of :func:`cgdsl.kernel.patches.exact.catmull_clark_patches`,
so the vertices are on the limit to rounding. Elsewhere (extraordinary vertices,
non-tensor intervals) the fitted patches of
:func:`cgdsl.kernel.patches.nonuniform.nu_catmull_clark_limit_patches` are used, within
``tol`` of the limit; their deviation is an estimate (no closed-form NU limit points),
and the Surface records it (``options["limit_deviation"]``, ``"deviation_estimated"``).

``tol`` without ``limit``: the level count grows from ``levels`` until every refined
vertex is within ``tol`` of the limit, measured as its distance to its closest point on
the patches (a point of the surface, so an upper bound of the true distance; plus the
fitted patches' deviation where there are any).

Constant positive intervals *are* uniform Catmull-Clark (the kernel's tests check it
matrix for matrix), so those surfaces take the uniform scheme's exact limit masks
(:func:`uniform_limit`, :mod:`cgdsl.kernel.subdivision.limit`) instead of patches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cgdsl.kernel.patches.exact import BSplinePatch, catmull_clark_patches
from cgdsl.kernel.patches.projection import Projection, mesh_vertex_normals, project_to_patches
from cgdsl.kernel.subdivision.limit import limit_frames
from cgdsl.kernel.subdivision.refine import Tags
from cgdsl.model import ControlMesh

__all__ = ["LimitSurface", "nu_cc_limit_surface", "project_mesh", "tol_levels",
           "uniform_limit"]

#: Levels tried at most when ``tol`` chooses the depth (as the uniform schemes).
MAX_TOL_LEVELS = 10


@dataclass(frozen=True)
class LimitSurface:
    """The limit surface of a cage as patches.

    Attributes:
        patches: exact and fitted patches covering the surface.
        deviation: largest distance of the fitted patches from the limit (0: all exact).
        estimated: True when ``deviation`` is an estimate (fitted NU patches).
        exact: True when every patch is exact.
    """

    patches: tuple[BSplinePatch, ...]
    deviation: float
    estimated: bool
    exact: bool


def nu_cc_limit_surface(cage: ControlMesh, intervals: np.ndarray | None, boundary: str,
                        tol: float | None) -> LimitSurface:
    """Patches of a NU Catmull-Clark cage's limit: exact where it is a tensor product,
    fitted to ``tol`` (the fitter's default when None) elsewhere."""
    t = cage.topology
    d = np.ones(t.n_edges) if intervals is None else np.asarray(intervals, dtype=float)
    layout = catmull_clark_patches(
        t, cage.vertices, corner_vertices=cage.corner_vertices,
        corner_sharpness=cage.corner_sharpness, weights=cage.weights, boundary=boundary,
        edge_intervals=d,
    )
    if not len(layout.irregular_faces):
        return LimitSurface(tuple(layout.patches), 0.0, False, True)
    from cgdsl.kernel.patches.nonuniform import nu_catmull_clark_limit_patches

    corners = cage.corner_vertices if len(cage.corner_vertices) else None
    lp = nu_catmull_clark_limit_patches(t, cage.vertices, edge_intervals=d,
                                        weights=cage.weights, boundary=boundary, tol=tol,
                                        corners=corners)
    patches = tuple(lp.exact) + tuple(lp.fitted)
    estimated = bool(getattr(lp, "deviation_estimated", False)) and bool(lp.fitted)
    return LimitSurface(patches, float(lp.max_deviation), estimated, not lp.fitted)


def project_mesh(topology, points: np.ndarray, surface: LimitSurface) -> Projection:
    """Closest points of a mesh's vertices on the limit patches, normals oriented like the
    mesh's (counter-clockwise faces outward)."""
    return project_to_patches(points, surface.patches,
                              reference=mesh_vertex_normals(topology, points))


def tol_levels(levels: int, tol: float, refine, surface: LimitSurface):
    """Grow the level count from ``levels`` until every vertex of ``refine(L)`` (a
    (points, topology, ...) tuple) is within ``tol`` of the limit (distance to its
    closest point on the patches plus the fitted deviation).

    Returns (refined tuple, levels, bound reached, projection of its vertices).
    """
    previous = math.inf
    cap = max(levels, MAX_TOL_LEVELS)
    lv = levels
    while True:
        out = refine(lv)
        proj = project_mesh(out[1], out[0], surface)
        err = float(proj.distance.max(initial=0.0)) + surface.deviation
        if err <= tol or lv >= cap:
            return out, lv, err, proj
        if 0 < err < previous < math.inf:
            # even an 8-fold fall per level (the distance falls about 4-fold) cannot
            # reach tol by the cap: stop instead of filling the budget
            rate = min(err / previous, 0.125)
            if lv + math.log(tol / err) / math.log(rate) > cap:
                return out, lv, err, proj
        previous = err
        lv += 1


def uniform_limit(topology, points: np.ndarray, weights: np.ndarray | None,
                  boundary: str) -> tuple[np.ndarray, np.ndarray]:
    """Exact Catmull-Clark limit positions and unit normals of a refined all-quad mesh
    (rational: homogeneous masks, then projected; the normal by the quotient rule)."""
    x = np.asarray(points, dtype=float)
    if weights is None:
        f = limit_frames(topology, x, Tags(), boundary)
        return f.positions, f.normals
    w = np.asarray(weights, dtype=float)[:, None]
    f = limit_frames(topology, np.concatenate([x * w, w], axis=1), Tags(), boundary)
    p = f.positions[:, :3] / f.positions[:, 3:4]
    tu = f.tangent_u[:, :3] - p * f.tangent_u[:, 3:4]
    tv = f.tangent_v[:, :3] - p * f.tangent_v[:, 3:4]
    n = np.cross(tu, tv)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return p, np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
