"""A hand-written parser of .cg: a regex tokenizer and recursive descent (one function per
precedence level of cg.lark) that builds the AST of :mod:`cgdsl.grammar.ast` directly.

It is the fast path of :mod:`cgdsl.grammar.parser`; the LALR parser of ``cg.lark`` (lark)
stays the reference. This parser accepts exactly the programs it is sure of: whenever it
meets anything else (a syntax error, a reserved word used as a name, an unknown string
escape, a duplicate parameter, a number too large, nesting deeper than it recurses, a tree
deeper than lark's transformer could build ...) it raises :class:`Fallback` and the caller
parses the text again with lark, so every error message and position is lark's.

Spans are lark's (``propagate_positions``): a node spans the first to the last token of its
production, brackets of a parenthesised operand included in the enclosing node's span but
not in the operand's own. Building nodes bypasses the frozen dataclasses' ``__init__``
(the instances are the same: same fields, equality and hash).

Imports only :mod:`cgdsl.errors` and :mod:`cgdsl.grammar.ast`; must not import lark, eval,
the kernel or the geometry adapters.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from typing import Any

from cgdsl.errors import Span
from cgdsl.grammar import ast

__all__ = ["Fallback", "parse_fast", "scan_bound", "RESERVED", "MAX_TREE_DEPTH"]

# Reserved words (lark's path, cgdsl.grammar.lark_path, refuses them as names too): the
# tokenizer gives them their own kind, so they never pass where a name is expected (after
# `.` they do: lark's contextual lexer reads any word there as a name).
RESERVED = frozenset({"for", "if", "let", "function", "param", "import", "as", "true",
                      "false", "undef", "module", "each", "else"})

#: Deepest AST this parser returns; deeper trees go to lark, whose transformer recurses
#: ~2 frames per tree level (measured: a 2,000-operator chain is refused) and whose tree
#: has at most twice the AST's levels.
MAX_TREE_DEPTH = 400

# Skipped text (lark's WS, COMMENT, BLOCK_COMMENT; atomic: a comment never gives back its
# tail to make a token), then one token: the terminals of cg.lark, lambda heads first
# (they have priority 3 there). Where lark's contextual lexer would split a text otherwise,
# the program is invalid either way (e.g. `a->b` after an operator), and both refuse it.
_TOKEN = re.compile(
    r"(?>[ \t\f\r\n]+|//[^\n]*|/\*(?s:.*?)\*/)*+"
    r"(?:(\((?:\s*[A-Za-z_][A-Za-z_0-9]*\s*(?:,\s*[A-Za-z_][A-Za-z_0-9]*\s*)*)?\)(?=\s*->))"
    r"|([A-Za-z_][A-Za-z_0-9]*(?=\s*->))"
    r"|(\$?[A-Za-z_][A-Za-z_0-9]*)"
    r"|((?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(\"(?:\\.|[^\"\\\n])*\")"
    r"|(==|!=|<=|>=|&&|\|\||->|[-+*/%&<>=;(),?:!^\[\].{}])"
    r"|(\Z))"
)

# token kinds: punctuation and reserved words are their own text; the others:
_LP, _LN, _NAME, _NUM, _STR, _END = "LP", "LN", "N", "#", '"', "$"
_GROUP_KIND = (None, _LP, _LN, _NAME, _NUM, _STR, None, _END)

_COMP = frozenset({"==", "!=", "<=", ">=", "<", ">"})
_ADD = frozenset({"+", "-"})
_MUL = frozenset({"*", "/", "%", "&"})
_NAMED_START = frozenset({_NAME, "import"})
# what may follow `.`: lark's contextual lexer reads any word there as a NAME
_MEMBER_NAME = frozenset({_NAME}) | RESERVED

_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", '"': '"', "0": "\0"}

_new = object.__new__


def _maker(cls: type) -> Any:
    """A constructor of the frozen node class ``cls`` taking its fields in order: it
    sets the slots directly (the dataclass ``__init__`` goes through ``object.__setattr__``
    per field, 1.7x the time)."""
    sets = [getattr(cls, f.name).__set__ for f in dataclasses.fields(cls)]
    if len(sets) == 1:
        (s0,) = sets

        def make1(a: Any) -> Any:
            n = _new(cls)
            s0(n, a)
            return n
        return make1
    if len(sets) == 2:
        s0, s1 = sets

        def make2(a: Any, b: Any) -> Any:
            n = _new(cls)
            s0(n, a)
            s1(n, b)
            return n
        return make2
    if len(sets) == 3:
        s0, s1, s2 = sets

        def make3(a: Any, b: Any, c: Any) -> Any:
            n = _new(cls)
            s0(n, a)
            s1(n, b)
            s2(n, c)
            return n
        return make3
    s0, s1, s2, s3 = sets

    def make4(a: Any, b: Any, c: Any, d: Any) -> Any:
        n = _new(cls)
        s0(n, a)
        s1(n, b)
        s2(n, c)
        s3(n, d)
        return n
    return make4


_Arg, _Assign, _Binary, _Binding, _Block = (
    _maker(c) for c in (ast.Arg, ast.Assign, ast.Binary, ast.Binding, ast.Block))
_Bool, _Call, _Compare, _CompFor, _CompIf = (
    _maker(c) for c in (ast.Bool, ast.Call, ast.Compare, ast.CompFor, ast.CompIf))
_CompLet, _Comprehension, _Conditional, _Each, _ExprStmt = (
    _maker(c) for c in (ast.CompLet, ast.Comprehension, ast.Conditional, ast.Each,
                        ast.ExprStmt))
_FParam, _FunctionDef, _Import, _Index, _Lambda = (
    _maker(c) for c in (ast.FParam, ast.FunctionDef, ast.Import, ast.Index, ast.Lambda))
_Let, _ListLit, _Logical, _Member, _ModuleDef = (
    _maker(c) for c in (ast.Let, ast.ListLit, ast.Logical, ast.Member, ast.ModuleDef))
_Name, _Number, _ParamDecl, _Program, _Range = (
    _maker(c) for c in (ast.Name, ast.Number, ast.ParamDecl, ast.Program, ast.Range))
_String, _Unary, _Undef = (_maker(c) for c in (ast.String, ast.Unary, ast.Undef))


class Fallback(Exception):
    """The fast parser does not take this input: parse it with lark."""


def _tokenize(text: str) -> tuple[list[str], list[str], list[tuple[int, int, int, int]]]:
    """Kinds, texts and (line, column, end_line, end_column) of the tokens, two end
    markers appended."""
    kinds: list[str] = []
    values: list[str] = []
    where: list[tuple[int, int, int, int]] = []
    kadd, vadd, wadd = kinds.append, values.append, where.append
    line, line_start, pos = 1, 0, 0
    count = text.count
    rfind = text.rfind
    group_kind = _GROUP_KIND
    for m in _TOKEN.finditer(text):
        if m.start() != pos:
            raise Fallback  # a character no token starts with
        g = m.lastindex
        s = m.start(g)
        pos = m.end()
        if g == 7:
            break
        nl = count("\n", m.start(), s)
        if nl:
            line += nl
            line_start = rfind("\n", 0, s) + 1
        tok = m.group(g)
        kind = group_kind[g]
        if kind is None:
            kind = tok
        elif kind is _NAME and tok in RESERVED:
            kind = tok
        kadd(kind)
        vadd(tok)
        col = s - line_start + 1
        if kind is _LP and "\n" in tok:
            end_line = line + tok.count("\n")
            wadd((line, col, end_line, pos - (rfind("\n", 0, pos) + 1) + 1))
            line, line_start = end_line, rfind("\n", 0, pos) + 1
        else:
            wadd((line, col, line, col + pos - s))
    if pos != len(text):
        raise Fallback
    kinds += (_END, _END)
    values += ("", "")
    return kinds, values, where


def _string(tok: str) -> str:
    body = tok[1:-1]
    if "\\" not in body:
        return body
    out: list[str] = []
    i = 0
    while i < len(body):
        ch = body[i]
        if ch == "\\":
            nxt = body[i + 1]
            if nxt not in _ESCAPES:
                raise Fallback  # lark's path names the unknown escape
            out.append(_ESCAPES[nxt])
            i += 2
        else:
            out.append(ch)
            i += 1
    return "".join(out)


def _matched(node: Any) -> bool:
    """Whether a comprehension clause is cg.lark's ``comp_matched`` (may precede `else`)."""
    while True:
        if isinstance(node, ast.CompFor):
            node = node.body
        elif isinstance(node, ast.CompIf):
            if node.otherwise is None or not _matched(node.body):
                return False
            node = node.otherwise
        elif isinstance(node, ast.CompLet):
            return False
        else:
            return True


def _depth(root: Any) -> int:
    """Levels of the AST below ``root`` (iterative: trees may be deep)."""
    best = 0
    stack = [(root, 1)]
    pop, push = stack.pop, stack.append
    while stack:
        node, d = pop()
        if d > best:
            best = d
        for name in type(node).__slots__:  # the node classes are leaves: all fields
            v = getattr(node, name)
            if isinstance(v, ast.Node):
                push((v, d + 1))
            elif type(v) is tuple:
                for x in v:
                    if isinstance(x, ast.Node):
                        push((x, d + 1))
    return best


def scan_bound(text: str, kinds: list[str], values: list[str]) -> int:
    """At least the number of tokens :func:`cgdsl.grammar.size.scan` counts in ``text``
    (``kinds``/``values`` from its tokens here). The scan splits the same words, numbers,
    strings and operators, but also counts comments, `$` and a name as two, and a lambda
    head ``(a, b)`` as one per name, comma and bracket."""
    bound = len(kinds) - 2 + text.count("//") + text.count("/*") + text.count("$")
    for k, v in zip(kinds, values):
        if k is _LP:
            bound += len(v)
    return bound


def parse_fast(text: str, file: str, start: str = "start",
               guard: Callable[[int], None] | None = None) -> Any:
    """The AST of ``text`` (``start``: ``"start"``, ``"expr"`` or ``"statement"``), whose
    line ends must be ``\n`` (:func:`cgdsl.grammar.parser.parse` converts them).
    ``guard``, when given, is called with :func:`scan_bound` of the text once it is
    tokenized (before parsing).

    Raises:
        Fallback: for anything but a program it is sure of (errors included).
    """
    K, V, P = _tokenize(text)
    if guard is not None:
        guard(scan_bound(text, K, V))
    i = 0

    def span(s: int, e: int) -> Span:
        a = P[s]
        b = P[e]
        sp = _new(Span)
        d = sp.__dict__  # (filled in place: a key-sharing dict, the fastest way in)
        d["file"] = file
        d["line"] = a[0]
        d["column"] = a[1]
        d["end_line"] = b[2]
        d["end_column"] = b[3]
        return sp

    def expect(kind: str) -> None:
        nonlocal i
        if K[i] != kind:
            raise Fallback
        i += 1

    # -- expressions ------------------------------------------------------------------
    def expr() -> Any:
        nonlocal i
        k = K[i]
        if k == _LN or k == _LP:
            return lambda_()
        if k == "let":
            return let_()
        st = i
        c = or_()
        if K[i] != "?":
            return c
        i += 1
        then = expr()
        expect(":")
        other = expr()
        return _Conditional(c, then, other, span(st, i - 1))

    def lambda_() -> Any:
        nonlocal i
        st = i
        tok = V[i]
        if K[i] == _LN:
            params: tuple[str, ...] = (tok,)
        else:
            inner = tok[1:-1].strip()
            params = tuple(p.strip() for p in inner.split(",")) if inner else ()
        for p in params:
            if p in RESERVED:
                raise Fallback
        if len(set(params)) != len(params):
            raise Fallback
        i += 1
        expect("->")
        body = expr()
        return _Lambda(params, body, span(st, i - 1))

    def let_() -> Any:
        nonlocal i
        st = i
        i += 1
        expect("(")
        b = bindings()
        expect(")")
        body = expr()
        return _Let(b, body, span(st, i - 1))

    def bindings() -> tuple[Any, ...]:
        nonlocal i
        out = []
        while True:
            if K[i] != _NAME or K[i + 1] != "=":
                raise Fallback
            st = i
            name = V[i]
            i += 2
            v = expr()
            out.append(_Binding(name, v, span(st, i - 1)))
            if K[i] != ",":
                return tuple(out)
            i += 1
            if K[i] == ")":
                return tuple(out)

    def or_() -> Any:
        nonlocal i
        st = i
        left = and_()
        while K[i] == "||":
            i += 1
            right = and_()
            left = _Logical("||", left, right, span(st, i - 1))
        return left

    def and_() -> Any:
        nonlocal i
        st = i
        left = comparison()
        while K[i] == "&&":
            i += 1
            right = comparison()
            left = _Logical("&&", left, right, span(st, i - 1))
        return left

    def comparison() -> Any:
        nonlocal i
        st = i
        if K[i] == "!":
            i += 1
            operand = comparison()
            return _Unary("!", operand, span(st, i - 1))
        left = sum_()
        k = K[i]
        if k in _COMP:
            i += 1
            right = sum_()
            return _Compare(k, left, right, span(st, i - 1))
        return left

    def sum_() -> Any:
        nonlocal i
        st = i
        left = product()
        while K[i] in _ADD:
            op = K[i]
            i += 1
            right = product()
            left = _Binary(op, left, right, span(st, i - 1))
        return left

    def product() -> Any:
        nonlocal i
        st = i
        left = unary()
        while K[i] in _MUL:
            op = K[i]
            i += 1
            right = unary()
            left = _Binary(op, left, right, span(st, i - 1))
        return left

    def unary() -> Any:
        nonlocal i
        k = K[i]
        if k in _ADD:
            st = i
            i += 1
            operand = unary()
            return _Unary(k, operand, span(st, i - 1))
        return power()

    def power() -> Any:
        nonlocal i
        st = i
        node, is_call = postfix()
        if is_call and K[i] in _NAMED_START:
            node = chain(node, st)
        if K[i] == "^":
            i += 1
            right = unary()
            return _Binary("^", node, right, span(st, i - 1))
        return node

    def chain(head: Any, st: int) -> Any:
        """``head target``: the call ``head`` applied to the name-led ``target``."""
        tst = i
        target, is_call = postfix()
        if is_call and K[i] in _NAMED_START:
            target = chain(target, tst)
        arg = _Arg(None, target, target.span)
        return _Call(head.func, head.args + (arg,), True, span(st, i - 1))

    def postfix() -> tuple[Any, bool]:
        """A primary and its `(...)`, `[...]`, `.name`; and whether it is cg.lark's ``call``
        (name-led, ending in a call: it may head a chain)."""
        nonlocal i
        st = i
        k = K[i]
        named = False
        if k == _NAME:
            node = _Name(V[i], span(i, i))
            i += 1
            named = True
        elif k == _NUM:
            value = float(V[i])
            if not math.isfinite(value):
                raise Fallback
            node = _Number(value, span(i, i))
            i += 1
        elif k == _STR:
            node = _String(_string(V[i]), span(i, i))
            i += 1
        elif k == "(":
            i += 1
            node = expr()
            expect(")")
        elif k == "[":
            node = bracket()
        elif k == "true" or k == "false":
            node = _Bool(k == "true", span(i, i))
            i += 1
        elif k == "undef":
            node = _Undef(span(i, i))
            i += 1
        elif k == "import":
            if K[i + 1] != "(":
                raise Fallback
            i += 2
            a = args() if K[i] != ")" else ()
            expect(")")
            line, col = P[st][0], P[st][1]
            func_span = Span(file, line, col, line, col + 6)
            node = _Call(_Name("import", func_span), a, False, span(st, i - 1))
            named = True
        else:
            raise Fallback
        is_call = False
        while True:
            k = K[i]
            if k == "(":
                i += 1
                a = args() if K[i] != ")" else ()
                expect(")")
                node = _Call(node, a, False, span(st, i - 1))
                is_call = named
            elif k == "[":
                i += 1
                ix = expr()
                expect("]")
                node = _Index(node, ix, span(st, i - 1))
                is_call = False
            elif k == ".":
                if K[i + 1] not in _MEMBER_NAME:
                    raise Fallback
                node = _Member(node, V[i + 1], span(st, i + 1))
                i += 2
                is_call = False
            else:
                return node, is_call

    def args() -> tuple[Any, ...]:
        nonlocal i
        out = []
        seen_named = False
        while True:
            if K[i] == _NAME and K[i + 1] == "=":
                st = i
                name = V[i]
                i += 2
                v = expr()
                out.append(_Arg(name, v, span(st, i - 1)))
                seen_named = True
            else:
                if seen_named:
                    raise Fallback  # positional after named: lark's path says so
                v = expr()
                out.append(_Arg(None, v, v.span))
            if K[i] != ",":
                return tuple(out)
            i += 1
            if K[i] == ")":
                return tuple(out)

    def bracket() -> Any:
        """``[...]``: a list, a range or a comprehension."""
        nonlocal i
        st = i
        i += 1
        k = K[i]
        if k == "]":
            i += 1
            return _ListLit((), span(st, i - 1))
        if k == "for":
            clause = comp_for()
            expect("]")
            return _Comprehension(clause, span(st, i - 1))
        if k == "each":
            first = each()
        else:
            first = expr()
            if K[i] == ":":
                i += 1
                second = expr()
                if K[i] == ":":
                    i += 1
                    third = expr()
                    expect("]")
                    return _Range(first, second, third, span(st, i - 1))
                expect("]")
                return _Range(first, None, second, span(st, i - 1))
        items = [first]
        while K[i] == ",":
            i += 1
            if K[i] == "]":
                break
            items.append(each() if K[i] == "each" else expr())
        expect("]")
        return _ListLit(tuple(items), span(st, i - 1))

    def each() -> Any:
        nonlocal i
        st = i
        i += 1
        v = expr()
        return _Each(v, span(st, i - 1))

    # -- comprehension clauses ----------------------------------------------------------
    def comp_for() -> Any:
        nonlocal i
        st = i
        i += 1
        expect("(")
        b = bindings()
        expect(")")
        body = comp_tail()
        return _CompFor(b, body, span(st, i - 1))

    def comp_tail() -> Any:
        k = K[i]
        if k == "for":
            return comp_for()
        if k == "if":
            return comp_if()
        if k == "let":
            return comp_let()
        if k == "each":
            return each()
        return expr()

    def comp_if() -> Any:
        nonlocal i
        st = i
        i += 1
        expect("(")
        cond = expr()
        expect(")")
        body = comp_tail()
        other = None
        if K[i] == "else":
            # `else` belongs to the nearest `if`: inner ones took theirs already
            if not _matched(body):
                raise Fallback
            i += 1
            other = comp_tail()
        return _CompIf(cond, body, other, span(st, i - 1))

    def comp_let() -> Any:
        """``let (...)`` in a clause position: before a clause, cg.lark's ``comp_let``;
        before an expression, a ``let_expr``."""
        nonlocal i
        st = i
        i += 1
        expect("(")
        b = bindings()
        expect(")")
        k = K[i]
        if k == "for":
            body = comp_for()
        elif k == "if":
            body = comp_if()
        elif k == "each":
            body = each()
        elif k == "let":
            body = comp_let()
            if not isinstance(body, ast.CompLet):
                return _Let(b, body, span(st, i - 1))
        else:
            body = expr()
            return _Let(b, body, span(st, i - 1))
        return _CompLet(b, body, span(st, i - 1))

    # -- statements ---------------------------------------------------------------------
    def fparams() -> tuple[Any, ...]:
        nonlocal i
        if K[i] == ")":
            return ()
        out = []
        while True:
            if K[i] != _NAME:
                raise Fallback
            st = i
            name = V[i]
            i += 1
            default = None
            if K[i] == "=":
                i += 1
                default = expr()
            out.append(_FParam(name, default, span(st, i - 1)))
            if K[i] != ",":
                break
            i += 1
            if K[i] == ")":
                break
        names = [p.name for p in out]
        if len(set(names)) != len(names):
            raise Fallback  # lark's path names the parameter
        return tuple(out)

    def statement(in_module: bool = False) -> Any:
        nonlocal i
        st = i
        k = K[i]
        if k == _NAME and K[i + 1] == "=":
            name = V[i]
            i += 2
            v = expr()
            expect(";")
            return _Assign(name, v, span(st, i - 1))
        if k == "function":
            if K[i + 1] != _NAME:
                raise Fallback
            name = V[i + 1]
            i += 2
            expect("(")
            params = fparams()
            expect(")")
            expect("=")
            body = expr()
            expect(";")
            return _FunctionDef(name, params, body, span(st, i - 1))
        if not in_module:
            if k == "param":
                if K[i + 1] != _NAME:
                    raise Fallback
                name = V[i + 1]
                i += 2
                expect("=")
                v = expr()
                expect(";")
                return _ParamDecl(name, v, span(st, i - 1))
            if k == "import" and K[i + 1] == _STR:
                path = _string(V[i + 1])
                i += 2
                expect("as")
                if K[i] != _NAME:
                    raise Fallback
                alias = V[i]
                i += 1
                expect(";")
                return _Import(path, alias, span(st, i - 1))
            if k == "module":
                return module_def()
        e = expr()
        expect(";")
        return _ExprStmt(e, span(st, i - 1))

    def module_def() -> Any:
        nonlocal i
        st = i
        if K[i + 1] != _NAME:
            raise Fallback
        name = V[i + 1]
        i += 2
        expect("(")
        params = fparams()
        expect(")")
        if any(p.name == "children" for p in params):
            raise Fallback
        bst = i
        if K[i] == "{":
            i += 1
            body = []
            while K[i] != "}":
                body.append(statement(True))
            i += 1
            stmts = tuple(body)
        else:
            stmts = (statement(True),)
        block = _Block(stmts, span(bst, i - 1))
        return _ModuleDef(name, params, block, span(st, i - 1))

    def checked(node: Any, first: int) -> Any:
        # a tree is at most twice as deep as it has tokens; count exactly only long ones
        if 2 * (i - first) > MAX_TREE_DEPTH and _depth(node) > MAX_TREE_DEPTH:
            raise Fallback
        return node

    try:
        if start == "start":
            stmts = []
            while K[i] != _END:
                first = i
                stmts.append(checked(statement(), first))
            return _Program(tuple(stmts), span(0, i - 1) if stmts else None)
        if start == "expr":
            node = checked(expr(), 0)
        elif start == "statement":
            node = checked(statement(), 0)
        else:
            raise Fallback
        if K[i] != _END:
            raise Fallback
        return node
    except (RecursionError, IndexError):
        raise Fallback from None
    finally:
        # the nested functions reach each other through their cells (a reference cycle):
        # drop the token lists now rather than leave them to the cyclic GC
        K = V = P = None  # type: ignore[assignment]  # noqa: F841
