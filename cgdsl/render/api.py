"""The renderer's entry points (re-exported by cgdsl.render): values -> pictures.

Must not import cgdsl.eval or cgdsl.kernel.
"""


from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from cgdsl.render.camera import VIEWS
from cgdsl.render.image import RenderOptions, contact_sheet, render_scene
from cgdsl.render.png import png_bytes
from cgdsl.render.scene import DEFAULT_SHOW, build_scene, parse_show

__all__ = ["VIEWS", "RenderOptions", "render_image", "render_png", "render_sheet", "check_pixels",
           "MAX_PIXELS",
           "parse_show", "parse_size", "DEFAULT_SHOW", "SHEET_VIEWS"]

#: pixels drawn at most (after supersampling): the buffers take ~60 bytes a pixel
MAX_PIXELS = 4096 * 4096

#: the views of a contact sheet when none are named
SHEET_VIEWS = ("iso", "front", "top", "right")


def parse_size(text: str | Sequence[Any]) -> tuple[int, int]:
    """``"800x600"`` or ``[800, 600]`` -> (800, 600), each 16..8192.

    Raises:
        ValueError: anything else.
    """
    if isinstance(text, str):
        parts = text.lower().replace(",", "x").split("x")
    else:
        parts = list(text)
    try:
        if len(parts) != 2:
            raise ValueError
        w, h = (int(float(p)) for p in parts)
        if [float(p) for p in parts] != [w, h]:
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(f"size must be WIDTHxHEIGHT in pixels, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ValueError(f"size {w}x{h}: each side must be 16..8192 pixels")
    return w, h


def check_pixels(width: int, height: int, supersample: int = 1) -> None:
    """Raises ValueError when a picture would draw more than :data:`MAX_PIXELS` pixels."""
    n = width * height * supersample * supersample
    if n > MAX_PIXELS:
        raise ValueError(f"{width}x{height} pixels" + (f" at antialias {supersample}"
                         if supersample > 1 else "") + f" is {n:,} pixels to draw, more "
                         f"than the limit of {MAX_PIXELS:,}")


def render_image(values: Iterable[Any], opts: RenderOptions | None = None) -> np.ndarray:
    """(H, W, 3) uint8 picture of some geometry values."""
    opts = opts or RenderOptions()
    return render_scene(build_scene(values, opts.show), opts)


def render_sheet(values: Iterable[Any], views: Sequence[str], opts: RenderOptions
                 ) -> np.ndarray:
    """Several named views of the same values in one image (each tile ``opts`` sized)."""
    vals = list(values)
    scene = build_scene(vals, opts.show)
    tiles = []
    for view in views:
        o = dataclasses.replace(opts, view=view, camera=None)
        tiles.append((view, render_scene(scene, o)))
    return contact_sheet(tiles)


def render_png(values: Iterable[Any], opts: RenderOptions | None = None,
               views: Sequence[str] | None = None) -> bytes:
    """PNG bytes of the values: one view, or a contact sheet of ``views``."""
    opts = opts or RenderOptions()
    if views and len(views) > 1:
        return png_bytes(render_sheet(values, views, opts))
    if views:
        opts = dataclasses.replace(opts, view=views[0])
    return png_bytes(render_image(values, opts))
