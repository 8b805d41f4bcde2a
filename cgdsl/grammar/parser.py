"""Parse .cg source text into the AST of :mod:`cgdsl.grammar.ast`.

The hand-written parser of :mod:`cgdsl.grammar.fast_parser` runs first; whatever it does
not take (syntax errors included) is parsed again by the reference path,
:mod:`cgdsl.grammar.lark_path` (lark's LALR parser of ``cg.lark``, imported only then), so
every error message and position is lark's. Start rules: whole programs (``start``),
single expressions (``expr``) and single statements (``statement``), so tests and ``-D``
values can parse fragments.

Imports cgdsl.grammar modules and :mod:`cgdsl.errors` (lark only through lark_path); must
not import eval, the kernel or the geometry adapters.
"""

from __future__ import annotations

import gc
import re
import sys
from typing import Any

from cgdsl.grammar import ast, fast_parser, size
from cgdsl.grammar.parser_tables import LARK_OPTIONS, grammar_text

__all__ = ["parse", "parse_expression", "parse_statement", "parse_with_lark", "grammar_text",
           "LARK_OPTIONS"]


def _lark_path(text: str, file: str, start: str) -> Any:
    from cgdsl.grammar import lark_path  # lark is imported only for what needs it

    return lark_path.parse_lark(text, file, start)


# Parsing and tree transformation recurse through C code (generators), so they run under
# a modest Python recursion limit even when the evaluator has raised it for deep scripts:
# a too-deep nesting becomes a SyntaxError_ instead of overflowing the C stack.
_PARSE_RECURSION_LIMIT = 4000


def _parse(text: str, file: str, start: str, fast: bool = True) -> Any:
    old_limit = sys.getrecursionlimit()
    sys.setrecursionlimit(_PARSE_RECURSION_LIMIT)
    # Parsing allocates ~40 tree objects per line and frees none of them: with the cyclic
    # GC on, its full collections rescan the growing tree and a 10,000-line script took
    # 16x the 1,000-line time. The trees hold no cycles, so the GC pauses while parsing.
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        return _parse_limited(text, file, start, fast)
    finally:
        if gc_was_on:
            if not gc.get_freeze_count():
                # The first allocation after the pause would start a young collection that
                # scans the whole new tree (0.2 s for 10,000 lines, cache misses: 40x the
                # 1,000-line time). Freezing and unfreezing moves the young objects to the
                # oldest generation and resets the allocation count, without a scan.
                gc.freeze()
                gc.unfreeze()
            gc.enable()
        sys.setrecursionlimit(old_limit)


def _parse_limited(text: str, file: str, start: str, fast: bool) -> Any:
    if "\r" in text:
        text = re.sub(r"\r\n?", "\n", text)
    if not fast:
        return _lark_path(text, file, start)
    # The hand-written parser first; lark (the reference) for whatever it does not take,
    # errors included. The size guard runs only when it might refuse the text: when the
    # fast parser's bound of its token count is over the limit.
    def guard(bound: int) -> None:
        if bound > size.MAX_TOKENS:
            size.scan(text, file)

    try:
        return fast_parser.parse_fast(text, file, start, guard)
    except fast_parser.Fallback:
        pass
    return _lark_path(text, file, start)


def parse_with_lark(text: str, file: str = "<input>", start: str = "start") -> Any:
    """What :func:`parse` (``start="start"``), :func:`parse_expression` (``"expr"``) or
    :func:`parse_statement` (``"statement"``) return, by the reference path only: lark's
    LALR parser of cg.lark and the transformer to the AST. :func:`parse` takes this path
    for whatever the hand-written parser (:mod:`cgdsl.grammar.fast_parser`) does not take;
    tests compare the two."""
    return _parse(text, file, start, fast=False)


def parse(text: str, file: str = "<input>") -> ast.Program:
    """Parse a whole .cg program.

    Raises:
        SyntaxError_: at the span of the first offending token.
    """
    return _parse(text, file, "start")


def parse_expression(text: str, file: str = "<expr>") -> ast.Expr:
    """Parse a single expression (used for ``-D name=value`` and tests)."""
    return _parse(text, file, "expr")


def parse_statement(text: str, file: str = "<stmt>") -> ast.Stmt:
    """Parse a single statement."""
    return _parse(text, file, "statement")
