"""Catmull-Clark subdivision as a weight rule, with OpenSubdiv Sdc semantics.

Rules (Sdc "Catmark", uniform creasing method, triangles by the ordinary rules):

* face point: the average of the face's vertices (any degree);
* edge point: smooth ``(v0 + v1 + F0 + F1) / 4`` (F = new face points); sharp (boundary
  edge, or sharpness >= 1) the midpoint; fractional sharpness s in (0, 1) blends
  ``s * midpoint + (1 - s) * smooth``;
* vertex point, chosen by the vertex rule from the vertex sharpness and the number of
  incident sharp edges (Sdc ``DetermineVertexVertexRule``): corner (vertex sharpness > 0
  or more than two sharp edges) keeps the vertex; crease (two sharp edges)
  ``3/4 v + 1/8 (a + b)`` with a, b the ends of the two sharp edges; smooth and dart the
  standard rule ``(n-2)/n v + 1/n^2 sum(e_j) + 1/n^2 sum(F_j)``. This is the rule
  KERNEL.md prescribes: the seed's sentence read literally ("average of the new edge
  points") gives another scheme. When the rule of the child (computed from sharpness
  decremented by one) differs from the parent's, both masks are blended with the
  parent weight = mean of the sharpness values that decay to zero in this step, clamped
  to 1 (Sdc ``ComputeFractionalWeightAtVertex``).

Sharpness: per edge and per vertex, decremented by 1 per level (values <= 1 become 0);
values >= 10 (Sdc ``SHARPNESS_INFINITE``) or ``inf`` are infinitely sharp and stay so.
Boundary interpolation ``edge-only`` makes boundary edges infinitely sharp;
``edge-and-corner`` also makes boundary vertices with a single face sharp corners.

The subdivision matrix is assembled over all faces at once: from COO triplets for meshes
with non-quad faces (level 0 of a mixed cage), and written directly in CSR form (fixed row
layouts, no sort) for all-quad meshes, i.e. every level after the first.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from cgdsl.errors import ParameterError
from cgdsl.kernel.subdivision.quad_split import face_corner_pairs, quad_split, vertex_rings
from cgdsl.kernel.subdivision.refine import QUAD_SIZE, RefineResult, Tags, coo_to_csr, register_rule
from cgdsl.kernel.subdivision.topology import Topology

__all__ = ["BOUNDARY_OPTIONS", "SHARPNESS_INFINITE", "catmull_clark_step", "effective_sharpness"]

#: Sdc's threshold: sharpness at or above it is infinite.
SHARPNESS_INFINITE = 10.0
BOUNDARY_OPTIONS = ("edge-only", "edge-and-corner")

_SMOOTH, _CREASE, _CORNER = 0, 2, 3


def _decrement(s: np.ndarray) -> np.ndarray:
    """Sdc uniform creasing: infinite stays, > 1 loses 1, the rest becomes smooth."""
    return np.where(np.isinf(s), np.inf, np.where(s > 1.0, s - 1.0, 0.0))


def _check_sharpness(arr: np.ndarray | None, n: int, what: str) -> np.ndarray:
    if arr is None:
        return np.zeros(n)
    a = np.asarray(arr, dtype=np.float64)
    if a.shape != (n,):
        raise ParameterError(
            f"{what} sharpness must have one value per {what} ({n}), got {a.shape}"
        )
    bad = np.flatnonzero(np.isnan(a) | (a < 0))
    if len(bad):
        raise ParameterError(f"{what} {int(bad[0])}: sharpness must be >= 0, got {a[bad[0]]}")
    return np.where(a >= SHARPNESS_INFINITE, np.inf, a)


def effective_sharpness(
    topology: Topology, tags: Tags, boundary: str = "edge-only"
) -> tuple[np.ndarray, np.ndarray]:
    """Edge and vertex sharpness after the boundary option (inf where sharp).

    Returns:
        (edge_sharpness (E,), vertex_sharpness (V,)).
    """
    if boundary not in BOUNDARY_OPTIONS:
        raise ParameterError(
            f"boundary must be one of {', '.join(BOUNDARY_OPTIONS)}, got {boundary!r}"
        )
    t = topology
    se = _check_sharpness(tags.edge_sharpness, t.n_edges, "edge")
    sv = _check_sharpness(tags.vertex_sharpness, t.n_vertices, "vertex")
    se = np.where(t.edge_is_boundary, np.inf, se)
    if boundary == "edge-and-corner":
        sv = np.where(t.vertex_is_boundary & (t.vertex_face_count == 1), np.inf, sv)
    return se, sv


def vertex_rule(sv: np.ndarray, sharp_count: np.ndarray) -> np.ndarray:
    """Sdc vertex rule per vertex (corner, crease or smooth code) from its sharpness ``sv``
    and its number of sharp incident edges (shared with :mod:`.limit`)."""
    return np.where(
        (sv > 0) | (sharp_count > 2), _CORNER, np.where(sharp_count == 2, _CREASE, _SMOOTH)
    )


def _vertex_weights(t: Topology, se: np.ndarray, sv: np.ndarray):
    """Mask mixture per vertex: (w_corner, w_crease, w_smooth, crease set per edge end).

    The crease set of incidence i (vertex edges.ravel()[i] on edge i // 2) tells whether
    that edge is one of the two crease edges of the vertex's crease mask: the parent's
    sharp edges when the parent rule is a crease, else (a corner becoming a crease) the
    child's.
    """
    V, E = t.n_vertices, t.n_edges
    p_sharp = se > 0
    if not p_sharp.any() and not (sv > 0).any():  # all smooth: the common deep level
        zero = np.zeros(V)
        return zero, zero, np.ones(V), np.zeros(V, bool), p_sharp, p_sharp
    inc_v = t.edges.ravel()
    inc_e = np.repeat(np.arange(E, dtype=np.int64), 2)
    se_c = _decrement(se)
    sv_c = _decrement(sv)
    c_sharp = se_c > 0
    cnt_p = np.bincount(inc_v, weights=p_sharp[inc_e], minlength=V)
    cnt_c = np.bincount(inc_v, weights=c_sharp[inc_e], minlength=V)
    rule_p = vertex_rule(sv, cnt_p)
    rule_c = vertex_rule(sv_c, cnt_c)
    # Transitional weight: mean of the sharpness values that decay to 0, clamped to 1.
    decays = p_sharp & ~c_sharp
    t_sum = np.bincount(inc_v, weights=np.where(decays, se, 0.0)[inc_e], minlength=V)
    t_cnt = np.bincount(inc_v, weights=decays[inc_e], minlength=V)
    v_decays = (sv > 0) & (sv_c <= 0)
    t_sum += np.where(v_decays, sv, 0.0)
    t_cnt += v_decays
    w_parent = np.where(rule_p == rule_c, 1.0, np.minimum(t_sum / np.maximum(t_cnt, 1.0), 1.0))
    w_parent = np.where(rule_p == _SMOOTH, 1.0, w_parent)
    w_child = 1.0 - w_parent
    w_corner = np.where(rule_p == _CORNER, w_parent, 0.0) + np.where(
        rule_c == _CORNER, w_child, 0.0
    )
    w_crease = np.where(rule_p == _CREASE, w_parent, 0.0) + np.where(
        rule_c == _CREASE, w_child, 0.0
    )
    w_smooth = np.where(rule_p == _SMOOTH, w_parent, 0.0) + np.where(
        (rule_c == _SMOOTH) & (rule_p != _SMOOTH), w_child, 0.0
    )
    use_parent_set = rule_p == _CREASE
    return w_corner, w_crease, w_smooth, use_parent_set, p_sharp, c_sharp


def _general_matrix(t: Topology, se: np.ndarray, sv: np.ndarray) -> sp.csr_matrix:
    """S for any face degrees, assembled from COO triplets (level 0 of mixed cages)."""
    V, E, F = t.n_vertices, t.n_edges, t.n_faces
    fv, cf, ce = t.face_vertices, t.corner_face, t.corner_edge
    nface = t.face_sizes.astype(np.float64)
    ph, pg = face_corner_pairs(t)  # pairs of corners in one face
    inv_nf_pair = 1.0 / nface[cf[ph]]
    rows, cols, vals = [cf], [fv], [1.0 / nface[cf]]  # face points
    # Edge points: alpha = weight of the midpoint (crease) mask.
    alpha = np.where(se >= 1.0, 1.0, se)
    ends_w = alpha * 0.5 + (1.0 - alpha) * 0.25
    erow = F + np.arange(E, dtype=np.int64)
    rows += [erow, erow]
    cols += [t.edges[:, 0], t.edges[:, 1]]
    vals += [ends_w, ends_w]
    smooth_part = alpha[ce[ph]] < 1.0  # boundary edges have alpha 1
    rows.append(F + ce[ph[smooth_part]])
    cols.append(fv[pg[smooth_part]])
    vals.append(((1.0 - alpha[ce[ph]]) * 0.25 * inv_nf_pair)[smooth_part])
    # Vertex points.
    w_corner, w_crease, w_smooth, use_p, p_sharp, c_sharp = _vertex_weights(t, se, sv)
    inc_v = t.edges.ravel()
    inc_e = np.repeat(np.arange(E, dtype=np.int64), 2)
    crease_edge = np.where(use_p[inc_v], p_sharp[inc_e], c_sharp[inc_e])
    n = t.vertex_valence.astype(np.float64)
    n_safe = np.maximum(n, 1.0)
    rows.append(F + E + np.arange(V, dtype=np.int64))
    cols.append(np.arange(V, dtype=np.int64))
    vals.append(w_corner + 0.75 * w_crease + w_smooth * (n - 2.0) / n_safe)
    rows.append(F + E + inc_v)
    cols.append(t.edges[:, ::-1].ravel())
    vals.append(
        w_smooth[inc_v] / n_safe[inc_v] ** 2 + np.where(crease_edge, 0.125, 0.0) * w_crease[inc_v]
    )
    sm = w_smooth[fv[ph]] > 0
    vh = fv[ph[sm]]
    rows.append(F + E + vh)
    cols.append(fv[pg[sm]])
    vals.append(w_smooth[vh] / n_safe[vh] ** 2 * inv_nf_pair[sm])
    return coo_to_csr(
        np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (F + E + V, V)
    )


def _quad_matrix(t: Topology, se: np.ndarray, sv: np.ndarray) -> sp.csr_matrix:
    """S for an all-quad mesh, written directly in CSR form (no sort, no COO pass).

    Row layouts: a face point has its 4 corners (1/4 each); an edge point 6 entries,
    its ends then the two far vertices of each adjacent quad; a vertex point itself, then
    per ring corner its edge neighbour and its diagonal vertex (a face point spread over
    its quad: 1/4 to v, 1/4 to each of two edge neighbours, 1/4 to the diagonal), then,
    on a boundary, the neighbour along the incoming boundary edge. Rows may hold explicit
    zeros before :meth:`eliminate_zeros` (boundary edges, crease vertices).
    """
    V, E, F, H = t.n_vertices, t.n_edges, t.n_faces, t.n_corners
    fv, nxt, prv = t.face_vertices, t.corner_next, t.corner_prev
    w_corner, w_crease, w_smooth, use_p, p_sharp, c_sharp = _vertex_weights(t, se, sv)
    off, ring = vertex_rings(t)
    k = np.diff(off)
    is_b = t.vertex_is_boundary
    v_ptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(1 + 2 * k + is_b, out=v_ptr[1:])
    # One output buffer per CSR array; each rule writes its block in place (int32
    # column indices where they fit: half the memory traffic of the matrix products).
    nnz = 4 * F + 6 * E + int(v_ptr[-1])
    idx_dtype = np.int32 if nnz < 2**31 - 1 and V < 2**31 - 1 else np.int64
    indices = np.empty(nnz, dtype=idx_dtype)
    data = np.empty(nnz)
    indptr = np.empty(F + E + V + 1, dtype=idx_dtype)
    # Face points.
    indices[: 4 * F] = fv
    data[: 4 * F] = 0.25
    indptr[:F] = np.arange(0, 4 * F, 4)
    # Edge points.
    alpha = np.where(se >= 1.0, 1.0, se)
    a = t.edge_corners[:, 0]
    b = t.edge_corners[:, 1]
    inner = b >= 0
    bs = b if inner.all() else np.where(inner, b, a)
    e_idx = indices[4 * F : 4 * F + 6 * E].reshape(E, 6)
    na, nb = nxt[a], nxt[bs]
    e_idx[:, 0] = fv[a]
    e_idx[:, 1] = fv[na]
    e_idx[:, 2] = fv[nxt[na]]
    e_idx[:, 3] = fv[prv[a]]
    e_idx[:, 4] = fv[nxt[nb]]
    e_idx[:, 5] = fv[prv[bs]]
    e_val = data[4 * F : 4 * F + 6 * E].reshape(E, 6)
    e_val[:, 0] = 0.5 * alpha + 0.375 * (1.0 - alpha)
    e_val[:, 1] = e_val[:, 0]
    e_val[:, 2:] = ((1.0 - alpha) / 16.0)[:, None]
    indptr[F : F + E] = np.arange(4 * F, 4 * F + 6 * E, 6)
    # Vertex points: itself, then per ring corner its edge neighbour and diagonal vertex.
    base = 4 * F + 6 * E
    v_idx = indices[base:]
    v_val = data[base:]
    indptr[F + E :] = base + v_ptr
    kf = np.maximum(k, 1).astype(np.float64)
    v_idx[v_ptr[:-1]] = np.arange(V)
    v_val[v_ptr[:-1]] = w_corner + 0.75 * w_crease + w_smooth * ((kf - 1.75) / kf)
    vr = np.repeat(np.arange(V, dtype=np.int64), k)  # vertex of each ring entry
    # entry of ring corner h: row start + 1 + 2 * (h - off[v])
    pos = 2 * np.arange(H, dtype=np.int64) + (v_ptr[:-1] + 1 - 2 * off[:-1])[vr]
    nr = nxt[ring]
    v_idx[pos] = fv[nr]
    v_idx[pos + 1] = fv[nxt[nr]]
    w_s = (w_smooth / (kf * kf))[vr]
    if w_crease.any():
        e_of = t.corner_edge[ring]
        crease_set = np.where(use_p[vr], p_sharp[e_of], c_sharp[e_of])
        v_val[pos] = 1.5 * w_s + np.where(crease_set, 0.125, 0.0) * w_crease[vr]
    else:
        v_val[pos] = 1.5 * w_s
    v_val[pos + 1] = 0.25 * w_s
    bv = np.flatnonzero(is_b)
    if len(bv):
        last = prv[ring[off[bv + 1] - 1]]  # incoming boundary edge of the last ring corner
        e_last = t.corner_edge[last]
        cs = np.where(use_p[bv], p_sharp[e_last], c_sharp[e_last])
        v_idx[v_ptr[bv + 1] - 1] = fv[last]
        v_val[v_ptr[bv + 1] - 1] = np.where(cs, 0.125, 0.0) * w_crease[bv]
    S = sp.csr_matrix((data, indices, indptr), shape=(F + E + V, V))
    if (~inner).any() or (alpha >= 1.0).any() or (w_smooth < 1.0).any():
        S.eliminate_zeros()
    return S


def catmull_clark_step(topology: Topology, tags: Tags, options: dict[str, Any]) -> RefineResult:
    """One Catmull-Clark step: fine topology (:func:`quad_split`), S and fine tags.

    Options:
        boundary: "edge-only" (default) or "edge-and-corner".
    """
    unknown = set(options) - {"boundary"}
    if unknown:
        raise ParameterError(f"catmull-clark: unknown option(s) {', '.join(sorted(unknown))}")
    boundary = options.get("boundary", "edge-only")
    t = topology
    V, E, F, H = t.n_vertices, t.n_edges, t.n_faces, t.n_corners
    se, sv = effective_sharpness(t, tags, boundary)
    if H == 4 * F:
        S = _quad_matrix(t, se, sv)
    else:
        S = _general_matrix(t, se, sv)
    fine, maps = quad_split(t)

    # Fine tags: halves of coarse edge e inherit its decremented (user) sharpness.
    user_se = _check_sharpness(tags.edge_sharpness, E, "edge")
    user_sv = _check_sharpness(tags.vertex_sharpness, V, "vertex")
    fine_se = None
    if user_se.any():
        fine_se = np.zeros(fine.n_edges)
        fine_se[H:] = np.repeat(_decrement(user_se), 2)
        if not fine_se.any():
            fine_se = None
    fine_sv = None
    if user_sv.any():
        fine_sv = np.zeros(fine.n_vertices)
        fine_sv[F + E :] = _decrement(user_sv)
        if not fine_sv.any():
            fine_sv = None
    return RefineResult(
        topology=fine,
        matrix=S,
        tags=Tags(edge_sharpness=fine_se, vertex_sharpness=fine_sv),
        maps=maps,
    )


register_rule("catmull-clark", catmull_clark_step, QUAD_SIZE)
