"""Geometry values shared by the evaluator, the geometry adapters and the exporters.

These are the objects a .cg script holds in its names: immutable dataclasses of numpy
arrays (set read-only) plus, for solids, the *construction tree* they came from. The tree
lets one model feed two back ends: STL/3MF use the triangle mesh (booleans through
manifold3d), STEP rebuilds the same tree with exact faces (primitives as analytic
surfaces, subdivision surfaces as B-spline faces) and OCCT booleans.

Must not import lark, trimesh, manifold3d or OCP (adapters in cgdsl.geometry do that);
may import cgdsl.kernel and cgdsl.errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cgdsl.errors import Span

__all__ = [
    "Polygon",
    "ControlMesh",
    "Surface",
    "Solid",
    "Node",
    "frozen_array",
]


def frozen_array(a: Any, dtype: Any = np.float64) -> np.ndarray:
    """A read-only contiguous copy of ``a``."""
    out = np.array(a, dtype=dtype, copy=True, order="C")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Polygon:
    """A control polygon or a cut curve, 2D or 3D.

    Attributes:
        points: (N, 2) or (N, 3) float.
        closed: True for a closed polygon (last point joins the first).
        exact: an exact curve this polyline approximates (a kernel ``BSplineCurve``),
            or None. Exporters that can write curves (STEP, DXF) prefer it.
        error_bound: a guaranteed bound on the distance from ``points`` to the limit
            curve (18.2.11), or None if the polygon *is* the curve.
        params: for intersection curves, the surface parameters of every point:
            {"surface1": (N, 2) (u, v), "surface2": (N, 2) or None (plane sections),
            "patch1"/"patch2": (N,) int patch indices when a surface is several
            B-spline patches (subdivision surfaces), else None}; None otherwise.
            Transforms drop it (the moved points no longer lie on the surfaces).
    """

    points: np.ndarray
    closed: bool
    exact: Any = None
    error_bound: float | None = None
    params: Any = None

    @property
    def dim(self) -> int:
        return int(self.points.shape[1])


@dataclass(frozen=True, eq=False)
class ControlMesh:
    """A polygon mesh of any face degree with subdivision tags: a control polyhedron.

    Attributes:
        vertices: (V, 3) float, Cartesian.
        topology: a :class:`cgdsl.kernel.subdivision.topology.Topology`.
        weights: (V,) float rational weights, or None (all 1).
        crease_edges: (k, 2) int vertex pairs; crease_sharpness (k,) float (inf = sharp).
        corner_vertices: (m,) int; corner_sharpness (m,) float (inf = sharp).
        knot_intervals: optional mapping for the non-uniform schemes:
            {"edge": (E,) per-edge intervals aligned with topology.edges} for NU
            Catmull-Clark, {"corner": (H,) per half-edge interval at its start vertex}
            for NU Doo-Sabin; None means all 1.
        face_params: optional per-corner cutting parameters, e.g. {"mu": (H,) float}.
    """

    vertices: np.ndarray
    topology: Any
    weights: np.ndarray | None = None
    crease_edges: np.ndarray = field(
        default_factory=lambda: frozen_array(np.zeros((0, 2)), np.int64)
    )
    crease_sharpness: np.ndarray = field(default_factory=lambda: frozen_array(np.zeros(0)))
    corner_vertices: np.ndarray = field(default_factory=lambda: frozen_array(np.zeros(0), np.int64))
    corner_sharpness: np.ndarray = field(default_factory=lambda: frozen_array(np.zeros(0)))
    knot_intervals: dict[str, np.ndarray] | None = None
    face_params: dict[str, np.ndarray] | None = None


@dataclass(frozen=True, eq=False)
class Surface:
    """A subdivision (or cutting) surface: the cage, the scheme and the refined result.

    Attributes:
        cage: the :class:`ControlMesh` that was subdivided.
        scheme: scheme name ("catmull-clark", "doo-sabin", "affine-frame",
            "nu-catmull-clark", "nu-doo-sabin", ...).
        levels: number of refinement levels applied to make ``mesh``.
        options: scheme options (boundary interpolation, mu, ...), plain values only.
        mesh: the refined :class:`ControlMesh` (vertices at limit positions if
            ``limit`` is True).
        limit: True when ``mesh.vertices`` were pushed to the limit surface.
        normals: (V, 3) unit limit normals at ``mesh.vertices`` (limit surfaces of schemes
            with exact vertex normals: Catmull-Clark), else None. Zero rows where the
            limit has no tangent plane (a flat corner).
    """

    cage: ControlMesh
    scheme: str
    levels: int
    options: dict[str, Any]
    mesh: ControlMesh
    limit: bool = False
    normals: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Node:
    """One step of a solid's construction tree (for the exact STEP back end).

    kind is one of:
        "primitive"   params: {"shape": "box"|"sphere"|"cylinder"|"cone"|"torus", ...dims}
        "surface"     params: {"surface": Surface}
        "mesh"        params: {} (faceted: use the owning Solid's triangles)
        "extrude"     params: {"profile": Polygon, "height": float, ...}
        "revolve"     params: {"profile": Polygon, "angle": float, ...}
        "transform"   params: {"matrix": (4, 4) array}; children: (child,)
        "union" | "difference" | "intersection"; children: operands in order
    """

    kind: str
    params: dict[str, Any]
    children: tuple[Solid, ...] = ()
    span: Span | None = None


@dataclass(frozen=True, eq=False)
class Solid:
    """A triangle mesh, closed and consistently oriented when ``closed``.

    Attributes:
        vertices: (V, 3) float.
        triangles: (T, 3) int, counter-clockwise seen from outside.
        closed: True when watertight (every edge shared by exactly two triangles).
        node: how it was made (see :class:`Node`); the exact STEP back end replays it.
        name: part name written into files.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    closed: bool
    node: Node | None = None
    name: str = "part"
