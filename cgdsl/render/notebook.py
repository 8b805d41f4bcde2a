"""Pictures for notebooks: installs the renderer behind the ``_repr_png_`` /
``_repr_html_`` of cgdsl's values and run results (:mod:`cgdsl.display`).

Must not import cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

from typing import Any

from cgdsl import display

__all__ = ["install", "picture"]


def picture(values: list[Any], view: str, size: tuple[int, int]) -> bytes | None:
    """PNG bytes of ``values`` from ``view``, or None when they hold nothing to draw."""
    from cgdsl.render.api import RenderOptions, render_png
    from cgdsl.render.scene import build_scene

    scene = build_scene(values)
    if not scene.meshes and not scene.lines:
        return None
    return render_png(values, RenderOptions(size[0], size[1], view, supersample=2))


def install() -> None:
    """Make values and run results show as pictures in Jupyter."""
    display.set_renderer(picture)
