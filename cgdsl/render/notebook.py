"""Pictures for notebooks: installs the renderers behind the ``_repr_png_`` /
``_repr_html_`` of cgdsl's values and run results (:mod:`cgdsl.display`).

``_repr_html_`` is an orbit view: a small WebGL viewer (``static/notebook_view.js``, no
library, no network) with the mesh and the overlays embedded in the cell's output; drag to
orbit, shift- or right-drag to pan, wheel to zoom. Parts of more than
:data:`MAX_HTML_TRIANGLES` triangles (or browsers without WebGL 2) get the pictures of four
views instead.

Must not import cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

import base64
import html
import json
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from cgdsl import display

__all__ = ["install", "picture", "orbit_view", "MAX_HTML_TRIANGLES"]

MAX_HTML_TRIANGLES = 400_000
_JS = Path(__file__).resolve().parent / "static" / "notebook_view.js"


def picture(values: list[Any], view: str, size: tuple[int, int]) -> bytes | None:
    """PNG bytes of ``values`` from ``view``, or None when they hold nothing to draw."""
    from cgdsl.render.api import RenderOptions, render_png
    from cgdsl.render.scene import build_scene

    scene = build_scene(values)
    if not scene.meshes and not scene.lines:
        return None
    return render_png(values, RenderOptions(size[0], size[1], view, supersample=2))


def _b64(a: np.ndarray, dtype: Any) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def orbit_view(values: list[Any], summary: str, size: tuple[int, int]) -> str | None:
    """HTML with an interactive WebGL view of ``values`` (None: too big or nothing)."""
    from cgdsl.render.glb import split_vertices
    from cgdsl.render.scene import build_scene, feature_edges

    scene = build_scene(values)
    if (not scene.meshes and not scene.lines) or scene.n_triangles > MAX_HTML_TRIANGLES:
        return None
    meshes = []
    for m in scene.meshes:
        if len(m.triangles) == 0:
            continue
        pos, nrm, tri = split_vertices(m)
        meshes.append({"p": _b64(pos, "<f4"), "n": _b64(nrm, "<f4"), "i": _b64(tri, "<u4"),
                       "count": int(tri.size), "color": [float(c) for c in m.color]})
    lines = []
    for ln in scene.lines + [feature_edges(m) for m in scene.meshes]:
        if not len(ln.a):
            continue
        if ln.kind == "points":
            p, c = ln.a, ln.colors
        else:
            p = np.stack([ln.a, ln.b], axis=1).reshape(-1, 3)
            c = np.repeat(ln.colors, 2, axis=0)
        lines.append({"p": _b64(p, "<f4"), "c": _b64(c, "<f4"), "count": int(len(p)),
                      "points": ln.kind == "points"})
    bounds = scene.bounds()
    center = ((bounds[0] + bounds[1]) / 2).tolist()
    radius = float(np.linalg.norm(bounds[1] - bounds[0]) / 2) or 1.0
    data = json.dumps({"meshes": meshes, "lines": lines, "center": center, "radius": radius})
    uid = f"cgdsl-view-{uuid.uuid4().hex[:12]}"  # unique across kernels in one page
    fallback = display.buttons_html(values, summary) or ""
    script = _JS.read_text(encoding="utf-8").replace("__CGDSL_ID__", uid).replace(
        "__CGDSL_DATA__", data)
    return (f'<div id="{uid}" class="cgdsl-view"><div><code>{html.escape(summary)}</code></div>'
            f'<canvas width="{size[0]}" height="{size[1]}" style="border:1px solid #ddd;'
            f'cursor:grab"></canvas><div class="cgdsl-fallback" style="display:none">'
            f"{fallback}</div><script>{script}</script></div>")


def install() -> None:
    """Make values and run results show as pictures (and orbit views) in Jupyter."""
    display.set_renderer(picture, orbit_view)
