"""cgdsl.grammar.fast_parser: the hand-written parser builds the AST lark's path builds
(node for node, every span included) on every input lark takes, and takes no input lark
refuses, so that errors (lark's path) keep their messages and positions."""

from __future__ import annotations

import dataclasses
import random
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from lark import Lark, Tree

from cgdsl.errors import SyntaxError_
from cgdsl.grammar import ast, fast_parser, size
from cgdsl.grammar.parser import LARK_OPTIONS, grammar_text, parse, parse_with_lark

ROOT = Path(__file__).resolve().parents[2]
MODELS = sorted((ROOT / "models").glob("*.cg"))
DOCS = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]


def diff(a: Any, b: Any, path: str = "") -> str | None:
    """Where two ASTs differ (types, fields, spans), or None."""
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, tuple):
        if len(a) != len(b):
            return f"{path}: {len(a)} vs {len(b)} items"
        for k, (x, y) in enumerate(zip(a, b)):
            found = diff(x, y, f"{path}[{k}]")
            if found:
                return found
        return None
    if isinstance(a, ast.Node):
        for f in dataclasses.fields(a):
            found = diff(getattr(a, f.name), getattr(b, f.name),
                         f"{path}.{type(a).__name__}.{f.name}")
            if found:
                return found
        return None
    return None if a == b else f"{path}: {a!r} vs {b!r}"


def outcome(text: str, start: str = "start") -> tuple[str, Any]:
    """("same", ast) when both parsers give the same AST, ("error", message) when both
    refuse; anything else fails the test."""
    try:
        reference = parse_with_lark(text, "t.cg", start)
    except SyntaxError_ as exc:
        reference = exc
    try:  # (parse_with_lark, as parse, turns \r\n and \r into \n first)
        fast = fast_parser.parse_fast(re.sub(r"\r\n?", "\n", text), "t.cg", start)
    except fast_parser.Fallback:
        fast = None
    if isinstance(reference, SyntaxError_):
        assert fast is None, f"fast parser took what lark refuses ({reference}): {text!r}"
        return "error", reference.message
    assert fast is not None, f"fast parser refused what lark takes: {text!r}"
    found = diff(fast, reference)
    assert found is None, f"{found} in {text!r}"
    return "same", fast


def fenced_blocks() -> list[tuple[str, str]]:
    out = []
    for path in DOCS:
        blocks = re.findall(r"```[a-z]*\n(.*?)```", path.read_text(encoding="utf-8"), re.S)
        out += [(f"{path.name}#{k}", b) for k, b in enumerate(blocks)]
    return out


@pytest.mark.parametrize("path", MODELS, ids=[p.name for p in MODELS])
def test_models(path: Path) -> None:
    assert outcome(path.read_text(encoding="utf-8"))[0] == "same"


def test_docs_examples() -> None:
    blocks = fenced_blocks()
    results = [outcome(text)[0] for _, text in blocks]
    # the blocks that are scripts parse (others are shell sessions or tables)
    scripts = [k for k, (_, text) in enumerate(blocks) if re.match(r"// \w+\.cg", text)]
    assert scripts and all(results[k] == "same" for k in scripts)


def test_fuzz_generated_scripts() -> None:
    from fuzz import cases

    kinds = {outcome(cases.script_case(seed % 7, seed).text)[0] for seed in range(2000)}
    assert kinds == {"same", "error"}


def test_fuzz_mutated_models() -> None:
    from fuzz import cases

    kinds = [outcome(cases.mutation_case(0, k).text)[0] for k in range(150)]
    assert kinds.count("error") > 30 and kinds.count("same") > 30


# One or more fragments per rule and alternative of cg.lark (checked below: together they
# use every rule and alias of the grammar).
PROGRAMS = [
    "",
    "// only a comment\n/* and a block\n comment */\n",
    "x = 1;",
    "param p = 2 * PI;",
    "function f(a, b = 2,) = a + b;\nfunction g() = 1;",
    'import "lib.cg" as lib;',
    "f(1);",
    "module m(a, b = 1) { x = a; function h(t) = t; cube(x); }\nmodule n() cube(1);",
    "module e() { }\nmodule k() x = 1;\nmodule j() function q() = 2;",
    "y = a.for + a.if.$fn + b.true;",
    "$fn = 32; z = $children;",
    "v = translate([1, 2, 3]) rotate(a = 90) cube(2);",
    "w = t(1) a[0].b(2) c ^ 2;",
    "w = t(1)(2) x;",
    'i = import("part.stl"); j = import("a")(1) b; k = t(1) import("x");',
    "l = (f)(1)[2].c; m = [1, 2][0]; n = \"ab\"[1]; o = (a + b).c;",
    "p = -a ^ -b ^ c; q = --x; r = +x * -y % z & w / 2;",
    "s = !a == b && !!c || d != e; t = a < b; u = a >= b ? 1 : a <= c;",
    "c = a ? b : c ? d : e; d = (a ? b : c) ? (d) : ((e));",
    "g = x -> x * 2; h = (a, b) -> a + b; k = () -> 1; m = (\n a ,\n b\n) -> a;",
    "n = x -> y -> x ? y : 0; o = f(x -> x, y = (a) -> a);",
    "l = let (a = 1, b = a + 1,) a * b; l2 = let (a = 1) let (b = 2) a ? b : 0;",
    "r = [0 : 9]; r2 = [0 : 0.5 : 2]; r3 = [a ? b : c : d];",
    "e = []; e2 = [1, 2, 3,]; e3 = [each a, b, each [1, 2]];",
    "n = 1.5e3 + .5 + 1. + 2E-2 + 007;",
    's = "a\\n\\t\\r\\\\\\"\\0b" + "plain";',
    "t = true; f = false; u = undef;",
    "c1 = [for (i = [0 : 3]) i];\nc2 = [for (i = a, j = b,) [i, j]];",
    "c3 = [for (i = a) if (i > 1) i];\nc4 = [for (i = a) if (i) 1 else 2];",
    "c5 = [for (i = a) if (i) if (j) 1 else 2];",
    "c6 = [for (i = a) if (i) if (j) 1 else 2 else 3];",
    "c7 = [for (i = a) if (i) for (j = b) if (j) 1 else 2 else 3];",
    "c8 = [for (i = a) if (i) each x else each y];",
    "c9 = [for (i = a) let (j = i * 2) j];",
    "c10 = [for (i = a) let (j = i) if (j) j];",
    "c11 = [for (i = a) let (j = i) for (k = j) k];",
    "c12 = [for (i = a) let (j = i) each j];",
    "c13 = [for (i = a) let (j = i) let (k = j) if (k) k else 0];",
    "c14 = [for (i = a) let (j = i) let (k = j) k];",
    "c15 = [for (i = a) if (i) let (j = i) j else 0];",
    "c16 = [for (i = a) each [i, i]]; c17 = [for (i = a) for (j = b) [i, j]];",
    "c18 = [for (i = a) if (i) 1 else if (j) 2 else 3];",
    "c19 = [for (i = a) if (i) for (j = b) j else 3];",
    "c20 = [for (i = a) if (x) if (y) for (j = b) if (z) 1 else 2 else 3 else 4];",
    "x = 1; // trailing comment",
    "x = 1 /* inside */ + /* and\n across lines */ 2;",
    "a = f(\n  1,\n  b = 2,\n);",
    "echo(x -> (a) -> [a, x]);",
    "q = a.b.c(1)(2) d.e[3];",
    "x = 1;\r\ny = [1,\r 2];\r\n",
]
EXPRESSIONS = ["a.b(1)[2] ^ -3 ? [for (i = x) i] : f", "(1)", "((x + 1))", "x -> x",
               "let (a = 1) a", "import(\"a\")", "t(1) c(2)"]
STATEMENTS = ["param p = 2 * PI;", "module m() { }", "x = 1;", "f(1);", 'import "a" as b;']


@pytest.mark.parametrize("text", PROGRAMS)
def test_fragments(text: str) -> None:
    assert outcome(text)[0] == "same"


@pytest.mark.parametrize("start, text", [("expr", t) for t in EXPRESSIONS]
                         + [("statement", t) for t in STATEMENTS])
def test_fragments_with_other_starts(start: str, text: str) -> None:
    assert outcome(text, start)[0] == "same"


def test_fragments_use_every_rule_of_the_grammar() -> None:
    """With `?` inlining removed (a tree-shaping option only), the lark trees of the
    fragments show every rule and alias of cg.lark."""
    text = grammar_text()
    plain = re.sub(r"^\?", "", text, flags=re.M)
    lark = Lark(plain, **LARK_OPTIONS)
    wanted = {r.alias or r.origin.name for r in lark.rules
              if not str(r.origin.name).startswith("_")}
    seen: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, Tree):
            seen.add(str(node.data))
            for c in node.children:
                walk(c)

    for t in PROGRAMS:
        walk(lark.parse(t, start="start"))
    for t in EXPRESSIONS:
        walk(lark.parse(t, start="expr"))
    missing = {str(w) for w in wanted} - seen
    assert not missing, missing


# Syntax errors and what lark's path refuses after parsing (reserved words, escapes...).
BROKEN = [
    "x = 1", "x = (1 + ;", "x = [1, 2", "function f(a, b) = a +* b;", "x = 'a';",
    "for (i = [0:3]) x = i;", "y = f(1,, 2);", "z = 1 ? 2;", "w = x.;", 'import "a.cg" as ;',
    "v = [for (i = [0 : 3]) if i];", "u = let (a = 1 b = 2) a;", "for = 1;", "x = if;",
    "f(for = 1);", "x = for -> 1;", "x = (a, if) -> a;", "x = (a, a) -> a;",
    "function f(a, a) = 1;", "module m(children) x = 1;", "module m(a, a) { }",
    'x = "\\q";', "x = 1e999;", "x = f(a = 1, 2);", "x = a < b < c;", "x = a == !b;",
    "x = 1 + !a;", "x = -(a) -> a;", "x = f(1) true;", "x = (f)(1) g(2);",
    'x = import("a") b;', "x = [each a : b];", "x = [a, for (i = b) i];",
    "x = [for (i = a) if (i) let (j = 1) j else 2 else 3];",
    "x = [for (i = a) if (i) let (j = 1) if (j) 1 else 2 else 3];",
    "module m() { param p = 1; }", 'module m() import "a" as b;',
    "module m() { module n() x = 1; }",
    "x = 1;;", "x = a.5;", "x = 1.x;", "x = $ 1;", "x = @;", "x = 1 # 2;", "x = \"abc;",
    "x = /* open", "x -> 1 = 2;", "x = 1 + a->b;", "x = 5->3;", "param = 1;", "x = f(1)\ny = 2;",
    "x = {1};", "x = [1 2];", "x = a ? b;", "x = let a = 1;", "x = [for i = a i];", "\x00",
    "x = 1;\n\u00e9 = 2;", 'x = "a\rb";', 'x = "a\\\nb";',
    "x = a..b;", "x = a.$;", "x = 1 ^ ^ 2;", "x = ();",
]


@pytest.mark.parametrize("text", BROKEN)
def test_broken_inputs_keep_lark_messages(text: str) -> None:
    assert outcome(text)[0] == "error"
    with pytest.raises(SyntaxError_) as got:
        parse(text, "t.cg")
    with pytest.raises(SyntaxError_) as want:
        parse_with_lark(text, "t.cg")
    g, w = got.value, want.value
    assert (g.message, g.span, g.hint) == (w.message, w.span, w.hint)


def test_random_programs_and_their_mutations() -> None:
    """Grammar-driven random programs (random spacing, comments and brackets), and copies
    with one token deleted, doubled or swapped: same AST or both refuse."""
    rng = random.Random("fast-parser")
    kinds = []
    for _ in range(400):
        text = _program(rng)
        kinds.append(outcome(text)[0])
        toks = re.findall(r"\w+|\S", text)
        for _ in range(3):
            k = rng.randrange(len(toks))
            mutated = list(toks)
            op = rng.random()
            if op < 0.4:
                del mutated[k]
            elif op < 0.7:
                mutated.insert(k, mutated[k])
            else:
                mutated[k] = rng.choice(["(", ")", "[", "]", ",", ";", "=", "->", "else",
                                         "each", "?", ":", "!", ".", "for", "let", "x"])
            kinds.append(outcome(" ".join(mutated))[0])
    # (the generator is loose: some programs are refused by both, e.g. `a < b == c`)
    assert kinds[::4].count("same") > 150 and kinds.count("same") > 300
    assert kinds.count("error") > 300


def _expr(rng: random.Random, depth: int) -> str:
    r = rng.random()
    if depth > 3 or r < 0.2:
        return rng.choice(["a", "b1", "$fn", "2", "0.5", "1e3", '"s"', "true", "undef",
                           "[]", "[1, 2]", "x.y"])
    if r < 0.3:  # a run of arithmetic operators (mixed precedence), then maybe more
        out = _operand(rng, depth)
        for _ in range(rng.randrange(1, 4)):
            out += f" {rng.choice(['+', '-', '*', '/', '%', '&', '^'])} {_operand(rng, depth)}"
        if rng.random() < 0.5:
            out += f" {rng.choice(['==', '<', '>=', '!='])} {_operand(rng, depth)}"
        if rng.random() < 0.3:
            out = f"{rng.choice(['', '!'])}{out} {rng.choice(['&&', '||'])} !{_operand(rng, depth)}"
        return out
    if r < 0.42:
        return rng.choice(["-", "!", "+", "--"]) + _atom(rng, depth)
    if r < 0.5:
        return f"{_expr(rng, depth + 1)} ? {_expr(rng, depth + 1)} : {_expr(rng, depth + 1)}"
    if r < 0.58:
        return rng.choice(["x -> ", "(p, q) -> ", "() -> "]) + _expr(rng, depth + 1)
    if r < 0.64:
        return f"let (t = {_expr(rng, depth + 1)}) {_expr(rng, depth + 1)}"
    if r < 0.72:
        return _call(rng, depth) + (" " + _call(rng, depth) if rng.random() < 0.4 else "")
    if r < 0.8:
        return f"[for (i = {_atom(rng, depth)}) {_tail(rng, depth + 1)}]"
    if r < 0.86:
        return f"[{_expr(rng, depth + 1)} : {_expr(rng, depth + 1)}]"
    if r < 0.93:
        return f"{_atom(rng, depth)}[{_expr(rng, depth + 1)}]"
    return f"({_expr(rng, depth + 1)})"


def _operand(rng: random.Random, depth: int) -> str:
    r = rng.random()
    if r < 0.5:
        return rng.choice(["a", "2", "-b", "f(1)", "x.y", "v[0]", "(p)", "t(1) c"])
    return _atom(rng, depth)


def _atom(rng: random.Random, depth: int) -> str:
    return rng.choice(["a", "(a + 1)", "[1, 2]", "f(1)", '"t"', "3"]) if depth > 2 \
        else f"({_expr(rng, depth + 1)})"


def _call(rng: random.Random, depth: int) -> str:
    args = [_expr(rng, depth + 1) for _ in range(rng.randrange(3))]
    if rng.random() < 0.4:
        args.append(f"k = {_expr(rng, depth + 1)}")
    return f"{rng.choice(['f', 'g.h', 'm[0]'])}({', '.join(args)})"


def _tail(rng: random.Random, depth: int) -> str:
    r = rng.random()
    if depth > 4 or r < 0.3:
        return _expr(rng, depth + 1)
    if r < 0.45:
        return f"for (j = {_atom(rng, depth)}) {_tail(rng, depth + 1)}"
    if r < 0.6:
        return f"if ({_expr(rng, depth + 1)}) {_tail(rng, depth + 1)}"
    if r < 0.75:
        return f"if (c) {_tail(rng, depth + 1)} else {_tail(rng, depth + 1)}"
    if r < 0.88:
        return f"let (u = 1) {_tail(rng, depth + 1)}"
    return f"each {_atom(rng, depth)}"


def _program(rng: random.Random) -> str:
    lines = []
    for k in range(rng.randrange(1, 5)):
        r = rng.random()
        e = _expr(rng, 0)
        if r < 0.5:
            lines.append(f"v{k} = {e};")
        elif r < 0.65:
            lines.append(f"function f{k}(a, b = {_expr(rng, 2)}) = {e};")
        elif r < 0.75:
            lines.append(f"param p{k} = {e};")
        elif r < 0.85:
            lines.append(f"module m{k}(a) {{ w = {e}; cube(w); }}")
        else:
            lines.append(f"{e};")
    text = "\n".join(lines)
    # random spacing and comments between tokens
    # (a lambda head stays whole: `(a, b) ->` takes no comment inside)
    pieces = re.findall(r'\w+ ->|\([\w, ]*\) ->|"[^"]*"|\$?\w+(?:\.\d+)?|&&|\|\||[=!<>]=|\S',
                        text)
    out = []
    for p in pieces:
        out.append(p)
        r = rng.random()
        out.append(" " if r < 0.8 else "\n" if r < 0.9 else " /* c */ " if r < 0.95
                   else " // c\n")
    return "".join(out)


def test_size_guard_answers_the_same() -> None:
    chain = "a = 1;\nb = 1" + " + 1" * 2500 + ";\n"
    deep = "a = " + "f(" * 1200 + ")" * 1200 + ";\n"
    nested = "a = " + "[" * 300 + "]" * 300 + ";\n"   # deep for the fast parser, not lark
    parens = "a = " + "(" * 900 + "1" + ")" * 900 + ";\n"
    for text in (chain, deep):
        with pytest.raises(SyntaxError_) as got:
            parse(text, "t.cg")
        with pytest.raises(SyntaxError_) as want:
            parse_with_lark(text, "t.cg")
        assert (got.value.message, got.value.span) == (want.value.message, want.value.span)
    assert "too long" in _message(chain) and "nested too deeply" in _message(deep)
    for text in (nested, parens):
        assert diff(parse(text, "t.cg"), parse_with_lark(text, "t.cg")) is None
    # longer than the token limit: refused at the same token as before
    huge = "x = [" + ", ".join(["7"] * (size.MAX_TOKENS // 2 + 10)) + "];\n"
    with pytest.raises(SyntaxError_) as got:
        parse(huge, "t.cg")
    with pytest.raises(SyntaxError_) as want:
        size.scan(huge, "t.cg")
    assert "too long" in got.value.message and got.value.span == want.value.span


def _message(text: str) -> str:
    try:
        parse(text, "t.cg")
    except SyntaxError_ as exc:
        return exc.message
    return ""


def test_the_fast_path_is_taken(monkeypatch: pytest.MonkeyPatch) -> None:
    """Valid scripts never reach lark (whose time this parser saves)."""
    def refuse(*_: Any, **__: Any) -> Any:
        raise AssertionError("lark path used")

    monkeypatch.setattr(Lark, "parse", refuse)
    for path in MODELS:
        parse(path.read_text(encoding="utf-8"), path.name)
    with pytest.raises(AssertionError):
        parse("x = ;", "t.cg")


def test_valid_scripts_import_no_lark() -> None:
    """lark (~25 ms of start-up) is imported only for what the fast parser refuses."""
    code = ("import sys; from pathlib import Path; from cgdsl.grammar.parser import parse\n"
            "for p in sorted(Path('models').glob('*.cg')): parse(p.read_text(), p.name)\n"
            "before = 'lark' in sys.modules\n"
            "try:\n    parse('x = ;')\nexcept Exception as e:\n    print(type(e).__name__)\n"
            "print(before, 'lark' in sys.modules)")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert run.stdout.split() == ["SyntaxError_", "False", "True"], run.stderr
