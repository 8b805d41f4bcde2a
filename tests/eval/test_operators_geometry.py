"""Boolean operators on surfaces: `shell - cylinder(...)` without an explicit solid()."""

from pathlib import Path

import numpy as np
import trimesh

import cgdsl
from cgdsl.model import Solid


def _volume(s: Solid) -> float:
    return float(trimesh.Trimesh(s.vertices, s.triangles, process=False).volume)


def test_surface_minus_cylinder_is_a_closed_solid(tmp_path: Path):
    src = tmp_path / "op.cg"
    src.write_text(
        "cage = box_cage(size=[20, 20, 20], divisions=[2, 2, 2]);\n"
        "shell = catmull_clark(cage, levels=3);\n"
        "hole = cylinder(r=3, h=40, center=true);\n"
        "part = shell - hole;\n"
        "both = shell & hole;\n"
        "whole = solid(shell);\n"
        "export(part, \"part.stl\");\n"
    )
    res = cgdsl.run(src)
    names = res.names
    exports = {e.name: e.value for e in res.exports}
    part = exports["part.stl"]
    assert isinstance(part, Solid) and part.closed
    mesh = trimesh.Trimesh(part.vertices, part.triangles, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    v_whole = _volume(names["whole"])
    v_both = _volume(names["both"])
    # Inclusion-exclusion on volumes: |A - B| = |A| - |A & B|.
    assert np.isclose(_volume(part), v_whole - v_both, rtol=1e-6)
    # The removed core is at most the cylinder inside the cage's 20 mm extent.
    assert 0 < v_both < np.pi * 9 * 20


# ---------------------------------------------------------------------------- 2D booleans

SQ = "sq = polygon([[0, 0], [10, 0], [10, 10], [0, 10]]);\n"


def _eval(text: str):
    from cgdsl.eval.evaluator import evaluate_source

    return evaluate_source(SQ + text, "t.cg")


def _contours(value) -> list[np.ndarray]:
    from cgdsl.model import Polygon

    items = [value] if isinstance(value, Polygon) else list(value)
    assert all(isinstance(p, Polygon) and p.closed and p.points.shape[1] == 2 for p in items)
    return [np.asarray(p.points, dtype=float) for p in items]


def _shoelace(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _area(value) -> float:
    # outlines counter-clockwise (> 0), holes clockwise (< 0): the signed sum is the area
    return sum(_shoelace(p) for p in _contours(value))


def test_2d_booleans_of_squares_have_the_exact_areas():
    n = _eval(
        "b = translate([5, 5]) sq;\n"
        "u = sq + b; d = sq - b; i = sq & b;\n"
        "fu = union(sq, b); fd = difference(sq, b); fi = intersection(sq, b);\n"
        "hole = sq - translate([2, 2]) scale(0.2) sq;\n"               # a 2 x 2 hole
        "two = difference(sq, translate([2, 2]) scale(0.2) sq, translate([6, 6]) scale(0.3) sq);\n"
        "again = hole - translate([6, 6]) scale(0.3) sq;\n"            # a list minus a polygon
        "none = sq & translate([20, 0]) sq;\n"
        "back = none + sq;\n"
    ).names
    # inclusion-exclusion on two 10 x 10 squares overlapping in a 5 x 5 one
    assert abs(_area(n["i"]) - 25) < 1e-9
    assert abs(_area(n["u"]) - (100 + 100 - 25)) < 1e-9
    assert abs(_area(n["d"]) - (100 - 25)) < 1e-9
    for op in "udi":
        assert abs(_area(n["f" + op]) - _area(n[op])) < 1e-9  # builtins route the same way
    # a square with a hole: two contours, the outline CCW and the hole CW
    c = _contours(n["hole"])
    assert len(c) == 2 and sorted(np.sign([_shoelace(p) for p in c])) == [-1, 1]
    assert abs(_area(n["hole"]) - (100 - 4)) < 1e-9
    assert abs(_area(n["two"]) - (100 - 4 - 9)) < 1e-9
    assert abs(_area(n["again"]) - (100 - 4 - 9)) < 1e-9
    assert n["none"] == () and abs(_area(n["back"]) - 100) < 1e-9


def test_chaikin_curve_minus_a_square_matches_its_exact_bspline():
    from scipy.interpolate import BSpline

    n = _eval("c = chaikin(sq, levels = 8);\nd = c - translate([5, 5]) sq;\n").names
    # the limit curve: the periodic uniform quadratic B-spline of the square (scipy),
    # its area by the shoelace formula on a dense evaluation
    p = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    curve = BSpline(np.arange(len(p) + 5, dtype=float), np.r_[p, p[:2]], 2)
    dense = curve(np.linspace(2, 2 + len(p), 200_001)[:-1])
    exact = abs(_shoelace(dense))
    # the curve is symmetric about x = 5 and y = 5: the square [5, 15]^2 takes a quarter
    want = 0.75 * exact
    # level 8 lies within error_bound of the curve: both convex, so the areas differ by at
    # most perimeter * bound + pi * bound^2
    bound = n["c"].error_bound
    perimeter = float(np.sum(np.linalg.norm(np.diff(np.r_[dense, dense[:1]], axis=0), axis=1)))
    tol = 0.75 * (perimeter * bound + np.pi * bound**2) + 1e-6
    assert 0 < bound < 1e-3
    assert abs(_area(n["d"]) - want) <= tol


def test_2d_boolean_results_extrude_and_export(tmp_path: Path):
    import math
    import xml.etree.ElementTree as ET

    import ezdxf

    from cgdsl.eval.build import write_exports

    r = _eval(
        "hole = sq - translate([2, 2]) scale(0.2) sq;\n"
        "plate = linear_extrude(hole, height = 2);\n"
        "ring = rotate_extrude(translate([20, 0]) hole, fn = 720);\n"
        'export(hole, "hole.svg"); export(hole, "hole.dxf"); export(plate, "plate.stl");\n'
    )
    assert abs(_volume(r.names["plate"]) - 2 * 96) < 1e-9
    # Pappus: area 96 with its centroid at x = 20 + (100 * 5 - 4 * 3) / 96
    xc = 20 + (100 * 5 - 4 * 3) / 96
    assert math.isclose(_volume(r.names["ring"]), 2 * math.pi * xc * 96, rel_tol=1e-4)
    write_exports(r, tmp_path)
    paths = ET.parse(tmp_path / "hole.svg").getroot().iter("{http://www.w3.org/2000/svg}path")
    ds = [p.get("d") for p in paths]
    assert len(ds) == 2 and all(d.startswith("M ") and d.endswith(" Z") for d in ds)
    assert sorted(d.count(" L ") + 1 for d in ds) == [4, 4]
    polys = list(ezdxf.readfile(tmp_path / "hole.dxf").modelspace().query("LWPOLYLINE"))
    assert len(polys) == 2 and all(p.closed for p in polys)
    areas = sorted(abs(_shoelace(np.array([v[:2] for v in p.get_points()]))) for p in polys)
    assert np.allclose(areas, [4, 100])


def test_2d_booleans_refuse_open_and_3d_polygons_at_the_operator():
    import pytest

    from cgdsl.errors import GeometryError

    cases = [
        ("a = sq - polygon([[0, 0], [1, 0], [1, 1]], closed = false);", "operand 2",
         "closed polygon (it is open)"),
        ("a = polygon([[0, 0, 0], [1, 0, 0], [1, 1, 1]]) & sq;", "operand 1", "must be 2D"),
        ("a = union(sq, polygon([[0, 0], [1, 0], [1, 1]], closed = false));", "operand 2",
         "it is open"),
    ]
    for line, which, what in cases:
        with pytest.raises(GeometryError) as info:
            _eval(line)
        err = info.value
        assert which in err.message and what in err.message
        assert err.span is not None and (err.span.line, err.span.column) == (2, 5)
