"""Input guards shared by the builtins: checks at the evaluator/kernel boundary.

The kernel computes squared lengths, areas and bounds from coordinates; coordinates near
the float range (1e308) or a mix of huge and tiny values overflow there, and the result
is NaN or INF deep inside an algorithm (an internal error, or ``inf`` returned silently).
These helpers refuse such inputs at the call with a message naming the argument, before
the kernel runs. They also measure the *expanded* size of a script value: the number of
list items a full walk visits, counting a sublist each time it appears (``a1 = [a0, a0,
...]`` shares ``a0``; ten levels of tenfold sharing hold 10^10 items in a few hundred
bytes), so that an operation that walks a value can be refused before the walk.

Must not import lark, the kernel or the geometry adapters.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from cgdsl.errors import BudgetError, EvalError, Span

__all__ = ["expanded_size", "check_expanded", "finite_extent", "MAX_ELEMENTS"]

#: Default for :attr:`cgdsl.eval.evaluator.Limits.max_elements`: the most list items one
#: operation may visit in one value (about 2 s of work in Python, a few GB in memory).
MAX_ELEMENTS = 20_000_000


def expanded_size(value: Any, limit: int) -> int:
    """List items a full walk of ``value`` visits (a shared sublist counted each time it
    appears), or some number > ``limit`` as soon as that is certain.

    Costs one pass over the *distinct* lists (shared ones are measured once), at C speed
    for flat lists of numbers.
    """
    if type(value) is not tuple:
        return 0
    memo: dict[int, int] = {}
    return _size(value, limit, memo)


def _size(value: tuple, limit: int, memo: dict[int, int]) -> int:
    key = id(value)
    known = memo.get(key)
    if known is not None:
        return known
    n = len(value)
    if n > limit:
        return n
    if tuple in set(map(type, value)):
        for item in value:
            if type(item) is tuple:
                n += _size(item, limit - n, memo)
                if n > limit:
                    return n
    memo[key] = n
    return n


def check_expanded(value: Any, limit: int, span: Span | None, what: str) -> int:
    """The expanded size of ``value``; a BudgetError at ``span`` when it exceeds ``limit``."""
    n = expanded_size(value, limit)
    if n > limit:
        raise BudgetError(
            f"{what} holds more than {limit:,} list items (its shared sublists counted "
            "each time they appear)", span,
            "a list that repeats a big list many times is big: walk a smaller structure "
            "(or raise the budget with --max-elements)")
    return n


def finite_extent(points: np.ndarray, span: Span | None, what: str) -> None:
    """Refuse points whose differences overflow (the kernel measures edges and areas).

    ``points`` is an (..., d) float array already checked finite.
    """
    if points.size == 0:
        return
    flat = points.reshape(-1, points.shape[-1])
    with np.errstate(over="ignore", invalid="ignore"):
        extent = flat.max(axis=0) - flat.min(axis=0)
        # squared lengths and products of two extents must stay finite
        big = float(extent.max()) if np.isfinite(extent).all() else math.inf
        ok = math.isfinite(big * big)
    if not ok:
        raise EvalError(
            f"{what}: coordinates too large (up to {float(np.abs(flat).max()):g}): lengths "
            "and areas of this geometry overflow", span,
            "scale the model down; coordinates up to about 1e150 can be measured")


# numpy's floating-point warnings ("overflow encountered in multiply"...)
_NUMPY_FP = re.compile(r"(overflow|invalid value|divide by zero|underflow) encountered in")


def numpy_fp_warning(message: str) -> str | None:
    """A located-warning text for a numpy floating-point RuntimeWarning, else None."""
    m = _NUMPY_FP.search(message)
    if m is None:
        return None
    what = {"overflow": "a number overflowed", "invalid value": "an invalid value (NaN) arose",
            "divide by zero": "a division by zero occurred",
            "underflow": "a number underflowed"}[m.group(1)]
    return f"{what} inside the computation (coordinates or values too large or degenerate?)"


def has_nonfinite(value: Any, limit: int = MAX_ELEMENTS) -> bool:
    """Whether a number or list (walked once per distinct sublist, at most ``limit``
    items) holds INF or NaN; geometry and other values are not inspected."""
    if type(value) is float:
        return not math.isfinite(value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "f" and not bool(np.isfinite(value).all())
    if type(value) is tuple and not value:
        return False
    if type(value) is not tuple:
        # a geometry value's error bound (undef when unknown; INF only from overflow)
        bound = getattr(value, "error_bound", None) if not isinstance(value, str) else None
        return isinstance(bound, float) and not math.isfinite(bound)
    seen: set[int] = set()
    stack = [value]
    budget = limit
    while stack:
        t = stack.pop()
        if id(t) in seen:
            continue
        seen.add(id(t))
        budget -= len(t)
        if budget < 0:
            return False  # too big to tell cheaply: leave it to the caller's budgets
        kinds = set(map(type, t))
        if float in kinds and not all(math.isfinite(x) for x in t if type(x) is float):
            return True
        if tuple in kinds:
            stack.extend(x for x in t if type(x) is tuple)
    return False


#: Lists up to this many items are passed to builtins without being measured or charged.
_SMALL = 1024
#: List items a builtin may walk per evaluation step charged (C-speed conversion of a
#: list costs ~1/16 of a step of the evaluator, ~1 us).
ITEMS_PER_STEP = 16


def check_arguments(interp: Any, name: str, args: Any, named: Any) -> None:
    """Measure the list arguments of a builtin call: refuse any whose expanded size is
    over ``interp.limits.max_elements``, charge the rest to the step budget.

    ``args`` are (value, span) pairs, ``named`` (name, value, span) triples.
    """
    total = 0
    most = 0
    for value, span, key in _tuples(args, named):
        if len(value) <= _SMALL and not _nested(value):
            continue  # the common case: a short flat list, nothing to measure
        if not most:
            most = getattr(getattr(interp, "limits", None), "max_elements", None) or 0
            if not most:
                return
        label = f"`{key}`" if key else "an argument"
        total += check_expanded(value, most, span, f"{name}(): {label}")
    if total > _SMALL:
        charge = getattr(interp, "charge", None)
        if charge is not None:
            charge(total // ITEMS_PER_STEP, getattr(interp, "_last_call_span", None))


def _tuples(args: Any, named: Any) -> Any:
    for value, span in args:
        if type(value) is tuple and value:
            yield value, span, None
    for key, value, span in named:
        if type(value) is tuple and value:
            yield value, span, key


def _nested(value: tuple) -> bool:
    return tuple in set(map(type, value))


def numeric_method(method: Any) -> Any:
    """``method`` (a kernel object's ``__cg_members__`` method, annotated ``Any``) with its
    arguments checked first: numbers, strings, undef, or flat lists of numbers (curve and
    surface parameters).
    Anything else (a ragged list, a function, geometry) is an error naming the argument,
    not a numpy ValueError deep inside the kernel."""
    import functools

    from cgdsl.eval.values import is_number, show, type_name

    @functools.wraps(method)
    def checked(*args: Any, **named: Any) -> Any:
        for i, value in enumerate([*args, *named.values()]):
            if value is None or isinstance(value, str) or is_number(value):
                continue
            ok = False
            if type(value) is tuple:
                try:
                    arr = np.asarray(value, dtype=np.float64)
                    # parameters: one number per point (a 2D list broadcast deep inside)
                    ok = arr.ndim == 1 and not _nested_bools(value)
                except (ValueError, TypeError):
                    ok = False
            if not ok:
                which = list(named)[i - len(args)] if i >= len(args) else f"argument {i + 1}"
                raise EvalError(f"{which} must be a number or a list of numbers, got "
                                f"{type_name(value)} {show(value, 40)}")
        return method(*args, **named)

    return checked


def _nested_bools(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    return type(value) is tuple and any(_nested_bools(v) for v in value[:1000])
