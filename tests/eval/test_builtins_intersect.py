"""Intersection builtins evaluated from script source: curves, surfaces, sections,
subdivision surfaces, interference and distance of solids, errors at the call."""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.errors import CgdslError
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.kernel.bspline.splines import BSplineCurve, BSplineSurface
from cgdsl.model import Polygon


def names(src: str) -> dict:
    return evaluate_source(src).names


def test_bspline_curves_cross_at_known_points() -> None:
    # a curve and its mirror image cross on the axis of symmetry at x = 0, 2, 4
    n = names(
        "c1 = bspline([[0,0],[1,2],[2,-2],[3,2],[4,0]]);"
        "c2 = bspline([[0,0],[1,-2],[2,2],[3,-2],[4,0]]);"
        "r = intersect(c1, c2, tol=1e-9); k = r.count; p = r.points;"
    )
    assert isinstance(n["c1"], BSplineCurve) and n["c1"].degree == 3
    assert n["k"] == 3
    assert np.allclose(np.array(n["p"], float), [[0, 0], [2, 0], [4, 0]], atol=1e-9)


def test_bezier_builds_curves_and_surfaces() -> None:
    n = names(
        "c = bezier([[0,0,0],[1,1,0],[2,0,0]]);"
        "s = bezier([[[0,0,0],[0,1,0]],[[1,0,0],[1,1,1]]], weights=[[1,2],[1,1]]);"
    )
    assert isinstance(n["c"], BSplineCurve) and n["c"].degree == 2
    assert isinstance(n["s"], BSplineSurface) and n["s"].rational


def test_section_of_bump_is_one_loop_in_plane_frame() -> None:
    src = (
        "net = [for (i=[0:6]) [for (j=[0:6]) [i/6, j/6, 0.3*exp(-((i-3)*(i-3)+(j-3)*(j-3))/3)]]];"
        "s = bspline_surface(net, degree=3);"
        'cut = section(s, plane(normal=[0,0,1], offset=0.12), tol=1e-8, frame="plane");'
        "cut3 = intersect(s, plane(normal=[0,0,1], offset=0.12), tol=1e-8);"
        'assert(len(cut) == 1 && cut[0].closed, "one closed loop");'
    )
    n = names(src)
    loop, loop3 = n["cut"][0], n["cut3"][0]
    assert isinstance(loop, Polygon) and loop.points.shape[1] == 2
    assert np.allclose(loop3.points[:, 2], 0.12, atol=1e-8)
    assert np.allclose(loop.points, loop3.points[:, :2], atol=1e-12)
    assert loop.error_bound == pytest.approx(1e-8)


def test_sections_of_a_catmull_clark_surface() -> None:
    n = names(
        "cage = box_cage(size=[4, 4, 4], divisions=[2, 2, 2]);"
        "s = catmull_clark(cage, levels=2);"
        "cut = section(s, plane(normal=[0,0,1], offset=0.3), tol=1e-3);"
    )
    cut = n["cut"]
    assert len(cut) == 1 and cut[0].closed
    # every point lies in the plane and on the refined limit surface's hull (tol 1e-3: the
    # fit near the corners reaches 1.4e-4 at best, a smaller tol costs two full fits)
    p = cut[0].points
    assert np.allclose(p[:, 2], 0.3, atol=1e-3)
    assert 0.5 < np.abs(p[:, :2]).max() < 2.0


def _occ_projector():
    import importlib.util
    from pathlib import Path

    here = Path(__file__).parents[1] / "kernel" / "isect_shapes.py"
    spec = importlib.util.spec_from_file_location("isect_shapes_for_eval", here)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.occ_surface


def test_catmull_clark_section_near_a_corner_meets_the_callers_tol() -> None:
    # The cube cage's 6 faces are all irregular: the section near a corner runs over
    # patches fitted at the caller's tol (they were fitted at the export default, 1e-3 of
    # the size: 4.8e-3 here, so the bound was tol + 4.8e-3). True limit: the exact bicubic
    # patches of a level-5 refinement, whose irregular faces lie within 0.07 of the
    # corners while the section stays 0.14 away; distances by OCCT point projection.
    pytest.importorskip("OCP.GeomAPI")
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from cgdsl.kernel.patches import exact as exact_patches
    from cgdsl.kernel.subdivision.limit import limit_positions
    from cgdsl.kernel.subdivision.refine import refine_levels, subdivide_points

    cage_src = "cage = box_cage(size=[4, 4, 4], divisions=[1, 1, 1]); s = catmull_clark(cage);"
    cage = names(cage_src)["s"].cage
    corner = limit_positions(cage.topology, cage.vertices).sum(axis=1).max() / np.sqrt(3)
    steps = refine_levels(cage.topology, "catmull-clark", 5)
    ref = exact_patches.catmull_clark_patches(steps[-1].topology,
                                              subdivide_points(steps, cage.vertices))
    occ_surface = _occ_projector()
    refs = [
        occ_surface(BSplineSurface(*p.degree, p.knots_u, p.knots_v, p.poles)) for p in ref.patches
    ]

    def true_distance(pts):
        return max(
            min(GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, q)), r).LowerDistance() for r in refs)
            for q in pts
        )

    for tol in (1e-3, 1e-6):
        res = evaluate_source(
            cage_src + f"cut = section(s, plane(normal=[1,1,1], offset={corner - 0.1}), tol={tol});"
        )
        (cut,) = res.names["cut"]
        (warning,) = [w.message for w in res.warnings]
        dev = cut.error_bound - tol  # the fitted patches' measured deviation
        if tol == 1e-3:
            assert f"within {dev:.3g} of the limit surface (tol 0.001)" in warning
            assert dev <= tol  # fitted at the caller's tol, not the export default
        else:
            # out of the fit's budget: the best fit is used and the warning says how far
            assert "reach only" in warning and "not tol 1e-06" in warning
            assert f"{dev:.3g}" in warning and dev < 1e-3
        assert true_distance(cut.points[::4]) <= cut.error_bound


def test_interferes_and_min_distance_of_solids() -> None:
    n = names(
        "a = cube(10); b = translate([15, 0, 0]) cube(10); c = translate([5, 5, 5]) cube(10);"
        "ab = interferes(a, b); ac = interferes(a, c); d = min_distance(a, b);"
        "dc = min_distance(a, c);"
        'assert(!interferes(a, b), "parts apart"); assert(min_distance(a, b) >= 4.9, "gap");'
    )
    assert n["ab"] is False and n["ac"] is True
    assert n["d"] == pytest.approx(5.0, abs=1e-6)
    assert n["dc"] == 0.0


@pytest.mark.parametrize(
    "src, needle",
    [
        (
            "a = bspline([[0,0],[1,1]], degree=1); b = bspline([[0,1],[1,0]], degree=1);"
            "x = intersect(a, b, tol=0);",
            "tol",
        ),
        ("x = bspline([[0,0],[1,1]], degree=3);", "degree"),
        ("x = bspline([[0,0],[1,1],[2,0]], degree=2, knots=[0,0,1,1]);", "knots"),
        ("x = bspline([[0,0],[1,1],[2,0]], degree=2, weights=[1,0,1]);", "weights"),
        ("x = plane(normal=[0,0,0]);", "normal"),
        ("x = intersect(cube(1), cube(2));", "cannot intersect"),
        ("x = section(cube(1), plane());", "surface"),
        (
            "x = intersect(bezier([[[0,0,0],[0,1,0]],[[1,0,0],[1,1,1]]]), "
            'bezier([[[0,0,1],[0,1,0]],[[1,0,0],[1,1,0]]]), method="nope");',
            "method",
        ),
    ],
)
def test_errors_name_the_problem(src: str, needle: str) -> None:
    with pytest.raises(CgdslError) as info:
        evaluate_source(src)
    assert needle in str(info.value.message) + str(info.value.hint or "")
    assert info.value.span is not None


def test_cut_curves_intersect_through_their_exact_bspline_or_polyline() -> None:
    n = names(
        "sq = polygon([[-1,-1],[1,-1],[1,1],[-1,1]]);"
        "c = chaikin(sq, levels=3);"
        "line = bspline([[-2,0.1],[2,0.1]], degree=1);"
        "r = intersect(c, line, tol=1e-9);"
        "g = cut(sq, lam=0.1, mu=0.2, levels=6);"
        "r2 = intersect(g, line, tol=1e-9);"
    )
    exact = n["c"].exact
    assert isinstance(exact, BSplineCurve)  # Chaikin = uniform quadratic B-spline
    pts = np.array(n["r"]["points"], float)
    assert len(pts) == 2 and np.allclose(pts[:, 1], 0.1, atol=1e-9)
    # the points lie on the exact limit curve, not merely on the refined polygon
    params = np.array(n["r"]["params"], float)[:, 0]
    assert np.allclose(exact.evaluate(params), pts, atol=1e-9)
    # a general cut curve goes as its polygon, with its error bound (18.2.11) added to the
    # tolerance: both true crossings of the polygon are found, and every reported point is
    # within tol + bound of the line
    pts2 = np.array(n["r2"]["points"], float)
    bound = n["g"].error_bound
    assert n["r2"]["count"] >= 2
    assert np.all(np.abs(pts2[:, 1] - 0.1) <= 1e-9 + bound)
    assert np.sum(np.abs(pts2[:, 1] - 0.1) <= 1e-9) == 2


def test_tangent_points_of_a_sphere_on_a_plane() -> None:
    n = names(
        # z = -(x^2 + y^2) on [-1, 1]^2 as a biquadratic Bezier patch (x^2 has Bernstein
        # coefficients 1, -1, 1)
        "cf = [1, -1, 1];"
        "ball = bezier([for (i=[0:2]) [for (j=[0:2]) [i - 1, j - 1, -(cf[i] + cf[j])]]]);"
        "t = tangent_points(ball, plane(normal=[0,0,1], offset=0), tol=1e-9);"
        "c = section(ball, plane(normal=[0,0,1], offset=0), tol=1e-9);"
    )
    # the paraboloid touches z = 0 at its apex only: one point, no curve
    assert len(n["t"]) == 1 and len(n["c"]) == 0
    assert np.allclose(n["t"][0], [0, 0, 0], atol=1e-6)


def test_section_sag_option_adds_points() -> None:
    src = (
        "net = [for (i=[0:6]) [for (j=[0:6]) [i/6, j/6, 0.3*exp(-((i-3)*(i-3)+(j-3)*(j-3))/3)]]];"
        "s = bspline_surface(net, degree=3);"
        "coarse = section(s, plane(offset=0.12), tol=1e-8);"
        "fine = section(s, plane(offset=0.12), tol=1e-8, sag=1e-5);"
    )
    n = names(src)
    assert len(n["fine"][0].points) > len(n["coarse"][0].points)
    assert np.allclose(n["fine"][0].points[:, 2], 0.12, atol=1e-8)


def test_coincident_surfaces_warn_of_an_overlap_instead_of_returning_nothing():
    from cgdsl.eval.evaluator import evaluate_source

    src = (
        "poles = [for (i = [0 : 4]) [for (j = [0 : 4]) "
        "[i * 10, j * 10, (i > 0 && i < 4 && j > 0 && j < 4) ? 12 : 0]]];\n"
        "cap = bspline_surface(poles, degree = 3);\n"
        "r = intersect(cap, cap);\n"
    )
    res = evaluate_source(src, "ov.cg")
    assert res.names["r"] == ()
    assert any("coincide" in w.message for w in res.warnings)


def _scipy_surface(poles: np.ndarray, ku, kv, degree: int = 3):
    """Evaluator of a polynomial tensor B-spline through scipy (independent of the kernel)."""
    from scipy.interpolate import BSpline

    ku, kv = np.asarray(ku, float), np.asarray(kv, float)

    def ev(uv: np.ndarray) -> np.ndarray:
        bu = BSpline.design_matrix(np.clip(uv[:, 0], ku[0], ku[-1]), ku, degree).toarray()
        bv = BSpline.design_matrix(np.clip(uv[:, 1], kv[0], kv[-1]), kv, degree).toarray()
        return np.einsum("ki,kj,ijd->kd", bu, bv, poles)

    return ev


def test_json_export_carries_params_on_both_surfaces(tmp_path) -> None:
    import json

    from cgdsl.eval.build import write_exports

    knots = [0, 0, 0, 0, 0.4, 1, 1, 1, 1]
    src = (
        "ku = [0, 0, 0, 0, 0.4, 1, 1, 1, 1];"
        "a = bspline_surface([for (i=[0:4]) [for (j=[0:4]) [i/4, j/4, 0.2*sin(90*i)*cos(60*j)]]],"
        " degree=3, knots_u=ku, knots_v=ku);"
        "b = bspline_surface([for (i=[0:4]) [for (j=[0:4]) [i/4, j/4, 0.3*i/4 - 0.2*j/4 + 0.02]]],"
        " degree=3, knots_u=ku, knots_v=ku);"
        "r = intersect(a, b, tol=1e-8);"
        'export(r, "r.json");'
        'export(section(a, plane(normal=[0,0,1], offset=0.05), tol=1e-8), "s.json");'
    )
    res = evaluate_source(src)
    write_exports(res, tmp_path)
    g = np.linspace(0, 1, 5)
    u, v = np.meshgrid(g, g, indexing="ij")
    za = 0.2 * np.sin(np.radians(90 * u * 4)) * np.cos(np.radians(60 * v * 4))
    zb = 0.3 * u - 0.2 * v + 0.02
    ev_a = _scipy_surface(np.stack([u, v, za], -1), knots, knots)
    ev_b = _scipy_surface(np.stack([u, v, zb], -1), knots, knots)
    data = json.loads((tmp_path / "r.json").read_text())
    assert len(data) >= 1
    for curve in data:
        pts = np.array(curve["points"])
        p1, p2 = np.array(curve["params"]["surface1"]), np.array(curve["params"]["surface2"])
        assert p1.shape == p2.shape == (len(pts), 2)
        assert isinstance(curve["closed"], bool)
        assert np.linalg.norm(ev_a(p1) - pts, axis=1).max() <= 1e-8
        assert np.linalg.norm(ev_b(p2) - pts, axis=1).max() <= 1e-8
        assert "patch1" not in curve["params"]  # one patch each: no patch index
    sec = json.loads((tmp_path / "s.json").read_text())
    assert len(sec) >= 1
    for curve in sec:
        pts, p1 = np.array(curve["points"]), np.array(curve["params"]["surface1"])
        assert "surface2" not in curve["params"]  # a plane has no parameters
        assert np.linalg.norm(ev_a(p1) - pts, axis=1).max() <= 1e-8
        assert np.abs(pts[:, 2] - 0.05).max() <= 1e-8


def test_json_export_of_patchwise_surface_names_the_patch(tmp_path) -> None:
    import json

    from cgdsl.eval.build import write_exports

    src = (
        "cage = box_cage(size=[4, 4, 4], divisions=[2, 2, 2]);"
        "s = catmull_clark(cage, levels=2);"
        'export(section(s, plane(normal=[1,0,0], offset=0.3), tol=1e-3), "c.json");'
    )
    res = evaluate_source(src)
    write_exports(res, tmp_path)
    data = json.loads((tmp_path / "c.json").read_text())
    assert len(data) == 1 and data[0]["closed"]
    par = data[0]["params"]
    pts = np.array(data[0]["points"])
    assert len(par["patch1"]) == len(par["surface1"]) == len(pts)
    assert len(set(par["patch1"])) > 4  # the loop runs over many patches


def test_cut_curve_crossing_matches_the_exact_limit_within_the_bound() -> None:
    # lam = mu = 1/4 given per level is Chaikin, but as a list it is a general cut curve to
    # the builtins (no exact B-spline attached): intersect() goes through the refined
    # polygon with its (18.2.11) bound. The limit is known independently: the closed
    # uniform quadratic B-spline of the polygon, evaluated with scipy and solved for the
    # crossings with y = 0.1234 (a line through no polygon vertex).
    from scipy.interpolate import BSpline
    from scipy.optimize import brentq

    poly = np.array([[-1.3, -0.9], [1.1, -1.2], [1.4, 0.8], [0.2, 1.5], [-1.2, 1.1]])
    y0, levels = 0.1234, 7
    per_level = "[" + ",".join(["0.25"] * levels) + "]"
    n = names(
        f"p = polygon({poly.tolist()});"
        f"g = cut(p, lam={per_level}, mu={per_level}, levels={levels});"
        f"line = bspline([[-3,{y0}],[3,{y0}]], degree=1);"
        "r = intersect(g, line, tol=1e-9);"
    )
    g = n["g"]
    assert g.exact is None and g.error_bound is not None
    bound = g.error_bound
    assert bound < 0.02  # small against the curve (size ~ 2.5): the check below means something
    assert np.abs(np.asarray(g.points)[:, 1] - y0).min() > 1e-6  # no vertex on the line
    k = len(poly)
    limit = BSpline(np.arange(k + 5, dtype=float), np.vstack([poly, poly[:2]]), 2)
    ts = np.linspace(2, k + 2, 2001)
    ys = limit(ts)[:, 1] - y0
    roots = [
        brentq(lambda t: limit(t)[1] - y0, ts[i], ts[i + 1], xtol=1e-14)
        for i in np.flatnonzero(np.sign(ys[:-1]) != np.sign(ys[1:]))
    ]
    true = limit(np.array(roots))
    assert len(true) == 2
    pts = np.array(n["r"]["points"], float)
    assert n["r"]["count"] == 2
    d = np.linalg.norm(pts[:, None] - true[None], axis=2)
    assert d.min(axis=1).max() <= bound + 1e-9  # every reported crossing is near a true one
    assert d.min(axis=0).max() <= bound + 1e-9  # every true crossing is reported


def test_doo_sabin_torus_section_is_the_biquadratic_bspline_section() -> None:
    # A regular (all valence-4 quad) torus cage: its Doo-Sabin limit is exactly the
    # periodic uniform biquadratic B-spline of the cage vertices. scipy evaluates that
    # B-spline independently: every section point lies on it, and the true section
    # (solved with brentq on scipy's surface) lies on our polylines.
    from scipy.interpolate import BSpline
    from scipy.optimize import brentq, least_squares

    nu, nv, R, r, z0 = 12, 6, 3.0, 1.0, 0.3
    src = (
        f"pts = [for (i=[0:{nu - 1}]) for (j=[0:{nv - 1}]) let (a = 360*i/{nu}, b = 360*j/{nv})"
        f" [({R} + {r}*cos(b))*cos(a), ({R} + {r}*cos(b))*sin(a), {r}*sin(b)]];"
        f"faces = [for (i=[0:{nu - 1}]) for (j=[0:{nv - 1}])"
        f" [i*{nv} + j, ((i+1)%{nu})*{nv} + j, ((i+1)%{nu})*{nv} + (j+1)%{nv},"
        f" i*{nv} + (j+1)%{nv}]];"
        "s = doo_sabin(cage(pts, faces), levels=2);"
        f"cut = section(s, plane(normal=[0,0,1], offset={z0}), tol=1e-9, sag=1e-6);"
    )
    res = evaluate_source(src)
    assert not [w for w in res.warnings if "LEFT OUT" in w.message or "fitted" in w.message]
    cut = res.names["cut"]
    a = 2 * np.pi * np.arange(nu) / nu
    b = 2 * np.pi * np.arange(nv) / nv
    net = np.stack(
        [
            (R + r * np.cos(b))[None] * np.cos(a)[:, None],
            (R + r * np.cos(b))[None] * np.sin(a)[:, None],
            np.broadcast_to(r * np.sin(b)[None], (nu, nv)),
        ],
        axis=-1,
    )
    ext = np.concatenate([net, net[:2]], axis=0)
    ext = np.concatenate([ext, ext[:, :2]], axis=1)  # periodic: two wrapped rows/columns
    ku, kv = np.arange(nu + 5, dtype=float), np.arange(nv + 5, dtype=float)

    def surf(u, v):  # periodic in both parameters (domain [2, n + 2))
        u = 2 + (np.atleast_1d(np.asarray(u, float)) - 2) % nu
        v = 2 + (np.atleast_1d(np.asarray(v, float)) - 2) % nv
        bu = BSpline.design_matrix(u, ku, 2).toarray()
        bv = BSpline.design_matrix(v, kv, 2).toarray()
        return np.einsum("ki,kj,ijd->kd", bu, bv, ext)

    # every section point is on scipy's surface (closest point by least squares)
    gu, gv = np.meshgrid(np.linspace(2, nu + 2, 241)[:-1], np.linspace(2, nv + 2, 121)[:-1])
    grid = surf(gu.ravel(), gv.ravel())
    assert len(cut) == 2 and all(c.closed for c in cut)  # the outer and the inner loop
    pts = np.vstack([c.points for c in cut])
    assert np.abs(pts[:, 2] - z0).max() <= 1e-9
    for q in pts[::7]:
        k = np.argmin(np.linalg.norm(grid - q, axis=1))
        sol = least_squares(
            lambda x, q=q: surf(x[0], x[1])[0] - q,
            [gu.ravel()[k], gv.ravel()[k]],
            xtol=1e-15, ftol=1e-15, gtol=1e-15,
        )
        assert np.linalg.norm(sol.fun) <= 1e-8
    # the true section points (z(u, v) = z0 solved in v for each u) are on our polylines
    true = []
    for u in np.linspace(2, nu + 2, 37)[:-1]:
        vs = np.linspace(2, nv + 2 - 1e-9, 400)
        zs = surf(np.full_like(vs, u), vs)[:, 2] - z0
        for i in np.flatnonzero(np.sign(zs[:-1]) != np.sign(zs[1:])):
            v = brentq(lambda t, u=u: surf(u, t)[0, 2] - z0, vs[i], vs[i + 1], xtol=1e-14)
            true.append(surf(u, v)[0])
    true = np.array(true)
    assert len(true) == 2 * 36

    def to_polyline(x, poly):
        p = np.vstack([poly, poly[:1]])
        s0, ab = p[:-1], p[1:] - p[:-1]
        t = np.clip(np.einsum("ksd,sd->ks", x[:, None] - s0[None], ab) / (ab * ab).sum(1), 0, 1)
        return np.linalg.norm(x[:, None] - s0[None] - t[..., None] * ab[None], axis=2).min(1)

    d = np.min([to_polyline(true, c.points) for c in cut], axis=0)
    assert d.max() <= 1e-6 + 1e-8  # the sag bound plus the point tolerance


def test_doo_sabin_section_keeps_the_irregular_regions() -> None:
    # The box cage's corners are extraordinary: their Doo-Sabin regions are fitted at the
    # caller's tol instead of being dropped. True limit: the exact biquadratic patches
    # of a level-4 Doo-Sabin refinement (OCCT projection).
    pytest.importorskip("OCP.GeomAPI")
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from cgdsl.kernel.patches import doo_sabin as doo_sabin_patches
    from cgdsl.kernel.subdivision.refine import refine_levels, subdivide_points

    src = "cage = box_cage(size=[4, 4, 4], divisions=[2, 2, 2]); s = doo_sabin(cage, levels=2);"
    res = evaluate_source(src + "cut = section(s, plane(normal=[1,1,1], offset=2.3), tol=1e-3);")
    assert not [w for w in res.warnings if "LEFT OUT" in w.message]
    (warning,) = [w.message for w in res.warnings]
    assert "Doo-Sabin patches next to extraordinary points use fitted patches" in warning
    (cut,) = res.names["cut"]
    assert cut.closed and cut.error_bound <= 2e-3  # tol + a fit within tol
    cage = res.names["s"].cage
    steps = refine_levels(cage.topology, "doo-sabin", 4)
    ref = doo_sabin_patches.doo_sabin_patches(steps[-1].topology,
                                              subdivide_points(steps, cage.vertices))
    occ_surface = _occ_projector()
    refs = [
        occ_surface(BSplineSurface(*p.degree, p.knots_u, p.knots_v, p.poles)) for p in ref.patches
    ]
    worst = max(
        min(GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, q)), r).LowerDistance() for r in refs)
        for q in cut.points[::5]
    )
    assert worst <= cut.error_bound


def test_open_doo_sabin_cage_warns_that_irregular_regions_are_missing() -> None:
    src = (
        "g = grid_cage([for (i=[0:5]) [for (j=[0:5]) [i, j, 0.1*i*j]]]);"
        "s = doo_sabin(g, levels=2);"
        "cut = section(s, plane(normal=[1,0,0], offset=2.2), tol=1e-6);"
    )
    res = evaluate_source(src)
    assert any("LEFT OUT" in w.message and "missing" in w.message for w in res.warnings)
