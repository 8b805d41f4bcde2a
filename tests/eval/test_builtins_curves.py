"""Language builtins of the curves area (cut, chaikin, bspline_subdivide, cut_limit_points,
cut_bound), evaluated from script source: results against the kernel and independent
references (scipy B-splines, regular polygons), errors and warnings at the call's span,
and the results in extrusions, booleans and exports."""

from __future__ import annotations

import ezdxf
import numpy as np
import pytest
from scipy.interpolate import BSpline

from cgdsl.errors import CgdslError
from cgdsl.eval.build import write_exports
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.kernel.bspline.splines import BSplineCurve
from cgdsl.kernel.curves.corner_cutting import corner_cut
from cgdsl.kernel.curves.knot_curves import knot_curve, subdivide_knot_curve
from cgdsl.model import Polygon, Solid

PTS = [[0.0, 0.0], [4.0, 0.5], [5.0, 3.0], [2.0, 4.5], [-1.0, 2.5]]
HEAD = "pts = [[0, 0], [4, 0.5], [5, 3], [2, 4.5], [-1, 2.5]];\npoly = polygon(pts);\n"


def names(src: str) -> dict:
    return evaluate_source(HEAD + src).names


def test_cut_matches_the_kernel_for_every_parameter_form():
    n = names(
        "a = cut(poly, lam=0.2, mu=0.3, levels=3);"
        "b = cut(poly, lam=[0.2, 0.25, 0.3], mu=0.25, levels=3);"
        "c = cut(poly, lam=(k, i) -> 0.2 + 0.01 * k + 0.02 * (i % 3), mu=0.25, levels=3);"
        "d = cut(pts, lam=[[0.2, 0.25, 0.3, 0.2, 0.25]], levels=2, closed=false);"
    )
    p = np.array(PTS)
    np.testing.assert_array_equal(
        n["a"].points, corner_cut(p, closed=True, lam=0.2, mu=0.3, levels=3)
    )
    np.testing.assert_array_equal(
        n["b"].points, corner_cut(p, closed=True, lam=[0.2, 0.25, 0.3], mu=0.25, levels=3)
    )
    ref = corner_cut(
        p, closed=True, lam=lambda k, i: 0.2 + 0.01 * k + 0.02 * (i % 3), mu=0.25, levels=3
    )
    np.testing.assert_allclose(n["c"].points, ref, atol=1e-15)
    arr = np.array([0.2, 0.25, 0.3, 0.2, 0.25])
    np.testing.assert_array_equal(n["d"].points, corner_cut(p, closed=False, lam=arr, levels=2))
    assert n["d"].closed is False and isinstance(n["a"], Polygon)
    longest = max(np.linalg.norm(np.diff(np.r_[p, p[:1]], axis=0), axis=1))
    m = max(0.2 + 0.3, 1 - 0.2 - 0.3)
    assert n["a"].error_bound == pytest.approx(m**4 * longest / (1 - m))  # (18.2.11), k = 3


def test_chaikin_result_is_exactly_the_uniform_quadratic_bspline():
    n = names("c = chaikin(poly, levels=5); t = chaikin(poly, tol=1e-3);")
    c = n["c"]
    assert isinstance(c.exact, BSplineCurve) and c.exact.degree == 2
    # independent: periodic uniform quadratic B-spline of the same polygon
    p = np.array(PTS)
    ref = BSpline(np.arange(len(p) + 5, dtype=float), np.r_[p, p[:2]], 2)
    ts = np.linspace(2, 2 + len(p), 400, endpoint=False)
    # ref's piece with middle control P_0 is [n + 1, n + 2]; ours starts with it at 0
    ours = c.exact.evaluate((ts - 1) % len(p))
    assert np.abs(ours - ref(ts)).max() < 1e-12
    # the polygon is within its error bound of the curve (dense samples of the curve)
    dense = ref(np.linspace(2, 2 + len(p), 20000))
    q = c.points
    d = np.min(np.linalg.norm(q[:, None, :] - dense[None, ::10, :], axis=2), axis=1)
    assert d.max() <= c.error_bound + 1e-3
    assert n["t"].error_bound <= 1e-3


def test_square_to_circle_schedule_from_script():
    n = names(
        "s = cut(polygon([[1, 1], [-1, 1], [-1, -1], [1, -1]]), "
        'schedule="square_to_circle", levels=6);'
    )
    q = n["s"].points
    assert len(q) == 2**8
    r = np.linalg.norm(q, axis=1)
    assert r.max() - r.min() < 1e-13
    assert n["s"].error_bound >= r.max() - 1.0  # the limit is the unit circle


def test_bspline_subdivide_with_knots_and_a_corner():
    n = names("b = bspline_subdivide(poly, degree=3, knots=[1, 2, 0, 0, 1], levels=4);")
    b = n["b"]
    p = np.array(PTS)
    ref = subdivide_knot_curve(knot_curve(p, degree=3, closed=True, intervals=[1, 2, 0, 0, 1]), 4)
    # the script result is the kernel polygon without its repeated vertices
    kept = ref.points[np.r_[True, np.linalg.norm(np.diff(ref.points, axis=0), axis=1) > 1e-12]]
    np.testing.assert_allclose(b.points, kept, atol=1e-15)
    assert np.min(np.linalg.norm(b.points - p[3], axis=1)) < 1e-14  # through the corner
    assert isinstance(b.exact, BSplineCurve) and b.exact.degree == 3
    assert b.error_bound > 0


def test_exact_member_from_script():
    n = names(
        "b = bspline_subdivide(poly, degree=3, knots=[1, 2, 0, 0, 1], levels=2);"
        "d = b.exact.degree; dom = b.exact.domain; at = b.exact.evaluate(3);"
        "none = cut(poly, lam=0.2, mu=0.3, levels=1).exact;"
    )
    assert n["d"] == 3 and tuple(n["dom"]) == (0.0, 4.0) and n["none"] is None
    # the knot between the two zero intervals (t = 1 + 2 + 0 = 3) is the vertex P_3
    np.testing.assert_allclose(np.array(n["at"]), PTS[3], atol=1e-14)


def test_rational_circle_from_script():
    n = names(
        "s = sqrt(0.5);"
        "c = bspline_subdivide([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1],"
        " [1, -1]], degree=2, knots=[0, 1, 0, 1, 0, 1, 0, 1],"
        " weights=[1, s, 1, s, 1, s, 1, s], tol=1e-3);"
        "r = [for (t = [0 : 0.05 : 4]) norm(c.exact.evaluate(t))];"
    )
    assert np.abs(np.array(n["r"]) - 1).max() < 1e-12  # an exact circle
    c = n["c"]
    assert c.error_bound <= 1e-3
    assert np.abs(np.linalg.norm(c.points, axis=1) - 1).max() <= c.error_bound


def test_limit_points_and_bound_from_script():
    n = names("l = cut_limit_points(poly, lam=0.2, mu=0.3); e = cut_bound(poly, 0.2, 0.3, 4);")
    p = np.array(PTS)
    np.testing.assert_allclose(np.array(n["l"]), 0.4 * p + 0.6 * np.roll(p, -1, axis=0), atol=1e-15)
    longest = max(np.linalg.norm(np.diff(np.r_[p, p[:1]], axis=0), axis=1))
    assert n["e"] == pytest.approx(0.5**5 * longest / 0.5)


def _error(src: str) -> CgdslError:
    with pytest.raises(CgdslError) as info:
        evaluate_source(HEAD + src)
    return info.value


def test_parameter_errors_reach_the_call_position():
    err = _error("\n  x = cut(poly, lam=0.5, mu=0.6, levels=2);")
    assert "level 1, edge 0: mu_0 + lam_1 = 0.6 + 0.5 >= 1" in err.message
    assert err.span is not None and err.span.line == 4 and err.span.column == 7
    err = _error("x = cut(poly, lam=(k, i) -> k == 2 && i == 3 ? 0 : 0.25, levels=3);")
    assert "level 2, vertex 3: lam_3 = 0 must be > 0" in err.message
    err = _error('x = cut(poly, lam=(k, i) -> "a", levels=1);')
    assert "must return a number" in err.message and "(k, i) = (1, 0)" in err.message
    err = _error("x = cut(poly, lam=(k, i) -> 1 / 0, levels=1);")
    assert err.span is not None
    err = _error("x = cut(poly, lam=(k, i) -> 0.25, tol=0.01);")
    assert "contraction" in err.message
    err = _error("x = cut(poly, levels=80);")
    assert "budget" in err.message
    err = _error('x = cut(poly, schedule="circle");')
    assert "unknown schedule" in err.message
    err = _error("x = bspline_subdivide(poly, degree=3, knots=[1, 1]);")
    assert "needs 5 knot intervals" in err.message
    err = _error("x = cut([[0, 0], [1, 0]], levels=1);")
    assert "closed polygon needs at least 3" in err.message


def test_warnings_at_the_call():
    r = evaluate_source(
        HEAD + "x = cut(poly, lam=0.34, mu=0.34, levels=1);\n"
        "y = cut(poly, lam=1/3, mu=1/3, levels=1);"
    )
    msgs = [(w.message, w.span.line) for w in r.warnings]
    assert len(msgs) == 1 and "G1 region" in msgs[0][0] and msgs[0][1] == 3
    r = evaluate_source(HEAD + "x = cut(poly, lam=(k, i) -> 0.25, levels=2);")
    assert any("no guaranteed error bound" in w.message for w in r.warnings)
    assert r.names["x"].error_bound is None


def test_results_work_as_polygons(tmp_path):
    src = HEAD + (
        "c = chaikin(poly, levels=4);\n"
        "b = bspline_subdivide(poly, degree=3, knots=[1, 1, 0, 0, 1], tol=0.01);\n"
        "plate = linear_extrude(c, height=2);\n"
        "ring = rotate_extrude(translate([10, 0]) cut(poly, lam=0.2, mu=0.3, levels=3), fn=24);\n"
        "holed = linear_extrude(b, height=3) - translate([2, 2, -1]) cylinder(h=5, r=0.5);\n"
        'export(c, "c.svg"); export(c, "c.dxf"); export(b, "b.step"); export(b, "b.dxf");\n'
        'export(holed, "holed.stl");\n'
        'w = cut(poly, lam=0.2, mu=0.3, levels=3); export(w, "w.step");\n'
        "s3 = chaikin([[0, 0, 0], [4, 0, 1], [4, 3, 2], [0, 3, 0]], levels=3, closed=false);\n"
        'export(s3, "s3.step");\n'
    )
    r = evaluate_source(src)
    for name in ("plate", "ring", "holed"):
        s = r.names[name]
        assert isinstance(s, Solid) and s.closed
    reports = {rep["name"]: rep for rep in write_exports(r, tmp_path)}
    assert reports["w.step"].get("polylines") == 1  # not a B-spline: written as a polyline
    assert "B_SPLINE_CURVE" in (tmp_path / "s3.step").read_text()  # open 3D Chaikin: exact
    doc = ezdxf.readfile(tmp_path / "b.dxf")
    assert len(doc.modelspace().query("SPLINE")) == 1  # the exact curve, not a polyline
    assert "B_SPLINE_CURVE" in (tmp_path / "b.step").read_text()
    _check_svg_of_chaikin(tmp_path / "c.svg")
    _check_dxf_spline_of_chaikin(tmp_path / "c.dxf")


def _check_svg_of_chaikin(path) -> None:
    import xml.etree.ElementTree as ET

    # one closed path through the 5 * 2^4 = 80 corners of level 4 (Chaikin: lam = mu = 1/4)
    want = corner_cut(np.array(PTS), closed=True, lam=0.25, mu=0.25, levels=4)
    root = ET.parse(path).getroot()
    paths = list(root.iter("{http://www.w3.org/2000/svg}path"))
    assert len(paths) == 1
    d = paths[0].get("d")
    assert d.startswith("M ") and d.endswith(" Z")
    xy = np.array([[float(v) for v in seg.split()] for seg in d[2:-2].split(" L ")])
    assert xy.shape == (80, 2)
    # SVG's y runs down and the drawing is shifted into the viewBox: compare offsets from
    # the first point with y flipped (coordinates are written with 6 decimals)
    got = (xy - xy[0]) * [1, -1]
    assert np.abs(got - (want - want[0])).max() < 2e-6
    w, h = (float(root.get(k).removesuffix("mm")) for k in ("width", "height"))
    assert np.all(xy >= 0) and np.all(xy[:, 0] <= w) and np.all(xy[:, 1] <= h)


def _check_dxf_spline_of_chaikin(path) -> None:
    # read back with ezdxf: a SPLINE whose degree, knots and control points, evaluated by
    # scipy, trace the periodic uniform quadratic B-spline of the same control polygon
    doc = ezdxf.readfile(path)
    [spline] = doc.modelspace().query("SPLINE")
    assert len(doc.modelspace().query("LWPOLYLINE")) == 0
    degree = spline.dxf.degree
    knots = np.array(spline.knots, dtype=float)
    ctrl = np.array(spline.control_points, dtype=float)
    assert degree == 2 and np.allclose(ctrl[:, 2], 0)
    assert len(spline.weights) == 0 or np.allclose(spline.weights, 1)
    from_dxf = BSpline(knots, ctrl[:, :2], degree)
    p = np.array(PTS)
    n = len(p)
    ref = BSpline(np.arange(n + 5, dtype=float), np.r_[p, p[:2]], 2)  # valid on [2, n + 2]
    a, b = knots[degree], knots[-degree - 1]
    assert (a, b) == (0.0, float(n))  # one knot interval per control-polygon edge
    s = np.linspace(a, b, 2001)[:-1]
    # the DXF spline starts at the piece that ref runs on [n + 1, n + 2] (see above)
    ts = np.where(s + 1 >= 2, s + 1, s + 1 + n)
    assert np.abs(from_dxf(s) - ref(ts)).max() < 1e-12
