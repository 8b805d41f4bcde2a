"""Modules, children, special variables, each and if/else (cgdsl/eval/scad_lang.py and
the evaluator's hooks), against OpenSCAD 2021.01 running the same model and against
hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cgdsl.errors import CgdslError
from cgdsl.eval.evaluator import evaluate_source
from tests.openscad_ref import cg_names, mesh_volume, openscad_stl, requires_openscad


def _volume(solid) -> float:  # type: ignore[no-untyped-def]
    return mesh_volume(np.asarray(solid.vertices)[np.asarray(solid.triangles)])


def _names(src: str) -> dict:
    return evaluate_source(src).names


# (id, .cg script defining `part`, the OpenSCAD model)
MODELS = [
    ("ring_module",
     "module ring(r) { rotate_extrude($fn = 32) translate([r, 0]) children(); }\n"
     "part = ring(10) circle(2, $fn = 12);\n",
     "module ring(r) { rotate_extrude($fn = 32) translate([r, 0]) children(); }\n"
     "ring(10) circle(2, $fn = 12);\n"),
    ("implicit_union_and_indexed_children",
     "module pair(d) {\n  children(0);\n  translate([d, 0, 0]) children(1);\n"
     "  translate([0, d, 0]) children([0 : 1]);\n}\n"
     "part = pair(1.5, children = [cube(2), cylinder(r = 1, h = 3, $fn = 10)]);\n",
     "module pair(d) {\n  children(0);\n  translate([d, 0, 0]) children(1);\n"
     "  translate([0, d, 0]) children([0 : 1]);\n}\n"
     "pair(1.5) { cube(2); cylinder(r = 1, h = 3, $fn = 10); }\n"),
    ("top_level_fn",
     "$fn = 7;\npart = linear_extrude(1) circle(5) + translate([20, 0, 0]) "
     "cylinder(r = 2, h = 3);\n",
     "$fn = 7;\nlinear_extrude(1) circle(5); translate([20, 0, 0]) cylinder(r = 2, h = 3);\n"),
    ("fn_reaches_module_body_and_chained_child",
     "module disc(r) linear_extrude(1) circle(r);\n"
     "part = disc(5, $fn = 9) + translate([20, 0, 0]) rotate_extrude($fn = 6) "
     "translate([4, 0]) circle(1);\n",
     "module disc(r) linear_extrude(1) circle(r);\n"
     "disc(5, $fn = 9); translate([20, 0, 0]) rotate_extrude($fn = 6) "
     "translate([4, 0]) circle(1);\n"),
    ("for_as_comprehension_union",
     "module row(n) { union([for (i = [0 : n - 1]) translate([i * 3, 0, 0]) children()]); }\n"
     "part = row(4) cylinder(r = 1, h = 2, $fn = 8);\n",
     "module row(n) { for (i = [0 : n - 1]) translate([i * 3, 0, 0]) children(); }\n"
     "row(4) cylinder(r = 1, h = 2, $fn = 8);\n"),
    ("conditional_parts_and_locals",
     "module peg(h, cap = true) {\n  r = h / 4;\n  cylinder(r = r, h = h, $fn = 12);\n"
     "  cap ? translate([0, 0, h]) cube(2 * r, center = true) : undef;\n}\n"
     "part = peg(8) + translate([10, 0, 0]) peg(8, cap = false);\n",
     "module peg(h, cap = true) {\n  r = h / 4;\n  cylinder(r = r, h = h, $fn = 12);\n"
     "  if (cap) translate([0, 0, h]) cube(2 * r, center = true);\n}\n"
     "peg(8); translate([10, 0, 0]) peg(8, cap = false);\n"),
]


@requires_openscad
@pytest.mark.parametrize("cg, scad", [m[1:] for m in MODELS], ids=[m[0] for m in MODELS])
def test_model_matches_openscad(tmp_path, cg: str, scad: str) -> None:
    part = cg_names(cg, tmp_path)["part"]
    ref_volume, ref_bounds = openscad_stl(scad, tmp_path)
    assert part.closed
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-3)
    v = np.asarray(part.vertices)
    np.testing.assert_allclose([v.min(axis=0), v.max(axis=0)], ref_bounds, atol=1e-3)


def test_ring_volume_is_pappus_of_the_polygon() -> None:
    # a 12-gon of radius 2 at radius 10, revolved in 32 steps: the polygonal ring's volume
    # is n/2 sin(2 pi / n) * integral of x^2 dy over the profile... equal to
    # (n sin(2 pi / n) / (2 pi)) * 2 pi * area * xbar for a profile centred at xbar
    names = _names("module ring(r) { rotate_extrude($fn = 32) translate([r, 0]) children(); }\n"
                   "part = ring(10) circle(2, $fn = 12);\n")
    n = 32
    area = 12 / 2 * 4 * math.sin(2 * math.pi / 12)
    expected = n / 2 * math.sin(2 * math.pi / n) * 2 * area * 10
    assert _volume(names["part"]) == pytest.approx(expected, rel=1e-9)


def test_children_count_and_values() -> None:
    src = """
module info() { echo(n = $children); }
module first() { children(0); }
module all() { children(); }
a = info();
b = info(children = [1, 2, 3]);
c = first(children = [square(2), square(3)]);
d = all();
e = first() circle(1, $fn = 4);
"""
    result = evaluate_source(src)
    assert [e.text for e in result.echoes] == ["n = 0", "n = 3"]
    names = result.names
    assert names["a"] is None and names["d"] is None  # no parts: undef
    assert np.asarray(names["c"].points).max() == 2
    assert len(names["e"].points) == 4


def test_module_body_statement_values() -> None:
    # a number statement is dropped with a warning; undef and [] add nothing
    result = evaluate_source("module m() { 3; undef; []; cube(1); }\nx = m();\n")
    assert _volume(result.names["x"]) == pytest.approx(1.0)
    assert any("not a part" in w.message for w in result.warnings)


def test_special_variable_scoping() -> None:
    src = """
$fn = 6;
function segs(c) = len(c.points);
module m() circle(1);
a = segs(circle(1));
b = segs(circle(1, $fn = 5));
c = segs(circle(1, fn = 4));
d = segs(let ($fn = 8) circle(1));
e = segs(m($fn = 9));
f = segs(m());
g = [$fn, $fa, $fs, $t, $preview];
"""
    n = _names(src + "module p($fn = 11) circle(1);\nh = segs(p());\ni = segs(p($fn = 3));\n")
    assert (n["a"], n["b"], n["c"], n["d"], n["e"], n["f"]) == (6, 5, 4, 8, 9, 6)
    assert (n["h"], n["i"]) == (11, 3)  # a `$fn` parameter is dynamic in the body
    assert n["g"] == (6.0, 12.0, 2.0, 0.0, False)


def test_default_resolution_without_specials() -> None:
    # no $fn anywhere: builtins keep OpenSCAD's fa = 12, fs = 2 (r = 10: 30 segments)
    assert len(_names("c = circle(10);\n")["c"].points) == 30


@pytest.mark.parametrize("src, message", [
    ("x = $foo;", "unknown special variable `$foo`"),
    ("x = $children;", "only defined inside a module"),
    ("module m(children) cube(1);", "not a parameter"),
    ("module m() { a = 1; a = 2; cube(a); }\nx = m();", "already defined"),
    ("x = [1, each];", "unexpected"),
    ("x = [each 3];", "`each` needs a list"),
    ("module m() children(2);\nx = m(children = [cube(1)]);", "children(2): out of range"),
    ("module m() cube(1);\nx = m(children = cube(1));", "`children` must be a list"),
    ("$fn = 3;\n$fn = 4;", "already defined"),
])
def test_language_errors(src: str, message: str) -> None:
    with pytest.raises(CgdslError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("$", r"\$")):
        evaluate_source(src + "\n")


def test_each_and_if_else() -> None:
    n = _names("a = [each [1, 2], each \"ab\", 3];\n"
               "b = [for (i = [0 : 5]) if (i < 2) i else if (i < 4) 10 * i else each [i, i]];\n"
               "c = [for (i = [0 : 3]) if (i > 0) if (i < 3) i else -i];\n")
    assert n["a"] == (1.0, 2.0, "a", "b", 3.0)
    assert n["b"] == (0.0, 1.0, 20.0, 30.0, 4.0, 4.0, 5.0, 5.0)
    assert n["c"] == (1.0, 2.0, -3.0)  # `else` belongs to the inner `if`


def test_modules_are_deterministic_values(tmp_path) -> None:
    src = ("module ring(r) { rotate_extrude($fn = 16) translate([r, 0]) children(); }\n"
           "a = ring(5) circle(1, $fn = 8);\nb = ring(5) circle(1, $fn = 8);\n")
    n = _names(src)
    np.testing.assert_array_equal(n["a"].vertices, n["b"].vertices)


def test_openscad_doc_example_runs() -> None:
    # the module example of docs/openscad.md evaluates, with the parts it describes
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "openscad.md").read_text(
        encoding="utf-8")
    # script blocks only: shell blocks are tagged ```sh
    blocks = [b for b in text.split("```")[1::2] if not b.startswith("sh")]
    assert blocks, "docs/openscad.md has no example"
    for block in blocks:
        result = evaluate_source(block)
        assert [e.text for e in result.echoes] == ["children: 2"]
        names = result.names
        # default resolution: circle(2) has 7 sides, the revolution (radius up to 12) 30
        heptagon = 7 / 2 * 4 * math.sin(2 * math.pi / 7)
        expected = 30 / 2 * math.sin(2 * math.pi / 30) * 2 * heptagon * 10
        assert _volume(names["tube"]) == pytest.approx(expected, rel=1e-9)
        assert {e.name for e in result.exports} == {"tube.stl"}


@requires_openscad
@pytest.mark.parametrize("cg", [
    "module row() { [for (i = [0 : 3]) translate([i * 1.5, 0]) circle(1, $fn = 12)]; }\n"
    "part = linear_extrude(1) row();\n",
    "part = linear_extrude(1) union([for (i = [0 : 3]) translate([i * 1.5, 0]) "
    "circle(1, $fn = 12)]);\n",
])
def test_2d_for_loops_union_their_overlapping_parts(tmp_path, cg: str) -> None:
    # overlapping circles: a union, not an even-odd profile (which would cut the overlaps)
    part = cg_names(cg, tmp_path)["part"]
    ref_volume, _ = openscad_stl(
        "linear_extrude(1) for (i = [0 : 3]) translate([i * 1.5, 0]) circle(1, $fn = 12);",
        tmp_path)
    assert _volume(part) == pytest.approx(ref_volume, rel=1e-3)


@requires_openscad
def test_echo_and_assert_expressions_as_openscad(tmp_path) -> None:
    from tests.openscad_ref import openscad_echo

    src = ('function f2(x) = let (y = pow(x, 3)) echo("f2: ", y) y;\n'
           'function twice(x) = 2 * x;\n'
           'function g(x) = assert(x > 0, "positive") echo("g", x) twice(x);\n'
           'function h(x) = let (e = echo("h", x)) x + 1;\n'
           'echo(str(f2(2), " ", g(3), " ", h(4)));\n')
    expected = openscad_echo(src, tmp_path)
    got = [e.text for e in evaluate_source(src).echoes]
    # OpenSCAD quotes strings in echo and separates values by ", "; cgdsl by " "
    assert [g.replace(" ", "") for g in got] == [
        x.replace('"', "").replace(",", "").replace(" ", "") for x in expected]
    with pytest.raises(CgdslError, match="positive"):
        evaluate_source(src + "x = g(-1);\n")


def test_let_clause_in_comprehension() -> None:
    n = _names("a = [for (i = [0 : 5]) let (j = i * i, k = j + 1) if (k % 2 == 0) k];\n"
               "b = [for (i = [1 : 3]) let (j = 2 * i) each [j, -j]];\n"
               "c = [for (i = [1 : 2]) let (j = i) for (k = [0 : j]) k];\n")
    assert n["a"] == (2.0, 10.0, 26.0)
    assert n["b"] == (2.0, -2.0, 4.0, -4.0, 6.0, -6.0)
    assert n["c"] == (0.0, 1.0, 0.0, 1.0, 2.0)


def test_module_of_an_imported_file(tmp_path) -> None:
    (tmp_path / "parts.cg").write_text(
        "module ring(r) { rotate_extrude($fn = 16) translate([r, 0]) children(); }\n")
    names = cg_names('import "parts.cg" as parts;\n'
                     "a = parts.ring(5) square(1);\n", tmp_path)
    n = 16
    expected = n / 2 * math.sin(2 * math.pi / n) * (36 - 25)  # integral of x^2 dy, y in [0, 1]
    assert _volume(names["a"]) == pytest.approx(expected, rel=1e-12)


def test_special_variables_do_not_fill_other_fn_parameters() -> None:
    # map's `fn` is a function; a resolution fn given by position is not filled again
    n = _names("$fn = 8;\nx = map(v -> 2 * v, [1, 2]);\ny = filter(v -> v > 1, [1, 2]);\n"
               "c = rotate_extrude(translate([3, 0]) square(1), 360, 6);\nd = circle(3);\n")
    assert n["x"] == (2.0, 4.0) and n["y"] == (2.0,)
    assert len(n["c"].vertices) == 6 * 4 and len(n["d"].points) == 8


@requires_openscad
def test_module_without_children_as_openscad(tmp_path) -> None:
    # transforms of no children are empty, the rest of the body stays
    cg = ("module m() { cube(2); translate([5, 0, 0]) rotate([0, 0, 45]) children(); }\n"
          "module wrap() m() children();\n"
          "part = m() + translate([0, 10, 0]) wrap();\n"
          "n = [m(), wrap()];\n")
    scad = ("module m() { cube(2); translate([5, 0, 0]) rotate([0, 0, 45]) children(); }\n"
            "module wrap() m() children();\n"
            "m(); translate([0, 10, 0]) wrap();\n")
    part = cg_names(cg, tmp_path)["part"]
    ref_volume, ref_bounds = openscad_stl(scad, tmp_path)
    assert _volume(part) == pytest.approx(16.0, rel=1e-12)  # two cubes of 2
    assert ref_volume == pytest.approx(16.0, rel=1e-6)
    result = evaluate_source("module c() echo(n = $children);\nmodule w() c() children();\n"
                             "x = w();\n")
    assert [e.text for e in result.echoes] == ["n = 0"]
