"""Calls: arguments, transform chains, script functions and modules, special variables.

The part of :class:`cgdsl.eval.evaluator.Interpreter` that calls values (builtins,
closures, modules), binds arguments to parameters and keeps the call depth, as a mixin
the Interpreter inherits.

Must not import cgdsl.eval.evaluator (it imports this module), lark or the geometry adapters.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

from cgdsl.errors import EvalError, Span
from cgdsl.eval import builtins as _builtins  # the core builtins; domains load on demand
from cgdsl.eval import scad_lang
from cgdsl.eval.operators import article
from cgdsl.eval.registry import BUILTINS, BuiltinFunction, did_you_mean
from cgdsl.eval.scopes import Closure, Env, Module
from cgdsl.eval.values import type_name
from cgdsl.grammar import ast


class CallsMixin:
    """Calls functions, builtins and modules with evaluated arguments.

    The state (``limits``, ``_specials``, ``_module_stack``...) is set up by
    :class:`cgdsl.eval.evaluator.Interpreter`, which inherits this class; methods of
    the other mixins are reached through ``self``.
    """
    def _call(self, node: ast.Call, env: Env) -> Any:
        fn = self.eval(node.func, env)
        if node.chained and isinstance(fn, BuiltinFunction) and fn.name in ("echo", "assert"):
            # OpenSCAD's `echo(...) expr` / `assert(c, msg) expr`: print or check first,
            # then the value of `expr`
            head = ast.Call(node.func, node.args[:-1], False, node.span)
            self._call(head, env)
            return self.eval(node.args[-1].value, env)
        args: list[tuple[Any, Span | None]] = []
        named: list[tuple[str, Any, Span | None]] = []
        last = len(node.args) - 1
        for k, arg in enumerate(node.args):
            if k == last and node.chained and any(n[0][0] == "$" for n in named):
                # `rotate_extrude($fn = 64) translate(...) circle(1)`: the call's special
                # variables hold for its chained child too, as in OpenSCAD
                self._specials.append({n: v for n, v, _ in named if n[0] == "$"})
                try:
                    value = self.eval(arg.value, env)
                finally:
                    self._specials.pop()
            else:
                value = self.eval(arg.value, env)
            if arg.name is None:
                args.append((value, arg.span))
            else:
                named.append((arg.name, value, arg.span))
        if node.chained and isinstance(fn, Module):
            child = args.pop()
            # an undef child (`m() children()` without children) is no child, as OpenSCAD
            named.append(("children", () if child[0] is None else (child[0],), child[1]))
        elif node.chained and args[-1][0] is None and isinstance(fn, BuiltinFunction):
            # `translate(v) children()` with no children: OpenSCAD's empty object stays
            # empty (undef), so modules called without children work as there
            return None
        elif node.chained:
            # `translate(v = [1, 0, 0]) cube(1)`: the chained value fills the first
            # parameter after the positional ones that was not given by name
            child = args.pop()
            target = _chain_parameter(fn, len(args), {n for n, _, _ in named})
            if target is None:
                args.append(child)
            else:
                named.append((target, child[0], child[1]))
        return self.apply(fn, args, named, node.span, node)

    def apply(
        self,
        fn: Any,
        args: Sequence[tuple[Any, Span | None]],
        named: Sequence[tuple[str, Any, Span | None]],
        span: Span | None,
        node: ast.Call | None,
    ) -> Any:
        """Call ``fn`` with evaluated arguments (with their spans)."""
        self.calls += 1
        self._last_call_span = span
        if isinstance(fn, BuiltinFunction):
            if self._specials_active or any(n[0][0] == "$" for n in named):
                named, specials = scad_lang.split_specials(named)
                params = scad_lang.resolution_params(fn)
                if params:
                    # parameters filled by position are given too (`circle(3, 12)`)
                    by_position = {p.name for p in fn.positional[:len(args)]}
                    named = scad_lang.resolution_args(
                        [p for p in params if p not in by_position], named, specials,
                        self._specials, span)
            return fn.invoke(self, span, args, named)  # type: ignore[arg-type]
        if isinstance(fn, Closure):
            if isinstance(fn, Module) or any(n[0][0] == "$" for n in named):
                return self._call_dynamic(fn, args, named, span)
            return self._call_closure(fn, args, named, span)
        what = type_name(fn)
        if node is not None and isinstance(node.func, (ast.Name, ast.Member)):
            label = node.func.id if isinstance(node.func, ast.Name) else node.func.name
            hint = None
            if isinstance(node.func, ast.Name):
                _builtins.load_for(label)  # so a hidden builtin of any domain is named
            if isinstance(node.func, ast.Name) and label in BUILTINS:
                where = ""
                for module in reversed(self._module_stack):
                    defined = module.defined_at.get(label)
                    if defined is not None:
                        where = f" on line {defined.line}"
                        break
                hint = (f"the name `{label}` defined{where} hides the builtin `{label}`; "
                        "rename it")
            raise EvalError(f"`{label}` is not a function (it is {article(what)})", span, hint)
        raise EvalError(f"cannot call {article(what)}", span)

    @property
    def _specials_active(self) -> bool:
        """Whether any dynamic frame binds a special variable (else builtins keep their
        own resolution defaults and the lookup is skipped)."""
        return any(self._specials)

    def _call_dynamic(
        self,
        fn: Closure,
        args: Sequence[tuple[Any, Span | None]],
        named: Sequence[tuple[str, Any, Span | None]],
        span: Span | None,
    ) -> Any:
        """Call a module, or a function given ``$name = value`` arguments: those (and a
        module's children) form a dynamic frame for the body."""
        declared = [item for item in named if item[0] in fn.dollar]  # `module m($fn = 8)`
        named, frame = scad_lang.split_specials(
            [item for item in named if item[0] not in fn.dollar])
        named = named + declared
        if isinstance(fn, Module):
            kids: tuple[Any, ...] = ()
            rest = []
            for item in named:
                if item[0] == "children":
                    kids = scad_lang.child_list(item[1], item[2], False)
                else:
                    rest.append(item)
            named = rest
            frame[scad_lang.CHILDREN_KEY] = kids
            frame["$children"] = float(len(kids))
        self._specials.append(frame)
        try:
            return self._call_closure(fn, args, named, span)
        finally:
            self._specials.pop()

    def _call_closure(
        self,
        fn: Closure,
        args: Sequence[tuple[Any, Span | None]],
        named: Sequence[tuple[str, Any, Span | None]],
        span: Span | None,
    ) -> Any:
        params = fn.params
        if not named and len(args) == len(params):
            # fast path: every parameter given by position
            frame = Env({p.name: a[0] for p, a in zip(params, args)}, fn.env)
            return self._run_body(fn, frame, span)
        if len(args) > len(params):
            raise EvalError(
                f"{fn.name}() takes {len(params)} argument{'s' if len(params) != 1 else ''} "
                f"({len(args)} given)", args[len(params)][1] or span,
                f"defined as {fn.describe()}")
        local: dict[str, Any] = {}
        for p, (value, _) in zip(params, args):
            local[p.name] = value
        names = [p.name for p in params]
        for name, value, arg_span in named:
            if name not in names:
                raise EvalError(f"{fn.name}() has no parameter `{name}`", arg_span,
                                did_you_mean(name, names) or f"defined as {fn.describe()}")
            if name in local:
                raise EvalError(f"{fn.name}(): argument `{name}` given twice", arg_span)
            local[name] = value
        frame = Env(local, fn.env)
        for p in params:
            if p.name not in local:
                if p.default is None:
                    raise EvalError(f"{fn.name}() missing argument `{p.name}`", span,
                                    f"defined as {fn.describe()}")
                local[p.name] = self.eval(p.default, frame)
        return self._run_body(fn, frame, span)

    def _run_body(self, fn: Closure, frame: Env, span: Span | None) -> Any:
        self.depth += 1
        if self.depth > self.max_depth_seen:
            self.max_depth_seen = self.depth
        try:
            if self.depth > self.limits.max_depth:
                raise EvalError(
                    f"recursion too deep: more than {self.limits.max_depth} nested calls "
                    f"(in {fn.name})", span, "check that the recursion reaches its base case")
            if fn.dollar:
                self._specials.append({n: frame.vars[n] for n in fn.dollar})
                try:
                    return self.eval(fn.body, frame)
                finally:
                    self._specials.pop()
            return self.eval(fn.body, frame)
        finally:
            self.depth -= 1


def _chain_parameter(fn: Any, n_positional: int, named: set[str]) -> str | None:
    """The parameter a transform chain's right side binds to, or None for positional."""
    if isinstance(fn, BuiltinFunction):
        names = [p.name for p in fn.positional
                 if p.kind is not inspect.Parameter.POSITIONAL_ONLY]
        if len(names) != len(fn.positional):
            return None
    elif isinstance(fn, Closure):
        names = [p.name for p in fn.params]
    else:
        return None
    if not named:
        return None  # plain positional: the usual case, and errors read naturally
    for name in names[n_positional:]:
        if name not in named:
            return name
    return None
