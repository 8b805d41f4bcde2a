"""Catmull-Clark limit positions, tangents and normals at the vertices of a quad mesh.

Exact, without iterating, from the eigen-analysis of the local subdivision matrix
(seed 18.6.2). With n the valence, e_j the edge neighbours and f_j the diagonal vertices
of the quads around v, in counter-clockwise ring order:

* (18.6.12) c1 = (n^2 v + 4 sum e_j + sum f_j) / (n (n + 5))      (limit position)
* (18.6.13) c2 = sum A_n cos(2 pi j/n) e_j + (cos(2 pi j/n) + cos(2 pi (j+1)/n)) f_j
* (18.6.14) c3 = the same with e_{j+1}, f_{j+1}                       (tangents)
* (18.6.15) A_n = 1 + cos(2 pi/n) + cos(pi/n) sqrt(2 (9 + cos(2 pi/n)))
  The subdominant eigenvalue is (A_n + 4)/16 (KERNEL.md's correction of the misprinted
  (18.6.7); tested against numpy's eigenvalues).
  The normal is c2 x c3 (Theorem 18.6.1), outward for counter-clockwise faces.

Sharp features (the vertex rule of :mod:`cgdsl.kernel.subdivision.catmull_clark`, sharpness taken at
this level): a crease vertex (two sharp edges, boundaries included) converges to the
cubic B-spline of its crease, ``2/3 v + 1/6 (a + b)``, with tangent ``(a - b) / 2`` along
it and the cross tangent of Biermann et al. (regular case: the uniform B-spline
cross-derivative); a corner stays at v, with tangents along its first two ring edges.
These are the masks OpenSubdiv's Sdc uses (positions compared to 1e-12, normals to 1e-9
in the tests).

What the normal means where the surface has no single tangent plane:

* interior crease vertex: the one-sided normal of the side that follows the first sharp
  edge of the vertex's ring (:func:`cgdsl.kernel.subdivision.quad_split.vertex_rings`
  order) counter-clockwise; the other side has its own normal, not computed here. Tested
  against the normals of the refined surface on each side
  (tests/kernel/subdivision/test_limit.py): on a side
  of two faces they agree to 1e-6 after 8 levels; on a side of one or three faces the
  refined surface approaches its tangent plane slowly (standard crease rule; the error
  falls about 0.85-fold per level), and the test checks only that approach.
* corner: the plane of its first two ring edges at this level, which is the one-sided
  normal of the sector between them when both edges are sharp (a corner of sharp edges,
  a boundary vertex of one face under ``edge-and-corner``): the limit curves leave the
  corner along the edges. A corner tag on a vertex with smooth edges makes a point with
  no tangent plane (the refined face normals there do not converge, measured), and the
  normal is only that of the control mesh.

The masks need every face around a vertex to be a quad: refine once first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cgdsl.errors import ParameterError
from cgdsl.kernel.subdivision.catmull_clark import effective_sharpness, vertex_rule
from cgdsl.kernel.subdivision.quad_split import vertex_rings
from cgdsl.kernel.subdivision.refine import Tags
from cgdsl.kernel.subdivision.topology import Topology

__all__ = ["LimitFrames", "limit_frames", "limit_positions", "subdominant_eigenvalue", "a_n"]

_CREASE, _CORNER = 2, 3


def a_n(n: int | np.ndarray) -> np.ndarray:
    """A_n of (18.6.15)."""
    c = np.cos(2.0 * np.pi / np.asarray(n, dtype=np.float64))
    return 1.0 + c + np.cos(np.pi / np.asarray(n, dtype=np.float64)) * np.sqrt(2.0 * (9.0 + c))


def subdominant_eigenvalue(n: int | np.ndarray) -> np.ndarray:
    """lambda_2 = lambda_3 of the Catmull-Clark local matrix: (A_n + 4) / 16 (corrected)."""
    return (a_n(n) + 4.0) / 16.0


@dataclass(frozen=True)
class LimitFrames:
    """Limit position and frame at every vertex.

    Attributes:
        positions: (V, 3) limit points.
        tangent_u, tangent_v: (V, 3) two tangents (not normalized, not orthogonal).
        normals: (V, 3) unit normals ``tangent_u x tangent_v`` (outward for CCW faces;
            zero where the tangents are parallel, e.g. a flat corner).
        rule: (V,) int8, 0 smooth/dart, 2 crease, 3 corner.
    """

    positions: np.ndarray
    tangent_u: np.ndarray
    tangent_v: np.ndarray
    normals: np.ndarray
    rule: np.ndarray


def _ring_arrays(t: Topology):
    off, ring = vertex_rings(t)
    k = np.diff(off)
    return off, ring, k


def limit_frames(
    topology: Topology,
    points: np.ndarray,
    tags: Tags | None = None,
    boundary: str = "edge-only",
) -> LimitFrames:
    """Limit positions, tangents and normals of Catmull-Clark at every vertex.

    Args:
        topology: an all-quad mesh (any level >= 1 of Catmull-Clark is one).
        points: (V, 3) vertex positions.
        tags: sharpness at this level (a refined :class:`Tags`), or None.
        boundary: the boundary option used for refinement.
    """
    t = topology
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] != t.n_vertices:
        raise ParameterError(f"need ({t.n_vertices}, d) points, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ParameterError("limit positions: vertex coordinates must be finite")
    bad = np.flatnonzero(t.face_sizes != 4)
    if len(bad):
        raise ParameterError(
            f"limit masks need an all-quad mesh; face {int(bad[0])} has "
            f"{int(t.face_sizes[bad[0]])} "
            "sides (refine at least one level first)"
        )
    se, sv = effective_sharpness(t, tags or Tags(), boundary)
    V = t.n_vertices
    fv, nxt, prv = t.face_vertices, t.corner_next, t.corner_prev
    off, ring, k = _ring_arrays(t)
    inc_v = t.edges.ravel()
    inc_e = np.repeat(np.arange(t.n_edges), 2)
    cnt = np.bincount(inc_v, weights=se[inc_e] > 0, minlength=V)
    rule = vertex_rule(sv, cnt).astype(np.int8)
    # Valence-2 interior vertices are treated as corners (Sdc does the same).
    rule = np.where((rule == 0) & (k == 2), _CORNER, rule).astype(np.int8)
    d = x.shape[1]
    pos = np.empty((V, d))
    tu = np.zeros((V, d))
    tv = np.zeros((V, d))
    isb = t.vertex_is_boundary

    # ---- smooth interior vertices, grouped by valence (vectorized per group)
    smooth = np.flatnonzero(rule == 0)
    for n in np.unique(k[smooth]):
        vs = smooth[k[smooth] == n]
        C = ring[off[vs][:, None] + np.arange(n)]  # (m, n) corners, CCW
        e = x[fv[nxt[C]]]  # (m, n, d)
        f = x[fv[nxt[nxt[C]]]]
        pos[vs] = (n * n * x[vs] + 4.0 * e.sum(1) + f.sum(1)) / (n * (n + 5.0))
        j = np.arange(n)
        cj = np.cos(2 * np.pi * j / n)
        cj1 = np.cos(2 * np.pi * (j + 1) / n)
        we = a_n(n) * cj
        wf = cj + cj1
        c2 = np.einsum("j,mjd->md", we, e) + np.einsum("j,mjd->md", wf, f)
        e1 = np.roll(e, -1, axis=1)
        f1 = np.roll(f, -1, axis=1)
        c3 = np.einsum("j,mjd->md", we, e1) + np.einsum("j,mjd->md", wf, f1)
        tu[vs], tv[vs] = c2, c3

    # ---- crease and corner vertices: ring edges (k faces, k or k+1 edges)
    sharp_v = np.flatnonzero(rule != 0)
    for n in np.unique(k[sharp_v]):
        for bnd in (False, True):
            vs = sharp_v[(k[sharp_v] == n) & (isb[sharp_v] == bnd)]
            if not len(vs):
                continue
            C = ring[off[vs][:, None] + np.arange(n)]  # (m, n)
            ne = n + 1 if bnd else n
            E_ids = np.empty((len(vs), ne), dtype=np.int64)
            E_ids[:, :n] = t.corner_edge[C]
            nb = np.empty((len(vs), ne), dtype=np.int64)
            nb[:, :n] = fv[nxt[C]]
            if bnd:
                last = prv[C[:, -1]]
                E_ids[:, n] = t.corner_edge[last]
                nb[:, n] = fv[last]
            diag = fv[nxt[nxt[C]]]  # (m, n) diagonal of face i (between edge i, i+1)
            sharp = se[E_ids] > 0
            r = rule[vs]
            # corners
            cm = r == _CORNER
            if cm.any():
                pos[vs[cm]] = x[vs[cm]]
                tu[vs[cm]] = x[nb[cm, 0]] - x[vs[cm]]
                tv[vs[cm]] = x[nb[cm, 1]] - x[vs[cm]]
            crm = np.flatnonzero(r == _CREASE)
            if not len(crm):
                continue
            # rotate each ring so that it starts at its first sharp edge
            s_idx = np.argmax(sharp[crm], axis=1)
            rot = (s_idx[:, None] + np.arange(ne)) % ne
            rows = crm[:, None]
            nb_r = nb[rows, rot]
            sh_r = sharp[rows, rot]
            # second sharp edge (the one after position 0)
            s2 = 1 + np.argmax(sh_r[:, 1:], axis=1)
            vv = vs[crm]
            a = x[nb_r[:, 0]]
            b = x[nb_r[np.arange(len(crm)), s2]]
            pos[vv] = (4.0 * x[vv] + a + b) / 6.0
            tu[vv] = 0.5 * (a - b)
            # cross tangent over the span of s2 faces starting at the first sharp edge
            # (faces rotate with the ring; on boundaries the ring starts at edge 0)
            frot = rot[:, :n] if not bnd else rot[:, :n]
            diag_r = diag[rows, np.minimum(frot, n - 1)]
            for span in np.unique(s2):
                sel = np.flatnonzero(s2 == span)
                vsel = vv[sel]
                X0 = x[vsel]
                E_ = x[nb_r[sel]]  # (m, ne, d)
                D_ = x[diag_r[sel]]  # (m, n, d) face i between ring edges i and i+1
                if span == 1:
                    tv[vsel] = 3.0 * (E_[:, 0] + E_[:, 1]) - 6.0 * X0
                elif span == 2:
                    tv[vsel] = (
                        -4.0 * X0 - E_[:, 0] + 4.0 * E_[:, 1] - E_[:, 2] + D_[:, 0] + D_[:, 1]
                    ) / 6.0
                else:
                    kk = float(span)
                    th = np.pi / kk
                    den = 1.0 / (kk * (3.0 + np.cos(th)))
                    R = (np.cos(th) + 1.0) / np.sin(th)
                    acc = 4.0 * R * (np.cos(th) - 1.0) * den * X0
                    acc += -R * (1.0 + 2.0 * np.cos(th)) * den * (E_[:, 0] + E_[:, span])
                    i = np.arange(span)
                    wf = (np.sin(i * th) + np.sin((i + 1) * th)) * den
                    acc += np.einsum("i,mid->md", wf, D_[:, :span])
                    ie = np.arange(1, span)
                    acc += np.einsum("i,mid->md", 4.0 * np.sin(ie * th) * den, E_[:, 1:span])
                    tv[vsel] = acc
    if d == 3:
        nrm = np.cross(tu, tv)
        ln = np.linalg.norm(nrm, axis=1, keepdims=True)
        normals = np.divide(nrm, ln, out=np.zeros_like(nrm), where=ln > 0)
    else:
        normals = np.zeros_like(tu)
    return LimitFrames(positions=pos, tangent_u=tu, tangent_v=tv, normals=normals, rule=rule)


def limit_positions(
    topology: Topology, points: np.ndarray, tags: Tags | None = None, boundary: str = "edge-only"
) -> np.ndarray:
    """Only the limit positions of :func:`limit_frames`."""
    return limit_frames(topology, points, tags, boundary).positions
