"""The OpenSCAD tokenizer and parser (cgdsl/scad/parser.py): its own grammar, not lark's."""

from __future__ import annotations

import pytest

from cgdsl.scad import syntax as s
from cgdsl.scad.parser import parse_scad, tokenize
from cgdsl.scad.syntax import TranslateError


def test_tokens_comments_paths_and_digit_led_names() -> None:
    toks = tokenize('// c\n/* b\n */ use <lib/a b.scad>\n2d = .5e1; $fn=3;', "f.scad")
    kinds = [(t.kind, t.text) for t in toks]
    assert kinds[:3] == [("kw", "use"), ("path", "lib/a b.scad"), ("id", "2d")]
    num = next(t for t in toks if t.kind == "num")
    assert num.value == 5.0 and (num.line, num.col) == (4, 6)
    assert ("id", "$fn") in kinds


def test_string_escapes() -> None:
    [st] = parse_scad('x = "a\\tb\\\\\\"\\x41\\u00e9";', "f.scad")
    assert isinstance(st, s.Assign) and st.value == s.Str(st.value.span, 'a\tb\\"A\u00e9')


def test_precedence_follows_openscad() -> None:
    [st] = parse_scad("x = !a == b || -2 ^ 2 * 3 < 4 ? 1 : 2;", "f.scad")
    cond = st.value
    assert isinstance(cond, s.Cond)
    top = cond.cond
    assert isinstance(top, s.BinOp) and top.op == "||"
    eq = top.left
    assert eq.op == "==" and isinstance(eq.left, s.Unary) and eq.left.op == "!"
    lt = top.right
    assert lt.op == "<"
    mul = lt.left
    assert mul.op == "*" and isinstance(mul.left, s.Unary)  # -(2 ^ 2) * 3
    assert isinstance(mul.left.operand, s.BinOp) and mul.left.operand.op == "^"


def test_statements_modules_modifiers_and_comprehensions() -> None:
    prog = parse_scad("""
        module m(a, b = 2) { children(); }
        function f(x) = [for (i = [0 : x]) if (i > 1) i else each [i, -i]];
        #translate([1, 0]) { m(1) cube(1); %sphere(); }
        if (true) cube(); else { sphere(); }
        for (i = [0 : 2 : 10], j = [1, 2]) echo(i);
    """, "f.scad")
    kinds = [type(p).__name__ for p in prog]
    assert kinds == ["ModuleDef", "FunctionDef", "Instance", "IfStmt", "Instance"]
    inst = prog[2]
    assert inst.modifiers == "#" and inst.name == "translate" and len(inst.children) == 2
    assert inst.children[1].modifiers == "%"
    comp = prog[1].body.items[0]
    assert isinstance(comp, s.CompFor) and isinstance(comp.body, s.CompIf)
    assert isinstance(comp.body.other, s.CompEach)
    rng = prog[4].args[0].value
    assert isinstance(rng, s.RangeE) and rng.step is not None


@pytest.mark.parametrize("source, line, column, text", [
    ("cube(1", 1, 7, "expected `)`"),
    ("module m( { }", 1, 11, "expected a name"),
    ("x = 1 +;", 1, 8, "unexpected `;`"),
    ("a = 1;\n/* open", 2, 1, "unterminated comment"),
    ("x = @;", 1, 5, "unexpected character"),
])
def test_syntax_errors_have_positions(source: str, line: int, column: int, text: str) -> None:
    with pytest.raises(TranslateError) as err:
        parse_scad(source, "f.scad")
    assert text in err.value.message
    assert (err.value.span.line, err.value.span.column) == (line, column)
