"""Doo-Sabin subdivision as a weight rule (seed (18.6.17)/(18.6.18)), with a boundary rule.

Topology: :func:`cgdsl.kernel.subdivision.dual_split.dual_split` (one fine vertex per corner).

Interior rule, corner i of a face P_1..P_n (18.6.17)/(18.6.18)::

    Q_i = sum_j w_ij P_j,   w_ii = (n + 5) / (4 n),
                            w_ij = (3 + 2 cos(2 pi (i - j) / n)) / (4 n)   (i != j)

On a regular quad grid this is midpoint knot insertion of the biquadratic B-spline
(tested against scipy's B-spline evaluation). Each column of w sums to 1, so the centroid
of a face never moves: the centroid of every face of every level lies on the limit
surface (:func:`doo_sabin_limit_points`).

Boundary rule (documented choice): a corner whose outgoing edge v -> w is a boundary
edge becomes ``3/4 v + 1/4 w``; one whose incoming edge u -> v is a boundary edge
``3/4 v + 1/4 u``; one with both edges on the boundary (a vertex of a single face, a
"corner") stays at v. Every other corner uses the interior rule. The fine boundary
polygon is then exactly one Chaikin step of the coarse boundary polygon (two points per
boundary edge, at 1/4 and 3/4), independent of the interior, except next to a corner
vertex, whose two neighbouring cuts are replaced by the corner itself. So a closed
boundary loop without corners converges to the closed uniform quadratic B-spline
(Chaikin) curve of the loop, and a run between corners to the Chaikin curve of the run
with its corner end points interpolated (tested: tests/kernel/subdivision/test_doo_sabin.py).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sp

from cgdsl.errors import BudgetError, ParameterError
from cgdsl.kernel.subdivision.dual_split import dual_split
from cgdsl.kernel.subdivision.refine import (
    DUAL_SIZE,
    MAX_MATRIX_ENTRIES,
    RefineResult,
    Tags,
    register_rule,
)
from cgdsl.kernel.subdivision.topology import Topology

__all__ = ["doo_sabin_step", "doo_sabin_weights", "doo_sabin_limit_points"]


def doo_sabin_weights(n: int) -> np.ndarray:
    """The (n, n) weight matrix w_ij of (18.6.18) for a face of degree n."""
    d = np.subtract.outer(np.arange(n), np.arange(n))
    w = (3.0 + 2.0 * np.cos(2.0 * np.pi * d / n)) / (4.0 * n)
    np.fill_diagonal(w, (n + 5.0) / (4.0 * n))
    return w


def doo_sabin_step(topology: Topology, tags: Tags, options: dict[str, Any]) -> RefineResult:
    """One Doo-Sabin step: fine topology (:func:`dual_split`), S (H x V) and fine tags.

    Sharpness tags are not part of Doo-Sabin: giving creases is an error (use
    Catmull-Clark or the non-uniform schemes' zero knot intervals for creases).
    """
    if options:
        raise ParameterError(f"doo-sabin: unknown option(s) {', '.join(sorted(options))}")
    for arr, what in ((tags.edge_sharpness, "crease"), (tags.vertex_sharpness, "corner")):
        if arr is not None and np.any(np.asarray(arr) != 0):
            raise ParameterError(
                f"doo-sabin has no {what} rule; tag {what}s on a Catmull-Clark cage instead"
            )
    S = _doo_sabin_matrix(topology)
    fine, maps = dual_split(topology)
    return RefineResult(topology=fine, matrix=S, tags=Tags(), maps=maps)


@lru_cache(maxsize=16)
def _permuted_weight_table(n: int) -> np.ndarray:
    """(n**n, n*n): row c holds w[i, p_k] (row-major in i, k) for the digits p of c.

    Only the rows whose digits form a permutation are ever read; a lookup copies a whole
    face block at once (much faster than a fancy gather per entry).
    """
    w = doo_sabin_weights(n)
    digits = (np.arange(n**n)[:, None] // n ** np.arange(n)) % n
    table = np.ascontiguousarray(w[:, digits].transpose(1, 0, 2)).reshape(n**n, n * n)
    table.setflags(write=False)
    return table


def _sorted_weight_blocks(n: int, perm: np.ndarray) -> np.ndarray:
    """(m, n, n) with [f, i, k] = w[i, perm[f, k]]: face f's weights in sorted-column order."""
    m = len(perm)
    if n <= 5:  # table of n**n rows (3125 for pentagons)
        code = perm @ (n ** np.arange(n, dtype=np.int64))
        return np.take(_permuted_weight_table(n), code, axis=0).reshape(m, n, n)
    w = doo_sabin_weights(n)
    return w[np.arange(n)[None, :, None], perm[:, None, :]]


def _sorted_weight_rows(n: int, perm: np.ndarray, face: np.ndarray, i: np.ndarray) -> np.ndarray:
    """(R, n): row i[r] of face face[r]'s block, w[i, perm[face, k]] (only the rows kept)."""
    if n <= 5:
        code = perm[face] @ (n ** np.arange(n, dtype=np.int64))
        rows = _permuted_weight_table(n).reshape(n**n * n, n)  # row c * n + i
        return np.take(rows, code * n + i, axis=0)
    w = doo_sabin_weights(n)
    return w[i[:, None], perm[face]]


def _doo_sabin_matrix(t: Topology) -> sp.csr_matrix:
    """S (H x V) of one step, written straight into CSR arrays (sorted, no duplicates).

    A row per fine vertex (coarse corner h): the face's n weights (18.6.18) for an
    interior corner, two (3/4, 1/4) or one (1) for the boundary rule. Faces of one degree
    n are done together: every corner of a face has the face's vertices as its columns, so
    the columns are sorted once per face and each row's weights are looked up in that
    order (a whole (n, n) block per face on a closed one-degree mesh, else one row per
    interior corner).
    """
    V, H, F = t.n_vertices, t.n_corners, t.n_faces
    fv = t.face_vertices
    sizes = t.face_sizes
    entries = int(np.dot(sizes, sizes))  # an upper bound: boundary rows hold 1 or 2
    if entries > MAX_MATRIX_ENTRIES:
        f = int(np.argmax(sizes))
        raise BudgetError(
            f"doo-sabin: the step's matrix would hold {entries:,} entries (each corner of an "
            f"n-gon takes n; face {f} has {int(sizes[f]):,} corners), over the budget of "
            f"{MAX_MATRIX_ENTRIES:,}"
        )
    idx_dtype = np.int32 if max(H, V) < 2**31 - 1 and H * int(sizes.max()) < 2**31 - 1 else np.int64
    closed = t.is_closed
    if closed:
        interior = None
    else:
        out_b = t.corner_twin < 0  # outgoing edge h -> next(h) on the boundary
        in_b = out_b[t.corner_prev]  # incoming edge prev(h) -> h on the boundary
        interior = ~(out_b | in_b)
    lo_deg, hi_deg = int(sizes.min()), int(sizes.max())
    degrees = [lo_deg] if lo_deg == hi_deg else np.unique(sizes).tolist()
    uniform = closed and len(degrees) == 1
    if uniform:  # one degree, no boundary: rows are n-blocks in corner order
        indptr = np.arange(0, lo_deg * H + 1, lo_deg, dtype=idx_dtype)
    else:
        row_nnz = np.repeat(sizes, sizes)  # corners are listed face by face
        if interior is not None:
            row_nnz = np.where(interior, row_nnz, np.where(out_b & in_b, 1, 2))
        indptr = np.zeros(H + 1, dtype=idx_dtype)
        np.cumsum(row_nnz, out=indptr[1:])
    nnz = int(indptr[-1])
    indices = np.empty(nnz, dtype=idx_dtype)
    data = np.empty(0 if uniform else nnz, dtype=np.float64)
    for n in degrees:
        if len(degrees) == 1:
            corners = np.arange(H, dtype=np.int64).reshape(F, n)
        else:
            corners = t.face_offsets[np.flatnonzero(sizes == n)][:, None] + np.arange(n)
        cols = fv[corners]
        perm = np.argsort(cols, axis=1)
        cols_sorted = np.take_along_axis(cols, perm, axis=1)
        if uniform:
            indices.reshape(F, n, n)[:] = cols_sorted[:, None, :]
            data = _sorted_weight_blocks(n, perm).reshape(-1)  # (F, n, n) in row order
            continue
        # only the rows of interior corners (a big face on the boundary costs nothing)
        face, i = np.nonzero(interior[corners]) if interior is not None else np.divmod(
            np.arange(corners.size, dtype=np.int64), n
        )
        pos = indptr[corners[face, i]][:, None] + np.arange(n, dtype=idx_dtype)
        indices[pos] = cols_sorted[face]
        data[pos] = _sorted_weight_rows(n, perm, face, i)
    if interior is not None:
        h_all = np.arange(H, dtype=np.int64)
        both = h_all[out_b & in_b]
        indices[indptr[both]] = fv[both]
        data[indptr[both]] = 1.0
        for sel, other in ((out_b & ~in_b, t.corner_next), (in_b & ~out_b, t.corner_prev)):
            hs = h_all[sel]
            own, nb = fv[hs], fv[other[hs]]
            first = indptr[hs]
            indices[first] = np.minimum(own, nb)
            indices[first + 1] = np.maximum(own, nb)
            data[first] = np.where(own < nb, 0.75, 0.25)
            data[first + 1] = np.where(own < nb, 0.25, 0.75)
    S = sp.csr_matrix((data, indices, indptr), shape=(H, V), copy=False)
    S.has_sorted_indices = True  # columns sorted per row, distinct (a face repeats no vertex)
    S.has_canonical_format = True
    return S


def doo_sabin_limit_points(topology: Topology, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of the Doo-Sabin limit surface available without iterating.

    The interior rule keeps each face's centroid (the columns of w sum to 1), and the
    faces of later levels shrink onto it; so the centroid of every face without a boundary
    edge lies on the limit surface.

    Returns:
        (face_ids (k,), limit points (k, d)).
    """
    t = topology
    x = np.asarray(points, dtype=np.float64)
    touches = np.zeros(t.n_faces, dtype=bool)
    touches[t.corner_face[t.corner_twin < 0]] = True
    ids = np.flatnonzero(~touches)
    sums = np.zeros((t.n_faces, x.shape[1]))
    np.add.at(sums, t.corner_face, x[t.face_vertices])
    cent = sums / t.face_sizes[:, None]
    return ids, cent[ids]


register_rule("doo-sabin", doo_sabin_step, DUAL_SIZE)
