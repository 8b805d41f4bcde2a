"""Surface/surface intersection: the choice of method, tangent points and densification.

:func:`intersect_surfaces` runs one of the three methods of seed chapter 11 (subdivision
11.7, :mod:`.surface_surface`; moving affine frame with loop detection 11.11-11.12,
:mod:`.marching`; difference matrices 11.10, :mod:`.difference`), then finds tangent points
on the curves (normals parallel within :data:`TANGENT_SIN`). :func:`densify` inserts true
curve points until every chord is within a sag of the curve.

Pure numpy; imports only :mod:`cgdsl.errors`, :mod:`cgdsl.kernel.bspline` and the
intersection modules.
"""

from __future__ import annotations

import numpy as np

from cgdsl.errors import BudgetError, GeometryError, ParameterError
from cgdsl.kernel.bspline.splines import (
    BSplineSurface,
)
from cgdsl.kernel.intersection.curve_curve import (
    IntersectionCurve,
    SurfaceIntersection,
    check_tolerance,
)
from cgdsl.kernel.intersection.difference import intersect_surfaces_difference
from cgdsl.kernel.intersection.marching import intersect_surfaces_marching
from cgdsl.kernel.intersection.patch_pairs import (
    bounding_diagonal,
    clip_to_domain,
    read_only_as,
    refine_pairs,
)
from cgdsl.kernel.intersection.surface_plane import refine_onto_plane
from cgdsl.kernel.intersection.surface_surface import cluster_points, intersect_surfaces_subdivision

__all__ = [
    "intersect_surfaces",
    "densify",
]


METHODS = ("subdivision", "affine-frame", "difference")


def intersect_surfaces(
    s1: BSplineSurface,
    s2: BSplineSurface,
    tol: float = 1e-6,
    method: str = "subdivision",
    flatness: float | None = None,
) -> SurfaceIntersection:
    """Intersection curves of two B-spline surfaces.

    Args:
        s1, s2: 3D B-spline surfaces (polynomial or rational).
        tol: every returned point is within tol of both surfaces.
        method: "subdivision" (algorithm 11.7.1), "affine-frame" (11.11 with the loop
            detection of 11.12) or "difference" (the difference-matrix tracer of 11.10).
        flatness: leaf flatness of the subdivision / seed search (default
            max(tol, 0.002 * size)).
    """
    if not isinstance(s1, BSplineSurface) or not isinstance(s2, BSplineSurface):
        raise GeometryError("intersect_surfaces needs two BSplineSurface values")
    for k, s in enumerate((s1, s2), 1):
        if s.dim != 3:
            raise GeometryError(f"surface {k} is {s.dim}D; intersection needs 3D surfaces")
    check_tolerance(tol)
    if method not in METHODS:
        raise ParameterError(f"unknown intersection method {method!r}; choose one of {METHODS}")
    if same_surface(s1, s2):
        return _whole_overlap(s1, method)
    if method == "subdivision":
        res = intersect_surfaces_subdivision(s1, s2, tol, flatness)
    elif method == "affine-frame":
        res = intersect_surfaces_marching(s1, s2, tol, flatness)
    elif method == "difference":
        res = intersect_surfaces_difference(s1, s2, tol, flatness)
    else:
        raise ParameterError(f"unknown intersection method {method!r}; choose one of {METHODS}")
    return _with_tangent_points_on_curves(s1, s2, res, tol)


def same_surface(s1: BSplineSurface, s2: BSplineSurface) -> bool:
    """True when both are the same surface with the same parametrization (equal degrees,
    knots, poles and weights): every point coincides, so the whole domain is an overlap.

    Checked before any subdivision: a surface against itself meets everywhere, and the
    subdivision would cut it to the leaf depth over its whole area (millions of leaf
    pairs, gigabytes) before reporting cells of that overlap one by one.
    """
    if s1 is s2:
        return True
    if (s1.degree_u, s1.degree_v) != (s2.degree_u, s2.degree_v):
        return False
    if s1.points.shape != s2.points.shape or (s1.weights is None) != (s2.weights is None):
        return False
    same = (np.array_equal(s1.knots_u, s2.knots_u) and np.array_equal(s1.knots_v, s2.knots_v)
            and np.array_equal(s1.points, s2.points))
    return bool(same and (s1.weights is None or np.array_equal(s1.weights, s2.weights)))


def _whole_overlap(s: BSplineSurface, method: str) -> SurfaceIntersection:
    """The answer for a surface against itself: no curves, no tangent points, one overlap
    cell covering the whole domain on both."""
    (u0, u1), (v0, v1) = s.domain
    box = (u0, u1, v0, v1)
    empty3, empty2 = read_only_as(np.zeros((0, 3))), read_only_as(np.zeros((0, 2)))
    return SurfaceIntersection((), empty3, empty2, empty2, ((box, box),), method,
                               {"coincident": 1})


# Normals parallel within this angle (radians) at a point of both surfaces: a tangent point.
TANGENT_SIN = 1e-6


def _tangent_refine(s1, s2, uv1, uv2, iters: int = 30):
    """Levenberg-Marquardt on [S1 - S2, n1 x n2] (5 independent residuals, 4 unknowns).

    Converges to zero residual only where the surfaces meet *and* are tangent; at an
    ordinary crossing the normal term keeps the residual away from zero. The Jacobian
    is taken by central differences (the residual needs normals, i.e. first derivatives).
    """
    x = np.concatenate([uv1, uv2], axis=1).astype(float)
    (a1, b1), (c1, d1) = s1.domain
    (a2, b2), (c2, d2) = s2.domain
    lo, hi = np.array([a1, c1, a2, c2]), np.array([b1, d1, b2, d2])
    h = 1e-7 * (hi - lo)

    def point_normal(s, u, v):
        d = s.derivatives(u, v, 1)  # one evaluation gives the point and the normal
        n = np.cross(d[(1, 0)], d[(0, 1)])
        ln = np.linalg.norm(n, axis=1, keepdims=True)
        return d[(0, 0)], np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)

    def res(x):
        xc = np.clip(x, lo, hi)
        p1, n1 = point_normal(s1, xc[:, 0], xc[:, 1])
        p2, n2 = point_normal(s2, xc[:, 2], xc[:, 3])
        return np.concatenate([p1 - p2, np.cross(n1, n2)], axis=1)

    f = res(x)
    err = np.linalg.norm(f, axis=1)
    lam = np.full(len(x), 1e-6)
    # Candidates drop out once settled: the residual has stopped falling (an ordinary
    # crossing, where |n1 x n2| keeps it above zero, or a converged tangent point), or
    # the damping has saturated. Most candidates on transversal curves settle in a few
    # steps; iterating all of them 30 times cost 0.7 s of a 1 s intersection.
    active = np.ones(len(x), dtype=bool)
    e = np.eye(4) * h
    for _ in range(iters):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        xa, fa = x[idx], f[idx]
        # All eight offset points in one evaluation: the per-call cost of the B-spline
        # evaluator dominates for the few candidates of a typical curve.
        k = len(idx)
        fd = res(np.concatenate([xa + e[q] * sgn for q in range(4) for sgn in (1, -1)]))
        fd = fd.reshape(4, 2, k, -1)
        jac = np.stack([(fd[q, 0] - fd[q, 1]) / (2 * h[q]) for q in range(4)], axis=2)
        jtj = np.einsum("kiq,kir->kqr", jac, jac)
        g = np.einsum("kiq,ki->kq", jac, fa)
        diag = np.einsum("kqq->kq", jtj)[:, :, None] * np.eye(4)
        damp = lam[idx, None, None] * (diag + 1e-12 * np.eye(4))
        xn = np.clip(xa + np.linalg.solve(jtj + damp, -g[..., None])[..., 0], lo, hi)
        fn = res(xn)
        en = np.linalg.norm(fn, axis=1)
        better = en < err[idx]
        gain = err[idx] - en
        x[idx] = np.where(better[:, None], xn, xa)
        f[idx] = np.where(better[:, None], fn, fa)
        settled = (better & (gain <= 1e-9 * err[idx])) | (err[idx] == 0.0)
        err[idx] = np.minimum(en, err[idx])
        lam[idx] = np.clip(np.where(better, lam[idx] * 0.3, lam[idx] * 10), 1e-15, 1e8)
        active[idx] = ~(settled | (lam[idx] >= 1e8))
    dist = np.linalg.norm(f[:, :3], axis=1)
    sin = np.linalg.norm(f[:, 3:], axis=1)
    p1 = s1.evaluate(x[:, 0], x[:, 1]).reshape(-1, 3)
    p2 = s2.evaluate(x[:, 2], x[:, 3]).reshape(-1, 3)
    return x[:, :2], x[:, 2:], 0.5 * (p1 + p2), dist, sin


def _with_tangent_points_on_curves(s1, s2, res: SurfaceIntersection, tol: float):
    """Add the tangent points that lie *on* intersection curves, and merge duplicates.

    Where two intersection branches cross (the Steinmetz ellipses at (0, +-1, 0)) the
    surfaces are tangent: a singular point of the intersection, reported in
    ``tangent_points`` as well as lying on the curves, whatever the method. Candidates
    are the local minima of |n1 x n2| along each curve; each is refined on
    [S1 - S2, n1 x n2] and kept if both vanish (distance <= tol, normals parallel within
    TANGENT_SIN). Points within sqrt(tol * size) of each other are one contact (a
    tangent point is only located to about sqrt(tol * curvature radius) along the
    contact, so the tracers' sub-patch runs find the same point several times).
    """
    if res.tangent_params2 is None:
        return res
    c1, c2 = [np.zeros((0, 2))], [np.zeros((0, 2))]
    for c in res.curves:
        if c.params2 is None or len(c.points) < 3:
            continue
        n1 = s1.normal(c.params1[:, 0], c.params1[:, 1]).reshape(-1, 3)
        n2 = s2.normal(c.params2[:, 0], c.params2[:, 1]).reshape(-1, 3)
        sin = np.linalg.norm(np.cross(n1, n2), axis=1)
        pts = np.asarray(c.points)
        if c.closed:
            prev, nxt = np.roll(sin, 1), np.roll(sin, -1)
            h_prev = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1)
        else:
            prev, nxt = np.r_[np.inf, sin[:-1]], np.r_[sin[1:], np.inf]
            h_prev = np.r_[np.inf, np.linalg.norm(np.diff(pts, axis=0), axis=1)]
        h_next = np.roll(h_prev, -1) if c.closed else np.r_[h_prev[1:], np.inf]
        # Near a tangent point |n1 x n2| grows like c |s - s0| along the curve, so a zero
        # between the nodes next to a sampled minimum is possible only if that minimum is
        # within the slope times the node spacing. A smooth minimum well above that
        # (sin ~ m + q (s - s0)^2 with m >> q h^2) is an ordinary crossing: no candidate.
        # (The end of an open curve has one neighbour; zero spacings make a node its own
        # neighbour, with an infinite reach.)
        with np.errstate(invalid="ignore", divide="ignore"):
            s_prev = np.nan_to_num(np.abs(prev - sin) / h_prev, nan=0.0, posinf=np.inf)
            s_next = np.nan_to_num(np.abs(nxt - sin) / h_next, nan=0.0, posinf=np.inf)
            h = np.maximum(np.where(np.isfinite(h_prev), h_prev, 0.0),
                           np.where(np.isfinite(h_next), h_next, 0.0))
            reach = np.nan_to_num(4.0 * np.maximum(s_prev, s_next) * h, nan=np.inf)
        cand = np.flatnonzero((sin <= prev) & (sin <= nxt) & (sin < 0.2) & (sin <= reach))
        c1.append(c.params1[cand])
        c2.append(c.params2[cand])
    uv1, uv2 = np.concatenate(c1), np.concatenate(c2)
    if len(uv1) == 0 and len(res.tangent_points) <= 1:
        return res
    m1, m2, mp, dist, sin = _tangent_refine(s1, s2, uv1, uv2)
    ok = (dist <= tol) & (sin <= TANGENT_SIN)
    # Points the method itself reported stay (a touching point need not be a crossing).
    pts = np.vstack([np.reshape(res.tangent_points, (-1, 3)), mp[ok]])
    par1 = np.vstack([np.reshape(res.tangent_params1, (-1, 2)), m1[ok]])
    par2 = np.vstack([np.reshape(res.tangent_params2, (-1, 2)), m2[ok]])
    reps = cluster_points(pts, float(np.sqrt(tol * bounding_diagonal(s1, s2))))
    if len(reps) == len(res.tangent_points):
        return res
    stats = dict(res.stats)
    stats["tangent_points"] = len(reps)
    return SurfaceIntersection(
        res.curves,
        read_only_as(pts[reps]),
        read_only_as(par1[reps]),
        read_only_as(par2[reps]),
        res.overlaps,
        res.method,
        stats,
    )


def _frame_step(s: BSplineSurface, uv: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Parameter steps (du, dv) with S_u du + S_v dv closest to the 3D steps d."""
    g = s.derivatives(uv[:, 0], uv[:, 1], 1)
    jac = np.stack([g[(1, 0)], g[(0, 1)]], axis=2)  # (k, 3, 2)
    jtj = np.einsum("kiq,kir->kqr", jac, jac) + 1e-300 * np.eye(2)
    return np.linalg.solve(jtj, np.einsum("kiq,ki->kq", jac, d)[..., None])[..., 0]


def densify(
    result: SurfaceIntersection,
    s1: BSplineSurface,
    s2: BSplineSurface | None,
    sag: float,
    tol: float,
    plane: tuple[np.ndarray, np.ndarray] | None = None,
    max_rounds: int = 10,
) -> SurfaceIntersection:
    """Insert true curve points until every chord is within ``sag`` of the curve.

    The midpoint (in parameters) of every chord is moved onto the intersection (Newton
    steps, as for the vertices); where it lies farther than ``sag`` from the chord it is
    inserted and both halves are checked again. For drawings and CNC contours, whose
    accuracy is that of the chords, not only of the vertices.

    Args:
        result: an intersection result of s1 with s2 (or with ``plane`` = (origin, normal)).
        sag: largest allowed chord-to-curve distance (> 0).
        tol: inserted points are within tol of both surfaces, like the others.
    """
    sag = check_tolerance(sag, "sag")
    tol = check_tolerance(tol)
    curves = []
    for c in result.curves:
        pts, uv1 = np.array(c.points), np.array(c.params1)
        uv2 = None if c.params2 is None else np.array(c.params2)
        for _ in range(max_rounds):
            nxt = np.r_[np.arange(1, len(pts)), 0] if c.closed else np.arange(1, len(pts))
            cur = np.arange(len(nxt))
            a, b = pts[cur], pts[nxt]
            # Start values from the chord midpoint mapped through the tangent frame at the
            # chord's first vertex (not the parameter midpoint, which is wrong across the
            # seam of a closed surface).
            m1 = clip_to_domain(s1, uv1[cur] + _frame_step(s1, uv1[cur], 0.5 * (b - a)))
            if plane is not None:
                m1, mp, res = refine_onto_plane(s1, m1, np.ones_like(m1, bool), *plane)
                m2 = None
            else:
                m2 = clip_to_domain(s2, uv2[cur] + _frame_step(s2, uv2[cur], 0.5 * (b - a)))
                m1, m2, mp, res = refine_pairs(s1, s2, m1, m2)
            ab = b - a
            den = np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-300)
            t = np.clip(np.einsum("kd,kd->k", mp - a, ab) / den, 0, 1)
            dev = np.linalg.norm(mp - a - t[:, None] * ab, axis=1)
            # only points that converged next to their chord are inserted
            near = np.linalg.norm(mp - 0.5 * (a + b), axis=1) <= np.sqrt(den)
            far = (dev > sag) & near & (res <= tol)
            if not far.any():
                break
            if len(pts) + int(far.sum()) > 10_000_000:
                raise BudgetError(f"densify: sag {sag} needs more than 10,000,000 points")
            # insert midpoints after their chord's first vertex
            order = np.argsort(np.r_[np.arange(len(pts)), cur[far] + 0.5], kind="stable")
            pts = np.vstack([pts, mp[far]])[order]
            uv1 = np.vstack([uv1, m1[far]])[order]
            if uv2 is not None:
                uv2 = np.vstack([uv2, m2[far]])[order]
        curves.append(
            IntersectionCurve(read_only_as(pts), read_only_as(uv1),
                              None if uv2 is None else read_only_as(uv2), c.closed)
        )
    return SurfaceIntersection(
        tuple(curves),
        result.tangent_points,
        result.tangent_params1,
        result.tangent_params2,
        result.overlaps,
        result.method,
        result.stats,
    )
