"""Script values as Python objects, and how they are named in messages.

Script values are: numbers (``float``), booleans (``bool``), strings (``str``),
``undef`` (``None``), lists/vectors (``tuple``), functions (:class:`Function`),
records (:class:`Record`, e.g. returned by builtins as dicts), imported namespaces
(:class:`Namespace`), the geometry values of :mod:`cgdsl.model`, and any other
immutable Python object a builtin returns (a kernel curve, a plane...).

Everything here is immutable: an operation always makes a new value.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cgdsl.errors import Span

__all__ = [
    "json_value",
    "Function",
    "Record",
    "Namespace",
    "type_name",
    "show",
    "to_value",
    "is_number",
]


class Function:
    """Base of every callable script value (script functions, lambdas, builtins).

    Builtins receive a script function for a parameter annotated ``Function`` and call
    it with ``ctx.call(fn, *args)``.
    """

    name: str = "<function>"

    def describe(self) -> str:
        """Short description for messages, e.g. ``function f(a, b)``."""
        return f"function {self.name}"

    def __repr__(self) -> str:
        return f"<{self.describe()}>"


class Record(Mapping[str, Any]):
    """An immutable named-field value (what a builtin's ``dict`` result becomes).

    Fields are read from scripts with member access: ``r.count``.
    """

    __slots__ = ("_fields",)

    def __init__(self, fields: Mapping[str, Any]):
        self._fields = {str(k): to_value(v) for k, v in fields.items()}

    def __getitem__(self, key: str) -> Any:
        return self._fields[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def __repr__(self) -> str:
        return "{" + ", ".join(f"{k}: {show(v)}" for k, v in self._fields.items()) + "}"


@dataclass(frozen=True, eq=False)
class Namespace:
    """The names of an imported .cg file (``import "lib.cg" as lib;`` then ``lib.f(1)``)."""

    alias: str
    path: Path
    names: Mapping[str, Any]
    span: Span | None = None


def is_number(value: Any) -> bool:
    """True for script numbers (and numpy scalars), False for booleans."""
    kind = type(value)
    if kind is float:  # the common case first: every script number is a float
        return True
    if kind is bool or kind is tuple or kind is str:
        return False
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def is_whole(value: Any) -> bool:
    """True for a script number that is a whole number within int64: safe for int() and
    numpy index arrays (INF and 1e300 are numbers, but overflow there)."""
    return is_number(value) and abs(value) < 2**62 and float(value).is_integer()


def type_name(value: Any) -> str:
    """The script-level type name of ``value`` ("number", "list", "Polygon"...)."""
    if value is None:
        return "undef"
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if is_number(value):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, tuple):
        return "list"
    if isinstance(value, Function):
        return "function"
    if isinstance(value, Record):
        return "record"
    if isinstance(value, Namespace):
        return "namespace"
    return type(value).__name__


def _show_number(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x))


def show_number_6(x: float) -> str:
    """A number as OpenSCAD prints it: 6 significant digits, integers without a point,
    fixed notation for exponents -5..5 (``0.3``, ``0.00001``, ``123457``), else
    ``1.23457e+6`` / ``1e-7`` (no zero padding in the exponent)."""
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    mantissa, exp_text = f"{x:.5e}".split("e")
    exp = int(exp_text)
    if -5 <= exp < 6:
        text = f"{x:.{max(5 - exp, 0)}f}"
        if "." in text:
            text = text.rstrip("0").rstrip(".")
        return text
    mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}e{'+' if exp > 0 else '-'}{abs(exp)}"


def show(value: Any, limit: int = 200, digits6: bool = False) -> str:
    """Render a value as the script would write it (used by echo, str and messages);
    ``digits6`` prints numbers as OpenSCAD does (echo and str), else exactly."""
    text = _show(value, limit, show_number_6 if digits6 else _show_number)
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


def _show(value: Any, limit: int = 1 << 62, number: Any = None) -> str:
    """Render ``value``; lists stop growing once past ``limit`` (the caller cuts)."""
    if value is None:
        return "undef"
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if is_number(value):
        return (number or _show_number)(float(value))
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, tuple):
        parts: list[str] = []
        size = 1
        for v in value:
            part = _show(v, limit - size, number)
            parts.append(part)
            size += len(part) + 2
            if size > limit:  # no need to render the rest of a huge list
                break
        return "[" + ", ".join(parts) + "]"
    if isinstance(value, Function):
        return f"<{value.describe()}>"
    if isinstance(value, Record):
        return repr(value)
    if isinstance(value, Namespace):
        return f"<namespace {value.alias}>"
    name = type(value).__name__
    shape = _geometry_summary(value)
    return f"<{name}{shape}>"


def _geometry_summary(value: Any) -> str:
    # A short size summary for geometry values so echo(part) says something useful.
    for attr, label in (("triangles", "triangles"), ("points", "points")):
        arr = getattr(value, attr, None)
        if isinstance(arr, np.ndarray):
            return f" {len(arr)} {label}"
    verts = getattr(value, "vertices", None)
    if isinstance(verts, np.ndarray):
        return f" {len(verts)} vertices"
    mesh = getattr(value, "mesh", None)
    if mesh is not None and isinstance(getattr(mesh, "vertices", None), np.ndarray):
        return f" {len(mesh.vertices)} vertices"
    return ""


def to_value(obj: Any) -> Any:
    """Normalize a Python result into a script value.

    ints and numpy scalars become ``float``, lists and numpy arrays become (nested)
    tuples, dicts become :class:`Record`; anything else is kept as it is.
    """
    if obj is None or isinstance(obj, (str, Function, Record, Namespace)):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, float, np.integer, np.floating)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        if obj.dtype == bool:
            return _nested(obj.tolist())
        if obj.dtype.kind in "iuf":
            # tolist() makes Python floats in C; only the tuple wrapping is left
            return _nested(obj.astype(np.float64, copy=False).tolist())
        return tuple(to_value(v) for v in obj)
    if type(obj) is tuple and (not obj or set(map(type, obj)) <= _PLAIN):
        return obj  # already a flat script list (the common case: no walk, no memo)
    if isinstance(obj, (tuple, list)):
        return _sequence(obj, {})
    if isinstance(obj, dict):
        return Record(obj)
    return obj


_PLAIN = frozenset({float, str, bool, type(None)})


def _sequence(obj: tuple | list, memo: dict[int, tuple]) -> tuple:
    """A list or tuple as a script list; a shared sublist is converted once and stays
    shared (a list repeating a big list ten times over is not walked in full)."""
    done = memo.get(id(obj))
    if done is not None:
        return done
    kinds = set(map(type, obj))
    if type(obj) is tuple and kinds <= _PLAIN:
        out = obj  # already a script list of plain values
    else:
        out = tuple(_sequence(v, memo) if type(v) in (tuple, list) else to_value(v)
                    for v in obj)
    memo[id(obj)] = out
    return out


def _nested(data: Any) -> Any:
    """Nested lists (from ``ndarray.tolist``) as nested tuples."""
    if not isinstance(data, list):
        return data  # a 0-d array's scalar
    if not data or not isinstance(data[0], list):
        return tuple(data)
    if not isinstance(data[0][0] if data[0] else None, list):
        return tuple(map(tuple, data))  # the (N, d) case, the common one, in C
    return tuple(_nested(v) for v in data)


def json_value(value: Any) -> Any:
    """A JSON-friendly form of a script value or report entry (reports of `build`, `check`
    and `sweep`): whole numbers stay integers, other values as :func:`show` writes them."""
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        if value.is_integer() and abs(value) < 2**53:
            return int(value)
        return value
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    converted = to_value(value)
    if converted is not value:
        return json_value(converted)
    return show(value)
