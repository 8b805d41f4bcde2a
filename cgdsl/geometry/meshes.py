"""Triangle-mesh helpers shared by the geometry adapters: building Solids, edge checks,
volumes, and turning the other geometry values (ControlMesh, Surface) into triangles.

Pure numpy; no I/O. Every function returns new arrays (inputs are never modified).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.errors import BudgetError, GeometryError, TopologyError
from cgdsl.model import ControlMesh, Node, Solid, Surface, frozen_array

__all__ = [
    "MAX_TRIANGLES",
    "check_triangle_budget",
    "make_solid",
    "edge_use_counts",
    "is_closed_oriented",
    "signed_volume",
    "surface_area",
    "polygon_faces_to_triangles",
    "as_triangles",
    "to_solid",
]

# A triangle costs ~100 bytes through the whole chain (positions, indices, manifold3d's
# halfedges, file buffers): 20 M triangles is ~2 GB, the most a build may ask for.
MAX_TRIANGLES = 20_000_000


def check_triangle_budget(n_triangles: int, what: str) -> None:
    """Refuse meshes that would exhaust memory, before allocating them."""
    if n_triangles > MAX_TRIANGLES:
        raise BudgetError(
            f"{what} would have {n_triangles:,} triangles, more than the budget of "
            f"{MAX_TRIANGLES:,}; lower the resolution (fn, fa, fs)"
        )


def edge_use_counts(triangles: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Directed-edge statistics of a triangle list.

    Returns:
        (undirected_counts, directed_duplicates): the number of triangles using each
        undirected edge (one entry per distinct edge), and the number of directed edges
        that occur more than once (0 for a consistently oriented mesh).
    """
    t = np.asarray(triangles, dtype=np.int64)
    a = t.ravel()
    b = t[:, [1, 2, 0]].ravel()
    directed = a * n_vertices + b
    undirected = np.minimum(a, b) * n_vertices + np.maximum(a, b)
    _, counts = np.unique(undirected, return_counts=True)
    ds = np.sort(directed)
    dup = int(np.count_nonzero(ds[1:] == ds[:-1]))
    return counts, np.asarray(dup)


def is_closed_oriented(triangles: np.ndarray, n_vertices: int) -> bool:
    """True when every edge has exactly two triangles running it in opposite directions."""
    if len(triangles) == 0:
        return False
    # Equivalent to "every undirected edge used twice, no directed edge twice" (see
    # edge_use_counts), with two integer sorts and no unique/counts pass: no edge is a
    # loop (a, a), no directed edge repeats, and the reversed edges are the same set.
    t = np.asarray(triangles, dtype=np.int64)
    a = t.ravel()
    b = np.empty_like(t)
    b[:, :2] = t[:, 1:]
    b[:, 2] = t[:, 0]
    b = b.ravel()
    if bool((a == b).any()):
        return False
    n = np.int64(n_vertices)
    directed = a * n
    directed += b
    directed.sort()
    if bool((directed[1:] == directed[:-1]).any()):
        return False
    reverse = b * n
    reverse += a
    reverse.sort()
    return bool(np.array_equal(directed, reverse))


def signed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Enclosed volume by the divergence theorem (positive for outward CCW triangles)."""
    p = np.asarray(vertices, dtype=np.float64)[np.asarray(triangles, dtype=np.int64)]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def surface_area(vertices: np.ndarray, triangles: np.ndarray) -> float:
    p = np.asarray(vertices, dtype=np.float64)[np.asarray(triangles, dtype=np.int64)]
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())


def make_solid(
    vertices: Any,
    triangles: Any,
    node: Node | None,
    *,
    closed: bool | None = None,
    name: str = "part",
) -> Solid:
    """A :class:`Solid` with read-only arrays; ``closed`` is computed when not given.

    Raises:
        GeometryError: non-finite coordinates or wrong array shapes.
        TopologyError: a triangle index out of range.
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise GeometryError(f"solid vertices must have shape (N, 3), got {v.shape}")
    if t.ndim != 2 or t.shape[1] != 3:
        raise GeometryError(f"solid triangles must have shape (T, 3), got {t.shape}")
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if len(bad):
        raise GeometryError(
            f"vertex {int(bad[0])} has a non-finite coordinate {v[bad[0]].tolist()}"
        )
    if len(t) and (t.min() < 0 or t.max() >= len(v)):
        i = int(np.flatnonzero((t < 0).any(axis=1) | (t >= len(v)).any(axis=1))[0])
        raise TopologyError(
            f"triangle {i} uses vertex index out of range 0..{len(v) - 1}: {t[i].tolist()}"
        )
    if closed is None:
        closed = is_closed_oriented(t, len(v))
    return Solid(
        vertices=frozen_array(v),
        triangles=frozen_array(t, np.int64),
        closed=bool(closed),
        node=node,
        name=name,
    )


def polygon_faces_to_triangles(
    face_offsets: np.ndarray, face_vertices: np.ndarray, positions: np.ndarray | None = None
) -> np.ndarray:
    """Fan-triangulate CSR polygon faces (vectorized): face (v0..vk) -> (v0, vi, vi+1).

    Fans are exact for the convex faces that subdivision produces; a non-convex n-gon from
    a file may fold, which only matters for display. With ``positions``, a face whose fan
    from v0 has a zero-area triangle (three collinear corners, e.g. a vertex on the
    midpoint of an edge) fans from the corner that maximises its smallest triangle
    instead, so flat n-gons with such corners give no sliver triangles in STL.
    """
    offsets = np.asarray(face_offsets, dtype=np.int64)
    fv = np.asarray(face_vertices, dtype=np.int64)
    sizes = np.diff(offsets)
    n_tri = sizes - 2
    first = np.repeat(offsets[:-1], n_tri)
    # Position of each triangle inside its face: 0..n_tri-1.
    local = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    tris = np.stack([fv[first], fv[first + local + 1], fv[first + local + 2]], axis=1)
    if positions is None or not (sizes > 3).any():
        return tris
    p = np.asarray(positions, dtype=np.float64)[:, :3]
    area = 0.5 * np.linalg.norm(
        np.cross(p[tris[:, 1]] - p[tris[:, 0]], p[tris[:, 2]] - p[tris[:, 0]]), axis=1
    )
    face_of = np.repeat(np.arange(len(sizes)), n_tri)
    total = np.bincount(face_of, weights=area, minlength=len(sizes))
    smallest = np.full(len(sizes), np.inf)
    np.minimum.at(smallest, face_of, area)
    bad = np.flatnonzero((sizes > 3) & (smallest <= 1e-9 * total))
    tri_start = np.cumsum(n_tri) - n_tri
    for n in np.unique(sizes[bad]):  # one vectorized pass per face degree
        faces = bad[sizes[bad] == n]
        ring = fv[offsets[faces][:, None] + np.arange(n)]  # (m, n) corners
        # Fan from corner r: triangles (r, r+i, r+i+1), i = 1..n-2.
        r = np.arange(n)[:, None]
        i = np.arange(1, n - 1)[None, :]
        a, b, c = ring[:, np.zeros_like(i) + r], ring[:, (r + i) % n], ring[:, (r + i + 1) % n]
        ar = np.linalg.norm(np.cross(p[b] - p[a], p[c] - p[a]), axis=-1)  # (m, n, n-2)
        best = np.argmax(ar.min(axis=2), axis=1)
        rows = tri_start[faces][:, None] + np.arange(n - 2)
        sel = np.arange(len(faces))
        tris[rows] = np.stack([a[sel, best], b[sel, best], c[sel, best]], axis=-1)
    return tris


def as_triangles(value: Any) -> tuple[np.ndarray, np.ndarray, str]:
    """(vertices, triangles, name) of a Solid, Surface (its refined mesh) or ControlMesh.

    Raises:
        GeometryError: for values that are not 3D geometry.
    """
    if isinstance(value, Solid):
        return value.vertices, value.triangles, value.name
    if isinstance(value, Surface):
        value = value.mesh
        name = "surface"
    else:
        name = "mesh"
    if isinstance(value, ControlMesh):
        topo = value.topology
        tris = polygon_faces_to_triangles(topo.face_offsets, topo.face_vertices, value.vertices)
        return value.vertices, tris, name
    raise GeometryError(f"expected a solid, surface or mesh, got {type(value).__name__}")


def to_solid(value: Any, span: Any = None) -> Solid:
    """The Solid of a Solid (itself), a closed Surface (its refined mesh, with
    ``Node("surface")`` so the exact STEP back end replays the surface) or a closed
    ControlMesh (its faces, fan-triangulated).

    Raises:
        GeometryError: the value is not 3D geometry, or it is open.
    """
    if isinstance(value, Solid):
        return value
    if not isinstance(value, (Surface, ControlMesh)):
        raise GeometryError(f"expected a solid, surface or mesh, got {type(value).__name__}")
    v, t, name = as_triangles(value)
    if not is_closed_oriented(t, len(v)):
        raise GeometryError(f"the {name} is open: only a closed {name} makes a solid")
    if isinstance(value, Surface):
        node = Node("surface", {"surface": value}, span=span)
    else:
        node = Node("mesh", {}, span=span)
    return make_solid(v, t, node, closed=True, name=name)


def merge_coplanar_triangles(
    vertices: np.ndarray, triangles: np.ndarray, angle_tol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray]:
    """Faces of a triangle mesh with coplanar neighbour pairs that form a convex quad
    merged back into quads (a primitive's or polyhedron's triangles as a subdivision
    cage: a cube's 12 triangles give its 6 quads). Returns CSR (offsets, face_vertices).

    Pairs are matched in rounds (vectorized): every triangle proposes its mergeable edge
    with the longest shared side, and an edge is merged when both of its triangles
    propose it; merged triangles drop out until no proposal is mutual.
    """
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    P = np.asarray(vertices, dtype=np.float64)
    T = np.asarray(triangles, dtype=np.int64)
    t = topology_from_faces(np.arange(0, 3 * len(T) + 1, 3), T.ravel(), n_vertices=len(P))
    a, b = t.edge_corners[:, 0], t.edge_corners[:, 1]
    inner = np.flatnonzero(b >= 0)
    a, b = a[inner], b[inner]
    fa, fb = t.corner_face[a], t.corner_face[b]
    fv, prv = t.face_vertices, t.corner_prev
    u, v = fv[a], fv[t.corner_next[a]]
    x, y = fv[prv[a]], fv[prv[b]]
    quad = np.stack([u, y, v, x], axis=1)  # boundary of the two triangles, CCW
    q = P[quad]
    nrm = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    coplanar = np.einsum("ij,ij->i", nrm[fa], nrm[fb]) >= 1.0 - angle_tol
    e = np.roll(q, -1, axis=1) - q
    turn = np.einsum("ikj,ij->ik", np.cross(e, np.roll(e, -1, axis=1)), nrm[fa])
    scale = np.einsum("ikj,ikj->ik", e, e).max(axis=1)
    convex = (turn > 1e-9 * scale[:, None]).all(axis=1)
    ok = np.flatnonzero(coplanar & convex)
    score = np.linalg.norm(P[u] - P[v], axis=1)
    used = np.zeros(len(T), dtype=bool)
    merged: list[np.ndarray] = []
    while len(ok):
        ok = ok[~used[fa[ok]] & ~used[fb[ok]]]
        if len(ok) == 0:
            break
        # Each triangle's best candidate: the candidate edge with the largest score
        # (ties by edge index, so the result is deterministic).
        order = ok[np.lexsort((ok, -score[ok]))]
        best = np.full(len(T), -1, dtype=np.int64)
        tri = np.stack([fa[order], fb[order]], axis=1).ravel()  # best candidates first
        cand = np.repeat(order, 2)
        first = np.unique(tri, return_index=True)
        best[first[0]] = cand[first[1]]
        mutual = ok[(best[fa[ok]] == ok) & (best[fb[ok]] == ok)]
        if len(mutual) == 0:
            break
        merged.append(mutual)
        used[fa[mutual]] = True
        used[fb[mutual]] = True
    m = np.concatenate(merged) if merged else np.zeros(0, dtype=np.int64)
    keep = np.flatnonzero(~used)
    # Faces in the order of their first triangle, so the output does not depend on rounds.
    first_tri = np.concatenate([np.minimum(fa[m], fb[m]), keep])
    faces_q = quad[m]
    order = np.argsort(first_tri, kind="stable")
    is_quad = order < len(m)
    sizes = np.where(is_quad, 4, 3)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    out = np.empty(int(offsets[-1]), dtype=np.int64)
    qpos = offsets[:-1][is_quad]
    out[qpos[:, None] + np.arange(4)] = faces_q[order[is_quad]]
    tpos = offsets[:-1][~is_quad]
    out[tpos[:, None] + np.arange(3)] = T[keep[order[~is_quad] - len(m)]]
    return offsets, out
