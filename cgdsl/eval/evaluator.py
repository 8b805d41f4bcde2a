"""The .cg evaluator: runs an AST eagerly, with immutable values, and records the model.

Evaluation is *eager*: a statement ``part = box(10) - cylinder(r=2, h=20);`` calls the
geometry builtins at once and binds the resulting immutable value. Solids carry their
construction tree (:class:`cgdsl.model.Node`) so exporters can still replay it (exact
STEP). The result of running a script is an :class:`EvalResult`: the recorded exports,
echoes, assertion results, warnings, resolved parameters and statistics. Writing files
is a separate step (:mod:`cgdsl.eval.build`).

Rules (see docs/language.md): names are immutable (defining a name twice in one scope is
an error); functions are hoisted within their file, values are not (using a name before
its definition is an error naming the line); conditions must be booleans; numbers are
floats; angles are degrees. Evaluation is bounded: a step budget, a call-depth limit and
size limits on lists, ranges and strings, so a script can neither hang nor exhaust
memory; each is a clear error at the script position.

Must not import lark (only cgdsl.grammar does).
"""

from __future__ import annotations

import gc
import inspect
import math
import operator
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cgdsl.display import ResultDisplay
from cgdsl.errors import (
    BudgetError,
    CgdslError,
    CgdslWarning,
    EvalError,
    ExportError,
    ImportFailed,
    Span,
    SyntaxError_,
)
from cgdsl.eval import builtins as _builtins  # the core builtins; domains load on demand
from cgdsl.eval import guards, registry, scad_hints, scad_lang
from cgdsl.eval.file_policy import refuse_hard_links
from cgdsl.eval.registry import BUILTINS, CONSTANTS, BuiltinFunction, did_you_mean
from cgdsl.eval.values import Function, Namespace, Record, is_number, show, to_value, type_name
from cgdsl.grammar import ast
from cgdsl.grammar.parser import parse, parse_expression
from cgdsl.inputs import read_regular_bytes

__all__ = [
    "Interpreter",
    "Closure",
    "Limits",
    "EvalResult",
    "Export",
    "Echo",
    "AssertionResult",
    "WarningRecord",
    "ParamError",
    "evaluate_file",
    "evaluate_source",
    "CONSTANTS",
]


class ParamError(EvalError):
    """A ``-D name=value`` override is wrong (unknown name, wrong type): a usage error."""




@dataclass(frozen=True)
class Limits:
    """Bounds that keep evaluation finite.

    Attributes:
        max_steps: expression evaluations per run (a budget against endless loops).
        max_depth: nested script function calls (recursion depth).
        max_list: elements in one list, range or comprehension.
        max_string: characters in one string.
        max_elements: list items one operation may walk in one value, shared sublists
            counted each time they appear (see :mod:`cgdsl.eval.guards`).
        max_exports: ``export(...)`` requests per script.
        max_output_bytes: bytes a build may write in all (checked while writing).
    """

    max_steps: int = 5_000_000
    max_depth: int = 1000
    max_list: int = 2_000_000
    max_string: int = 10_000_000
    max_elements: int = guards.MAX_ELEMENTS
    max_exports: int = 1000
    max_output_bytes: int = 256 * 1024**2


@dataclass(frozen=True)
class Export:
    """One ``export(value, "name.ext", options...)`` request."""

    value: Any
    name: str
    options: Mapping[str, Any]
    span: Span | None


@dataclass(frozen=True)
class Echo:
    text: str
    span: Span | None


@dataclass(frozen=True)
class AssertionResult:
    passed: bool
    message: str
    span: Span | None


@dataclass(frozen=True)
class WarningRecord:
    message: str
    span: Span | None
    count: int = 1


@dataclass(repr=False)
class EvalResult(ResultDisplay):
    """What running a script produced (nothing is written until asked).

    Attributes:
        path: the script file (None for source text).
        file: the label used in spans and messages.
        exports: the export requests, in script order.
        echoes: echo output, in order.
        assertions: every assertion evaluated, passed or not.
        warnings: warnings with their spans (duplicates counted, not repeated).
        params: the resolved value of each ``param``.
        names: the top-level names of the script.
        stats: evaluation statistics (steps, calls, max_depth, seconds...).
        sources: the source text of every file involved, by label (for rendering).
        written: report data of the files written (filled by the build step).
    """

    path: Path | None
    file: str
    exports: list[Export]
    echoes: list[Echo]
    assertions: list[AssertionResult]
    warnings: list[WarningRecord]
    params: dict[str, Any]
    names: dict[str, Any]
    stats: dict[str, Any]
    sources: dict[str, str]
    written: list[dict[str, Any]] = field(default_factory=list)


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


_MISSING = object()

#: The comparison operators of the grammar (COMP_OP), for numbers and strings.
_COMPARISONS: dict[str, Callable[[Any, Any], bool]] = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}


@dataclass
class _Module:
    """A file being evaluated."""

    label: str
    path: Path | None
    env: Env
    is_main: bool
    pending: dict[str, Span | None] = field(default_factory=dict)
    defined_at: dict[str, Span | None] = field(default_factory=dict)


class Interpreter:
    """Evaluates .cg programs. One instance runs one main script (and its imports).

    Args:
        params: ``-D`` overrides, name -> text (parsed as a .cg expression) or a value.
        limits: evaluation bounds.
        root: folder that confines imports and file reads (default: the main
            script's folder).
        strict_params: raise ParamError for an override the script does not declare
            (multi-script builds check that across all scripts instead).
    """

    def __init__(
        self,
        params: Mapping[str, Any] | None = None,
        limits: Limits | None = None,
        root: Path | None = None,
        strict_params: bool = True,
    ):
        self.strict_params = strict_params

        self.overrides = dict(params or {})
        self.used_overrides: set[str] = set()
        self.limits = limits or Limits()
        self.root = root.resolve() if root is not None else None
        self.sources: dict[str, str] = {}
        self.exports: list[Export] = []
        self.echoes: list[Echo] = []
        self.assertions: list[AssertionResult] = []
        self._warnings: dict[tuple[str, Span | None], int] = {}
        self.param_values: dict[str, Any] = {}
        self.steps = 0
        self.calls = 0
        self.depth = 0
        self.max_depth_seen = 0
        self.main_label: str | None = None
        self.modules: dict[Path, Namespace] = {}
        self._import_stack: list[Path] = []
        self._module_stack: list[_Module] = []
        self.builtin_env = Env({**CONSTANTS, **BUILTINS}, None)
        self.on_echo: Callable[[Echo], None] | None = None
        self._last_call_span: Span | None = None
        self._label_dirs: dict[str, Path] = {}  # file label -> folder, for relative paths
        # dynamically scoped special variables ($fn, $children...), innermost last
        self._specials: list[dict[str, Any]] = []
        self._dispatch: dict[type, Callable[[Any, Env], Any]] = {
            ast.Number: self._number,
            ast.String: self._string,
            ast.Bool: self._bool,
            ast.Undef: self._undef,
            ast.Name: self._name,
            ast.ListLit: self._list,
            ast.Range: self._range,
            ast.Comprehension: self._comprehension,
            ast.Call: self._call,
            ast.Index: self._index,
            ast.Member: self._member,
            ast.Unary: self._unary,
            ast.Binary: self._binary,
            ast.Logical: self._logical,
            ast.Compare: self._compare,
            ast.Conditional: self._conditional,
            ast.Lambda: self._lambda,
            ast.Let: self._let,
            ast.Block: lambda n, e: scad_lang.block_statements(self, n, e, Env),
            ast.Each: scad_lang.each_outside,
        }

    # ------------------------------------------------------------------------------
    # Entry points

    def run_file(self, path: str | Path) -> EvalResult:
        """Evaluate the script at ``path``."""
        path = Path(path)
        label = str(path)
        try:
            # regular files only (a FIFO blocked for ever), size-bounded
            text = read_regular_bytes(path, what="script").decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise self._not_utf8(path, label, exc) from None
        if self.root is None:
            self.root = path.resolve().parent
        return self.run_source(text, label, path)

    def _not_utf8(self, path: Path, label: str, exc: UnicodeDecodeError) -> ImportFailed:
        """The error for a script that is not UTF-8, at the line and column of the bad byte."""
        raw = path.read_bytes()
        start = raw.rfind(b"\n", 0, exc.start) + 1
        line = raw.count(b"\n", 0, exc.start) + 1
        column = len(raw[start:exc.start].decode("utf-8", "replace")) + 1
        # shown with the bad bytes replaced, so the caret has a line to point into
        self.sources[label] = raw.decode("utf-8", "replace")
        return ImportFailed(
            f"the script is not valid UTF-8 (byte 0x{raw[exc.start]:02x})",
            Span(label, line, column, line, column + 1), "save the file as UTF-8")

    def run_source(self, text: str, file: str = "<input>", path: Path | None = None) -> EvalResult:
        """Evaluate source text; ``path`` (if any) locates relative imports."""
        if self.root is None:
            self.root = (path.resolve().parent if path else Path.cwd().resolve())
        self.main_label = file
        self.sources[file] = text
        if path is not None:
            self._label_dirs[file] = path.resolve().parent
        started = time.perf_counter()
        program = parse(text, file)
        module = _Module(file, path.resolve() if path else None,
                         Env({}, self.builtin_env), True)
        old_limit = sys.getrecursionlimit()
        # script recursion goes through ~10 Python frames per call; allow the depth
        # limit to be reached before Python's own limit (RecursionError is a fallback)
        sys.setrecursionlimit(max(old_limit, self.limits.max_depth * 40 + 2000))
        try:
            with _tree_outside_gc():
                self._run_module(program, module)
        except RecursionError:
            raise EvalError(
                "recursion too deep (nesting exceeds what the evaluator can hold)",
                self._last_call_span, "check that the recursion reaches its base case",
            ) from None
        finally:
            sys.setrecursionlimit(old_limit)
        unused = set(self.overrides) - self.used_overrides
        if unused and self.strict_params:
            name = sorted(unused)[0]
            raise ParamError(
                f"-D {name}: the script has no parameter `{name}`", None,
                did_you_mean(name, list(self.param_values)) or (
                    "parameters: " + ", ".join(self.param_values) if self.param_values
                    else "the script declares no `param`"))
        elapsed = time.perf_counter() - started
        return EvalResult(
            path=path,
            file=file,
            exports=list(self.exports),
            echoes=list(self.echoes),
            assertions=list(self.assertions),
            warnings=self.warnings,
            params=dict(self.param_values),
            names=dict(module.env.vars),
            stats={
                "steps": self.steps,
                "calls": self.calls,
                "max_depth": self.max_depth_seen,
                "statements": len(program.statements),
                "exports": len(self.exports),
                "seconds": round(elapsed, 6),
            },
            sources=dict(self.sources),
        )

    @property
    def warnings(self) -> list[WarningRecord]:
        """Warnings so far, in first-seen order, with repeat counts."""
        return [WarningRecord(m, s, n) for (m, s), n in self._warnings.items()]

    # ------------------------------------------------------------------------------
    # The registry's Interpreter protocol

    def charge(self, steps: int, span: Span | None) -> None:
        """Count work done outside :meth:`eval` (a builtin walking a big list)."""
        self.steps += steps
        if self.steps > self.limits.max_steps:
            raise BudgetError(
                f"evaluation step budget exhausted ({self.limits.max_steps:,} steps)", span,
                "the script runs too long: check loops and recursion (or raise the budget "
                "with --max-steps)")

    def warn(self, message: str, span: Span | None) -> None:
        key = (message, span)
        self._warnings[key] = self._warnings.get(key, 0) + 1

    def call_value(self, fn: Any, args: Sequence[Any], named: dict[str, Any], span: Span) -> Any:
        return self.apply(fn, [(a, span) for a in args],
                          [(k, v, span) for k, v in named.items()], span, None)

    def resolve_path(self, path: str, span: Span | None, must_exist: bool = True) -> Path:
        if not isinstance(path, str) or not path or "\0" in path:
            raise ImportFailed(f"invalid file name {show(path)}", span)
        # relative to the file that contains the call (a library function reading
        # "cage.obj" reads it beside the library, wherever it is called from)
        base = self._label_dirs.get(span.file) if span is not None else None
        if base is None:
            base = self._current_dir()
        p = Path(path)
        if p.is_absolute():
            raise ImportFailed(
                f"absolute paths are not allowed: {path}", span,
                "use a path relative to the script's folder")
        try:
            resolved = (base / p).resolve()
            root = self.root or base
            inside = resolved.is_relative_to(root)
            exists = inside and (not must_exist or resolved.is_file())
            other = inside and not exists and resolved.exists()  # a FIFO, device, folder
        except (OSError, RuntimeError) as exc:  # ENAMETOOLONG; a symlink loop (3.11)
            why = getattr(exc, "strerror", None) or str(exc)
            raise ImportFailed(f"cannot use the file name {show(path, 80)}: {why}", span
                               ) from None
        if not inside:
            raise ImportFailed(
                f"{path} is outside the script's folder tree ({root})", span,
                "scripts may only read files in their own folder or below")
        if other:
            raise ImportFailed(f"{path} is not a regular file (a folder, pipe or device)", span)
        if not exists:
            raise ImportFailed(f"no such file: {path} (looked in {base})", span)
        refuse_hard_links(resolved, path, span)
        return resolved

    def record_export(self, value: Any, name: str, options: dict[str, Any], span: Span) -> None:
        if span is not None and span.file != self.main_label:
            return  # exports of imported files are ignored (they are libraries here)
        if len(self.exports) >= self.limits.max_exports:
            raise BudgetError(
                f"more than {self.limits.max_exports:,} exports", span,
                "export fewer files, or raise the budget with --max-exports")
        for previous in self.exports:
            if previous.name == name:
                where = f"line {previous.span.line}" if previous.span else "earlier"
                raise ExportError(f"`{name}` is already exported ({where})", span)
        self.exports.append(Export(value, name, dict(options), span))

    def record_echo(self, text: str, span: Span | None) -> None:
        echo = Echo(text, span)
        self.echoes.append(echo)
        if self.on_echo is not None:
            self.on_echo(echo)

    def record_assertion(self, passed: bool, message: str, span: Span | None) -> None:
        self.assertions.append(AssertionResult(passed, message, span))

    def source_text(self, span: Span | None) -> str | None:
        """The source text covered by ``span`` (single or multi-line), if known."""
        if span is None or span.file not in self.sources:
            return None
        lines = self.sources[span.file].split("\n")
        if span.line == span.end_line:
            return lines[span.line - 1][span.column - 1 : span.end_column - 1]
        parts = [lines[span.line - 1][span.column - 1 :]]
        parts.extend(lines[span.line : span.end_line - 1])
        parts.append(lines[span.end_line - 1][: span.end_column - 1])
        return "\n".join(parts)

    # ------------------------------------------------------------------------------
    # Modules and statements

    def _current_dir(self) -> Path:
        for module in reversed(self._module_stack):
            if module.path is not None:
                return module.path.parent
        return self.root or Path.cwd().resolve()

    def _run_module(self, program: ast.Program, module: _Module) -> None:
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

    def _define(self, module: _Module, name: str, value: Any, span: Span | None) -> None:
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


    def _statement(self, stmt: ast.Stmt, module: _Module) -> None:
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

    def _param(self, stmt: ast.ParamDecl, module: _Module) -> Any:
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
        module = _Module(label, path, Env({}, self.builtin_env), False)
        self._import_stack.append(path)
        try:
            self._run_module(program, module)
        finally:
            self._import_stack.pop()
        ns = Namespace(stmt.alias, path, dict(module.env.vars), stmt.span)
        self.modules[path] = ns
        return ns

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
            raise EvalError(f"`{label}` is not a function (it is {_article(what)})", span, hint)
        raise EvalError(f"cannot call {_article(what)}", span)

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
            raise EvalError(f"cannot index {_article(type_name(target))}", node.target.span)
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

    def _unary(self, node: ast.Unary, env: Env) -> Any:
        value = self.eval(node.operand, env)
        if node.op == "!":
            if _is_solid(value) or _is_profile(value, value):
                raise EvalError(
                    f"`!` negates a bool, got {_article(type_name(value))}", node.span,
                    "`!` is OpenSCAD's root modifier; .cg has no modifiers: remove it "
                    "(export only this part to look at it alone)")
            return not self._condition(value, node.operand.span, "operand of `!`")
        if node.op == "+":
            if is_number(value) or _is_numeric_list(value):
                return value
        else:
            if is_number(value):
                return -float(value)
            if _is_numeric_list(value):
                return _negate(value)
        raise EvalError(f"cannot apply unary `{node.op}` to {_article(type_name(value))}",
                        node.span)

    def _condition(self, value: Any, span: Span | None, what: str) -> bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise EvalError(f"{what} must be a bool, got {type_name(value)} {show(value, 40)}",
                        span, "compare explicitly, e.g. `n > 0` or `x != undef`")

    def _logical(self, node: ast.Logical, env: Env) -> bool:
        left = self._condition(self.eval(node.left, env), node.left.span,
                               f"left operand of `{node.op}`")
        if node.op == "&&" and not left:
            return False
        if node.op == "||" and left:
            return True
        return self._condition(self.eval(node.right, env), node.right.span,
                               f"right operand of `{node.op}`")

    def _conditional(self, node: ast.Conditional, env: Env) -> Any:
        if self._condition(self.eval(node.cond, env), node.cond.span, "condition"):
            return self.eval(node.then, env)
        return self.eval(node.otherwise, env)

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

    def _compare(self, node: ast.Compare, env: Env) -> bool:
        left = self.eval(node.left, env)
        right = self.eval(node.right, env)
        op = node.op
        if type(left) is float and type(right) is float:
            return _COMPARISONS[op](left, right)
        if op == "==":
            return _equal(left, right)
        if op == "!=":
            return not _equal(left, right)
        if is_number(left) and is_number(right):
            a, b = float(left), float(right)
        elif isinstance(left, str) and isinstance(right, str):
            a, b = left, right  # type: ignore[assignment]
        else:
            raise EvalError(
                f"cannot compare {_article(type_name(left))} and {_article(type_name(right))} "
                f"with `{op}`", node.span, "`<`, `<=`, `>`, `>=` compare numbers or strings")
        return _COMPARISONS[op](a, b)

    def _binary(self, node: ast.Binary, env: Env) -> Any:
        left = self.eval(node.left, env)
        right = self.eval(node.right, env)
        if type(left) is float and type(right) is float:
            # fast path for the overwhelmingly common number-number case
            op = node.op
            if op == "+":
                r = left + right
            elif op == "-":
                r = left - right
            elif op == "*":
                r = left * right
            else:
                return _arith(op, left, right, node.span, node.right.span)
            if r - r == 0.0:  # finite (inf - inf and nan - nan are nan)
                return r
            return _arith(op, left, right, node.span, node.right.span)
        return self.binary(node.op, left, right, node.span, node.right.span)

    def binary(
        self, op: str, left: Any, right: Any, span: Span | None, right_span: Span | None = None
    ) -> Any:
        """Apply a binary operator to two values."""
        if is_number(left) and is_number(right):
            return _arith(op, float(left), float(right), span, right_span)
        if _is_solid(left) and _is_solid(right) and op in "+-&":
            return self._boolean(op, left, right, span)
        if op in "+-&" and _is_profile(left, right) and _is_profile(right, left):
            return self._boolean2d(op, left, right, span)
        if op == "&":
            raise EvalError(
                f"`&` intersects two solids, got {_article(type_name(left))} and "
                f"{_article(type_name(right))}", span, "for a logical and use `&&`")
        if isinstance(left, str) and isinstance(right, str) and op == "+":
            result = left + right
            if len(result) > self.limits.max_string:
                raise BudgetError(f"string too long ({len(result):,} characters)", span)
            return result
        if op in "+-" and isinstance(left, tuple) and isinstance(right, tuple):
            return _elementwise(op, left, right, span)
        if op in "*/" and isinstance(left, tuple) and is_number(right):
            return _scale(left, float(right), op, span, right_span)
        if op == "*" and is_number(left) and isinstance(right, tuple):
            return _scale(right, float(left), "*", span, right_span)
        if op == "*" and isinstance(left, tuple) and isinstance(right, tuple):
            for side in (left, right):  # numpy materializes shared sublists in full
                guards.check_expanded(side, self.limits.max_elements, span, "an operand of `*`")
            return _matmul(left, right, span)
        names = {"+": "add", "-": "subtract", "*": "multiply", "/": "divide",
                 "%": "take the remainder of", "^": "raise"}
        hint = None
        if _is_solid(left) != _is_solid(right) and op in "+-":
            hint = "`+`, `-` and `&` between two solids are union, difference, intersection"
        elif isinstance(left, str) or isinstance(right, str):
            hint = "convert with str(x) to join text"
        raise EvalError(
            f"cannot {names[op]} {_article(type_name(left))} and "
            f"{_article(type_name(right))} (`{op}`)", span, hint)

    def _boolean2d(self, op: str, left: Any, right: Any, span: Span | None) -> Any:
        from cgdsl.geometry.extrude import profile_boolean

        fn_name = {"+": "union", "-": "difference", "&": "intersection"}[op]

        def run() -> Any:
            out = profile_boolean(fn_name, [left, right])
            return out[0] if len(out) == 1 else tuple(out)

        return guarded_call(self, f"2D {fn_name}", span, run)

    def _boolean(self, op: str, left: Any, right: Any, span: Span | None) -> Any:
        try:
            from cgdsl.geometry import booleans
        except ImportError as exc:
            raise EvalError(f"solid booleans are not available: {exc}", span) from None
        fn_name = {"+": "union", "-": "difference", "&": "intersection"}[op]
        fn = getattr(booleans, fn_name)
        out = guarded_call(self, fn_name, span, lambda: fn(left, right))
        node = getattr(out, "node", None)
        if node is not None and node.kind == fn_name and node.span is None:
            # The exact STEP replays this node with OCCT: its failures point at the operator.
            import dataclasses

            out = booleans.with_node(out, dataclasses.replace(node, span=span))
        return out


@contextmanager
def _tree_outside_gc() -> Iterator[None]:
    """Keep the objects that exist now (the parsed script, the loaded modules) out of the
    cyclic GC's scans while a script runs: they live until it ends, and rescanning a
    10,000-line script's tree in every full collection made evaluation superlinear.
    Objects created while it runs are collected as usual."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def guarded_call(
    interp: Any, name: str, span: Span | None, thunk: Callable[[], Any], convert: bool = True
) -> Any:
    """Run Python code for a script operation: attach ``span`` to its errors and warnings.

    ``interp`` only needs a ``warn(message, span)`` method. With ``convert`` the result
    is normalized into a script value.
    """
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = thunk()
            return to_value(result) if convert else result
        except CgdslError as exc:
            if exc.span is None and not exc.message.startswith(name):
                exc.message = f"{name}: {exc.message}"
                exc.args = (exc.message,)
            raise exc.at(span) from None
        except MemoryError:
            raise BudgetError(f"{name}: out of memory", span) from None
        except (RecursionError, BrokenPipeError):
            raise
        except Exception as exc:
            if os.environ.get("CGDSL_DEBUG") == "1":
                raise
            raise registry.InternalError(
                f"{name}: internal error: {type(exc).__name__}: {exc}", span,
                "this is a bug in cgdsl; rerun with CGDSL_DEBUG=1 for a traceback") from exc
        finally:
            for w in caught:
                if issubclass(w.category, CgdslWarning):
                    interp.warn(f"{name}: {w.message}", span)


def _has_nan(value: Any, depth: int = 0) -> bool:
    """Whether a number or (nested) list holds NaN."""
    if isinstance(value, float):
        return math.isnan(value)
    if isinstance(value, tuple) and depth < 8:
        return any(_has_nan(v, depth + 1) for v in value)
    return False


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


def _article(what: str) -> str:
    if what in ("undef",):
        return "undef"
    return ("an " if what[:1].lower() in "aeiou" else "a ") + what


def _is_profile(value: Any, other: Any) -> bool:
    """True for 2D-boolean operands: a polygon, or a list of polygons (a profile with
    holes, as offset and the 2D booleans return it); the empty list (an empty region)
    only beside a polygon or a list of them, so `[] + []` stays list arithmetic. Open or
    3D polygons are taken too, for the boolean to refuse them by name."""
    from cgdsl.model import Polygon

    if isinstance(value, Polygon):
        return True
    if not isinstance(value, tuple):
        return False
    if not value:
        return isinstance(other, Polygon) or (
            isinstance(other, tuple) and bool(other) and _is_profile(other, value)
        )
    return all(isinstance(v, Polygon) for v in value)


def _is_solid(value: Any) -> bool:
    """True for values the boolean operators take: solids, surfaces and control meshes.

    The geometry adapters turn closed surfaces and cages into solids (and reject open ones
    with an error naming the operand), so `shell - cylinder(...)` works without `solid()`.
    """
    from cgdsl.model import ControlMesh, Solid, Surface

    return isinstance(value, Solid | Surface | ControlMesh)


def _is_numeric_list(value: Any, seen: set[int] | None = None) -> bool:
    if not isinstance(value, tuple):
        return False
    seen = set() if seen is None else seen
    if id(value) in seen:  # a shared sublist is checked once
        return True
    if not all(is_number(v) or _is_numeric_list(v, seen) for v in value):
        return False
    seen.add(id(value))
    return True


def _negate(value: Any, memo: dict[int, Any] | None = None) -> Any:
    if isinstance(value, tuple):
        # a shared sublist is negated once and stays shared (memo by identity)
        memo = {} if memo is None else memo
        done = memo.get(id(value))
        if done is None:
            done = memo[id(value)] = tuple(_negate(v, memo) for v in value)
        return done
    return -float(value)


def _equal(a: Any, b: Any, memo: set[tuple[int, int]] | None = None) -> bool:
    if is_number(a) and is_number(b):
        return float(a) == float(b)
    if isinstance(a, (bool, np.bool_)) or isinstance(b, (bool, np.bool_)):
        return isinstance(a, (bool, np.bool_)) and isinstance(b, (bool, np.bool_)) and (
            bool(a) == bool(b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        # identical lists are equal (values hold no NaN); pairs of shared sublists are
        # compared once (a list repeating a big list ten times over is not walked in full)
        if a is b:
            return True
        if len(a) != len(b):
            return False
        memo = set() if memo is None else memo
        if (id(a), id(b)) in memo:
            return True
        if all(_equal(x, y, memo) for x, y in zip(a, b)):
            memo.add((id(a), id(b)))
            return True
        return False
    if a is None or b is None:
        return a is b
    if isinstance(a, str) and isinstance(b, str):
        return a == b
    if isinstance(a, Record) and isinstance(b, Record):
        return set(a) == set(b) and all(_equal(a[k], b[k]) for k in a)
    return a is b


def _arith(op: str, a: float, b: float, span: Span | None, right_span: Span | None) -> float:
    if op == "+":
        r = a + b
    elif op == "-":
        r = a - b
    elif op == "*":
        r = a * b
    elif op == "/":
        if b == 0:
            raise EvalError("division by zero", span, None)
        r = a / b
    elif op == "%":
        if b == 0:
            raise EvalError("remainder by zero (`%`)", span)
        if math.isinf(a) or math.isnan(b):
            raise EvalError(f"{show(a)} % {show(b)} is not a number", span)
        r = math.fmod(a, b)
    elif op == "^":
        if a < 0 and not b.is_integer():
            raise EvalError(f"cannot raise a negative number ({show(a)}) to a fractional power "
                            f"({show(b)})", span)
        if a == 0 and b < 0:
            raise EvalError("division by zero (0 raised to a negative power)", span)
        try:
            r = math.pow(a, b)
        except OverflowError:
            raise EvalError(f"number overflow: {show(a)} ^ {show(b)} is too large", span) from None
    else:  # `&` between numbers
        raise EvalError("`&` intersects two solids, got two numbers", span,
                        "for a logical and use `&&`")
    if math.isnan(r):
        raise EvalError(f"{show(a)} {op} {show(b)} is not a number", span)
    if not math.isfinite(r) and math.isfinite(a) and math.isfinite(b):
        raise EvalError(f"number overflow: {show(a)} {op} {show(b)} is too large", span)
    return r


def _elementwise(op: str, a: tuple[Any, ...], b: tuple[Any, ...], span: Span | None,
                 memo: dict[tuple[int, int], tuple] | None = None) -> tuple:
    memo = {} if memo is None else memo
    done = memo.get((id(a), id(b)))
    if done is not None:  # shared sublists: computed once, the result shared likewise
        return done
    if len(a) != len(b):
        verb = "add" if op == "+" else "subtract"
        raise EvalError(f"cannot {verb} lists of different lengths ({len(a)} and {len(b)})", span)
    out = []
    for x, y in zip(a, b):
        if is_number(x) and is_number(y):
            out.append(_arith(op, float(x), float(y), span, None))
        elif isinstance(x, tuple) and isinstance(y, tuple):
            out.append(_elementwise(op, x, y, span, memo))
        else:
            raise EvalError(f"cannot {'add' if op == '+' else 'subtract'} lists element by "
                            f"element: {type_name(x)} and {type_name(y)}", span)
    result = memo[(id(a), id(b))] = tuple(out)
    return result


def _scale(a: tuple[Any, ...], k: float, op: str, span: Span | None, right_span: Span | None,
           memo: dict[int, tuple] | None = None) -> tuple:
    if op == "/" and k == 0:
        raise EvalError("division by zero", span)
    memo = {} if memo is None else memo
    done = memo.get(id(a))
    if done is not None:  # shared sublists: scaled once, the result shared likewise
        return done
    out = []
    for x in a:
        if is_number(x):
            out.append(_arith(op, float(x), k, span, None))
        elif isinstance(x, tuple):
            out.append(_scale(x, k, op, span, right_span, memo))
        else:
            raise EvalError(f"cannot {'multiply' if op == '*' else 'divide'} a list holding "
                            f"{_article(type_name(x))} by a number", span)
    result = memo[id(a)] = tuple(out)
    return result


def _as_matrix(v: tuple[Any, ...]) -> np.ndarray | None:
    try:
        arr = np.array(v, dtype=np.float64)
    except (ValueError, TypeError):
        return None
    if arr.ndim not in (1, 2) or arr.size == 0:
        return None
    return arr


def _matmul(a: tuple[Any, ...], b: tuple[Any, ...], span: Span | None) -> Any:
    A, B = _as_matrix(a), _as_matrix(b)
    if A is None or B is None:
        raise EvalError("`*` between lists needs numeric vectors or matrices", span)
    if A.shape[-1] != B.shape[0]:
        raise EvalError(f"cannot multiply: shapes {_shape(A)} and {_shape(B)} do not match "
                        "(vector * vector is the dot product; matrix * vector the product)", span)
    with np.errstate(all="ignore"):  # INF * 0 in a product: checked just below
        product = A @ B
    if np.isnan(product).any():
        raise EvalError("the product is not a number (it multiplies INF by 0)", span)
    if not np.isfinite(product).all() and np.isfinite(A).all() and np.isfinite(B).all():
        raise EvalError("number overflow: the product is too large", span)
    return to_value(product)


def _shape(a: np.ndarray) -> str:
    return "x".join(str(s) for s in a.shape)


def evaluate_file(
    path: str | Path, params: Mapping[str, Any] | None = None, limits: Limits | None = None
) -> EvalResult:
    """Evaluate the script at ``path`` with ``-D``-style ``params`` (no files written)."""
    return Interpreter(params, limits).run_file(path)


def evaluate_source(
    text: str,
    file: str = "<input>",
    params: Mapping[str, Any] | None = None,
    limits: Limits | None = None,
    root: Path | None = None,
) -> EvalResult:
    """Evaluate source text (imports resolve against ``root``, default the cwd)."""
    return Interpreter(params, limits, root).run_source(text, file, None)
