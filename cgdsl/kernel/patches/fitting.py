"""Fitted B-spline patches for the faces of a limit surface that have no exact patch.

Faces next to extraordinary vertices, darts and semi-sharp creases are fitted by
:func:`catmull_clark_limit_patches` to exact limit samples (:class:`LimitSamples`, from
refinement tracked face by face) with a measured deviation and normal gap, refining the
knot spans until the tolerance is met (:func:`fit_to_tolerance`). The same machinery fits
Doo-Sabin (:mod:`.doo_sabin`) and non-uniform Catmull-Clark (:mod:`.nonuniform`) regions.

Pure numpy/scipy; positions Cartesian (V, 3) or homogeneous (V, 4).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cgdsl.errors import GeometryError, ParameterError, TopologyError
from cgdsl.kernel.patches.boundary_gaps import domain_sides, normal_gap
from cgdsl.kernel.patches.corner_maps import corner_exponents, face_map
from cgdsl.kernel.patches.exact import (
    BSplinePatch,
    catmull_clark_face_nets,
    catmull_clark_patches,
    catmull_clark_regular_faces,
    corner_arrays,
)
from cgdsl.kernel.patches.knots import bspline_basis, graded_knots

if TYPE_CHECKING:
    pass

__all__ = [
    "limit_positions_cc",
    "limit_positions_sharp",
    "LimitPatches",
    "catmull_clark_limit_patches",
]


def limit_positions_cc(topology, points: np.ndarray) -> np.ndarray:
    """Catmull-Clark limit positions of the vertices of an all-quad closed mesh.

    (18.6.12): c1 = (n^2 v + 4 sum e_j + sum f_j) / (n (n + 5)), e_j the neighbours,
    f_j the diagonal vertices of the quads at v. Vectorized over corners.
    """
    t = topology
    if not (t.face_sizes == 4).all():
        raise TopologyError("limit_positions_cc needs an all-quad mesh (refine once first)")
    if not t.is_closed:
        raise TopologyError("limit_positions_cc handles closed meshes only")
    P = np.asarray(points, dtype=float)
    fv, nxt, prv, _, _ = corner_arrays(t)
    n = t.vertex_valence.astype(float)
    acc = (n**2)[:, None] * P
    # Each corner contributes its next vertex (an edge neighbour, once per edge since the
    # mesh is closed) and its diagonal vertex.
    np.add.at(acc, fv, 4 * P[fv[nxt]] + P[fv[nxt[nxt]]])
    return acc / (n * (n + 5))[:, None]


def limit_positions_sharp(
    topology, points: np.ndarray, edge_sharp: np.ndarray, vertex_corner: np.ndarray
) -> np.ndarray:
    """Catmull-Clark limit positions of an all-quad mesh with infinitely sharp features.

    Smooth vertices and darts (fewer than two sharp edges): (18.6.12). Crease vertices
    (exactly two sharp edges, boundary edges included): the cubic B-spline curve limit
    (a + 4 v + b) / 6 along the two sharp edges. Corners (tagged, or three or more sharp
    edges): the vertex itself.
    """
    t = topology
    if not (t.face_sizes == 4).all():
        raise TopologyError("limit positions need an all-quad mesh (refine once first)")
    P = np.asarray(points, dtype=float)
    fv, nxt, _, _, _ = corner_arrays(t)
    n = t.vertex_valence.astype(float)
    smooth = (n**2)[:, None] * P
    np.add.at(smooth, fv, 4 * P[fv[nxt]] + P[fv[nxt[nxt]]])
    # On a boundary the corner walk misses the edge whose only face is on the other side;
    # those vertices use the crease/corner rules below, so the smooth value is unused.
    smooth /= (n * (n + 5))[:, None]
    se = t.edges[edge_sharp]
    n_sharp = np.bincount(se.ravel(), minlength=t.n_vertices)
    crease_sum = np.zeros_like(P)
    np.add.at(crease_sum, se[:, 0], P[se[:, 1]])
    np.add.at(crease_sum, se[:, 1], P[se[:, 0]])
    crease = (crease_sum + 4 * P) / 6
    out = np.where((n_sharp == 2)[:, None], crease, smooth)
    corner = vertex_corner | (n_sharp >= 3)
    return np.where(corner[:, None], P, out)


@dataclass(frozen=True, eq=False)
class LimitPatches:
    """Exact and fitted B-spline patches covering a Catmull-Clark limit surface.

    Attributes:
        exact: packed exact patches (parameter domain: faces of the *base* mesh).
        fitted: one fitted bicubic patch per irregular base face, domain [0, 1]^2
            (rational when the cage has weights).
        fitted_faces: (k,) the base face of each fitted patch.
        base_levels: Catmull-Clark steps from the cage to the base mesh (0, or 1 when the
            cage has non-quad faces).
        sample_levels: further steps used to sample the true limit over irregular faces.
        segments: knot spans per direction of each fitted patch.
        max_deviation: largest distance between a fitted patch and the true limit over
            the check points (exact limit positions at dyadic parameters and exact
            evaluations of the regular sub-patches); 0 when nothing is fitted.
        max_normal_gap_deg: the G1 gap: largest angle between the normals of the two
            faces meeting on a fitted patch's side (both patches evaluated at the same
            points where both are fitted; the exact limit normal where the neighbour is
            exact), see :mod:`.boundary_gaps`.
        check_points: how many points the deviation was measured at.
    """

    exact: tuple[BSplinePatch, ...]
    fitted: tuple[BSplinePatch, ...]
    fitted_faces: np.ndarray
    base_levels: int
    sample_levels: int
    segments: int
    max_deviation: float
    max_normal_gap_deg: float
    check_points: int


def tags_for(topology, crease_edges, crease_sharpness, corner_vertices, corner_sharpness):
    from cgdsl.kernel.subdivision.refine import Tags

    es = None
    if crease_edges is not None and len(crease_edges):
        es = np.zeros(topology.n_edges)
        eid = topology.edge_index(np.asarray(crease_edges, dtype=np.int64))
        if (eid < 0).any():
            raise TopologyError("a crease edge is not an edge of the mesh")
        es[eid] = np.asarray(crease_sharpness, dtype=float)
    vs = None
    if corner_vertices is not None and len(corner_vertices):
        vs = np.zeros(topology.n_vertices)
        vs[np.asarray(corner_vertices, dtype=np.int64)] = np.asarray(corner_sharpness, dtype=float)
    return Tags(edge_sharpness=es, vertex_sharpness=vs)


def crease_lists(topology, tags):
    """Tags -> (crease_edges, crease_sharpness, corner_vertices, corner_sharpness)."""
    ce = cs = cv = cvs = None
    if tags.edge_sharpness is not None:
        m = tags.edge_sharpness > 0
        ce, cs = (
            topology.edges[m],
            np.where(tags.edge_sharpness[m] >= 10, np.inf, tags.edge_sharpness[m]),
        )
    if tags.vertex_sharpness is not None:
        m = tags.vertex_sharpness > 0
        cv = np.flatnonzero(m)
        cvs = np.where(tags.vertex_sharpness[m] >= 10, np.inf, tags.vertex_sharpness[m])
    return ce, cs, cv, cvs


def track_grids(steps, base_topology, faces: np.ndarray):
    """Follow base faces through refinement steps.

    Returns (vertex grid (k, n+1, n+1) of fine vertex ids, cell faces (k, n, n), cell
    rotations (k, n, n)) at the last level, n = 2^levels; grid [a, b] is the point at
    parameter (a / n, b / n) of the base face (corner 0 at (0, 0), counter-clockwise).
    """
    t = base_topology
    k = len(faces)
    off = t.face_offsets
    fv = t.face_vertices
    G = np.empty((k, 2, 2), dtype=np.int64)
    h0 = off[faces]
    G[:, 0, 0] = fv[h0]
    G[:, 1, 0] = fv[h0 + 1]
    G[:, 1, 1] = fv[h0 + 2]
    G[:, 0, 1] = fv[h0 + 3]
    cell = faces.reshape(k, 1, 1).astype(np.int64)
    rot = np.zeros((k, 1, 1), dtype=np.int64)
    topo = t
    # Sub-cell (i, j) of a cell with rotation r is the child of corner r + c, and its own
    # corner 0 sits at the sub-cell's grid position given by child_rot (quad_split order:
    # child of corner h = [vertex, edge(h), face, edge(prev h)]).
    sub = [((0, 0), 0, 0), ((1, 0), 1, 3), ((1, 1), 2, 2), ((0, 1), 3, 1)]
    for step in steps:
        m = step.maps
        n = G.shape[1] - 1
        N = 2 * n
        G2 = np.empty((k, N + 1, N + 1), dtype=np.int64)
        G2[:, ::2, ::2] = m.vertex_point[G]
        a = np.stack([G[:, :-1, :], G[:, 1:, :]], axis=-1).reshape(-1, 2)
        G2[:, 1::2, ::2] = m.edge_point[topo.edge_index(a)].reshape(k, n, n + 1)
        b = np.stack([G[:, :, :-1], G[:, :, 1:]], axis=-1).reshape(-1, 2)
        G2[:, ::2, 1::2] = m.edge_point[topo.edge_index(b)].reshape(k, n + 1, n)
        G2[:, 1::2, 1::2] = m.face_point[cell]
        cell2 = np.empty((k, N, N), dtype=np.int64)
        rot2 = np.empty((k, N, N), dtype=np.int64)
        o = topo.face_offsets[cell]
        for (i, j), c, cr in sub:
            cell2[:, i::2, j::2] = o + (rot + c) % 4
            rot2[:, i::2, j::2] = cr
        G, cell, rot = G2, cell2, rot2
        topo = step.topology
    return G, cell, rot


#: Largest face degree or vertex valence the limit-patch fitting takes (see
#: catmull_clark_limit_patches): beyond it the fit's memory and time explode.
MAX_FIT_DEGREE = 16


def positive_weights(patches) -> bool:
    """Every rational patch has positive pole weights (so its w > 0 everywhere)."""
    return all(p.weights is None or bool((p.weights > 0).all()) for p in patches)


def check_fit_inputs(topology, points, tol, max_segments) -> tuple[np.ndarray, float]:
    """Checked (V, 3) points and the tolerance (default 1e-3 of the bounding-box
    diagonal) for the limit-patch fitters."""
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) != topology.n_vertices:
        raise ParameterError(f"points must be ({topology.n_vertices}, 3), got {P.shape}")
    if not np.isfinite(P).all():
        bad = int(np.flatnonzero(~np.isfinite(P).all(axis=1))[0])
        raise GeometryError(f"vertex {bad} is not finite")
    if tol is None:
        # hypot: the diagonal of a 1e300 cage does not overflow to INF
        tol = 1e-3 * float(np.hypot.reduce(P.max(axis=0) - P.min(axis=0)))
    if not (np.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a positive number, got {tol}")
    if max_segments < 1 or max_segments > 256:
        raise ParameterError(f"max_segments must be in 1..256, got {max_segments}")
    return P, float(tol)


def refuse_high_degree(topology) -> None:
    """Fitting cost grows with the size of the extraordinary neighbourhoods (measured: a
    40-valent fan took 32 s and 3.6 GB before failing): refuse such cages up front."""
    worst_face = int(topology.face_sizes.max())
    worst_valence = int(topology.vertex_valence.max())
    if worst_face > MAX_FIT_DEGREE or worst_valence > MAX_FIT_DEGREE:
        what = (
            f"a face of {worst_face} corners"
            if worst_face > MAX_FIT_DEGREE
            else f"a vertex of valence {worst_valence}"
        )
        raise GeometryError(
            f"exact STEP: the cage has {what}; fitting limit patches is limited to "
            f"{MAX_FIT_DEGREE}; export it with faceted=true (or faceted_fallback=true)"
        )


def catmull_clark_limit_patches(
    topology,
    points: np.ndarray,
    crease_edges: np.ndarray | None = None,
    crease_sharpness: np.ndarray | None = None,
    corner_vertices: np.ndarray | None = None,
    corner_sharpness: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    boundary: str = "edge-only",
    tol: float | None = None,
    max_span: int | None = None,
    sample_levels: int | None = None,
    max_segments: int = 32,
    max_angle_deg: float = 0.5,
    best_effort: bool = False,
) -> LimitPatches:
    """B-spline patches for the whole Catmull-Clark limit surface of a cage.

    Regular faces give exact packed patches (:func:`catmull_clark_patches`). Irregular
    faces (next to extraordinary vertices, semi-sharp creases, darts, edge-only
    corners) are each fitted with one clamped bicubic patch with uniform knots:

    * samples: a submesh of the irregular faces plus two rings is refined
      ``sample_levels`` (L) times; the exact limit positions of its vertices (dyadic
      parameters) and exact points and tangents of its regular sub-patches are the
      data (``tests`` check that padding does not change them);
    * boundary curves first, one per cage edge and shared by the faces on both sides
      (so neighbours meet without gaps; along an edge between two valence-4 vertices
      the true curve is one cubic and the fit reproduces it to rounding), then the
      interior poles by least squares to the points and tangents, boundary fixed;
    * checks: the deviation is measured one level deeper (L + 1), at dyadic limit
      points and at other offsets in the regular sub-patches, so the cells at the
      extraordinary corners are measured inside too; the G1 gap (normal angle between
      the two faces on a side, :mod:`.boundary_gaps`) is measured along every fitted
      face's boundary.

    Knot spans double (at most half the sample cells a side) until the deviation is at
    most ``tol`` (default 1e-3 of the cage's bounding-box diagonal) and the G1 gap at
    most ``max_angle_deg`` (best effort: only the distance is a hard requirement); if
    the spans run out, L grows (up to 6) for either. When the cage has non-quad
    faces, one Catmull-Clark step first makes the base mesh. A rational cage
    (``weights``) is sampled and fitted in homogeneous 4D (rational Catmull-Clark is
    Catmull-Clark on (w P, w), projected): the fitted patches are rational bicubics
    (positive weights, else a GeometryError), boundary curves along edges between
    valence-4 vertices reproduce the exact rational neighbours', and the deviation and
    normal angle are measured in 3D. With ``best_effort`` an
    unreached tolerance returns the best fit (its ``max_deviation`` says how far it is)
    instead of raising: for queries that add that distance to their error bound.

    Raises:
        ParameterError: bad arguments (shapes, tol, weights, levels);
        GeometryError: the tolerance was not reached (the message says what was) and
            ``best_effort`` is false.
    """
    from cgdsl.kernel.subdivision.refine import refine_levels

    P, tol = check_fit_inputs(topology, points, tol, max_segments)
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (len(P),) or not np.isfinite(w).all() or (w <= 0).any():
            raise ParameterError("weights must be one positive finite number per vertex")
    refuse_high_degree(topology)
    tags = tags_for(topology, crease_edges, crease_sharpness, corner_vertices, corner_sharpness)
    base_t, base_tags, base_levels = topology, tags, 0
    Ph = P if weights is None else np.concatenate([P * w[:, None], w[:, None]], axis=1)
    if not (topology.face_sizes == 4).all():
        (step0,) = refine_levels(topology, "catmull-clark", 1, tags, boundary=boundary)
        base_t, base_tags, base_levels = step0.topology, step0.tags, 1
        Ph = step0.matrix @ Ph
    ce, cs, cv, cvs = crease_lists(base_t, base_tags)
    Pb = Ph[:, :3] / Ph[:, 3:4] if Ph.shape[1] == 4 else Ph
    bw = None if Ph.shape[1] == 3 else Ph[:, 3]
    layout = catmull_clark_patches(
        base_t, Pb, ce, cs, cv, cvs, weights=bw, max_span=max_span, boundary=boundary
    )
    irr = layout.irregular_faces
    if len(irr) == 0:
        return LimitPatches(
            layout.patches, (), np.zeros(0, np.int64), base_levels, 0, 0, 0.0, 0.0, 0
        )
    # Sharpness decays by one per level: sample deeper than the largest finite one.
    finite = cs[np.isfinite(cs)] if cs is not None else np.zeros(0)
    # Rational cages are sampled and fitted in homogeneous 4D (x w, y w, z w, w): the
    # refinement, the limit stencils and the regular sub-cell nets are all linear, so
    # the 4D data are the exact Catmull-Clark limit of the homogeneous cage, and a
    # polynomial bicubic fit of them is a rational bicubic patch in 3D.
    sub_t, sub_P, sub_tags, sub_irr = padded_submesh(base_t, Ph, base_tags, irr)
    if sample_levels is None:
        # 16 x 16 sample cells per irregular face (checked on 32 x 32) unless the padded
        # submesh is large: its check level would have sub_faces * 4^(L+1) faces.
        L = 4 if sub_t.n_faces * 4**5 <= 2_000_000 else 3
        if len(finite):
            L = max(L, int(np.ceil(finite.max())) + 1)
    else:
        L = int(sample_levels)
        if not 1 <= L <= 8:
            raise ParameterError(f"sample_levels must be in 1..8, got {sample_levels}")
    k = len(irr)
    # Deeper levels only while the check level stays within a few million faces.
    max_level = max(L, min(6, int(np.log(8e6 / sub_t.n_faces) / np.log(4)) - 1))
    fitted, dev, gap, segments, L, n_checks = fit_to_tolerance(
        lambda lv: sample_irregular(sub_t, sub_P, sub_tags, boundary, sub_irr, lv),
        base_t, irr, L, max_level, tol, max_segments, max_angle_deg,
        corner_alpha=_cc_corner_alpha(base_t, ce, cs, cv),
        creases=None if ce is None else base_t.edge_index(
            np.asarray(ce, dtype=np.int64).reshape(-1, 2)[np.isinf(cs)]),
    )
    if not positive_weights(fitted):
        # The limit's w is positive (a convex combination of the cage's weights), but
        # with weights of very different sizes the fit of it need not be: such a patch
        # would have poles, so it is refused even with best_effort.
        lo = min(float(p.weights.min()) for p in fitted)
        raise GeometryError(
            f"the rational fit of the {k} irregular faces has a non-positive pole weight "
            f"({lo:.3g}) at {segments} knot spans on {L} sample levels: the cage's weights "
            f"range from {float(w.min()):.3g} to {float(w.max()):.3g}; use weights closer "
            "to each other, or export this surface faceted"
        )
    if dev > tol and not best_effort:
        raise GeometryError(
            f"could not approximate the {k} irregular faces to tol {tol:.3g}: "
            f"{segments} knot spans on {L} sample levels reach {dev:.3g}; raise tol, or "
            f"export this surface faceted ({fit_hint(base_t, ce, cs, cv, cvs)})"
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


def fit_hint(base_t, crease_edges, crease_sharpness, corner_vertices, corner_sharpness) -> str:
    """Why a Catmull-Clark fit converges slowly, naming only what the mesh has: sharp
    corners tagged on smooth edges, semi-sharp creases, extraordinary vertices."""
    parts = []
    sharp_v = np.zeros(base_t.n_vertices, dtype=bool)
    if crease_edges is not None and len(crease_edges):
        ce = np.asarray(crease_edges, dtype=np.int64).reshape(-1, 2)
        cs = np.asarray(crease_sharpness, dtype=float)
        sharp_v[ce[np.isinf(cs)].ravel()] = True
        n_semi = int((np.isfinite(cs) & (cs > 0)).sum())
        if n_semi:
            parts.append(f"{n_semi} semi-sharp crease edges, whose limit changes "
                         "character within a few levels")
    if corner_vertices is not None and len(corner_vertices):
        cv = np.asarray(corner_vertices, dtype=np.int64)
        inf = np.isinf(np.asarray(corner_sharpness, dtype=float))
        lone = cv[inf & ~sharp_v[cv]]
        if len(lone):
            parts.append(f"{len(lone)} sharp corners tagged on smooth edges (the limit is "
                         "singular there, |p - v| ~ r^0.6)")
    ev = ~base_t.vertex_is_boundary & (base_t.vertex_valence != 4)
    if ev.any():
        vals, counts = np.unique(base_t.vertex_valence[ev], return_counts=True)
        which = ", ".join(f"valence {int(a)}: {int(c)}" for a, c in zip(vals, counts,
                                                                       strict=True))
        parts.append(f"{int(ev.sum())} extraordinary vertices ({which}), where the limit "
                     "as a function of the face parameter has singular speed "
                     "(|p - v| ~ s^log2(1/lambda)), which bicubic patches follow only "
                     "slowly")
    if not parts:
        return "irregular faces near the mesh boundary"
    return "slow convergence near: " + "; ".join(parts)


def _cc_corner_alpha(base_t, crease_edges, crease_sharpness, corner_vertices) -> np.ndarray:
    """Corner-map exponents (:mod:`.corner_maps`) of Catmull-Clark at the base vertices:
    interior vertices with no tagged edge or corner get log2(1 / lambda_n)."""
    from cgdsl.kernel.subdivision.limit import subdominant_eigenvalue

    smooth = ~base_t.vertex_is_boundary.copy()
    if crease_edges is not None and len(crease_edges):
        ce = np.asarray(crease_edges, dtype=np.int64).reshape(-1, 2)
        tagged = np.asarray(crease_sharpness, dtype=float) > 0
        smooth[ce[tagged].ravel()] = False
    if corner_vertices is not None and len(corner_vertices):
        smooth[np.asarray(corner_vertices, dtype=np.int64)] = False
    return corner_exponents(base_t.vertex_valence, smooth, subdominant_eigenvalue)


def fit_to_tolerance(sample, fit_t, irr, L, max_level, tol, max_segments, max_angle_deg,
                     corner_alpha=None, creases=None):
    """Fit the domains ``irr`` of ``fit_t`` (quads: their sides are its edges) until the
    deviation is at most ``tol``; ``sample(levels)`` gives the exact limit data
    (:class:`LimitSamples`) over the domains after that many refinement levels.

    Knot spans double while the deviation or the boundary normal angle is too large (at
    most half the sample cells a side, at most ``max_segments``); then the sample level
    grows, up to ``max_level``. Returns (patches, deviation, normal gap in degrees,
    spans, sample level, number of check points); the caller decides whether the
    deviation is good enough. ``creases``: edge ids of ``fit_t`` left out of the G1 gap
    (infinitely sharp creases).
    """
    # The check level of one round is the fit level of the next: sample it once.
    cache: dict[int, LimitSamples] = {}

    def at(levels: int) -> LimitSamples:
        if levels not in cache:
            for old in [x for x in cache if x < levels - 1]:
                del cache[old]
            cache[levels] = sample(levels)
        return cache[levels]

    while True:
        fit_s = at(L)
        # Independent check points one level deeper: dyadic limit points of level L + 1
        # (inside the cells at extraordinary corners too, which have no interior
        # samples at level L) and exact points of its regular cells at other offsets.
        chk_s = at(L + 1)
        # A few samples per knot span suffice; keep the least-squares systems small on
        # deep levels (N = 32 cells a side already give 4 cells per span).
        fit_off = np.linspace(0.0, 1.0, 4) if fit_s.N <= 16 else np.array([0.5])
        chk_off = np.array([1 / 6, 1 / 2, 5 / 6]) if chk_s.N <= 16 else np.array([0.5])
        samples, tangents = fit_s.samples(fit_off, with_grid=True)
        checks, _ = chk_s.samples(chk_off, with_grid=True)
        normals = chk_s.boundary_normals()
        samples, checks, tangents, normals = relabel_domains(
            fit_t, irr, corner_alpha, samples, checks, tangents, normals)
        sides = domain_sides(fit_t, irr)
        segments = 2
        while True:
            fitted, dev = fit_domains(fit_t, irr, samples, checks, segments, tangents)
            # A rational fit with a non-positive pole weight is no patch: refine on.
            positive = positive_weights(fitted)
            gap = normal_gap(fitted, sides, normals, creases) if positive else np.inf
            good = dev <= tol and gap <= max_angle_deg
            # A non-finite deviation of a valid fit (coordinates near the float range)
            # does not improve.
            hopeless = positive and not np.isfinite(dev)
            # At most half as many spans as sample cells: every span then holds exact
            # samples of regular cells, also next to an extraordinary corner.
            if good or 2 * segments > min(max_segments, fit_s.N // 2) or hopeless:
                break
            segments *= 2
        # More sample levels (more spans allowed) for the distance or the G1 gap; the
        # gap stays best effort when the levels run out.
        if (dev <= tol and gap <= max_angle_deg) or L >= max_level or hopeless:
            break
        L += 1
    return fitted, dev, gap, segments, L, int(sum(len(c[0]) for c in checks))


def padded_submesh(topology, points, tags, faces: np.ndarray, rings: int = 2):
    """The faces plus ``rings`` rings of neighbouring faces, as a mesh of its own.

    The limit over a face depends on its one-ring only; refining a submesh whose
    artificial boundary lies two rings away keeps the boundary rules' influence (which
    spreads one fine ring per level, a geometric series) outside the faces. Returns
    (topology, points, tags, the faces' ids in the submesh); face corner order kept.
    """
    from cgdsl.kernel.subdivision.refine import Tags
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    t = topology
    keep = np.zeros(t.n_faces, dtype=bool)
    keep[faces] = True
    for _ in range(rings):
        vmark = np.zeros(t.n_vertices, dtype=bool)
        vmark[t.face_vertices[keep[t.corner_face]]] = True
        keep = np.bincount(t.corner_face, weights=vmark[t.face_vertices], minlength=t.n_faces) > 0
    if keep.all():
        return topology, points, tags, np.asarray(faces, dtype=np.int64)
    kept = np.flatnonzero(keep)
    corners = keep[t.corner_face]
    used = np.unique(t.face_vertices[corners])
    remap = np.full(t.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    sizes = t.face_sizes[kept]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    sub = topology_from_faces(offsets, remap[t.face_vertices[corners]])
    face_new = np.full(t.n_faces, -1, dtype=np.int64)
    face_new[kept] = np.arange(len(kept))
    es = vs = None
    if tags.edge_sharpness is not None:
        es = np.zeros(sub.n_edges)
        e_old = np.flatnonzero((tags.edge_sharpness > 0) & (remap[t.edges] >= 0).all(axis=1))
        e_new = sub.edge_index(remap[t.edges[e_old]])
        ok = e_new >= 0
        es[e_new[ok]] = tags.edge_sharpness[e_old[ok]]
    if tags.vertex_sharpness is not None:
        vs = tags.vertex_sharpness[used].copy()
    return sub, points[used], Tags(edge_sharpness=es, vertex_sharpness=vs), face_new[faces]


@dataclass(frozen=True, eq=False)
class LimitSamples:
    """Exact limit data over the irregular domains after ``N = 2^levels`` subdivision.

    grid: (k, N+1, N+1, d) limit positions at the dyadic parameters of each domain
    (d = 3, or 4 for homogeneous (x w, y w, z w, w) data of a rational cage).
    nets: (m, degree+1, degree+1, d) uniform B-spline nets of the regular fine cells
    (bicubic for Catmull-Clark, biquadratic for Doo-Sabin); ci, cj, dom their cell
    position and domain (0..k-1), dom sorted.
    """

    N: int
    grid: np.ndarray
    nets: np.ndarray
    ci: np.ndarray
    cj: np.ndarray
    dom: np.ndarray
    degree: int = 3

    def samples(self, offsets: np.ndarray, with_grid: bool):
        """Per face: (U, V, points) and (U, V, d/du, d/dv) at cell offsets."""
        N = self.N
        dim = self.grid.shape[-1]
        basis, deriv = _UNIFORM_BASIS[self.degree]
        uu, vv = np.meshgrid(offsets, offsets, indexing="ij")
        bu, bv = basis(uu.ravel()), basis(vv.ravel())
        ev = functools.partial(np.einsum, "si,kijd,sj->ksd", optimize=True)
        pts = ev(bu, self.nets, bv)
        du = N * ev(deriv(uu.ravel()), self.nets, bv)
        dv = N * ev(bu, self.nets, deriv(vv.ravel()))
        su = (self.ci[:, None] + uu.ravel()[None]) / N
        sv = (self.cj[:, None] + vv.ravel()[None]) / N
        g = np.arange(N + 1) / N
        gu, gv = np.meshgrid(g, g, indexing="ij")
        out, tan = [], []
        # Cells are grouped by face (dom is sorted): slice instead of masking per face.
        bounds = np.searchsorted(self.dom, np.arange(len(self.grid) + 1))
        for d in range(len(self.grid)):
            m = slice(bounds[d], bounds[d + 1])
            U, V, Y = su[m].ravel(), sv[m].ravel(), pts[m].reshape(-1, dim)
            tan.append((U, V, du[m].reshape(-1, dim), dv[m].reshape(-1, dim)))
            if with_grid:
                U = np.concatenate([gu.ravel(), U])
                V = np.concatenate([gv.ravel(), V])
                Y = np.concatenate([self.grid[d].reshape(-1, dim), Y])
            out.append((U, V, Y))
        return out, tan

    def boundary_normals(self):
        return _boundary_normal_samples(
            self.nets, self.ci, self.cj, self.dom, self.N, len(self.grid), self.degree
        )


def sample_irregular(topology, points, tags, boundary, faces, levels) -> LimitSamples:
    """Refine ``levels`` times and collect exact limit data over ``faces``."""
    from cgdsl.kernel.subdivision.catmull_clark import effective_sharpness
    from cgdsl.kernel.subdivision.refine import refine_levels

    steps = refine_levels(topology, "catmull-clark", levels, tags, boundary=boundary)
    fine_t = steps[-1].topology
    X = np.asarray(points, dtype=float)
    for st in steps:
        X = st.matrix @ X
    fse, fsv = effective_sharpness(fine_t, steps[-1].tags, boundary)
    f_sharp = np.isinf(fse)
    f_corner = np.isinf(fsv)
    limit = limit_positions_sharp(fine_t, X, f_sharp, f_corner)
    G, cell, rot = track_grids(steps, topology, faces)
    k, N = len(faces), G.shape[1] - 1
    semi_f = np.isfinite(fse) & (fse > 0)
    reg_f = catmull_clark_regular_faces(
        fine_t, f_sharp, semi_f, np.flatnonzero(f_corner), boundary=boundary
    )
    cflat, rflat = cell.ravel(), rot.ravel()
    creg = reg_f[cflat]
    nets = catmull_clark_face_nets(fine_t, X, cflat[creg], rflat[creg], f_sharp)
    ci, cj = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    return LimitSamples(
        N=N,
        grid=limit[G],
        nets=nets,
        ci=np.broadcast_to(ci, (k, N, N)).ravel()[creg],
        cj=np.broadcast_to(cj, (k, N, N)).ravel()[creg],
        dom=np.repeat(np.arange(k), N * N)[creg],
    )


def _uniform_cubic_basis(s: np.ndarray) -> np.ndarray:
    """The four uniform cubic B-spline basis functions on [0, 1]: (len(s), 4)."""
    s = np.asarray(s, dtype=float)
    r = 1 - s
    return np.stack([r**3, 3 * s**3 - 6 * s**2 + 4, -3 * s**3 + 3 * s**2 + 3 * s + 1, s**3], 1) / 6


def _uniform_cubic_deriv(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    return np.stack([-3 * (1 - s) ** 2, 9 * s**2 - 12 * s, -9 * s**2 + 6 * s + 3, 3 * s**2], 1) / 6


def _uniform_quadratic_basis(s: np.ndarray) -> np.ndarray:
    """The three uniform quadratic B-spline basis functions on [0, 1]: (len(s), 3)."""
    s = np.asarray(s, dtype=float)
    return np.stack([(1 - s) ** 2, -2 * s**2 + 2 * s + 1, s**2], 1) / 2


def _uniform_quadratic_deriv(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    return np.stack([s - 1, 1 - 2 * s, s], 1)


#: degree -> (basis, derivative) of the uniform B-spline on one span.
_UNIFORM_BASIS = {
    2: (_uniform_quadratic_basis, _uniform_quadratic_deriv),
    3: (_uniform_cubic_basis, _uniform_cubic_deriv),
}


def _boundary_normal_samples(nets, ci, cj, dom, N, k, degree=3):
    """(domain, u, v, exact unit normal) on the domain boundary from regular cells."""
    basis, deriv = _UNIFORM_BASIS[degree]
    out = []
    s = np.array([0.25, 0.5, 0.75])
    for side in range(4):
        if side == 0:
            m = cj == 0
            cu, cv = s, np.zeros(3)
        elif side == 1:
            m = ci == N - 1
            cu, cv = np.ones(3), s
        elif side == 2:
            m = cj == N - 1
            cu, cv = s, np.ones(3)
        else:
            m = ci == 0
            cu, cv = np.zeros(3), s
        if not m.any():
            continue
        du = np.einsum("si,kijd,sj->ksd", deriv(cu), nets[m], basis(cv))
        dv = np.einsum("si,kijd,sj->ksd", basis(cu), nets[m], deriv(cv))
        if nets.shape[-1] == 4:
            pt = np.einsum("si,kijd,sj->ksd", basis(cu), nets[m], basis(cv))
            nrm = _projected_normals(pt, du, dv)
        else:
            nrm = np.cross(du, dv)
        nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
        U = (ci[m][:, None] + cu[None]) / N
        V = (cj[m][:, None] + cv[None]) / N
        out.append((np.repeat(dom[m], 3), U.ravel(), V.ravel(), nrm.reshape(-1, 3)))
    if not out:
        return None
    return tuple(np.concatenate([o[i] for o in out]) for i in range(4))


def _projected_normals(h: np.ndarray, hu: np.ndarray, hv: np.ndarray) -> np.ndarray:
    """Unnormalised 3D normals of a rational surface from its homogeneous point ``h`` =
    (X, w) and partials (..., 4): p = X / w has p_u = (X_u w - X w_u) / w^2, so the cross
    product of the numerators is w^4 (p_u x p_v), the same direction (w > 0)."""
    w, wu, wv = h[..., 3:4], hu[..., 3:4], hv[..., 3:4]
    a = hu[..., :3] * w - h[..., :3] * wu
    b = hv[..., :3] * w - h[..., :3] * wv
    return np.cross(a, b)


def _projected(h: np.ndarray) -> np.ndarray:
    """(k, 3) Cartesian points of (k, 3) points or (k, 4) homogeneous ones."""
    return h if h.shape[-1] == 3 else h[..., :3] / h[..., 3:4]


def relabel_domains(base_t, irr, corner_alpha, samples, checks, tangents, normals):
    """Samples, checks, tangents and boundary normals in the corner-map parameters of
    :mod:`.corner_maps` (``corner_alpha`` per base vertex; None: unchanged)."""
    if corner_alpha is None:
        return samples, checks, tangents, normals
    fv, off = base_t.face_vertices, base_t.face_offsets
    a4 = corner_alpha[fv[off[irr][:, None] + np.arange(4)[None]]]

    def pts(lst):
        out = []
        for d, (U, V, Y) in enumerate(lst):
            Up, Vp, _ = face_map(a4[d], U, V)
            out.append((Up, Vp, Y))
        return out

    tans = None
    if tangents is not None:
        tans = []
        for d, (U, V, du, dv) in enumerate(tangents):
            Up, Vp, J = face_map(a4[d], U, V)
            det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
            ok = np.isfinite(J).all(axis=(1, 2)) & (np.abs(det) > 1e-12)
            inv = np.zeros_like(J)
            inv[ok, 0, 0] = J[ok, 1, 1] / det[ok]
            inv[ok, 1, 1] = J[ok, 0, 0] / det[ok]
            inv[ok, 0, 1] = -J[ok, 0, 1] / det[ok]
            inv[ok, 1, 0] = -J[ok, 1, 0] / det[ok]
            # [Y_u' Y_v'] = [Y_u Y_v] J^-1
            du2 = du * inv[:, 0, 0, None] + dv * inv[:, 1, 0, None]
            dv2 = du * inv[:, 0, 1, None] + dv * inv[:, 1, 1, None]
            tans.append((Up[ok], Vp[ok], du2[ok], dv2[ok]))
    nrm = normals
    if normals is not None:
        dom, U, V, nn = normals
        U2, V2 = U.copy(), V.copy()
        for d in np.unique(dom):
            m = dom == d
            U2[m], V2[m], _ = face_map(a4[int(d)], U[m], V[m])
        nrm = (dom, U2, V2, nn)
    return pts(samples), pts(checks), tans, nrm


def fit_domains(base_t, irr, samples, checks, segments, tangents=None, edge_alias=None):
    """Fit every irregular base face with shared boundary curves; returns (patches, dev).

    ``dev`` is the largest distance to the exact samples and check points. Homogeneous
    (d = 4) data are fitted as 4D points (all four coordinates by the same linear least
    squares) and give rational patches; their deviation is measured in 3D, between the
    projected fit and the projected samples. ``edge_alias`` = (root (E,), flip (E,)):
    base edge e uses the curve of edge root[e] (reversed where flip[e]); None: every
    edge its own curve (the uniform schemes).
    """
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    cache: dict = {}

    T = graded_knots(segments, 1.0)
    n = len(T) - 4
    k = len(irr)
    # Sides v=0, u=1, v=1, u=0 of a face, s the side's own parameter (u on the v sides,
    # v on the u sides); edge_alias: edges that share one curve (NU zero-width strips).
    sides = domain_sides(base_t, irr, edge_alias)
    curves: dict[int, np.ndarray] = {}
    for d in range(k):
        U, V, Y = samples[d]
        on_side = [V == 0.0, U == 1.0, V == 1.0, U == 0.0]
        par = [U, V, U, V]
        for side in range(4):
            ed = int(sides[side][0][d])
            if ed in curves:
                continue
            m = on_side[side]
            s = par[side][m]
            if sides[side][1][d]:
                s = 1.0 - s  # parametrise from edges[e, 0] to edges[e, 1]
            curves[ed] = _fit_curve_fixed_ends(bspline_basis(T, 3, s), s, Y[m])
    patches = []
    dev = 0.0
    dim = samples[0][2].shape[1] if k else 3
    for d in range(k):
        poles = np.full((n, n, dim), np.nan)
        for side in range(4):
            ed, rv = int(sides[side][0][d]), bool(sides[side][1][d])
            c = curves[ed][::-1] if rv else curves[ed]
            if side == 0:
                poles[:, 0] = c
            elif side == 1:
                poles[-1, :] = c
            elif side == 2:
                poles[:, -1] = c
            else:
                poles[0, :] = c
        U, V, Y = samples[d]
        fixed = ~np.isnan(poles[..., 0]).ravel()
        pf = poles.reshape(n * n, dim).copy()
        has_t = tangents is not None and len(tangents[d][0]) > 0
        tu, tv, du, dv = tangents[d] if has_t else (U[:0], V[:0], Y[:0], Y[:0])
        # Faces whose sample layout is the same (same extraordinary corner, same sharp
        # features) share their design matrices and factorization: build them once.
        key = (U.tobytes(), V.tobytes(), tu.tobytes(), tv.tobytes())
        if key not in cache:
            A = _tensor_design(T, U, V)
            lam = 0.5 / segments
            # Tangent rows, weighted so that a derivative error over one knot span
            # counts like a position error.
            M = sp.vstack(
                [
                    A,
                    lam * _tensor_design(T, tu, tv, du_order=1),
                    lam * _tensor_design(T, tu, tv, dv_order=1),
                ]
            ).tocsc()
            Mf = M[:, ~fixed]
            NtN = (Mf.T @ Mf).tocsc()
            reg = 1e-12 * max(float(NtN.diagonal().max()), 1e-300)
            lu = splu(NtN + reg * sp.identity(NtN.shape[0], format="csc"))
            cache[key] = (A, M, Mf, lu, lam)
        A, M, Mf, lu, lam = cache[key]
        if (~fixed).any():
            rhs = np.concatenate([Y, lam * du, lam * dv]) - M[:, fixed] @ pf[fixed]
            pf[~fixed] = lu.solve(np.asarray(Mf.T @ rhs))
        weights = None if dim == 3 else pf[:, 3].reshape(n, n)
        patch = BSplinePatch(
            degree=(3, 3),
            knots_u=T,
            knots_v=T,
            poles=_projected(pf.reshape(n, n, dim)),
            weights=None if weights is None else weights.copy(),
            exact=False,
        )
        if weights is not None and not (weights > 0).all():
            # Not a valid rational patch (its w may vanish): the caller refines further
            # and refuses if that does not help (positive_weights).
            dev = np.inf
        else:
            res = np.linalg.norm(_projected(A @ pf) - _projected(Y), axis=1)
            dev = _max_surface_gap(patch, U, V, _projected(Y), res, dev)
        cu, cv, cy = checks[d]
        if len(cu) and np.isfinite(dev):
            ck = ("check", cu.tobytes(), cv.tobytes())
            if ck not in cache:
                cache[ck] = _tensor_design(T, cu, cv)
            res = np.linalg.norm(_projected(cache[ck] @ pf) - _projected(cy), axis=1)
            dev = _max_surface_gap(patch, cu, cv, _projected(cy), res, dev)
        patches.append(patch)
    return patches, dev


def _max_surface_gap(patch: BSplinePatch, U: np.ndarray, V: np.ndarray, Y: np.ndarray,
                     at_param: np.ndarray, floor: float) -> float:
    """max(floor, max of :func:`_surface_gap`) without the foot-point steps of points that
    cannot raise it: the gap of a point is at most its ``at_param``, so points are taken
    by decreasing ``at_param`` in chunks until the next one is at most the maximum so far
    (the same value as the full computation)."""
    idx = np.flatnonzero(at_param > floor)
    if len(idx) == 0:
        return float(floor)
    order = idx[np.argsort(-at_param[idx], kind="stable")]
    best = float(floor)
    for start in range(0, len(order), 256):
        chunk = order[start:start + 256]
        if at_param[chunk[0]] <= best:
            break
        gap = _surface_gap(patch, U[chunk], V[chunk], Y[chunk], at_param[chunk])
        best = max(best, float(gap.max()))
    return best


def _surface_gap(patch: BSplinePatch, U: np.ndarray, V: np.ndarray, Y: np.ndarray,
                 at_param: np.ndarray) -> np.ndarray:
    """Distance of the limit points Y to the fitted patch, bounded from above.

    ``at_param`` = |F(U, V) - Y| counts the tangential drift too (the fit's parameter
    need not be the limit's: near an extraordinary vertex it runs at another speed);
    two Gauss-Newton foot-point steps from (U, V) find a nearer point F(u', v') of the
    patch. Both are distances to points of the patch, so their minimum is an upper
    bound of the distance to the surface (what a CAD deviation means)."""
    from cgdsl.kernel.patches.projection import patch_frames

    u, v = U.astype(float), V.astype(float)
    for _ in range(2):
        S, su, sv = patch_frames(patch, u, v)
        r = Y - S
        a = np.einsum("kd,kd->k", su, su)
        b = np.einsum("kd,kd->k", su, sv)
        c = np.einsum("kd,kd->k", sv, sv)
        gu = np.einsum("kd,kd->k", r, su)
        gv = np.einsum("kd,kd->k", r, sv)
        m = 1e-12 * (a + c) + 1e-300
        det = (a + m) * (c + m) - b * b
        u = np.clip(u + ((c + m) * gu - b * gv) / det, 0.0, 1.0)
        v = np.clip(v + ((a + m) * gv - b * gu) / det, 0.0, 1.0)
    foot = np.linalg.norm(Y - patch_frames(patch, u, v)[0], axis=1)
    return np.minimum(at_param, np.where(np.isfinite(foot), foot, np.inf))


def _tensor_design(
    T: np.ndarray, U: np.ndarray, V: np.ndarray, du_order: int = 0, dv_order: int = 0
):
    """Sparse (len(U), n*n) tensor-product cubic design matrix (16 entries a row)."""
    import scipy.sparse as sp

    n = len(T) - 4
    rows = np.arange(len(U))

    def local(x: np.ndarray, order: int):
        b = bspline_basis(T, 3, x, order)
        span = np.clip(np.searchsorted(T, x, side="right") - 1, 3, n - 1)
        idx = span[:, None] - 3 + np.arange(4)[None]
        return idx, np.take_along_axis(b, idx, axis=1)

    iu, bu = local(U, du_order)
    iv, bv = local(V, dv_order)
    cols = (iu[:, :, None] * n + iv[:, None, :]).reshape(len(U), 16)
    vals = (bu[:, :, None] * bv[:, None, :]).reshape(len(U), 16)
    return sp.csr_matrix((vals.ravel(), (np.repeat(rows, 16), cols.ravel())), shape=(len(U), n * n))


def _fit_curve_fixed_ends(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares cubic B-spline poles whose end poles are the samples at s = 0, 1."""
    n = B.shape[1]
    c = np.empty((n, y.shape[1]))
    c[0] = y[np.argmin(s)]
    c[-1] = y[np.argmax(s)]
    rhs = y - np.outer(B[:, 0], c[0]) - np.outer(B[:, -1], c[-1])
    sol, *_ = np.linalg.lstsq(B[:, 1:-1], rhs, rcond=None)
    c[1:-1] = sol
    return c
