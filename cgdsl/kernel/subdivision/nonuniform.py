"""Non-uniform Catmull-Clark and Doo-Sabin subdivision with knot intervals (seed 18.7).

Sederberg, Zheng, Sewell and Sabin (1998): knot intervals on a control mesh make the two
schemes generalize non-uniform bicubic / biquadratic B-spline surfaces; in homogeneous
coordinates NURBS; zero intervals give creases and cusps like repeated knots.

Knot intervals
--------------
* NU Catmull-Clark: one interval per edge, ``(E,)`` aligned with ``topology.edges``.
* NU Doo-Sabin: one interval per vertex per incident edge ("slot"), ``(E, 2)``:
  ``slots[e, k]`` is the interval at vertex ``edges[e, k]`` along edge ``e``. A slot array
  covers boundary edges too (a boundary edge has one half-edge but two slots).
  :func:`corner_slot_intervals` converts the per-half-edge ``(H,)`` form of the model.

Rotation convention (seed notation d^{k}_{ij}): ``d^{+k}`` is the k-th edge met turning
**clockwise** about P_i from edge P_iP_j, ``d^{-k}`` counter-clockwise (faces are listed
counter-clockwise seen from outside). With this reading (18.7.10), (18.7.14) and
(18.7.17) hold as printed; the seed's "+ = counter-clockwise" would need their
superscript signs swapped (KERNEL.md errata; tests/kernel/subdivision/test_nonuniform.py checks the
rules against tensor-product knot insertion, which fixes the convention).

The rules as implemented (their tests name the seed equation):
* NU CC face point (18.7.11)/(18.7.12) with T(slot) = d^0 + d^2 + d^{-2}.
* NU CC edge point (18.7.13)-(18.7.15): each end of M is weighted by the intervals at
  the *other* end; the face point on one side is weighted by the intervals of the edges
  adjacent to the edge in the face on the *other* side (this is alpha_ij of (18.7.14)
  attached to the face left of P_i -> P_j under the counter-clockwise reading).
* NU CC vertex point (18.7.16)-(18.7.18) with M_i from (18.7.15) and the face weight
  f = product of the intervals of the two edges at the vertex that do not bound that
  face (KERNEL.md errata). Where every weight is zero, (18.7.18) sets c = 1 (V = P_0);
  that is wrong when the zeros are a double knot in one direction only (a crease row:
  the vertex must follow the crease curve). We use the limit of the rule as the zero
  intervals tend to 0 together instead: each weight is a polynomial in that epsilon
  and the lowest order with a nonzero sum is used; where the printed rule is defined
  this is exactly the printed rule. The same limit replaces alpha = 0 of (18.7.14) when
  all four intervals next to an edge vanish.
* Interval update for NU CC (the seed's missing Figure 18.7.7), derived so that
  reproduction holds: each half of an old edge gets half its interval; the new edge
  from an edge point to the face point gets half the mean of the intervals of the two
  face edges adjacent to that edge (in a quad both are the edge's parallel neighbours,
  equal on a tensor grid, so this is exactly midpoint knot insertion there).
* NU Doo-Sabin (18.7.9) new corner points and interval update (18.7.10): a fine edge
  parallel to an old edge at P_i inherits half of P_i's interval along that edge; the
  edges that cross old edges inside the edge- and vertex-faces carry half of P_i's
  interval along the face's other edge at P_i.

Boundaries (open meshes), NU Catmull-Clark: the boundary polygon is refined by the
non-uniform cubic curve rules (18.7.2) with its own edge intervals, so the boundary of
the limit is the NU cubic B-spline of the boundary polygon. ``boundary="edge-only"``
(default) runs the curve once round each boundary loop (periodic, no corners, like the
uniform scheme's option of that name); ``"edge-and-corner"`` keeps boundary vertices with
one face (and any ``corners``) fixed and ends the curves there with a mirrored interval,
which with unit intervals is the uniform ``edge-and-corner`` rule. Interior rules near the
boundary see a *phantom* edge in the gap of a boundary vertex (two for a vertex with one
face) whose interval mirrors the opposite edge; this is the tensor product of the
B-spline extended by reflection, so an open regular grid still reproduces knot
insertion exactly. Zero intervals on boundary edges next to a vertex make a corner.

NU Doo-Sabin on open meshes (topology :func:`cgdsl.kernel.subdivision.dual_split.dual_split`, as the
uniform scheme): ``boundary="chaikin"`` (default) moves the corners on boundary edges to
the NU Chaikin points (18.7.1) of the boundary polygon, so the boundary converges to its
NU quadratic B-spline (the uniform scheme's rule with unit intervals); ``"none"`` keeps
the interior rule, which on an open regular grid is exact knot insertion of the
biquadratic B-spline on its domain (the outer vertices' spans are not part of it).

Zero intervals on edges that end at an interior vertex without four edges draw a
:class:`~cgdsl.errors.CgdslWarning`: the rules' crease is exact only where the vertices
on the zero edges are regular (see :func:`_warn_zero_at_extraordinary`).

Allowed zero patterns: zero intervals anywhere in the user's input, except where they
would make a knot of multiplicity degree + 1, which disconnects a B-spline and leaves the
printed rules 0/0: NU CC refuses an edge whose interval and the intervals continuing it
at both ends are all zero (M of (18.7.15) has a zero denominator; on a boundary, three
consecutive zero boundary intervals) and a face whose weights (18.7.12) all vanish; NU DS
refuses a face whose weights d_{h-1,h} d_{h+1,h} all vanish (two zero intervals in a row,
a quadratic triple knot). Halving zero intervals makes such runs on later levels by
itself (a triple knot's two zero intervals become four): those levels (``strict=False``)
use the same epsilon limit everywhere (face, M, alpha, vertex and boundary rules), which
on a tensor grid folds the extra rows exactly onto the repeated-knot row; the tests check
the result against exact limits (NURBS torus and sphere).

Rational meshes: :func:`rational_subdivide` applies S to (w x, w y, w z, w) and projects.

Everything is vectorized over faces, edges, corners and slots; the only Python loops run
over the (small, bounded) rotation depth and vertex valence. Pure numpy/scipy.
"""

from __future__ import annotations

import hashlib
import warnings
from typing import Any

import numpy as np
import scipy.sparse as sp

from cgdsl.errors import (
    BudgetError,
    CgdslWarning,
    GeometryError,
    ParameterError,
    TopologyError,
)
from cgdsl.kernel.arrays import read_only
from cgdsl.kernel.subdivision.knot_intervals import (
    BOUNDARY_OPTIONS,
    CORNER_TAG_KEY,
    DS_BOUNDARY_OPTIONS,
    EDGE_KEY,
    NU_CC,
    NU_DS,
    REFINED_FLAG,
    REFINED_KEY,
    SLOT_KEY,
    NUStep,
    SlotRotation,
    check_edge_intervals,
    check_slot_intervals,
    check_weights,
    corner_slot_intervals,
    eps_lead,
    eps_mul,
    slot_corner_intervals,
    slot_rotation,
)
from cgdsl.kernel.subdivision.nu_doo_sabin import nu_doo_sabin_step
from cgdsl.kernel.subdivision.quad_split import quad_split
from cgdsl.kernel.subdivision.refine import (
    DUAL_SIZE,
    MAX_OUTPUT_VERTICES,
    QUAD_SIZE,
    RefineResult,
    Tags,
    coo_to_csr,
    register_rule,
    topology_digest,
)
from cgdsl.kernel.subdivision.sparse_util import SizedLRU
from cgdsl.kernel.subdivision.topology import Topology

__all__ = [
    "NUStep",
    "nu_catmull_clark_step",
    "nu_refine",
    "nu_subdivide",
    "rational_subdivide",
    "clear_nu_cache",
    "nu_doo_sabin_step",
    # The names and checks of knot intervals (defined in .knot_intervals), re-exported so
    # that callers of the non-uniform schemes need one module.
    "NU_CC",
    "NU_DS",
    "BOUNDARY_OPTIONS",
    "DS_BOUNDARY_OPTIONS",
    "EDGE_KEY",
    "SLOT_KEY",
    "CORNER_TAG_KEY",
    "check_edge_intervals",
    "check_slot_intervals",
    "check_weights",
    "corner_slot_intervals",
    "slot_corner_intervals",
]


REFINED_FLAG.setflags(write=False)








def _edge_of_slot(s: np.ndarray) -> np.ndarray:
    return s // 2


def nu_catmull_clark_step(
    topology: Topology,
    intervals: Any | None = None,
    boundary: str = "edge-only",
    corners: Any | None = None,
    strict: bool = True,
) -> NUStep:
    """One NU Catmull-Clark step (18.7.11)-(18.7.18) on the :func:`quad_split` topology.

    Args:
        topology: coarse topology (any face degrees; open or closed).
        intervals: (E,) knot intervals >= 0 aligned with ``topology.edges`` (None: all 1).
        boundary: "edge-only" (boundary loops are periodic curves) or "edge-and-corner"
            (boundary vertices with one face are kept and end the boundary curves).
        corners: optional (V,) bool or vertex indices of extra fixed boundary vertices.
        strict: refuse zero patterns whose printed rules divide 0 by 0 (the user's input,
            see the module docstring); :func:`nu_refine` passes False for the levels
            after the first, whose halved zero intervals legitimately cluster.

    Returns:
        :class:`NUStep` (fine topology in quad_split order: F face points, E edge points,
        V vertex points; S; fine intervals; fine corner flags).

    Raises:
        ParameterError: bad intervals, or a zero pattern the rules cannot take (naming
            the edge or face).
    """
    if boundary not in BOUNDARY_OPTIONS:
        raise ParameterError(
            f"boundary must be one of {', '.join(BOUNDARY_OPTIONS)}, got {boundary!r}"
        )
    t = topology
    V, E, F, H = t.n_vertices, t.n_edges, t.n_faces, t.n_corners
    if F + E + V > MAX_OUTPUT_VERTICES:
        raise BudgetError(
            f"nu-catmull-clark: the next level would have {F + E + V:,} vertices, over the "
            f"budget of {MAX_OUTPUT_VERTICES:,}"
        )
    d = check_edge_intervals(t, intervals)
    corner_flag = _corner_flags(t, corners, boundary)
    if strict:
        _warn_zero_at_extraordinary(t, d)
    rot = slot_rotation(t)
    fv, cf, ce = t.face_vertices, t.corner_face, t.corner_edge
    nxt, prv = t.corner_next, t.corner_prev

    slot_d = np.repeat(d, 2)
    ext = rot.extend(slot_d)
    zero = (ext == 0).astype(np.float64)
    all_slots = np.arange(len(ext), dtype=np.int64)
    r2p, r2m = rot.rot(all_slots, 2), rot.rot(all_slots, -2)
    # T(s) = d^0 + d^{+2} + d^{-2} as an epsilon polynomial (value, zero count).
    T0 = ext + ext[r2p] + ext[r2m]
    T1 = zero + zero[r2p] + zero[r2m]

    # ---- face points (18.7.11)/(18.7.12) ----
    a_s, b_s = rot.inn, rot.out[prv[prv]]
    c_s, e_s = rot.out[prv], rot.inn[nxt]
    A = (T0[a_s] + T0[b_s], T1[a_s] + T1[b_s])
    B = (T0[c_s] + T0[e_s], T1[c_s] + T1[e_s])
    w0, w1, w2 = eps_mul(A, B)
    face_sum0 = np.bincount(cf, weights=w0, minlength=F)
    bad = np.flatnonzero(face_sum0 <= 0) if strict else ()
    if len(bad):
        f = int(bad[0])
        raise ParameterError(
            f"nu-catmull-clark: face {f} ({', '.join(str(int(v)) for v in t.faces()[f])}) has "
            "zero knot intervals on too many edges around it: every weight of (18.7.12) is 0 "
            "(a knot of multiplicity 4 would tear the surface there)"
        )
    wl = eps_lead(cf, F, w0, w1, w2)
    S_face = coo_to_csr(cf, fv, wl / np.bincount(cf, weights=wl, minlength=F)[cf], (F, V))

    # ---- edge midpoints M (18.7.15); boundary edges by the curve rule (18.7.2) ----
    s0 = 2 * np.arange(E, dtype=np.int64)
    s1 = s0 + 1
    # P at edges[e,0] weighted by the intervals at the other end (value, zero count)
    wt_p0 = (T0[s1], T1[s1])
    wt_p1 = (T0[s0], T1[s0])
    if t.edge_is_boundary.any():
        wt_p0, wt_p1 = _boundary_edge_weights(t, rot, d, corner_flag, wt_p0, wt_p1)
    msum = wt_p0[0] + wt_p1[0]
    bad = np.flatnonzero(msum <= 0) if strict else ()
    if len(bad):
        e = int(bad[0])
        a, b = (int(x) for x in t.edges[e])
        raise ParameterError(
            f"nu-catmull-clark: edge {e} ({a}, {b}) and the edges continuing it at both ends "
            "all have zero knot intervals (18.7.15 divides 0 by 0; a knot of multiplicity 4 "
            "would tear the surface)"
        )
    er = np.arange(E, dtype=np.int64)
    er2 = np.concatenate([er, er])
    mw = eps_lead(er2, E, *(np.concatenate([wt_p0[k], wt_p1[k]]) for k in range(2)))
    M = coo_to_csr(
        er2,
        np.concatenate([t.edges[:, 0], t.edges[:, 1]]),
        mw / np.bincount(er2, weights=mw, minlength=E)[er2],
        (E, V),
    )

    # ---- edge points (18.7.13)/(18.7.14) ----
    ca, cb = t.edge_corners[:, 0], t.edge_corners[:, 1]
    inner = np.flatnonzero(cb >= 0)
    ha, hb = ca[inner], cb[inner]
    dz = (d == 0).astype(np.float64)
    ea, eb = (ce[prv[ha]], ce[nxt[ha]]), (ce[prv[hb]], ce[nxt[hb]])
    # Face a is weighted by the intervals of face b's edges next to e and vice versa;
    # where all four vanish (18.7.14 says alpha = 0) we take the epsilon limit.
    ni = len(inner)
    gi = np.concatenate([np.arange(ni), np.arange(ni)])
    side = eps_lead(
        gi,
        ni,
        np.concatenate([d[eb[0]] + d[eb[1]], d[ea[0]] + d[ea[1]]]),
        np.concatenate([dz[eb[0]] + dz[eb[1]], dz[ea[0]] + dz[ea[1]]]),
    )
    tot = np.bincount(gi, weights=side, minlength=ni)
    alpha_a = side[:ni] / (2 * tot)
    alpha_b = side[ni:] / (2 * tot)
    keep = np.ones(E)
    keep[inner] = 1.0 - alpha_a - alpha_b
    # Every fine point is a combination of face points, edge midpoints M and old points:
    # S = K @ Z with Z = [S_face; M; I] and K assembled once (one sparse product, the
    # sums happen inside it).
    er = np.arange(E, dtype=np.int64)
    k_rows = [np.arange(F, dtype=np.int64), F + er, F + inner, F + inner]
    k_cols = [np.arange(F, dtype=np.int64), F + er, cf[ha], cf[hb]]
    k_vals = [np.ones(F), keep, alpha_a, alpha_b]

    # ---- vertex points ----
    for r, c, v in _nucc_vertex_rows(t, d, corner_flag, rot):
        k_rows.append(r)
        k_cols.append(c)
        k_vals.append(v)
    K = coo_to_csr(
        np.concatenate(k_rows), np.concatenate(k_cols), np.concatenate(k_vals),
        (F + E + V, F + E + V),
    )
    Z = sp.vstack([S_face, M, sp.identity(V, format="csr")], format="csr")
    S = (K @ Z).tocsr()
    fine, _maps = quad_split(t)

    # ---- fine intervals (the derived Figure 18.7.7) ----
    fine_d = np.empty(fine.n_edges)
    # quad_split: fine half-edge 4h + 1 runs from the point of edge(h) to the face point
    # of face(h), so its fine edge is the one crossing face(h) from edge(h).
    fine_d[fine.corner_edge[1::4]] = (d[ce[prv]] + d[ce[nxt]]) / 4.0
    fine_d[H:] = np.repeat(d / 2.0, 2)
    fine_corner = np.zeros(fine.n_vertices, dtype=bool)
    fine_corner[F + E :] = corner_flag
    return NUStep(fine, S, read_only(fine_d), read_only(fine_corner))


def _warn_zero_at_extraordinary(t: Topology, d: np.ndarray) -> None:
    """Warn when a zero interval ends at an interior vertex without four edges.

    The face rule (18.7.12) weighs a face's corners by interval sums taken at the far
    vertices; at an extraordinary vertex those sums differ from the regular ones, so the
    rows that zero intervals fold onto a crease do not land on it: measured on a 2 x 2 x 2
    box cage with a zero ring, a flat fin of about 1.4 % of the cage size remains at every
    level (with the extraordinary vertices one ring further away, the crease is clean).
    """
    zero = np.flatnonzero(d == 0)
    if not len(zero):
        return
    ev = (t.vertex_valence != 4) & ~t.vertex_is_boundary
    hit = zero[ev[t.edges[zero, 0]] | ev[t.edges[zero, 1]]]
    if len(hit):
        e = int(hit[0])
        a, b = (int(x) for x in t.edges[e])
        v = a if ev[a] else b
        warnings.warn(
            f"nu-catmull-clark: zero knot interval on edge {e} ({a}, {b}) ends at "
            f"extraordinary vertex {v} (valence {int(t.vertex_valence[v])}); "
            f"{len(hit)} such edge(s). Creases from zero intervals are exact where the "
            "vertices on the zero edges have four edges; here the refined rows do not fold "
            "exactly onto the crease and a thin flat fin can remain (refine the cage so "
            "that extraordinary vertices are at least one edge away)",
            CgdslWarning,
            stacklevel=3,
        )


def _corner_flags(t: Topology, corners: Any | None, boundary: str) -> np.ndarray:
    flag = np.zeros(t.n_vertices, dtype=bool)
    if corners is not None:
        c = np.asarray(corners)
        if c.dtype == bool:
            if c.shape != (t.n_vertices,):
                raise ParameterError(
                    f"corners: need one flag per vertex ({t.n_vertices}), got shape {c.shape}"
                )
            flag |= c
        elif c.size:
            idx = c.astype(np.int64).ravel()
            bad = idx[(idx < 0) | (idx >= t.n_vertices)]
            if len(bad):
                raise TopologyError(f"corner vertex {int(bad[0])} does not exist")
            flag[idx] = True
    if boundary == "edge-and-corner":
        flag |= t.vertex_is_boundary & (t.vertex_face_count == 1)
    return flag & t.vertex_is_boundary  # interior vertices follow the interior rule


def _boundary_edge_weights(
    t: Topology,
    rot: SlotRotation,
    d: np.ndarray,
    corner_flag: np.ndarray,
    wt_p0: tuple[np.ndarray, np.ndarray],
    wt_p1: tuple[np.ndarray, np.ndarray],
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Curve rule (18.7.2) Q_{2i+1} for boundary edges: weights of edges[e,0] and [e,1]
    as (value, zero count) pairs."""
    V = t.n_vertices
    out_edge = np.full(V, -1, dtype=np.int64)
    in_edge = np.full(V, -1, dtype=np.int64)
    out_edge[rot.bnd_vertex] = _edge_of_slot(rot.bnd_out_slot)
    in_edge[rot.bnd_vertex] = _edge_of_slot(rot.bnd_in_slot)
    be = np.flatnonzero(t.edge_is_boundary)
    h = t.edge_corners[be, 0]  # the one half-edge, v -> w
    v = t.face_vertices[h]
    w = t.face_vertices[t.corner_next[h]]
    e_before = np.where(corner_flag[v], be, in_edge[v])
    e_after = np.where(corner_flag[w], be, out_edge[w])
    # The curve continues before v along v's incoming boundary edge and after w along
    # w's outgoing one; at a corner it ends, with the edge's own interval mirrored.
    dz = (d == 0).astype(np.float64)
    v_is_0 = v == t.edges[be, 0]
    out0, out1 = [], []
    for arr in (d, dz):
        wv = arr[be] + 2 * arr[e_after]
        ww = arr[be] + 2 * arr[e_before]
        a0 = wt_p0[len(out0)].copy()
        a1 = wt_p1[len(out1)].copy()
        a0[be] = np.where(v_is_0, wv, ww)
        a1[be] = np.where(v_is_0, ww, wv)
        out0.append(a0)
        out1.append(a1)
    return (out0[0], out0[1]), (out1[0], out1[1])


def _nucc_vertex_rows(
    t: Topology,
    d: np.ndarray,
    corner_flag: np.ndarray,
    rot: SlotRotation,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Triplets (row, column, value) of the vertex-point rows of K (see the caller):
    columns [0, F) are face points, [F, F + E) edge midpoints M, [F + E, ...) old points."""
    V, E, F = t.n_vertices, t.n_edges, t.n_faces
    row0 = F + E
    is_bv = t.vertex_is_boundary
    # Interior vertices: (18.7.16)-(18.7.18). Every corner h at an interior vertex is one
    # ring entry i: edge e_i = edge(h), face(h) lies between e_i and the next edge
    # counter-clockwise; e_{i+k} are found by turning the slot of h (no ring arrays).
    corners = np.flatnonzero(~is_bv[t.face_vertices])
    vert = t.face_vertices[corners]
    n = t.vertex_valence[vert]
    slot = rot.out[corners]
    dz = (d == 0).astype(np.float64)

    def ed(k: int) -> tuple[np.ndarray, np.ndarray]:
        # k > 0 counter-clockwise (towards face(h)), k < 0 clockwise
        e = _edge_of_slot(rot.rot(slot, -k))
        return d[e], dz[e]

    dm1, dp1, dm2, dp2 = ed(-1), ed(1), ed(-2), ed(2)
    # m_i = (d_{i-1} + d_{i+1}) (d_{i-2} + d_{i+2}) / 2; f_{i,i+1} = d_{i-1} d_{i+2}
    # (the two edges at the vertex that do not bound face(c_i), which lies between
    # edges i and i+1 of the ring).
    m = eps_mul((dm1[0] + dp1[0], dm1[1] + dp1[1]), (dm2[0] + dp2[0], dm2[1] + dp2[1]))
    m = tuple(x / 2 for x in m)
    f = eps_mul(dm1, dp2)
    nv = len(vert)
    groups = np.concatenate([vert, vert])
    c0 = np.concatenate([m[0], f[0]])
    if (np.bincount(groups, weights=c0, minlength=V)[~is_bv] > 0).all():
        lead = c0  # the printed rule is defined at every interior vertex
    else:
        lead = eps_lead(groups, V, c0, *(np.concatenate([m[k], f[k]]) for k in (1, 2)))
    lm, lf = lead[:nv], lead[nv:]
    tot = np.bincount(vert, weights=lm + lf, minlength=V)
    nn = n.astype(np.float64)
    scale = 3.0 / (nn * tot[vert])
    interior_v = np.flatnonzero(~is_bv)
    n_int = t.vertex_valence[interior_v].astype(np.float64)
    out = [
        (row0 + interior_v, row0 + interior_v, (n_int - 3.0) / n_int),  # c (18.7.18)
        (row0 + vert, F + t.corner_edge[corners], lm * scale),
        (row0 + vert, t.corner_face[corners], lf * scale),
    ]

    # Boundary vertices: curve rule (18.7.2) Q_{2i} from the two boundary edge points.
    bv = rot.bnd_vertex
    if len(bv):
        e_in = _edge_of_slot(rot.bnd_in_slot)
        e_out = _edge_of_slot(rot.bnd_out_slot)
        nb = len(bv)
        gb = np.concatenate([np.arange(nb), np.arange(nb)])
        # The edge point before is weighted by the interval after and vice versa.
        lw = eps_lead(gb, nb, np.concatenate([d[e_out], d[e_in]]),
                   np.concatenate([dz[e_out], dz[e_in]]))
        s = 2 * np.bincount(gb, weights=lw, minlength=nb)
        fixed = corner_flag[bv]
        w_in = np.where(fixed, 0.0, lw[:nb] / s)
        w_out = np.where(fixed, 0.0, lw[nb:] / s)
        w_self = np.where(fixed, 1.0, 0.5)
        # boundary edge points are their M (no face part), so they are columns of M
        out += [
            (row0 + bv, row0 + bv, w_self),
            (row0 + bv, F + e_in, w_in),
            (row0 + bv, F + e_out, w_out),
        ]
    return out


def _nucc_rule(topology: Topology, tags: Tags, options: dict[str, Any]) -> RefineResult:
    unknown = set(options) - {"boundary"}
    if unknown:
        raise ParameterError(f"{NU_CC}: unknown option(s) {', '.join(sorted(unknown))}")
    step = nu_catmull_clark_step(
        topology,
        tags.extra.get(EDGE_KEY),
        boundary=options.get("boundary", "edge-only"),
        corners=tags.extra.get(CORNER_TAG_KEY),
        strict=REFINED_KEY not in tags.extra,
    )
    extra = {EDGE_KEY: step.intervals, REFINED_KEY: REFINED_FLAG}
    if step.corners is not None and step.corners.any():
        extra[CORNER_TAG_KEY] = step.corners
    return RefineResult(step.topology, step.matrix, Tags(extra=extra))


def _nuds_rule(topology: Topology, tags: Tags, options: dict[str, Any]) -> RefineResult:
    unknown = set(options) - {"boundary"}
    if unknown:
        raise ParameterError(f"{NU_DS}: unknown option(s) {', '.join(sorted(unknown))}")
    step = nu_doo_sabin_step(
        topology,
        tags.extra.get(SLOT_KEY),
        boundary=options.get("boundary", "chaikin"),
        strict=REFINED_KEY not in tags.extra,
    )
    extra = {SLOT_KEY: step.intervals, REFINED_KEY: REFINED_FLAG}
    return RefineResult(step.topology, step.matrix, Tags(extra=extra))


register_rule(NU_CC, _nucc_rule, QUAD_SIZE)


register_rule(NU_DS, _nuds_rule, DUAL_SIZE)


#: LRU of refinement chains keyed by topology content, scheme, intervals, options.
#: Bounded by entries and by the stored matrix nonzeros plus fine corners (a level-7
#: chain of a small cage holds ~10^7), so a sweep over many interval sets cannot pile
#: up gigabytes; the newest chain is always kept.
_CACHE: SizedLRU[tuple[NUStep, ...]] = SizedLRU(max_entries=16, max_size=60_000_000)


def clear_nu_cache() -> None:
    """Forget the cached non-uniform refinement chains."""
    _CACHE.clear()


def _digest(*arrays: np.ndarray | None) -> str:
    h = hashlib.blake2b(digest_size=16)
    for a in arrays:
        h.update(b"|")
        if a is not None:
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def nu_refine(
    topology: Topology,
    scheme: str,
    intervals: Any | None,
    levels: int,
    boundary: str | None = None,
    corners: Any | None = None,
) -> tuple[NUStep, ...]:
    """``levels`` NU steps of ``scheme`` ("nu-catmull-clark" or "nu-doo-sabin"), cached.

    ``boundary``: NU CC "edge-only" (default) / "edge-and-corner"; NU DS "chaikin"
    (default) / "none". ``corners``: NU CC extra fixed boundary vertices.

    Re-running with the same topology, intervals and options (e.g. after moving
    vertices) returns the cached matrices.
    """
    if scheme not in (NU_CC, NU_DS):
        raise ParameterError(f"unknown non-uniform scheme {scheme!r}; use {NU_CC} or {NU_DS}")
    if isinstance(levels, bool) or int(levels) != levels or levels < 0:
        raise ParameterError(f"levels must be an integer >= 0, got {levels}")
    levels = int(levels)
    if boundary is None:
        boundary = "edge-only" if scheme == NU_CC else "chaikin"
    if levels > 64:
        raise BudgetError(f"{levels} subdivision levels is absurd: the output would not fit")
    counts = (topology.n_vertices, topology.n_edges, topology.n_faces, topology.n_corners)
    size_rule = QUAD_SIZE if scheme == NU_CC else DUAL_SIZE
    for k in range(1, levels + 1):
        counts = size_rule(*counts)
        if counts[0] > MAX_OUTPUT_VERTICES:
            raise BudgetError(
                f"{scheme}: level {k} would have {counts[0]:,} vertices, over the budget of "
                f"{MAX_OUTPUT_VERTICES:,} (ask for at most {k - 1} levels)"
            )
    if scheme == NU_CC:
        d = check_edge_intervals(topology, intervals)
        cflag = _corner_flags(topology, corners, boundary) if corners is not None else None
    else:
        d = check_slot_intervals(topology, intervals)
        cflag = None
    key = (topology_digest(topology), scheme, levels, boundary, _digest(d, cflag))
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    steps: list[NUStep] = []
    topo, cur, cor = topology, d, cflag
    for _ in range(levels):
        if scheme == NU_CC:
            st = nu_catmull_clark_step(
                topo, cur, boundary=boundary, corners=cor, strict=not steps
            )
            cor = st.corners if st.corners is not None and st.corners.any() else None
        else:
            st = nu_doo_sabin_step(topo, cur, boundary=boundary, strict=not steps)
        steps.append(st)
        topo, cur = st.topology, st.intervals
    out = tuple(steps)
    _CACHE.put(key, out)
    return out


def rational_subdivide(
    steps: tuple[NUStep, ...], points: np.ndarray, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Apply a chain of steps to points (V, d), rationally if ``weights`` (V,) are given.

    Rational: subdivide (w x, w) in homogeneous coordinates, then project. The fine
    weights are returned (None for polynomial input).

    Raises:
        ParameterError: zero, negative or non-finite weights, wrong shapes.
        GeometryError: non-finite points, or a fine weight <= 0 (possible only with the
            negative NU Doo-Sabin weights of very unequal intervals).
    """
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2:
        raise GeometryError(f"points must be an (N, d) array, got shape {x.shape}")
    if not np.isfinite(x).all():
        i = int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])
        raise GeometryError(f"vertex {i} has a non-finite coordinate {x[i].tolist()}")
    if steps and x.shape[0] != steps[0].matrix.shape[1]:
        raise TopologyError(
            f"{x.shape[0]} points given for a mesh of {steps[0].matrix.shape[1]} vertices"
        )
    if weights is None:
        for s in steps:
            x = s.matrix @ x
        return x, None
    w = check_weights(weights, x.shape[0])
    hx = np.hstack([x * w[:, None], w[:, None]])
    for k, s in enumerate(steps, start=1):
        hx = s.matrix @ hx
        bad = np.flatnonzero(hx[:, -1] <= 0)
        if len(bad):
            raise GeometryError(
                f"level {k}: fine vertex {int(bad[0])} got weight {hx[bad[0], -1]:.3g} <= 0 "
                "(the intervals are too unequal for these weights)"
            )
    return hx[:, :-1] / hx[:, -1:], hx[:, -1].copy()


def nu_subdivide(
    points: np.ndarray,
    topology: Topology,
    scheme: str,
    intervals: Any | None = None,
    levels: int = 1,
    weights: np.ndarray | None = None,
    boundary: str | None = None,
    corners: Any | None = None,
) -> tuple[np.ndarray, Topology, np.ndarray, np.ndarray | None]:
    """Subdivide a (rational) mesh: (fine points, fine topology, fine intervals, fine weights).

    ``intervals``: (E,) for NU CC, (E, 2) slots for NU DS (see the module docstring).
    """
    steps = nu_refine(topology, scheme, intervals, levels, boundary=boundary, corners=corners)
    fine_pts, fine_w = rational_subdivide(steps, points, weights)
    if steps:
        topo, fine_d = steps[-1].topology, steps[-1].intervals
    else:
        topo = topology
        fine_d = (
            check_edge_intervals(topology, intervals)
            if scheme == NU_CC
            else check_slot_intervals(topology, intervals)
        )
    return fine_pts, topo, fine_d, fine_w
