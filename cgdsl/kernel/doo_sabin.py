"""Doo-Sabin subdivision as a weight rule (seed (18.6.17)/(18.6.18)), with a boundary rule.

Topology: :func:`cgdsl.kernel.refine.dual_split` (one fine vertex per coarse corner).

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
with its corner end points interpolated (tested: tests/kernel/test_doo_sabin.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.errors import ParameterError
from cgdsl.kernel.refine import (
    DUAL_SIZE,
    RefineResult,
    Tags,
    coo_to_csr,
    dual_split,
    face_corner_pairs,
    register_rule,
)
from cgdsl.kernel.topology import Topology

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
    t = topology
    V, H = t.n_vertices, t.n_corners
    fv, cf = t.face_vertices, t.corner_face
    n_of = t.face_sizes[cf[np.arange(H)]]
    ph, pg = face_corner_pairs(t)
    # Local position difference (i - j) inside the face, for the cosine weight.
    start = t.face_offsets[cf[ph]]
    d = (ph - start) - (pg - start)
    n = n_of[ph].astype(np.float64)
    w = (3.0 + 2.0 * np.cos(2.0 * np.pi * d / n)) / (4.0 * n)
    w = np.where(d == 0, (n + 5.0) / (4.0 * n), w)

    out_b = t.corner_twin < 0  # outgoing edge h -> next(h) on the boundary
    in_b = t.corner_twin[t.corner_prev] < 0  # incoming edge prev(h) -> h on the boundary
    interior = ~(out_b | in_b)
    keep = interior[ph]
    h_all = np.arange(H, dtype=np.int64)
    both = out_b & in_b
    only_out = out_b & ~in_b
    only_in = in_b & ~out_b
    rows = [ph[keep], h_all[both]]
    cols = [fv[pg[keep]], fv[both]]
    vals = [w[keep], np.ones(int(both.sum()))]
    for sel, other in ((only_out, t.corner_next), (only_in, t.corner_prev)):
        hs = h_all[sel]
        rows += [hs, hs]
        cols += [fv[hs], fv[other[hs]]]
        vals += [np.full(len(hs), 0.75), np.full(len(hs), 0.25)]
    S = coo_to_csr(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (H, V))
    fine, maps = dual_split(t)
    return RefineResult(topology=fine, matrix=S, tags=Tags(), maps=maps)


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
