"""The translator's output, checked against OpenSCAD 2021.01 itself (its STL export and its
echo output of the same source) and its refusals (FILE:LINE:COL and the construct)."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
import trimesh

import cgdsl
from cgdsl.scad import TranslateError, translate_source
from tests.openscad_ref import openscad_echo, openscad_stl, requires_openscad

MODULES = """\
$fn = 24;
module ring(r, w = 2) { rotate_extrude() translate([r, 0]) children(); }
module pair(d) { children(0); translate([d, 0, 0]) children(1); }
module holes(n) {
  module hole() cylinder(r = 1, h = 20, center = true);
  for (i = [0 : n - 1]) rotate([0, 0, i * 360 / n]) translate([size / 3, 0, 0]) hole();
}
difference() {
  cube([size, size, 4], center = true);
  holes(count);
}
translate([0, 0, 10]) ring(12) circle(2);
pair(40) { sphere(3, $fn = 10); if (count > 3) cube(2); else cube(5); }
if (count > 10) cube(100);
%cube(50);
*sphere(100);
size = 20;
count = 5;
"""


def build(tmp_path: Path, scad: str, name: str = "part") -> trimesh.Trimesh:
    text = translate_source(scad, f"{name}.scad", tmp_path, tmp_path, name).text
    cg = tmp_path / f"{name}.cg"
    cg.write_text(text)
    result = cgdsl.run(cg, out_dir=tmp_path / "out")
    [written] = result.written
    return trimesh.load(io.BytesIO(Path(written["path"]).read_bytes()), file_type="stl")


@requires_openscad
def test_modules_children_for_if_specials_match_openscad(tmp_path: Path) -> None:
    volume, box = openscad_stl(MODULES, tmp_path)
    mesh = build(tmp_path, MODULES)
    # OpenSCAD writes its STL with 6 significant digits
    assert mesh.volume == pytest.approx(volume, rel=1e-5)
    assert mesh.bounds == pytest.approx(box, abs=1e-4)


@requires_openscad
def test_twisted_and_unequally_scaled_extrusions_match_openscad(tmp_path: Path) -> None:
    """OpenSCAD turns the top clockwise (cgdsl's own linear_extrude the other way) and splits
    the non-planar side quads its own way: the translation makes OpenSCAD's mesh (layers,
    slice counts, diagonals), so an off-centre profile and a profile with a hole come out
    with OpenSCAD's volume and box."""
    scad = ("linear_extrude(height = 10, twist = 30) translate([10, 0]) square([10, 2]);\n"
            "translate([0, 40, 0]) linear_extrude(height = 10, twist = -400, slices = 5) "
            "translate([10, 0]) square([10, 2]);\n"
            "translate([50, 0, 0]) linear_extrude(height = 10, scale = [0.5, 2]) "
            "difference() { circle(10); translate([3, 0]) circle(2); }\n"
            "translate([50, 50, 0]) linear_extrude(height = 10, twist = 45, slices = 3) "
            "difference() { circle(10); translate([3, 0]) circle(2); }\n")
    volume, box = openscad_stl(scad, tmp_path)
    mesh = build(tmp_path, scad)
    assert mesh.bounds == pytest.approx(box, abs=1e-4)
    assert mesh.volume == pytest.approx(volume, rel=1e-5)


@requires_openscad
def test_twist_with_unequal_scale_is_close_to_openscad(tmp_path: Path) -> None:
    """Twist and unequal scale together: OpenSCAD's layers, but its diagonals follow a rule
    not reproduced here (docs/openscad.md): the volume is checked to 1% only."""
    scad = ("linear_extrude(height = 10, twist = -45, slices = 3, scale = [0.5, 2]) "
            "difference() { circle(10); translate([3, 0]) circle(2); }\n")
    volume, box = openscad_stl(scad, tmp_path)
    mesh = build(tmp_path, scad)
    assert mesh.bounds == pytest.approx(box, abs=1e-4)
    assert mesh.volume == pytest.approx(volume, rel=1e-2)


@requires_openscad
def test_twisted_square_to_a_point_matches_openscad(tmp_path: Path) -> None:
    scad = ("linear_extrude(height = 40, twist = -360, scale = 0, center = true, "
            "slices = 200) square([20, 10], center = true);\n")
    volume, box = openscad_stl(scad, tmp_path)
    mesh = build(tmp_path, scad)
    assert mesh.bounds == pytest.approx(box, abs=1e-4)
    assert mesh.volume == pytest.approx(volume, rel=1e-5)


ECHOES = """\
function f(n) = [for (i = [0 : n]) if (i % 2 == 0) i else -i];
echo(f(4));
echo([for (a = [1, 2], b = a * 10) b]);
echo([each [1, 2], for (x = [3 : 4]) let (y = x * x) y]);
echo([!true == false, -2 ^ 2, 2 ^ 3 ^ 2, 1 < 2 == 3 < 4, 7 % 3, -7 % 3]);
echo([lookup(1.5, [[1, 10], [2, 20]]), (function (x) x * 3)(4), log(2, 8), log(100)]);
echo([len([1, 2, 3]) ? 1 : 0, [] ? 1 : 0, 0 || 2, [for (x = [0, 1, 2]) if (x) x]]);
a = b + 1;
b = 2;
echo(c);
c = 3;
c = 4;
"""


def cgdsl_echo(tmp_path: Path, scad: str) -> list[str]:
    text = translate_source(scad, "echo.scad", tmp_path, tmp_path, "echo").text
    cg = tmp_path / "echo.cg"
    cg.write_text(text)
    return [e.text for e in cgdsl.run(cg).echoes]


@requires_openscad
def test_expressions_and_comprehensions_echo_as_openscad(tmp_path: Path) -> None:
    source = ECHOES.replace("a = b + 1;\nb = 2;\n", "")  # OpenSCAD: undef, cgdsl: an error
    want = openscad_echo(source, tmp_path)
    got = cgdsl_echo(tmp_path, source)
    assert got == want


def test_use_before_definition_in_one_scope_is_an_error_not_undef(tmp_path: Path) -> None:
    """OpenSCAD evaluates `a = b + 1; b = 2;` in order and gives undef (with a warning);
    the translation keeps the order, and cgdsl says where (never a silent undef)."""
    with pytest.raises(cgdsl.errors.CgdslError, match="before"):
        cgdsl_echo(tmp_path, ECHOES)


@pytest.mark.parametrize("source, line, column, construct", [
    ("x = [for (i = 0; i < 3; i = i + 1) i];\n", 1, 6, "C-style `for"),
    ("cube(1);\nfoo(2) cube(1);\n", 2, 1, "unknown module `foo`"),
    ("use <nope.scad>\ncube(1);\n", 1, 1, "`use <nope.scad>`"),
    ("x = parent_module(0);\n", 1, 5, "function `parent_module`"),
    ("cube(1", 1, 7, "syntax error"),
    ("s = \"abc;\n", 1, 5, "unterminated string"),
    ("module m() {\n  include <x.scad>\n  cube(1);\n}\nm();\n", 2, 3, "inside a block"),
])
def test_refusals_name_the_construct_at_file_line_column(
        tmp_path: Path, source: str, line: int, column: int, construct: str) -> None:
    with pytest.raises(TranslateError) as err:
        translate_source(source, "in.scad", tmp_path, tmp_path, "in")
    assert construct in err.value.message
    span = err.value.span
    assert (span.file, span.line, span.column) == ("in.scad", line, column)


def test_include_splices_and_use_takes_definitions(tmp_path: Path) -> None:
    (tmp_path / "lib.scad").write_text("w = 3;\nmodule block() cube(w);\ncube(100);\n")
    used = translate_source("use <lib.scad>\nblock();\n", "a.scad", tmp_path, tmp_path, "a")
    included = translate_source("include <lib.scad>\nblock();\n", "b.scad", tmp_path,
                                tmp_path, "b")
    for name, t in (("a", used), ("b", included)):
        (tmp_path / f"{name}.cg").write_text(t.text)
    vol_use = trimesh.load(_write(tmp_path, "a")).volume
    vol_include = trimesh.load(_write(tmp_path, "b")).volume
    assert vol_use == pytest.approx(27.0)  # use: the library's cube(100) is not drawn
    assert vol_include == pytest.approx(100.0 ** 3)  # include: block() inside cube(100)


def _write(tmp_path: Path, name: str) -> Path:
    result = cgdsl.run(tmp_path / f"{name}.cg", out_dir=tmp_path / f"out_{name}")
    return Path(result.written[0]["path"])


def test_output_is_deterministic_and_readable(tmp_path: Path) -> None:
    a = translate_source(MODULES, "m.scad", tmp_path, tmp_path, "m").text
    b = translate_source(MODULES, "m.scad", tmp_path, tmp_path, "m").text
    assert a == b
    assert "function ring(r, w = 2, children = []) =" in a
    assert "[for (i = [0 : n - 1])" in a
    assert 'export(model, "m.stl");' in a
    assert max(len(line) for line in a.splitlines()) < 120


@pytest.mark.skipif(not Path("/usr/share/openscad/examples").is_dir(),
                    reason="OpenSCAD's examples are not installed")
def test_mutated_examples_are_refused_or_parse(tmp_path: Path) -> None:
    """Examples with a character dropped or inserted (seeded): the translator either refuses
    them with a TranslateError (never another exception) or writes .cg that cgdsl's own
    parser reads."""
    import random

    rng = random.Random(7)
    translated = 0
    for scad in sorted(Path("/usr/share/openscad/examples").glob("*/*.scad")):
        text = scad.read_text()
        for k in range(4):
            cut = rng.randrange(len(text))
            src = text[:cut] + text[cut + 1:] if k % 2 else \
                text[:cut] + rng.choice("{}()[];,=+-*/!#%$\" \n") + text[cut:]
            try:
                out = translate_source(src, "x.scad", scad.parent, scad.parent, "x").text
            except TranslateError:
                continue
            cgdsl.parse(out, "x.cg")
            translated += 1
    assert translated > 50
