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

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.kernel.bspline.flatness import curve_depth, rational_curve_depth
from cgdsl.kernel.bspline.splines import BSplineCurve
from cgdsl.kernel.intersection.curve_kernels import (
    Pieces,
    leaf_seeds,
    newton_pairs,
    pieces,
    project_points,
)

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


def _depth(ctrl: np.ndarray, rational: bool, eps: float) -> int:
    pts = ctrl[..., :-1] / ctrl[..., -1:]
    if rational:
        return int(rational_curve_depth(pts, ctrl[..., -1], eps).max())
    return int(curve_depth(pts, eps).max())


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
    pc1, pc2 = pieces(c1, dim), pieces(c2, dim)
    pts_all = np.concatenate([_pad(c1.points, dim), _pad(c2.points, dim)])
    diag = float(np.linalg.norm(pts_all.max(0) - pts_all.min(0))) or 1.0
    check_size(tol, diag)
    # The chords only seed Newton, so the flattening tolerance can be coarser than tol;
    # that keeps the depth (and the number of pairs) small at tiny tolerances.
    eps = max(tol, 1e-3 * diag)
    r1 = _depth(pc1.ctrl, c1.rational, eps)
    r2 = _depth(pc2.ctrl, c2.rational, eps)
    s0, t0 = leaf_seeds(pc1, pc2, r1, r2, eps + tol, 2 * eps + tol, MAX_PAIRS)
    empty = CurveIntersection(
        _ro(np.zeros((0, c1.dim))), _ro(np.zeros((0, 2))), _ro(np.zeros(0), bool)
    )
    if s0.size == 0:
        return empty
    # Newton stops at the rounding floor of the coordinates or when its parameters no
    # longer move (a pair of segments that only come close).
    floor = 8 * np.finfo(float).eps * max(1.0, float(np.abs(c1.points).max()),
                                          float(np.abs(c2.points).max()))
    (a1, b1), (a2, b2) = c1.domain, c2.domain
    s, t, pts, err, d1, d2 = newton_pairs(pc1, pc2, s0, t0, floor, 1e-15 * max(b1 - a1, b2 - a2))
    ok = err <= tol
    if not ok.any():
        return empty
    hits = _Hits(s[ok], t[ok], pts[ok], d1[ok], d2[ok])
    return _cluster_curve_hits(pc1, pc2, hits, tol, c1.dim if c1.dim == c2.dim else dim)


@dataclass(frozen=True)
class _Hits:
    s: np.ndarray
    t: np.ndarray
    pts: np.ndarray
    d1: np.ndarray
    d2: np.ndarray


def _cluster_curve_hits(
    pc1: Pieces, pc2: Pieces, h: _Hits, tol: float, d: int
) -> CurveIntersection:
    """Merge Newton results into points, tangential points and overlap intervals."""
    order = np.argsort(h.s, kind="stable")
    s, t, pts, d1, d2 = h.s[order], h.t[order], h.pts[order], h.d1[order], h.d2[order]
    lo_dom, hi_dom = pc1.domain
    a2, b2 = pc2.domain
    width = 1e-15 * (b2 - a2)
    # Consecutive hits (by s) belong to one cluster when the curves stay within tol
    # between them: checked at the midpoint by projecting onto curve 2.
    if s.size > 1:
        gap = pts[1:] - pts[:-1]
        same_pt = np.sqrt(np.sum(gap * gap, axis=1)) <= tol
        sm, tm = 0.5 * (s[1:] + s[:-1]), 0.5 * (t[1:] + t[:-1])
        joined = same_pt | (project_points(pc1, pc2, sm, tm, width)[0] <= tol)
    else:
        joined = np.zeros(0, bool)
    starts = np.r_[0, np.flatnonzero(~joined) + 1]
    ends = np.r_[starts[1:], s.size]
    # Overlap test, for all clusters at once: the curves coincide (within tol / 8) a
    # little beyond both ends of the cluster; a tangential contact separates
    # quadratically and fails it.
    cs0, cs1, ct0, ct1 = s[starts], s[ends - 1], t[starts], t[ends - 1]
    probe_step = 0.05 * (hi_dom - lo_dom)
    probes = np.stack([cs0 - probe_step, 0.5 * (cs0 + cs1), cs1 + probe_step], 1)
    probes = np.clip(probes, lo_dom, hi_dom)
    guess = np.stack([ct0, 0.5 * (ct0 + ct1), ct1], 1)
    near = project_points(pc1, pc2, probes.ravel(), guess.ravel(), width)[0].reshape(-1, 3)
    near = near <= tol / 8
    near[:, 0] &= probes[:, 0] < cs0  # a probe clipped onto the hit itself proves nothing
    near[:, 2] &= probes[:, 2] > cs1
    overlapping = near[:, 1] & (near[:, 0] | near[:, 2])
    # One point per cluster: its middle hit (for a tangential contact the hits straddle
    # the contact point); tangential where the unit tangents are parallel.
    mid = starts + (ends - starts) // 2
    u1 = d1[mid] / np.maximum(np.sqrt(np.sum(d1[mid] ** 2, axis=1)), 1e-300)[:, None]
    u2 = d2[mid] / np.maximum(np.sqrt(np.sum(d2[mid] ** 2, axis=1)), 1e-300)[:, None]
    if u1.shape[1] == 2:
        sin = np.abs(u1[:, 0] * u2[:, 1] - u1[:, 1] * u2[:, 0])
    else:
        sin = np.sqrt(np.sum(np.cross(u1, u2) ** 2, axis=1))
    tangential = sin < 1e-3
    keep: list[int] = []  # clusters reported as points
    overlaps: list[tuple[tuple[float, float], tuple[float, float]]] = []
    covered_to = -np.inf
    for c in range(len(starts)):
        if cs1[c] <= covered_to:
            continue  # inside an overlap already reported
        if overlapping[c]:
            lo = (
                _extend_overlap(pc1, pc2, cs0[c], ct0[c], lo_dom, tol, width)
                if near[c, 0]
                else (float(cs0[c]), float(ct0[c]))
            )
            hi = (
                _extend_overlap(pc1, pc2, cs1[c], ct1[c], hi_dom, tol, width)
                if near[c, 2]
                else (float(cs1[c]), float(ct1[c]))
            )
            overlaps.append(((lo[0], hi[0]), (min(lo[1], hi[1]), max(lo[1], hi[1]))))
            covered_to = hi[0]
            continue
        keep.append(c)
    if overlaps:  # drop points that fall inside an overlap interval
        keep = [
            c for c in keep
            if not any(o[0][0] - 1e-12 <= s[mid[c]] <= o[0][1] + 1e-12 for o in overlaps)
        ]
    seam = 1e-6 * (hi_dom - lo_dom)
    if (
        len(keep) > 1
        and cs0[keep[0]] - lo_dom <= seam
        and hi_dom - cs1[keep[-1]] <= seam
        and _closed(pc1, tol)
        and np.sqrt(np.sum((pts[mid[keep[-1]]] - pts[mid[keep[0]]]) ** 2)) <= tol
    ):
        keep.pop()  # a closed curve 1 meets curve 2 at its seam: at s = a and again at s = b
    idx = mid[np.array(keep, dtype=np.int64)]
    tan = tangential[np.array(keep, dtype=np.int64)]
    return CurveIntersection(
        _ro(pts[idx][:, :d].reshape(-1, d)),
        _ro(np.stack([s[idx], t[idx]], 1).reshape(-1, 2)),
        _ro(tan, bool),
        tuple(overlaps),
    )


def _closed(pc: Pieces, tol: float) -> bool:
    first, last = pc.ctrl[0, 0], pc.ctrl[-1, -1]
    gap = first[:-1] / first[-1] - last[:-1] / last[-1]
    return bool(np.sqrt(np.sum(gap * gap)) <= tol)


def _pad(x: np.ndarray, dim: int) -> np.ndarray:
    if x.shape[1] < dim:
        return np.concatenate([x, np.zeros((x.shape[0], dim - x.shape[1]))], axis=1)
    return x


def _extend_overlap(
    pc1: Pieces, pc2: Pieces, s_in: float, t_in: float, s_out: float, tol: float, width: float
) -> tuple[float, float]:
    """Bisect between s_in (curves within tol) and s_out for the end of an overlap."""
    d_out, t_out = project_points(pc1, pc2, np.array([s_out]), np.array([t_in]), width)
    if d_out[0] <= tol:
        return float(s_out), float(t_out[0])
    s_a, t_a, s_b = float(s_in), float(t_in), float(s_out)
    for _ in range(40):
        sm = 0.5 * (s_a + s_b)
        dm, tm = project_points(pc1, pc2, np.array([sm]), np.array([t_a]), width)
        if dm[0] <= tol:
            s_a, t_a = sm, float(tm[0])
        else:
            s_b = sm
    return s_a, t_a
