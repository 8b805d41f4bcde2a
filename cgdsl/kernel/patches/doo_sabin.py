"""Doo-Sabin limit surfaces as B-spline patches: exact biquadratic nets and fitted corners.

Every valence-4 vertex whose four faces are quads is the centre of a 3x3 biquadratic net
(seed 18.6); :func:`doo_sabin_patches` packs them in the vertex lattice
(:func:`pack_regular_vertices`). The irregular regions are fitted on the dual mesh
(:func:`doo_sabin_dual_domains`: domains are the base vertices after one Doo-Sabin step)
with the Catmull-Clark fitter of :mod:`.fitting` (:func:`doo_sabin_limit_patches`).

Pure numpy/scipy; positions Cartesian (V, 3) or homogeneous (V, 4).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cgdsl.errors import GeometryError, ParameterError, TopologyError
from cgdsl.kernel.patches.exact import PatchLayout, corner_arrays, to_patch
from cgdsl.kernel.patches.fitting import (
    LimitPatches,
    LimitSamples,
    check_fit_inputs,
    fit_to_tolerance,
    padded_submesh,
    positive_weights,
    refuse_high_degree,
)

if TYPE_CHECKING:
    from cgdsl.kernel.subdivision.topology import Topology

__all__ = [
    "doo_sabin_regular_vertices",
    "doo_sabin_vertex_nets",
    "pack_regular_vertices",
    "doo_sabin_patches",
    "doo_sabin_dual_domains",
    "doo_sabin_limit_patches",
]


def doo_sabin_regular_vertices(topology) -> np.ndarray:
    """(V,) bool: interior vertices of valence 4 whose four faces are quads.

    Around such a vertex the Doo-Sabin limit is one biquadratic B-spline patch with the
    3x3 net of the vertex and its eight neighbours in the four quads.
    """
    t = topology
    quad_corner = (t.face_sizes == 4)[t.corner_face]
    all_quads = np.bincount(t.face_vertices, weights=~quad_corner, minlength=t.n_vertices) == 0
    return (~t.vertex_is_boundary) & (t.vertex_valence == 4) & all_quads


def doo_sabin_vertex_nets(
    topology, points: np.ndarray, vertices: np.ndarray, corners: np.ndarray | None = None
):
    """3x3 nets around regular vertices: (k, 3, 3, d), vertex at [1, 1].

    ``corners`` (k,) picks each vertex's frame: the corner's face holds net points
    [1,1], [2,1], [2,2], [1,2] (u along the corner's edge); default the first corner.
    """
    t = topology
    fv, nxt, prv, twin, _ = corner_arrays(t)
    P = np.asarray(points, dtype=float)
    vertices = np.asarray(vertices, dtype=np.int64)
    if corners is None:
        first = np.full(t.n_vertices, -1, dtype=np.int64)
        first[fv[::-1]] = np.arange(len(fv))[::-1]
        h = first[vertices]
    else:
        h = np.asarray(corners, dtype=np.int64)
    G = np.empty((len(vertices), 3, 3, P.shape[1]))
    # The four faces around v counter-clockwise (next face's corner = twin(prev(h))):
    # the corner's next / opposite / previous vertices map to net cells rotating by 90
    # degrees each step.
    cells = [
        ((2, 1), (2, 2), (1, 2)),
        ((1, 2), (0, 2), (0, 1)),
        ((0, 1), (0, 0), (1, 0)),
        ((1, 0), (2, 0), (2, 1)),
    ]
    G[:, 1, 1] = P[vertices]
    cur = h
    for k in range(4):
        a, b, c = cells[k]
        G[:, a[0], a[1]] = P[fv[nxt[cur]]]
        G[:, b[0], b[1]] = P[fv[nxt[nxt[cur]]]]
        G[:, c[0], c[1]] = P[fv[prv[cur]]]
        cur = twin[prv[cur]]
    return G


def pack_regular_vertices(
    topology, regular: np.ndarray, max_span: int | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Group Doo-Sabin-regular vertices into rectangular grids of the vertex lattice.

    Returns [(vertex grid (W, H), frame corner grid (W, H))]. A vertex's frame is one of
    its corners (u along the corner's edge, v towards the face's previous vertex); the
    next vertex along +u has frame next(twin(next h)), along +v twin(next(next h)).
    Greedy like :func:`pack_regular_faces` (rings stop at half their length); the
    blocks partition the regular vertices, so their patches tile the regular region.
    """
    t = topology
    fv, nxt, prv, tw, _ = corner_arrays(t)
    V = t.n_vertices
    used = ~np.asarray(regular, dtype=bool).copy()
    first = np.full(V, -1, dtype=np.int64)
    first[fv[::-1]] = np.arange(len(fv))[::-1]
    cap = max_span if max_span is not None else V

    def step(h: np.ndarray, direction: int) -> np.ndarray:
        """Frame corners of the next vertices along +u (0) or +v (1); -1 if none."""
        if direction == 0:
            a = tw[nxt[h]]
            return np.where(a >= 0, nxt[np.maximum(a, 0)], -1)
        return tw[nxt[nxt[h]]]

    def ring(h0: int, direction: int) -> int | None:
        h = np.array([h0])
        for n in range(1, V + 1):
            h = step(h, direction)
            if h[0] < 0 or used[fv[h[0]]] and fv[h[0]] != fv[h0]:
                return None
            if fv[h[0]] == fv[h0]:
                return n
        return None

    def grow(h0: int) -> np.ndarray:
        """The block of frame corners grown from h0 (``used`` is only read)."""
        taken = used.copy()
        row = [h0]
        taken[fv[h0]] = True
        lim = cap
        r = ring(h0, 0)
        if r is not None:
            lim = min(lim, (r + 1) // 2)
        while len(row) < lim:
            nh = int(step(np.array([row[-1]]), 0)[0])
            if nh < 0 or taken[fv[nh]]:
                break
            row.append(nh)
            taken[fv[nh]] = True
        rows = [np.array(row)]
        lim = cap
        r = ring(h0, 1)
        if r is not None:
            lim = min(lim, (r + 1) // 2)
        while len(rows) < lim:
            nh = step(rows[-1], 1)
            if (nh < 0).any():
                break
            vs = fv[nh]
            if taken[vs].any() or len(np.unique(vs)) < len(vs):
                break
            if len(nh) > 1 and not np.array_equal(step(nh[:-1], 0), nh[1:]):
                break
            rows.append(nh)
            taken[vs] = True
        return np.stack(rows, axis=1)

    blocks: list[tuple[np.ndarray, np.ndarray]] = []
    for seed in range(V):
        if used[seed]:
            continue
        # Try the seed's four frames and keep the largest block.
        h, best = int(first[seed]), None
        for _ in range(int(t.vertex_face_count[seed])):
            cand = grow(h)
            if best is None or cand.size > best.size:
                best = cand
            h = int(tw[prv[h]])
            if h < 0:
                break
        used[fv[best]] = True
        blocks.append((fv[best], best))
    return blocks


def doo_sabin_patches(
    topology, points: np.ndarray, max_span: int | None = None,
    weights: np.ndarray | None = None,
) -> PatchLayout:
    """Exact biquadratic patches of a Doo-Sabin limit surface, packed.

    Around a regular vertex (interior, valence 4, four quads) the limit is the
    biquadratic B-spline of its 3x3 net; vertices forming a grid share one patch with
    the (W+2) x (H+2) net (C1 joins). ``faces`` of a patch holds its vertex grid,
    ``face_patch`` is per *vertex*, ``irregular_faces`` lists the irregular *vertices*.
    With ``weights`` (rational Doo-Sabin: the scheme on (w P, w), projected) the
    patches are the rational biquadratics of the homogeneous nets.
    """
    P = np.asarray(points, dtype=float)
    if not np.isfinite(P).all():
        raise GeometryError("cage has non-finite vertices")
    reg = doo_sabin_regular_vertices(topology)
    w = np.ones(len(P)) if weights is None else np.asarray(weights, dtype=float)
    Ph = np.concatenate([P * w[:, None], w[:, None]], axis=1)
    patches = []
    vp = np.full(topology.n_vertices, -1, dtype=np.int64)
    for vgrid, cgrid in pack_regular_vertices(topology, reg, max_span):
        W, H = vgrid.shape
        nets = doo_sabin_vertex_nets(topology, Ph, vgrid.ravel(), cgrid.ravel())
        g = nets.reshape(W, H, 3, 3, 4)
        net = np.empty((W + 2, H + 2, 4))
        for i in range(3):
            for j in range(3):
                net[i : i + W, j : j + H] = g[:, :, i, j]
        vp[vgrid.ravel()] = len(patches)
        patches.append(to_patch(net, 2, vgrid, exact=True))
    return PatchLayout(patches=tuple(patches), irregular_faces=np.flatnonzero(~reg), face_patch=vp)


def _ring_next(topology, corners: np.ndarray) -> np.ndarray:
    """The corner after each of ``corners`` counter-clockwise round its vertex
    (``twin(prev(h))``), -1 past a boundary."""
    return topology.corner_twin[topology.corner_prev[corners]]


def first_corners(topology) -> np.ndarray:
    """(V,) the lowest corner at each vertex."""
    first = np.full(topology.n_vertices, -1, dtype=np.int64)
    first[topology.face_vertices[::-1]] = np.arange(topology.n_corners)[::-1]
    return first


def _vertex_rings4(topology, corners: np.ndarray) -> np.ndarray:
    """(k, 4) the four corners round valence-4 vertices, from ``corners`` on (ccw)."""
    ring = [np.asarray(corners, dtype=np.int64)]
    for _ in range(3):
        ring.append(_ring_next(topology, ring[-1]))
    return np.stack(ring, axis=1)


def doo_sabin_dual_domains(topology) -> Topology:
    """The quad mesh whose faces are the patch domains of a Doo-Sabin base mesh.

    Every vertex v of a closed mesh whose vertices all have valence 4 owns one
    biquadratic-like patch; its domain is a quad whose corners are the limit points of
    v's four faces (their centroids) and whose sides are v's four edges, shared with the
    patches at the other ends. So the domains form the dual mesh: dual face v =
    ``[face(h), face(next h), face(next^2 h), face(next^3 h)]``, h the first corner at v
    and next the counter-clockwise ring step; dual vertex = base face, dual edge = base
    edge. Corner c of dual face v sits at parameter (0,0), (1,0), (1,1), (0,1).
    """
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    if not topology.is_closed or not (topology.vertex_valence == 4).all():
        raise TopologyError(
            "the Doo-Sabin patch domains need a closed base mesh of valence-4 vertices "
            "(refine once first)"
        )
    ring = _vertex_rings4(topology, first_corners(topology))
    V = topology.n_vertices
    return topology_from_faces(
        np.arange(0, 4 * V + 1, 4, dtype=np.int64),
        topology.corner_face[ring].ravel(),
        n_vertices=topology.n_faces,
    )


def _ds_track_cells(topology, steps, corners: np.ndarray) -> np.ndarray:
    """Follow Doo-Sabin domains through refinement steps: (k, N, N) frame corners.

    A domain is a valence-4 vertex with a frame corner c (its face at the domain's
    (0, 0), the next ones counter-clockwise at (1, 0), (1, 1), (0, 1)). One
    :func:`dual_split` step makes its four corners c_j = next^j(c) fine vertices (fine
    vertex h is coarse corner h), tiling quadrant j; the fine F-face of face(c_j) holds
    the domain corner j (same centroid), and the ring of fine vertex h starts at its
    F-face corner, fine corner h; so the frame of child j is next^(-j mod 4) of fine
    corner c_j. Cell [a, b] at level L covers [a, a+1] x [b, b+1] / 2^L.
    """
    C = np.asarray(corners, dtype=np.int64).reshape(-1, 1, 1)
    k = C.shape[0]
    quadrant = [(0, 0), (1, 0), (1, 1), (0, 1)]
    topo = topology
    for step in steps:
        fine = step.topology
        n = C.shape[1]
        C2 = np.empty((k, 2 * n, 2 * n), dtype=np.int64)
        cj = C
        for j, (a, b) in enumerate(quadrant):
            fc = cj
            for _ in range((-j) % 4):
                fc = _ring_next(fine, fc)
            C2[:, a::2, b::2] = fc
            cj = _ring_next(topo, cj)
        if (C2 < 0).any():
            raise TopologyError("a Doo-Sabin domain reaches the boundary of the mesh")
        C, topo = C2, fine
    return C


def sample_doo_sabin(topology, points, corners: np.ndarray, levels: int) -> LimitSamples:
    """Refine ``levels`` Doo-Sabin steps; exact limit data over the domains of the
    valence-4 vertices with frame ``corners``: face centroids on the (N+1)^2 dyadic grid
    and the biquadratic nets of the regular fine vertices."""
    from cgdsl.kernel.subdivision.refine import refine_levels

    steps = refine_levels(topology, "doo-sabin", levels)
    fine_t = steps[-1].topology
    X = np.asarray(points, dtype=float)
    for st in steps:
        X = st.matrix @ X
    C = _ds_track_cells(topology, steps, corners)
    k, N = C.shape[0], C.shape[1]
    fv, cf = fine_t.face_vertices, fine_t.corner_face
    off = fine_t.face_offsets
    # Every centroid of a face without a boundary edge is a limit point.
    centroid = np.add.reduceat(X[fv], off[:-1], axis=0) / fine_t.face_sizes[:, None]
    c1 = _ring_next(fine_t, C)
    c2 = _ring_next(fine_t, c1)
    c3 = _ring_next(fine_t, c2)
    G = np.empty((k, N + 1, N + 1), dtype=np.int64)
    G[:, :-1, :-1] = cf[C]
    G[:, 1:, :-1] = cf[c1]
    G[:, 1:, 1:] = cf[c2]
    G[:, :-1, 1:] = cf[c3]
    reg = doo_sabin_regular_vertices(fine_t)[fv[C]].ravel()
    # doo_sabin_vertex_nets puts its corner's face at net [1..2, 1..2] (+u, +v): the
    # cell's face at (1, 1), next^2 of the frame corner.
    nets = doo_sabin_vertex_nets(fine_t, X, fv[C].ravel()[reg], c2.ravel()[reg])
    ci, cj = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    return LimitSamples(
        N=N,
        grid=centroid[G],
        nets=nets,
        ci=np.broadcast_to(ci, (k, N, N)).ravel()[reg],
        cj=np.broadcast_to(cj, (k, N, N)).ravel()[reg],
        dom=np.repeat(np.arange(k), N * N)[reg],
        degree=2,
    )


def doo_sabin_limit_patches(
    topology,
    points: np.ndarray,
    tol: float | None = None,
    max_span: int | None = None,
    sample_levels: int | None = None,
    max_segments: int = 32,
    max_angle_deg: float = 0.5,
    best_effort: bool = False,
    weights: np.ndarray | None = None,
) -> LimitPatches:
    """B-spline patches for the whole Doo-Sabin limit surface of a closed cage.

    After one Doo-Sabin step (none when every vertex already has valence 4) every
    vertex v of the base mesh has valence 4 and owns one patch: its domain is a quad
    with corners at the centroids of v's four faces (limit points) and sides along
    v's four edges (:func:`doo_sabin_dual_domains`). Regular vertices (four quads)
    give exact packed biquadratic patches (:func:`doo_sabin_patches`); the others
    (next to an n-gon of the base mesh, whose centroid is an extraordinary point) are
    fitted with clamped bicubic patches exactly as Catmull-Clark's irregular faces are
    (:func:`catmull_clark_limit_patches`), on the dual mesh: samples are the
    centroids of the fine faces on the domain's (2^L + 1)^2 dyadic grid (exact limit
    points) and exact points and tangents of the regular fine vertices' biquadratic
    patches; boundary curves are fitted once per base edge and shared; knot spans
    double until the deviation, measured one level deeper, is at most ``tol``
    (default 1e-3 of the bounding-box diagonal) and the G1 gap between neighbouring
    faces at most ``max_angle_deg`` (best effort; :mod:`.boundary_gaps`). A rational
    cage (``weights``) is sampled and fitted in homogeneous 4D, as Catmull-Clark's is:
    exact patches are rational biquadratics, fitted ones rational bicubics (positive
    weights, else a GeometryError); deviation and G1 gap are measured in 3D.

    Returns:
        :class:`LimitPatches`; ``fitted_faces`` are base *vertices*, ``base_levels``
        the Doo-Sabin steps to the base mesh.

    Raises:
        ParameterError: bad arguments; GeometryError: the tolerance was not reached,
        an open cage with irregular vertices (its boundary patches are not fitted),
        a face or valence above :data:`MAX_FIT_DEGREE`.
    """
    from cgdsl.kernel.subdivision.refine import Tags, refine_levels

    P, tol = check_fit_inputs(topology, points, tol, max_segments)
    if sample_levels is not None and not 1 <= int(sample_levels) <= 8:
        raise ParameterError(f"sample_levels must be in 1..8, got {sample_levels}")
    w = None
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (len(P),) or not np.isfinite(w).all() or (w <= 0).any():
            raise ParameterError("weights must be one positive finite number per vertex")
    regular = doo_sabin_regular_vertices(topology)
    if regular.all():
        layout = doo_sabin_patches(topology, P, max_span, weights=w)
        return LimitPatches(layout.patches, (), np.zeros(0, np.int64), 0, 0, 0, 0.0, 0.0, 0)
    if not topology.is_closed:
        v = int(np.flatnonzero(~regular)[0])
        raise GeometryError(
            f"exact STEP of Doo-Sabin: the cage is open and {int((~regular).sum())} vertices "
            f"(first: vertex {v}) have no exact patch; only closed Doo-Sabin cages are fitted "
            "so far (export with faceted=true)"
        )
    refuse_high_degree(topology)
    # Rational cages: Doo-Sabin on (w P, w); every rule, centroid and net is linear, so
    # the 4D data are the homogeneous limit and their fit a rational patch.
    Ph = P if w is None else np.concatenate([P * w[:, None], w[:, None]], axis=1)
    base_t, base_levels = topology, 0
    if not (topology.vertex_valence == 4).all():
        (step0,) = refine_levels(topology, "doo-sabin", 1)
        base_t, Ph, base_levels = step0.topology, step0.matrix @ Ph, 1
    Pb = Ph if w is None else Ph[:, :3] / Ph[:, 3:4]
    wb = None if w is None else Ph[:, 3]
    layout = doo_sabin_patches(base_t, Pb, max_span, weights=wb)
    irr = layout.irregular_faces  # base vertices without an exact patch
    dual_t = doo_sabin_dual_domains(base_t)
    frame = first_corners(base_t)[irr]
    ring = _vertex_rings4(base_t, frame)
    cf = base_t.corner_face
    # The limit over a domain depends on the vertex's four faces; two more rings keep
    # the submesh's own boundary rule away from them (as for Catmull-Clark).
    sel = np.concatenate([cf[frame], cf[ring].ravel()])
    sub_t, sub_P, _, sub_sel = padded_submesh(base_t, Ph, Tags(), sel)
    k = len(irr)
    sub_frame = sub_t.face_offsets[sub_sel[:k]] + (frame - base_t.face_offsets[cf[frame]])
    if sample_levels is None:
        L = 4 if sub_t.n_faces * 4**5 <= 2_000_000 else 3
    else:
        L = int(sample_levels)
    max_level = max(L, min(6, int(np.log(8e6 / sub_t.n_faces) / np.log(4)) - 1))
    fitted, dev, gap, segments, L, n_checks = fit_to_tolerance(
        lambda lv: sample_doo_sabin(sub_t, sub_P, sub_frame, lv),
        dual_t, irr, L, max_level, tol, max_segments, max_angle_deg,
    )
    if not positive_weights(fitted):
        lo = min(float(p.weights.min()) for p in fitted)
        raise GeometryError(
            f"the rational fit of the {k} irregular Doo-Sabin patches has a non-positive "
            f"pole weight ({lo:.3g}) at {segments} knot spans on {L} sample levels: the "
            f"cage's weights range from {float(w.min()):.3g} to {float(w.max()):.3g}; use "
            "weights closer to each other, or export this surface faceted"
        )
    if dev > tol and not best_effort:
        raise GeometryError(
            f"could not approximate the {k} irregular Doo-Sabin patches to tol {tol:.3g}: "
            f"{segments} knot spans on {L} sample levels reach {dev:.3g}; raise tol, or "
            "export this surface faceted"
        )
    return LimitPatches(
        exact=layout.patches,
        fitted=tuple(fitted),
        fitted_faces=irr,
        base_levels=base_levels,
        sample_levels=L,
        segments=segments,
        max_deviation=float(dev),
        max_normal_gap_deg=float(gap),
        check_points=n_checks,
    )
