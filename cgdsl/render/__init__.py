"""Pictures of evaluated models: headless PNG renders, contact sheets, viewer-ready GLB.

An adapter beside ``cgdsl.eval``: it takes evaluated geometry values (Solid, Surface,
ControlMesh, Polygon, lists of them) and draws them with a numpy z-buffer rasterizer
(:mod:`cgdsl.render.raster`): no GPU, display or OpenGL, and the same input gives the same
PNG bytes in every process. ``cgdsl render`` (:mod:`cgdsl.render.command`) and
``export(x, "x.png", view = ..., size = ...)`` use it.

Must not import cgdsl.eval internals or cgdsl.kernel; imports cgdsl.model and
cgdsl.geometry helpers only.
"""

from __future__ import annotations

from typing import Any

__all__ = ["VIEWS", "RenderOptions", "render_image", "render_png", "render_sheet", "check_pixels",
           "MAX_PIXELS",
           "parse_show", "parse_size", "DEFAULT_SHOW", "SHEET_VIEWS"]


def __getattr__(name: str) -> Any:
    # lazy: ``cgdsl --help`` registers the render command without importing numpy
    if name in __all__:
        from cgdsl.render import api

        return getattr(api, name)
    raise AttributeError(f"module 'cgdsl.render' has no attribute {name!r}")
