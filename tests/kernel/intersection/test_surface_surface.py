"""Surface/surface and surface/plane intersection: analytic shapes, OCCT, loops, tangency."""

from __future__ import annotations

import numpy as np
import pytest
from isect_shapes import (  # sibling helper
    bump,
    cylinder,
    height_field,
    plane_patch,
    sphere,
)

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.kernel.bspline.splines import BSplineSurface
from cgdsl.kernel.intersection.marching import loop_free_pairs, sphere_transform
from cgdsl.kernel.intersection.patch_pairs import refine_pairs
from cgdsl.kernel.intersection.surface_plane import intersect_surface_plane
from cgdsl.kernel.intersection.surfaces import intersect_surfaces

METHODS = ["subdivision", "affine-frame", "difference"]


def seg_distance(x: np.ndarray, poly: np.ndarray, closed: bool) -> np.ndarray:
    """Distance of points x (k, 3) to a polyline."""
    if closed:
        poly = np.vstack([poly, poly[:1]])
    a, b = poly[:-1], poly[1:]
    ab = b - a
    den = np.maximum(np.einsum("sd,sd->s", ab, ab), 1e-300)
    t = np.clip(np.einsum("ksd,sd->ks", x[:, None] - a[None], ab) / den, 0, 1)
    return np.linalg.norm(x[:, None] - a[None] - t[..., None] * ab[None], axis=2).min(1)


def on_both(s1: BSplineSurface, s2: BSplineSurface, curve) -> float:
    p1 = s1.evaluate(curve.params1[:, 0], curve.params1[:, 1])
    p2 = s2.evaluate(curve.params2[:, 0], curve.params2[:, 1])
    return float(
        max(
            np.linalg.norm(p1 - curve.points, axis=1).max(),
            np.linalg.norm(p2 - curve.points, axis=1).max(),
        )
    )


def densify(s1, s2, curve, rounds: int = 3) -> np.ndarray:
    """Insert refined midpoints (true intersection points) between polyline vertices."""
    u1, u2, pts = curve.params1, curve.params2, curve.points
    for _ in range(rounds):
        m1, m2 = 0.5 * (u1[1:] + u1[:-1]), 0.5 * (u2[1:] + u2[:-1])
        m1, m2, mp, _ = refine_pairs(s1, s2, m1, m2)
        k = len(pts)
        order = np.argsort(np.r_[np.arange(k) * 2, np.arange(k - 1) * 2 + 1])
        u1 = np.vstack([u1, m1])[order]
        u2 = np.vstack([u2, m2])[order]
        pts = np.vstack([pts, mp])[order]
    return pts


@pytest.mark.parametrize("z", [0.3, -0.55, 0.95])
def test_sphere_sections_are_circles(z: float) -> None:
    r, centre = 1.5, np.array([0.2, -0.1, 0.3])
    s = sphere(r, centre)
    res = intersect_surface_plane(s, centre + [0, 0, z], [0, 0, 1], tol=1e-9)
    assert res.count == 1 and res.curves[0].closed
    p = res.curves[0].points
    assert np.abs(p[:, 2] - centre[2] - z).max() <= 1e-9
    rad = np.linalg.norm(p[:, :2] - centre[:2], axis=1)
    assert np.abs(rad - np.sqrt(r * r - z * z)).max() <= 1e-9
    # tilted plane: the circle has radius sqrt(r^2 - d^2) around the foot of the centre
    n = np.array([0.3, -0.4, 1.0]) / np.linalg.norm([0.3, -0.4, 1.0])
    res = intersect_surface_plane(s, centre + z * n, n, tol=1e-9)
    assert res.count == 1 and res.curves[0].closed
    q = res.curves[0].points
    assert np.abs((q - centre) @ n - z).max() <= 1e-9
    assert (
        np.abs(np.linalg.norm(q - (centre + z * n), axis=1) - np.sqrt(r * r - z * z)).max() <= 1e-8
    )


@pytest.mark.parametrize("method", METHODS)
def test_sphere_and_plane_patch(method: str) -> None:
    s = sphere(1.0)
    res = intersect_surfaces(s, plane_patch(0.3), tol=1e-8, method=method)
    assert res.count == 1 and res.curves[0].closed
    assert len(res.tangent_points) == 0
    c = res.curves[0]
    assert on_both(s, plane_patch(0.3), c) <= 1e-8
    assert np.abs(np.linalg.norm(c.points[:, :2], axis=1) - np.sqrt(1 - 0.09)).max() <= 1e-8


@pytest.mark.parametrize("method", METHODS)
def test_steinmetz_curves(method: str) -> None:
    a, b = cylinder(1.0, -2, 2, "z"), cylinder(1.0, -2, 2, "x")
    res = intersect_surfaces(a, b, tol=1e-7, method=method)
    assert res.count >= 1
    for c in res.curves:
        p = c.points
        assert np.abs(p[:, 0] ** 2 + p[:, 1] ** 2 - 1).max() <= 1e-6
        assert np.abs(p[:, 1] ** 2 + p[:, 2] ** 2 - 1).max() <= 1e-6
        assert on_both(a, b, c) <= 1e-7
    # Both ellipses x = +-z are covered: every sample of them is near our curves.
    th = np.linspace(0, 2 * np.pi, 73)
    for sgn in (1, -1):
        ell = np.c_[np.cos(th), np.sin(th), sgn * np.cos(th)]
        d = np.min([seg_distance(ell, c.points, c.closed) for c in res.curves], axis=0)
        assert d.max() <= 0.02
    # The ellipses cross at (0, +-1, 0), where both cylinders have the normal (0, +-1, 0):
    # the surfaces are tangent there. Every method reports exactly these two points, once.
    tp = np.asarray(res.tangent_points)
    assert len(tp) == 2
    assert np.allclose(tp[np.argsort(tp[:, 1])], [[0, -1, 0], [0, 1, 0]], atol=1e-6)
    n1 = a.normal(res.tangent_params1[:, 0], res.tangent_params1[:, 1]).reshape(-1, 3)
    n2 = b.normal(res.tangent_params2[:, 0], res.tangent_params2[:, 1]).reshape(-1, 3)
    assert np.linalg.norm(np.cross(n1, n2), axis=1).max() <= 1e-6


def test_unequal_cylinders_give_two_closed_loops() -> None:
    a, b = cylinder(1.0, -2, 2, "z"), cylinder(0.7, -2, 2, "x")
    for method in METHODS:
        res = intersect_surfaces(a, b, tol=1e-7, method=method)
        assert res.count == 2 and all(c.closed for c in res.curves)
        xs = sorted(float(np.sign(c.points[:, 0].mean())) for c in res.curves)
        assert xs == [-1.0, 1.0]
        assert len(res.tangent_points) == 0  # transversal everywhere: no contact reported


def test_sphere_touching_plane_is_one_tangent_point() -> None:
    s = sphere(1.0)
    res = intersect_surface_plane(s, [0, 0, 1], [0, 0, 1], tol=1e-8)
    assert res.count == 0 and len(res.tangent_points) == 1
    assert np.allclose(res.tangent_points[0], [0, 0, 1], atol=1e-4)
    for method in METHODS:
        res = intersect_surfaces(s, plane_patch(1.0), tol=1e-8, method=method)
        assert res.count == 0 and len(res.tangent_points) == 1
        assert np.allclose(res.tangent_points[0], [0, 0, 1], atol=1e-3)


@pytest.mark.parametrize("method", METHODS)
def test_small_closed_loop_inside_both_patches(method: str) -> None:
    b = bump(0.2)
    flat = BSplineSurface(
        1,
        1,
        [0, 0, 1, 1],
        [0, 0, 1, 1],
        np.array([[[-0.1, -0.1, 0.05], [-0.1, 1.1, 0.05]], [[1.1, -0.1, 0.05], [1.1, 1.1, 0.05]]]),
    )
    res = intersect_surfaces(b, flat, tol=1e-8, method=method)
    assert res.count == 1 and res.curves[0].closed
    c = res.curves[0]
    assert on_both(b, flat, c) <= 1e-8
    assert np.all((c.params1 > 0.05) & (c.params1 < 0.95))  # strictly inside both
    assert np.all((c.params2 > 0.05) & (c.params2 < 0.95))


def _bezier_bump(height: float) -> BSplineSurface:
    """One bicubic Bezier piece (4 x 4 poles, no interior knots), the inner 4 poles raised."""
    g = np.linspace(0, 1, 4)
    u, v = np.meshgrid(g, g, indexing="ij")
    z = np.zeros((4, 4))
    z[1:3, 1:3] = height
    return BSplineSurface(3, 3, [0] * 4 + [1] * 4, [0] * 4 + [1] * 4, np.stack([u, v, z], -1))


def _flat(z: float, flip: bool) -> BSplineSurface:
    g = np.array([-0.1, 1.1])
    u, v = np.meshgrid(g, g, indexing="ij")
    pts = np.stack([u, v, np.full_like(u, z)], -1)
    return BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], pts[:, ::-1] if flip else pts)


@pytest.mark.parametrize("flip", [False, True])
@pytest.mark.parametrize("method", METHODS)
def test_closed_loop_inside_one_bezier_piece(method: str, flip: bool) -> None:
    # The loop lies inside a single Bezier piece of each surface, so no piece boundary
    # seeds the tracers: only the normal-cone test (11.12) makes them subdivide and find
    # it (with that test disabled the tracers return no curve). flip=True turns the plane's
    # normal to -z: the bump's cone (around +z) then meets only the *mirrored* cone.
    b, f = _bezier_bump(0.2), _flat(0.05, flip)
    n_plane = np.cross(*(f.derivatives(0.5, 0.5, 1)[k][0] for k in ((1, 0), (0, 1))))
    assert np.sign(n_plane[2]) == (-1 if flip else 1)
    res = intersect_surfaces(b, f, tol=1e-8, method=method)
    assert res.count == 1 and res.curves[0].closed
    c = res.curves[0]
    assert on_both(b, f, c) <= 1e-8
    assert np.abs(c.points[:, 2] - 0.05).max() <= 1e-8
    assert np.all((c.params1 > 0.05) & (c.params1 < 0.95))
    # The loop winds once around the centre (0.5, 0.5) of the bump's parameter square.
    d = c.params1 - 0.5
    a = np.arctan2(d[:, 1], d[:, 0])
    turn = np.angle(np.exp(1j * (np.roll(a, -1) - a))).sum()
    assert abs(abs(turn) - 2 * np.pi) < 1e-6


def test_mirrored_cone_counts_as_shared_direction() -> None:
    from cgdsl.kernel.bspline.splines import cones_may_share_direction

    z = np.array([[0.0, 0.0, 1.0]])
    h = np.array([0.1])
    assert cones_may_share_direction(z, h, -z, h)[0]  # antiparallel normals: a loop may exist
    assert cones_may_share_direction(z, h, z, h)[0]
    x = np.array([[1.0, 0.0, 0.0]])
    assert not cones_may_share_direction(z, h, x, h)[0]
    assert not cones_may_share_direction(z, h, -x, h)[0]


def test_loop_detection_separates_normal_cones() -> None:
    st1, st2, pairs, undecided = loop_free_pairs(bump(0.2), plane_patch(0.05), pad=1e-3)
    assert not undecided.any() and len(pairs) > 1  # the whole bump pair could hold a loop


def test_sphere_transform_converges_quadratically() -> None:
    # (11.11.2)-(11.11.9) as printed: a misprinted d1/d2 or sign would stall or diverge.
    rng = np.random.default_rng(4)
    a = height_field(rng, 6, 0.1)
    b = height_field(rng, 6, 0.1, tilt=(0.5, -0.3), offset=-0.1)
    res = intersect_surfaces(a, b, tol=1e-10)
    c = res.curves[0]
    k = len(c.points) // 2
    uv1 = c.params1[k][None] + [[0.02, -0.015]]
    uv2 = c.params2[k][None] + [[-0.01, 0.02]]
    dists = []
    for _ in range(4):
        uv1, uv2, d, _ = sphere_transform(a, b, uv1, uv2, tol=1e-300, iters=1)
        dists.append(d[0])
    assert dists[-1] < 1e-10
    assert dists[1] <= 20 * dists[0] ** 2 + 1e-14
    assert dists[2] <= 20 * dists[1] ** 2 + 1e-14


def test_against_occt_intss() -> None:
    # Measured (tol 1e-6, 3 random pairs): our points lie <= 5e-13 from both surfaces and
    # OCCT's 3e-8..5e-8 (both by OCCT's own point projection, independent of our
    # evaluator). The 2e-6 "disagreement" once seen was the chord sag of our polyline
    # densified 3 times, not a point error: densified 5 times (chords ~ 1/32 of a step)
    # every OCCT point is <= 1.8e-7 from our curves. So both are right to within tol;
    # OCCT's points are the less accurate ones (~1e5 x farther off the surfaces than ours,
    # still 20 x inside tol).
    pytest.importorskip("OCP.GeomAPI")
    from isect_shapes import occ_distance_to_surface, occ_intss_points

    rng = np.random.default_rng(7)
    tol = 1e-6
    occ_off = 1e-7  # stated bound on OCCT's own points (GeomAPI_IntSS at 1e-7)
    for trial in range(3):
        a = height_field(rng, 7, 0.15)
        b = height_field(rng, 7, 0.15, tilt=(0.3, -0.2), offset=-0.05)
        res = intersect_surfaces(a, b, tol=tol)
        occ_pts, _ = occ_intss_points(a, b, 1e-7)
        assert occ_distance_to_surface(a, occ_pts).max() <= occ_off
        assert occ_distance_to_surface(b, occ_pts).max() <= occ_off
        methods = [("subdivision", res)]
        if trial == 0:  # the tracers on one pair (they are slower)
            methods += [(m, intersect_surfaces(a, b, tol=tol, method=m)) for m in METHODS[1:]]
        for method, r in methods:
            ours = np.vstack([c.points for c in r.curves])[::3]
            # every point of ours within tol of both surfaces (measured by OCCT)
            assert occ_distance_to_surface(a, ours).max() <= tol, method
            assert occ_distance_to_surface(b, ours).max() <= tol, method
            # every OCCT point within tol of our curves, densified with true points
            dense = [(densify(a, b, c, rounds=5), c.closed) for c in r.curves]
            d = np.min([seg_distance(occ_pts, p, cl) for p, cl in dense], axis=0)
            assert d.max() <= tol, (trial, method, float(d.max()))


def test_bad_input() -> None:
    s = sphere(1.0)
    with pytest.raises(ParameterError):
        intersect_surfaces(s, s, tol=0)
    with pytest.raises(ParameterError):
        intersect_surfaces(s, s, tol=1e-6, method="nope")
    with pytest.raises(GeometryError):
        intersect_surface_plane(s, [0, 0, 0], [0, 0, 0], tol=1e-6)
    with pytest.raises(GeometryError):
        intersect_surface_plane(s, [0, 0, np.nan], [0, 0, 1], tol=1e-6)
    flat2d = BSplineSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], np.zeros((2, 2, 2)))
    with pytest.raises(GeometryError):
        intersect_surfaces(flat2d, s, tol=1e-6)


def test_difference_matrices_give_exact_cell_corners() -> None:
    # (11.10.13)/(11.10.14): D = H1 P H2^T; (11.10.10)/(11.10.20): neighbours by E shifts
    # with E of size (m+1); (11.10.9): corners from d11, d21, d12, d22. Checked against
    # direct evaluation at the grid parameters, in every piece, walking in all directions.
    from cgdsl.kernel.intersection.difference import DifferenceGrid, shift_matrix

    assert np.array_equal(shift_matrix(4), np.eye(4) + np.eye(4, k=1))
    rng = np.random.default_rng(12)
    for surf in (height_field(rng, 7, 0.2), sphere(1.3)):
        g = DifferenceGrid(surf, 0.01)
        walk = [(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (0, 1), (0, 2)]
        far = [(g.grid[0] - 1, g.grid[1] - 1), (g.k, g.k - 1), (g.grid[0] // 2, 3)]
        for ci, cj in walk + far:
            u0, u1, v0, v1 = g.cell_box(ci, cj)
            ref = surf.evaluate(np.array([u0, u1, u1, u0]), np.array([v0, v0, v1, v1]))
            assert np.allclose(g.corners(ci, cj), ref, atol=1e-11)


@pytest.mark.parametrize("method", METHODS)
def test_coincident_surfaces_are_reported_as_overlap(method: str) -> None:
    rng = np.random.default_rng(3)
    a = height_field(rng, 5, 0.1)
    b = a.insert_knot_u(0.37)  # the same surface, other poles
    res = intersect_surfaces(a, b, tol=1e-6, method=method, flatness=0.02)
    assert len(res.overlaps) > 0
    assert res.count == 0
    # the overlap cells cover the whole parameter square (up to rounding)
    area = sum((o[0][1] - o[0][0]) * (o[0][3] - o[0][2]) for o in res.overlaps)
    assert area > 0.5


def test_surface_lying_in_the_plane_is_an_overlap() -> None:
    pl = plane_patch(0.25)
    res = intersect_surface_plane(pl, [0, 0, 0.25], [0, 0, 1], tol=1e-9)
    assert res.count == 0 and len(res.overlaps) >= 1
    area = sum((b[1] - b[0]) * (b[3] - b[2]) for b, _ in res.overlaps)
    assert area == pytest.approx(1.0)


def test_tolerance_as_large_as_the_geometry_is_refused() -> None:
    with pytest.raises(ParameterError):
        intersect_surfaces(sphere(1.0), plane_patch(0.3), tol=10.0)
    with pytest.raises(ParameterError):
        intersect_surface_plane(sphere(1.0), [0, 0, 0], [0, 0, 1], tol=5.0)


@pytest.mark.parametrize("sag", [1e-3, 1e-5])
def test_densify_bounds_the_chord_sag(sag: float) -> None:
    # On a sphere section (a circle of radius rho) the sag of a chord is rho minus the
    # distance of its midpoint from the centre: an independent measure.
    from cgdsl.kernel.intersection.surfaces import densify

    s, z = sphere(1.0), 0.4
    o, n = np.array([0, 0, z]), np.array([0.0, 0.0, 1.0])
    res = densify(intersect_surface_plane(s, o, n, tol=1e-10), s, None, sag, 1e-10, plane=(o, n))
    c = res.curves[0]
    assert c.closed
    p = c.points
    mid = 0.5 * (p + np.roll(p, -1, axis=0))
    rho = np.sqrt(1 - z * z)
    chord_sag = rho - np.linalg.norm(mid[:, :2], axis=1)
    assert chord_sag.max() <= sag * 1.0001
    assert np.abs(np.linalg.norm(p[:, :2], axis=1) - rho).max() <= 1e-10
    # surface/surface curves too (cylinder pair: the points stay on both surfaces)
    a, b = cylinder(1.0, -2, 2, "z"), cylinder(0.7, -2, 2, "x")
    dense = densify(intersect_surfaces(a, b, tol=1e-8), a, b, sag, 1e-8)
    for cv in dense.curves:
        assert on_both(a, b, cv) <= 1e-8
