"""Mesh booleans through manifold3d: union, difference, intersection of closed Solids.

Inputs are checked first (closed and consistently oriented, finite) so a user gets
"boolean on an open mesh" with the operand named, not manifold3d's empty result. Results
carry ``Node("union" | "difference" | "intersection", children=operands)`` so the exact STEP
back end can redo the operation on exact faces.

Conversion to manifold3d is the main fixed cost of a chain of booleans (``a - b - c``), so
the Manifold built for each Solid is remembered in a weak cache keyed by the Solid: a chain
converts each intermediate result only once.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import Any

import manifold3d
import numpy as np

from cgdsl.errors import GeometryError
from cgdsl.geometry.boolean_cost import check_cost
from cgdsl.geometry.manifold_compat import MANIFOLD_ERRORS, error_name
from cgdsl.geometry.meshes import make_solid, to_solid
from cgdsl.model import ControlMesh, Node, Solid, Surface

__all__ = [
    "to_manifold",
    "from_manifold",
    "union",
    "difference",
    "intersection",
    "boolean",
    "hull",
    "with_node",
    "check_cost",
]

_MANIFOLDS: weakref.WeakKeyDictionary[Solid, manifold3d.Manifold] = weakref.WeakKeyDictionary()


def _check_operand(s: object, op: str, which: str) -> Solid:
    if isinstance(s, (Surface, ControlMesh)):
        # A closed subdivision surface or cage takes part as its (refined) mesh.
        try:
            s = to_solid(s)
        except GeometryError as exc:
            raise GeometryError(
                f"boolean on an open mesh: the {which} operand of {op} ({exc.message})"
            ) from None
    if not isinstance(s, Solid):
        raise GeometryError(f"{op}: the {which} operand is a {type(s).__name__}, not a solid")
    if len(s.triangles) == 0:
        return s  # the empty solid (e.g. a disjoint intersection) is a valid operand
    # ``closed`` is established when a Solid is made (make_solid counts edges unless the
    # constructor knows, as primitives and manifold3d results do), so it is trusted here;
    # manifold3d still rejects a mesh that lies about it (see to_manifold).
    if not s.closed:
        raise GeometryError(
            f"boolean on an open mesh: the {which} operand of {op} ('{s.name}') is not "
            "closed and consistently oriented"
        )
    return s


def with_node(s: Solid, node: Node) -> Solid:
    """``s`` with another construction node (e.g. the same node plus a span), keeping
    its cached manifold3d object so that a chain does not convert it again."""
    import dataclasses

    out = dataclasses.replace(s, node=node)
    cached = _MANIFOLDS.get(s)
    if cached is not None:
        _MANIFOLDS[out] = cached
    return out


def to_manifold(s: Solid) -> manifold3d.Manifold:
    """The manifold3d object of a closed Solid (cached per Solid).

    Raises:
        GeometryError: manifold3d rejects the mesh (its status is named).
    """
    cached = _MANIFOLDS.get(s)
    if cached is not None:
        return cached
    if len(s.triangles) == 0:
        return manifold3d.Manifold()
    mesh = manifold3d.Mesh64(
        vert_properties=np.array(
            s.vertices, dtype=np.float64, order="C"
        ),  # writable copy: nanobind refuses read-only
        tri_verts=np.array(s.triangles, dtype=np.uint64, order="C"),
    )
    try:
        m = manifold3d.Manifold(mesh)
        status_name = m.status().name
    except MANIFOLD_ERRORS as exc:  # 4.x raises where 3.x reports a status
        status_name = error_name(exc)
    if status_name != "NoError":
        raise GeometryError(
            f"manifold3d rejects solid '{s.name}': {status_name}"
            + (" (not closed and consistently oriented)" if status_name == "NotManifold" else "")
        )
    _MANIFOLDS[s] = m
    return m


def from_manifold(m: manifold3d.Manifold, node: Node, name: str = "part") -> Solid:
    """A Solid from a manifold3d result (positions only)."""
    try:
        status = m.status()
        if status != manifold3d.Error.NoError:
            raise GeometryError(f"boolean failed in manifold3d: {status.name}")
        mesh = m.to_mesh64()
    except MANIFOLD_ERRORS as exc:
        raise GeometryError(f"boolean failed in manifold3d: {error_name(exc)}") from None
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    t = np.asarray(mesh.tri_verts, dtype=np.int64).reshape(-1, 3)
    # manifold's output is closed by construction; an empty result (a disjoint
    # intersection) is the empty solid, vacuously closed.
    s = make_solid(v.reshape(-1, 3), t, node, closed=True, name=name)
    _MANIFOLDS[s] = m
    return s


def _ordinal(n: int) -> str:
    words = {1: "first", 2: "second", 3: "third"}
    if n in words:
        return words[n]
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


_OPS = {
    "union": manifold3d.OpType.Add,
    "difference": manifold3d.OpType.Subtract,
    "intersection": manifold3d.OpType.Intersect,
}


def boolean(op: str, operands: Sequence[Solid | Surface | ControlMesh]) -> Solid:
    """``op`` folded left over ``operands`` (at least two): a - b - c, a + b + c, a & b & c.

    Closed Surfaces and ControlMeshes are accepted and take part as their meshes.

    manifold3d's batch boolean does the n-ary case in one call (it unions the subtracted
    operands first), which is much faster than n separate operations.
    """
    if op not in _OPS:
        raise GeometryError(f"unknown boolean '{op}'")
    if len(operands) < 2:
        raise GeometryError(f"{op} needs at least two solids, got {len(operands)}")
    names = [_ordinal(i + 1) for i in range(len(operands))]
    solids = [_check_operand(s, op, w) for s, w in zip(operands, names)]
    check_cost(op, [len(s.triangles) for s in solids])
    ms = [to_manifold(s) for s in solids]
    result = ms[0] if len(ms) == 1 else manifold3d.Manifold.batch_boolean(ms, _OPS[op])
    node = Node(op, {}, children=tuple(solids))
    out = from_manifold(result, node, name=solids[0].name)
    # Colour: a difference or intersection is part of its first operand and keeps its
    # colour; a union keeps one only when every operand has that colour.
    colors = [getattr(o, "color", None) for o in operands]
    color = colors[0] if op != "union" or len(set(colors)) == 1 else None
    if color is None:
        return out
    import dataclasses

    return dataclasses.replace(out, color=color)


def union(a: Any, b: Any, *more: Any) -> Solid:
    return boolean("union", [a, b, *more])


def difference(a: Any, b: Any, *more: Any) -> Solid:
    return boolean("difference", [a, b, *more])


def intersection(a: Any, b: Any, *more: Any) -> Solid:
    return boolean("intersection", [a, b, *more])


def hull(operands: Sequence[Any]) -> Solid:
    """Convex hull of solids (closed surfaces and cages count as their meshes) and/or
    (N, 3) point arrays, through manifold3d. The result is faceted (``Node("mesh")`` with
    the operands as children): no exact form is replayed for it.

    Raises:
        GeometryError: nothing to hull, or all points coplanar (an empty hull).
    """
    points = []
    solids = []
    for k, x in enumerate(operands):
        if isinstance(x, np.ndarray):
            if x.ndim != 2 or x.shape[1] != 3 or not np.isfinite(x).all():
                raise GeometryError(f"hull: operand {k + 1} must be finite (N, 3) points")
            points.append(x)
        else:
            solids.append(_check_operand(x, "hull", _ordinal(k + 1)))
    if not points and not solids:
        raise GeometryError("hull: nothing to enclose")
    pts = np.concatenate(points + [s.vertices for s in solids])
    check_cost("hull", [2 * len(pts)])  # a hull of N points has < 2N triangles
    m = manifold3d.Manifold.hull_points(np.ascontiguousarray(pts, dtype=np.float64))
    size = float(np.ptp(pts, axis=0).max()) if len(pts) else 0.0
    # compared as lengths: size**3 overflowed (OverflowError) for coordinates near 1e300
    if m.is_empty() or not m.volume() > 0 or m.volume() ** (1 / 3) <= 1e-4 * size:
        raise GeometryError("hull: the points are coplanar or fewer than 4 (the hull is flat)")
    return from_manifold(m, Node("mesh", {"op": "hull"}, children=tuple(solids)))
