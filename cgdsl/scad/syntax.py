"""The AST of OpenSCAD programs as the translator reads them, and its error.

Plain frozen dataclasses; every node carries the :class:`~cgdsl.errors.Span` of its
first token. Must not import lark, cgdsl.grammar, cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cgdsl.errors import CgdslError, Span

__all__ = [
    "TranslateError", "Expr", "Num", "Str", "Const", "Var", "Vector", "RangeE", "Call",
    "Index", "Member", "Unary", "BinOp", "Cond", "LetE", "FuncLit", "EchoE", "AssertE",
    "CompFor", "CompIf", "CompLet", "CompEach", "Arg", "Param", "Stmt", "Assign",
    "Instance", "IfStmt", "Block", "ModuleDef", "FunctionDef", "UseStmt",
]


class TranslateError(CgdslError):
    """An OpenSCAD construct the translator cannot bring over (or a syntax error)."""


@dataclass(frozen=True)
class Expr:
    span: Span


@dataclass(frozen=True)
class Num(Expr):
    value: float


@dataclass(frozen=True)
class Str(Expr):
    value: str


@dataclass(frozen=True)
class Const(Expr):
    name: str  # "true" | "false" | "undef"


@dataclass(frozen=True)
class Var(Expr):
    name: str  # may start with "$"


@dataclass(frozen=True)
class Arg:
    name: str | None
    value: Expr
    span: Span


@dataclass(frozen=True)
class Param:
    name: str
    default: Expr | None
    span: Span


@dataclass(frozen=True)
class Vector(Expr):
    items: tuple[Expr, ...]


@dataclass(frozen=True)
class RangeE(Expr):
    start: Expr
    step: Expr | None
    end: Expr


@dataclass(frozen=True)
class Call(Expr):
    func: Expr
    args: tuple[Arg, ...]


@dataclass(frozen=True)
class Index(Expr):
    target: Expr
    index: Expr


@dataclass(frozen=True)
class Member(Expr):
    target: Expr
    name: str


@dataclass(frozen=True)
class Unary(Expr):
    op: str
    operand: Expr


@dataclass(frozen=True)
class BinOp(Expr):
    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Cond(Expr):
    cond: Expr
    then: Expr
    other: Expr


@dataclass(frozen=True)
class LetE(Expr):
    bindings: tuple[Arg, ...]
    body: Expr


@dataclass(frozen=True)
class FuncLit(Expr):
    params: tuple[Param, ...]
    body: Expr


@dataclass(frozen=True)
class EchoE(Expr):
    args: tuple[Arg, ...]
    body: Expr | None


@dataclass(frozen=True)
class AssertE(Expr):
    args: tuple[Arg, ...]
    body: Expr | None


# list-comprehension elements (inside a Vector)
@dataclass(frozen=True)
class CompFor(Expr):
    bindings: tuple[Arg, ...]
    body: Expr
    c_style: bool = False


@dataclass(frozen=True)
class CompIf(Expr):
    cond: Expr
    then: Expr
    other: Expr | None


@dataclass(frozen=True)
class CompLet(Expr):
    bindings: tuple[Arg, ...]
    body: Expr


@dataclass(frozen=True)
class CompEach(Expr):
    body: Expr


@dataclass(frozen=True)
class Stmt:
    span: Span


@dataclass(frozen=True)
class Assign(Stmt):
    name: str
    value: Expr


@dataclass(frozen=True)
class Instance(Stmt):
    """A module instantiation ``name(args) child`` with its modifiers (``# % ! *``)."""

    name: str
    args: tuple[Arg, ...]
    children: tuple[Stmt, ...]
    modifiers: str = ""
    has_block: bool = False


@dataclass(frozen=True)
class IfStmt(Stmt):
    cond: Expr
    then: tuple[Stmt, ...]
    other: tuple[Stmt, ...] | None
    modifiers: str = ""


@dataclass(frozen=True)
class Block(Stmt):
    body: tuple[Stmt, ...]


@dataclass(frozen=True)
class ModuleDef(Stmt):
    name: str
    params: tuple[Param, ...]
    body: tuple[Stmt, ...]


@dataclass(frozen=True)
class FunctionDef(Stmt):
    name: str
    params: tuple[Param, ...]
    body: Expr


@dataclass(frozen=True)
class UseStmt(Stmt):
    kind: str  # "use" | "include"
    path: str
    program: tuple[Stmt, ...] = field(default=())
