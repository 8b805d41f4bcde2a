"""Short ``repr()`` and notebook display (``_repr_png_``, ``_repr_html_``) of cgdsl values.

Mixins for the geometry values of :mod:`cgdsl.model` and for ``EvalResult``: the values
stay plain dataclasses; these add a one-line repr (the generated one printed every array
and the whole construction tree: 580,307 characters for one export), the queries scripts
have (``Solid.volume``, ``.bounds``, ``.area``), and pictures for Jupyter: drawn by the
function given to :func:`set_renderer`, which :mod:`cgdsl.render.notebook` installs
(``cgdsl.run`` and ``cgdsl.run_source`` do that). Without one, values show as text.

Imports numpy only; must not import any other cgdsl module (cgdsl.model imports this one,
and the renderer imports cgdsl.model: the hook keeps that from being a cycle).
"""

from __future__ import annotations

import base64
import html
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["GeometryDisplay", "SolidQueries", "ResultDisplay", "NOTEBOOK_SIZE", "set_renderer",
           "summary_of", "buttons_html"]

#: picture size in notebooks (pixels)
NOTEBOOK_SIZE = (640, 480)
_HTML_VIEWS = ("iso", "front", "top", "right")

Renderer = Callable[[list[Any], str, tuple[int, int]], "bytes | None"]
HtmlView = Callable[[list[Any], str, tuple[int, int]], "str | None"]
_renderer: list[Renderer] = []
_html_view: list[HtmlView] = []


def set_renderer(fn: Renderer, html_view: HtmlView | None = None) -> None:
    """Install ``fn(values, view, (width, height)) -> PNG bytes or None`` for pictures and,
    optionally, ``html_view(values, summary, size) -> HTML or None`` for an interactive
    view (the four-view pictures are used when it gives None)."""
    _renderer[:] = [fn]
    _html_view[:] = [html_view] if html_view is not None else []


def _png(values: list[Any], view: str = "iso") -> bytes | None:
    if not values or not _renderer:
        return None
    return _renderer[0](values, view, NOTEBOOK_SIZE)


def _html(values: list[Any], summary: str) -> str | None:
    """The interactive view when one is installed and takes these values, else
    :func:`buttons_html`."""
    if values and _html_view:
        out = _html_view[0](values, summary, NOTEBOOK_SIZE)
        if out is not None:
            return out
    return buttons_html(values, summary)


def buttons_html(values: list[Any], summary: str) -> str | None:
    """Pictures of four views with buttons to switch (works offline, no JavaScript
    library), under a one-line summary."""
    pics = {}
    for view in _HTML_VIEWS:
        data = _png(values, view)
        if data is None:
            return None
        pics[view] = base64.b64encode(data).decode("ascii")
    uid = f"cgdsl{abs(hash(summary)) % 10**8}{id(values) % 10**6}"
    buttons = "".join(
        f'<button onclick="document.getElementById(\'{uid}\').src='
        f"'data:image/png;base64,'+this.dataset.png\" data-png=\"{pics[v]}\">{v}</button>"
        for v in _HTML_VIEWS)
    return (f'<div class="cgdsl"><div><code>{html.escape(summary)}</code></div>'
            f'<img id="{uid}" src="data:image/png;base64,{pics["iso"]}" '
            f'width="{NOTEBOOK_SIZE[0]}" height="{NOTEBOOK_SIZE[1]}"/>'
            f"<div>{buttons}</div></div>")


def _n(x: Any) -> int:
    return int(len(x)) if x is not None else 0


class GeometryDisplay:
    """Short repr and notebook pictures of a geometry value."""

    def _summary(self) -> str:  # overridden per class
        return type(self).__name__

    def __repr__(self) -> str:
        return self._summary()

    def _repr_png_(self) -> bytes | None:
        return _png([self])

    def _repr_html_(self) -> str | None:
        return _html([self], self._summary())


class SolidQueries(GeometryDisplay):
    """What scripts can ask a solid (``s.volume``, ``s.bounds``, ``s.area``)."""

    vertices: np.ndarray
    triangles: np.ndarray

    @property
    def bounds(self) -> np.ndarray:
        """[[xmin, ymin, zmin], [xmax, ymax, zmax]] (zeros for an empty solid)."""
        if len(self.vertices) == 0:
            return np.zeros((2, 3))
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def volume(self) -> float:
        """Enclosed volume (divergence theorem over the triangles)."""
        v = np.asarray(self.vertices, dtype=np.float64)[np.asarray(self.triangles)]
        if len(v) == 0:
            return 0.0
        return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)

    @property
    def area(self) -> float:
        """Surface area (sum of the triangles' areas)."""
        p = np.asarray(self.vertices, dtype=np.float64)[np.asarray(self.triangles)]
        if len(p) == 0:
            return 0.0
        return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]),
                                          axis=1).sum())

    def _summary(self) -> str:
        node = getattr(self, "node", None)
        how = f", from {node.kind}" if node is not None else ""
        closed = "closed" if getattr(self, "closed", False) else "open"
        return (f"Solid({getattr(self, 'name', 'part')!r}, {_n(self.vertices):,} vertices, "
                f"{_n(self.triangles):,} triangles, {closed}{how})")


def summary_of(value: Any) -> str:
    """One line for any value (short reprs of geometry, else a truncated repr)."""
    if isinstance(value, GeometryDisplay):
        return value._summary()
    if isinstance(value, (list, tuple)):
        inner = ", ".join(summary_of(x) for x in value[:3])
        more = f", ... {len(value) - 3} more" if len(value) > 3 else ""
        return f"[{inner}{more}]"
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


class ResultDisplay:
    """Short repr and notebook pictures of an ``EvalResult`` (what the script exports)."""

    file: str
    exports: list[Any]
    echoes: list[Any]
    warnings: list[Any]
    assertions: list[Any]

    def _values(self) -> list[Any]:
        out: list[Any] = []
        seen: set[int] = set()
        for e in self.exports:
            v = e.value
            for x in (v if isinstance(v, (list, tuple)) else [v]):
                if id(x) not in seen and isinstance(x, GeometryDisplay):
                    seen.add(id(x))
                    out.append(x)
        return out

    def __repr__(self) -> str:
        passed = sum(1 for a in self.assertions if a.passed)
        return (f"EvalResult({self.file!r}, {len(self.exports)} export(s): "
                f"{', '.join(e.name for e in self.exports[:6])}"
                f"{' ...' if len(self.exports) > 6 else ''}; {len(self.echoes)} echo(es), "
                f"{len(self.warnings)} warning(s), {passed}/{len(self.assertions)} "
                "assertions passed)")

    def _repr_png_(self) -> bytes | None:
        return _png(self._values())

    def _repr_html_(self) -> str | None:
        body = _html(self._values(), repr(self))
        if body is None:
            return None
        echo = "".join(f"<div><code>{html.escape(e.text)}</code></div>" for e in self.echoes)
        return body + echo
