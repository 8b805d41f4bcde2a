"""lark's path: the LALR parser of ``cg.lark`` and the transformer of its trees into the
AST of :mod:`cgdsl.grammar.ast`, with lark's exceptions translated into
:class:`cgdsl.errors.SyntaxError_` (readable token names, the span of the offending token).

The reference for :mod:`cgdsl.grammar.fast_parser`, and the path of every input that
parser does not take (errors included). Imported only when needed (lark costs ~25 ms of
start-up): :mod:`cgdsl.grammar.parser` is the entry point.

Imports lark, :mod:`cgdsl.errors` and cgdsl.grammar modules; must not import eval, the
kernel or the geometry adapters.
"""

from __future__ import annotations

import functools
import math
from typing import Any

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import (
    UnexpectedCharacters,
    UnexpectedEOF,
    UnexpectedInput,
    UnexpectedToken,
    VisitError,
)
from lark.lexer import PatternStr

from cgdsl.errors import Span, SyntaxError_
from cgdsl.grammar import ast, scad_hints, size
from cgdsl.grammar.fast_parser import RESERVED
from cgdsl.grammar.parser_tables import LARK_OPTIONS, grammar_text, load_parser

__all__ = ["parse_lark"]


# Named terminals as a user should read them in "expected ..." lists.
_READABLE = {
    "NAME": "a name",
    "NUMBER": "a number",
    "STRING": "a string",
    "LAMBDA_PARAMS": "`(params) ->`",
    "LAMBDA_NAME": "`name ->`",
    "COMP_OP": "a comparison (`==`, `<`, ...)",
    "ADD_OP": "`+` or `-`",
    "MUL_OP": "`*`, `/`, `%` or `&`",
    "$END": "end of file",
}

# Tokens that can start an expression: when most of them are expected we say
# "an expression" instead of listing them all.
_EXPR_START = {"NAME", "NUMBER", "STRING", "LSQB", "LPAR", "TRUE", "FALSE", "UNDEF", "BANG"}
# also start an expression, but are not listed on their own beside the others
_EXPR_START_EXTRA = {"IMPORT", "EACH"}


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    return load_parser(grammar_text(), LARK_OPTIONS)


def _readable(name: str) -> str:
    if name in _READABLE:
        return _READABLE[name]
    try:
        term = _parser().get_terminal(name)
    except KeyError:
        return name.lower()
    if isinstance(term.pattern, PatternStr):
        return f"`{term.pattern.value}`"
    return name.lower()


def _describe_token(tok: Token) -> str:
    if tok.type == "$END":
        return "end of file"
    text = str(tok)
    if tok.type == "NAME":
        return f"name `{text}`"
    if tok.type == "NUMBER":
        return f"number `{text}`"
    if tok.type == "STRING":
        return f"string {text}"
    return f"`{text}`"


# Tokens that continue an expression; listed together as "an operator".
_OPERATORS = {"COMP_OP", "ADD_OP", "MUL_OP", "CIRCUMFLEX", "OROR", "ANDAND", "QMARK", "DOT",
              "LPAR", "LSQB"}


def _is_operator(name: str) -> bool:
    if name in _OPERATORS:
        return True
    readable = _readable(name)
    return readable in ("`||`", "`&&`", "`^`", "`?`", "`.`")


def _expected_text(expected: set[str]) -> str:
    names = set(expected)
    if "NAME" in names:
        names.discard("IMPORT")  # `import(...)` is a name-led call like the others
    parts: list[str] = []
    if len(names & _EXPR_START) >= 4:
        names -= _EXPR_START | _EXPR_START_EXTRA | {"LAMBDA_PARAMS", "LAMBDA_NAME", "ADD_OP",
                                                    "LET"}
        parts.append("an expression")
    operators = {n for n in names if _is_operator(n)}
    if len(operators) >= 3:
        names -= operators
    else:
        operators = set()
    readable = sorted({_readable(n) for n in names})
    parts.extend(readable)
    if operators:
        parts.append("an operator")
    if len(parts) > 8:
        parts = parts[:8] + ["..."]
    if not parts:  # nothing can follow (`-D w=1;`: the value ends before the `;`)
        return "the end of the value"
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + " or " + parts[-1]


def _previous_code_end(text: str, pos: int) -> tuple[int, int] | None:
    """(line, column) just after the last non-blank character before ``pos``."""
    i = pos - 1
    while i >= 0 and text[i] in " \t\r\n":
        i -= 1
    if i < 0:
        return None
    line = text.count("\n", 0, i + 1) + 1
    col = i - (text.rfind("\n", 0, i + 1) + 1) + 2
    return line, col


# Characters people bring from other languages, and what .cg uses instead.
_CHARACTER_HINTS = {
    "'": 'strings use double quotes: "text"',
    "#": "comments are // to the end of the line, or /* ... */",
    "{": "there are no blocks: a script is a list of `name = value;` statements",
    "}": "there are no blocks: a script is a list of `name = value;` statements",
    '"': "close the string with `\"` on the same line (use \\n for a line break)",
    "$": "special variables are `$` and a name: `$fn`, `$fa`, `$fs`, `$children`",
    "@": "there is no `@` operator: `*` between matrices and vectors is the product",
}


def _translate(exc: UnexpectedInput, text: str, file: str) -> SyntaxError_:
    if isinstance(exc, UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        what = "unterminated string" if ch == '"' else f"unexpected character `{ch}`"
        span = Span(file, exc.line, exc.column, exc.line, exc.column + 1)
        hint = scad_hints.character_hint(text, exc.pos_in_stream, ch)
        return SyntaxError_(what, span, hint or _CHARACTER_HINTS.get(ch))
    if isinstance(exc, (UnexpectedToken, UnexpectedEOF)):
        tok = exc.token
        expected = set(exc.expected) if exc.expected else set()
        interactive = getattr(exc, "interactive_parser", None)
        if interactive is not None:
            # LALR merges lookahead sets of similar states; ask the parser which tokens
            # really continue this input so "expected ..." lists only those.
            try:
                accepted = set(interactive.accepts())
            except Exception:  # pragma: no cover - best effort, keep lark's own set
                accepted = set()
            if accepted:
                expected = accepted
        at_end = tok is None or tok.type == "$END"
        if at_end:
            pos = len(text)
            prev = _previous_code_end(text, pos) or (1, 1)
            span = Span(file, prev[0], prev[1], prev[0], prev[1] + 1)
            return SyntaxError_(
                f"unexpected end of file, expected {_expected_text(expected)}", span)
        start = tok.start_pos if tok.start_pos is not None else 0
        span = Span(file, tok.line, tok.column, tok.end_line or tok.line,
                    tok.end_column or tok.column + 1)
        if "SEMICOLON" in expected:
            prev = _previous_code_end(text, start)
            if prev is not None and prev[0] < tok.line:
                # A missing `;` shows up on the next line; point at where it belongs.
                return SyntaxError_(
                    "expected `;` at the end of this line",
                    Span(file, prev[0], prev[1], prev[0], prev[1] + 1),
                    f"the next statement starts with {_describe_token(tok)}",
                )
        hint = scad_hints.token_hint(text, start, str(tok))
        if hint is not None:
            pass
        elif tok.type == "EQUAL" and "SEMICOLON" not in expected:
            hint = "to compare use `==`; names are defined by statements `name = value;`"
        return SyntaxError_(
            f"unexpected {_describe_token(tok)}, expected {_expected_text(expected)}",
            span, hint)
    return SyntaxError_(str(exc).splitlines()[0], Span(file, 1, 1, 1, 2))


# Reserved words: the contextual lexer would otherwise accept them as names where the
# keyword cannot appear, making `for` a name in one place and a keyword in another.
_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", '"': '"', "0": "\0"}


def _join(a: Span | None, b: Span | None) -> Span | None:
    """The span from the start of ``a`` to the end of ``b``."""
    if a is None or b is None:
        return a or b
    return Span(a.file, a.line, a.column, b.end_line, b.end_column)


class _ToAst(Transformer):
    """Turns lark trees into AST nodes, attaching spans from lark's meta."""

    def __init__(self, file: str):
        super().__init__(visit_tokens=False)
        self.file = file

    def _span(self, meta: Any) -> Span | None:
        if getattr(meta, "empty", True):
            return None
        return Span(self.file, meta.line, meta.column, meta.end_line, meta.end_column)

    def _tok_span(self, tok: Token) -> Span:
        return Span(self.file, tok.line, tok.column, tok.end_line, tok.end_column)

    def _name(self, tok: Token) -> str:
        text = str(tok)
        if text in RESERVED:
            hint = None
            if text in ("if", "for"):
                hint = scad_hints.FOR_HINT if text == "for" else scad_hints.IF_HINT
            elif text == "function":
                hint = scad_hints.FUNCTION_LITERAL_HINT
            raise SyntaxError_(f"`{text}` is a reserved word and cannot be used as a name",
                               self._tok_span(tok), hint)
        return text

    # -- statements -----------------------------------------------------------------
    @v_args(meta=True)
    def start(self, meta: Any, children: list[Any]) -> ast.Program:
        return ast.Program(tuple(children), self._span(meta))

    @v_args(meta=True)
    def assignment(self, meta: Any, c: list[Any]) -> ast.Assign:
        return ast.Assign(self._name(c[0]), c[1], self._span(meta))

    @v_args(meta=True)
    def param_decl(self, meta: Any, c: list[Any]) -> ast.ParamDecl:
        return ast.ParamDecl(self._name(c[0]), c[1], self._span(meta))

    @v_args(meta=True)
    def function_def(self, meta: Any, c: list[Any]) -> ast.FunctionDef:
        params = c[1] if c[1] is not None else ()
        seen: set[str] = set()
        for p in params:
            if p.name in seen:
                raise SyntaxError_(f"parameter `{p.name}` appears twice", p.span)
            seen.add(p.name)
        return ast.FunctionDef(self._name(c[0]), tuple(params), c[2], self._span(meta))

    def fparams(self, c: list[Any]) -> tuple[ast.FParam, ...]:
        return tuple(c)

    @v_args(meta=True)
    def fparam(self, meta: Any, c: list[Any]) -> ast.FParam:
        return ast.FParam(self._name(c[0]), c[1], self._span(meta))

    @v_args(meta=True)
    def import_stmt(self, meta: Any, c: list[Any]) -> ast.Import:
        return ast.Import(self._string(c[0]), self._name(c[1]), self._span(meta))

    @v_args(meta=True)
    def expr_stmt(self, meta: Any, c: list[Any]) -> ast.ExprStmt:
        return ast.ExprStmt(c[0], self._span(meta))

    # -- expressions ------------------------------------------------------------------
    @v_args(meta=True)
    def lambda_expr(self, meta: Any, c: list[Any]) -> ast.Lambda:
        tok: Token = c[0]
        if tok.type == "LAMBDA_NAME":
            params: tuple[str, ...] = (str(tok),)
        else:
            inner = str(tok)[1:-1].strip()
            params = tuple(p.strip() for p in inner.split(",")) if inner else ()
        for p in params:
            if p in RESERVED:
                raise SyntaxError_(f"`{p}` is a reserved word and cannot be used as a name",
                                   self._tok_span(tok))
        if len(set(params)) != len(params):
            raise SyntaxError_("a lambda parameter appears twice", self._tok_span(tok))
        return ast.Lambda(params, c[1], self._span(meta))

    @v_args(meta=True)
    def let_expr(self, meta: Any, c: list[Any]) -> ast.Let:
        return ast.Let(c[0], c[1], self._span(meta))

    def bindings(self, c: list[Any]) -> tuple[ast.Binding, ...]:
        return tuple(c)

    @v_args(meta=True)
    def binding(self, meta: Any, c: list[Any]) -> ast.Binding:
        return ast.Binding(self._name(c[0]), c[1], self._span(meta))

    @v_args(meta=True)
    def conditional(self, meta: Any, c: list[Any]) -> ast.Conditional:
        return ast.Conditional(c[0], c[1], c[2], self._span(meta))

    @v_args(meta=True)
    def or_op(self, meta: Any, c: list[Any]) -> ast.Logical:
        return ast.Logical("||", c[0], c[1], self._span(meta))

    @v_args(meta=True)
    def and_op(self, meta: Any, c: list[Any]) -> ast.Logical:
        return ast.Logical("&&", c[0], c[1], self._span(meta))

    @v_args(meta=True)
    def not_op(self, meta: Any, c: list[Any]) -> ast.Unary:
        return ast.Unary("!", c[0], self._span(meta))

    @v_args(meta=True)
    def compare(self, meta: Any, c: list[Any]) -> ast.Compare:
        return ast.Compare(str(c[1]), c[0], c[2], self._span(meta))

    @v_args(meta=True)
    def binop(self, meta: Any, c: list[Any]) -> ast.Binary:
        return ast.Binary(str(c[1]), c[0], c[2], self._span(meta))

    @v_args(meta=True)
    def pow_op(self, meta: Any, c: list[Any]) -> ast.Binary:
        return ast.Binary("^", c[0], c[1], self._span(meta))

    @v_args(meta=True)
    def neg(self, meta: Any, c: list[Any]) -> ast.Unary:
        return ast.Unary(str(c[0]), c[1], self._span(meta))

    @v_args(meta=True)
    def chain(self, meta: Any, c: list[Any]) -> ast.Call:
        head: ast.Call = c[0]
        target: ast.Expr = c[1]
        arg = ast.Arg(None, target, target.span)
        return ast.Call(head.func, head.args + (arg,), True, self._span(meta))

    @v_args(meta=True)
    def chain_pow(self, meta: Any, c: list[Any]) -> ast.Binary:
        head: ast.Call = c[0]
        target: ast.Expr = c[1]
        arg = ast.Arg(None, target, target.span)
        chained = ast.Call(head.func, head.args + (arg,), True, _join(head.span, target.span))
        return ast.Binary("^", chained, c[2], self._span(meta))

    @v_args(meta=True)
    def call(self, meta: Any, c: list[Any]) -> ast.Call:
        args: tuple[ast.Arg, ...] = c[1] if c[1] is not None else ()
        return ast.Call(c[0], args, False, self._span(meta))

    def args(self, c: list[Any]) -> tuple[ast.Arg, ...]:
        out: list[ast.Arg] = []
        seen_named = False
        for item in c:
            if isinstance(item, ast.Arg):
                seen_named = True
                out.append(item)
            else:
                if seen_named:
                    raise SyntaxError_(
                        "positional argument after a named argument", item.span,
                        "put positional arguments first: f(a, b, name = value)")
                out.append(ast.Arg(None, item, item.span))
        return tuple(out)

    @v_args(meta=True)
    def named_arg(self, meta: Any, c: list[Any]) -> ast.Arg:
        return ast.Arg(self._name(c[0]), c[1], self._span(meta))

    @v_args(meta=True)
    def index(self, meta: Any, c: list[Any]) -> ast.Index:
        return ast.Index(c[0], c[1], self._span(meta))

    @v_args(meta=True)
    def member(self, meta: Any, c: list[Any]) -> ast.Member:
        return ast.Member(c[0], str(c[1]), self._span(meta))

    @v_args(meta=True)
    def var(self, meta: Any, c: list[Any]) -> ast.Name:
        return ast.Name(self._name(c[0]), self._span(meta))

    @v_args(meta=True)
    def number(self, meta: Any, c: list[Any]) -> ast.Number:
        value = float(str(c[0]))
        if not math.isfinite(value):
            raise SyntaxError_(f"number `{c[0]}` is too large", self._tok_span(c[0]))
        return ast.Number(value, self._span(meta))

    def _string(self, tok: Token) -> str:
        body = str(tok)[1:-1]
        out: list[str] = []
        i = 0
        while i < len(body):
            ch = body[i]
            if ch == "\\":
                nxt = body[i + 1]
                if nxt not in _ESCAPES:
                    col = tok.column + 1 + i
                    raise SyntaxError_(
                        f"unknown escape `\\{nxt}` in string",
                        Span(self.file, tok.line, col, tok.line, col + 2),
                        "known escapes: \\n \\t \\r \\\\ \\\" \\0")
                out.append(_ESCAPES[nxt])
                i += 2
            else:
                out.append(ch)
                i += 1
        return "".join(out)

    @v_args(meta=True)
    def string(self, meta: Any, c: list[Any]) -> ast.String:
        return ast.String(self._string(c[0]), self._span(meta))

    @v_args(meta=True)
    def true(self, meta: Any, c: list[Any]) -> ast.Bool:
        return ast.Bool(True, self._span(meta))

    @v_args(meta=True)
    def false(self, meta: Any, c: list[Any]) -> ast.Bool:
        return ast.Bool(False, self._span(meta))

    @v_args(meta=True)
    def undef(self, meta: Any, c: list[Any]) -> ast.Undef:
        return ast.Undef(self._span(meta))

    @v_args(meta=True)
    def list_lit(self, meta: Any, c: list[Any]) -> ast.ListLit:
        items = c[0] if c and c[0] is not None else ()
        return ast.ListLit(tuple(items), self._span(meta))

    def items(self, c: list[Any]) -> tuple[ast.Expr, ...]:
        return tuple(c)

    @v_args(meta=True)
    def range2(self, meta: Any, c: list[Any]) -> ast.Range:
        return ast.Range(c[0], None, c[1], self._span(meta))

    @v_args(meta=True)
    def range3(self, meta: Any, c: list[Any]) -> ast.Range:
        return ast.Range(c[0], c[1], c[2], self._span(meta))

    @v_args(meta=True)
    def comprehension(self, meta: Any, c: list[Any]) -> ast.Comprehension:
        return ast.Comprehension(c[0], self._span(meta))

    @v_args(meta=True)
    def comp_for(self, meta: Any, c: list[Any]) -> ast.CompFor:
        return ast.CompFor(c[0], c[1], self._span(meta))

    @v_args(meta=True)
    def comp_if(self, meta: Any, c: list[Any]) -> ast.CompIf:
        return ast.CompIf(c[0], c[1], span=self._span(meta))

    @v_args(meta=True)
    def comp_ifelse(self, meta: Any, c: list[Any]) -> ast.CompIf:
        return ast.CompIf(c[0], c[1], c[2], self._span(meta))

    @v_args(meta=True)
    def comp_let(self, meta: Any, c: list[Any]) -> ast.CompLet:
        return ast.CompLet(c[0], c[1], self._span(meta))

    @v_args(meta=True)
    def each(self, meta: Any, c: list[Any]) -> ast.Each:
        return ast.Each(c[0], self._span(meta))

    @v_args(meta=True)
    def import_call(self, meta: Any, c: list[Any]) -> ast.Call:
        # `import("part.stl")`: the builtin `import` (the keyword also starts statements)
        args: tuple[ast.Arg, ...] = c[0] if c and c[0] is not None else ()
        span = self._span(meta)
        func_span = None if span is None else Span(
            span.file, span.line, span.column, span.line, span.column + 6)
        return ast.Call(ast.Name("import", func_span), args, False, span)

    @v_args(meta=True)
    def module_def(self, meta: Any, c: list[Any]) -> ast.ModuleDef:
        params = c[1] if c[1] is not None else ()
        seen: set[str] = set()
        for p in params:
            if p.name in seen:
                raise SyntaxError_(f"parameter `{p.name}` appears twice", p.span)
            if p.name == "children":
                raise SyntaxError_(
                    "`children` is the name of a module's children, not a parameter", p.span,
                    "call `children()` in the body; callers pass `children = [...]`")
            seen.add(p.name)
        return ast.ModuleDef(self._name(c[0]), tuple(params), c[2], self._span(meta))

    @v_args(meta=True)
    def module_body(self, meta: Any, c: list[Any]) -> ast.Block:
        return ast.Block(tuple(c), self._span(meta))


def parse_lark(text: str, file: str, start: str) -> Any:
    """``text`` (``\\n`` line ends) parsed by lark and transformed to the AST."""
    shape = size.scan(text, file)  # refuses huge scripts before the (slow) parser runs
    try:
        tree = _parser().parse(text, start=start)
    except UnexpectedInput as exc:
        raise _translate(exc, text, file) from None
    except RecursionError:
        raise size.recursion_error(text, file, shape) from None
    try:
        return _ToAst(file).transform(tree)
    except VisitError as exc:
        if isinstance(exc.orig_exc, SyntaxError_):
            raise exc.orig_exc from None
        if isinstance(exc.orig_exc, RecursionError):
            raise size.recursion_error(text, file, shape) from None
        raise
    except RecursionError:
        raise size.recursion_error(text, file, shape) from None
