"""Intersection of B-spline curves (seed 11.6) and the result types of all intersections.

`intersect_curves` is algorithm 11.6.1 run breadth-first: instead of one stack entry at a
time, every surviving pair of Bezier segments of a level is box-tested and halved with one
numpy call (same pairs, same result as the stack order, far fewer Python steps). Both
curves are first cut into Bezier pieces (11.1); the a-priori depth of (11.4.1) (polynomial)
or (11.9.15) (rational) says when a segment may be replaced by its chord. The crossing of
the two chords is then refined by damped Gauss-Newton on c1(s) - c2(t) so that every
reported point is within ``tol`` of both curves.

Tangential contacts are reported with a flag, overlaps (pieces within tol of each other
over a parameter interval) as parameter intervals instead of a cloud of points.

Surface intersections live in :mod:`cgdsl.kernel.intersection.surface_surface` (subdivision, 11.7,
11.8) and :mod:`cgdsl.kernel.intersection.marching` (tracers 11.10, 11.11, loops 11.12); their
result types are defined here.

Pure numpy; no lark, trimesh, OCP, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cgdsl.errors import BudgetError, GeometryError, ParameterError
from cgdsl.kernel.bspline.flatness import curve_depth, rational_curve_depth
from cgdsl.kernel.bspline.splines import BSplineCurve, control_boxes, split_curves

__all__ = [
    "CurveIntersection",
    "IntersectionCurve",
    "SurfaceIntersection",
    "intersect_curves",
    "check_tolerance",
    "MAX_PAIRS",
]

# Largest number of candidate pairs kept at one level; beyond it the inputs are almost
# certainly overlapping over a large region at a tiny tolerance.
MAX_PAIRS = 2_000_000


def check_tolerance(tol: float, name: str = "tol") -> float:
    """A finite tolerance > 0, else ParameterError."""
    try:
        t = float(tol)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number > 0, got {tol!r}") from None
    if not np.isfinite(t) or t <= 0:
        raise ParameterError(f"{name} must be a finite number > 0, got {tol}")
    return t


def check_size(tol: float, size: float) -> None:
    """Refuse a tolerance as large as the inputs themselves (every answer would do)."""
    if tol >= size:
        raise ParameterError(
            f"tol = {tol:g} is not smaller than the size of the inputs ({size:.3g}); "
            "give a tolerance well below the size of the geometry"
        )


def _ro(a: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class CurveIntersection:
    """Result of :func:`intersect_curves`.

    Attributes:
        points: (k, d) intersection points (within tol of both curves).
        params: (k, 2) parameters (s on curve 1, t on curve 2), sorted by s.
        tangential: (k,) True where the curves touch (parallel tangents).
        overlaps: ((s0, s1), (t0, t1)) parameter intervals where the curves coincide.
    """

    points: np.ndarray
    params: np.ndarray
    tangential: np.ndarray
    overlaps: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = ()

    __cg_members__ = ("points", "params", "tangential", "overlaps", "count")

    @property
    def count(self) -> int:
        return int(self.points.shape[0])


@dataclass(frozen=True, eq=False)
class IntersectionCurve:
    """One intersection curve as a polyline.

    Attributes:
        points: (k, 3) points, each within tol of both surfaces (of the surface and the
            plane for sections).
        params1: (k, 2) (u, v) on the first surface.
        params2: (k, 2) (u, v) on the second surface, or None for a plane section.
        closed: True when the curve is a closed loop (last point joins the first).
    """

    points: np.ndarray
    params1: np.ndarray
    params2: np.ndarray | None
    closed: bool

    __cg_members__ = ("points", "params1", "params2", "closed", "length")

    @property
    def length(self) -> float:
        pts = self.points
        if self.closed and len(pts) > 1:
            pts = np.vstack([pts, pts[:1]])
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


@dataclass(frozen=True, eq=False)
class SurfaceIntersection:
    """Result of a surface/surface or surface/plane intersection.

    Attributes:
        curves: the intersection curves.
        tangent_points: (k, 3) isolated points where the surfaces touch.
        tangent_params1, tangent_params2: (k, 2) their parameters (params2 None for planes).
        overlaps: parameter boxes ((u0, u1, v0, v1) on surface 1, same on surface 2 or None)
            of cells where the surfaces coincide within tol.
        method: "subdivision", "affine-frame" or "difference".
        stats: counters (pairs tested, leaves, seeds, steps...) for reports and benchmarks.
    """

    curves: tuple[IntersectionCurve, ...]
    tangent_points: np.ndarray
    tangent_params1: np.ndarray
    tangent_params2: np.ndarray | None
    overlaps: tuple[tuple[tuple[float, ...], tuple[float, ...] | None], ...] = ()
    method: str = "subdivision"
    stats: dict[str, int] = field(default_factory=dict)

    __cg_members__ = ("curves", "tangent_points", "overlaps", "method", "count")

    @property
    def count(self) -> int:
        return len(self.curves)


# ------------------------------------------------------------------------ curve / curve


def _pieces(curve: BSplineCurve, dim: int) -> tuple[np.ndarray, np.ndarray]:
    bz = curve.bezier_pieces()
    ctrl = np.array(bz.control)
    if curve.dim < dim:  # a 2D curve meeting a 3D one lies in z = 0
        ctrl = np.concatenate([ctrl[..., :-1], np.zeros(ctrl.shape[:2] + (1,)), ctrl[..., -1:]], 2)
    return ctrl, np.array(bz.intervals)


def _depth(ctrl: np.ndarray, rational: bool, eps: float) -> int:
    pts = ctrl[..., :-1] / ctrl[..., -1:]
    if rational:
        return int(rational_curve_depth(pts, ctrl[..., -1], eps).max())
    return int(curve_depth(pts, eps).max())


def _box_overlap(b1: np.ndarray, b2: np.ndarray, pad: float) -> np.ndarray:
    return np.all((b1[:, 0] <= b2[:, 1] + pad) & (b2[:, 0] <= b1[:, 1] + pad), axis=1)


def _segment_closest(a1, b1, a2, b2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segment pairs: parameters s, t in [0, 1] and the distance."""
    d1, d2, r = b1 - a1, b2 - a2, a1 - a2
    aa = np.einsum("nd,nd->n", d1, d1)
    ee = np.einsum("nd,nd->n", d2, d2)
    ff = np.einsum("nd,nd->n", d2, r)
    cc = np.einsum("nd,nd->n", d1, r)
    bb = np.einsum("nd,nd->n", d1, d2)
    den = aa * ee - bb * bb
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(den > 1e-300, (bb * ff - cc * ee) / den, 0.0)
        s = np.clip(s, 0, 1)
        t = np.where(ee > 0, (bb * s + ff) / ee, 0.0)
        t_cl = np.clip(t, 0, 1)
        s = np.where(t != t_cl, np.clip(np.where(aa > 0, (bb * t_cl - cc) / aa, 0.0), 0, 1), s)
    t = t_cl
    dist = np.linalg.norm(a1 + s[:, None] * d1 - a2 - t[:, None] * d2, axis=1)
    return s, t, dist


def _newton_curves(c1: BSplineCurve, c2: BSplineCurve, s, t, dim: int, iters: int = 40):
    """Damped Gauss-Newton (Levenberg-Marquardt) on c1(s) - c2(t), vectorized."""
    (a1, b1), (a2, b2) = c1.domain, c2.domain

    def ev(c: BSplineCurve, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = c.derivatives(x, 1)
        if c.dim < dim:
            d = np.concatenate([d, np.zeros(d.shape[:2] + (1,))], axis=2)
        return d[0], d[1]

    lam = np.full(s.shape, 1e-9)
    p1, d1 = ev(c1, s)
    p2, d2 = ev(c2, t)
    f = p1 - p2
    err = np.linalg.norm(f, axis=1)
    for _ in range(iters):
        jtj = np.stack(
            [
                np.stack([np.einsum("nd,nd->n", d1, d1), -np.einsum("nd,nd->n", d1, d2)], -1),
                np.stack([-np.einsum("nd,nd->n", d1, d2), np.einsum("nd,nd->n", d2, d2)], -1),
            ],
            -2,
        )
        g = np.stack([np.einsum("nd,nd->n", d1, f), -np.einsum("nd,nd->n", d2, f)], -1)
        scale = np.maximum(np.trace(jtj, axis1=1, axis2=2), 1e-300)
        jtj = jtj + (lam * scale)[:, None, None] * np.eye(2)
        step = np.linalg.solve(jtj, -g[..., None])[..., 0]
        s_new = np.clip(s + step[:, 0], a1, b1)
        t_new = np.clip(t + step[:, 1], a2, b2)
        q1, e1 = ev(c1, s_new)
        q2, e2 = ev(c2, t_new)
        fn = q1 - q2
        en = np.linalg.norm(fn, axis=1)
        better = en <= err
        s, t = np.where(better, s_new, s), np.where(better, t_new, t)
        p1 = np.where(better[:, None], q1, p1)
        d1 = np.where(better[:, None], e1, d1)
        d2 = np.where(better[:, None], e2, d2)
        f = np.where(better[:, None], fn, f)
        err = np.where(better, en, err)
        lam = np.where(better, lam * 0.3, lam * 10)
        lam = np.clip(lam, 1e-12, 1e6)
    return s, t, p1 - 0.5 * f, err, d1, d2


def _halve_paired(
    seg: np.ndarray, lo: np.ndarray, hi: np.ndarray, pairs: np.ndarray, side: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split at their middle parameter the segments of one curve that are still paired.

    ``side`` is the column of ``pairs`` naming that curve's segments. Returns the new
    segment stack (all left halves, then all right halves), their parameter intervals and
    the pairs, each remapped to both halves.
    """
    used, inv = np.unique(pairs[:, side], return_inverse=True)
    left, right = split_curves(seg[used])
    mid = 0.5 * (lo[used] + hi[used])
    to_left, to_right = pairs.copy(), pairs.copy()
    to_left[:, side], to_right[:, side] = inv, inv + len(used)
    return (
        np.concatenate([left, right]),
        np.r_[lo[used], mid],
        np.r_[mid, hi[used]],
        np.concatenate([to_left, to_right]),
    )


def intersect_curves(c1: BSplineCurve, c2: BSplineCurve, tol: float = 1e-6) -> CurveIntersection:
    """All intersections of two B-spline curves (algorithm 11.6.1).

    Args:
        c1, c2: the curves (2D or 3D; a 2D curve against a 3D one is taken in z = 0).
        tol: distance tolerance > 0: every returned point is within tol of both curves.

    Returns:
        A :class:`CurveIntersection`: points with parameters on both curves, tangential
        flags, and overlapping stretches as parameter intervals.
    """
    tol = check_tolerance(tol)
    if not isinstance(c1, BSplineCurve) or not isinstance(c2, BSplineCurve):
        raise GeometryError("intersect_curves needs two BSplineCurve values")
    dim = max(c1.dim, c2.dim)
    ctrl1, int1 = _pieces(c1, dim)
    ctrl2, int2 = _pieces(c2, dim)
    pts_all = np.concatenate([_pad(c1.points, dim), _pad(c2.points, dim)])
    diag = float(np.linalg.norm(pts_all.max(0) - pts_all.min(0))) or 1.0
    check_size(tol, diag)
    # The chords only seed Newton, so the flattening tolerance can be coarser than tol;
    # that keeps the depth (and the number of pairs) small at tiny tolerances.
    eps = max(tol, 1e-3 * diag)
    r1 = _depth(ctrl1, c1.rational, eps)
    r2 = _depth(ctrl2, c2.rational, eps)

    # Segment stacks: homogeneous control points and the parameter interval of each.
    seg1, lo1, hi1 = ctrl1, int1[:, 0], int1[:, 1]
    seg2, lo2, hi2 = ctrl2, int2[:, 0], int2[:, 1]
    pairs = np.stack(np.meshgrid(np.arange(len(seg1)), np.arange(len(seg2)), indexing="ij"), -1)
    pairs = pairs.reshape(-1, 2)
    pad = eps + tol
    level1 = level2 = 0
    while True:
        box1, box2 = control_boxes(seg1), control_boxes(seg2)
        pairs = pairs[_box_overlap(box1[pairs[:, 0]], box2[pairs[:, 1]], pad)]
        split1, split2 = level1 < r1, level2 < r2
        if not (split1 or split2) or pairs.size == 0:
            break
        if len(pairs) * (2 if split1 else 1) * (2 if split2 else 1) > MAX_PAIRS:
            raise BudgetError(
                f"curve intersection needs more than {MAX_PAIRS} segment pairs at level "
                f"{max(level1, level2)}: the curves overlap over a long stretch; use a larger tol"
            )
        if split1:
            seg1, lo1, hi1, pairs = _halve_paired(seg1, lo1, hi1, pairs, 0)
            level1 += 1
        if split2:
            seg2, lo2, hi2, pairs = _halve_paired(seg2, lo2, hi2, pairs, 1)
            level2 += 1

    empty = CurveIntersection(
        _ro(np.zeros((0, c1.dim))), _ro(np.zeros((0, 2))), _ro(np.zeros(0), bool)
    )
    if pairs.size == 0:
        return empty
    # Leaves: chords of both segments; their closest points seed Newton.
    cart1 = seg1[..., :-1] / seg1[..., -1:]
    cart2 = seg2[..., :-1] / seg2[..., -1:]
    i, j = pairs[:, 0], pairs[:, 1]
    s, t, dist = _segment_closest(cart1[i, 0], cart1[i, -1], cart2[j, 0], cart2[j, -1])
    keep = dist <= 2 * eps + tol
    i, j, s, t = i[keep], j[keep], s[keep], t[keep]
    if i.size == 0:
        return empty
    s0 = lo1[i] + s * (hi1[i] - lo1[i])
    t0 = lo2[j] + t * (hi2[j] - lo2[j])
    s, t, pts, err, d1, d2 = _newton_curves(c1, c2, s0, t0, dim)
    ok = err <= tol
    s, t, pts, d1, d2 = s[ok], t[ok], pts[ok], d1[ok], d2[ok]
    if s.size == 0:
        return empty
    return _cluster_curve_hits(c1, c2, s, t, pts, d1, d2, tol, dim)


def _cluster_curve_hits(c1, c2, s, t, pts, d1, d2, tol, dim) -> CurveIntersection:
    """Merge Newton results into points, tangential points and overlap intervals."""
    order = np.argsort(s, kind="stable")
    s, t, pts, d1, d2 = s[order], t[order], pts[order], d1[order], d2[order]
    # Consecutive hits (by s) belong to one cluster when the curves stay within tol
    # between them: checked at the midpoint by projecting onto curve 2.
    if s.size > 1:
        sm = 0.5 * (s[1:] + s[:-1])
        tm = 0.5 * (t[1:] + t[:-1])
        same_pt = np.linalg.norm(pts[1:] - pts[:-1], axis=1) <= tol
        joined = same_pt | (_project_distance(c1, c2, sm, tm, dim) <= tol)
    else:
        joined = np.zeros(0, bool)
    starts = np.r_[0, np.flatnonzero(~joined) + 1]
    ends = np.r_[starts[1:], s.size]
    out_pts, out_par, out_tan, overlaps = [], [], [], []
    lo_dom, hi_dom = c1.domain
    probe_step = 0.05 * (hi_dom - lo_dom)
    covered_to = -np.inf
    for a, b in zip(starts, ends):
        cs, ct = s[a:b], t[a:b]
        if cs[-1] <= covered_to:
            continue  # inside an overlap already reported
        # Overlap test: the curves coincide (within tol / 8) a little beyond both ends of
        # the cluster; a tangential contact separates quadratically and fails it.
        probes = np.array([cs[0] - probe_step, 0.5 * (cs[0] + cs[-1]), cs[-1] + probe_step])
        probes = np.clip(probes, lo_dom, hi_dom)
        guess = np.array([ct[0], 0.5 * (ct[0] + ct[-1]), ct[-1]])
        near = _project_distance(c1, c2, probes, guess, dim) <= tol / 8
        near[0] &= probes[0] < cs[0]  # a probe clipped onto the hit itself proves nothing
        near[2] &= probes[2] > cs[-1]
        if near[1] and (near[0] or near[2]):
            lo = (
                _extend_overlap(c1, c2, cs[0], ct[0], lo_dom, tol, dim)
                if near[0]
                else (float(cs[0]), float(ct[0]))
            )
            hi = (
                _extend_overlap(c1, c2, cs[-1], ct[-1], hi_dom, tol, dim)
                if near[2]
                else (float(cs[-1]), float(ct[-1]))
            )
            overlaps.append(((lo[0], hi[0]), (min(lo[1], hi[1]), max(lo[1], hi[1]))))
            covered_to = hi[0]
            continue
        # One point for the cluster: its middle hit (for a tangential contact the hits
        # straddle the contact point).
        k = a + (b - a) // 2
        u1 = d1[k] / max(np.linalg.norm(d1[k]), 1e-300)
        u2 = d2[k] / max(np.linalg.norm(d2[k]), 1e-300)
        sin = np.linalg.norm(np.cross(_pad3(u1), _pad3(u2)))
        out_pts.append(pts[k])
        out_par.append((s[k], t[k]))
        out_tan.append(bool(sin < 1e-3))
    if overlaps:  # drop points that fall inside an overlap interval
        keep = [
            not any(o[0][0] - 1e-12 <= q[0] <= o[0][1] + 1e-12 for o in overlaps) for q in out_par
        ]
        out_pts = [x for x, k in zip(out_pts, keep) if k]
        out_par = [x for x, k in zip(out_par, keep) if k]
        out_tan = [x for x, k in zip(out_tan, keep) if k]
    d = c1.dim if c1.dim == c2.dim else dim
    p = np.array(out_pts).reshape(-1, dim)[:, :d] if out_pts else np.zeros((0, d))
    return CurveIntersection(
        _ro(p),
        _ro(np.array(out_par).reshape(-1, 2)),
        _ro(np.array(out_tan, bool), bool),
        tuple(overlaps),
    )


def _pad(x: np.ndarray, dim: int) -> np.ndarray:
    if x.shape[1] < dim:
        return np.concatenate([x, np.zeros((x.shape[0], dim - x.shape[1]))], axis=1)
    return x


def _pad3(x: np.ndarray) -> np.ndarray:
    return np.r_[x, np.zeros(3 - x.size)] if x.size < 3 else x


def _extend_overlap(c1, c2, s_in, t_in, s_out, tol, dim) -> tuple[float, float]:
    """Bisect between s_in (curves within tol) and s_out for the end of an overlap."""
    d_out, t_out = _project_distance(c1, c2, np.array([s_out]), np.array([t_in]), dim, True)
    if d_out[0] <= tol:
        return float(s_out), float(t_out[0])
    s_a, t_a, s_b = float(s_in), float(t_in), float(s_out)
    for _ in range(40):
        sm = 0.5 * (s_a + s_b)
        dm, tm = _project_distance(c1, c2, np.array([sm]), np.array([t_a]), dim, True)
        if dm[0] <= tol:
            s_a, t_a = sm, float(tm[0])
        else:
            s_b = sm
    return s_a, t_a


def _project_distance(c1, c2, s, t_guess, dim, with_params: bool = False):
    """Distance from c1(s) to curve 2 (Newton projection from t_guess)."""
    p = _pad(c1.evaluate(s).reshape(len(s), -1), dim)
    a, b = c2.domain
    t = np.array(t_guess, dtype=float)
    for _ in range(12):
        d = c2.derivatives(t, 2)
        q, dq, ddq = (_pad(d[k], dim) for k in range(3))
        r = q - p
        g = np.einsum("nd,nd->n", r, dq)
        h = np.einsum("nd,nd->n", dq, dq) + np.einsum("nd,nd->n", r, ddq)
        h = np.where(np.abs(h) > 1e-300, h, 1e-300)
        t = np.clip(t - g / np.where(h > 0, h, np.abs(h) + 1e-12), a, b)
    dist = np.linalg.norm(_pad(c2.evaluate(t).reshape(len(t), -1), dim) - p, axis=1)
    return (dist, t) if with_params else dist
