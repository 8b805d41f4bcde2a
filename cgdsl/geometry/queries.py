"""Mesh queries between solids for CI checks: interference and minimum distance.

Thin adapter over manifold3d (through :func:`cgdsl.geometry.booleans.to_manifold`):
interference is the volume of the boolean intersection, the distance is manifold3d's
``min_gap`` (exact triangle-to-triangle distance, searched up to a bound). Used by the
``interferes`` and ``min_distance`` builtins; exact curves and surfaces go through the
kernel's intersection instead.
"""

from __future__ import annotations

import numpy as np

from cgdsl.errors import GeometryError
from cgdsl.geometry.boolean_cost import check_cost
from cgdsl.geometry.booleans import to_manifold
from cgdsl.model import Solid

__all__ = ["intersection_volume", "interferes", "min_distance"]


def _closed(s: Solid, which: str) -> Solid:
    if not isinstance(s, Solid):
        raise GeometryError(f"{which} must be a solid, got {type(s).__name__}")
    if not s.closed:
        raise GeometryError(f"{which} ('{s.name}') is not a closed solid")
    return s


def intersection_volume(a: Solid, b: Solid) -> float:
    """Volume of a intersected with b (0 when they only touch or are apart)."""
    check_cost("interferes", [len(getattr(s, "triangles", ())) for s in (a, b)])
    ma, mb = to_manifold(_closed(a, "first solid")), to_manifold(_closed(b, "second solid"))
    return float((ma ^ mb).volume())


def interferes(a: Solid, b: Solid, min_volume: float = 0.0) -> bool:
    """True when the solids overlap by more than ``min_volume`` (touching is not)."""
    if not (np.isfinite(min_volume) and min_volume >= 0):
        raise GeometryError(f"min_volume must be a finite number >= 0, got {min_volume}")
    return intersection_volume(a, b) > min_volume


def min_distance(a: Solid, b: Solid) -> float:
    """Smallest distance between the surfaces of two solids (0 if they meet or overlap)."""
    check_cost("min_distance", [len(getattr(s, "triangles", ())) for s in (a, b)])
    ma, mb = to_manifold(_closed(a, "first solid")), to_manifold(_closed(b, "second solid"))
    if float((ma ^ mb).volume()) > 0:
        return 0.0
    for s, which in ((a, "first"), (b, "second")):
        if len(s.vertices) == 0:
            raise GeometryError(f"the {which} solid is empty: it has no surface to measure "
                                "a distance from")
    lo = np.minimum(a.vertices.min(0), b.vertices.min(0))
    hi = np.maximum(a.vertices.max(0), b.vertices.max(0))
    search = float(np.linalg.norm(hi - lo)) * 2 + 1.0  # larger than any gap between them
    return float(ma.min_gap(mb, search))
