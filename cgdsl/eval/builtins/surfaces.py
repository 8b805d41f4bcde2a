"""Language builtins of the subdivision area: cages, tags, Catmull-Clark, Doo-Sabin.

Script functions::

    box_cage(size=[x, y, z], divisions=[a, b, c], center=true)  -> a closed quad cage
    grid_cage(points)                   -> an open quad cage from rows of 3D points
    cage(points, faces)                 -> a cage from vertices and faces (any degree)
    crease(cage, edges, sharpness=INF)  -> the cage with crease tags ([i, j] pairs)
    corner(cage, vertices, sharpness=INF)
    select_edges(cage, where)           -> [[i, j], ...] where where(p, q) is true
    select_vertices(cage, where)        -> [i, ...] where where(p) is true
    boundary_edges(cage)                -> the cage's boundary edges as [i, j] pairs
    map_vertices(cage, fn)              -> the cage with every vertex p moved to fn(p)
    catmull_clark(cage, levels=3, boundary="edge-only", limit=false, tol=undef)
    doo_sabin(cage, levels=3, tol=undef)
    subdivide(cage, scheme="catmull-clark", levels=3, ...options)

Members: ``cage.crease(edges, sharpness)``, ``cage.corner(vertices, sharpness)``,
``cage.n_vertices``, ``cage.n_faces``, ``cage.vertices``, ``surface.mesh``,
``surface.levels``. Sharpness follows OpenSubdiv: an edge of sharpness s stays sharp for
s levels (fractional values blend), values >= 10 and INF are infinitely sharp.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from cgdsl.eval import surfaces as registry_surfaces
from cgdsl.eval.registry import Ctx, Function, builtin, member
from cgdsl.eval.values import is_number, is_whole, show
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Solid, Surface, frozen_array

#: Refuse cages with more faces than this (they are control meshes, not outputs).
MAX_CAGE_FACES = 2_000_000


def _int_list(ctx: Ctx, value: Any, name: str) -> np.ndarray:
    if not isinstance(value, tuple):
        raise ctx.error(f"`{name}` must be a list of vertex indices", arg=name)
    out = []
    for i, v in enumerate(value):
        if not is_whole(v):
            raise ctx.error(f"`{name}`: item {i} must be a whole number, got {show(v, 60)}",
                            arg=name)
        out.append(int(v))
    return np.asarray(out, dtype=np.int64)


def _pairs(ctx: Ctx, value: Any, name: str) -> np.ndarray:
    if not isinstance(value, tuple):
        raise ctx.error(f"`{name}` must be a list of [i, j] vertex pairs", arg=name)
    if len(value) == 2 and all(is_number(v) for v in value):
        value = (value,)  # a single pair
    out = []
    for k, p in enumerate(value):
        if not (isinstance(p, tuple) and len(p) == 2 and all(is_number(v) for v in p)):
            raise ctx.error(f"`{name}`: item {k} must be a pair [i, j], got {show(p, 60)}",
                            arg=name)
        if not all(is_whole(v) for v in p):
            raise ctx.error(f"`{name}`: item {k} must hold whole numbers, got {show(p, 60)}",
                            arg=name)
        out.append((int(p[0]), int(p[1])))
    return np.asarray(out, dtype=np.int64).reshape(-1, 2)


def _sharpness(ctx: Ctx, s: float | None, name: str = "sharpness") -> float:
    if s is None:
        return math.inf
    if math.isnan(s) or s < 0:
        raise ctx.error(f"`{name}` must be >= 0 (INF for sharp), got {s}", arg=name)
    return float(s)


def add_creases(cage: ControlMesh, pairs: np.ndarray, sharpness: float) -> ControlMesh:
    """A copy of ``cage`` with the edges ``pairs`` tagged (checked to exist)."""
    t = cage.topology
    ids = t.edge_index(pairs)
    bad = np.flatnonzero(ids < 0)
    if len(bad):
        i, j = (int(v) for v in pairs[bad[0]])
        from cgdsl.errors import ParameterError

        raise ParameterError(
            f"crease [{i}, {j}]: there is no edge between vertices {i} and {j} in this cage"
        )
    edges = np.concatenate([np.asarray(cage.crease_edges).reshape(-1, 2), t.edges[ids]])
    sharp = np.concatenate([cage.crease_sharpness, np.full(len(ids), sharpness)])
    return dataclasses.replace(
        cage, crease_edges=frozen_array(edges, np.int64), crease_sharpness=frozen_array(sharp)
    )


def add_corners(cage: ControlMesh, vertices: np.ndarray, sharpness: float) -> ControlMesh:
    """A copy of ``cage`` with corner tags on ``vertices`` (checked to exist)."""
    n = cage.topology.n_vertices
    bad = np.flatnonzero((vertices < 0) | (vertices >= n))
    if len(bad):
        from cgdsl.errors import ParameterError

        raise ParameterError(f"corner {int(vertices[bad[0]])}: no such vertex (the cage has {n})")
    cv = np.concatenate([cage.corner_vertices, vertices])
    cs = np.concatenate([cage.corner_sharpness, np.full(len(vertices), sharpness)])
    return dataclasses.replace(
        cage, corner_vertices=frozen_array(cv, np.int64), corner_sharpness=frozen_array(cs)
    )


# --------------------------------------------------------------------------------------
# Cages


def box_cage_mesh(
    size: tuple[float, float, float], divisions: tuple[int, int, int], center: bool = True
) -> ControlMesh:
    """A closed quad cage on the surface of a box, ``divisions`` quads along each axis.

    Faces are counter-clockwise seen from outside.
    """
    n = np.asarray(divisions, dtype=np.int64)
    s = np.asarray(size, dtype=np.float64)
    grid = np.stack(np.meshgrid(*(np.arange(k + 1) for k in n), indexing="ij"), axis=-1)
    on_surface = ((grid == 0) | (grid == n)).any(axis=-1)
    index = np.full(tuple(n + 1), -1, dtype=np.int64)
    index[on_surface] = np.arange(int(on_surface.sum()))
    lattice = grid[on_surface].astype(np.float64)
    verts = lattice / n * s - (s / 2 if center else 0.0)
    faces = []
    # (axis, u, v): u x v = +axis; the low side swaps u and v to face outward.
    for axis, u, v in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        for side in (0, int(n[axis])):
            a, b = (u, v) if side else (v, u)
            ia, ib = np.meshgrid(np.arange(n[a]), np.arange(n[b]), indexing="ij")
            ia, ib = ia.ravel(), ib.ravel()
            quad = []
            for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                idx = np.zeros((len(ia), 3), dtype=np.int64)
                idx[:, axis] = side
                idx[:, a] = ia + da
                idx[:, b] = ib + db
                quad.append(index[idx[:, 0], idx[:, 1], idx[:, 2]])
            faces.append(np.stack(quad, axis=1))
    fv = np.concatenate(faces).ravel()
    offsets = np.arange(0, len(fv) + 1, 4, dtype=np.int64)
    topo = topology_from_faces(offsets, fv, n_vertices=len(verts))
    return ControlMesh(vertices=frozen_array(verts), topology=topo)


@builtin("box_cage")
def box_cage(
    ctx: Ctx, size: list = (1.0, 1.0, 1.0), divisions: list = (1, 1, 1), center: bool = True
) -> ControlMesh:
    """A closed quad control polyhedron on a box of ``size``, ``divisions`` quads per axis."""
    if is_number(size):
        size = (size, size, size)
    if is_number(divisions):
        divisions = (divisions, divisions, divisions)
    if len(size) != 3 or not all(is_number(v) and v > 0 and math.isfinite(v) for v in size):
        raise ctx.error(f"`size` must be three positive numbers, got {show(size, 60)}", arg="size")
    if len(divisions) != 3 or not all(
        is_number(v) and math.isfinite(v) and float(v) == int(v) and v >= 1 for v in divisions
    ):
        raise ctx.error(
            f"`divisions` must be three whole numbers >= 1, got {show(divisions, 60)}",
            arg="divisions"
        )
    d = tuple(int(v) for v in divisions)
    n_faces = 2 * (d[0] * d[1] + d[1] * d[2] + d[0] * d[2])
    if n_faces > MAX_CAGE_FACES:
        from cgdsl.errors import BudgetError

        raise BudgetError(f"box_cage: {n_faces:,} faces is over the cage budget {MAX_CAGE_FACES:,}")
    return box_cage_mesh(tuple(float(v) for v in size), d, center)


@builtin("grid_cage")
def grid_cage(ctx: Ctx, points: list) -> ControlMesh:
    """An open quad cage from a rectangular net: a list of rows of 3D points."""
    if not isinstance(points, tuple) or len(points) < 2:
        raise ctx.error("`points` must be a list of at least 2 rows of 3D points", arg="points")
    rows = [ctx.points(r, "points", dims=3) for r in points]
    m = len(rows[0])
    if m < 2 or any(len(r) != m for r in rows):
        raise ctx.error(
            f"`points`: every row needs the same number (>= 2) of points; row lengths "
            f"{[len(r) for r in rows]}",
            arg="points",
        )
    P = np.concatenate(rows)
    nr = len(rows)
    i, j = np.meshgrid(np.arange(nr - 1), np.arange(m - 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    quads = np.stack([i * m + j, i * m + j + 1, (i + 1) * m + j + 1, (i + 1) * m + j], axis=1)
    topo = topology_from_faces(
        np.arange(0, quads.size + 1, 4, dtype=np.int64), quads.ravel(), n_vertices=len(P)
    )
    return ControlMesh(vertices=frozen_array(P), topology=topo)


@builtin("cage")
def cage_from_faces(ctx: Ctx, points: list | Solid, faces: list | None = None) -> ControlMesh:
    """A control mesh from vertices and faces (lists of vertex indices, any degree, CCW),
    or from a solid (`cage(cube(2))`, `cage(polyhedron(...))`): its triangles, with
    coplanar pairs that form a convex quad merged back into quads."""
    if isinstance(points, Solid):
        if faces is not None:
            raise ctx.error("give `faces` only with a list of points, not with a solid",
                            arg="faces")
        from cgdsl.geometry.meshes import merge_coplanar_triangles

        offsets, fv = merge_coplanar_triangles(points.vertices, points.triangles)
        topo = topology_from_faces(offsets, fv, n_vertices=len(points.vertices))
        return ControlMesh(vertices=frozen_array(points.vertices), topology=topo)
    if faces is None:
        raise ctx.error("`faces` is needed with a list of points", arg="faces")
    P = ctx.points(points, "points", dims=3)
    if not isinstance(faces, tuple) or not faces:
        raise ctx.error("`faces` must be a non-empty list of index lists", arg="faces")
    if len(faces) > MAX_CAGE_FACES:
        from cgdsl.errors import BudgetError

        raise BudgetError(f"cage: {len(faces):,} faces is over the cage budget")
    flist = []
    for k, f in enumerate(faces):
        if not isinstance(f, tuple) or not all(is_whole(v) for v in f):
            raise ctx.error(f"`faces`: face {k} must be a list of whole numbers", arg="faces")
        flist.append([int(v) for v in f])
    topo = topology_from_faces(faces=flist, n_vertices=len(P))
    return ControlMesh(vertices=frozen_array(P), topology=topo)


# --------------------------------------------------------------------------------------
# Tags and selection


@builtin("crease")
def crease(ctx: Ctx, cage: ControlMesh, edges: list, sharpness: float | None = None) -> ControlMesh:
    """Tag edges ([i, j] pairs) as creases; sharpness INF (default) is sharp for good."""
    return add_creases(cage, _pairs(ctx, edges, "edges"), _sharpness(ctx, sharpness))


@builtin("corner")
def corner(
    ctx: Ctx, cage: ControlMesh, vertices: list, sharpness: float | None = None
) -> ControlMesh:
    """Tag vertices as corners (interpolated by Catmull-Clark while sharp)."""
    if is_number(vertices):
        vertices = (vertices,)
    return add_corners(cage, _int_list(ctx, vertices, "vertices"), _sharpness(ctx, sharpness))


@member(ControlMesh, "crease")
def _cage_crease(
    ctx: Ctx, cage: ControlMesh, edges: list, sharpness: float | None = None
) -> ControlMesh:
    return crease(ctx, cage, edges, sharpness)


@member(ControlMesh, "corner")
def _cage_corner(
    ctx: Ctx, cage: ControlMesh, vertices: list, sharpness: float | None = None
) -> ControlMesh:
    return corner(ctx, cage, vertices, sharpness)


@member(ControlMesh, "n_vertices", property=True)
def _cage_nv(ctx: Ctx, cage: ControlMesh) -> int:
    return cage.topology.n_vertices


@member(ControlMesh, "n_faces", property=True)
def _cage_nf(ctx: Ctx, cage: ControlMesh) -> int:
    return cage.topology.n_faces


@member(ControlMesh, "vertices", property=True)
def _cage_vertices(ctx: Ctx, cage: ControlMesh) -> Any:
    return np.asarray(cage.vertices)


@member(Surface, "mesh", property=True)
def _surface_mesh(ctx: Ctx, surface: Surface) -> ControlMesh:
    return surface.mesh


@member(Surface, "levels", property=True)
def _surface_levels(ctx: Ctx, surface: Surface) -> int:
    return surface.levels


@builtin("select_edges")
def select_edges(ctx: Ctx, cage: ControlMesh, where: Function) -> tuple:
    """The edges [i, j] of ``cage`` for which ``where(p_i, p_j)`` is true."""
    x = np.asarray(cage.vertices)
    out = []
    # A script callback per edge: cages are small; this is not a refinement hot path.
    for i, j in cage.topology.edges.tolist():
        r = ctx.call(where, tuple(x[i].tolist()), tuple(x[j].tolist()))
        if not isinstance(r, bool):
            raise ctx.error(f"`where` must return true or false, got {show(r, 60)}", arg="where")
        if r:
            out.append((float(i), float(j)))
    return tuple(out)


@builtin("select_vertices")
def select_vertices(ctx: Ctx, cage: ControlMesh, where: Function) -> tuple:
    """The vertex indices of ``cage`` for which ``where(p)`` is true."""
    out = []
    for i, p in enumerate(np.asarray(cage.vertices).tolist()):
        r = ctx.call(where, tuple(p))
        if not isinstance(r, bool):
            raise ctx.error(f"`where` must return true or false, got {show(r, 60)}", arg="where")
        if r:
            out.append(float(i))
    return tuple(out)


@builtin("boundary_edges")
def boundary_edges(ctx: Ctx, cage: ControlMesh) -> tuple:
    """The boundary edges of ``cage`` as [i, j] pairs (empty for a closed cage)."""
    t = cage.topology
    return tuple((float(i), float(j)) for i, j in t.edges[t.edge_is_boundary].tolist())


@builtin("map_vertices")
def map_vertices(ctx: Ctx, cage: ControlMesh, fn: Function) -> ControlMesh:
    """The cage with every vertex p replaced by ``fn(p)`` (same topology and tags)."""
    pts = []
    # One script call per cage vertex: cages are small (this is modelling, not refinement).
    for i, p in enumerate(np.asarray(cage.vertices).tolist()):
        q = ctx.call(fn, tuple(p))
        if not (isinstance(q, tuple) and len(q) == 3 and all(is_number(c) for c in q)):
            raise ctx.error(f"`fn` must return a 3D point; for vertex {i} it gave {show(q, 60)}",
                            arg="fn")
        if not all(math.isfinite(c) for c in q):
            raise ctx.error(f"`fn` gave a non-finite point for vertex {i}: {show(q, 60)}", arg="fn")
        pts.append(q)
    return dataclasses.replace(cage, vertices=frozen_array(np.asarray(pts, dtype=np.float64)))


# --------------------------------------------------------------------------------------
# Schemes


@builtin("catmull_clark")
def catmull_clark(
    ctx: Ctx,
    cage: ControlMesh,
    levels: int = 3,
    boundary: str = "edge-only",
    limit: bool = False,
    tol: float | None = None,
) -> Surface:
    """Catmull-Clark subdivision (OpenSubdiv semantics for creases, corners, boundaries).

    ``tol`` refines until every vertex is within tol of its limit point (levels is then
    the minimum); ``limit=true`` moves the output vertices onto the limit surface.
    """
    return registry_surfaces.subdivide(
        cage, "catmull-clark", levels, boundary=boundary, limit=limit, tol=tol
    )


@builtin("doo_sabin")
def doo_sabin(ctx: Ctx, cage: ControlMesh, levels: int = 3, tol: float | None = None) -> Surface:
    """Doo-Sabin subdivision (18.6.17); boundaries become Chaikin curves.

    ``tol`` refines on (levels is then the minimum) until a bound on every vertex's
    distance to the limit surface, from the face centroids (limit points), is <= tol.
    """
    return registry_surfaces.subdivide(cage, "doo-sabin", levels, tol=tol)


@builtin("subdivide")
def subdivide(
    ctx: Ctx, cage: ControlMesh, scheme: str = "catmull-clark", levels: int = 3, **options: Any
) -> Surface:
    """Any registered scheme by name, e.g. ``subdivide(c, "doo-sabin", levels=2)``."""
    return registry_surfaces.subdivide(cage, scheme, levels, **options)
