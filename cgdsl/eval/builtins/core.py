"""Core builtins: math (angles in degrees), lists, strings, type tests, echo, assert, export.

Everything here works on plain script values (floats, bools, strings, tuples,
functions); geometry builtins live in the domain modules beside this one.
"""

from __future__ import annotations

import math
from pathlib import PurePosixPath
from typing import Any

import numpy as np

from cgdsl.errors import AssertionFailed, BudgetError, ExportError
from cgdsl.eval.registry import Ctx, Function, builtin
from cgdsl.eval.values import Record, is_number, show, type_name

# ----------------------------------------------------------------------------------------
# Numbers


def _finite(ctx: Ctx, x: float, what: str = "result") -> float:
    if not math.isfinite(x):
        raise ctx.error(f"{what} is not finite ({show(x)})")
    return x


@builtin("abs")
def abs_(ctx: Ctx, x: float) -> float:
    """Absolute value."""
    return abs(x)


@builtin("sign")
def sign(ctx: Ctx, x: float) -> float:
    """-1, 0 or 1."""
    return float((x > 0) - (x < 0))


@builtin("sqrt")
def sqrt(ctx: Ctx, x: float) -> float:
    """Square root of a non-negative number."""
    if x < 0:
        raise ctx.error(f"square root of a negative number ({show(x)})")
    return math.sqrt(x)


@builtin("pow")
def pow_(ctx: Ctx, base: float, exponent: float) -> float:
    """``base ^ exponent``."""
    if base < 0 and not float(exponent).is_integer():
        raise ctx.error(f"negative base ({show(base)}) with a fractional exponent")
    if base == 0 and exponent < 0:
        raise ctx.error("division by zero (0 raised to a negative power)")
    try:
        return _finite(ctx, math.pow(base, exponent))
    except OverflowError:
        raise ctx.error(f"number overflow: {show(base)} ^ {show(exponent)}") from None


@builtin("exp")
def exp(ctx: Ctx, x: float) -> float:
    """e to the power x."""
    try:
        return math.exp(x)
    except OverflowError:
        raise ctx.error(f"number overflow: exp({show(x)})") from None


@builtin("ln")
def ln(ctx: Ctx, x: float) -> float:
    """Natural logarithm of a positive number."""
    if x <= 0:
        raise ctx.error(f"logarithm of a non-positive number ({show(x)})")
    return math.log(x)


@builtin("log")
def log(ctx: Ctx, x: float, base: float = 10.0) -> float:
    """Logarithm of ``x`` in ``base`` (default 10)."""
    if x <= 0:
        raise ctx.error(f"logarithm of a non-positive number ({show(x)})")
    if base <= 0 or base == 1:
        raise ctx.error(f"logarithm base must be positive and not 1 (got {show(base)})")
    if math.isinf(x) and math.isinf(base):
        raise ctx.error("logarithm of INF in base INF is undefined")
    return math.log(x) / math.log(base)


# Exact values at the angles people type, so sin(180) is 0 and cos(60) is 0.5 exactly.
_SIN_EXACT = {0: 0.0, 30: 0.5, 90: 1.0, 150: 0.5, 180: 0.0, 210: -0.5, 270: -1.0, 330: -0.5}


def _sin_deg(x: float) -> float:
    r = math.fmod(x, 360.0)
    if r < 0:
        r += 360.0
    if r.is_integer() and int(r) in _SIN_EXACT:
        return _SIN_EXACT[int(r)]
    return math.sin(math.radians(r))


@builtin("sin")
def sin(ctx: Ctx, degrees: float) -> float:
    """Sine of an angle in degrees."""
    return _sin_deg(_finite(ctx, degrees, "angle"))


@builtin("cos")
def cos(ctx: Ctx, degrees: float) -> float:
    """Cosine of an angle in degrees."""
    return _sin_deg(_finite(ctx, degrees, "angle") + 90.0)


@builtin("tan")
def tan(ctx: Ctx, degrees: float) -> float:
    """Tangent of an angle in degrees (error at odd multiples of 90)."""
    degrees = _finite(ctx, degrees, "angle")
    c = _sin_deg(degrees + 90.0)
    if c == 0:
        raise ctx.error(f"infinite at {show(degrees)} degrees")
    return _sin_deg(degrees) / c


def _inverse(ctx: Ctx, fn: Any, x: float) -> float:
    if not -1.0 <= x <= 1.0:
        raise ctx.error(f"argument must lie in [-1, 1], got {show(x)}")
    return math.degrees(fn(x))


@builtin("asin")
def asin(ctx: Ctx, x: float) -> float:
    """Inverse sine, in degrees."""
    return _inverse(ctx, math.asin, x)


@builtin("acos")
def acos(ctx: Ctx, x: float) -> float:
    """Inverse cosine, in degrees."""
    return _inverse(ctx, math.acos, x)


@builtin("atan")
def atan(ctx: Ctx, x: float) -> float:
    """Inverse tangent, in degrees."""
    return math.degrees(math.atan(x))


@builtin("atan2")
def atan2(ctx: Ctx, y: float, x: float) -> float:
    """Angle of the vector (x, y) in degrees, in (-180, 180]."""
    return math.degrees(math.atan2(y, x))


@builtin("deg")
def deg(ctx: Ctx, radians: float) -> float:
    """Radians to degrees."""
    return math.degrees(radians)


@builtin("rad")
def rad(ctx: Ctx, degrees: float) -> float:
    """Degrees to radians."""
    return math.radians(degrees)


@builtin("floor")
def floor(ctx: Ctx, x: float) -> float:
    """Largest whole number <= x."""
    return float(math.floor(_finite(ctx, x, "argument")))


@builtin("ceil")
def ceil(ctx: Ctx, x: float) -> float:
    """Smallest whole number >= x."""
    return float(math.ceil(_finite(ctx, x, "argument")))


@builtin("round")
def round_(ctx: Ctx, x: float) -> float:
    """Nearest whole number, halves away from zero (round(2.5) = 3, round(-2.5) = -3)."""
    _finite(ctx, x, "argument")
    return float(math.floor(abs(x) + 0.5)) * (1.0 if x >= 0 else -1.0)


def _numbers(ctx: Ctx, values: tuple[Any, ...]) -> list[float]:
    if len(values) == 1 and isinstance(values[0], tuple):
        values = values[0]
    if not values:
        raise ctx.error("needs at least one number")
    out = []
    for i, v in enumerate(values):
        if not is_number(v):
            raise ctx.error(f"item {i} is {type_name(v)} {show(v, 40)}, not a number")
        out.append(float(v))
    return out


@builtin("min")
def min_(ctx: Ctx, *values: Any) -> float:
    """Smallest of the arguments, or of one list: min(3, 1, 2) or min([3, 1, 2])."""
    return min(_numbers(ctx, values))


@builtin("max")
def max_(ctx: Ctx, *values: Any) -> float:
    """Largest of the arguments, or of one list."""
    return max(_numbers(ctx, values))


def _vector(ctx: Ctx, v: tuple[Any, ...], name: str) -> np.ndarray:
    if not v or not all(is_number(x) for x in v):
        raise ctx.error(f"`{name}` must be a non-empty vector of numbers, got {show(v, 40)}",
                        arg=name)
    return np.array(v, dtype=np.float64)


@builtin("sum")
def sum_(ctx: Ctx, values: list) -> Any:
    """Sum of a list of numbers (0 for an empty list) or of vectors of one length."""
    if not values:
        return 0.0
    if all(is_number(v) for v in values):
        try:
            total = math.fsum(float(v) for v in values)
        except OverflowError:  # intermediate overflow of finite items
            raise ctx.error("number overflow: the sum is too large") from None
        except ValueError:  # INF + -INF
            raise ctx.error("the sum is not a number (it adds INF and -INF)") from None
        return float(total)
    # items checked first: numpy turns undef into NaN and bools into numbers
    if not all(isinstance(v, tuple) and all(is_number(x) for x in v) for v in values):
        raise ctx.error("needs a list of numbers or of vectors of the same length")
    try:
        arr = np.array(values, dtype=np.float64)
    except (ValueError, TypeError):
        raise ctx.error("needs a list of numbers or of vectors of the same length") from None
    return arr.sum(axis=0)


@builtin("norm")
def norm(ctx: Ctx, v: list) -> float:
    """Euclidean length of a vector."""
    # math.hypot scales: np.linalg.norm([1e300]) overflowed to INF
    return float(math.hypot(*_vector(ctx, v, "v").tolist()))


@builtin("dot")
def dot(ctx: Ctx, a: list, b: list) -> float:
    """Dot product of two vectors of the same length."""
    va, vb = _vector(ctx, a, "a"), _vector(ctx, b, "b")
    if len(va) != len(vb):
        raise ctx.error(f"vectors of different lengths ({len(va)} and {len(vb)})")
    return float(va @ vb)


@builtin("cross")
def cross(ctx: Ctx, a: list, b: list) -> Any:
    """Cross product of two 3D vectors (a number for two 2D vectors)."""
    va, vb = _vector(ctx, a, "a"), _vector(ctx, b, "b")
    if len(va) == len(vb) == 3:
        return np.cross(va, vb)
    if len(va) == len(vb) == 2:
        return float(va[0] * vb[1] - va[1] * vb[0])
    raise ctx.error(f"needs two 3D (or two 2D) vectors, got lengths {len(va)} and {len(vb)}")


@builtin("unit")
def unit(ctx: Ctx, v: list) -> Any:
    """The vector scaled to length 1."""
    arr = _vector(ctx, v, "v")
    if not np.isfinite(arr).all():
        raise ctx.error(f"an infinite vector has no direction, got {show(v, 40)}", arg="v")
    n = float(np.linalg.norm(arr))
    if n == 0:
        raise ctx.error("the zero vector has no direction")
    return arr / n


# ----------------------------------------------------------------------------------------
# Lists and strings


@builtin("len")
def len_(ctx: Ctx, value: Any) -> float:
    """Number of items of a list, characters of a string, fields of a record."""
    if isinstance(value, (tuple, str, Record)):
        return float(len(value))
    raise ctx.error(f"has no length: {type_name(value)}", arg="value")


@builtin("concat")
def concat(ctx: Ctx, *lists: list) -> tuple[Any, ...]:
    """Join lists: concat([1, 2], [3]) = [1, 2, 3]."""
    out: list[Any] = []
    for lst in lists:
        out.extend(lst)
    limit = ctx.interp.limits.max_list  # type: ignore[attr-defined]
    if len(out) > limit:
        raise ctx.error(f"result would have {len(out):,} items (limit {limit:,})")
    return tuple(out)


@builtin("reverse")
def reverse(ctx: Ctx, values: list) -> tuple[Any, ...]:
    """The list in reverse order."""
    return tuple(reversed(values))


@builtin("slice")
def slice_(ctx: Ctx, values: list, start: int, end: int | None = None) -> tuple[Any, ...]:
    """Items ``start`` up to (not including) ``end``; negative counts from the end."""
    return tuple(values[start:end])


@builtin("flatten")
def flatten(ctx: Ctx, values: list) -> tuple[Any, ...]:
    """Join a list of lists into one list (one level)."""
    total = 0
    for i, item in enumerate(values):
        if not isinstance(item, tuple):
            raise ctx.error(f"item {i} is {type_name(item)}, not a list")
        total += len(item)
    most = getattr(getattr(ctx.interp, "limits", None), "max_list", None)
    if most is not None and total > most:
        raise BudgetError(f"flatten(): the result would have {total:,} items "
                          f"(limit {most:,})", ctx.span)
    out: list[Any] = []
    for item in values:
        out.extend(item)
    return tuple(out)


@builtin("map")
def map_(ctx: Ctx, fn: Function, values: list) -> tuple[Any, ...]:
    """``[fn(x) for each x]``."""
    return tuple(ctx.call(fn, v) for v in values)


@builtin("filter")
def filter_(ctx: Ctx, fn: Function, values: list) -> tuple[Any, ...]:
    """The items for which ``fn(x)`` is true."""
    out = []
    for v in values:
        keep = ctx.call(fn, v)
        if not isinstance(keep, bool):
            raise ctx.error(f"the function must return a bool, got {type_name(keep)}")
        if keep:
            out.append(v)
    return tuple(out)


@builtin("reduce")
def reduce_(ctx: Ctx, fn: Function, values: list, initial: Any) -> Any:
    """Fold: ``fn(fn(initial, x0), x1)...``."""
    acc = initial
    for v in values:
        acc = ctx.call(fn, acc, v)
    return acc


@builtin("zip")
def zip_(ctx: Ctx, *lists: list) -> tuple[Any, ...]:
    """Pair up items: zip([1, 2], [3, 4]) = [[1, 3], [2, 4]] (lists of one length)."""
    if not lists:
        return ()
    lengths = {len(lst) for lst in lists}
    if len(lengths) > 1:
        raise ctx.error(f"lists of different lengths ({', '.join(map(str, sorted(lengths)))})")
    return tuple(zip(*lists))


@builtin("enumerate")
def enumerate_(ctx: Ctx, values: list) -> tuple[Any, ...]:
    """[[0, x0], [1, x1], ...]."""
    return tuple((float(i), v) for i, v in enumerate(values))


@builtin("sort")
def sort(ctx: Ctx, values: list) -> tuple[Any, ...]:
    """Numbers or strings in ascending order."""
    if all(is_number(v) for v in values) or all(isinstance(v, str) for v in values):
        return tuple(sorted(values))
    raise ctx.error("sorts a list of numbers or a list of strings")


def _bools(ctx: Ctx, values: tuple[Any, ...]) -> list[bool]:
    for i, v in enumerate(values):
        if not isinstance(v, bool):
            raise ctx.error(f"item {i} is {type_name(v)} {show(v, 40)}, not a bool")
    return list(values)


@builtin("all")
def all_(ctx: Ctx, values: list) -> bool:
    """True when every item is true (true for an empty list)."""
    return all(_bools(ctx, values))


@builtin("any")
def any_(ctx: Ctx, values: list) -> bool:
    """True when some item is true."""
    return any(_bools(ctx, values))


@builtin("lerp")
def lerp(ctx: Ctx, a: Any, b: Any, t: float) -> Any:
    """``a + t * (b - a)`` for numbers or vectors of one length."""
    if is_number(a) and is_number(b):
        va, vb = np.float64(float(a)), np.float64(float(b))
    elif isinstance(a, tuple) and isinstance(b, tuple):
        va, vb = _vector(ctx, a, "a"), _vector(ctx, b, "b")
        if len(va) != len(vb):
            raise ctx.error(f"vectors of different lengths ({len(va)} and {len(vb)})")
    else:
        raise ctx.error("interpolates two numbers or two vectors")
    with np.errstate(invalid="ignore", over="ignore"):
        out = va + t * (vb - va)
    if np.isnan(out).any():
        # INF - INF: the language never hands out NaN
        raise ctx.error("the result is undefined (infinite inputs)")
    return float(out) if np.ndim(out) == 0 else out


@builtin("clamp")
def clamp(ctx: Ctx, x: float, lo: float, hi: float) -> float:
    """``x`` limited to [lo, hi]."""
    if lo > hi:
        raise ctx.error(f"empty interval: lo = {show(lo)} > hi = {show(hi)}")
    return min(max(x, lo), hi)


@builtin("str")
def str_(ctx: Ctx, *values: Any) -> str:
    """Concatenate values as text: str("w=", 60) = "w=60"; numbers as OpenSCAD prints
    them (6 significant digits: str(0.1 + 0.2) = "0.3")."""
    limit = ctx.interp.limits.max_string  # type: ignore[attr-defined]
    text = "".join(v if isinstance(v, str) else show(v, limit + 1, digits6=True)
                   for v in values)
    if len(text) > limit:
        raise ctx.error(f"the text would have more than {limit:,} characters")
    return text


@builtin("is_num")
def is_num(ctx: Ctx, value: Any) -> bool:
    """True for numbers."""
    return is_number(value)


@builtin("is_bool")
def is_bool(ctx: Ctx, value: Any) -> bool:
    """True for true/false."""
    return isinstance(value, bool)


@builtin("is_string")
def is_string(ctx: Ctx, value: Any) -> bool:
    """True for strings."""
    return isinstance(value, str)


@builtin("is_list")
def is_list(ctx: Ctx, value: Any) -> bool:
    """True for lists (vectors, ranges, comprehensions)."""
    return isinstance(value, tuple)


@builtin("is_function")
def is_function(ctx: Ctx, value: Any) -> bool:
    """True for functions and lambdas."""
    return isinstance(value, Function)


@builtin("is_undef")
def is_undef(ctx: Ctx, value: Any) -> bool:
    """True for undef."""
    return value is None


@builtin("type")
def type_(ctx: Ctx, value: Any) -> str:
    """The type name of a value: "number", "list", "Solid"..."""
    return type_name(value)


# ----------------------------------------------------------------------------------------
# Output


@builtin("echo")
def echo(ctx: Ctx, *values: Any, **named: Any) -> None:
    """Print values (strings as they are), separated by spaces; named ones as ``n = v``;
    numbers with 6 significant digits as OpenSCAD (0.1 + 0.2 prints 0.3)."""
    parts = [v if isinstance(v, str) else show(v, 10_000, digits6=True) for v in values]
    parts += [f"{k} = {show(v, 10_000, digits6=True)}" for k, v in named.items()]
    ctx.interp.record_echo(" ".join(parts), ctx.span)  # type: ignore[attr-defined]


@builtin("assert")
def assert_(ctx: Ctx, condition: bool, message: str | None = None) -> None:
    """Stop with an error unless ``condition`` holds; the result is recorded for reports."""
    interp = ctx.interp
    if message is None:
        text = interp.source_text(ctx.arg_spans.get("condition"))  # type: ignore[attr-defined]
        message = f"`{text}`" if text else "condition is false"
    interp.record_assertion(condition, message, ctx.span)  # type: ignore[attr-defined]
    if not condition:
        raise AssertionFailed(f"assertion failed: {message}", ctx.span)


@builtin("error")
def error(ctx: Ctx, message: str) -> None:
    """Stop with an error message (for checks inside functions)."""
    from cgdsl.errors import EvalError

    raise EvalError(message, ctx.span)


# Used only when the exporters (cgdsl.geometry.export.FORMATS) cannot be imported.
_FALLBACK_SUFFIXES = {".stl", ".3mf", ".obj", ".off", ".glb", ".step", ".stp", ".svg", ".dxf",
                      ".json"}


def _export_suffixes() -> set[str]:
    try:
        from cgdsl.geometry.export import FORMATS
    except ImportError:
        return _FALLBACK_SUFFIXES
    return set(FORMATS)


def _require_export_extra(name: str) -> None:
    """A STEP export without cgdsl[step] is an error when the export is recorded (check)."""
    try:
        from cgdsl.geometry.optional_deps import require_for_export
    except ImportError:
        return
    require_for_export(name)


def check_export_name(name: str) -> str:
    """Validate an export file name: relative, inside the output folder, with a suffix.

    Returns the normalized POSIX name; raises ExportError (without a span) otherwise.
    """
    if not name or "\0" in name:
        raise ExportError("export name is empty or invalid")
    if "\\" in name or (len(name) > 1 and name[1] == ":"):
        raise ExportError(f"export name {show(name)} must use `/` and be relative")
    path = PurePosixPath(name)
    if path.is_absolute():
        raise ExportError(f"export name {show(name)} is absolute; exports are written into "
                          "the output folder, give a relative name")
    if any(part == ".." for part in path.parts):
        raise ExportError(f"export name {show(name)} leaves the output folder (`..`)")
    if any(part.startswith(".cgdsl-staging-") for part in path.parts):
        raise ExportError(f"export name {show(name)}: `.cgdsl-staging-*` names are cgdsl's "
                          "staging folders (removed by the next build)")
    suffixes = _export_suffixes()
    if path.suffix.lower() not in suffixes:
        known = ", ".join(sorted(suffixes))
        raise ExportError(f"export name {show(name)} has no known file type (one of {known})")
    return str(path)


@builtin("export")
def export(ctx: Ctx, value: Any, file: str, /, **options: Any) -> None:
    """Record ``value`` to be written as ``file`` (format by extension) at build time;
    ``name = "..."`` among the options names the part in the file."""
    # value and file are positional-only, so that `name` stays free for the part name.
    if value is None:
        raise ctx.error("nothing to export: the value is undef", arg="value")
    try:
        file = check_export_name(file)
        _require_export_extra(file)
    except ExportError as exc:
        exc.span = ctx.arg_spans.get("file", ctx.span)
        raise
    ctx.interp.record_export(value, file, options, ctx.span)  # type: ignore[attr-defined]
