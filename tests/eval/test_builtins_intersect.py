"""Intersection builtins evaluated from script source: curves, surfaces, sections,
subdivision surfaces, interference and distance of solids, errors at the call."""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.errors import CgdslError
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.kernel.bspline import BSplineCurve, BSplineSurface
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
        "cut = section(s, plane(normal=[0,0,1], offset=0.3), tol=1e-6);"
    )
    cut = n["cut"]
    assert len(cut) == 1 and cut[0].closed
    # every point lies in the plane and on the refined limit surface's hull
    p = cut[0].points
    assert np.allclose(p[:, 2], 0.3, atol=1e-6)
    assert 0.5 < np.abs(p[:, :2]).max() < 2.0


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
        'export(section(s, plane(normal=[1,0,0], offset=0.3), tol=1e-6), "c.json");'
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
