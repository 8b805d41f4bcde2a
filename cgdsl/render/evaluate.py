"""Evaluate a script for display: its geometry values, echo lines, rendered warnings and
error, parameters and the files it read (for the viewer's reload on save).

This is the one module of cgdsl.render that talks to the evaluator, and only through its
public entry points (``Interpreter``, ``diagnostics``); the drawing modules take values.
Must not import cgdsl.kernel.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cgdsl.errors import CgdslError
from cgdsl.model import ControlMesh, Polygon, Solid, Surface

__all__ = ["Outcome", "evaluate_for_display", "geometry_values"]

_GEOMETRY = (Solid, Surface, ControlMesh, Polygon)


@dataclass
class Outcome:
    """What one evaluation produced (``error`` is None when it succeeded)."""

    values: list[Any] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    echoes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    error: str | None = None
    error_location: dict[str, Any] | None = None
    usage_error: bool = False
    params: dict[str, Any] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    result: Any = None


def _is_geometry(x: Any) -> bool:
    if isinstance(x, _GEOMETRY) or hasattr(x, "evaluate_grid"):
        return True
    if all(hasattr(x, k) for k in ("sample", "domain", "degree")):  # an exact curve
        return True
    if isinstance(x, Mapping) and "points" in x:  # intersection points
        return True
    return isinstance(x, (list, tuple)) and len(x) > 0 and all(_is_geometry(y) for y in x)


def geometry_values(result: Any) -> tuple[list[Any], list[str]]:
    """The exported geometry of an EvalResult, or, when it exports none, its top-level
    names that hold geometry (in script order)."""
    vals = [(e.name, e.value) for e in result.exports if _is_geometry(e.value)]
    if not vals:
        vals = [(k, v) for k, v in result.names.items() if _is_geometry(v)]
    seen: set[int] = set()
    out, names = [], []
    for name, v in vals:
        if id(v) not in seen:
            seen.add(id(v))
            out.append(v)
            names.append(str(name))
    return out, names


def evaluate_for_display(path: str | Path, defines: dict[str, Any] | None = None,
                         max_steps: int | None = None) -> Outcome:
    """Run the script; never raises for model errors (they land in ``error``)."""
    from cgdsl.eval.diagnostics import render_error, render_warning
    from cgdsl.eval.evaluator import Interpreter, Limits, ParamError

    limits = Limits() if max_steps is None else Limits(max_steps=max_steps)
    interp = Interpreter(defines or {}, limits)
    out = Outcome()

    def on_echo(echo: Any) -> None:
        where = f"{echo.span.file}:{echo.span.line}: " if echo.span else ""
        out.echoes.append(f"{where}echo: {echo.text}")

    interp.on_echo = on_echo
    p = Path(path)
    out.files = [p]
    try:
        result = interp.run_file(p)
    except CgdslError as exc:
        out.error = render_error(exc, interp.sources)
        out.usage_error = isinstance(exc, ParamError)
        if exc.span is not None:
            out.error_location = {"file": exc.span.file, "line": exc.span.line,
                                  "column": exc.span.column}
        out.warnings = [render_warning(w.message, w.span, interp.sources)
                        for w in interp.warnings]
        out.params = dict(interp.param_values)
        out.files += sorted(interp.modules)
        return out
    out.result = result
    out.params = dict(result.params)
    out.files += sorted(interp.modules)
    out.warnings = [render_warning(w.message, w.span, result.sources) for w in result.warnings]
    out.values, out.names = geometry_values(result)
    return out
