"""Member access on the geometry values of :mod:`cgdsl.model` (``poly.points``...).

Registered with :func:`cgdsl.eval.registry.member`; a domain module may add more
members (or replace one of these) the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.errors import ParameterError
from cgdsl.eval.registry import Ctx, member
from cgdsl.model import ControlMesh, Polygon, Solid, Surface


def _faces(topology: Any) -> Any:
    """Faces as index lists; one reshape when all faces have the same degree."""
    offsets = np.asarray(topology.face_offsets)
    verts = np.asarray(topology.face_vertices, dtype=np.float64)
    sizes = np.diff(offsets)
    if len(sizes) and (sizes == sizes[0]).all():
        return verts.reshape(len(sizes), int(sizes[0]))
    return tuple(tuple(part.tolist()) for part in np.split(verts, offsets[1:-1]))


# Polygon -------------------------------------------------------------------------------
@member(Polygon, "points", property=True)
def polygon_points(ctx: Ctx, poly: Polygon) -> np.ndarray:
    """The control points, a list of 2D or 3D vectors."""
    return poly.points


@member(Polygon, "closed", property=True)
def polygon_closed(ctx: Ctx, poly: Polygon) -> bool:
    """True for a closed polygon."""
    return poly.closed


@member(Polygon, "dim", property=True)
def polygon_dim(ctx: Ctx, poly: Polygon) -> int:
    """2 or 3."""
    return poly.dim


@member(Polygon, "error_bound", property=True)
def polygon_error_bound(ctx: Ctx, poly: Polygon) -> float | None:
    """Bound on the distance to the limit curve, or undef."""
    return poly.error_bound


# ControlMesh ---------------------------------------------------------------------------
@member(ControlMesh, "vertices", property=True)
def mesh_vertices(ctx: Ctx, mesh: ControlMesh) -> np.ndarray:
    """The vertex positions."""
    return mesh.vertices


@member(ControlMesh, "faces", property=True)
def mesh_faces(ctx: Ctx, mesh: ControlMesh) -> tuple:
    """Faces as lists of vertex indices (counter-clockwise seen from outside)."""
    return _faces(mesh.topology)


@member(ControlMesh, "edges", property=True)
def mesh_edges(ctx: Ctx, mesh: ControlMesh) -> np.ndarray:
    """Edges as [lo, hi] vertex index pairs."""
    return mesh.topology.edges


@member(ControlMesh, "weights", property=True)
def mesh_weights(ctx: Ctx, mesh: ControlMesh) -> np.ndarray | None:
    """Rational weights, or undef when all are 1."""
    return mesh.weights


@member(ControlMesh, "closed", property=True)
def mesh_closed(ctx: Ctx, mesh: ControlMesh) -> bool:
    """True when every edge has two faces."""
    return bool(mesh.topology.is_closed)


@member(ControlMesh, "euler", property=True)
def mesh_euler(ctx: Ctx, mesh: ControlMesh) -> int:
    """Euler characteristic V - E + F."""
    return int(mesh.topology.euler_characteristic())


# Surface -------------------------------------------------------------------------------
@member(Surface, "cage", property=True)
def surface_cage(ctx: Ctx, surface: Surface) -> ControlMesh:
    """The control mesh that was subdivided."""
    return surface.cage


@member(Surface, "mesh", property=True)
def surface_mesh(ctx: Ctx, surface: Surface) -> ControlMesh:
    """The refined mesh."""
    return surface.mesh


@member(Surface, "scheme", property=True)
def surface_scheme(ctx: Ctx, surface: Surface) -> str:
    """The scheme name."""
    return surface.scheme


@member(Surface, "levels", property=True)
def surface_levels(ctx: Ctx, surface: Surface) -> int:
    """Refinement levels applied."""
    return surface.levels


@member(Surface, "vertices", property=True)
def surface_vertices(ctx: Ctx, surface: Surface) -> np.ndarray:
    """Vertices of the refined mesh."""
    return surface.mesh.vertices


@member(Surface, "faces", property=True)
def surface_faces(ctx: Ctx, surface: Surface) -> tuple:
    """Faces of the refined mesh."""
    return _faces(surface.mesh.topology)


@member(Surface, "limit_normals", property=True)
def surface_limit_normals(ctx: Ctx, surface: Surface) -> np.ndarray:
    """Unit limit normals at the vertices (Catmull-Clark with ``limit = true``): one per
    vertex of ``vertices``; zero where the limit has no tangent plane."""
    if surface.normals is None:
        raise ParameterError(
            f"limit_normals: this {surface.scheme} surface has none; they are computed by "
            "catmull_clark(..., limit = true) (the other schemes have no exact vertex limits)"
        )
    return surface.normals


# Solid ---------------------------------------------------------------------------------
@member(Solid, "vertices", property=True)
def solid_vertices(ctx: Ctx, solid: Solid) -> np.ndarray:
    """Triangle mesh vertices."""
    return solid.vertices


@member(Solid, "triangles", property=True)
def solid_triangles(ctx: Ctx, solid: Solid) -> np.ndarray:
    """Triangles as vertex index triples."""
    return solid.triangles


@member(Solid, "closed", property=True)
def solid_closed(ctx: Ctx, solid: Solid) -> bool:
    """True when watertight."""
    return solid.closed


@member(Solid, "name", property=True)
def solid_name(ctx: Ctx, solid: Solid) -> str:
    """The part name written into files."""
    return solid.name


@member(Solid, "bounds", property=True)
def solid_bounds(ctx: Ctx, solid: Solid) -> np.ndarray:
    """[[xmin, ymin, zmin], [xmax, ymax, zmax]]."""
    if len(solid.vertices) == 0:
        return np.zeros((2, 3))
    return np.stack([solid.vertices.min(axis=0), solid.vertices.max(axis=0)])


@member(Solid, "volume", property=True)
def solid_volume(ctx: Ctx, solid: Solid) -> float:
    """Enclosed volume (divergence theorem over the triangles)."""
    v = solid.vertices[solid.triangles]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)
