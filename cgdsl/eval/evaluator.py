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

The Interpreter is assembled from mixins, one module per concern: statements and files
(:mod:`cgdsl.eval.statements`), expressions (:mod:`cgdsl.eval.expressions`), calls
(:mod:`cgdsl.eval.calls`) and operators (:mod:`cgdsl.eval.operators`); its data live in
:mod:`cgdsl.eval.results` and :mod:`cgdsl.eval.scopes`. This module holds the entry points
and the registry's Interpreter protocol, and re-exports the public names of those modules.

Must not import lark (only cgdsl.grammar does); the mixin modules must not import this one.
"""

from __future__ import annotations

import gc
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from cgdsl.errors import BudgetError, EvalError, ExportError, ImportFailed, Span
from cgdsl.eval import scad_lang
from cgdsl.eval.calls import CallsMixin
from cgdsl.eval.expressions import ExpressionsMixin
from cgdsl.eval.file_policy import refuse_hard_links
from cgdsl.eval.guarded import guarded_call
from cgdsl.eval.operators import OperatorsMixin
from cgdsl.eval.registry import BUILTINS, CONSTANTS, did_you_mean
from cgdsl.eval.results import (
    AssertionResult,
    Echo,
    EvalResult,
    Export,
    Limits,
    ParamError,
    WarningRecord,
)
from cgdsl.eval.scopes import Closure, Env, FileScope, Module
from cgdsl.eval.statements import StatementsMixin
from cgdsl.eval.values import Namespace, show
from cgdsl.grammar import ast
from cgdsl.grammar.parser import parse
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
    "Env",
    "FileScope",
    "Module",
    "guarded_call",
]


class Interpreter(StatementsMixin, ExpressionsMixin, CallsMixin, OperatorsMixin):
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
        self._module_stack: list[FileScope] = []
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
        module = FileScope(file, path.resolve() if path else None,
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
