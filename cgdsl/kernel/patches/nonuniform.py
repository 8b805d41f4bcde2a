"""Fitted B-spline patches for the irregular regions of non-uniform Catmull-Clark.

The exact part of a NU Catmull-Clark limit surface (tensor-product regions: NU bicubic
patches with the knots the intervals give) comes from
:func:`cgdsl.kernel.patches.exact.catmull_clark_patches`. The faces left over (next to
extraordinary vertices, non-tensor intervals) are fitted here with the same machinery
as the uniform scheme's (:func:`cgdsl.kernel.patches.exact.catmull_clark_limit_patches`:
shared boundary curves, least squares, knot spans doubling, the check one level deeper),
with one difference that matters: there is **no closed-form limit stencil** for knot
intervals near an extraordinary vertex, so the samples are not exact limit points.

Samples and their error estimate: the padded submesh of the irregular faces is refined
by the NU scheme (same :func:`~cgdsl.kernel.subdivision.quad_split.quad_split` topology
as the uniform scheme, so the dyadic grid of every face is followed the same way, ``track_grids``).
Each grid vertex v of level L is followed two steps further along its vertex points,
``x0, x1, x2 = P_L(v), P_{L+1}(v), P_{L+2}(v)``. NU midpoint knot insertion moves a
vertex *along* the surface by a geometric series (about a factor 1/2 a level: the
parameter a vertex stands for drifts as knots are inserted), so the last point is not a
good sample; the sample is the vector Aitken extrapolation
``x2 + (x2 - x1) r / (1 - r)``, r = (x2 - x1).(x1 - x0) / |x1 - x0|^2 (the limit of a
geometric trajectory). Its distance to the limit is *estimated* as the change of that
extrapolation from the previous triple (levels L-1, L, L+1: measured at the vertices
that exist on level L - 1; the new edge and face points take the largest estimate of the
old vertices round them). A ratio above ``R_MAX`` is not trusted as geometric: the
estimate is then infinite and the sampling goes one level deeper. The deviation compared
with ``tol`` is ``distance from the sample to the fitted face + estimate`` (foot points
on the face), at the fit samples and at the check samples one level deeper: an
**estimate**, not a bound (:class:`NULimitPatches` says so with
``deviation_estimated``; tests/geometry/test_step_nu.py checks it against a deep
refinement). Exact points of regular fine cells are not used (grid samples only), and
the boundary normal gap is not measured (``max_normal_gap_deg`` is NaN).

Constant intervals are the uniform scheme: those cages go to the uniform fitter (exact
limit points, measured deviation).

Zero-width strips (interval 0 on both of one pair of opposite edges: the rows fold onto
a crease curve, e.g. the two rows of a triple knot) get no patch, like the zero-width
blocks of the tensor regions (repeated knots). An irregular strip counts as folded when
its samples lie within tol / 2 of a curve (a zero ring ending at extraordinary vertices
leaves a fin of real width: fitted as faces). Each grid row across a folded strip is one
limit point: the level's vertices joined by such rows (tensor strips next to the fitted
faces included) are snapped to their mean, estimated max(their estimates, their
distances to the mean), and the strips' long sides share one boundary curve
(``edge_alias`` of ``fit_domains``), so the neighbours on both sides meet on it exactly
and no sliver faces are left.

Pure numpy/scipy (no OCP, no I/O).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.kernel.patches.exact import catmull_clark_patches
from cgdsl.kernel.patches.fitting import (
    LimitPatches,
    catmull_clark_limit_patches,
    check_fit_inputs,
    fit_domains,
    padded_submesh,
    positive_weights,
    refuse_high_degree,
    track_grids,
)
from cgdsl.kernel.subdivision.knot_intervals import check_edge_intervals
from cgdsl.kernel.subdivision.nonuniform import nu_catmull_clark_step
from cgdsl.kernel.subdivision.quad_split import QuadSplitMaps
from cgdsl.kernel.subdivision.refine import Tags

__all__ = ["NULimitPatches", "nu_catmull_clark_limit_patches", "R_MAX"]

#: Largest ratio accepted as a geometric tail; above it the estimate is infinite.
R_MAX = 0.8


@dataclass(frozen=True, eq=False)
class NULimitPatches(LimitPatches):
    """:class:`~cgdsl.kernel.patches.exact.LimitPatches` of a NU Catmull-Clark surface.

    ``max_deviation`` includes an *estimated* distance of the samples to the limit
    (from their refinement trajectories, module docstring), so it is an estimate
    (``deviation_estimated``; False for constant intervals, which go to the uniform
    fitter); ``max_sample_estimate`` is the largest sample estimate and
    ``degenerate_faces`` the irregular faces whose limit has no area (no patch).
    """

    deviation_estimated: bool = True
    max_sample_estimate: float = 0.0
    degenerate_faces: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


class _Step(NamedTuple):
    """What :func:`track_grids` reads of a refinement step."""

    topology: object
    maps: QuadSplitMaps


class _Trajectories:
    """A lazily extended NU refinement chain of the padded submesh with its positions."""

    def __init__(self, topology, points, intervals, boundary, size, corners=None):
        self.steps: list[_Step] = []
        self.X = [np.asarray(points, dtype=float)]
        self.topos = [topology]
        self.d = intervals
        self.boundary = boundary
        self.corners = corners  # (V,) bool fixed boundary vertices of the current level
        # Steps below this carry no rate (rounding): treated as converged.
        self.tiny = 1e-10 * size

    def level(self, n: int) -> None:
        while len(self.steps) < n:
            t = self.topos[-1]
            st = nu_catmull_clark_step(t, self.d, boundary=self.boundary,
                                       corners=self.corners, strict=False)
            self.steps.append(_Step(st.topology, QuadSplitMaps(t)))
            self.X.append(st.matrix @ self.X[-1])
            self.topos.append(st.topology)
            self.d = st.intervals
            self.corners = st.corners

    def sample(self, faces: np.ndarray, L: int):
        """(points (k, N+1, N+1, 3), estimated distance to the limit (k, N+1, N+1),
        the grids' vertex ids on level L (k, N+1, N+1))."""
        self.level(L + 2)
        G = track_grids(self.steps[:L], self.topos[0], faces)[0]
        Gp = track_grids(self.steps[: L - 1], self.topos[0], faces)[0]
        v1 = self.steps[L].maps.vertex_point[G]
        v2 = self.steps[L + 1].maps.vertex_point[v1]
        x0, x1, x2 = self.X[L][G], self.X[L + 1][v1], self.X[L + 2][v2]
        ext, r = self._aitken(x0, x1, x2)
        # Old vertices (even grid positions) also have level L - 1: the change of the
        # extrapolated point from the previous triple is the error estimate; new points
        # take the largest estimate of the old vertices round them.
        e_ext, e_r = self._aitken(self.X[L - 1][Gp], x0[:, ::2, ::2], x1[:, ::2, ::2])
        est_old = np.linalg.norm(_cartesian(ext[:, ::2, ::2]) - _cartesian(e_ext), axis=-1)
        est_old = np.where((r[:, ::2, ::2] > R_MAX) | (e_r > R_MAX), np.inf, est_old)
        est = _spread_max(est_old)
        est = np.where(r > R_MAX, np.inf, est)
        return ext, est, G

    def _aitken(self, x0, x1, x2):
        """Vector Aitken extrapolation of x0, x1, x2 (the limit of a geometric
        trajectory) and the ratio r of its last two steps (0 where they vanish)."""
        d0, d1 = x1 - x0, x2 - x1
        n0 = np.einsum("...d,...d->...", d0, d0)
        ok = n0 > self.tiny * self.tiny
        r = np.where(ok, np.einsum("...d,...d->...", d1, d0) / np.where(ok, n0, 1.0), 0.0)
        # A step at rounding level, or a ratio outside [0, R_MAX]: no extrapolation
        # (r > R_MAX is reported as not geometric by the caller).
        rc = np.clip(r, 0.0, R_MAX)
        small = np.linalg.norm(d1, axis=-1) <= self.tiny
        rc = np.where(small, 0.0, rc)
        r = np.where(small, 0.0, r)
        return x2 + d1 * (rc / (1 - rc))[..., None], r


def _spread_max(r_old: np.ndarray) -> np.ndarray:
    """(k, M, M) values at the even grid positions -> (k, 2M-1, 2M-1): odd positions
    take the largest of their even neighbours (the old vertices round the new point)."""
    k, M, _ = r_old.shape
    a = np.empty((k, 2 * M - 1, M))
    a[:, ::2] = r_old
    a[:, 1::2] = np.maximum(r_old[:, :-1], r_old[:, 1:])
    out = np.empty((k, 2 * M - 1, 2 * M - 1))
    out[:, :, ::2] = a
    out[:, :, 1::2] = np.maximum(a[:, :, :-1], a[:, :, 1:])
    return out


def _zero_width_axes(topology, d: np.ndarray) -> np.ndarray:
    """(F,) per quad: 0 if its two sides running in v (u = 0 and u = 1) have interval 0
    (no v extent: each grid row [a, :] is one limit point), 1 if the two running in u
    have (columns [:, b]), -1 otherwise (neither, or both: a point)."""
    ce, o = topology.corner_edge, topology.face_offsets[:-1]
    z = [d[ce[o + i]] == 0 for i in range(4)]
    zu, zv = z[1] & z[3], z[0] & z[2]
    return np.where(zu & ~zv, 0, np.where(zv & ~zu, 1, -1))


def _strip_width(Y: np.ndarray, axis: int) -> float:
    """Largest distance of a face's samples (N+1, N+1, 3) to the mean of their row
    across the zero-width direction ``axis`` (:func:`_zero_width_axes`)."""
    R = Y if axis == 0 else Y.transpose(1, 0, 2)
    return float(np.linalg.norm(R - R.mean(axis=1, keepdims=True), axis=-1).max())


def _snap_strips(G, ext, est, strips):
    """Collapse the zero-width strips' rows onto the crease.

    Every grid row across a strip (``strips``: (tracked face, axis)) is one limit point;
    the level's vertices joined by such rows (through stacked strips too: a triple knot's
    two zero rows) get their mean, estimated as max(largest estimate, largest distance to
    the mean). The neighbours on both sides of the strips thus see identical samples on
    their sides along the crease.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    if not strips:
        return ext, est
    rows = np.concatenate([G[i] if a == 0 else G[i].T for i, a in strips])
    src, dst = rows[:, :-1].ravel(), rows[:, 1:].ravel()
    verts, inv = np.unique(np.concatenate([src, dst]), return_inverse=True)
    m, n = len(src), len(verts)
    graph = sp.coo_matrix((np.ones(m), (inv[:m], inv[m:])), shape=(n, n))
    nc, lab = connected_components(graph, directed=False)
    nv, dim = int(G.max()) + 1, ext.shape[-1]
    val = np.zeros((nv, dim))
    val[G.ravel()] = ext.reshape(-1, dim)  # one vertex, one value in every grid
    e_v = np.zeros(nv)
    np.maximum.at(e_v, G.ravel(), est.ravel())
    cnt = np.bincount(lab, minlength=nc)
    sums = [np.bincount(lab, weights=val[verts, c], minlength=nc) for c in range(dim)]
    mean = np.stack(sums, 1) / cnt[:, None]
    e_c = np.zeros(nc)
    np.maximum.at(e_c, lab, np.linalg.norm(val[verts] - mean[lab], axis=1))
    np.maximum.at(e_c, lab, e_v[verts])
    cls = np.full(nv, -1, dtype=np.int64)
    cls[verts] = lab
    c = cls[G]
    on = c >= 0
    ext, est = ext.copy(), est.copy()
    ext[on] = mean[c[on]]
    est[on] = e_c[c[on]]
    return ext, est


def _strip_edge_alias(topology, faces: np.ndarray, axes) -> tuple[np.ndarray, np.ndarray]:
    """``edge_alias`` for :func:`~cgdsl.kernel.patches.exact._fit_domains`: the two long sides
    of every strip (and, through stacked strips, all sides folded onto one crease
    stretch) share one curve, the root's; flip where a side runs against the root."""
    E = topology.n_edges
    parent = np.arange(E)
    par = np.zeros(E, dtype=bool)  # orientation relative to the parent

    def find(x: int) -> tuple[int, bool]:
        p = False
        while parent[x] != x:
            p ^= bool(par[x])
            x = int(parent[x])
        return x, p

    fv, off, ed = topology.face_vertices, topology.face_offsets, topology.edges
    touched = []
    for f, a in zip(faces, axes):
        c = fv[off[f] : off[f] + 4]
        # Both long sides parametrised by the face's own u (axis 0) or v (axis 1).
        pq = [(c[0], c[1]), (c[3], c[2])] if a == 0 else [(c[0], c[3]), (c[1], c[2])]
        (ea, eb) = (int(e) for e in topology.edge_index(np.array(pq)))
        fa, fb = bool(pq[0][0] != ed[ea, 0]), bool(pq[1][0] != ed[eb, 0])
        (ra, pa), (rb, pb) = find(ea), find(eb)
        touched += [ea, eb]
        if ra != rb:
            parent[rb] = ra
            par[rb] = pa ^ pb ^ fa ^ fb
    root = np.arange(E)
    flip = np.zeros(E, dtype=bool)
    for e in set(touched):
        root[e], flip[e] = find(e)
    return root, flip


def _grid_samples(Y: np.ndarray):
    """(k, N+1, N+1, 3) -> per face (U, V, points) at the dyadic parameters."""
    N = Y.shape[1] - 1
    g = np.arange(N + 1) / N
    gu, gv = np.meshgrid(g, g, indexing="ij")
    return [(gu.ravel(), gv.ravel(), Y[d].reshape(-1, Y.shape[-1])) for d in range(len(Y))]


def _cartesian(Y: np.ndarray) -> np.ndarray:
    """Points (..., 3) of Cartesian (..., 3) or homogeneous (..., 4) ones."""
    return Y if Y.shape[-1] == 3 else Y[..., :3] / Y[..., 3:4]


def _surface_distance(p, u: np.ndarray, v: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Distance from points y to a bicubic patch (polynomial or rational), by
    Gauss-Newton foot points started at (u, v) and kept in the domain (clipped feet
    overestimate: safe)."""
    from cgdsl.kernel.patches.projection import patch_frames

    for _ in range(4):
        s, su, sv = patch_frames(p, u, v)
        r = y - s
        a11, a12, a22 = (su * su).sum(1), (su * sv).sum(1), (sv * sv).sum(1)
        b1, b2 = (su * r).sum(1), (sv * r).sum(1)
        det = a11 * a22 - a12 * a12
        good = det > 1e-300
        det = np.where(good, det, 1.0)
        u = np.clip(u + np.where(good, (a22 * b1 - a12 * b2) / det, 0.0), 0.0, 1.0)
        v = np.clip(v + np.where(good, (a11 * b2 - a12 * b1) / det, 0.0), 0.0, 1.0)
    return np.linalg.norm(patch_frames(p, u, v)[0] - y, axis=1)


def _estimated_deviation(fitted, data) -> tuple[float, float]:
    """max(distance to the fit + estimate) and max distance over ``data`` [(Y, est)].

    The distance is to the fitted *surface* (foot points), not to the point at the
    sample's own dyadic parameter: the levels' vertices drift along the surface."""
    worst, raw = 0.0, 0.0
    for Y, est in data:
        N = Y.shape[1] - 1
        g = np.arange(N + 1) / N
        gu, gv = (x.ravel() for x in np.meshgrid(g, g, indexing="ij"))
        for d, p in enumerate(fitted):
            e = _surface_distance(p, gu, gv, _cartesian(Y[d]).reshape(-1, 3))
            raw = max(raw, float(e.max()))
            worst = max(worst, float((e + est[d].ravel()).max()))
    return worst, raw


def nu_catmull_clark_limit_patches(
    topology,
    points: np.ndarray,
    edge_intervals: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    boundary: str = "edge-only",
    tol: float | None = None,
    max_span: int | None = None,
    sample_levels: int | None = None,
    max_segments: int = 32,
    best_effort: bool = False,
    corners: np.ndarray | None = None,
) -> NULimitPatches:
    """B-spline patches for the whole NU Catmull-Clark limit surface of a cage.

    Tensor-product regions give exact NU bicubic patches (packed); the other faces are
    fitted (one clamped bicubic patch with uniform knots per base face, boundary curves
    shared per cage edge) until the *estimated* deviation (module docstring) is at most
    ``tol`` (default 1e-3 of the cage's bounding-box diagonal): knot spans double (at
    most half the sample cells a side), then the sample level grows (default start 3,
    fewer on big submeshes; at most 6). A cage with non-quad faces is refined once by
    the NU scheme first (``base_levels`` 1). A rational cage (``weights``) is refined,
    extrapolated and fitted in homogeneous 4D (the NU rules are linear in (w P, w)):
    rational fitted patches (positive weights, else a GeometryError), distances and
    estimates in 3D. ``corners``: boundary vertices tagged as corners (kept fixed, the
    boundary curves end there; the NU scheme's ``corners``): the trajectories follow
    the corner rule, and the tensor regions' exact patches too.

    Raises:
        ParameterError: bad arguments, rational cages whose zero intervals fold
            irregular faces onto a crease;
        GeometryError: the estimated tolerance was not reached (the message says what
            was) and ``best_effort`` is false.
    """
    P, tol = check_fit_inputs(topology, points, tol, max_segments)
    d = check_edge_intervals(topology, edge_intervals)
    cidx = np.zeros(0, np.int64) if corners is None else np.unique(
        np.asarray(corners, dtype=np.int64).reshape(-1))
    if len(d) and (d == d[0]).all() and d[0] > 0 and not len(cidx):
        # Constant intervals: the NU scheme *is* uniform Catmull-Clark (tested matrix for
        # matrix), whose fitter has exact limit points and a measured deviation.
        lp = catmull_clark_limit_patches(
            topology, P, weights=weights, boundary=boundary, tol=tol, max_span=max_span,
            max_segments=max_segments, best_effort=best_effort,
        )
        return NULimitPatches(**vars(lp), deviation_estimated=False)
    refuse_high_degree(topology)
    size = float(np.hypot.reduce(P.max(axis=0) - P.min(axis=0)))
    w = None
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (len(P),) or not np.isfinite(w).all() or (w <= 0).any():
            raise ParameterError("weights must be one positive finite number per vertex")
    Ph = P if w is None else np.concatenate([P * w[:, None], w[:, None]], axis=1)
    # The strict first step validates the user's zero patterns (and warns about zero
    # intervals at extraordinary vertices) on the whole cage.
    step0 = nu_catmull_clark_step(topology, d, boundary=boundary,
                                  corners=cidx if len(cidx) else None, strict=True)
    base_t, base_d, base_levels = topology, d, 0
    base_c = np.zeros(topology.n_vertices, dtype=bool)
    base_c[cidx] = True
    base_c &= topology.vertex_is_boundary  # as the scheme: interior tags are not corners
    if not (topology.face_sizes == 4).all():
        base_t, base_d, base_levels = step0.topology, step0.intervals, 1
        Ph = step0.matrix @ Ph
        base_c = np.asarray(step0.corners, dtype=bool) & base_t.vertex_is_boundary
    ccv = np.flatnonzero(base_c) if base_c.any() else None
    ccs = None if ccv is None else np.full(len(ccv), np.inf)
    Pb = Ph[:, :3] / Ph[:, 3:4] if Ph.shape[1] == 4 else Ph
    bw = None if Ph.shape[1] == 3 else Ph[:, 3]
    layout = catmull_clark_patches(
        base_t, Pb, corner_vertices=ccv, corner_sharpness=ccs, weights=bw,
        max_span=max_span, boundary=boundary, edge_intervals=base_d
    )
    irr = layout.irregular_faces
    empty = np.zeros(0, np.int64)
    if len(irr) == 0:
        return NULimitPatches(
            layout.patches, (), empty, base_levels, 0, 0, 0.0, 0.0, 0, deviation_estimated=False
        )
    # Zero-width strips (a pair of opposite sides with interval 0: the face folds onto a
    # crease curve). Irregular ones are candidates (confirmed by their samples below);
    # tensor ones got no exact patch (degenerate blocks) and are tracked too where they
    # touch irregular faces, so the crease joins the fitted faces on both sides.
    axes = _zero_width_axes(base_t, base_d)
    vmark = np.zeros(base_t.n_vertices, dtype=bool)
    vmark[base_t.face_vertices[np.isin(base_t.corner_face, irr)]] = True
    near = np.bincount(base_t.corner_face, weights=vmark[base_t.face_vertices],
                       minlength=base_t.n_faces) > 0
    skipped = np.flatnonzero((layout.face_patch < 0) & near & (axes >= 0))
    skipped = skipped[~np.isin(skipped, irr)]
    track = np.concatenate([irr, skipped]).astype(np.int64)
    k_irr = len(irr)
    # The vertex ids ride along as a fourth coordinate: they map the submesh's edges to
    # the base edges (for their intervals).
    # Rational cages are refined, extrapolated and fitted in homogeneous 4D (the NU
    # rules are linear in (w P, w)); distances and estimates are taken in 3D.
    ids = np.arange(len(Pb), dtype=float)[:, None]
    dim = Ph.shape[1]
    sub_t, sub_X, _, sub_track = padded_submesh(base_t, np.hstack([Ph, ids]), Tags(), track)
    sub_ids = sub_X[:, dim].astype(np.int64)
    sub_e = base_t.edge_index(sub_ids[sub_t.edges])
    sub_d = base_d[sub_e]
    if sample_levels is None:
        # 8 x 8 sample cells per face (checked on 16 x 16); every sample is followed
        # two levels further, so the check level's chain is L + 3 levels deep.
        L = 3 if sub_t.n_faces * 4**6 <= 2_000_000 else 2
    else:
        L = int(sample_levels)
        if not 2 <= L <= 7:
            raise ParameterError(f"sample_levels must be in 2..7, got {sample_levels}")
    # The check level L + 1 is followed to L + 3: keep that within two million faces.
    max_level = max(L, min(6, int(np.log(2e6 / sub_t.n_faces) / np.log(4)) - 3))
    traj = _Trajectories(sub_t, sub_X[:, :dim], sub_d, boundary, size,
                         corners=base_c[sub_ids] if base_c.any() else None)
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    strips: list[tuple[int, int]] = []
    fit_idx = np.arange(k_irr)
    decided = False

    def at(level: int):
        nonlocal strips, fit_idx, decided
        if level not in cache:
            for old in [x for x in cache if x < level - 1]:
                del cache[old]
            ext, est, G = traj.sample(sub_track, level)
            if not decided:
                # An irregular strip is folded when its samples are (within tol / 2,
                # the rest being extrapolation error); zero rings ending at
                # extraordinary vertices leave a fin of real width: fitted as faces.
                strips = [
                    (i, int(a))
                    for i, a in enumerate(axes[track])
                    if a >= 0 and (i >= k_irr or _strip_width(_cartesian(ext[i]), a) <= 0.5 * tol)
                ]
                if strips and dim == 4:
                    raise ParameterError(
                        "rational non-uniform cages whose zero knot intervals fold faces "
                        "outside tensor-product regions onto a crease are not fitted yet: "
                        "only their exact (tensor) parts export exactly"
                    )
                folded = {i for i, _ in strips}
                fit_idx = np.array([i for i in range(k_irr) if i not in folded], np.int64)
                decided = True
            ext, est = _snap_strips(G, ext, est, strips)
            cache[level] = (ext[fit_idx], est[fit_idx])
        return cache[level]

    at(L)
    fit_irr = irr[fit_idx]
    folded_irr = track[[i for i, _ in strips if i < k_irr]].astype(np.int64)
    alias = None
    if strips:
        alias = _strip_edge_alias(base_t, track[[i for i, _ in strips]], [a for _, a in strips])
    k = len(fit_irr)
    no_checks = [(np.zeros(0), np.zeros(0), np.zeros((0, 3)))] * k
    while True:
        fit_s, chk_s = at(L), at(L + 1)
        N = fit_s[0].shape[1] - 1
        samples = _grid_samples(fit_s[0])
        segments = 2
        while True:
            fitted, _ = fit_domains(base_t, fit_irr, samples, no_checks, segments, None, alias)
            if positive_weights(fitted):
                dev, raw = _estimated_deviation(fitted, [fit_s, chk_s])
            else:  # a rational fit with a non-positive pole weight: no patch, refine on
                dev, raw = np.inf, 0.0
            if dev <= tol or 2 * segments > min(max_segments, N // 2) or not np.isfinite(raw):
                break
            segments *= 2
        if dev <= tol or L >= max_level or not np.isfinite(raw):
            break
        L += 1
    if not positive_weights(fitted):
        lo = min(float(p.weights.min()) for p in fitted)
        raise GeometryError(
            f"the rational fit of the {k} irregular faces of the non-uniform surface has a "
            f"non-positive pole weight ({lo:.3g}) at {segments} knot spans on {L} sample "
            f"levels: the cage's weights range from {float(w.min()):.3g} to "
            f"{float(w.max()):.3g}; use weights closer to each other, or export this "
            "surface faceted"
        )
    est_max = float(max(fit_s[1].max(initial=0.0), chk_s[1].max(initial=0.0)))
    if not dev <= tol and not best_effort:
        why = (
            "the refinement does not settle geometrically there (ratio of displacements "
            f"above {R_MAX})"
            if not np.isfinite(est_max)
            else f"samples within an estimated {est_max:.3g} of the limit"
        )
        raise GeometryError(
            f"could not approximate the {k} irregular faces of the non-uniform surface to "
            f"tol {tol:.3g}: {segments} knot spans on {L} sample levels reach an estimated "
            f"{dev:.3g} ({why}); raise tol, or export this surface faceted"
        )
    # Faces whose samples span no area (one direction folded onto a curve by zero
    # intervals) are left out as well: their neighbours meet along that curve.
    Y = _cartesian(chk_s[0])
    spread_u = np.linalg.norm(Y - Y[:, :1], axis=-1).max(axis=(1, 2), initial=0.0)
    spread_v = np.linalg.norm(Y - Y[:, :, :1], axis=-1).max(axis=(1, 2), initial=0.0)
    flat = np.minimum(spread_u, spread_v) <= 1e-9 * size
    return NULimitPatches(
        exact=layout.patches,
        fitted=tuple(p for p, f in zip(fitted, flat) if not f),
        fitted_faces=fit_irr[~flat],
        base_levels=base_levels,
        sample_levels=L,
        segments=segments,
        max_deviation=float(dev),
        max_normal_gap_deg=float("nan"),
        check_points=int(fit_s[0][..., 0].size + chk_s[0][..., 0].size),
        deviation_estimated=True,
        max_sample_estimate=est_max,
        degenerate_faces=np.sort(np.concatenate([folded_irr, fit_irr[flat]])),
    )
