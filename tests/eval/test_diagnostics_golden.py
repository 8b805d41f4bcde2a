"""Golden renderings: the whole text a user sees for each kind of error and warning."""

from __future__ import annotations

from pathlib import Path

import pytest

from cgdsl.errors import CgdslError
from cgdsl.eval.diagnostics import Diagnostic, render, render_error, render_warning
from cgdsl.eval.evaluator import Interpreter

GOLDEN = [
    (
        "syntax_missing_semicolon",
        "width = 3\nheight = 4;\n",
        """\
g.cg:1:10: error: expected `;` at the end of this line
    1 | width = 3
      |          ^
      = hint: the next statement starts with name `height`""",
    ),
    (
        "syntax_unexpected_token",
        "x = [1, 2;\n",
        """\
g.cg:1:10: error: unexpected `;`, expected `,` or `]`
    1 | x = [1, 2;
      |          ^""",
    ),
    (
        "syntax_bad_character",
        "x = 2 # 3;\n",
        """\
g.cg:1:7: error: unexpected character `#`
    1 | x = 2 # 3;
      |       ^
      = hint: comments are // to the end of the line, or /* ... */""",
    ),
    (
        "unknown_name",
        "width = 3;\ny = widht * 2;\n",
        """\
g.cg:2:5: error: unknown name `widht`
    2 | y = widht * 2;
      |     ^^^^^
      = hint: did you mean `width`?""",
    ),
    (
        "wrong_type",
        "x = sqrt(\"nine\");\n",
        """\
g.cg:1:10: error: sqrt(): argument `x` must be number, got string "nine"
    1 | x = sqrt("nine");
      |          ^^^^^^""",
    ),
    (
        "unknown_argument_name",
        "x = log(100, bse = 10);\n",
        """\
g.cg:1:14: error: log() has no parameter `bse`
    1 | x = log(100, bse = 10);
      |              ^^^^^^^^
      = hint: did you mean `base`?""",
    ),
    (
        "missing_argument",
        "function area(w, h) = w * h;\na = area(2);\n",
        """\
g.cg:2:5: error: area() missing argument `h`
    2 | a = area(2);
      |     ^^^^^^^
      = hint: defined as function area(w, h)""",
    ),
    (
        "too_many_arguments",
        "x = atan2(1, 2, 3);\n",
        """\
g.cg:1:17: error: atan2() takes at most 2 positional arguments (3 given)
    1 | x = atan2(1, 2, 3);
      |                 ^
      = hint: usage: atan2(y, x)""",
    ),
    (
        "division_by_zero",
        "n = 0;\nx = 10 / n;\n",
        """\
g.cg:2:5: error: division by zero
    2 | x = 10 / n;
      |     ^^^^^^""",
    ),
    (
        "recursion_too_deep",
        "function down(n) = down(n - 1);\nx = down(3);\n",
        """\
g.cg:1:20: error: recursion too deep: more than 1000 nested calls (in down)
    1 | function down(n) = down(n - 1);
      |                    ^^^^^^^^^^^
      = hint: check that the recursion reaches its base case""",
    ),
    (
        "assertion_failed",
        "walls = 1;\nassert(walls >= 2, \"walls must be at least 2 mm\");\n",
        """\
g.cg:2:1: error: assertion failed: walls must be at least 2 mm
    2 | assert(walls >= 2, "walls must be at least 2 mm");
      | ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^""",
    ),
    (
        "assertion_failed_without_message",
        "assert(1 + 1 == 3);\n",
        """\
g.cg:1:1: error: assertion failed: `1 + 1 == 3`
    1 | assert(1 + 1 == 3);
      | ^^^^^^^^^^^^^^^^^^""",
    ),
    (
        "redefinition",
        "r = 1;\nr = 2;\n",
        """\
g.cg:2:1: error: `r` is already defined at line 1; names cannot be redefined
    2 | r = 2;
      | ^^^^^^
      = hint: values are immutable: give the new value a new name""",
    ),
    (
        "export_escapes_output_folder",
        "export([1], \"../part.stl\");\n",
        """\
g.cg:1:13: error: export name "../part.stl" leaves the output folder (`..`)
    1 | export([1], "../part.stl");
      |             ^^^^^^^^^^^^^""",
    ),
    (
        "not_a_function",
        "size = 3;\nx = size(2);\n",
        """\
g.cg:2:5: error: `size` is not a function (it is a number)
    2 | x = size(2);
      |     ^^^^^^^""",
    ),
    (
        "tab_indented_caret",
        "x = [\n\t1,\n\tqqq];\n",
        "g.cg:3:2: error: unknown name `qqq`\n    3 | \tqqq];\n      | \t^^^",
    ),
]


@pytest.mark.parametrize("name, source, expected", GOLDEN, ids=[g[0] for g in GOLDEN])
def test_golden_error_rendering(name: str, source: str, expected: str,
                                tmp_path: Path) -> None:
    interp = Interpreter(root=tmp_path)
    with pytest.raises(CgdslError) as info:
        interp.run_source(source, "g.cg", tmp_path / "g.cg")
    assert render_error(info.value, interp.sources) == expected


# Errors whose text names the script's folder: `{tmp}` stands for it (`{real}` for its
# resolved form), and `files` are written there first.
GOLDEN_IN_FOLDER = [
    (
        "missing_import",
        {},
        "import \"nothere.cg\" as lib;\n",
        """\
g.cg:1:1: error: no such file: nothere.cg (looked in {tmp})
    1 | import "nothere.cg" as lib;
      | ^^^^^^^^^^^^^^^^^^^^^^^^^^^""",
    ),
    (
        "import_outside_tree",
        {},
        "import \"../secret.cg\" as lib;\n",
        """\
g.cg:1:1: error: ../secret.cg is outside the script's folder tree ({real})
    1 | import "../secret.cg" as lib;
      | ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^
      = hint: scripts may only read files in their own folder or below""",
    ),
    (
        "corrupt_obj",
        {"cage.obj": "v 0 0 0\nv 1 0 0\nv 0 1 zero\nf 1 2 3\n"},
        "w = 2;\ncage = import_mesh(\"cage.obj\");\n",
        """\
g.cg:2:8: error: import_mesh(): {real}/cage.obj:3: bad vertex coordinates 'v 0 1 zero'
    2 | cage = import_mesh("cage.obj");
      |        ^^^^^^^^^^^^^^^^^^^^^^^""",
    ),
    (
        "corrupt_off_coordinate",
        # line 5 (after a comment line): the third vertex has a word for a coordinate
        {"cage.off": "OFF\n# a triangle\n3 1 0\n0 0 0\n1 0 0\n0 one 0\n3 0 1 2\n"},
        "cage = import_mesh(\"cage.off\");\n",
        """\
g.cg:1:8: error: import_mesh(): {real}/cage.off:6: bad vertex coordinates '0 one 0'
    1 | cage = import_mesh("cage.off");
      |        ^^^^^^^^^^^^^^^^^^^^^^^""",
    ),
    (
        "corrupt_off_short_vertex",
        {"cage.off": "OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n"},
        "cage = import_mesh(\"cage.off\");\n",
        """\
g.cg:1:8: error: import_mesh(): {real}/cage.off:4: a vertex needs 3 coordinates
    1 | cage = import_mesh("cage.off");
      |        ^^^^^^^^^^^^^^^^^^^^^^^""",
    ),
]


@pytest.mark.parametrize("name, files, source, expected", GOLDEN_IN_FOLDER,
                         ids=[g[0] for g in GOLDEN_IN_FOLDER])
def test_golden_error_rendering_in_a_folder(name: str, files: dict[str, str], source: str,
                                            expected: str, tmp_path: Path) -> None:
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    interp = Interpreter(root=tmp_path)
    with pytest.raises(CgdslError) as info:
        interp.run_source(source, "g.cg", tmp_path / "g.cg")
    want = expected.replace("{tmp}", str(tmp_path)).replace("{real}", str(tmp_path.resolve()))
    assert render_error(info.value, interp.sources) == want


def test_golden_warning_rendering() -> None:
    interp = Interpreter()
    result = interp.run_source("x = 1;\nx + 1;\n", "w.cg")
    [w] = result.warnings
    assert render_warning(w.message, w.span, result.sources) == """\
w.cg:2:1: warning: the value of this expression (number) is not used; name it or export it
    2 | x + 1;
      | ^^^^^"""


def test_multiline_span_underlines_to_end_of_first_line() -> None:
    from cgdsl.errors import Span

    sources = {"m.cg": "x = foo(1,\n  2);\n"}
    text = render(Diagnostic("error", "boom", Span("m.cg", 1, 5, 2, 5)), sources)
    assert text == "m.cg:1:5: error: boom\n    1 | x = foo(1,\n      |     ^^^^^^"


def test_error_without_span_or_source() -> None:
    assert render(Diagnostic("error", "no span", None, "try this"), {}) == (
        "error: no span\n  = hint: try this")


def test_long_lines_are_windowed_around_the_span() -> None:
    from cgdsl.errors import Span

    line = "x = " + "1 + " * 100 + "qqq;"
    col = line.index("qqq") + 1
    text = render(Diagnostic("error", "unknown name `qqq`", Span("l.cg", 1, col, 1, col + 3)),
                  {"l.cg": line})
    src_line, caret_line = text.splitlines()[1:3]
    shown = src_line.split(" | ", 1)[1]
    assert shown.startswith("...") and len(shown) <= 170
    caret_col = caret_line.split(" | ", 1)[1].index("^")
    assert shown[caret_col:caret_col + 3] == "qqq"


GEOMETRY_GOLDEN = [
    (
        "invalid_polyhedron_index",
        "pts = [[0,0,0],[1,0,0],[0,1,0],[0,0,1]];\n"
        "bad = polyhedron(pts, [[0,2,1],[0,1,3],[1,2,3],[0,3,5]]);\n",
        """\
g.cg:2:23: error: polyhedron(): invalid polyhedron: face 3 uses vertex index 5, out of range 0..3
    2 | bad = polyhedron(pts, [[0,2,1],[0,1,3],[1,2,3],[0,3,5]]);
      |                       ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^""",
    ),
    (
        "invalid_polyhedron_orientation",
        "pts = [[0,0,0],[1,0,0],[0,1,0],[0,0,1]];\n"
        "t = polyhedron(pts, [[0,1,2],[0,1,3],[1,2,3],[0,3,2]]);\n",
        """\
g.cg:2:21: error: polyhedron(): invalid polyhedron: inconsistent orientation: faces 0 and 1 both run edge 0 -> 1 in the same direction
    2 | t = polyhedron(pts, [[0,1,2],[0,1,3],[1,2,3],[0,3,2]]);
      |                     ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^""",  # noqa: E501
    ),
    (
        "boolean_on_open_mesh",
        "pts = [[0,0,0],[1,0,0],[0,1,0],[0,0,1]];\n"
        "lid = polyhedron(pts, [[0,2,1],[0,1,3],[1,2,3]]);\n"
        "x = cube(1) - lid;\n",
        """\
g.cg:3:5: error: difference: boolean on an open mesh: the second operand of difference ('part') is not closed and consistently oriented
    3 | x = cube(1) - lid;
      |     ^^^^^^^^^^^^^""",  # noqa: E501
    ),
]


@pytest.mark.parametrize("name, source, expected", GEOMETRY_GOLDEN,
                         ids=[g[0] for g in GEOMETRY_GOLDEN])
def test_golden_geometry_error_rendering(name: str, source: str, expected: str,
                                         tmp_path: Path) -> None:
    from cgdsl.eval.builtins import loaded

    if "geometry" not in loaded:
        pytest.skip("geometry builtins not available")
    interp = Interpreter(root=tmp_path)
    with pytest.raises(CgdslError) as info:
        interp.run_source(source, "g.cg", tmp_path / "g.cg")
    assert render_error(info.value, interp.sources) == expected


def test_golden_missing_mesh_file(tmp_path: Path) -> None:
    from cgdsl.eval.builtins import loaded

    if "geometry" not in loaded:
        pytest.skip("geometry builtins not available")
    interp = Interpreter(root=tmp_path)
    with pytest.raises(CgdslError) as info:
        interp.run_source('cage = import_mesh("cages/missing.obj");\n', "g.cg", tmp_path / "g.cg")
    assert render_error(info.value, interp.sources) == f"""\
g.cg:1:8: error: no such file: cages/missing.obj (looked in {tmp_path})
    1 | cage = import_mesh("cages/missing.obj");
      |        ^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^^"""
