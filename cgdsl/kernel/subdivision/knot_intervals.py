"""Knot intervals on control meshes: names, validation, slots, rotations, epsilon arithmetic.

Shared by the non-uniform schemes of seed 18.7 (:mod:`.nonuniform` for Catmull-Clark and
the drivers, :mod:`.nu_doo_sabin`): intervals per edge (Catmull-Clark) or per face corner
*slot* (Doo-Sabin), validated once; the rotation of every face's corners into a canonical
order; and polynomials in a vanishing epsilon, so that zero intervals (creases, cusps) are
the limit of small ones (:func:`eps_lead`, :func:`eps_mul`).

Pure numpy; imports only :mod:`cgdsl.errors`, :mod:`cgdsl.kernel.arrays` and :mod:`.topology`.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from cgdsl.errors import (
    ParameterError,
)
from cgdsl.kernel.arrays import read_only
from cgdsl.kernel.subdivision.topology import Topology

__all__ = [
    "NU_CC",
    "NU_DS",
    "BOUNDARY_OPTIONS",
    "DS_BOUNDARY_OPTIONS",
    "check_edge_intervals",
    "check_slot_intervals",
    "check_weights",
    "corner_slot_intervals",
    "slot_corner_intervals",
]


NU_CC = "nu-catmull-clark"


NU_DS = "nu-doo-sabin"


BOUNDARY_OPTIONS = ("edge-only", "edge-and-corner")


DS_BOUNDARY_OPTIONS = ("chaikin", "none")


#: Tags.extra keys the registered rules read.
EDGE_KEY = "knot_intervals"


SLOT_KEY = "knot_slots"


CORNER_TAG_KEY = "corner_vertices"


#: Marks the tags of a refined level: its zero runs come from halving, not from the user,
#: so the rules take the epsilon limit instead of refusing them (``strict=False``).
REFINED_KEY = "nu_refined"


REFINED_FLAG = np.ones(1)


def check_edge_intervals(topology: Topology, intervals: Any | None) -> np.ndarray:
    """Validated NU Catmull-Clark intervals, one per edge (None -> all 1).

    Raises:
        ParameterError: wrong shape, NaN/inf or negative value (naming the edge).
    """
    E = topology.n_edges
    if intervals is None:
        return np.ones(E)
    d = np.asarray(intervals, dtype=np.float64)
    if d.shape != (E,):
        raise ParameterError(f"knot intervals: need one per edge ({E}), got shape {d.shape}")
    check_interval_values(d, topology, per_slot=False)
    return d


def check_slot_intervals(topology: Topology, intervals: Any | None) -> np.ndarray:
    """Validated NU Doo-Sabin intervals (E, 2): at vertex edges[e, k] along edge e."""
    E = topology.n_edges
    if intervals is None:
        return np.ones((E, 2))
    d = np.asarray(intervals, dtype=np.float64)
    if d.shape != (E, 2):
        raise ParameterError(
            f"knot intervals: need one per vertex per edge, shape ({E}, 2), got {d.shape}"
        )
    check_interval_values(d, topology, per_slot=True)
    return d


def check_interval_values(d: np.ndarray, topology: Topology, per_slot: bool) -> None:
    flat = d.ravel()
    bad = np.flatnonzero(~np.isfinite(flat) | (flat < 0))
    if len(bad):
        k = int(bad[0])
        e = k // 2 if per_slot else k
        a, b = (int(x) for x in topology.edges[e])
        where = f"at vertex {a if k % 2 == 0 else b} along edge ({a}, {b})" if per_slot else (
            f"on edge {e} ({a}, {b})"
        )
        what = "not finite" if not np.isfinite(flat[k]) else "negative"
        raise ParameterError(
            f"knot interval {where} is {what} ({flat[k]}); intervals must be finite and >= 0"
        )


def check_weights(weights: Any, n_vertices: int) -> np.ndarray:
    """Validated rational weights (V,): finite and > 0 (naming the first bad vertex)."""
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n_vertices,):
        raise ParameterError(f"weights: need one per vertex ({n_vertices}), got shape {w.shape}")
    bad = np.flatnonzero(~np.isfinite(w) | (w <= 0))
    if len(bad):
        raise ParameterError(
            f"weight of vertex {int(bad[0])} is {w[bad[0]]}; rational weights must be finite "
            "and > 0 (a zero or negative weight puts the point at infinity or flips it)"
        )
    return w


def corner_slot_intervals(
    topology: Topology, corner_intervals: Any, default: float = 1.0
) -> np.ndarray:
    """(H,) per-half-edge intervals (at each corner's vertex along its outgoing edge) to the
    (E, 2) slot form; slots without a half-edge (far ends of boundary edges) get ``default``."""
    t = topology
    c = np.asarray(corner_intervals, dtype=np.float64)
    if c.shape != (t.n_corners,):
        raise ParameterError(
            f"knot intervals: need one per half-edge ({t.n_corners}), got shape {c.shape}"
        )
    out = np.full(2 * t.n_edges, float(default))
    out[slot_out(t)] = c
    return out.reshape(-1, 2)


def slot_corner_intervals(topology: Topology, slots: np.ndarray) -> np.ndarray:
    """(E, 2) slot intervals to the (H,) per-half-edge form (inverse of the above)."""
    return np.asarray(slots, dtype=np.float64).ravel()[slot_out(topology)]


def slot_out(t: Topology) -> np.ndarray:
    """Slot of each half-edge at its start vertex (2 e + which end)."""
    return 2 * t.corner_edge + (t.face_vertices == t.edges[t.corner_edge, 1])


def slot_in(t: Topology) -> np.ndarray:
    """Slot of each half-edge at its end vertex."""
    return 2 * t.corner_edge + (t.face_vertices[t.corner_next] == t.edges[t.corner_edge, 1])


@dataclass(frozen=True, eq=False)
class SlotRotation:
    """Rotation of slots about their vertex, with phantom slots filling boundary gaps.

    Real slots are 0..2E-1, phantoms 2E..S-1. ``cw``/``ccw`` are total on all S slots.
    A phantom either mirrors one real slot (``ph_src >= 0``) or takes the mean of the
    interior slots at its vertex (``ph_src == -1``, ``ph_vertex``).
    """

    out: np.ndarray
    inn: np.ndarray
    cw: np.ndarray
    ccw: np.ndarray
    ph_src: np.ndarray
    ph_vertex: np.ndarray
    interior_slot: np.ndarray  # real slots of interior edges
    interior_slot_vertex: np.ndarray
    bnd_vertex: np.ndarray  # (B,) boundary vertices
    bnd_out_slot: np.ndarray  # (B,) slot of the boundary edge leaving the vertex
    bnd_in_slot: np.ndarray  # (B,) slot of the boundary edge arriving at the vertex

    def extend(self, slot_values: np.ndarray) -> np.ndarray:
        """Real slot values (2E,) -> values on all slots, phantoms filled in."""
        n_real = len(slot_values)
        V = int(self.ph_vertex.max()) + 1 if len(self.ph_vertex) else 0
        sums = np.bincount(
            self.interior_slot_vertex, weights=slot_values[self.interior_slot], minlength=V
        )
        cnt = np.bincount(self.interior_slot_vertex, minlength=V)
        mean = sums / np.maximum(cnt, 1)
        ph = np.where(
            self.ph_src >= 0,
            slot_values[np.maximum(self.ph_src, 0)],
            mean[self.ph_vertex] if V else 0.0,
        )
        out = np.empty(n_real + len(ph))
        out[:n_real] = slot_values
        out[n_real:] = ph
        return out

    def rot(self, slots: np.ndarray, k: int) -> np.ndarray:
        """Turn ``k`` edges clockwise (k > 0) or counter-clockwise (k < 0)."""
        step = self.cw if k > 0 else self.ccw
        for _ in range(abs(k)):
            slots = step[slots]
        return slots


_ROTATIONS: weakref.WeakKeyDictionary[Topology, SlotRotation] = weakref.WeakKeyDictionary()


def slot_rotation(t: Topology) -> SlotRotation:
    r = _ROTATIONS.get(t)
    if r is not None:
        return r
    E2 = 2 * t.n_edges
    out, inn = slot_out(t), slot_in(t)
    cw = np.full(E2, -1, dtype=np.int64)
    ccw = np.full(E2, -1, dtype=np.int64)
    # Turning counter-clockwise about v from v->w enters face(h) and meets its previous
    # edge u->v; turning clockwise from the edge u->v arriving at v meets next(h').
    ccw[out] = inn[t.corner_prev]
    cw[inn] = out[t.corner_next]
    slot_vertex = t.edges.ravel()
    no_cw = np.flatnonzero(cw < 0)  # boundary edge leaving v (gap on its clockwise side)
    no_ccw = np.flatnonzero(ccw < 0)  # boundary edge arriving at v
    V = t.n_vertices
    out_at = np.full(V, -1, dtype=np.int64)
    in_at = np.full(V, -1, dtype=np.int64)
    out_at[slot_vertex[no_cw]] = no_cw
    in_at[slot_vertex[no_ccw]] = no_ccw
    bnd = np.flatnonzero(out_at >= 0)
    b_out, b_in = out_at[bnd], in_at[bnd]
    one_face = t.vertex_face_count[bnd] == 1
    # One phantom per boundary vertex, two where a single face meets it (so that the
    # extended valence is 4 on a regular grid's boundary and at its corners).
    n_ph = np.where(one_face, 2, 1)
    first = (E2 + np.cumsum(n_ph) - n_ph).astype(np.int64)
    P = int(n_ph.sum())
    cw = np.concatenate([cw, np.full(P, -1, np.int64)])
    ccw = np.concatenate([ccw, np.full(P, -1, np.int64)])
    ph_src = np.full(P, -1, dtype=np.int64)
    ph_vertex = np.repeat(bnd, n_ph)
    # ccw order at v: ... -> b_in -> p1 (-> p2) -> b_out -> ...
    p1 = first
    last = first + n_ph - 1
    ccw[b_in] = p1
    cw[p1] = b_in
    ccw[last] = b_out
    cw[b_out] = last
    two = np.flatnonzero(one_face)
    ccw[p1[two]] = p1[two] + 1
    cw[p1[two] + 1] = p1[two]
    # Mirrors for the one-face case: p1 is opposite b_out, p2 opposite b_in.
    ph_src[p1[two] - E2] = b_out[two]
    ph_src[p1[two] + 1 - E2] = b_in[two]
    interior_edges = np.flatnonzero(~t.edge_is_boundary)
    interior_slot = np.concatenate([2 * interior_edges, 2 * interior_edges + 1])
    r = SlotRotation(
        out=read_only(out),
        inn=read_only(inn),
        cw=read_only(cw),
        ccw=read_only(ccw),
        ph_src=read_only(ph_src),
        ph_vertex=read_only(ph_vertex),
        interior_slot=read_only(interior_slot),
        interior_slot_vertex=read_only(slot_vertex[interior_slot]),
        bnd_vertex=read_only(bnd),
        bnd_out_slot=read_only(b_out),
        bnd_in_slot=read_only(b_in),
    )
    _ROTATIONS[t] = r
    return r


def eps_lead(groups: np.ndarray, n_groups: int, *coeffs: np.ndarray) -> np.ndarray:
    """Per item, the coefficient of the lowest order whose sum over its group is > 0."""
    s0 = np.bincount(groups, weights=coeffs[0], minlength=n_groups)
    if (s0 > 0).all():  # the usual case: the printed rule is defined everywhere
        return coeffs[0]
    out = np.zeros_like(coeffs[0])
    done = np.zeros(n_groups, dtype=bool)
    for c in coeffs:
        s = np.bincount(groups, weights=c, minlength=n_groups)
        use = (s > 0) & ~done
        pick = use[groups]
        out[pick] = c[pick]
        done |= use
    return out


def eps_mul(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]):
    return a[0] * b[0], a[0] * b[1] + a[1] * b[0], a[1] * b[1]


@dataclass(frozen=True, eq=False)
class NUStep:
    """One non-uniform refinement step.

    Attributes:
        topology: the fine topology.
        matrix: S, CSR (V_fine x V_coarse), rows sum to 1.
        intervals: fine knot intervals ((E_fine,) for NU CC, (E_fine, 2) for NU DS).
        corners: fine corner-vertex flags (V_fine,) bool (NU CC), or None.
    """

    topology: Topology
    matrix: sp.csr_matrix
    intervals: np.ndarray
    corners: np.ndarray | None = None
