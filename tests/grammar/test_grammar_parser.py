"""Parser tests: fragments parse to the expected AST (spans excluded from equality)."""

from __future__ import annotations

import pytest

from cgdsl.errors import Span, SyntaxError_
from cgdsl.grammar import ast as A
from cgdsl.grammar.parser import parse, parse_expression, parse_statement


def N(v: float) -> A.Number:
    return A.Number(float(v))


def V(name: str) -> A.Name:
    return A.Name(name)


def pos(e: A.Expr) -> A.Arg:
    return A.Arg(None, e)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("1e-3", N(1e-3)),
        (".5", N(0.5)),
        ("2.", N(2.0)),
        ('"a\\n\\"b\\""', A.String('a\n"b"')),
        ("true", A.Bool(True)),
        ("undef", A.Undef()),
        ("[]", A.ListLit(())),
        ("[1, 2,]", A.ListLit((N(1), N(2)))),
        ("[0 : 3]", A.Range(N(0), None, N(3))),
        ("[0 : 0.5 : 3]", A.Range(N(0), N(0.5), N(3))),
        # precedence: * over +, ^ over unary minus, ^ right-associative
        ("1 + 2 * 3", A.Binary("+", N(1), A.Binary("*", N(2), N(3)))),
        ("-2 ^ 2", A.Unary("-", A.Binary("^", N(2), N(2)))),
        ("2 ^ 3 ^ 2", A.Binary("^", N(2), A.Binary("^", N(3), N(2)))),
        ("1 - 2 - 3", A.Binary("-", A.Binary("-", N(1), N(2)), N(3))),
        ("a - b & c", A.Binary("-", V("a"), A.Binary("&", V("b"), V("c")))),
        ("a < b == c", None),  # comparisons do not chain: syntax error below
        ("!a && b || c", A.Logical("||", A.Logical("&&", A.Unary("!", V("a")), V("b")), V("c"))),
        ("a ? b : c ? d : e",
         A.Conditional(V("a"), V("b"), A.Conditional(V("c"), V("d"), V("e")))),
        ("a.b[1](2)",
         A.Call(A.Index(A.Member(V("a"), "b"), N(1)), (pos(N(2)),))),
        ("f(1, k = 2)", A.Call(V("f"), (pos(N(1)), A.Arg("k", N(2))))),
        ("(k, i) -> k * i", A.Lambda(("k", "i"), A.Binary("*", V("k"), V("i")))),
        ("x -> y -> x", A.Lambda(("x",), A.Lambda(("y",), V("x")))),
        ("() -> 1", A.Lambda((), N(1))),
        ("(a) + 1", A.Binary("+", V("a"), N(1))),
        ("let (a = 1, b = a) b",
         A.Let((A.Binding("a", N(1)), A.Binding("b", V("a"))), V("b"))),
        ("[for (i = [0:2]) if (i > 0) i]",
         A.Comprehension(A.CompFor((A.Binding("i", A.Range(N(0), None, N(2))),),
                                   A.CompIf(A.Compare(">", V("i"), N(0)), V("i"))))),
        ("[1, 2][0]", A.Index(A.ListLit((N(1), N(2))), N(0))),
        # transform chains: the right side becomes the last positional argument
        ("translate(v) rotate(a) cube(1)",
         A.Call(V("translate"), (pos(V("v")), pos(
             A.Call(V("rotate"), (pos(V("a")), pos(A.Call(V("cube"), (pos(N(1)),)))), True))),
             True)),
        ("f(x)[0]", A.Index(A.Call(V("f"), (pos(V("x")),)), N(0))),
        ("f(a) x ^ 2", A.Binary("^", A.Call(V("f"), (pos(V("a")), pos(V("x"))), True), N(2))),
        # `!` is looser than comparisons, tighter than `&&`
        ("!a == b", A.Unary("!", A.Compare("==", V("a"), V("b")))),
        ("!a && b", A.Logical("&&", A.Unary("!", V("a")), V("b"))),
    ],
)
def test_expression_fragments(text: str, expected: A.Expr | None) -> None:
    if expected is None:
        with pytest.raises(SyntaxError_):
            parse_expression(text)
        return
    assert parse_expression(text) == expected


def test_statements() -> None:
    prog = parse(
        """
        // line comment
        param width = 60;   /* block
        comment */
        function f(a, b = 2) = a + b;
        import "lib/parts.cg" as parts;
        x = f(1);
        echo(x);
        """
    )
    assert prog.statements == (
        A.ParamDecl("width", N(60)),
        A.FunctionDef("f", (A.FParam("a", None), A.FParam("b", N(2))),
                      A.Binary("+", V("a"), V("b"))),
        A.Import("lib/parts.cg", "parts"),
        A.Assign("x", A.Call(V("f"), (pos(N(1)),))),
        A.ExprStmt(A.Call(V("echo"), (pos(V("x")),))),
    )
    assert parse_statement("y = 2;") == A.Assign("y", N(2))


def test_spans_are_one_based_end_exclusive() -> None:
    prog = parse("x = 1;\nyy = foo(2);", file="s.cg")
    call = prog.statements[1].value
    assert call.span == Span("s.cg", 2, 6, 2, 12)
    assert call.func.span == Span("s.cg", 2, 6, 2, 9)
    assert prog.statements[0].span == Span("s.cg", 1, 1, 1, 7)


def test_span_excluded_from_equality() -> None:
    assert parse_expression("1 +   2") == parse_expression("1+2")


def test_keywords_are_not_names() -> None:
    with pytest.raises(SyntaxError_):
        parse("for = 1;")
    # but names that merely start with a keyword are fine
    assert parse("format = 1;").statements[0] == A.Assign("format", N(1))


@pytest.mark.parametrize(
    "text, message, line, column",
    [
        ("x = ;", "unexpected `;`, expected an expression", 1, 5),
        ("x = 1\ny = 2;", "expected `;` at the end of this line", 1, 6),
        ("x = (1;", "unexpected `;`, expected `)`", 1, 7),
        ("x = 1 @ 2;", "unexpected character `@`", 1, 7),
        ('x = "abc;', "unterminated string", 1, 5),
        ("x = 1", "unexpected end of file, expected `;`", 1, 6),
        ("f(a = 1, 2);", "positional argument after a named argument", 1, 10),
        ('x = "\\q";', "unknown escape `\\q` in string", 1, 6),
        ("function f(a, a) = 1;", "parameter `a` appears twice", 1, 15),
        # only tokens that really continue the input are listed (not LALR-merged sets)
        ("x = a b;", "unexpected name `b`, expected `;` or an operator", 1, 7),
        ("x = f(1 2);", "unexpected number `2`, expected `)`, `,` or an operator", 1, 9),
        ("function f(a b) = 1;", "unexpected name `b`, expected `)`, `,` or `=`", 1, 14),
        ("x = [for (i = [0:3]) if i i];", "unexpected name `i`, expected `(`", 1, 25),
        ("for = 1;", "`for` is a reserved word and cannot be used as a name", 1, 1),
    ],
)
def test_syntax_errors(text: str, message: str, line: int, column: int) -> None:
    with pytest.raises(SyntaxError_) as info:
        parse(text, file="e.cg")
    assert info.value.message == message
    assert (info.value.span.line, info.value.span.column) == (line, column)


def test_deep_nesting_is_a_syntax_error_not_a_crash() -> None:
    text = "x = " + "(" * 5000 + "1" + ")" * 5000 + ";"
    try:
        prog = parse(text)
    except SyntaxError_ as exc:
        assert "nested too deeply" in exc.message
    else:
        assert prog.statements[0].value == N(1)


def test_openscad_statement_habits_get_a_hint() -> None:
    for text in ("if (x) y = 3;", "x = 1;\nfor (i = [0:3]) echo(i);"):
        with pytest.raises(SyntaxError_) as info:
            parse(text)
        assert "statement: use `cond ? a : b`" in info.value.hint


@pytest.mark.parametrize(
    "text, hint",
    [
        ("x = 'a';", 'strings use double quotes: "text"'),
        ("x = 1; # note", "comments are // to the end of the line, or /* ... */"),
        ("union() { cube(1); }", None),  # OpenSCAD block syntax
    ],
)
def test_foreign_characters_get_hints(text: str, hint: str | None) -> None:
    with pytest.raises(SyntaxError_) as info:
        parse(text)
    if hint is not None:
        assert info.value.hint == hint
    else:
        assert info.value.hint and "no blocks" in info.value.hint
