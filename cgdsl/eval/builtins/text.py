"""The ``text()`` builtin: OpenSCAD's text as a 2D profile, from the bundled DejaVu fonts.

A thin wrapper over :mod:`cgdsl.geometry.text` (layout and outlines); OpenSCAD's
argument names and defaults. ``$fn/$fa/$fs`` pick the segments per curve piece as
OpenSCAD does (from the fragment count of a circle of radius ``size``).
"""

from __future__ import annotations

from typing import Any

from cgdsl.eval.registry import Ctx, builtin
from cgdsl.geometry.planar import as_profile
from cgdsl.geometry.primitives import DEFAULT_FA, DEFAULT_FS, fragments


@builtin("text")
def text(
    ctx: Ctx,
    text: Any = "",
    size: float = 10.0,
    font: str | None = None,
    halign: str = "left",
    valign: str = "baseline",
    spacing: float = 1.0,
    direction: str = "ltr",
    language: str = "en",
    script: str = "latin",
    fn: float = 0,
    fa: float = DEFAULT_FA,
    fs: float = DEFAULT_FS,
) -> Any:
    """Text as a 2D profile (a list of polygons: outlines and holes) in the bundled DejaVu
    Sans (`font = "DejaVu Sans:style=Bold"` for bold): `size` about the cap height,
    `halign` left/center/right, `valign` baseline/top/center/bottom, `spacing` scales the
    advances, `direction` ltr/rtl/ttb/btt. Contours carry their exact quadratic B-spline."""
    from cgdsl.eval.values import show_number_6
    from cgdsl.geometry.text import text_outlines

    if not isinstance(text, str):
        text = show_number_6(float(text)) if isinstance(text, float) else str(text)
    polys = text_outlines(text, size=size, font=font, halign=halign, valign=valign,
                          spacing=spacing, direction=direction,
                          fragments=fragments(size, fn, fa, fs))
    return as_profile(polys)
