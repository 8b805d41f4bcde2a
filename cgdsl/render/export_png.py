"""``export(x, "x.png", view = "iso", size = [800, 600], show = "cage,creases",
antialias = 2)``: the PNG writer of cgdsl.geometry.export's format table.

Must not import cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

import pathlib
from typing import Any

from cgdsl.errors import ExportError

__all__ = ["write_png"]


def write_png(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    from cgdsl.geometry.files import atomic_write_bytes
    from cgdsl.render.api import (
        SHEET_VIEWS,
        VIEWS,
        RenderOptions,
        check_pixels,
        parse_show,
        parse_size,
        render_png,
    )
    from cgdsl.render.scene import build_scene

    try:
        width, height = parse_size(options.get("size", (1024, 768)))
        show_opt = options.get("show")
        if isinstance(show_opt, (list, tuple)):
            show_opt = ",".join(str(s) for s in show_opt)
        show = parse_show(show_opt)
    except ValueError as exc:
        raise ExportError(f"export to .png: {exc}") from None
    aa = options.get("antialias", 1)
    if isinstance(aa, bool) or not isinstance(aa, (int, float)) or aa not in (1, 2, 3, 4):
        raise ExportError(f"export to .png: `antialias` must be 1, 2, 3 or 4, got {aa!r}")
    view = options.get("view", "iso")
    views = [view] if isinstance(view, str) else list(view)
    if views == ["sheet"]:
        views = list(SHEET_VIEWS)
    bad = [v for v in views if not isinstance(v, str) or v not in VIEWS]
    if bad or not views:
        raise ExportError(f"export to .png: unknown view {bad[0] if bad else view!r} "
                          f"(use {', '.join(VIEWS)}, sheet)")
    try:
        check_pixels(width, height * len(views), int(aa))
    except ValueError as exc:
        raise ExportError(f"export to .png: {exc}") from None
    values = value if isinstance(value, (list, tuple)) else [value]
    scene = build_scene(values, show)
    if not scene.meshes and not scene.lines:
        what = "an empty list" if values == [] or (isinstance(value, (list, tuple))
                                                   and not value) else type(value).__name__
        raise ExportError(f"cannot draw {what} as .png: expected geometry "
                          "(a solid, surface, mesh or curve)")
    data = render_png(values, RenderOptions(width, height, views[0], None, show,
                                            supersample=int(aa)), views)
    atomic_write_bytes(path, data)
    return {"format": "png", "width": width, "height": height, "views": views,
            "triangles": scene.n_triangles, "bytes": len(data)}
