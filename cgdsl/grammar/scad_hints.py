"""Hints for syntax errors that come from writing OpenSCAD habits in a .cg script.

:func:`token_hint` and :func:`character_hint` are asked by the parser's error
translation with the text of the statement up to the offending token; they return a
precise hint for OpenSCAD constructs spelled differently here (statements `for`/`if`,
blocks `{ ... }`, the modifiers `# % * !`, `use <...>`/`include <...>`), or None.
Pure string logic: imports nothing (in particular not lark).
"""

from __future__ import annotations

import re

__all__ = ["token_hint", "character_hint", "FOR_HINT", "IF_HINT", "BLOCK_HINT",
           "FUNCTION_LITERAL_HINT"]

FOR_HINT = ("there is no `for` statement: use `cond ? a : b` for a choice and "
            "`[for (i = list) ...]` for a list; for parts, union the list: "
            "`union([for (i = [0 : 3]) translate([i * 10, 0, 0]) cube(2)])`")
IF_HINT = ("there is no `if` statement: use `cond ? a : b` for a choice and "
           "`[for (i = list) ...]` for a list (in a module body, `cond ? part : undef` "
           "adds a part or nothing)")
FUNCTION_LITERAL_HINT = ("OpenSCAD's function literal `function (x) x + 1` is a lambda "
                         "here: `(x) -> x + 1`")
BLOCK_HINT = ("there are no blocks outside module bodies: union several parts with "
              "`union(a, b)` (or `a + b`); a module takes several children as "
              "`m(children = [a, b])`; a module body is `module m() { ... }`")

_MODIFIERS = {
    "#": "`#` is OpenSCAD's highlight modifier; .cg has no modifiers: remove it (export "
         "the part on its own to look at it)",
    "%": "`%` is OpenSCAD's background modifier; .cg has no modifiers: remove it (a "
         "part that is not exported is not written)",
    "*": "`*` is OpenSCAD's disable modifier; .cg has no modifiers: comment the statement "
         "out with //",
}

_STATEMENT_START = re.compile(r"(?:\s|//[^\n]*\n|/\*.*?\*/)*\Z", re.S)
_KEYWORD = re.compile(r"\s*(?:\/\/[^\n]*\n\s*)*(if|for)\s*\(")
_USE = re.compile(r"\s*(?:\/\/[^\n]*\n\s*)*(use|include)\s*<")


def _statement_text(text: str, pos: int) -> str:
    """The current statement's text up to ``pos`` (after the last `;`, `{` or `}`)."""
    cut = max(text.rfind(c, 0, pos) for c in ";{}")
    return text[cut + 1: pos]


def token_hint(text: str, pos: int, token: str) -> str | None:
    """A hint for the unexpected token ``token`` at offset ``pos`` of ``text``."""
    before = _statement_text(text, pos)
    use = _USE.match(before)
    if use:
        return (f"there is no `{use.group(1)} <file>`: write `import \"lib.cg\" as lib;` and "
                "call lib.name(...) (translate .scad libraries with `cgdsl from-scad`)")
    keyword = _KEYWORD.match(before)
    if keyword:
        return FOR_HINT if keyword.group(1) == "for" else IF_HINT
    if token == "{":
        return BLOCK_HINT
    if token == "function" and before.strip():
        return FUNCTION_LITERAL_HINT
    if re.search(r"(?:=|\breturn)\s*each\b", before):
        return ("`each` splices a list into a list: it is only allowed in `[...]` "
                "(`[each a, b]`, `[for (x = xs) each f(x)]`)")
    if token in _MODIFIERS and _STATEMENT_START.match(before):
        return _MODIFIERS[token]
    return None


def character_hint(text: str, pos: int, ch: str) -> str | None:
    """A hint for an unexpected character at offset ``pos`` (the lexer failed there)."""
    if ch == "#" and _STATEMENT_START.match(_statement_text(text, pos)):
        nxt = text[pos + 1: pos + 2]
        if nxt.isalpha() or nxt == "_":
            return _MODIFIERS["#"]
    return None
