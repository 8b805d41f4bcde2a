"""Pictures of evaluated models: headless PNG renders, contact sheets, viewer-ready GLB,
notebook displays.

An adapter beside ``cgdsl.eval``: it takes evaluated geometry values (Solid, Surface,
ControlMesh, Polygon, B-spline surfaces and curves, lists of them) and draws them with a
numpy z-buffer rasterizer: no GPU, display or OpenGL, and the same input gives the same
PNG bytes in every process.

Modules: ``scene`` (values -> meshes and overlay lines), ``camera``, ``raster`` (z-buffer,
lines), ``normals``, ``image`` (shading, edges, overlays, axes, contact sheets), ``png``,
``font``, ``api`` (the entry points re-exported here), ``glb`` (GLB writer), ``export_png``
/ ``export_glb`` (the ``export()`` writers), ``notebook`` (Jupyter), ``evaluate`` (runs a
script for display: the one module that talks to cgdsl.eval, through its public API) and
``command`` (``cgdsl render``).

Must not import cgdsl.kernel (tests/render/test_layers.py checks the layering).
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
