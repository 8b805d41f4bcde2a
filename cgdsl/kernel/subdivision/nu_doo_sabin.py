"""Non-uniform Doo-Sabin subdivision with knot intervals (seed 18.7; Sederberg et al. 1998).

One step on the :func:`.dual_split` topology: every corner of a face makes one fine point
from the face's points with weights given by the intervals of its slots; boundaries follow
the non-uniform Chaikin curve of the boundary polygon (``boundary="chaikin"``) or are
dropped (``"none"``). Registered as a weight rule by :mod:`.nonuniform`.

Pure numpy/scipy; imports only :mod:`cgdsl.errors` and the subdivision modules below it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.errors import (
    BudgetError,
    ParameterError,
)
from cgdsl.kernel.arrays import read_only
from cgdsl.kernel.subdivision.dual_split import dual_split
from cgdsl.kernel.subdivision.knot_intervals import (
    DS_BOUNDARY_OPTIONS,
    NUStep,
    check_slot_intervals,
    eps_lead,
    eps_mul,
    slot_in,
    slot_out,
)
from cgdsl.kernel.subdivision.quad_split import face_corner_pairs
from cgdsl.kernel.subdivision.refine import (
    MAX_MATRIX_ENTRIES,
    MAX_OUTPUT_VERTICES,
    coo_to_csr,
)
from cgdsl.kernel.subdivision.topology import Topology

__all__ = [
    "nu_doo_sabin_step",
]


def nu_doo_sabin_step(
    topology: Topology,
    intervals: Any | None = None,
    boundary: str = "chaikin",
    strict: bool = True,
) -> NUStep:
    """One NU Doo-Sabin step (18.7.9) with interval update (18.7.10), dual_split topology.

    Args:
        topology: coarse topology.
        intervals: (E, 2) slot intervals (at vertex edges[e, k] along edge e); None: all 1.
        boundary: "chaikin" (default): a corner whose outgoing or incoming edge lies on the
            boundary becomes the non-uniform Chaikin point (18.7.1) of that boundary edge
            (a corner with both edges on the boundary stays), so the boundary converges to
            the NU quadratic B-spline of the boundary polygon; with unit intervals this is
            the uniform scheme's boundary rule. "none": the interior rule everywhere,
            which on an open regular grid is exact knot insertion of the biquadratic
            B-spline on its domain.
        strict: refuse zero patterns whose printed rules divide 0 by 0 (user input);
            False (levels after the first) takes the epsilon limit instead.

    Returns:
        :class:`NUStep`: fine vertex h is the point of coarse corner h.
    """
    t = topology
    F, H = t.n_faces, t.n_corners
    if H > MAX_OUTPUT_VERTICES:
        raise BudgetError(
            f"nu-doo-sabin: the next level would have {H:,} vertices, over the budget of "
            f"{MAX_OUTPUT_VERTICES:,}"
        )
    sizes = t.face_sizes
    entries = int(np.dot(sizes, sizes))  # each corner of an n-gon is a mix of n points
    if entries > MAX_MATRIX_ENTRIES:
        f = int(np.argmax(sizes))
        raise BudgetError(
            f"nu-doo-sabin: the step's matrix would hold {entries:,} entries (face {f} has "
            f"{int(sizes[f]):,} corners), over the budget of {MAX_MATRIX_ENTRIES:,}"
        )
    dsl = check_slot_intervals(t, intervals).ravel()
    out, inn = slot_out(t), slot_in(t)
    nxt, prv, cf = t.corner_next, t.corner_prev, t.corner_face
    # w_h = d_{h-1,h} d_{h+1,h}: the intervals at both face neighbours along the edges
    # towards P_h.
    dsz = (dsl == 0).astype(np.float64)
    wpoly = eps_mul((dsl[out[prv]], dsz[out[prv]]), (dsl[inn], dsz[inn]))
    bad = np.flatnonzero(np.bincount(cf, weights=wpoly[0], minlength=F) <= 0) if strict else ()
    if len(bad):
        f = int(bad[0])
        raise ParameterError(
            f"nu-doo-sabin: face {f} ({', '.join(str(int(v)) for v in t.faces()[f])}): every "
            "product d_(h-1,h) d_(h+1,h) of (18.7.9) is 0 (two zero intervals in a row make a "
            "quadratic triple knot that tears the surface)"
        )
    w = eps_lead(cf, F, *wpoly)
    wsum = np.bincount(cf, weights=w, minlength=F)
    beta = (w[nxt[nxt]] + w[prv[prv]]) / (8.0 * wsum[cf])
    ph, pg = face_corner_pairs(t)
    n = t.face_sizes[cf[ph]].astype(np.float64)
    first = t.face_offsets[cf[ph]]
    li, lj = ph - first, pg - first
    same = (ph == pg).astype(np.float64)
    vals = (
        w[pg] / (2.0 * wsum[cf[ph]])
        + 0.5 * same
        + beta[ph] * (-n * same + 1.0 + 2.0 * np.cos(2.0 * np.pi * (li - lj) / n))
    )
    rows, cols = ph, t.face_vertices[pg]
    if boundary not in DS_BOUNDARY_OPTIONS:
        raise ParameterError(
            f"boundary must be one of {', '.join(DS_BOUNDARY_OPTIONS)}, got {boundary!r}"
        )
    if boundary == "chaikin" and not t.is_closed:
        rows, cols, vals = _ds_boundary(t, dsl, rows, cols, vals, strict)
    S = coo_to_csr(rows, cols, vals, (H, t.n_vertices))
    fine, _maps = dual_split(t)

    # Fine intervals (18.7.10), per fine edge end, from which kind of edge it is.
    def at(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        along = dsl[out[x]]  # parallel to edge(x)
        across = dsl[inn[prv[x]]]  # parallel to edge(prev x)
        same_face = cf[x] == cf[y]
        is_next = y == nxt[x]
        tw = t.corner_twin
        ccw_nb = y == tw[prv[x]]  # face(y) across edge(prev x)
        cw_nb = x == tw[prv[y]]  # face(y) across edge(x)
        ring_start = tw[x] < 0  # boundary V-face closing edge, x's outgoing edge is boundary
        use_along = np.where(
            same_face, is_next, np.where(ccw_nb, True, np.where(cw_nb, False, ~ring_start))
        )
        return np.where(use_along, along, across) / 2.0

    fe = fine.edges
    fine_slots = np.stack([at(fe[:, 0], fe[:, 1]), at(fe[:, 1], fe[:, 0])], axis=1)
    return NUStep(fine, S, read_only(fine_slots), None)


def _ds_boundary(
    t: Topology,
    dsl: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    vals: np.ndarray,
    strict: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Replace the rows of boundary corners by the NU Chaikin points (18.7.1)."""
    H = t.n_corners
    out, inn = slot_out(t), slot_in(t)
    fv, nxt, prv = t.face_vertices, t.corner_next, t.corner_prev
    out_b = t.corner_twin < 0
    in_b = t.corner_twin[prv] < 0
    special = out_b | in_b
    keep = ~special[rows]
    h = np.arange(H, dtype=np.int64)
    both = h[out_b & in_b]
    only_out = h[out_b & ~in_b]
    only_in = h[in_b & ~out_b]
    # Outgoing boundary edge v -> w: Q = [(d_v + 2 d_w) v + d_v w] / [2 (d_v + d_w)].
    dv, dw = dsl[out[only_out]], dsl[inn[only_out]]
    # Incoming boundary edge u -> v: Q = [d_v u + (2 d_u + d_v) v] / [2 (d_u + d_v)].
    pu = prv[only_in]
    du, dv2 = dsl[out[pu]], dsl[inn[pu]]
    for s_, hs in ((dv + dw, only_out), (du + dv2, only_in)):
        bad = np.flatnonzero(s_ <= 0) if strict else ()
        if len(bad):
            h0 = int(hs[bad[0]])
            raise ParameterError(
                f"nu-doo-sabin: boundary corner of vertex {int(fv[h0])} in face "
                f"{int(t.corner_face[h0])}: both knot intervals of its boundary edge are 0 "
                "(a quadratic triple knot tears the boundary curve)"
            )
    # Both intervals of a boundary edge zero (possible only when not strict): the limit
    # of equal vanishing intervals.
    both0 = (dv + dw) <= 0
    dv, dw = np.where(both0, 1.0, dv), np.where(both0, 1.0, dw)
    both0 = (du + dv2) <= 0
    du, dv2 = np.where(both0, 1.0, du), np.where(both0, 1.0, dv2)
    r = [rows[keep], both, only_out, only_out, only_in, only_in]
    c = [cols[keep], fv[both], fv[only_out], fv[nxt[only_out]], fv[only_in], fv[pu]]
    v = [
        vals[keep],
        np.ones(len(both)),
        (dv + 2 * dw) / (2 * (dv + dw)),
        dv / (2 * (dv + dw)),
        (2 * du + dv2) / (2 * (du + dv2)),
        dv2 / (2 * (du + dv2)),
    ]
    return np.concatenate(r), np.concatenate(c), np.concatenate(v)
