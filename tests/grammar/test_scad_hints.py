"""Golden diagnostics for OpenSCAD habits (cgdsl/grammar/scad_hints.py and the evaluator's
OpenSCAD hints): the whole text a user sees."""

from __future__ import annotations

import pytest

from cgdsl.errors import CgdslError
from cgdsl.eval.diagnostics import render_error
from cgdsl.eval.evaluator import Interpreter

GOLDEN = [
    ("for_statement", "for (i = [0 : 3]) translate([i, 0, 0]) cube(1);\n", """\
g.cg:1:1: error: `for` is a reserved word and cannot be used as a name
    1 | for (i = [0 : 3]) translate([i, 0, 0]) cube(1);
      | ^^^
      = hint: there is no `for` statement: use `cond ? a : b` for a choice and `[for (i = list) ...]` for a list; for parts, union the list: `union([for (i = [0 : 3]) translate([i * 10, 0, 0]) cube(2)])`"""),  # noqa: E501
    ("if_statement", "x = 1;\nif (x > 0) cube(1);\n", """\
g.cg:2:1: error: `if` is a reserved word and cannot be used as a name
    2 | if (x > 0) cube(1);
      | ^^
      = hint: there is no `if` statement: use `cond ? a : b` for a choice and `[for (i = list) ...]` for a list (in a module body, `cond ? part : undef` adds a part or nothing)"""),  # noqa: E501
    ("block", "union() { cube(1); sphere(1); }\n", """\
g.cg:1:9: error: unexpected `{`, expected `;`, a name or an operator
    1 | union() { cube(1); sphere(1); }
      |         ^
      = hint: there are no blocks outside module bodies: union several parts with `union(a, b)` (or `a + b`); a module takes several children as `m(children = [a, b])`; a module body is `module m() { ... }`"""),  # noqa: E501
    ("highlight_modifier", "#cube(1);\n", """\
g.cg:1:1: error: unexpected character `#`
    1 | #cube(1);
      | ^
      = hint: `#` is OpenSCAD's highlight modifier; .cg has no modifiers: remove it (export the part on its own to look at it)"""),  # noqa: E501
    ("background_modifier", "a = 1;\n%cube(1);\n", """\
g.cg:2:1: error: unexpected `%`, expected an expression, `function`, `module`, `param` or end of file
    2 | %cube(1);
      | ^
      = hint: `%` is OpenSCAD's background modifier; .cg has no modifiers: remove it (a part that is not exported is not written)"""),  # noqa: E501
    ("disable_modifier", "*cube(1);\n", """\
g.cg:1:1: error: unexpected `*`, expected an expression, `function`, `module`, `param` or end of file
    1 | *cube(1);
      | ^
      = hint: `*` is OpenSCAD's disable modifier; .cg has no modifiers: comment the statement out with //"""),  # noqa: E501
    ("root_modifier", "!cube(1);\n", """\
g.cg:1:1: error: `!` negates a bool, got a Solid
    1 | !cube(1);
      | ^^^^^^^^
      = hint: `!` is OpenSCAD's root modifier; .cg has no modifiers: remove it (export only this part to look at it alone)"""),  # noqa: E501
    ("use", "use <MCAD/gears.scad>\n", """\
g.cg:1:21: error: unexpected `>`, expected `;` or an operator
    1 | use <MCAD/gears.scad>
      |                     ^
      = hint: there is no `use <file>`: write `import "lib.cg" as lib;` and call lib.name(...) (translate .scad libraries with `cgdsl from-scad`)"""),  # noqa: E501
    ("intersection_for", "x = intersection_for(i = [0 : 2]) cube(1);\n", """\
g.cg:1:5: error: unknown name `intersection_for`
    1 | x = intersection_for(i = [0 : 2]) cube(1);
      |     ^^^^^^^^^^^^^^^^
      = hint: OpenSCAD's intersection_for is `intersection([for (i = list) part(i)])` here"""),  # noqa: E501
    ("colour_is_color", 'x = colour("red") cube(1);\n', """\
g.cg:1:5: error: unknown name `colour`
    1 | x = colour("red") cube(1);
      |     ^^^^^^
      = hint: did you mean `color`?"""),  # noqa: E501
    ("close_typo", "x = cylnder(h = 2);\n", """\
g.cg:1:5: error: unknown name `cylnder`
    1 | x = cylnder(h = 2);
      |     ^^^^^^^
      = hint: did you mean `cylinder`?"""),  # noqa: E501
    ("short_name_one_edit", "x = sqre(2);\n", """\
g.cg:1:5: error: unknown name `sqre`
    1 | x = sqre(2);
      |     ^^^^
      = hint: did you mean `sqrt`?"""),  # noqa: E501
    ("module_children_outside", "x = children();\n", """\
g.cg:1:5: error: children() is only available inside a module body
    1 | x = children();
      |     ^^^^^^^^^^
      = hint: define a module: module m(r) { translate([r, 0]) children(); }"""),  # noqa: E501
]


@pytest.mark.parametrize("name, source, expected", GOLDEN, ids=[g[0] for g in GOLDEN])
def test_golden(name: str, source: str, expected: str) -> None:
    interp = Interpreter()
    with pytest.raises(CgdslError) as info:
        interp.run_source(source, "g.cg")
    assert render_error(info.value, interp.sources) == expected


@pytest.mark.parametrize("name, candidates, expected", [
    ("color", ["floor", "cos"], None),
    ("square", ["sqrt"], None),
    ("widht", ["width"], "width"),
    ("dd", ["d"], "d"),
    ("Cube", ["cube"], "cube"),
    ("x", ["y"], None),
    ("transalte", ["translate", "rotate"], "translate"),
    ("linear_extude", ["linear_extrude", "rotate_extrude"], "linear_extrude"),
    ("rotat", ["rotate", "round"], "rotate"),
])
def test_did_you_mean_only_for_close_names(name, candidates, expected) -> None:
    from cgdsl.eval.registry import did_you_mean

    hint = did_you_mean(name, candidates)
    assert hint == (None if expected is None else f"did you mean `{expected}`?")


@pytest.mark.parametrize("source, hint_part", [
    ("module m() cube(1);\nfunction m() = 1;\n", "share one namespace"),
    ("x = rotate(45, [0, 0, 0]) cube(1);\n", "OpenSCAD leaves the object unrotated"),
    ('x = import("lib.scad");\n', "cgdsl from-scad"),
    ("x = [1, 2, 3];\ny = x[5];\n", None),
    ("f = function (x) x + 1;\n", "is a lambda here: `(x) -> x + 1`"),
])
def test_more_openscad_hints(source: str, hint_part: str | None) -> None:
    interp = Interpreter()
    with pytest.raises(CgdslError) as info:
        interp.run_source(source, "g.cg")
    if hint_part is None:
        assert "out of range" in info.value.message
    else:
        assert hint_part in (info.value.hint or "")
