"""OpenSCAD's vocabulary (cgdsl/eval/builtins/openscad.py) against independent facts:
analytic areas and volumes, and OpenSCAD 2021.01's own STL export of the same construct
(volume within 1e-3 relative, bounding box within 1e-3 absolute, with matched $fn)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cgdsl.errors import CgdslError
from cgdsl.model import Polygon, Solid
from tests.openscad_ref import (
    cg_names,
    cg_run,
    openscad_echo,
    openscad_stl,
    requires_openscad,
    solid_bounds,
)


def _volume(solid: Solid) -> float:
    from tests.openscad_ref import mesh_volume

    return mesh_volume(np.asarray(solid.vertices)[np.asarray(solid.triangles)])


def _area(poly: Polygon) -> float:
    x, y = np.asarray(poly.points).T
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)


def _regular_area(n: int, r: float) -> float:
    return n / 2 * r * r * math.sin(2 * math.pi / n)


# (case id, .cg expression of `part`, the same in OpenSCAD, analytic volume or None)
CASES = [
    ("circle", "linear_extrude(3) circle(5, $fn = 30)",
     "linear_extrude(3) circle(5, $fn = 30);", 3 * _regular_area(30, 5)),
    ("circle_d_default_fn", "linear_extrude(2) circle(d = 14)",
     "linear_extrude(2) circle(d = 14);", 2 * _regular_area(22, 7)),
    ("square_center", "linear_extrude(2) square([3, 4], center = true)",
     "linear_extrude(2) square([3, 4], center = true);", 24.0),
    ("polygon_paths_hole",
     "linear_extrude(1.5) polygon([[0,0],[10,0],[10,10],[0,10],[2,2],[8,2],[8,8],[2,8]], "
     "paths = [[0,1,2,3],[4,5,6,7]])",
     "linear_extrude(1.5) polygon([[0,0],[10,0],[10,10],[0,10],[2,2],[8,2],[8,8],[2,8]], "
     "paths = [[0,1,2,3],[4,5,6,7]]);", 1.5 * 64),
    ("hull_2d", "linear_extrude(2) hull(translate([10, 0]) circle(2, $fn = 16), "
     "circle(3, $fn = 16))",
     "linear_extrude(2) hull() { translate([10, 0]) circle(2, $fn = 16); "
     "circle(3, $fn = 16); }", None),
    ("hull_3d", "hull(translate([10, 0, 0]) cylinder(r = 2, h = 3, $fn = 16), cube(2))",
     "hull() { translate([10, 0, 0]) cylinder(r = 2, h = 3, $fn = 16); cube(2); }", None),
    ("projection", "linear_extrude(1) projection() rotate([30, 20, 0]) cube(10, center = true)",
     "linear_extrude(1) projection() rotate([30, 20, 0]) cube(10, center = true);", None),
    ("projection_cut",
     "linear_extrude(1) projection(cut = true) translate([0, 0, -2]) "
     "cylinder(r = 4, h = 5, $fn = 24)",
     "linear_extrude(1) projection(cut = true) translate([0, 0, -2]) "
     "cylinder(r = 4, h = 5, $fn = 24);", _regular_area(24, 4)),
    ("minkowski_3d", "minkowski(cube([10, 10, 5]), cylinder(r = 2, h = 1, $fn = 24))",
     "minkowski() { cube([10, 10, 5]); cylinder(r = 2, h = 1, $fn = 24); }",
     # (square (+) 24-gon) x height 6: the square, its sides pushed out by the 24-gon's
     # support along the axes (2: vertices at 0 and 90 degrees), the 24-gon
     6 * (100 + 4 * 10 * 2 + _regular_area(24, 2))),
    ("minkowski_3d_nonconvex",
     "minkowski(cube(10) - translate([4, 4, -1]) cube(10), cube([1, 2, 3], center = true))",
     "minkowski() { difference() { cube(10); translate([4, 4, -1]) cube(10); } "
     "cube([1, 2, 3], center = true); }", None),
    ("minkowski_2d", "linear_extrude(1) minkowski(square(10), circle(1, $fn = 8))",
     "linear_extrude(1) minkowski() { square(10); circle(1, $fn = 8); }",
     100 + 4 * 10 * 1 + _regular_area(8, 1)),
    ("minkowski_2d_nonconvex",
     "linear_extrude(1) minkowski(polygon([[0,0],[6,0],[6,6],[4,6],[4,2],[0,2]]), "
     "circle(0.5, $fn = 12))",
     "linear_extrude(1) minkowski() { polygon([[0,0],[6,0],[6,6],[4,6],[4,2],[0,2]]); "
     "circle(0.5, $fn = 12); }", None),
    ("resize_auto", "resize([10, 0, 0], auto = true) cube([2, 4, 8])",
     "resize([10, 0, 0], auto = true) cube([2, 4, 8]);", 10 * 20 * 40),
    ("resize_partial", "resize([0, 10, 6], auto = [true, false, false]) cube([2, 4, 8])",
     "resize([0, 10, 6], auto = [true, false, false]) cube([2, 4, 8]);", 5 * 10 * 6),
    ("resize_2d", "linear_extrude(1) resize([20, 5]) circle(3, $fn = 12)",
     "linear_extrude(1) resize([20, 5]) circle(3, $fn = 12);", None),
    ("offset_round", "linear_extrude(1) offset(r = 2, $fn = 32) square(10)",
     "linear_extrude(1) offset(r = 2, $fn = 32) square(10);", None),
    ("offset_chamfer", "linear_extrude(1) offset(delta = 1, chamfer = true) square(10)",
     # the mitred 12 x 12 square less four corner triangles: (sqrt(2) - 1)^2 each
     "linear_extrude(1) offset(delta = 1, chamfer = true) square(10);",
     144 - 4 * (math.sqrt(2) - 1) ** 2),
    ("render", "render(convexity = 2) cube([1, 2, 3])",
     "render(convexity = 2) cube([1, 2, 3]);", 6.0),
    ("rotate_extrude_fn", "rotate_extrude($fn = 40) translate([6, 0]) circle(2, $fn = 20)",
     "rotate_extrude($fn = 40) translate([6, 0]) circle(2, $fn = 20);", None),
]


@requires_openscad
@pytest.mark.parametrize("cg, scad, exact", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_construct_matches_openscad(tmp_path, cg: str, scad: str, exact: float | None) -> None:
    part = cg_names(f"part = {cg};\n", tmp_path)["part"]
    assert isinstance(part, Solid) and part.closed
    ref_volume, ref_bounds = openscad_stl(scad, tmp_path)
    from tests.openscad_ref import mesh_volume

    volume = mesh_volume(np.asarray(part.vertices)[np.asarray(part.triangles)])
    assert volume == pytest.approx(ref_volume, rel=1e-3)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-3)
    if exact is not None:
        assert volume == pytest.approx(exact, rel=1e-9)


def test_minkowski_2d_square_octagon_area(tmp_path) -> None:
    # square 10 (+) regular octagon of circumradius 1 (vertex on +x): the square, its four
    # sides pushed out by the octagon's half-widths (cos 22.5 deg both ways), the octagon
    part = cg_names("p = minkowski(square(10), circle(1, $fn = 8));\n", tmp_path)["p"]
    assert isinstance(part, Polygon)
    support = 1.0  # vertices on +x and +y: the octagon's support along the axes is 1
    assert _area(part) == pytest.approx(100 + 4 * 10 * support + _regular_area(8, 1), rel=1e-12)


def test_circle_vertices_are_openscads() -> None:
    from cgdsl.eval.evaluator import evaluate_source

    names = evaluate_source("c = circle(2, $fn = 6);\nd = square(2);\n").names
    angles = np.arange(6) * math.pi / 3
    np.testing.assert_allclose(names["c"].points, 2 * np.column_stack(
        [np.cos(angles), np.sin(angles)]), atol=1e-15)
    np.testing.assert_array_equal(names["d"].points, [[0, 0], [2, 0], [2, 2], [0, 2]])


def _write_dat(path, rows) -> None:
    path.write_text("\n".join(" ".join(str(v) for v in r) for r in rows) + "\n")


@requires_openscad
@pytest.mark.parametrize("args", ["", ", center = true"])
def test_surface_dat_matches_openscad(tmp_path, args: str) -> None:
    _write_dat(tmp_path / "h.dat", [[1, 2, 3, 2], [4, 5, 6, 1], [2, 2, 8, 3]])
    _write_dat(tmp_path / "g.dat", [[5, 6, 7], [7, 9, 6]])  # floor at 0, not min - 1
    part = cg_names('part = surface("g.dat");\n', tmp_path, "g")["part"]
    ref_volume, _ = openscad_stl('surface(file = "g.dat");', tmp_path, "g")
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-9)
    part = cg_names(f'part = surface("h.dat"{args});\n', tmp_path)["part"]
    ref_volume, ref_bounds = openscad_stl(f'surface(file = "h.dat"{args});', tmp_path)
    assert part.closed
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-9)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-9)


def test_surface_dat_volume_is_the_cell_means(tmp_path) -> None:
    # each cell: four triangles around its mean, so the prism volume is the mean of the
    # four corners (above the floor at min - 1)
    h = np.array([[1, 2, 3], [-4, 5, 9]], dtype=float)
    _write_dat(tmp_path / "h.dat", h.tolist())
    part = cg_names('part = surface("h.dat");\n', tmp_path)["part"]
    floor = h.min() - 1
    cells = (h[:-1, :-1] + h[1:, :-1] + h[:-1, 1:] + h[1:, 1:]) / 4 - floor
    assert _volume(part) == pytest.approx(cells.sum(), rel=1e-12)


@requires_openscad
@pytest.mark.parametrize("invert", ["false", "true"])
def test_surface_png_matches_openscad(tmp_path, invert: str) -> None:
    from PIL import Image

    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    Image.fromarray(img, "RGB").save(tmp_path / "h.png")
    part = cg_names(f'part = surface("h.png", invert = {invert});\n', tmp_path)["part"]
    ref_volume, ref_bounds = openscad_stl(
        f'surface(file = "h.png", invert = {invert});', tmp_path)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-4)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-3)


@requires_openscad
def test_import_meshes_and_dxf_match_openscad(tmp_path) -> None:
    import ezdxf

    # a mesh written by OpenSCAD itself, read back by cgdsl's import()
    openscad_stl("difference() { cube(10); translate([5, 5, -1]) cylinder(r = 3, h = 12, "
                 "$fn = 12); }", tmp_path, "holed")
    for ext in ("off",):
        scad = tmp_path / "holed.scad"
        import subprocess

        from tests.openscad_ref import OPENSCAD
        subprocess.run([OPENSCAD, "-o", str(tmp_path / f"holed.{ext}"), str(scad)],
                       check=True, capture_output=True, timeout=300)
    holed = 1000 - 10 * _regular_area(12, 3)
    # an OBJ written here by hand: a unit cube of six quads
    (tmp_path / "cube.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
        "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n")
    names = cg_names('a = import("holed.stl");\nb = import("holed.off");\n'
                     'c = import("cube.obj");\n', tmp_path)
    assert _volume(names["c"]) == pytest.approx(1.0, rel=1e-12)
    for key in ("a", "b"):
        assert names[key].closed
        assert _volume(names[key]) == pytest.approx(holed, rel=1e-6)
    # a DXF drawn with ezdxf: a closed polyline with a circle hole, and a triangle of LINEs
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (20, 0), (20, 10), (0, 10)], close=True)
    msp.add_circle((5, 5), 3)
    for a, b in (((30, 0), (40, 0)), ((40, 0), (30, 10)), ((30, 10), (30, 0))):
        msp.add_line(a, b)
    doc.saveas(tmp_path / "plate.dxf")
    part = cg_names('part = linear_extrude(2) import("plate.dxf");\n', tmp_path)["part"]
    ref_volume, ref_bounds = openscad_stl('linear_extrude(2) import("plate.dxf");', tmp_path)
    n = 10  # OpenSCAD's fragments for r = 3: ceil(max(min(360/12, 2 pi 3 / 2), 5)) = 10
    assert _volume(part) == pytest.approx(2 * (200 - _regular_area(n, 3) + 50), rel=1e-9)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-3)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-6)


def _write_box_3mf(path, x: float, y: float, z: float) -> None:
    """A box written with lib3mf itself (not cgdsl's writer)."""
    import lib3mf

    wrapper = lib3mf.get_wrapper()
    model = wrapper.CreateModel()
    mesh = model.AddMeshObject()
    for cx, cy, cz in [(0, 0, 0), (x, 0, 0), (x, y, 0), (0, y, 0),
                       (0, 0, z), (x, 0, z), (x, y, z), (0, y, z)]:
        p = lib3mf.Position()
        p.Coordinates[0], p.Coordinates[1], p.Coordinates[2] = cx, cy, cz
        mesh.AddVertex(p)
    for a, b, c in [(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4),
                    (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]:
        t = lib3mf.Triangle()
        t.Indices[0], t.Indices[1], t.Indices[2] = a, b, c
        mesh.AddTriangle(t)
    model.AddBuildItem(mesh, wrapper.GetIdentityTransform())
    model.QueryWriter("3mf").WriteToFile(str(path))


def test_import_3mf(tmp_path) -> None:
    _write_box_3mf(tmp_path / "b.3mf", 2, 3, 4)
    names = cg_names('b = import("b.3mf");\n', tmp_path)
    assert names["b"].closed
    assert _volume(names["b"]) == pytest.approx(24.0, rel=1e-12)


def test_import_svg_rectangle_in_mm(tmp_path) -> None:
    (tmp_path / "r.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="50mm" '
        'viewBox="0 0 100 50"><rect x="10" y="20" width="30" height="10"/></svg>')
    s = cg_names('s = import("r.svg");\n', tmp_path)["s"]
    assert _area(s) == pytest.approx(300.0, rel=1e-9)
    pts = np.asarray(s.points)  # y up: the page is flipped about its height (50 mm)
    np.testing.assert_allclose([pts.min(axis=0), pts.max(axis=0)], [[10, 20], [40, 30]],
                               atol=1e-9)


SVG_BODY = ('<rect x="10" y="20" width="30" height="10"/>'
            '<path d="M 60 10 L 90 10 Q 95 25 80 40 Z"/><circle cx="30" cy="45" r="4"/>')
SVG_PAGES = ['width="100mm" height="50mm" viewBox="0 0 100 50"',
             'width="200px" height="100px" viewBox="0 0 100 50"',
             'width="4in" height="2in" viewBox="0 0 100 50"',
             'viewBox="0 0 100 50"', 'width="100" height="50"']


@requires_openscad
@pytest.mark.parametrize("page", SVG_PAGES)
def test_import_svg_matches_openscad(tmp_path, page: str) -> None:
    (tmp_path / "s.svg").write_text(
        f'<svg xmlns="http://www.w3.org/2000/svg" {page}>{SVG_BODY}</svg>')
    part = cg_names('p = linear_extrude(1) import("s.svg");\n', tmp_path)["p"]
    ref_volume, ref_bounds = openscad_stl('linear_extrude(1) import("s.svg");', tmp_path)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-3)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-3)


def test_import_errors_name_the_file(tmp_path) -> None:
    (tmp_path / "x.txt").write_text("hello")
    (tmp_path / "open.dxf").write_text("")
    with pytest.raises(CgdslError, match="cannot import '.txt'"):
        cg_names('a = import("x.txt");\n', tmp_path)
    with pytest.raises(CgdslError, match="no such file"):
        cg_names('a = import("missing.stl");\n', tmp_path)


# Functions: the same expression echoed by OpenSCAD and by cgdsl, through str() so that
# both print plain text (OpenSCAD quotes strings in echo)
EXPRESSIONS = [
    "0.1 + 0.2", "1 / 3", "1e10", "123456789", "1e-7", "0.00001", "-2.5", "1e6", "12345.6789",
    "0.000123456789", "[1, 2.5, 1/3]", "PI",
    "lookup(1.5, [[0, 0], [1, 10], [2, 30]])", "lookup(-1, [[0, 0], [1, 10]])",
    "lookup(5, [[0, 0], [1, 10]])", "lookup(0.25, [[0, 1], [1, 3], [2, 0]])",
    "lookup(1.5, [[2, 20], [1, 10], [0, 0]])", "lookup(0.5, [[0, 0], [0, 5], [1, 10]])",
    "lookup(1, [[0, 0], [1, 7], [2, 30]])",
    "rands(0, 1, 3, 42)", "rands(5, 10, 2, 7)", "rands(-1, 1, 4, 123456)",
    'search("a", "abcabc")', 'search("a", "abcabc", 0)',
    'search([1, 2], [[1, "x"], [2, "y"], [1, "z"]])', 'search(2, [[1, "x"], [2, "y"]], 0)',
    'search("abc", "cba")', 'search(["b", "q"], [["a", 1], ["b", 2], ["b", 3]], 0)',
    'search("b", [["a", 1], ["b", 2], ["b", 3]], 0, 0)', 'search("q", "abc")',
    'search([["b", 2]], [["a", 1], ["b", 2]])', 'search([["b", 3]], [["a", 1], ["b", 2]])',
    'search([1, 2], [["a", 1], ["b", 2]], 1, 1)', "search(3, [1, 3, 3, 4], 0)",
    'search("aa", "banana", 0)', 'search("a", ["a", "b", "a"], 0)',
    'search("B", [["a", "A"], ["b", "B"]], 1, 1)',
    "chr(65)", "chr([72, 105])", 'ord("A")', "version()", "version_num()",
    "[for (i = [0 : 4]) if (i % 2 == 0) i else -i]", "[each [1, 2], 3]",
    "[for (i = [0 : 2]) each [i, i]]", "[for (i = [0 : 3]) if (i > 0) if (i < 3) i else 10 * i]",
    # the shared vocabulary of math functions and operators prints the same too
    "log(100)", "round(2.5)", "round(-2.5)", "sign(-3)", "atan2(1, 1)", "pow(2, 10)", "exp(1)",
    "norm([3, 4])", "max([1, 5, 2])", "min(3, 1, 2)", "cross([1, 0, 0], [0, 1, 0])",
    "floor(-1.5)", "ceil(1.2)", "abs(-2)", "sqrt(2)", 'len("abc")', "concat([1], [2, 3])",
    "asin(0.5)", "acos(0.5)", "tan(45)", "5 % 3", "-5 % 3", "2 ^ 3", "sin(30)", "cos(60)",
    "[for (i = [0 : 5]) let (j = i * i) if (j % 2 == 0) j]",
]


@requires_openscad
def test_functions_print_as_openscad(tmp_path) -> None:
    scad = "".join(f"echo(str({e}));\n" for e in EXPRESSIONS)
    expected = [line[1:-1] for line in openscad_echo(scad, tmp_path)]  # strip the quotes
    from cgdsl.eval.evaluator import evaluate_source

    result = evaluate_source("".join(f"echo(str({e}));\n" for e in EXPRESSIONS))
    got = [e.text for e in result.echoes]
    assert list(zip(EXPRESSIONS, got)) == list(zip(EXPRESSIONS, expected))


def test_rands_without_seed_is_deterministic_per_run() -> None:
    from cgdsl.eval.evaluator import evaluate_source

    src = "a = rands(0, 1, 2);\nb = rands(0, 1, 2);\n"
    one, two = evaluate_source(src).names, evaluate_source(src).names
    assert one["a"] == two["a"] and one["b"] == two["b"] and one["a"] != one["b"]
    assert all(0 <= x < 1 for x in one["a"] + one["b"])


@pytest.mark.parametrize("src, message", [
    ("x = chr(-1);", "not a Unicode code point"),
    ('x = ord("ab");', "one character"),
    ("x = lookup(1, []);", "table is empty"),
    ("x = children();", "only available inside a module"),
    ("x = projection(square(2));", "must be a solid"),
])
def test_function_errors(src: str, message: str) -> None:
    from cgdsl.eval.evaluator import evaluate_source

    with pytest.raises(CgdslError, match=message):
        evaluate_source(src + "\n")


EXAMPLES = Path("/usr/share/openscad/examples/Old")
requires_examples = pytest.mark.skipif(
    not (EXAMPLES / "example009.dxf").exists(),
    reason="OpenSCAD's example drawings (Debian package openscad) are not installed")

DXF_CASES = [
    ("example007.dxf", 'layer = "cutout1"'), ("example007.dxf", 'layer = "cutout2"'),
    ("example007.dxf", 'layer = "dorn"'),  # an open outline, closed as OpenSCAD closes it
    ("example008.dxf", 'layer = "B"'), ("example008.dxf", 'layer = "G"'),
    ("example009.dxf", 'layer = "plate"'), ("example009.dxf", 'layer = "body", scale = 2'),
    ("example009.dxf", 'layer = "fan_top"'),
    ("example009.dxf", 'layer = "fan_side", origin = [0, -40]'),
    ("example013.dxf", "center = false"),  # block references (INSERT)
]


@requires_openscad
@requires_examples
@pytest.mark.parametrize("file, args", DXF_CASES, ids=[f"{f}-{a}" for f, a in DXF_CASES])
def test_openscad_example_drawings(tmp_path, file: str, args: str) -> None:
    import shutil

    shutil.copy(EXAMPLES / file, tmp_path / file)
    scad_args = args.replace("center = false", "").strip()
    scad_args = f", {scad_args}" if scad_args else ""
    part = cg_names(f'p = linear_extrude(1) import("{file}", {args});\n', tmp_path)["p"]
    ref_volume, ref_bounds = openscad_stl(
        f'linear_extrude(1) import(file = "{file}"{scad_args});', tmp_path)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-3)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-3)


@requires_openscad
@requires_examples
def test_dxf_dim_and_cross_match_openscad(tmp_path) -> None:
    import shutil

    shutil.copy(EXAMPLES / "example009.dxf", tmp_path / "example009.dxf")
    calls = [f'dxf_dim(file = "example009.dxf", name = "{n}")'
             for n in ("bodywidth", "fanwidth", "platewidth", "fanrot")]
    calls.append('dxf_cross(file = "example009.dxf", layer = "fan_side_center")')
    expected = [line[1:-1] for line in openscad_echo(
        "".join(f"echo(str({c}));\n" for c in calls), tmp_path)]
    result = cg_run("".join(f"echo(str({c}));\n" for c in calls), tmp_path)
    assert [e.text for e in result.echoes] == expected


def test_openscad_argument_names_accepted() -> None:
    # convexity (a preview hint) and polyhedron's old `triangles` name, as OpenSCAD's
    # example files write them
    from cgdsl.eval.evaluator import evaluate_source

    n = evaluate_source(
        "a = linear_extrude(height = 2, convexity = 3) square(2);\n"
        "b = rotate_extrude(convexity = 2, $fn = 8) translate([3, 0]) square(1);\n"
        "c = polyhedron(points = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "
        "triangles = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);\n").names
    assert _volume(n["a"]) == pytest.approx(8.0)
    assert _volume(n["c"]) == pytest.approx(1 / 6)
    octagon_ring = 8 / 2 * math.sin(2 * math.pi / 8) * (16 - 9)  # integral of x^2 dy
    assert _volume(n["b"]) == pytest.approx(octagon_ring, rel=1e-12)


@requires_openscad
def test_offset_positional_r_as_openscad(tmp_path) -> None:
    part = cg_names("p = linear_extrude(1) offset(2, $fn = 16) square(4);\n", tmp_path)["p"]
    ref_volume, _ = openscad_stl("linear_extrude(1) offset(2, $fn = 16) square(4);", tmp_path)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-3)


@requires_openscad
@pytest.mark.parametrize("call", ["cylinder(10, 5, $fn = 8)", "cylinder(10, 5, 2, $fn = 8)",
                                  "cylinder(10, 5, 2, true, $fn = 8)"])
def test_cylinder_positional_order_as_openscad(tmp_path, call: str) -> None:
    part = cg_names(f"p = {call};\n", tmp_path)["p"]
    ref_volume, ref_bounds = openscad_stl(f"{call};", tmp_path)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-5)  # STL: 6 digits
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-5)
    # the wide end at the bottom, as OpenSCAD's r1
    v = np.asarray(part.vertices)
    bottom = v[np.isclose(v[:, 2], v[:, 2].min())]
    assert np.hypot(bottom[:, 0], bottom[:, 1]).max() == pytest.approx(5.0)


REVOLVES = ["$fn = 5", "$fn = 7", "$fn = 6", "$fn = 5, angle = 180", "$fn = 7, angle = 100",
            "$fn = 8, angle = 100", "$fn = 30, angle = 270", "$fn = 3, angle = 10",
            "$fn = 12, angle = -90", "angle = -180"]


@requires_openscad
@pytest.mark.parametrize("args", REVOLVES)
def test_rotate_extrude_segments_as_openscad(tmp_path, args: str) -> None:
    # full turns start at 180 degrees; partial turns have floor(n * angle / 360) segments
    # (at least 1) from 0; negative angles turn clockwise
    src = f"rotate_extrude({args}) translate([4, 0]) square(1)"
    part = cg_names(f"p = {src};\n", tmp_path)["p"]
    ref_volume, ref_bounds = openscad_stl(src + ";", tmp_path)
    assert part.closed
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-5)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-5)


def test_rotate_extrude_one_segment_touching_the_axis() -> None:
    from cgdsl.eval.evaluator import evaluate_source

    part = evaluate_source("p = rotate_extrude($fn = 5, angle = 100) square(1);\n").names["p"]
    # k segments over an angle A: V = k / 2 sin(A / k) * (double integral of 2x over the
    # profile), which is 1 for the unit square; here k = 1, A = 100 degrees
    expected = 0.5 * math.sin(math.radians(100)) * 1.0
    assert part.closed
    assert _volume(part) == pytest.approx(expected, rel=1e-9)


@requires_openscad
@pytest.mark.skipif(not (EXAMPLES.parent / "Advanced" / "surface_image.png").exists(),
                    reason="OpenSCAD's example images are not installed")
def test_surface_of_openscads_example_image(tmp_path) -> None:
    import shutil

    shutil.copy(EXAMPLES.parent / "Advanced" / "surface_image.png", tmp_path / "img.png")
    part = cg_names('p = surface("img.png", center = true);\n', tmp_path)["p"]
    ref_volume, ref_bounds = openscad_stl('surface("img.png", center = true);', tmp_path)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-4)
    np.testing.assert_allclose(solid_bounds(part), ref_bounds, atol=1e-3)


def test_import_center_and_scad_refusal(tmp_path) -> None:
    (tmp_path / "cube.obj").write_text(
        "v 0 0 0\nv 2 0 0\nv 2 4 0\nv 0 4 0\nv 0 0 6\nv 2 0 6\nv 2 4 6\nv 0 4 6\n"
        "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n")
    part = cg_names('p = import("cube.obj", center = true);\n', tmp_path)["p"]
    np.testing.assert_allclose(solid_bounds(part), [[-1, -2, -3], [1, 2, 3]], atol=1e-12)
    with pytest.raises(CgdslError, match="OpenSCAD script"):
        cg_names('p = import("x.scad");\n', tmp_path)


def test_outputs_are_byte_identical_across_processes(tmp_path) -> None:
    import os
    import subprocess
    import sys

    _write_dat(tmp_path / "h.dat", [[1, 2, 3], [4, 5, 6]])
    (tmp_path / "m.cg").write_text(
        "$fn = 12;\n"
        "module ring(r) { rotate_extrude() translate([r, 0]) children(); }\n"
        'a = linear_extrude(1) text("Hi!", halign = "center");\n'
        "b = minkowski(cube(3) - translate([1, 1, -1]) cube(5), sphere(0.5));\n"
        'c = surface("h.dat") + ring(8) circle(1) + linear_extrude(1) offset(1) '
        "projection() rotate([30, 0, 0]) cube(4);\n"
        'export(a, "a.stl");\nexport(b, "b.stl");\nexport(c, "c.3mf");\n'
        'export(text("Og"), "t.dxf");\n', encoding="utf-8")
    root = Path(__file__).resolve().parents[2]
    outs = []
    for seed in ("1", "2"):
        out = tmp_path / f"out{seed}"
        env = dict(os.environ, PYTHONHASHSEED=seed, PYTHONPATH=str(root))
        proc = subprocess.run([sys.executable, "-m", "cgdsl", "build", str(tmp_path / "m.cg"),
                               "-o", str(out), "-q"], env=env, capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr
        outs.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert outs[0].keys() == {"a.stl", "b.stl", "c.3mf", "t.dxf"}
    assert outs[0] == outs[1]
