"""A cheap scan of a script's size before the parser runs: refuse huge scripts early.

The LALR parser costs tens of microseconds per token (a 5 MB script took 30-50 s only to
fail), so scripts with more than :data:`MAX_TOKENS` tokens are refused at the first token
over the limit, after scanning only that many. The scan also measures what makes the
parser recurse (bracket nesting and the longest chain of operators in one statement), so
that a parse that runs out of recursion says which of the two it was, and where.

Must not import lark or anything outside cgdsl.errors.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from cgdsl.errors import Span, SyntaxError_

__all__ = ["MAX_TOKENS", "Shape", "scan"]

#: Tokens a script may have (~1 MB of typical source; the parser takes ~10 s for it).
MAX_TOKENS = 250_000

_TOKEN = re.compile(
    r"//[^\n]*|/\*.*?\*/|\"(?:[^\"\\\n]|\\.)*\"?|[A-Za-z_][A-Za-z0-9_]*"
    r"|\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|&&|\|\||[=!<>]=|->|\S",
    re.DOTALL,
)
_OPERATORS = frozenset({"+", "-", "*", "/", "%", "^", "&", "&&", "||", "==", "!=", "<", "<=",
                        ">", ">=", "?", ":", "!", "."})


@dataclass
class Shape:
    """What makes the parser recurse: the deepest nesting and the longest operator chain
    (operators in one statement), each with where it is (offset into the text)."""

    tokens: int = 0
    depth: int = 0
    depth_at: int = 0
    chain: int = 0
    chain_at: int = 0


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def span_at(text: str, file: str, pos: int) -> Span:
    line, col = _line_col(text, pos)
    return Span(file, line, col, line, col + 1)


def scan(text: str, file: str, max_tokens: int = MAX_TOKENS) -> Shape:
    """Count tokens (refusing more than ``max_tokens``) and measure nesting and chains.

    Raises:
        SyntaxError_: at the first token over the limit.
    """
    shape = Shape()
    depth = 0
    chain = 0
    chain_start = 0
    count = 0
    for m in _TOKEN.finditer(text):
        tok = m.group()
        count += 1
        if count > max_tokens:
            raise SyntaxError_(
                f"the script is too long: more than {max_tokens:,} tokens "
                f"({len(text):,} characters)", span_at(text, file, m.start()),
                "keep large data in a file (import_mesh) or compute it with a range or "
                "a comprehension")
        if tok in "([{":
            depth += 1
            if depth > shape.depth:
                shape.depth, shape.depth_at = depth, m.start()
        elif tok in ")]}":
            depth -= 1
        elif tok == ";":
            chain = 0
            chain_start = m.end()
        elif tok in _OPERATORS:
            chain += 1
            if chain > shape.chain:
                shape.chain, shape.chain_at = chain, chain_start
    shape.tokens = count
    return shape


def recursion_error(text: str, file: str, shape: Shape) -> SyntaxError_:
    """The error for a parse that ran out of recursion: too long a chain, or too deep."""
    # measured: at the parser's recursion limit about 2 operators per bracket level fit
    if shape.chain > 2 * shape.depth:
        pos = shape.chain_at
        while pos < len(text) and text[pos] in " \t\r\n":
            pos += 1
        return SyntaxError_(
            f"this statement is too long to parse: {shape.chain:,} operators in one "
            "expression", span_at(text, file, pos),
            "split it into several statements (the parser nests each operator), or use "
            "sum() over a list")
    return SyntaxError_(
        f"the script is nested too deeply to parse ({shape.depth:,} levels of brackets)",
        span_at(text, file, shape.depth_at))
