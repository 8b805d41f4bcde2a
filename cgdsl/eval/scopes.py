"""Script functions, script modules and scopes: the values the evaluator binds names in.

``Closure`` (a function or lambda), ``Module`` (an OpenSCAD-style module), ``Env`` (a
scope: names plus a parent) and ``FileScope`` (a file being evaluated: its top-level scope
and the names it defines later). Re-exported by :mod:`cgdsl.eval.evaluator`.

Must not import lark, the parser, the evaluator or the geometry adapters.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cgdsl.errors import Span
from cgdsl.eval.values import Function
from cgdsl.grammar import ast


class Closure(Function):
    """A script function (``function f(a) = ...;``) or lambda (``(a) -> ...``)."""

    __slots__ = ("name", "params", "body", "env", "span", "is_lambda", "dollar")

    def __init__(
        self,
        name: str,
        params: tuple[ast.FParam, ...],
        body: ast.Expr,
        env: Env,
        span: Span | None,
        is_lambda: bool,
    ):
        self.name = name
        self.params = params
        self.body = body
        self.env = env
        self.span = span
        self.is_lambda = is_lambda
        # parameters named `$fn` etc. are special variables: dynamic inside the body
        self.dollar = tuple(p.name for p in params if p.name[0] == "$")

    def describe(self) -> str:
        names = ", ".join(p.name for p in self.params)
        return f"function {self.name}({names})"

    def renamed(self, name: str) -> Closure:
        return Closure(name, self.params, self.body, self.env, self.span, self.is_lambda)


class Module(Closure):
    """A script module (``module m(a) { ... }``): a Closure whose body is a Block and
    whose call also takes its children (see :mod:`cgdsl.eval.scad_lang`)."""

    __slots__ = ()

    def describe(self) -> str:
        names = ", ".join(p.name for p in self.params)
        return f"module {self.name}({names})"


class Env:
    """A scope: names bound here plus a parent scope."""

    __slots__ = ("vars", "parent")

    def __init__(self, vars: dict[str, Any], parent: Env | None):
        self.vars = vars
        self.parent = parent

    def visible_names(self) -> list[str]:
        names: list[str] = []
        env: Env | None = self
        while env is not None:
            names.extend(env.vars)
            env = env.parent
        return names


@dataclass
class FileScope:
    """A file being evaluated."""

    label: str
    path: Path | None
    env: Env
    is_main: bool
    pending: dict[str, Span | None] = field(default_factory=dict)
    defined_at: dict[str, Span | None] = field(default_factory=dict)
