"""The .cg abstract syntax tree: frozen dataclasses, one per construct.

Every node's last field is ``span`` (a :class:`cgdsl.errors.Span`), excluded from
equality and repr so that tests compare structure only. Nodes hold no behaviour; the
evaluator (cgdsl.eval) interprets them. Nodes have slots (no ``__dict__``): a script's
tree is a third of the memory, and the cyclic GC tracks one object per node, not two.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cgdsl.errors import Span

__all__ = [
    "Node", "Expr", "Stmt", "Program",
    "Number", "String", "Bool", "Undef", "Name", "ListLit", "Range", "Comprehension",
    "CompFor", "CompIf", "Binding", "Call", "Arg", "Index", "Member", "Unary", "Binary",
    "Logical", "Compare", "Conditional", "Lambda", "Let",
    "Assign", "ParamDecl", "FunctionDef", "FParam", "Import", "ExprStmt",
    "Each", "Block", "ModuleDef", "CompLet",
]


def _span() -> Span | None:
    return field(default=None, compare=False, repr=False)  # type: ignore[return-value]


@dataclass(frozen=True, slots=True)
class Node:
    """Base of every AST node."""


@dataclass(frozen=True, slots=True)
class Expr(Node):
    """Base of expressions."""


@dataclass(frozen=True, slots=True)
class Stmt(Node):
    """Base of statements."""


@dataclass(frozen=True, slots=True)
class Number(Expr):
    value: float
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class String(Expr):
    value: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Bool(Expr):
    value: bool
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Undef(Expr):
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Name(Expr):
    id: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class ListLit(Expr):
    items: tuple[Expr, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Range(Expr):
    """``[start : stop]`` or ``[start : step : stop]``, both ends inclusive."""

    start: Expr
    step: Expr | None
    stop: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Binding(Node):
    """``name = value`` inside ``let(...)`` or ``for(...)``."""

    name: str
    value: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class CompFor(Node):
    """``for (a = xs, b = ys) body``: nested loops, ``a`` outermost."""

    bindings: tuple[Binding, ...]
    body: CompFor | CompIf | Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class CompIf(Node):
    """``if (cond) body`` or ``if (cond) body else otherwise`` in a comprehension."""

    cond: Expr
    body: CompFor | CompIf | Expr
    otherwise: CompFor | CompIf | Expr | None = None
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class CompLet(Node):
    """``let (a = 1) clause`` inside a comprehension, before a for/if/each clause."""

    bindings: tuple[Binding, ...]
    body: CompFor | CompIf | CompLet | Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Each(Expr):
    """``each list`` inside a list literal or comprehension: its items, spliced in."""

    value: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Comprehension(Expr):
    clause: CompFor
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Arg(Node):
    """A call argument; ``name`` is None for positional ones."""

    name: str | None
    value: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Call(Expr):
    """``func(args)``; ``chained`` when the last argument came from ``f(a) g(b)``."""

    func: Expr
    args: tuple[Arg, ...]
    chained: bool = False
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Index(Expr):
    target: Expr
    index: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Member(Expr):
    target: Expr
    name: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Unary(Expr):
    """``-x``, ``+x`` or ``!x``."""

    op: str
    operand: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Binary(Expr):
    """Arithmetic and solid operators: ``+ - * / % ^ &``."""

    op: str
    left: Expr
    right: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Logical(Expr):
    """Short-circuit ``&&`` and ``||``."""

    op: str
    left: Expr
    right: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Compare(Expr):
    op: str
    left: Expr
    right: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Conditional(Expr):
    cond: Expr
    then: Expr
    otherwise: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Lambda(Expr):
    params: tuple[str, ...]
    body: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Let(Expr):
    bindings: tuple[Binding, ...]
    body: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Assign(Stmt):
    name: str
    value: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class ParamDecl(Stmt):
    name: str
    default: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class FParam(Node):
    name: str
    default: Expr | None
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class FunctionDef(Stmt):
    name: str
    params: tuple[FParam, ...]
    body: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Import(Stmt):
    path: str
    alias: str
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class ExprStmt(Stmt):
    expr: Expr
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Block(Expr):
    """A module body: statements whose expression values are unioned (OpenSCAD's
    implicit union); its names are local to the block."""

    statements: tuple[Stmt, ...]
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class ModuleDef(Stmt):
    """``module name(params) { statements }``: a function of ``params`` and of the
    children given at the call (``name(a) child`` or ``name(a, children = [...])``)."""

    name: str
    params: tuple[FParam, ...]
    body: Block
    span: Span | None = _span()


@dataclass(frozen=True, slots=True)
class Program(Node):
    statements: tuple[Stmt, ...]
    span: Span | None = _span()
