"""Statements and files: running a module, definitions, ``param`` and ``import``.

The part of :class:`cgdsl.eval.evaluator.Interpreter` that runs a file's statements
(hoisting functions, refusing redefinitions and use before definition, ``-D`` overrides of
``param`` and importing other files), as a mixin the Interpreter inherits.

Must not import cgdsl.eval.evaluator (it imports this module), lark or the geometry adapters.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from cgdsl.errors import CgdslError, EvalError, ImportFailed, Span, SyntaxError_
from cgdsl.eval import scad_lang
from cgdsl.eval.results import ParamError
from cgdsl.eval.scopes import Closure, Env, FileScope, Module
from cgdsl.eval.values import Namespace, show, to_value, type_name
from cgdsl.grammar import ast
from cgdsl.grammar.parser import parse, parse_expression
from cgdsl.inputs import read_regular_bytes


class StatementsMixin:
    """Runs the statements of the main script and of imported files.

    The state (``limits``, ``_specials``, ``_module_stack``...) is set up by
    :class:`cgdsl.eval.evaluator.Interpreter`, which inherits this class; methods of
    the other mixins are reached through ``self``.
    """
    # ------------------------------------------------------------------------------
    # Modules and statements

    def _current_dir(self) -> Path:
        for module in reversed(self._module_stack):
            if module.path is not None:
                return module.path.parent
        return self.root or Path.cwd().resolve()

    def _run_module(self, program: ast.Program, module: FileScope) -> None:
        self._module_stack.append(module)
        try:
            env = module.env
            # functions are hoisted so they may call each other in any order
            self._specials.append({})  # the file's top-level `$fn = ...;`
            for stmt in program.statements:
                if isinstance(stmt, (ast.FunctionDef, ast.ModuleDef)):
                    self._define(module, stmt.name, self.make_closure(stmt, env), stmt.span)
            for stmt in program.statements:
                if isinstance(stmt, (ast.Assign, ast.ParamDecl, ast.Import)):
                    name = stmt.alias if isinstance(stmt, ast.Import) else stmt.name
                    module.pending.setdefault(name, stmt.span)
            for stmt in program.statements:
                self._statement(stmt, module)
        finally:
            self._module_stack.pop()
            self._specials.pop()

    def make_closure(self, stmt: ast.FunctionDef | ast.ModuleDef, env: Env) -> Closure:
        """The function or module value a definition statement binds."""
        cls = Module if isinstance(stmt, ast.ModuleDef) else Closure
        return cls(stmt.name, stmt.params, stmt.body, env, stmt.span, False)

    def children_of(self, index: Any, span: Span | None) -> Any:
        """``children(index)`` in the innermost module call (see scad_lang)."""
        return scad_lang.children_of(self, self._specials, index, span)

    def set_special(self, name: str, value: Any) -> None:
        """Bind a special variable (``$fn = 8;``) in the innermost dynamic frame."""
        self._specials[-1][name] = value

    def _define(self, module: FileScope, name: str, value: Any, span: Span | None) -> None:
        if name in module.env.vars:
            previous = module.defined_at.get(name)
            where = f" at line {previous.line}" if previous else ""
            hint = "values are immutable: give the new value a new name"
            if isinstance(value, Closure) and isinstance(module.env.vars[name], Closure):
                hint = ("modules, functions and values share one namespace here (OpenSCAD "
                        "keeps modules and functions apart): rename one of them")
            raise EvalError(
                f"`{name}` is already defined{where}; names cannot be redefined", span, hint)
        module.env.vars[name] = value
        module.defined_at[name] = span


    def _statement(self, stmt: ast.Stmt, module: FileScope) -> None:
        if isinstance(stmt, (ast.FunctionDef, ast.ModuleDef)):
            return
        if isinstance(stmt, ast.Assign):
            value = self.eval(stmt.value, module.env)
            if isinstance(value, Closure) and value.is_lambda and value.name == "<lambda>":
                value = value.renamed(stmt.name)
            module.pending.pop(stmt.name, None)
            self._define(module, stmt.name, value, stmt.span)
            if stmt.name.startswith("$"):
                self.set_special(stmt.name, value)
        elif isinstance(stmt, ast.ParamDecl):
            value = self._param(stmt, module)
            module.pending.pop(stmt.name, None)
            self._define(module, stmt.name, value, stmt.span)
        elif isinstance(stmt, ast.Import):
            ns = self._import(stmt)
            module.pending.pop(stmt.alias, None)
            self._define(module, stmt.alias, ns, stmt.span)
        elif isinstance(stmt, ast.ExprStmt):
            value = self.eval(stmt.expr, module.env)
            if value is not None:
                self.warn(
                    f"the value of this expression ({type_name(value)}) is not used; "
                    "name it or export it", stmt.expr.span)

    def _param(self, stmt: ast.ParamDecl, module: FileScope) -> Any:
        default = self.eval(stmt.default, module.env)
        if not module.is_main or stmt.name not in self.overrides:
            if module.is_main:
                self.param_values[stmt.name] = default
            return default
        self.used_overrides.add(stmt.name)
        raw = self.overrides[stmt.name]
        if isinstance(raw, str):
            value = self._parse_override(stmt.name, raw, default)
        else:
            value = to_value(raw)
            if _has_nan(value):
                # Python callers can pass float("nan"); scripts never hold NaN
                raise ParamError(f"-D {stmt.name}: NaN is not a value of the language",
                                 stmt.span)
        if default is not None and type_name(value) != type_name(default):
            raise ParamError(
                f"-D {stmt.name}: expected {type_name(default)} like the default "
                f"{show(default, 40)}, got {type_name(value)} {show(value, 40)}", stmt.span)
        if isinstance(default, tuple) and len(value) != len(default):
            raise ParamError(
                f"-D {stmt.name}: expected a list of {len(default)} like the default "
                f"{show(default, 40)}, got {len(value)} items", stmt.span)
        self.param_values[stmt.name] = value
        return value

    def _parse_override(self, name: str, raw: str, default: Any) -> Any:
        label = f"-D {name}"
        self.sources[label] = raw
        if isinstance(default, str) and not raw.lstrip().startswith('"'):
            return raw  # `-D label=hello` for a string parameter: the text itself
        try:
            expr = parse_expression(raw, label)
        except SyntaxError_ as exc:
            raise ParamError(f"-D {name}={raw}: {exc.message}", exc.span) from None
        try:
            return self.eval(expr, self.builtin_env)
        except CgdslError as exc:
            hint = exc.hint
            if isinstance(expr, ast.Name):
                hint = ("a -D value is read as a .cg expression: a number, a [list], "
                        "true/false, or \"text\" in quotes")
            raise ParamError(f"-D {name}={raw}: {exc.message}", exc.span, hint) from None

    def _import(self, stmt: ast.Import) -> Namespace:
        path = self.resolve_path(stmt.path, stmt.span, must_exist=True)
        if path in self._import_stack:
            raise ImportFailed(f"import cycle: {stmt.path} is already being imported", stmt.span)
        cached = self.modules.get(path)
        if cached is not None:
            return Namespace(stmt.alias, path, cached.names, stmt.span)
        try:
            text = read_regular_bytes(path, what="script").decode("utf-8-sig")
        except ImportFailed as exc:
            raise ImportFailed(f"cannot import {stmt.path}: {exc.message}", stmt.span) from None
        except UnicodeDecodeError as exc:
            raise ImportFailed(f"cannot read {stmt.path}: {exc}", stmt.span) from None
        try:
            label = os.path.relpath(path)
        except ValueError:
            label = str(path)
        if label.startswith(".."):
            label = str(path)
        self.sources[label] = text
        self._label_dirs[label] = path.parent
        program = parse(text, label)
        module = FileScope(label, path, Env({}, self.builtin_env), False)
        self._import_stack.append(path)
        try:
            self._run_module(program, module)
        finally:
            self._import_stack.pop()
        ns = Namespace(stmt.alias, path, dict(module.env.vars), stmt.span)
        self.modules[path] = ns
        return ns


def _has_nan(value: Any, depth: int = 0) -> bool:
    """Whether a number or (nested) list holds NaN."""
    if isinstance(value, float):
        return math.isnan(value)
    if isinstance(value, tuple) and depth < 8:
        return any(_has_nan(v, depth + 1) for v in value)
    return False
