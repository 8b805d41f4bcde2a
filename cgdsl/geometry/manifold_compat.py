"""The few manifold3d calls whose form changed between the 3.x and 4.x series.

cgdsl supports manifold3d 3.x and 4.x (the tested range is in ``pyproject.toml``); the rest
of ``cgdsl.geometry`` calls these helpers instead of the changed API:

* 3.x reads a contour set by a fill rule given to the ``CrossSection`` constructor
  (``manifold3d.FillRule.EvenOdd``); 4.0 removed ``FillRule`` and has the
  ``CrossSection.even_odd`` constructor instead.
* 3.x ``Manifold.revolve(cs, n, degrees)`` puts ``n`` divisions on the swept arc; 4.x reads
  ``n`` as a full-circle count and takes an exact count through
  ``CircularQuality.for_divisions``.
* 4.x raises ``manifold3d.ManifoldError`` where 3.x returned an object whose ``status()``
  tells the error (a mesh that is not manifold, an invalid extrusion).

An adapter beside eval: it imports only manifold3d and numpy, never the kernel, lark, OCP.
"""

from __future__ import annotations

from collections.abc import Sequence

import manifold3d
import numpy as np

__all__ = [
    "MANIFOLD_ERRORS",
    "error_name",
    "even_odd_section",
    "revolve",
]

_HAS_FILL_RULE = hasattr(manifold3d, "FillRule")

#: What manifold3d raises for a failed construction (nothing in 3.x: it reports a status).
MANIFOLD_ERRORS: tuple[type[BaseException], ...] = tuple(
    e for e in (getattr(manifold3d, "ManifoldError", None),) if isinstance(e, type)
)


def error_name(exc: BaseException) -> str:
    """The manifold3d error code's name of a raised ManifoldError (``NotManifold``, ...)."""
    code = getattr(exc, "code", None)
    name = getattr(code, "name", None)
    if isinstance(name, str):
        return name
    return str(exc) or type(exc).__name__


def even_odd_section(contours: Sequence[np.ndarray]) -> manifold3d.CrossSection:
    """A CrossSection of closed contours read even-odd (a contour inside another is a hole)."""
    pts = [np.ascontiguousarray(c, dtype=np.float64) for c in contours]
    if _HAS_FILL_RULE:
        return manifold3d.CrossSection(pts, manifold3d.FillRule.EvenOdd)
    return manifold3d.CrossSection.even_odd(pts)


def revolve(cs: manifold3d.CrossSection, divisions: int, degrees: float) -> manifold3d.Manifold:
    """``cs`` revolved about the y axis (which becomes z) by ``degrees``, with exactly
    ``divisions`` divisions on the swept arc (``divisions`` >= 3)."""
    n = int(divisions)
    if hasattr(manifold3d, "CircularQuality"):
        quality = manifold3d.CircularQuality.for_divisions(n, float(degrees))
        return manifold3d.Manifold.revolve(cs, quality, float(degrees))
    return manifold3d.Manifold.revolve(cs, n, float(degrees))
