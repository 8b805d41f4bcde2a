"""OpenSCAD expressions as .cg expressions (a mixin of :class:`cgdsl.scad.emit.Emitter`).

Operators by cgdsl's precedence (parenthesised where OpenSCAD's differs: separate levels
for `==` and `<`, a tight `!`), OpenSCAD's truth of non-bool conditions and ``for`` over
one value through prelude helpers, list comprehensions with ``if``/``else``/``let``/``each``
as cgdsl clauses, builtin functions mapped by name (only those in cgdsl's registry).
Must not import lark, cgdsl.grammar, cgdsl.kernel or cgdsl.geometry.
"""

from __future__ import annotations

import math
from typing import Any

from cgdsl.errors import Span
from cgdsl.scad import syntax as s
from cgdsl.scad.doc import POSTFIX, CallD, CompD, D, LetD, ListD, T
from cgdsl.scad.scopes import Ctx, DefInfo
from cgdsl.scad.syntax import TranslateError

__all__ = ["Expressions", "num_text", "string_text", "paren", "LET", "COND", "OR", "AND",
           "NOT", "CMP", "ADD", "MUL", "NEG", "POW", "BINARY"]

# precedence levels of the emitted .cg expressions (loosest first)
LET, COND, OR, AND, NOT, CMP, ADD, MUL, NEG, POW = range(10)
BINARY = {"||": OR, "&&": AND, "==": CMP, "!=": CMP, "<": CMP, "<=": CMP, ">": CMP,
           ">=": CMP, "+": ADD, "-": ADD, "*": MUL, "/": MUL, "%": MUL, "^": POW}
#: OpenSCAD functions whose cgdsl builtin has the same name and meaning
SAME_FUNCTIONS = {"abs", "sign", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "log",
                   "floor", "ceil", "round", "sqrt", "pow", "exp", "ln", "min", "max",
                   "norm", "cross", "concat", "len", "str", "is_undef", "is_list", "is_num",
                   "is_bool", "is_string", "is_function"}
#: OpenSCAD builtins emitted under their own name once cgdsl has them
LATER_FUNCTIONS = {"rands", "search", "chr", "ord", "version", "version_num", "lookup",
                   "dxf_dim", "dxf_cross",
                    "parent_module", "is_object"}
HELPER_FUNCTIONS = {"lookup": "scad_lookup"}


def num_text(v: float) -> str:
    if math.isinf(v):
        return "INF"
    if v.is_integer() and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def string_text(v: str) -> str:
    out = v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return '"' + out.replace("\t", "\\t").replace("\r", "\\r").replace("\0", "\\0") + '"'


def paren(d: D, need: int) -> str:
    return f"({d.flat()})" if d.prec < need else d.flat()


class Expressions:
    """Expression translation (mixed into the emitter)."""

    builtins: set[str]
    helpers: set[str]
    all_vars: set[str]
    bool_vars: set[str]

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # pragma: no cover
        raise TypeError("a mixin")

    def var(self, name: str) -> str:  # pragma: no cover  (Analysis)
        raise NotImplementedError

    def temp(self, stem: str) -> str:  # pragma: no cover  (Analysis)
        raise NotImplementedError

    def refuse(self, what: str, span: Span, hint: str | None = None
               ) -> TranslateError:  # pragma: no cover  (Analysis)
        raise NotImplementedError

    def resolve(self, kind: str, name: str, owner: DefInfo | None
                ) -> DefInfo | None:  # pragma: no cover  (Analysis)
        raise NotImplementedError

    def call_args(self, d: DefInfo, args: tuple[s.Arg, ...], ctx: Ctx
                  ) -> list[tuple[str | None, D]]:  # pragma: no cover  (Emitter)
        raise NotImplementedError

    def args(self, args: tuple[s.Arg, ...], ctx: Ctx, labels: bool = False
             ) -> list[tuple[str | None, D]]:
        """Call arguments; ``labels``: names are echo labels, not variables."""
        return [((a.name if labels else self.var(a.name)) if a.name else None,
                 self.expr(a.value, ctx)) for a in args]

    # ------------------------------------------------------------------ expressions
    def expr(self, x: s.Expr, ctx: Ctx) -> D:
        if isinstance(x, s.Num):
            return T(num_text(x.value))
        if isinstance(x, s.Str):
            return T(string_text(x.value))
        if isinstance(x, s.Const):
            return T(x.name)
        if isinstance(x, s.Var):
            return self.name(x, ctx)
        if isinstance(x, s.RangeE):
            parts = [self.expr(x.start, ctx)] + ([self.expr(x.step, ctx)] if x.step else []) \
                + [self.expr(x.end, ctx)]
            return T("[" + " : ".join(p.flat() for p in parts) + "]")
        if isinstance(x, s.Vector):
            return self.vector(x, ctx)
        if isinstance(x, s.Unary):
            operand = self.expr(x.operand, ctx)
            if x.op == "+":
                return operand
            if x.op == "-":
                return T(f"-{paren(operand, NEG)}", NEG)
            operand = self.condition(x.operand, ctx)
            return T(f"!{paren(operand, NEG)}", NOT)
        if isinstance(x, s.BinOp):
            level = BINARY[x.op]
            if level in (OR, AND):
                left, right = self.condition(x.left, ctx), self.condition(x.right, ctx)
            else:
                left, right = self.expr(x.left, ctx), self.expr(x.right, ctx)
            if level == CMP:
                return T(f"{paren(left, ADD)} {x.op} {paren(right, ADD)}", CMP)
            if level == POW:
                return T(f"{paren(left, POSTFIX)} ^ {paren(right, POW)}", POW)
            return T(f"{paren(left, level)} {x.op} {paren(right, level + 1)}", level)
        if isinstance(x, s.Cond):
            c = self.condition(x.cond, ctx)
            a, b = (self.expr(v, ctx) for v in (x.then, x.other))
            return T(f"{paren(c, OR)} ? {paren(a, COND)} : {paren(b, COND)}", COND)
        if isinstance(x, s.Index):
            return T(f"{paren(self.expr(x.target, ctx), POSTFIX)}["
                     f"{self.expr(x.index, ctx).flat()}]", POSTFIX)
        if isinstance(x, s.Member):
            if x.name not in ("x", "y", "z"):
                raise self.refuse(f"the member `.{x.name}`", x.span)
            return T(f"{paren(self.expr(x.target, ctx), POSTFIX)}.{x.name}", POSTFIX)
        if isinstance(x, s.LetE):
            return LetD([(self.var(a.name or "_"), self.expr(a.value, ctx))
                         for a in x.bindings], self.expr(x.body, ctx))
        if isinstance(x, s.FuncLit):
            if any(p.default is not None for p in x.params):
                raise self.refuse("a function literal with default arguments", x.span)
            names = ", ".join(self.var(p.name) for p in x.params)
            return T(f"({names}) -> {self.expr(x.body, ctx).flat()}", LET)
        if isinstance(x, (s.EchoE, s.AssertE)):
            kind = "echo" if isinstance(x, s.EchoE) else "assert"
            call = CallD(kind, self.args(x.args, ctx, labels=kind == "echo"))
            if x.body is None:
                return call
            return LetD([(self.temp(kind), call)], self.expr(x.body, ctx))
        if isinstance(x, s.Call):
            return self.call(x, ctx)
        if isinstance(x, (s.CompFor, s.CompIf, s.CompLet, s.CompEach)):
            return self.vector(s.Vector(x.span, (x,)), ctx)
        raise self.refuse(f"the expression {type(x).__name__}", x.span)

    def iterable(self, x: s.Expr, ctx: Ctx) -> D:
        """What a ``for`` iterates over: OpenSCAD also takes one value (``a = i * 10``)."""
        d = self.expr(x, ctx)
        if isinstance(x, (s.Vector, s.RangeE, s.Var, s.Call, s.LetE)):
            return d
        if isinstance(x, (s.Num, s.Str, s.Const)):
            return T(f"[{d.flat()}]")
        self.helpers.add("scad_each")
        return CallD("scad_each", [(None, d)])

    def is_bool(self, x: s.Expr, ctx: Ctx) -> bool:
        if isinstance(x, s.Const):
            return x.name in ("true", "false")
        if isinstance(x, s.BinOp):
            return BINARY[x.op] in (OR, AND, CMP)
        if isinstance(x, s.Unary):
            return x.op == "!"
        if isinstance(x, s.Call) and isinstance(x.func, s.Var):
            return x.func.name.startswith("is_")
        if isinstance(x, s.Var):
            return x.name in self.bool_vars
        if isinstance(x, s.Cond):
            return self.is_bool(x.then, ctx) and self.is_bool(x.other, ctx)
        return False

    def condition(self, x: s.Expr, ctx: Ctx) -> D:
        """A condition as a cgdsl bool (OpenSCAD's truth of numbers, strings, lists)."""
        d = self.expr(x, ctx)
        if self.is_bool(x, ctx):
            return d
        self.helpers.add("scad_bool")
        return CallD("scad_bool", [(None, d)])

    def name(self, x: s.Var, ctx: Ctx) -> D:
        n = x.name
        if n == "$children":
            return T("len(children)", POSTFIX)
        if n.startswith("$"):
            return T(n)
        if n == "PI":
            return T("PI")
        return T(self.var(n))

    def call(self, x: s.Call, ctx: Ctx) -> D:
        if not isinstance(x.func, s.Var):
            return T(f"{paren(self.expr(x.func, ctx), POSTFIX)}("
                     + ", ".join(d.flat() if n is None else f"{n} = {d.flat()}"
                                 for n, d in self.args(x.args, ctx)) + ")", POSTFIX)
        n = x.func.name
        d = self.resolve("function", n, ctx.owner)
        if d is not None:
            return CallD(d.cg, self.call_args(d, x.args, ctx))
        if n in self.all_vars or self._bound_here(n, ctx):
            return CallD(self.var(n), self.args(x.args, ctx))
        if n == "log" and len(x.args) == 2:
            b, v = (self.expr(a.value, ctx) for a in x.args)
            return CallD("log", [(None, v), ("base", b)])
        if n in SAME_FUNCTIONS:
            return CallD(n, self.args(x.args, ctx))
        if n in LATER_FUNCTIONS and n in self.builtins:
            return CallD(n, self.args(x.args, ctx))
        if n in HELPER_FUNCTIONS:
            helper = HELPER_FUNCTIONS[n]
            self.helpers.add(helper)
            return CallD(helper, self.args(x.args, ctx))
        if n in LATER_FUNCTIONS:
            raise self.refuse(f"the function `{n}`", x.span, f"cgdsl has no `{n}` yet")
        raise self.refuse(f"the unknown function `{n}`", x.span)

    def _bound_here(self, n: str, ctx: Ctx) -> bool:
        d = ctx.owner
        while d is not None:
            if n in d.bound:
                return True
            d = d.parent
        return False

    def vector(self, x: s.Vector, ctx: Ctx) -> D:
        comp = (s.CompFor, s.CompIf, s.CompLet, s.CompEach)
        if not any(isinstance(i, comp) for i in x.items):
            return ListD([self.expr(i, ctx) for i in x.items])
        if len(x.items) == 1:
            return self.comprehension(x.items[0], ctx)
        pieces: list[D] = []
        for i in x.items:
            if isinstance(i, comp):
                pieces.append(self.comprehension(i, ctx))
            else:
                pieces.append(ListD([self.expr(i, ctx)]))
        return CallD("concat", [(None, p) for p in pieces])

    def comprehension(self, item: s.Expr, ctx: Ctx) -> D:
        clauses: list[str] = []
        element = self.clauses(item, ctx, clauses)
        return CompD(clauses, element)

    def clauses(self, item: s.Expr, ctx: Ctx, out: list[str]) -> D:
        """Append the cgdsl clauses of a comprehension element; return the element."""
        if isinstance(item, s.CompFor):
            if item.c_style:
                raise self.refuse("a C-style `for (init; condition; update)` comprehension",
                                  item.span)
            loops = ", ".join(f"{self.var(a.name or '_')} = "
                              f"{self.iterable(a.value, ctx).flat()}" for a in item.bindings)
            out.append(f"for ({loops})")
            return self.clauses(item.body, ctx, out)
        if isinstance(item, s.CompIf):
            cond = self.condition(item.cond, ctx)
            if item.other is None:
                out.append(f"if ({cond.flat()})")
                return self.clauses(item.then, ctx, out)
            plain = (s.CompFor, s.CompIf, s.CompLet, s.CompEach)
            if not isinstance(item.then, plain) and not isinstance(item.other, plain):
                a, b = self.expr(item.then, ctx), self.expr(item.other, ctx)
                return T(f"{paren(cond, OR)} ? {paren(a, COND)} : {paren(b, COND)}", COND)
            v = self.temp("x")
            a = self.comprehension(item.then, ctx) if isinstance(item.then, plain) \
                else ListD([self.expr(item.then, ctx)])
            b = self.comprehension(item.other, ctx) if isinstance(item.other, plain) \
                else ListD([self.expr(item.other, ctx)])
            out.append(f"for ({v} = {paren(cond, OR)} ? {a.flat()} : {b.flat()})")
            return T(v)
        if isinstance(item, s.CompLet):
            for a in item.bindings:
                out.append(f"for ({self.var(a.name or '_')} = "
                           f"[{self.expr(a.value, ctx).flat()}])")
            return self.clauses(item.body, ctx, out)
        if isinstance(item, s.CompEach):
            v = self.temp("x")
            body = item.body
            src = self.comprehension(body, ctx) if isinstance(
                body, (s.CompFor, s.CompIf, s.CompLet, s.CompEach)) else self.expr(body, ctx)
            out.append(f"for ({v} = {src.flat()})")
            return T(v)
        return self.expr(item, ctx)
