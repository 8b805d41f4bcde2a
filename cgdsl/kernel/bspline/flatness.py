"""Heights, flatness tests and a-priori subdivision depths (seed 11.3-11.5, 11.9).

All functions work on stacks of Bezier control nets at once: curves (N, n+1, d),
patches (N, m+1, n+1, d), and return one value per piece.

- (11.3.1)/(11.3.3): the height of a curve segment over its chord; the related
  quadrilateral A'B'C'D' of a patch (always a parallelogram, hence planar).
- (11.4.1), (11.4.4): a-priori depths r0 such that after r >= r0 midpoint subdivisions
  every piece lies within eps of its chord / related quadrilateral. The log is base 2
  (KERNEL.md: natural log would give too few levels).
- (11.5.4): the optimal flatness test (1 - 2^-(n-1)) max d(P_i, l(P0, Pn)) < eps; the
  distances are to the *line* through P0, Pn, as in (11.5.3).
- (11.5.2): the rational height bound; (11.9.15): the rational a-priori interval length
  (the max runs over 0 <= i <= n-2, the second differences that exist).

Pure numpy; no lark, trimesh, OCP, no I/O.
"""

from __future__ import annotations

import numpy as np

from cgdsl.errors import ParameterError

__all__ = [
    "point_segment_distance",
    "point_line_distance",
    "control_height",
    "related_quadrilateral",
    "curve_depth",
    "surface_depth",
    "flat_curve",
    "optimal_flatness_factor",
    "rational_height_bound",
    "rational_curve_interval",
    "rational_curve_depth",
    "rational_surface_depth",
    "MAX_DEPTH",
]

# Depths beyond this would mean 4^30 patches: refuse rather than loop for ever.
MAX_DEPTH = 30


def _check_eps(eps: float) -> float:
    eps = float(eps)
    if not np.isfinite(eps) or eps <= 0:
        raise ParameterError(f"tolerance must be a finite number > 0, got {eps}")
    return eps


def point_segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``x`` (..., d) to segments [a, b] (broadcast)."""
    ab = b - a
    den = np.einsum("...d,...d->...", ab, ab)
    t = np.einsum("...d,...d->...", x - a, ab)
    t = np.clip(np.divide(t, den, out=np.zeros_like(t), where=den > 0), 0.0, 1.0)
    return np.linalg.norm(x - a - t[..., None] * ab, axis=-1)


def point_line_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``x`` to the lines through a, b (to a itself where a == b)."""
    ab = b - a
    den = np.einsum("...d,...d->...", ab, ab)
    t = np.einsum("...d,...d->...", x - a, ab)
    t = np.divide(t, den, out=np.zeros_like(t), where=den > 0)
    return np.linalg.norm(x - a - t[..., None] * ab, axis=-1)


def control_height(points: np.ndarray) -> np.ndarray:
    """max_i d(P_i, segment P0 Pn) of curve nets (N, n+1, d): a bound on the height (11.3.1)."""
    return point_segment_distance(points, points[:, :1], points[:, -1:]).max(axis=1)


def related_quadrilateral(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(11.3.3): A' = A + D, B' = B - D, C' = C + D, D' = D - D, D = -(A + C - B - D) / 4.

    A, B, C, D are the corners r(a,c), r(b,c), r(b,d), r(a,d) in cyclic order. The result
    is a parallelogram (its diagonals share their midpoint), the plane through the edge
    midpoints of ABCD.
    """
    delta = -(a + c - b - d) / 4.0
    return a + delta, b - delta, c + delta, d - delta


def _depth_from_bound(bound: np.ndarray, eps: float) -> np.ndarray:
    """Smallest integer r >= 0 with bound * 4^-r <= eps, i.e. r >= log2(bound / eps) / 2."""
    with np.errstate(divide="ignore"):
        r0 = np.log2(np.maximum(bound, 0.0) / eps) / 2.0
    r = np.ceil(np.where(np.isfinite(r0), r0, 0.0) - 1e-12)
    r = np.maximum(r, 0).astype(np.int64)
    if r.size and r.max() > MAX_DEPTH:
        raise ParameterError(
            f"tolerance {eps} needs {int(r.max())} subdivision levels (limit {MAX_DEPTH}); "
            "use a larger tolerance"
        )
    return r


def curve_depth(points: np.ndarray, eps: float) -> np.ndarray:
    """(11.4.1): r0 = log2(n (n-1) L0 / (8 eps)) / 2, L0 = max ||Delta^2 P_i||, rounded up.

    Args:
        points: (N, n+1, d) Cartesian Bezier control points (polynomial curves).
        eps: tolerance > 0.

    Returns:
        (N,) int: after that many midpoint subdivisions every piece is within eps of its
        chord (Theorem 11.4.1). Degree 1 gives 0.
    """
    eps = _check_eps(eps)
    n = points.shape[1] - 1
    if n < 2:
        return np.zeros(points.shape[0], dtype=np.int64)
    d2 = points[:, 2:] - 2 * points[:, 1:-1] + points[:, :-2]
    l0 = np.linalg.norm(d2, axis=-1).max(axis=1)
    return _depth_from_bound(n * (n - 1) * l0 / 8.0, eps)


def _surface_second_differences(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """L1, L2, L3 of (11.4.6) for nets (N, m+1, n+1, d)."""
    m, n = points.shape[1] - 1, points.shape[2] - 1
    zero = np.zeros(points.shape[0])

    def mx(x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(x, axis=-1).reshape(points.shape[0], -1).max(axis=1)

    l1 = mx(points[:, 2:] - 2 * points[:, 1:-1] + points[:, :-2]) if m >= 2 else zero
    l2 = mx(points[:, 1:, 1:] - points[:, 1:, :-1] - points[:, :-1, 1:] + points[:, :-1, :-1])
    l3 = mx(points[:, :, 2:] - 2 * points[:, :, 1:-1] + points[:, :, :-2]) if n >= 2 else zero
    return l1, l2, l3


def surface_depth(points: np.ndarray, eps: float) -> np.ndarray:
    """(11.4.4): r0 = log2([m(m-1) L1 + 2mn L2 + n(n-1) L3] / (8 eps)) / 2, rounded up.

    Args:
        points: (N, m+1, n+1, d) Cartesian Bezier nets (polynomial patches).
        eps: tolerance > 0.

    Returns:
        (N,) int: after that many quarterings every sub-patch is within eps of its related
        quadrilateral and every boundary curve within eps of its chord (11.4.5).
    """
    eps = _check_eps(eps)
    m, n = points.shape[1] - 1, points.shape[2] - 1
    l1, l2, l3 = _surface_second_differences(points)
    bound = (m * (m - 1) * l1 + 2 * m * n * l2 + n * (n - 1) * l3) / 8.0
    return _depth_from_bound(bound, eps)


def optimal_flatness_factor(degree: int) -> float:
    """1 - 2^-(n-1): the sharp constant of (11.5.3)."""
    return 1.0 - 2.0 ** (-(degree - 1))


def flat_curve(points: np.ndarray, eps: float) -> np.ndarray:
    """(11.5.4): (1 - 2^-(n-1)) max_i d(P_i, l(P0, Pn)) < eps, per curve of (N, n+1, d)."""
    eps = _check_eps(eps)
    n = points.shape[1] - 1
    if n < 2:
        return np.ones(points.shape[0], dtype=bool)
    d = point_line_distance(points[:, 1:-1], points[:, :1], points[:, -1:]).max(axis=1)
    return optimal_flatness_factor(n) * d < eps


def rational_height_bound(points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(11.5.2): bound on the distance of a rational Bezier curve to the line R0 Rn.

    h(t) <= (1 - (1 + max(w0, wn) max_{0<i<n} w_i (2^(n-1) - 1) / (w0 wn))^-1)
            * max_{0<i<n} d(R_i, l(R0, Rn)).
    With all weights 1 this is (11.5.3).

    Args:
        points: (N, n+1, d) Cartesian control points; weights: (N, n+1) > 0.
    """
    n = points.shape[1] - 1
    if n < 2:
        return np.zeros(points.shape[0])
    d = point_line_distance(points[:, 1:-1], points[:, :1], points[:, -1:]).max(axis=1)
    w0, wn = weights[:, 0], weights[:, -1]
    ratio = np.maximum(w0, wn) * weights[:, 1:-1].max(axis=1) * (2.0 ** (n - 1) - 1) / (w0 * wn)
    return (1.0 - 1.0 / (1.0 + ratio)) * d


def _translate_to_centre(points: np.ndarray) -> np.ndarray:
    # R(t) - L(t) is translation invariant, but r = max ||R_i|| in (11.9.14) is not: the
    # bound is valid in every frame and smallest near the centre, so use the box centre.
    axes = tuple(range(1, points.ndim - 1))
    centre = 0.5 * (points.min(axis=axes, keepdims=True) + points.max(axis=axes, keepdims=True))
    return points - centre


def rational_curve_interval(points: np.ndarray, weights: np.ndarray, eps: float) -> np.ndarray:
    """(11.9.15): longest parameter interval (fraction of [0, 1]) within eps of its chord.

    With r = max ||R_i||, w = min w_i, D = max_{0<=i<=n-2} ||Delta^2 (w_i R_i)|| and
    W = max_{0<=i<=n-2} |Delta^2 w_i| (KERNEL.md: i runs to n-2):
    sqrt(8 w eps / (n (n-1) (D + (r - eps) W))) if eps < r,
    sqrt(8 w eps / (n (n-1) D)) if r <= eps < 2r, and 1 if 2r <= eps.
    The max of the sum in the text is bounded here by the sum of the maxima (safe side).

    Args:
        points: (N, n+1, d) Cartesian; weights: (N, n+1) > 0.

    Returns:
        (N,) interval lengths in (0, 1].
    """
    eps = _check_eps(eps)
    n = points.shape[1] - 1
    if n < 2:
        return np.ones(points.shape[0])
    pts = _translate_to_centre(points)
    r = np.linalg.norm(pts, axis=-1).max(axis=1)
    wmin = weights.min(axis=1)
    hom = pts * weights[..., None]
    d2p = hom[:, 2:] - 2 * hom[:, 1:-1] + hom[:, :-2]
    d2w = weights[:, 2:] - 2 * weights[:, 1:-1] + weights[:, :-2]
    term = np.linalg.norm(d2p, axis=-1) + np.where(eps < r, r - eps, 0.0)[:, None] * np.abs(d2w)
    den = n * (n - 1) * term.max(axis=1)
    with np.errstate(divide="ignore"):
        length = np.sqrt(8.0 * wmin * eps / den)
    return np.where((2 * r <= eps) | ~np.isfinite(length), 1.0, np.minimum(length, 1.0))


def rational_curve_depth(points: np.ndarray, weights: np.ndarray, eps: float) -> np.ndarray:
    """Depth r with 2^-r <= the interval of (11.9.15)."""
    length = rational_curve_interval(points, weights, eps)
    r = np.maximum(np.ceil(-np.log2(length) - 1e-12), 0).astype(np.int64)
    if r.size and r.max() > MAX_DEPTH:
        raise ParameterError(f"tolerance {eps} needs {int(r.max())} subdivision levels")
    return r


def rational_surface_depth(points: np.ndarray, weights: np.ndarray, eps: float) -> np.ndarray:
    """A-priori depth for rational patches from (11.9.18)/(11.9.19).

    The numerator P = w R and the weight w are polynomial; with k = r - eps (0 when
    r <= eps) the sub-patch at depth r is within eps of L = I2 P / I2 w when
    4^-r [m(m-1) D_uu + 2mn D_uv + n(n-1) D_vv] / 8 <= eps * min w, D_pq bounding
    ||P_pq|| + k |w_pq| through second differences of the control net, as (11.4.4) does
    for polynomial patches; eps >= 2r needs no subdivision.

    Args:
        points: (N, m+1, n+1, d) Cartesian; weights: (N, m+1, n+1) > 0.
    """
    eps = _check_eps(eps)
    m, n = points.shape[1] - 1, points.shape[2] - 1
    pts = _translate_to_centre(points)
    r = np.linalg.norm(pts, axis=-1).reshape(pts.shape[0], -1).max(axis=1)
    k = np.where(eps < r, r - eps, 0.0)
    hom = np.concatenate([pts * weights[..., None], weights[..., None]], axis=-1)
    l1p, l2p, l3p = _surface_second_differences(hom[..., :-1])
    l1w, l2w, l3w = _surface_second_differences(hom[..., -1:])
    bound = (
        m * (m - 1) * (l1p + k * l1w) + 2 * m * n * (l2p + k * l2w) + n * (n - 1) * (l3p + k * l3w)
    ) / (8.0 * weights.reshape(weights.shape[0], -1).min(axis=1))
    depth = _depth_from_bound(bound, eps)
    return np.where(2 * r <= eps, 0, depth)
