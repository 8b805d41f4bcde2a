"""Expressions: names, literals, ranges, comprehensions, indexing, members, ``let``.

The part of :class:`cgdsl.eval.evaluator.Interpreter` that evaluates expression nodes
(``eval`` and its dispatch targets, except calls in :mod:`cgdsl.eval.calls` and operators
in :mod:`cgdsl.eval.operators`), as a mixin the Interpreter inherits.

Must not import cgdsl.eval.evaluator (it imports this module), lark or the geometry adapters.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cgdsl.errors import BudgetError, EvalError, Span
from cgdsl.eval import builtins as _builtins  # the core builtins; domains load on demand
from cgdsl.eval import registry, scad_hints, scad_lang
from cgdsl.eval.operators import article
from cgdsl.eval.registry import BUILTINS, CONSTANTS, did_you_mean
from cgdsl.eval.scopes import Closure, Env
from cgdsl.eval.values import Namespace, Record, is_number, show, type_name
from cgdsl.grammar import ast

_MISSING = object()


class ExpressionsMixin:
    """Evaluates expression nodes (the targets of ``Interpreter._dispatch``).

    The state (``limits``, ``_specials``, ``_module_stack``...) is set up by
    :class:`cgdsl.eval.evaluator.Interpreter`, which inherits this class; methods of
    the other mixins are reached through ``self``.
    """

    # ------------------------------------------------------------------------------
    # Expressions

    def eval(self, node: ast.Expr, env: Env) -> Any:
        """Evaluate one expression node in ``env``."""
        self.steps += 1
        if self.steps > self.limits.max_steps:
            raise BudgetError(
                f"evaluation step budget exhausted ({self.limits.max_steps:,} steps)", node.span,
                "the script runs too long: check loops and recursion (or raise the budget "
                "with --max-steps)")
        return self._dispatch[type(node)](node, env)

    def _number(self, node: ast.Number, env: Env) -> float:
        return node.value

    def _string(self, node: ast.String, env: Env) -> str:
        return node.value

    def _bool(self, node: ast.Bool, env: Env) -> bool:
        return node.value

    def _undef(self, node: ast.Undef, env: Env) -> None:
        return None

    def _name(self, node: ast.Name, env: Env) -> Any:
        scope: Env | None = env
        name = node.id
        if name[0] == "$":
            return scad_lang.special_value(self._specials, name, node.span)
        while scope is not None:
            value = scope.vars.get(name, _MISSING)
            if value is not _MISSING:
                return value
            scope = scope.parent
        for module in reversed(self._module_stack):
            later = module.pending.get(name, _MISSING)
            if later is not _MISSING:
                where = f" on line {later.line}" if isinstance(later, Span) else ""
                raise EvalError(
                    f"`{name}` is used before its definition{where}", node.span,
                    "move the definition above its first use")
            break
        value = self._load_builtin(name)
        if value is not _MISSING:
            return value
        hint = scad_hints.unknown_name_hint(name) or did_you_mean(name, env.visible_names())
        raise EvalError(f"unknown name `{name}`", node.span, hint)

    def _load_builtin(self, name: str) -> Any:
        """Bind a builtin or constant whose domain module is not imported yet.

        The domain is found in the index; failing that (or for a name that is no builtin)
        every domain is imported, so the error that follows lists every name.
        """
        _builtins.load_for(name)
        if name not in BUILTINS and name not in CONSTANTS:
            _builtins.load_all()
        self.builtin_env.vars.update({**CONSTANTS, **BUILTINS})
        return self.builtin_env.vars.get(name, _MISSING)

    def _check_size(self, n: int, span: Span | None, what: str) -> None:
        if n > self.limits.max_list:
            raise BudgetError(
                f"{what} would have {n:,} elements (limit {self.limits.max_list:,})", span)

    def _list(self, node: ast.ListLit, env: Env) -> tuple[Any, ...]:
        if len(node.items) > self.limits.max_list:
            self._check_size(len(node.items), node.span, "this list literal")
        out: list[Any] = []
        for item in node.items:
            if type(item) is ast.Each:
                out.extend(scad_lang.each_items(self.eval(item.value, env), item.value.span))
                if len(out) > self.limits.max_list:
                    self._check_size(len(out), node.span, "this list")
            else:
                out.append(self.eval(item, env))
        return tuple(out)

    def _range(self, node: ast.Range, env: Env) -> tuple[float, ...]:
        start = self._number_of(self.eval(node.start, env), node.start.span, "range start")
        stop = self._number_of(self.eval(node.stop, env), node.stop.span, "range end")
        step = 1.0
        if node.step is not None:
            step = self._number_of(self.eval(node.step, env), node.step.span, "range step")
            if step == 0:
                raise EvalError("range step must not be 0", node.step.span)
        span_steps = (stop - start) / step  # may be inf for a denormal step
        if span_steps < 0:
            return ()
        if span_steps >= self.limits.max_list:
            raise BudgetError(
                f"this range would have more than {self.limits.max_list:,} elements", node.span)
        count = math.floor(span_steps + 1e-9) + 1
        self.steps += count
        return tuple((start + np.arange(count) * step).tolist())

    def _number_of(self, value: Any, span: Span | None, what: str) -> float:
        if not is_number(value):
            raise EvalError(f"{what} must be a number, got {type_name(value)} {show(value, 40)}",
                            span)
        value = float(value)
        if not math.isfinite(value):
            raise EvalError(f"{what} must be finite, got {show(value)}", span)
        return value

    def _comprehension(self, node: ast.Comprehension, env: Env) -> tuple[Any, ...]:
        out: list[Any] = []
        self._comp(node.clause, env, out, node.span)
        return tuple(out)

    def _comp(self, clause: Any, env: Env, out: list[Any], span: Span | None) -> None:
        if isinstance(clause, ast.CompFor):
            self._comp_bindings(clause, 0, env, out, span)
        elif isinstance(clause, ast.CompIf):
            if self._condition(self.eval(clause.cond, env), clause.cond.span, "`if` condition"):
                self._comp(clause.body, env, out, span)
            elif clause.otherwise is not None:
                self._comp(clause.otherwise, env, out, span)
        elif type(clause) is ast.CompLet:
            for binding in clause.bindings:
                env = Env({binding.name: self.eval(binding.value, env)}, env)
            self._comp(clause.body, env, out, span)
        elif type(clause) is ast.Each:
            out.extend(scad_lang.each_items(self.eval(clause.value, env), clause.value.span))
            if len(out) > self.limits.max_list:
                self._check_size(len(out), span, "this list comprehension")
        else:
            out.append(self.eval(clause, env))
            if len(out) > self.limits.max_list:
                self._check_size(len(out), span, "this list comprehension")

    def _comp_bindings(
        self, clause: ast.CompFor, i: int, env: Env, out: list[Any], span: Span | None
    ) -> None:
        if i == len(clause.bindings):
            self._comp(clause.body, env, out, span)
            return
        binding = clause.bindings[i]
        seq = self.eval(binding.value, env)
        if isinstance(seq, str):
            seq = tuple(seq)
        if not isinstance(seq, tuple):
            raise EvalError(
                f"`for` needs a list to iterate over, got {type_name(seq)} {show(seq, 40)}",
                binding.value.span)
        for item in seq:
            self._comp_bindings(clause, i + 1, Env({binding.name: item}, env), out, span)

    def _index(self, node: ast.Index, env: Env) -> Any:
        target = self.eval(node.target, env)
        index = self.eval(node.index, env)
        if isinstance(target, Record):
            if not isinstance(index, str):
                raise EvalError(f"a record is indexed by a field name, got {type_name(index)}",
                                node.index.span)
            if index not in target:
                raise EvalError(f"record has no field {show(index)}", node.index.span,
                                did_you_mean(index, list(target)))
            return target[index]
        if not isinstance(target, (tuple, str)):
            raise EvalError(f"cannot index {article(type_name(target))}", node.target.span)
        if not is_number(index) or not float(index).is_integer():
            raise EvalError(
                f"index must be a whole number, got {type_name(index)} {show(index, 40)}",
                node.index.span)
        i = int(index)
        n = len(target)
        if not -n <= i < n:
            valid = f"0..{n - 1}" if n else "none: the list is empty"
            raise EvalError(f"index {i} is out of range for a {type_name(target)} of "
                            f"length {n} (valid: {valid})", node.index.span)
        return target[i]

    def _member(self, node: ast.Member, env: Env) -> Any:
        target = self.eval(node.target, env)
        name = node.name
        if isinstance(target, Namespace):
            if name in target.names:
                return target.names[name]
            raise EvalError(f"`{target.alias}` has no name `{name}`", node.span,
                            did_you_mean(name, list(target.names)))
        if isinstance(target, Record):
            if name in target:
                return target[name]
            raise EvalError(f"record has no field `{name}`", node.span,
                            did_you_mean(name, list(target)) or
                            ("fields: " + ", ".join(target) if len(target) else None))
        if isinstance(target, tuple) and name in ("x", "y", "z", "w"):
            i = "xyzw".index(name)
            if i >= len(target):
                raise EvalError(f"`.{name}` needs a vector of at least {i + 1} items, "
                                f"this one has {len(target)}", node.span)
            return target[i]
        if not _builtins.all_loaded() and name not in registry.member_names(target):
            _builtins.load_all()  # members of other domains register when those load
        return registry.lookup_member(self, target, name, node.span)  # type: ignore[arg-type]

    def _lambda(self, node: ast.Lambda, env: Env) -> Closure:
        params = tuple(ast.FParam(p, None, node.span) for p in node.params)
        return Closure("<lambda>", params, node.body, env, node.span, True)

    def _let(self, node: ast.Let, env: Env) -> Any:
        pushed = 0
        try:
            for binding in node.bindings:
                value = self.eval(binding.value, env)
                if isinstance(value, Closure) and value.is_lambda and value.name == "<lambda>":
                    value = value.renamed(binding.name)
                if binding.name[0] == "$":
                    # dynamic, as OpenSCAD's let($fn = 8) body
                    self._specials.append({binding.name: value})
                    pushed += 1
                env = Env({binding.name: value}, env)
            return self.eval(node.body, env)
        finally:
            for _ in range(pushed):
                self._specials.pop()
