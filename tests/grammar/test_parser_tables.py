"""The pregenerated LALR tables (cgdsl/grammar/parser_tables.py, lalr_tables.py) are the
grammar's: a parser loaded from them and one lark builds from cg.lark give the same trees,
positions and syntax errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedInput

from cgdsl.grammar import lalr_tables
from cgdsl.grammar.parser import LARK_OPTIONS, grammar_text
from cgdsl.grammar.parser_tables import grammar_key, load_parser

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted((ROOT / "models").glob("*.cg"))
BROKEN = [
    "x = 1",
    "x = (1 + ;",
    "x = [1, 2",
    "function f(a, b) = a +* b;",
    "x = 'a';",
    "for (i = [0:3]) x = i;",
    "y = f(1,, 2);",
    "z = 1 ? 2;",
    "w = x.;",
    'import "a.cg" as ;',
    "v = [for (i = [0 : 3]) if i];",
    "u = let (a = 1 b = 2) a;",
]


@pytest.fixture(scope="module")
def parsers() -> tuple[Lark, Lark]:
    built = Lark(grammar_text(), **LARK_OPTIONS)
    loaded = load_parser(grammar_text(), LARK_OPTIONS)
    return built, loaded


def shape(node: Any) -> Any:
    """A tree as nested tuples with every position (lark's Tree equality ignores them)."""
    if isinstance(node, Token):
        return ("tok", node.type, str(node), node.line, node.column, node.end_line,
                node.end_column)
    if isinstance(node, Tree):
        m = node.meta
        where = () if getattr(m, "empty", True) else (m.line, m.column, m.end_line,
                                                      m.end_column)
        return (str(node.data), where, tuple(shape(c) for c in node.children))
    return node  # None placeholders


def test_tables_match_the_grammar_options_and_lark_version() -> None:
    assert lalr_tables.KEY == grammar_key(grammar_text(), LARK_OPTIONS)
    run = subprocess.run([sys.executable, "-m", "cgdsl.grammar.parser_tables", "--check"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 0, run.stderr


def test_the_tables_are_used(parsers: tuple[Lark, Lark]) -> None:
    assert parsers[1].source_path == "<deserialized>"  # lark's mark of a loaded parser


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_same_trees_and_positions(parsers: tuple[Lark, Lark], path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    built, loaded = parsers
    assert shape(loaded.parse(text, start="start")) == shape(built.parse(text, start="start"))


@pytest.mark.parametrize("start, text", [("expr", "a.b(1)[2] ^ -3 ? [for (i = x) i] : f"),
                                         ("statement", "param p = 2 * PI;")])
def test_same_fragments(parsers: tuple[Lark, Lark], start: str, text: str) -> None:
    built, loaded = parsers
    assert shape(loaded.parse(text, start=start)) == shape(built.parse(text, start=start))


def _error(parser: Lark, text: str) -> tuple[Any, ...]:
    with pytest.raises(UnexpectedInput) as info:
        parser.parse(text, start="start")
    exc = info.value
    tok = getattr(exc, "token", None)
    ip = getattr(exc, "interactive_parser", None)
    return (type(exc).__name__, exc.line, exc.column, shape(tok) if tok is not None else None,
            frozenset(ip.accepts()) if ip is not None else None)


@pytest.mark.parametrize("text", BROKEN)
def test_same_syntax_errors(parsers: tuple[Lark, Lark], text: str) -> None:
    built, loaded = parsers
    assert _error(loaded, text) == _error(built, text)


def test_other_options_build_from_the_grammar() -> None:
    other = dict(LARK_OPTIONS, propagate_positions=False)
    parser = load_parser(grammar_text(), other)
    assert parser.source_path != "<deserialized>"
    assert parser.parse("x = 1;", start="start").data == "start"
