"""The builtin registry: how Python functions become functions of the .cg language.

Write a builtin as a plain Python function whose first parameter is the call
context, and decorate it::

    from cgdsl.eval.registry import builtin, Ctx, Function
    from cgdsl.model import Polygon

    @builtin("chaikin")                 # script name; optional doc=, aliases=
    def chaikin(ctx: Ctx, poly: Polygon, levels: int = 3, tol: float | None = None) -> Polygon:
        ...

The decorator reads the signature. Parameters after ``ctx`` are the script's
positional / named arguments (``chaikin(p, levels=4)``); defaults make them optional;
``*args`` accepts surplus positional arguments, ``**options`` any named ones, and
keyword-only parameters can only be given by name. Unknown names, missing or
surplus arguments are errors at the call's span, with "did you mean" hints.

Annotations are checked and converted: ``float`` (any number, not a bool), ``int``
(an integral number), ``bool``, ``str``, ``list``/``tuple`` (a script list, passed as
a Python tuple; ``list[float]`` also checks and converts the items), ``Function``
(call it with ``ctx.call(fn, *args)``), ``Literal["a", "b"]`` (one of the strings,
with "did you mean"), any class (``Polygon``, ``ControlMesh``, ``Surface``,
``Solid``, a kernel class: ``isinstance``), ``Any``, ``X | None`` and unions. A wrong
type is an error at the argument's span naming the parameter, the expected and the
given type.

Script values in Python: numbers are ``float`` (bools ``bool``), strings ``str``,
undef ``None``, lists ``tuple``, functions :class:`Function`, geometry the model
dataclasses. A builtin may return ints, numpy arrays, lists or dicts: they are
normalized (``float``, nested tuples, :class:`~cgdsl.eval.values.Record`). Any other
object is a value too; ``x.name`` on it reads the attributes listed in its class
attribute ``__cg_members__`` (methods listed there are callable from scripts with the
same argument checking; a method whose first parameter is named ``ctx`` receives the
:class:`Ctx`). Members of any class can also be added from outside with
:func:`member`::

    @member(ControlMesh, "knots")           # script: cage.knots(edges=..., interval=0)
    def cage_knots(ctx: Ctx, cage: ControlMesh, edges: list, interval: float) -> ControlMesh:
        ...

    @member(Polygon, "length", property=True)   # script: poly.length
    def poly_length(ctx: Ctx, poly: Polygon) -> float: ...

Constants: ``constant("NAME", value)`` defines a script constant (``PI``, ``E`` and
``INF`` are predefined).

Errors and warnings: any :class:`cgdsl.errors.CgdslError` raised inside a builtin
without a span gets the call's span (and its message the prefix ``name(): ``); any
``warnings.warn(msg, CgdslWarning)`` emitted inside is reported as a warning at the
call's span. Other exceptions escaping a builtin are bugs: they become an
:class:`InternalError` at the call's span (re-raised as is when ``CGDSL_DEBUG=1``).

Transform chains: a call followed directly by a name-led expression,
``translate([1, 0, 0]) cube(2)``, calls ``translate([1, 0, 0], cube(2))``: the
right-hand side becomes the next positional argument (or, if some parameters were given
by name, the first parameter after the positional ones not given by name), so a
transform builtin takes the object to transform as its last positional parameter.

Domain modules ``cgdsl/eval/builtins/<domain>.py`` are imported by
``cgdsl/eval/builtins/__init__.py`` so that their decorators run.
"""

from __future__ import annotations

import copy
import inspect
import itertools
import math
import os
import types
import typing
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, Union

import numpy as np

from cgdsl.errors import BudgetError, CgdslError, CgdslWarning, EvalError, Span
from cgdsl.eval import guards
from cgdsl.eval.values import Function, is_number, show, to_value, type_name

__all__ = [
    "builtin",
    "member",
    "constant",
    "CONSTANTS",
    "Ctx",
    "Function",
    "BuiltinFunction",
    "InternalError",
    "BUILTINS",
    "MEMBERS",
    "did_you_mean",
    "lookup_member",
    "member_names",
]


class InternalError(EvalError):
    """A builtin crashed with a non-cgdsl exception: a bug, reported at the call site."""


class Interpreter(Protocol):
    """What :class:`Ctx` needs from the evaluator (implemented in cgdsl.eval.evaluator)."""

    def call_value(self, fn: Any, args: Sequence[Any], named: dict[str, Any], span: Span) -> Any:
        """Call a script value with already-evaluated arguments."""

    def warn(self, message: str, span: Span | None) -> None:
        """Record a warning at ``span``."""

    def resolve_path(self, path: str, span: Span | None, must_exist: bool) -> Path:
        """Resolve a script-relative path, confined to the script's folder tree."""

    def record_export(self, value: Any, name: str, options: dict[str, Any], span: Span) -> None:
        """Record an ``export(...)`` request."""


def did_you_mean(name: str, candidates: Sequence[str]) -> str | None:
    """A hint ``did you mean `width`?`` for the closest candidate, or None.

    Only really close names count: the same letters in another case, or an edit
    distance (insertions, deletions, substitutions, swaps of neighbours) of 1 for names
    of up to 5 characters, 2 up to 10, 3 beyond, and less than the name's length (so
    `color` does not suggest `floor`, nor `square` `sqrt`).
    """
    low = name.lower()
    allowed = 1 if len(name) <= 5 else 2 if len(name) <= 10 else 3
    allowed = min(allowed, len(name) - 1)
    best: tuple[int, str] | None = None
    for cand in dict.fromkeys(candidates):
        if cand == name:
            continue
        if cand.lower() == low:
            d = 0
        elif abs(len(cand) - len(name)) > allowed:
            continue
        else:
            d = _edit_distance(low, cand.lower(), allowed)
        if d <= allowed and (best is None or (d, cand) < best):
            best = (d, cand)
    if best is not None:
        return f"did you mean `{best[1]}`?"
    return None


def _edit_distance(a: str, b: str, cap: int) -> int:
    """Optimal-string-alignment distance of ``a`` and ``b`` (stops early past ``cap``)."""
    prev2: list[int] | None = None
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i] + [0] * len(b)
        for j, cb in enumerate(b, 1):
            cost = 0 if ca == cb else 1
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost)
            if (prev2 is not None and i > 1 and j > 1 and ca == b[j - 2]
                    and a[i - 2] == cb):
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        if min(cur) > cap:
            return cap + 1
        prev2, prev = prev, cur
    return prev[-1]


class Ctx:
    """The context a builtin is called with.

    Attributes:
        span: the Span of the call expression.
        name: the script name of the builtin being called.
        interp: the running evaluator (advanced use only).
    """

    __slots__ = ("interp", "span", "name", "arg_spans")

    def __init__(
        self,
        interp: Interpreter,
        span: Span,
        name: str,
        arg_spans: dict[str, Span] | None = None,
    ):
        self.interp = interp
        self.span = span
        self.name = name
        self.arg_spans = arg_spans or {}

    def warn(self, message: str) -> None:
        """Report a warning at the call's span."""
        self.interp.warn(_prefixed(self.name, message), self.span)

    def error(self, message: str, hint: str | None = None, arg: str | None = None) -> EvalError:
        """An :class:`EvalError` at the call's span (or at argument ``arg``'s span); raise it."""
        span = self.arg_spans.get(arg, self.span) if arg else self.span
        return EvalError(_prefixed(self.name, message), span, hint)

    def call(self, fn: Any, *args: Any, **named: Any) -> Any:
        """Call a script function (or builtin) with Python values; returns a script value."""
        values = [to_value(a) for a in args]
        kw = {k: to_value(v) for k, v in named.items()}
        return self.interp.call_value(fn, values, kw, self.span)

    def resolve(self, path: str, must_exist: bool = True) -> Path:
        """A path relative to the script's folder, confined to its tree, else ImportFailed."""
        return self.interp.resolve_path(path, self.span, must_exist)

    def points(
        self, value: Any, name: str = "points", dims: int | tuple[int, ...] = (2, 3)
    ) -> np.ndarray:
        """A list of vectors as an (N, d) float array, checked finite, error at the span.

        ``value`` may also be a numpy array or anything with a ``points`` array (a Polygon).
        """
        if isinstance(dims, int):
            dims = (dims,)
        span = self.arg_spans.get(name, self.span)
        want = " or ".join(f"{d}D" for d in dims)
        pts_attr = getattr(value, "points", None)
        if isinstance(pts_attr, np.ndarray):
            value = pts_attr
        if isinstance(value, np.ndarray):
            arr = np.asarray(value, dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] not in dims:
                raise EvalError(
                    _prefixed(self.name, f"`{name}` must be a list of {want} points, "
                              f"got an array of shape {arr.shape}"), span)
        else:
            if not isinstance(value, tuple):
                raise EvalError(
                    _prefixed(self.name, f"`{name}` must be a list of {want} points, "
                              f"got {type_name(value)} {show(value, 60)}"), span)
            if len(value) == 0:
                raise EvalError(_prefixed(self.name, f"`{name}` is an empty list"), span)
            arr = _as_point_array(value)
            if arr is not None and arr.shape[1] in dims:
                return self._finite_points(arr, name, span)
            # slow path only to name the offending item
            width = None
            for i, p in enumerate(value):
                ok = isinstance(p, tuple) and all(is_number(c) for c in p) and len(p) in dims
                if not ok or (width is not None and len(p) != width):
                    if ok:
                        extra = f" (point 0 has {width} coordinates)"
                    elif not isinstance(p, tuple):
                        extra = f" ({type_name(p)})"
                    else:
                        odd = [c for c in p if not is_number(c)]
                        extra = (f" (it holds {type_name(odd[0])} {show(odd[0], 30)})" if odd
                                 else f" ({len(p)} numbers)")
                    raise EvalError(
                        _prefixed(self.name, f"`{name}` must be a list of {want} points; "
                                  f"item {i} is {show(p, 60)}{extra}"), span)
                width = len(p)
            arr = np.array(value, dtype=np.float64)
        return self._finite_points(arr, name, span)

    def _finite_points(self, arr: np.ndarray, name: str, span: Span) -> np.ndarray:
        bad = ~np.isfinite(arr).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise EvalError(
                _prefixed(self.name, f"`{name}`: point {i} is not finite ({arr[i].tolist()})"),
                span)
        return arr


def _as_point_array(value: tuple[Any, ...]) -> np.ndarray | None:
    """``value`` as an (N, d) float array when it is a rectangular list of numbers."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (ValueError, TypeError):
        return None
    if arr.ndim != 2:
        return None
    # numpy takes bools for numbers; scripts do not (map(type, ...) runs in C)
    if bool in set(map(type, itertools.chain.from_iterable(value))):
        return None
    return arr


def _prefixed(name: str, message: str) -> str:
    if not name or message.startswith(name + "()"):
        return message
    return f"{name}(): {message}"


# ---------------------------------------------------------------------------------------
# Type checking and conversion of arguments


class ArgumentMismatch(Exception):
    """An argument does not match its annotation (turned into an EvalError by the caller)."""

    def __init__(self, expected: str, detail: str | None = None):
        super().__init__(expected)
        self.expected = expected
        self.detail = detail


def _describe_type(tp: Any) -> str:
    if tp is Any or tp is inspect.Parameter.empty:
        return "any value"
    if tp is type(None) or tp is None:
        return "undef"
    if tp is float:
        return "number"
    if tp is int:
        return "integer"
    if tp is bool:
        return "bool"
    if tp is str:
        return "string"
    if tp in (list, tuple):
        return "list"
    if tp is Function:
        return "function"
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        return " or ".join(_describe_type(a) for a in typing.get_args(tp))
    if origin is Literal:
        return "one of " + ", ".join(show(a) for a in typing.get_args(tp))
    if origin in (list, tuple, Sequence):
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        if args:
            return f"list of {_describe_type(args[0])}"
        return "list"
    if isinstance(tp, type):
        return tp.__name__
    return str(tp)


def convert(tp: Any, value: Any) -> Any:
    """Check ``value`` against annotation ``tp`` and convert it; raises ArgumentMismatch."""
    if tp is Any or tp is inspect.Parameter.empty or tp is object:
        return value
    if tp is type(None) or tp is None:
        if value is None:
            return None
        raise ArgumentMismatch("undef")
    if tp is float:
        if is_number(value):
            return float(value)
        raise ArgumentMismatch("number")
    if tp is int:
        if is_number(value):
            f = float(value)
            if np.isfinite(f) and f.is_integer():
                return int(f)
            raise ArgumentMismatch("integer", f"{show(value)} is not a whole number")
        raise ArgumentMismatch("integer")
    if tp is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise ArgumentMismatch("bool")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ArgumentMismatch("string")
    if tp in (list, tuple):
        if isinstance(value, tuple):
            return value
        raise ArgumentMismatch("list")
    if tp is Function:
        if isinstance(value, Function):
            return value
        raise ArgumentMismatch("function")
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        options = typing.get_args(tp)
        # undef first so `float | None` passes None through unchanged
        if value is None and type(None) in options:
            return None
        last: ArgumentMismatch | None = None
        for option in options:
            try:
                return convert(option, value)
            except ArgumentMismatch as exc:
                last = exc
        detail = last.detail if last is not None and len(options) <= 2 else None
        raise ArgumentMismatch(_describe_type(tp), detail)
    if origin is Literal:
        choices = typing.get_args(tp)
        if value in choices and type(value) is not bool:
            return value
        hint = did_you_mean(value, [str(c) for c in choices]) if isinstance(value, str) else None
        raise ArgumentMismatch(_describe_type(tp), hint)
    if origin in (list, tuple, Sequence):
        if not isinstance(value, tuple):
            raise ArgumentMismatch(_describe_type(tp))
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        if not args:
            return value
        out = []
        for i, item in enumerate(value):
            try:
                out.append(convert(args[0], item))
            except ArgumentMismatch as exc:
                raise ArgumentMismatch(
                    _describe_type(tp),
                    f"item {i} is {type_name(item)} {show(item, 40)}"
                    + (f": {exc.detail}" if exc.detail else ""),
                ) from None
        return tuple(out)
    if isinstance(tp, type):
        if isinstance(value, tp):
            return value
        raise ArgumentMismatch(tp.__name__)
    # Unknown annotation kinds (TypeVar, Callable...) are accepted as is.
    return value


# ---------------------------------------------------------------------------------------
# Builtin functions


def _resolve_hints(name: str, fn: Callable[..., Any], ignore: list[str]) -> dict[str, Any]:
    """Parameter annotations as objects, resolved one by one.

    An annotation that cannot be resolved (a name imported only under TYPE_CHECKING or
    inside a function) is not checked; the developer is warned, except for the ``ctx``
    parameter, whose annotation is never used.
    """
    try:
        return typing.get_type_hints(fn)
    except Exception:
        pass
    hints: dict[str, Any] = {}
    unresolved: list[str] = []
    namespace = getattr(fn, "__globals__", {})
    for pname, ann in getattr(fn, "__annotations__", {}).items():
        if not isinstance(ann, str):
            hints[pname] = ann
            continue
        try:
            # what typing.get_type_hints does, one annotation at a time
            hints[pname] = eval(ann, namespace, {})  # noqa: S307 (developer's annotation)
        except Exception:
            if pname not in ignore and pname != "return":
                unresolved.append(pname)
    if unresolved:
        warnings.warn(f"builtin {name}: cannot resolve annotations of "
                      f"{', '.join(unresolved)}; they are not checked",
                      RuntimeWarning, stacklevel=4)
    return hints


@dataclass(frozen=True)
class _Param:
    name: str
    annotation: Any
    default: Any  # inspect.Parameter.empty when required
    kind: Any  # inspect.Parameter kind

    @property
    def required(self) -> bool:
        return self.default is inspect.Parameter.empty


class BuiltinFunction(Function):
    """A Python function exposed to scripts, with its argument specification."""

    def __init__(
        self,
        name: str,
        fn: Callable[..., Any],
        doc: str | None = None,
        takes_ctx: bool = True,
        bound: tuple[Any, ...] = (),
        skip: int = 0,
    ):
        """Wrap ``fn``.

        Args:
            name: the script name.
            fn: the Python function.
            doc: documentation (defaults to the function's docstring).
            takes_ctx: whether ``fn``'s first parameter is the :class:`Ctx`.
            bound: leading Python arguments passed before the script's (``self``).
            skip: how many leading parameters (after ctx) ``bound`` fills.
        """
        self.name = name
        self.fn = fn
        self.doc = doc if doc is not None else inspect.getdoc(fn)
        self.takes_ctx = takes_ctx
        self.bound = bound
        sig = inspect.signature(fn)
        hints = _resolve_hints(name, fn, list(sig.parameters)[:1] if takes_ctx else [])
        params = list(sig.parameters.values())
        if takes_ctx:
            if not params:
                raise TypeError(f"builtin {name}: first parameter must be the Ctx")
            params = params[1:]
        params = params[skip:]
        self.positional: list[_Param] = []
        self.keyword_only: list[_Param] = []
        self.var_positional: _Param | None = None
        self.var_keyword: _Param | None = None
        for p in params:
            spec = _Param(p.name, hints.get(p.name, Any), p.default, p.kind)
            if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD):
                self.positional.append(spec)
            elif p.kind is p.KEYWORD_ONLY:
                self.keyword_only.append(spec)
            elif p.kind is p.VAR_POSITIONAL:
                self.var_positional = spec
            else:
                self.var_keyword = spec

    # -- description ------------------------------------------------------------------
    def param_names(self) -> list[str]:
        """Names usable as named arguments."""
        return [
            p.name for p in self.positional if p.kind is not inspect.Parameter.POSITIONAL_ONLY
        ] + [p.name for p in self.keyword_only]

    def signature_text(self) -> str:
        """``chaikin(poly, levels=3, tol=undef)`` style summary."""
        def text(p: _Param) -> str:
            return p.name if p.required else f"{p.name}={show(to_value(p.default), 30)}"

        parts = [text(p) for p in self.positional]
        if self.var_positional is not None:
            parts.append(f"...{self.var_positional.name}")
        parts.extend(text(p) for p in self.keyword_only)
        if self.var_keyword is not None:
            parts.append(f"{self.var_keyword.name}=...")
        return f"{self.name}({', '.join(parts)})"

    def describe(self) -> str:
        return f"builtin {self.name}"

    # -- calling ----------------------------------------------------------------------
    def bind(
        self,
        ctx: Ctx,
        args: Sequence[tuple[Any, Span]],
        named: Sequence[tuple[str, Any, Span]],
    ) -> tuple[list[Any], dict[str, Any]]:
        """Match script arguments to parameters, check and convert their types."""
        values: dict[str, Any] = {}
        spans: dict[str, Span] = {}
        extra_pos: list[Any] = []
        n_pos = len(self.positional)
        if len(args) > n_pos and self.var_positional is None:
            raise EvalError(
                f"{self.name}() takes at most {n_pos} positional argument"
                f"{'s' if n_pos != 1 else ''} ({len(args)} given)",
                args[n_pos][1],
                f"usage: {self.signature_text()}",
            )
        for i, (value, span) in enumerate(args):
            if i < n_pos:
                p = self.positional[i]
                values[p.name] = self._check(p, value, span, ctx)
                spans[p.name] = span
            elif self.var_positional is not None:
                p = self.var_positional
                extra_pos.append(self._check(p, value, span, ctx, f"{p.name}[{i - n_pos}]"))
            else:
                most = n_pos
                raise EvalError(
                    f"{self.name}() takes at most {most} positional argument"
                    f"{'s' if most != 1 else ''} ({len(args)} given)",
                    span,
                    f"usage: {self.signature_text()}",
                )
        extra_kw: dict[str, Any] = {}
        by_name = {p.name: p for p in self.positional + self.keyword_only
                   if p.kind is not inspect.Parameter.POSITIONAL_ONLY}
        for name, value, span in named:
            p = by_name.get(name)
            if p is None:
                if self.var_keyword is not None:
                    if name in extra_kw:
                        raise EvalError(f"{self.name}(): argument `{name}` given twice", span)
                    extra_kw[name] = self._check(self.var_keyword, value, span, ctx, name)
                    continue
                hint = did_you_mean(name, self.param_names())
                if hint is None:
                    hint = f"usage: {self.signature_text()}"
                raise EvalError(f"{self.name}() has no parameter `{name}`", span, hint)
            if p.name in values:
                raise EvalError(f"{self.name}(): argument `{name}` given twice", span)
            values[p.name] = self._check(p, value, span, ctx)
            spans[p.name] = span
        missing = [p.name for p in self.positional + self.keyword_only
                   if p.required and p.name not in values]
        if missing:
            names = ", ".join(f"`{m}`" for m in missing)
            raise EvalError(
                f"{self.name}() missing argument{'s' if len(missing) > 1 else ''} {names}",
                ctx.span,
                f"usage: {self.signature_text()}",
            )
        ctx.arg_spans.update(spans)
        pos: list[Any] = []
        kw: dict[str, Any] = {}
        if extra_pos:
            # *args present: every named positional parameter must go by position, so
            # unfilled ones take their defaults (they are all optional, else missing above)
            pos = [values.get(p.name, p.default) for p in self.positional]
            pos.extend(extra_pos)
        else:
            for p in self.positional:
                if p.name not in values:
                    continue
                if p.kind is inspect.Parameter.POSITIONAL_ONLY:
                    pos.append(values[p.name])
                else:
                    kw[p.name] = values[p.name]
        for p in self.keyword_only:
            if p.name in values:
                kw[p.name] = values[p.name]
        kw.update(extra_kw)
        return pos, kw

    def _check(self, p: _Param, value: Any, span: Span, ctx: Ctx, label: str | None = None) -> Any:
        try:
            return convert(p.annotation, value)
        except ArgumentMismatch as exc:
            label = label or p.name
            message = (f"{self.name}(): argument `{label}` must be {exc.expected}, "
                       f"got {_given(value)}")
            hint = exc.detail
            raise EvalError(message, span, hint) from None

    def invoke(
        self,
        interp: Interpreter,
        span: Span,
        args: Sequence[tuple[Any, Span]],
        named: Sequence[tuple[str, Any, Span]],
    ) -> Any:
        """Bind, check, call the Python function and normalize its result."""
        ctx = Ctx(interp, span, self.name)
        guards.check_arguments(interp, self.name, args, named)  # shared lists' real size
        pos, kw = self.bind(ctx, args, named)
        lead = (ctx,) if self.takes_ctx else ()
        others: list[warnings.WarningMessage] = []  # re-emitted after recording
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    result = self.fn(*lead, *self.bound, *pos, **kw)
                except CgdslError as exc:
                    if exc.span is None:
                        exc.message = _prefixed(self.name, exc.message)
                        exc.args = (exc.message,)
                    raise exc.at(span) from None if exc.__cause__ is None else exc.__cause__
                except (RecursionError, BrokenPipeError):
                    raise
                except MemoryError:
                    raise BudgetError(
                        f"{self.name}(): out of memory (the result would be too large)", span
                    ) from None
                except Exception as exc:
                    if os.environ.get("CGDSL_DEBUG") == "1":
                        raise
                    raise InternalError(
                        f"{self.name}(): internal error: {type(exc).__name__}: {exc}", span,
                        "this is a bug in cgdsl; rerun with CGDSL_DEBUG=1 for a traceback",
                    ) from exc
                finally:
                    # other warnings are re-emitted after the recording context: inside
                    # it, warn_explicit appended to `caught` while looping over it (a hang
                    # on any numpy RuntimeWarning)
                    for w in caught:
                        fp = (guards.numpy_fp_warning(str(w.message))
                              if issubclass(w.category, RuntimeWarning) else None)
                        if issubclass(w.category, CgdslWarning):
                            interp.warn(_prefixed(self.name, str(w.message)), span)
                        elif fp is not None:  # numpy's: at the call, never raw on stderr
                            interp.warn(_prefixed(self.name, fp), span)
                        else:
                            others.append(w)
        finally:
            for w in others:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        if guards.has_nonfinite(result) and not any(
                guards.has_nonfinite(v) for v in itertools.chain(pos, kw.values())):
            # finite arguments, INF/NaN result: an overflow (the docs promise an error)
            raise EvalError(f"{self.name}(): number overflow: the result is not finite "
                            "(the values are too large)", span)
        if isinstance(result, np.ndarray) and result.ndim and result.size:
            # arrays become tuples of Python floats (~30x the memory): refuse huge ones
            limits = getattr(interp, "limits", None)
            most = getattr(limits, "max_list", None)
            if most is not None and result.shape[0] > most:
                raise BudgetError(
                    f"{self.name}: the result has {result.shape[0]:,} items, too many for a "
                    f"script list (limit {most:,})", span,
                    "keep the value as geometry; read counts or single items instead")
        return to_value(result)


def _given(value: Any) -> str:
    """How a wrong argument is described: ``number 2.5``, ``list of 12``, ``Polygon``."""
    if value is None:
        return "undef"
    if isinstance(value, tuple) and len(show(value)) > 40:
        return f"list of {len(value)}"
    if isinstance(value, (str, tuple, float, int, bool)):
        return f"{type_name(value)} {show(value, 40)}"
    return type_name(value)


BUILTINS: dict[str, BuiltinFunction] = {}

# Script-level constants, visible everywhere unless shadowed (add with `constant`).
CONSTANTS: dict[str, Any] = {
    "PI": math.pi,
    "E": math.e,
    "INF": math.inf,
}


def constant(name: str, value: Any) -> None:
    """Define the script constant ``name`` (e.g. ``constant("GOLDEN", 1.618...)``)."""
    existing = CONSTANTS.get(name, _NO_VALUE)
    value = to_value(value)
    if existing is not _NO_VALUE and existing is not value and existing != value:
        raise ValueError(f"constant `{name}` is already defined as {show(existing)}")
    CONSTANTS[name] = value


_NO_VALUE = object()


def builtin(
    name: str, doc: str | None = None, aliases: Sequence[str] = ()
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register the decorated function as the script builtin ``name`` (and ``aliases``).

    The Python function is returned unchanged, so it stays callable from Python.
    Registering a name twice from different functions is an error (two areas
    claiming the same script name).
    """

    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        for script_name in (name, *aliases):
            existing = BUILTINS.get(script_name)
            if existing is not None and (
                existing.fn.__module__, existing.fn.__qualname__
            ) != (fn.__module__, fn.__qualname__):
                raise ValueError(
                    f"builtin `{script_name}` is already registered by "
                    f"{existing.fn.__module__}.{existing.fn.__qualname__}"
                )
            BUILTINS[script_name] = BuiltinFunction(script_name, fn, doc)
        return fn

    return decorate


# ---------------------------------------------------------------------------------------
# Members (x.name on non-record values)


@dataclass(frozen=True)
class _Member:
    fn: Callable[..., Any]
    is_property: bool
    doc: str | None


MEMBERS: dict[type, dict[str, _Member]] = {}


def member(
    cls: type, name: str, property: bool = False, doc: str | None = None
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Add the member ``name`` to values of class ``cls``.

    The decorated function takes ``(ctx, value, ...)``. With ``property=True`` it is
    read as ``value.name`` (no call); otherwise ``value.name(...)`` calls it with the
    script's arguments checked like a builtin's.
    """

    def decorate(fn: Callable[..., Any]) -> Callable[..., Any]:
        MEMBERS.setdefault(cls, {})[name] = _Member(fn, property, doc)
        return fn

    return decorate


def member_names(value: Any) -> list[str]:
    """Names readable with ``value.name``."""
    names: list[str] = []
    for cls in type(value).__mro__:
        names.extend(MEMBERS.get(cls, {}))
        names.extend(getattr(cls, "__cg_members__", ()) if "__cg_members__" in vars(cls) else ())
    seen: dict[str, None] = dict.fromkeys(names)
    return list(seen)


def lookup_member(interp: Interpreter, value: Any, name: str, span: Span) -> Any:
    """Evaluate ``value.name`` for registered members and ``__cg_members__``."""
    for cls in type(value).__mro__:
        entry = MEMBERS.get(cls, {}).get(name)
        if entry is not None:
            label = f"{type(value).__name__}.{name}"
            if entry.is_property:
                return _call_property(interp, span, label, entry.fn, value)
            return _bound_member(label, entry.fn, value, True)
    allowed = getattr(type(value), "__cg_members__", ())
    if name in allowed:
        attr = getattr(value, name)
        if inspect.ismethod(attr) or inspect.isfunction(attr):
            params = list(inspect.signature(attr).parameters)
            takes_ctx = bool(params) and params[0] == "ctx"
            label = f"{type(value).__name__}.{name}"
            if not takes_ctx:  # kernel methods take `Any`: check their arguments first
                attr = guards.numeric_method(attr)
            return BuiltinFunction(label, attr, takes_ctx=takes_ctx)
        return to_value(attr)
    names = member_names(value)
    hint = did_you_mean(name, names)
    if hint is None and names:
        hint = "members: " + ", ".join(names)
    raise EvalError(f"{type_name(value)} has no member `{name}`", span, hint)


_MEMBER_SPECS: dict[tuple[str, Any, bool], BuiltinFunction] = {}


def _bound_member(label: str, fn: Callable[..., Any], value: Any, takes_ctx: bool
                  ) -> BuiltinFunction:
    """``fn`` with ``value`` as its first script-side argument (signature read once)."""
    key = (label, fn, takes_ctx)
    proto = _MEMBER_SPECS.get(key)
    if proto is None:
        proto = BuiltinFunction(label, fn, takes_ctx=takes_ctx, skip=1)
        _MEMBER_SPECS[key] = proto
    bound = copy.copy(proto)
    bound.bound = (value,)
    return bound


def _call_property(
    interp: Interpreter, span: Span, label: str, fn: Callable[..., Any], value: Any
) -> Any:
    return _bound_member(label, fn, value, True).invoke(interp, span, (), ())
