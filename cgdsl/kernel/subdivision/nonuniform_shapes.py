"""Exact rational control meshes for the non-uniform schemes: NURBS torus and sphere.

A rational circle needs repeated knots: the quadratic one (NU Doo-Sabin) puts a zero
interval on each of its 4 on-circle points (the other 4, the square's corners with weight
sqrt(2)/2, get 1); the cubic one (NU Catmull-Clark) is its degree elevation, each quarter
a rational cubic Bezier (weights 1, (1 + sqrt 2)/3, (1 + sqrt 2)/3, 1) joined by triple
knots, i.e. edge intervals 0, 1, 0 per quarter. Tensor products of these with the
revolution circle are an exact torus; with a semicircle (pole rows of coincident vertices,
open mesh boundaries) an exact sphere. Subdivided rationally (homogeneous coordinates) by
the non-uniform schemes their limit surfaces are the exact shapes.

Pure numpy; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from cgdsl.errors import ParameterError
from cgdsl.kernel.subdivision.topology import Topology, topology_from_faces

__all__ = [
    "RationalCage",
    "rational_circle",
    "nurbs_torus_cage",
    "nurbs_sphere_cage",
    "weld_zero_edges",
]

_S2 = np.sqrt(0.5)


@dataclass(frozen=True, eq=False)
class RationalCage:
    """A rational control mesh with its knot intervals.

    Attributes:
        points: (V, 3) Cartesian control points.
        weights: (V,) rational weights > 0.
        topology: the quad mesh.
        intervals: (E,) edge intervals (scheme "nu-catmull-clark") or (E, 2) slot
            intervals (scheme "nu-doo-sabin"), see :mod:`cgdsl.kernel.subdivision.nonuniform`.
        scheme: the scheme the intervals are for.
    """

    points: np.ndarray
    weights: np.ndarray
    topology: Topology
    intervals: np.ndarray
    scheme: str


def _quadratic_arc(quarters: int, closed: bool):
    """Quadratic rational arc from angle -90 deg (open) or 0 deg (closed), CCW."""
    start = 0.0 if closed else -np.pi / 2
    pts, w, d = [], [], []
    for q in range(quarters):
        a0 = start + q * np.pi / 2
        a1 = a0 + np.pi / 2
        p0 = np.array([np.cos(a0), np.sin(a0)])
        p2 = np.array([np.cos(a1), np.sin(a1)])
        pts += [p0, p0 + p2]  # corner of the square: tangents meet at p0 + p2
        w += [1.0, _S2]
        d += [0.0, 1.0]
    if not closed:
        a = start + quarters * np.pi / 2
        pts.append(np.array([np.cos(a), np.sin(a)]))
        w.append(1.0)
        d.append(0.0)
    return np.array(pts), np.array(w), np.array(d)


def rational_circle(degree: int, quarters: int = 4, closed: bool = True):
    """Control points (k, 2), weights (k,) and intervals of a rational unit circle/arc.

    degree 2: intervals per vertex (k,); degree 3: per edge (k,) for closed (edge i joins
    point i and i + 1 cyclically) or (k - 1,) for an open arc.
    """
    P, w, dq = _quadratic_arc(quarters, closed)
    if degree == 2:
        return P, w, dq
    if degree != 3:
        raise ParameterError(f"rational circle: degree must be 2 or 3, got {degree}")
    pts, ws, d = [], [], []
    k = len(P)
    for q in range(quarters):
        h0 = np.append(P[2 * q] * w[2 * q], w[2 * q])
        h1 = np.append(P[(2 * q + 1) % k] * w[(2 * q + 1) % k], w[(2 * q + 1) % k])
        h2 = np.append(P[(2 * q + 2) % k] * w[(2 * q + 2) % k], w[(2 * q + 2) % k])
        # Degree elevation of a quadratic Bezier in homogeneous coordinates.
        for h in (h0, (h0 + 2 * h1) / 3, (2 * h1 + h2) / 3):
            pts.append(h[:2] / h[2])
            ws.append(h[2])
        d += [0.0, 1.0, 0.0]
    if not closed:
        a = P[-1]
        pts.append(a)
        ws.append(1.0)
    return np.array(pts), np.array(ws), np.array(d)


def _grid(n_rows: int, n_cols: int, rows_periodic: bool) -> Topology:
    """Quads over rows j (periodic or not) and periodic columns k; vertex j * n_cols + k.

    Oriented so that, with rows running up the profile and columns round the axis
    counter-clockwise, normals point away from the axis / outwards.
    """
    jr = n_rows if rows_periodic else n_rows - 1
    faces = [
        [
            j * n_cols + k,
            j * n_cols + (k + 1) % n_cols,
            ((j + 1) % n_rows) * n_cols + (k + 1) % n_cols,
            ((j + 1) % n_rows) * n_cols + k,
        ]
        for j in range(jr)
        for k in range(n_cols)
    ]
    return topology_from_faces(faces=faces)


def nurbs_torus_cage(R: float, r: float, scheme: str = "nu-catmull-clark") -> RationalCage:
    """Exact torus about the z axis: major radius R, tube radius r (0 < r < R)."""
    if not (np.isfinite(R) and np.isfinite(r) and 0 < r < R):
        raise ParameterError(f"torus needs 0 < r < R, got R={R}, r={r}")
    degree = _degree(scheme)
    tube, wt, dt = rational_circle(degree)  # rows j: around the tube
    profile = np.stack([R + r * tube[:, 0], r * tube[:, 1]], axis=1)
    return _revolved_cage(profile, wt, dt, degree, True, scheme)


def nurbs_sphere_cage(R: float, scheme: str = "nu-catmull-clark") -> RationalCage:
    """Exact sphere of radius R about the origin; the poles are rows of coincident
    vertices (the mesh is an open cylinder whose two boundary loops sit at the poles)."""
    if not (np.isfinite(R) and R > 0):
        raise ParameterError(f"sphere needs R > 0, got {R}")
    degree = _degree(scheme)
    prof, wp, dp = rational_circle(degree, quarters=2, closed=False)  # south -> north
    profile = R * prof
    profile[np.abs(profile[:, 0]) < 1e-15, 0] = 0.0  # the poles sit exactly on the axis
    return _revolved_cage(profile, wp, dp, degree, False, scheme)


def _revolved_cage(
    profile: np.ndarray,
    weights: np.ndarray,
    intervals: np.ndarray,
    degree: int,
    rows_periodic: bool,
    scheme: str,
) -> RationalCage:
    """The cage of a rational profile (x, z) rows, with its weights and knot intervals,
    swept round the z axis by an exact rational circle (columns)."""
    ring, wr, dr = rational_circle(degree)  # columns k: around the axis
    x, z = profile[:, 0], profile[:, 1]
    P = np.stack(
        [x[:, None] * ring[None, :, 0], x[:, None] * ring[None, :, 1], np.repeat(z[:, None],
                                                                               len(ring), 1)],
        axis=-1,
    ).reshape(-1, 3)
    W = (weights[:, None] * wr[None, :]).ravel()
    topo = _grid(len(profile), len(ring), rows_periodic)
    d = _cyclic_intervals(topo, len(ring), intervals, dr, degree, rows_periodic=rows_periodic)
    return RationalCage(P, W, topo, d, scheme)


def _degree(scheme: str) -> int:
    if scheme == "nu-catmull-clark":
        return 3
    if scheme == "nu-doo-sabin":
        return 2
    raise ParameterError(f"scheme must be nu-catmull-clark or nu-doo-sabin, got {scheme!r}")


def _cyclic_intervals(topo: Topology, n_cols: int, d_rows: np.ndarray, d_cols: np.ndarray,
                      degree: int, rows_periodic: bool) -> np.ndarray:
    n_rows = topo.n_vertices // n_cols
    e = topo.edges
    j0, k0 = e[:, 0] // n_cols, e[:, 0] % n_cols
    j1, k1 = e[:, 1] // n_cols, e[:, 1] % n_cols
    along_row = j0 == j1
    if degree == 2:
        s0 = np.where(along_row, d_cols[k0], d_rows[j0])
        s1 = np.where(along_row, d_cols[k1], d_rows[j1])
        return np.stack([s0, s1], axis=1)
    first_k = np.where((k0 + 1) % n_cols == k1, k0, k1)
    if rows_periodic:
        first_j = np.where((j0 + 1) % n_rows == j1, j0, j1)
    else:
        first_j = np.minimum(j0, j1)
    return np.where(along_row, d_cols[first_k], d_rows[np.minimum(first_j, len(d_rows) - 1)])


def weld_zero_edges(
    points: np.ndarray,
    topology: Topology,
    weights: np.ndarray | None = None,
    rel_tol: float = 1e-9,
) -> tuple[np.ndarray, Topology, np.ndarray | None, bool]:
    """Merge the vertices joined by edges of zero length; drop the faces that vanish.

    Zero knot intervals make coincident control points (a repeated knot is a repeated
    point after refinement) and the sphere cage's poles are boundary loops of coincident
    vertices: their faces have no area. Merging each group of vertices connected by
    zero-length edges (not vertices that merely touch elsewhere) removes them: faces drop
    repeated corners (a pole quad becomes a triangle), faces left with < 3 corners go.
    If the result would not be a valid manifold mesh the input is returned unchanged.

    Returns:
        (points, topology, weights, changed).
    """
    from cgdsl.errors import TopologyError

    t = topology
    P = np.asarray(points, dtype=np.float64)
    scale = float(np.ptp(P, axis=0).max()) if len(P) else 1.0
    e = t.edges
    short = np.linalg.norm(P[e[:, 0]] - P[e[:, 1]], axis=1) <= rel_tol * (scale or 1.0)
    if not short.any():
        return P, t, weights, False
    V = t.n_vertices
    g = sp.coo_matrix((np.ones(int(short.sum())), (e[short, 0], e[short, 1])), shape=(V, V))
    _, comp = connected_components(g, directed=False)
    rep = np.full(comp.max() + 1, V, dtype=np.int64)
    np.minimum.at(rep, comp, np.arange(V, dtype=np.int64))  # smallest vertex of each group
    fv = rep[comp[t.face_vertices]]
    keep = fv != fv[t.corner_next]
    sizes = np.bincount(t.corner_face[keep], minlength=t.n_faces)
    good = sizes >= 3
    keep &= good[t.corner_face]
    used = np.zeros(V, dtype=bool)
    used[fv[keep]] = True
    new_id = np.cumsum(used) - 1
    offsets = np.concatenate([[0], np.cumsum(sizes[good])]).astype(np.int64)
    try:
        topo = topology_from_faces(offsets, new_id[fv[keep]], n_vertices=int(used.sum()))
    except TopologyError:
        return P, t, weights, False
    w = None if weights is None else np.asarray(weights)[used]
    return P[used], topo, w, True
