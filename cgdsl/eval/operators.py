"""Operators: arithmetic, comparison, logic, list arithmetic and the solid booleans.

The part of :class:`cgdsl.eval.evaluator.Interpreter` that applies unary, binary,
logical and comparison operators (``binary`` is also what builtins call), as a mixin the
Interpreter inherits, with the value-level helpers (equality, element-wise arithmetic,
matrix products) beside it.

Must not import cgdsl.eval.evaluator (it imports this module) or lark; the geometry
adapters (booleans, 2D profiles) are imported lazily, only when a script uses them.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import Any

import numpy as np

from cgdsl.errors import BudgetError, EvalError, Span
from cgdsl.eval import guards
from cgdsl.eval.guarded import guarded_call
from cgdsl.eval.scopes import Env
from cgdsl.eval.values import Record, is_number, show, to_value, type_name
from cgdsl.grammar import ast

#: The comparison operators of the grammar (COMP_OP), for numbers and strings.
_COMPARISONS: dict[str, Callable[[Any, Any], bool]] = {
    "==": operator.eq,
    "!=": operator.ne,
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
}


class OperatorsMixin:
    """Applies the operators of the language to evaluated operands.

    The state (``limits``, ``_specials``, ``_module_stack``...) is set up by
    :class:`cgdsl.eval.evaluator.Interpreter`, which inherits this class; methods of
    the other mixins are reached through ``self``.
    """

    def _unary(self, node: ast.Unary, env: Env) -> Any:
        value = self.eval(node.operand, env)
        if node.op == "!":
            if _is_solid(value) or _is_profile(value, value):
                raise EvalError(
                    f"`!` negates a bool, got {article(type_name(value))}", node.span,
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
        raise EvalError(f"cannot apply unary `{node.op}` to {article(type_name(value))}",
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
                f"cannot compare {article(type_name(left))} and {article(type_name(right))} "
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
                f"`&` intersects two solids, got {article(type_name(left))} and "
                f"{article(type_name(right))}", span, "for a logical and use `&&`")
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
            f"cannot {names[op]} {article(type_name(left))} and "
            f"{article(type_name(right))} (`{op}`)", span, hint)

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


def article(what: str) -> str:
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
                            f"{article(type_name(x))} by a number", span)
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
