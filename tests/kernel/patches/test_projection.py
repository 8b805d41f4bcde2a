"""Closest points on B-spline patches (cgdsl.kernel.patches.projection), checked against
facts the projector does not compute: the analytic NURBS sphere (|p| = R, normal p / R)
and offsets of a patch built and evaluated by scipy's FITPACK (bisplev)."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import bisplev

from cgdsl.kernel.patches.exact import BSplinePatch, catmull_clark_patches
from cgdsl.kernel.patches.projection import mesh_vertex_normals, project_to_patches
from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage, weld_zero_edges


def test_refined_sphere_vertices_land_on_the_sphere_with_radial_normals():
    R = 20.0
    c = nurbs_sphere_cage(R)
    layout = catmull_clark_patches(c.topology, c.points, weights=c.weights,
                                   edge_intervals=c.intervals)
    assert len(layout.irregular_faces) == 0
    pts, topo, _, fw = nu.nu_subdivide(c.points, c.topology, nu.NU_CC, c.intervals, 3,
                                      weights=c.weights)
    pts, topo, _, _ = weld_zero_edges(pts, topo, fw)
    before = np.abs(np.linalg.norm(pts, axis=1) - R).max()
    assert before > 1e-3 * R  # the control net is off the sphere
    pr = project_to_patches(pts, layout.patches, reference=mesh_vertex_normals(topo, pts))
    r = np.linalg.norm(pr.positions, axis=1)
    assert np.abs(r - R).max() <= 1e-12 * R
    radial = pr.positions / r[:, None]
    assert np.abs(pr.normals - radial).max() <= 1e-7  # poles included (collapsed rows)
    # the distance is a true distance to a surface point: at least |(|p| - R)|
    assert (pr.distance >= np.abs(np.linalg.norm(pts, axis=1) - R) - 1e-12).all()


def _fitpack_patch(rng):
    """A clamped bicubic patch (knots, coefficients) for FITPACK and for BSplinePatch."""
    tx = np.r_[[0.0] * 4, 0.3, 0.55, [1.0] * 4]
    ty = np.r_[[0.0] * 4, 0.5, [1.0] * 4]
    nx, ny = len(tx) - 4, len(ty) - 4
    gx, gy = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, ny), indexing="ij")
    z = 0.3 * rng.normal(size=(nx, ny))
    poles = np.stack([gx, gy, z], axis=2)
    patch = BSplinePatch(degree=(3, 3), knots_u=tx, knots_v=ty, poles=poles, exact=True)
    tcks = [(tx, ty, poles[..., k].ravel(), 3, 3) for k in range(3)]
    return patch, tcks


def test_offset_points_project_back_to_their_fitpack_foot_points():
    rng = np.random.default_rng(4)
    patch, tcks = _fitpack_patch(rng)
    u = rng.uniform(0.1, 0.9, 40)
    v = rng.uniform(0.1, 0.9, 40)
    S = np.stack([[bisplev(a, b, t) for a, b in zip(u, v, strict=True)] for t in tcks], 1)
    Su = np.stack([[bisplev(a, b, t, dx=1) for a, b in zip(u, v, strict=True)] for t in tcks], 1)
    Sv = np.stack([[bisplev(a, b, t, dy=1) for a, b in zip(u, v, strict=True)] for t in tcks], 1)
    n = np.cross(Su, Sv)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    h = 1e-3  # well inside the radius of curvature of this patch
    pr = project_to_patches(S + h * n, [patch], reference=n)
    np.testing.assert_allclose(pr.positions, S, atol=1e-10)
    np.testing.assert_allclose(pr.distance, h, atol=1e-10)
    np.testing.assert_allclose(pr.normals, n, atol=1e-8)
    np.testing.assert_allclose(pr.u, u, atol=1e-8)
    np.testing.assert_allclose(pr.v, v, atol=1e-8)


def test_projection_is_deterministic():
    rng = np.random.default_rng(5)
    patch, _ = _fitpack_patch(rng)
    x = rng.uniform(0, 1, (50, 3))
    a = project_to_patches(x, [patch, patch])
    b = project_to_patches(x, [patch, patch])
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.patch, b.patch)
    # the same patch twice: each foot point on it, whichever copy won
    np.testing.assert_allclose(a.positions, patch.evaluate(a.u, a.v), atol=1e-12)


def test_torus_distances_are_the_analytic_distances_to_the_torus():
    """The distance to a torus is |hypot(rho - R, z) - r|: each refined vertex's foot
    point must be its closest point (none stuck on a patch border of the wrong patch)."""
    from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_torus_cage

    Rm, r = 30.0, 6.0
    c = nurbs_torus_cage(Rm, r)
    layout = catmull_clark_patches(c.topology, c.points, weights=c.weights,
                                   edge_intervals=c.intervals)
    pts, topo, _, fw = nu.nu_subdivide(c.points, c.topology, nu.NU_CC, c.intervals, 4,
                                      weights=c.weights)
    pts, topo, _, _ = weld_zero_edges(pts, topo, fw)
    pr = project_to_patches(pts, layout.patches, reference=mesh_vertex_normals(topo, pts))
    rho = np.hypot(pts[:, 0], pts[:, 1])
    exact = np.abs(np.hypot(rho - Rm, pts[:, 2]) - r)
    np.testing.assert_allclose(pr.distance, exact, atol=1e-9 * Rm)
    q = pr.positions
    rq = np.hypot(q[:, 0], q[:, 1])
    assert np.abs(np.hypot(rq - Rm, q[:, 2]) - r).max() <= 1e-12 * Rm
    assert len(np.unique(np.round(q, 9), axis=0)) == len(q)  # no two vertices merged
