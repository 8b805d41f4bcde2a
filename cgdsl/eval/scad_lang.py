"""OpenSCAD language constructs in the evaluator: modules, children, special variables.

The evaluator (:mod:`cgdsl.eval.evaluator`) delegates to this module:

* ``module name(params) { statements }`` defines a :class:`Module`, a function of its
  parameters and of its *children*. The body runs like a function body; the values of
  its expression statements are collected and unioned (OpenSCAD's implicit union; one
  value is returned as it is, none gives ``undef``); a statement that is a list literal
  or a comprehension adds each of its items as a part (OpenSCAD's ``for`` statement).
  Names assigned in the body are local and immutable (defined once, used after their
  line).
* The children come from a transform chain (``ring(10) circle(2)``: one child) or from
  the named argument ``children = [a, b]`` (any number). In the body, ``children()`` is
  the union of all of them (``undef`` for none), ``children(i)`` the i-th,
  ``children([i, j])`` / ``children([a : b])`` the union of those, and ``$children``
  their number. A builtin chained on ``undef`` gives ``undef`` and a module chained on
  ``undef`` gets no children (OpenSCAD's empty object), so a module called without
  children keeps the rest of its body.
* Special variables (``$fn``, ``$fa``, ``$fs``, ``$t``, ``$children``...) are names that
  start with ``$`` and are **dynamically** scoped as in OpenSCAD: a top-level
  ``$fn = 48;`` is the default of the whole file, a call's ``$fn = 8`` argument holds for
  everything evaluated inside that call (a module body, a function body, and the child
  of a transform chain ``rotate_extrude($fn = 64) translate([5, 0]) circle(1)``), and
  ``let ($fn = 8) ...`` for its body. Builtins with ``fn``/``fa``/``fs`` parameters take
  the special value when the call does not name them; ``$fn=`` on a builtin is its
  ``fn=``.

Must not import lark (only cgdsl.grammar does).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from cgdsl.errors import EvalError, Span
from cgdsl.eval.values import is_number, show, type_name
from cgdsl.grammar import ast

__all__ = [
    "SPECIAL_DEFAULTS",
    "RESOLUTION",
    "split_specials",
    "special_value",
    "resolution_args",
    "children_of",
    "union_values",
    "each_items",
    "each_outside",
    "resolution_params",
]

#: Special variables defined everywhere, with OpenSCAD's defaults.
SPECIAL_DEFAULTS: dict[str, Any] = {
    "$fn": 0.0,
    "$fa": 12.0,
    "$fs": 2.0,
    "$t": 0.0,
    "$preview": False,
    "$vpr": (55.0, 0.0, 25.0),
    "$vpt": (0.0, 0.0, 0.0),
    "$vpd": 140.0,
    "$vpf": 22.5,
}

#: ``$fn`` -> ``fn``: the builtin parameters that special variables fill.
RESOLUTION = {"$fn": "fn", "$fa": "fa", "$fs": "fs"}

#: Key of the children list in a module call's special frame (not a script name).
CHILDREN_KEY = "children"


def split_specials(
    named: Sequence[tuple[str, Any, Span | None]],
) -> tuple[list[tuple[str, Any, Span | None]], dict[str, Any]]:
    """Named arguments without the ``$name = value`` ones, and those as a dict."""
    plain: list[tuple[str, Any, Span | None]] = []
    specials: dict[str, Any] = {}
    for item in named:
        if item[0].startswith("$"):
            specials[item[0]] = item[1]
        else:
            plain.append(item)
    return plain, specials


def special_value(frames: Sequence[dict[str, Any]], name: str, span: Span | None) -> Any:
    """The innermost binding of the special variable ``name``."""
    for frame in reversed(frames):
        if name in frame:
            return frame[name]
    if name in SPECIAL_DEFAULTS:
        return SPECIAL_DEFAULTS[name]
    if name == "$children":
        raise EvalError("`$children` is only defined inside a module body", span,
                        "define a module: module m() { ... children() ... }")
    known = ", ".join(sorted(SPECIAL_DEFAULTS))
    raise EvalError(f"unknown special variable `{name}`", span,
                    f"special variables: {known}, $children (in modules); "
                    "or set it first: `" + name + " = ...;`")


def resolution_args(
    param_names: Sequence[str],
    named: Sequence[tuple[str, Any, Span | None]],
    specials: dict[str, Any],
    frames: Sequence[dict[str, Any]],
    span: Span | None,
) -> list[tuple[str, Any, Span | None]]:
    """The named arguments of a builtin call with ``fn``/``fa``/``fs`` filled in.

    An explicit ``fn=`` wins, then the call's ``$fn=``, then the innermost dynamic
    ``$fn`` when it differs from OpenSCAD's default (so builtins keep their own defaults
    unless the script set one).
    """
    given = {n for n, _, _ in named}
    out = list(named)
    for special, param in RESOLUTION.items():
        if param not in param_names or param in given:
            continue
        if special in specials:
            out.append((param, specials[special], span))
            continue
        for frame in reversed(frames):
            if special in frame:
                value = frame[special]
                if value != SPECIAL_DEFAULTS[special]:
                    out.append((param, value, span))
                break
    return out


def children_of(
    interp: Any, frames: Sequence[dict[str, Any]], index: Any, span: Span | None
) -> Any:
    """``children()``, ``children(i)``, ``children([i, j])`` of the current module call."""
    kids: tuple[Any, ...] | None = None
    for frame in reversed(frames):
        if CHILDREN_KEY in frame:
            kids = frame[CHILDREN_KEY]
            break
    if kids is None:
        raise EvalError("children() is only available inside a module body", span,
                        "define a module: module m(r) { translate([r, 0]) children(); }")
    if index is None:
        return union_values(interp, list(kids), span)
    if is_number(index):
        return kids[_child_index(index, len(kids), span)]
    if isinstance(index, tuple):
        picked = [kids[_child_index(i, len(kids), span)] for i in index]
        return union_values(interp, picked, span)
    raise EvalError(f"children(): the index must be a number or a list of numbers, got "
                    f"{type_name(index)} {show(index, 40)}", span)


def _child_index(i: Any, n: int, span: Span | None) -> int:
    if not is_number(i) or not float(i).is_integer():
        raise EvalError(f"children(): index must be a whole number, got {show(i, 40)}", span)
    k = int(i)
    if not 0 <= k < n:
        valid = f"0..{n - 1}" if n else "none: the module was called without children"
        raise EvalError(f"children({k}): out of range ({n} children; valid: {valid})", span)
    return k


def union_values(interp: Any, values: list[Any], span: Span | None) -> Any:
    """OpenSCAD's implicit union of the values of a block: undef for none, the value
    itself for one, else ``union(...)`` of them (solids or 2D profiles)."""
    values = [v for v in values if v is not None and v != ()]
    if not values:
        return None
    if len(values) == 1:
        return values[0]
    from cgdsl.eval.registry import BUILTINS

    return interp.apply(BUILTINS["union"], [(v, span) for v in values], [], span, None)


def child_list(value: Any, span: Span | None, chained: bool) -> tuple[Any, ...]:
    """The children a module call receives: a chained value is one child; the named
    argument ``children`` must be a list."""
    if chained:
        return (value,)
    if not isinstance(value, tuple):
        raise EvalError(f"`children` must be a list of parts, got {type_name(value)}", span,
                        "pass several children as children = [a, b], one as m(...) a")
    return value


def block_statements(interp: Any, block: ast.Block, env: Any, env_cls: Any) -> Any:
    """Run a module body in ``env``: local names, hoisted local functions, collected
    expression values, implicit union."""
    local = env_cls({}, env)
    defined: dict[str, Span | None] = {}
    for stmt in block.statements:
        if isinstance(stmt, ast.FunctionDef):
            local.vars[stmt.name] = interp.make_closure(stmt, local)
            defined[stmt.name] = stmt.span
    values: list[Any] = []
    for stmt in block.statements:
        if isinstance(stmt, ast.FunctionDef):
            continue
        if isinstance(stmt, ast.Assign):
            if stmt.name in defined:
                prev = defined[stmt.name]
                where = f" at line {prev.line}" if prev else ""
                raise EvalError(
                    f"`{stmt.name}` is already defined{where}; names cannot be redefined",
                    stmt.span, "values are immutable: give the new value a new name")
            value = interp.eval(stmt.value, local)
            if stmt.name.startswith("$"):
                interp.set_special(stmt.name, value)
            local.vars[stmt.name] = value
            defined[stmt.name] = stmt.span
        elif isinstance(stmt, ast.ExprStmt):
            value = interp.eval(stmt.expr, local)
            if value is None or value == ():
                continue
            if not _is_part(value):
                interp.warn(f"the value of this expression ({type_name(value)}) is not a "
                            "part; it is not used", stmt.expr.span)
                continue
            if isinstance(stmt.expr, (ast.Comprehension, ast.ListLit)):
                # `[for (i = ...) part(i)];`: OpenSCAD's `for` statement, each item a part
                values.extend(v for v in value if v is not None and v != ())
            else:
                values.append(value)
    return union_values(interp, values, block.span)


def _is_part(value: Any) -> bool:
    from cgdsl.model import ControlMesh, Polygon, Solid, Surface

    if isinstance(value, (Solid, Surface, ControlMesh, Polygon)):
        return True
    return isinstance(value, tuple) and bool(value) and all(_is_part(v) for v in value)


def each_items(value: Any, span: Span | None) -> tuple[Any, ...]:
    """The items ``each value`` splices into a list (a list, range or string)."""
    if isinstance(value, str):
        return tuple(value)
    if not isinstance(value, tuple):
        raise EvalError(f"`each` needs a list, got {type_name(value)} {show(value, 40)}", span,
                        "write the value itself without `each`")
    return value


def each_outside(node: ast.Each, env: Any) -> Any:
    """``each`` evaluated anywhere but in a list: an error."""
    raise EvalError("`each` splices a list into a list: it is only allowed in `[...]`",
                    node.span, "write [each a, b] or [for (x = xs) each f(x)]")


def resolution_params(fn: Any) -> list[str]:
    """The ``fn``/``fa``/``fs`` resolution parameters of a builtin (cached on it): only
    when it takes all three (``map(fn, values)``'s ``fn`` is a function, not ``$fn``)."""
    names = getattr(fn, "cg_resolution", None)
    if names is None:
        have = fn.param_names()
        names = ["fn", "fa", "fs"] if all(n in have for n in ("fn", "fa", "fs")) else []
        fn.cg_resolution = names
    return names
