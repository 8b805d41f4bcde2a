"""The ``color()`` builtin: OpenSCAD's colour forms on solids and surfaces.

``color("red") part``, ``color([1, 0.5, 0]) part``, ``color([r, g, b, a]) part``,
``color("#ff8000") part``, ``color("red", 0.5) part``, ``color("red", alpha = 0.5) part``,
``color(c = "red") part``; a list of parts colours each. The result is a new value with
``.color = (r, g, b, a)`` (0..1, sRGB); transforms keep it, booleans make a new part (colour
the result). Exporters write it: STEP (XDE colours), 3MF (materials), OBJ (+ MTL), GLB.

Parsing lives in :mod:`cgdsl.geometry.colors`; this module only binds arguments.
Must not import cgdsl.grammar.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from cgdsl.errors import ParameterError
from cgdsl.eval.registry import Ctx, builtin, member
from cgdsl.eval.values import is_number, type_name
from cgdsl.geometry.colors import RGBA, parse_color
from cgdsl.model import Solid, Surface

_USAGE = 'color("red") part, color([r, g, b]) part, color("#ff8000", alpha = 0.5) part'


def _colourable(x: Any) -> bool:
    return isinstance(x, (Solid, Surface)) or (
        isinstance(x, tuple) and len(x) > 0 and all(_colourable(i) for i in x)
    )


def _apply(obj: Any, rgba: RGBA) -> Any:
    if isinstance(obj, tuple):
        return tuple(_apply(o, rgba) for o in obj)
    return dataclasses.replace(obj, color=rgba)


@builtin("color")
def color(ctx: Ctx, *args: Any, c: Any = None, alpha: float | None = None) -> Any:
    """Give ``obj`` a colour: ``color(c, alpha = 1) obj`` with ``c`` a CSS/SVG colour name,
    ``"#rgb"``/``"#rrggbb"``/``"#rrggbbaa"`` or ``[r, g, b]``/``[r, g, b, a]`` in 0..1
    (OpenSCAD's forms); colours each part of a list. STEP, 3MF, OBJ/MTL and GLB write it."""
    rest = list(args)
    if not rest or not _colourable(rest[-1]):
        got = type_name(rest[-1]) if rest else "nothing"
        raise ctx.error(
            f"the last argument must be a solid or surface (or a list of them), got {got}",
            hint=f"usage: {_USAGE}",
        )
    obj = rest.pop()
    if c is None:
        if not rest:
            raise ctx.error("missing the colour `c`", hint=f"usage: {_USAGE}")
        c = rest.pop(0)
    if alpha is None and rest:
        alpha = rest.pop(0)
    if rest:
        raise ctx.error(f"too many arguments ({len(args)})", hint=f"usage: {_USAGE}")
    if alpha is not None and not is_number(alpha):
        raise ctx.error(f"`alpha` must be a number in 0..1, got {type_name(alpha)}")
    if isinstance(c, tuple):
        if not all(is_number(x) for x in c):
            raise ctx.error("a colour vector holds numbers: [r, g, b] or [r, g, b, a]")
    elif not isinstance(c, str):
        raise ctx.error(
            f"`c` must be a colour name, a hex string or [r, g, b], got {type_name(c)}",
            hint=f"usage: {_USAGE}",
        )
    try:
        rgba = parse_color(c, 1.0 if alpha is None else float(alpha))
    except ParameterError as err:
        raise ctx.error(err.message) from None
    return _apply(obj, rgba)


@member(Solid, "color", property=True)
def solid_color(ctx: Ctx, s: Solid) -> Any:
    """The part's colour [r, g, b, a] (0..1), or undef."""
    return None if s.color is None else tuple(s.color)


@member(Surface, "color", property=True)
def surface_color(ctx: Ctx, s: Surface) -> Any:
    """The surface's colour [r, g, b, a] (0..1), or undef."""
    return None if s.color is None else tuple(s.color)
