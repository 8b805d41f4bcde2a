"""B-spline and Bezier curves and surfaces (seed Chapter 11, sections 11.1-11.2).

`BSplineCurve` and `BSplineSurface` are immutable, validated values: polynomial or
rational (weights), 2D or 3D, with evaluation and derivatives through a vectorized
Cox-de Boor basis matrix, knot insertion (Boehm), conversion to Bezier pieces by
raising every knot to multiplicity = degree (11.1, 11.2), and bounding boxes.

The batch Bezier helpers work on stacks of pieces at once (the intersection code
subdivides whole levels with one numpy call): de Casteljau halving of curves and
patches, Bernstein evaluation, control-net bounding boxes and normal cones.

Bezier pieces are always carried in homogeneous form: the last coordinate is the weight
and the others are weight * point, so polynomial and rational pieces share one code
path (a polynomial piece simply has weight 1).

Pure numpy; must not import lark, trimesh, manifold3d, OCP, nor do I/O.
"""

from __future__ import annotations

from math import comb
from typing import Any

import numpy as np

from cgdsl.errors import GeometryError, ParameterError

__all__ = [
    "BSplineCurve",
    "BSplineSurface",
    "BezierCurves",
    "BezierPatches",
    "basis_matrix",
    "bezier_curve",
    "bezier_surface",
    "bernstein_matrix",
    "split_curves",
    "split_patches",
    "eval_bezier_curves",
    "eval_bezier_patches",
    "control_boxes",
    "patch_normal_cones",
    "cones_may_share_direction",
]

# Refuse control nets or knot vectors beyond this many entries: a clear error instead of
# exhausting memory in the dense basis matrices.
MAX_CONTROL_POINTS = 1_000_000
# Parameters this far outside the domain (relative to its length) are clamped, not refused:
# they are rounding noise from callers that computed them.
_DOMAIN_SLACK = 1e-9


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _check_degree(degree: Any, name: str) -> int:
    if isinstance(degree, bool) or not float(degree).is_integer() or int(degree) < 1:
        raise ParameterError(f"{name} must be an integer >= 1, got {degree!r}")
    return int(degree)


def _check_knots(knots: Any, degree: int, n_points: int, name: str) -> np.ndarray:
    k = np.asarray(knots, dtype=np.float64)
    if k.ndim != 1:
        raise ParameterError(f"{name} must be a flat list of numbers, got shape {k.shape}")
    if k.size != n_points + degree + 1:
        raise ParameterError(
            f"{name} has {k.size} values; {n_points} control points of degree {degree} "
            f"need {n_points + degree + 1} (points + degree + 1)"
        )
    if not np.all(np.isfinite(k)):
        bad = int(np.flatnonzero(~np.isfinite(k))[0])
        raise ParameterError(f"{name}[{bad}] is not finite ({k[bad]})")
    drop = np.flatnonzero(np.diff(k) < 0)
    if drop.size:
        i = int(drop[0])
        raise ParameterError(
            f"{name} must be non-decreasing: {name}[{i}] = {k[i]} > {name}[{i + 1}] = {k[i + 1]}"
        )
    if not k[degree] < k[n_points]:
        raise ParameterError(
            f"{name} gives an empty domain [{k[degree]}, {k[n_points]}] "
            f"({name}[degree] must be < {name}[points])"
        )
    # Interior multiplicity above the degree would make the curve discontinuous.
    vals, counts = np.unique(k[degree + 1 : n_points], return_counts=True)
    if counts.size and counts.max() > degree:
        v = vals[int(np.argmax(counts))]
        raise ParameterError(
            f"{name}: interior knot {v} has multiplicity {counts.max()} > degree {degree}"
        )
    return _ro(k)


def _check_points(points: Any, ndim: int, name: str) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{name} must be an array of 2D or 3D points ({exc})") from None
    if p.ndim != ndim or p.shape[-1] not in (2, 3):
        want = "(n, d)" if ndim == 2 else "(nu, nv, d)"
        raise GeometryError(f"{name} must have shape {want} with d = 2 or 3, got {p.shape}")
    if p.size > MAX_CONTROL_POINTS * 3:
        count = p.size // p.shape[-1]
        raise GeometryError(f"{name} has {count} points; the limit is {MAX_CONTROL_POINTS}")
    if not np.all(np.isfinite(p)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(p))[0][:-1])
        raise GeometryError(f"{name}{list(idx)} is not finite: {p[idx].tolist()}")
    return _ro(p)


def _check_weights(weights: Any, shape: tuple[int, ...], name: str) -> np.ndarray | None:
    if weights is None:
        return None
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != shape:
        raise ParameterError(
            f"{name} must have shape {shape} (one per control point), got {w.shape}"
        )
    if not np.all(np.isfinite(w)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(w))[0])
        raise ParameterError(f"{name}{list(idx)} is not finite ({w[idx]})")
    if np.any(w <= 0):
        idx = tuple(int(i) for i in np.argwhere(w <= 0)[0])
        raise ParameterError(f"{name}{list(idx)} = {w[idx]}: weights must be > 0")
    return _ro(w)


def _params(t: Any, knots: np.ndarray, degree: int, n: int, name: str) -> np.ndarray:
    """Parameters as a float array inside the domain (tiny overshoot clamped)."""
    try:
        t = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name}: parameters must be numbers or lists of numbers, got {type(t).__name__}"
        ) from None
    if not np.all(np.isfinite(t)):
        raise ParameterError(f"{name}: parameter is not finite")
    lo, hi = knots[degree], knots[n]
    slack = _DOMAIN_SLACK * (hi - lo)
    if t.size and (t.min() < lo - slack or t.max() > hi + slack):
        bad = t.min() if t.min() < lo - slack else t.max()
        raise ParameterError(f"{name}: parameter {bad} lies outside the domain [{lo}, {hi}]")
    return np.clip(t, lo, hi)


def _spans(knots: np.ndarray, degree: int, t: np.ndarray) -> np.ndarray:
    """Span k with knots[k] <= t < knots[k+1]; the right end joins the last non-empty span."""
    n = knots.size - degree - 1
    nonempty = np.flatnonzero(knots[:-1] < knots[1:])
    nonempty = nonempty[(nonempty >= degree) & (nonempty <= n - 1)]
    span = np.searchsorted(knots, t, side="right") - 1
    return np.clip(span, nonempty[0], nonempty[-1])


def local_basis(
    knots: np.ndarray, degree: int, t: np.ndarray, order: int = 0
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The degree + 1 non-zero basis functions (and derivatives) at each parameter.

    Returns:
        span (m,) and a list over k = 0..order of (m, degree+1) arrays: entry r of row q
        is d^k N_{span[q] - degree + r, degree}(t[q]).
    """
    knots = np.asarray(knots, dtype=np.float64)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    p = degree
    span = _spans(knots, p, t)
    m = t.size
    j = np.arange(1, p + 1)
    left = t[:, None] - knots[span[:, None] + 1 - j]  # left[:, j-1] = t - u_{s+1-j}
    right = knots[span[:, None] + j] - t[:, None]  # right[:, j-1] = u_{s+j} - t
    values = [np.ones((m, 1))]
    for d in range(1, p + 1):
        prev = values[-1]
        new = np.zeros((m, d + 1))
        saved = np.zeros(m)
        for r in range(d):
            den = right[:, r] + left[:, d - 1 - r]
            temp = np.divide(prev[:, r], den, out=np.zeros(m), where=den > 0)
            new[:, r] = saved + right[:, r] * temp
            saved = left[:, d - 1 - r] * temp
        new[:, d] = saved
        values.append(new)

    def deriv(d: int, k: int) -> np.ndarray:
        # d/dt N_{i,d} = d (N_{i,d-1} / (u_{i+d} - u_i) - N_{i+1,d-1} / (u_{i+d+1} - u_{i+1}))
        if k == 0:
            return values[d]
        if k > d:
            return np.zeros((m, d + 1))
        low = deriv(d - 1, k - 1)  # local index r' = r - 1 for N_{i,d-1}
        i = span[:, None] - d + np.arange(d + 1)[None, :]
        den_a = knots[np.clip(i + d, 0, knots.size - 1)] - knots[np.clip(i, 0, knots.size - 1)]
        den_b = (
            knots[np.clip(i + d + 1, 0, knots.size - 1)] - knots[np.clip(i + 1, 0, knots.size - 1)]
        )
        a = np.zeros((m, d + 1))
        b = np.zeros((m, d + 1))
        a[:, 1:] = low
        b[:, :-1] = low
        ta = np.divide(a, den_a, out=np.zeros_like(a), where=den_a > 0)
        tb = np.divide(b, den_b, out=np.zeros_like(b), where=den_b > 0)
        return d * (ta - tb)

    return span, [deriv(p, k) for k in range(order + 1)]


def basis_matrix(knots: np.ndarray, degree: int, t: np.ndarray, deriv: int = 0) -> np.ndarray:
    """Values (or derivatives) of all B-spline basis functions at parameters ``t``.

    Args:
        knots: (n + degree + 1,) non-decreasing knot vector.
        degree: polynomial degree p.
        t: (m,) parameters inside [knots[p], knots[n]].
        deriv: derivative order (0 = values).

    Returns:
        (m, n) matrix N with N[k, i] = d^deriv N_{i,p}(t_k) / dt^deriv.
    """
    knots = np.asarray(knots, dtype=np.float64)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    n = knots.size - degree - 1
    span, vals = local_basis(knots, degree, t, deriv)
    out = np.zeros((t.size, n))
    cols = span[:, None] - degree + np.arange(degree + 1)[None, :]
    np.put_along_axis(out, cols, vals[deriv], axis=1)
    return out


def _rational_derivatives(h: list[np.ndarray]) -> list[np.ndarray]:
    """Cartesian derivatives from homogeneous ones (Leibniz rule on A = w C)."""
    out: list[np.ndarray] = []
    w = [x[..., -1:] for x in h]
    for k, hk in enumerate(h):
        c = hk[..., :-1].copy()
        for i in range(1, k + 1):
            c -= comb(k, i) * w[i] * out[k - i]
        out.append(c / w[0])
    return out


def _insert_knot_axis(
    knots: np.ndarray, degree: int, ctrl: np.ndarray, t: float, times: int
) -> tuple[np.ndarray, np.ndarray]:
    """Boehm insertion of ``t`` ``times`` times along axis 0 of homogeneous ``ctrl``."""
    p = degree
    for _ in range(times):
        s = int(np.sum(knots == t))
        if s >= p or t >= knots[-1]:
            break  # already a Bezier break point (or at the very end of the knot vector)
        # span k: the last index with knots[k] <= t (so k - s is the last moved pole).
        k = int(np.searchsorted(knots, t, side="right") - 1)
        n = ctrl.shape[0]
        new = np.empty((n + 1,) + ctrl.shape[1:])
        new[: k - p + 1] = ctrl[: k - p + 1]
        new[k - s + 1 :] = ctrl[k - s :]
        i = np.arange(k - p + 1, k - s + 1)
        alpha = (t - knots[i]) / (knots[i + p] - knots[i])
        alpha = alpha.reshape((-1,) + (1,) * (ctrl.ndim - 1))
        new[i] = (1 - alpha) * ctrl[i - 1] + alpha * ctrl[i]
        ctrl = new
        knots = np.insert(knots, k + 1, t)
    return knots, ctrl


def _bezier_extract_axis(
    knots: np.ndarray, degree: int, ctrl: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Bezier pieces along axis 0: returns (k, p+1, ...) control points and (k, 2) intervals."""
    p = degree
    n = ctrl.shape[0]
    lo, hi = knots[p], knots[n]
    distinct = np.unique(knots[(knots >= lo) & (knots <= hi)])
    for u in distinct:
        need = p - int(np.sum(knots == u))
        if need > 0:
            knots, ctrl = _insert_knot_axis(knots, p, ctrl, float(u), need)
    n = ctrl.shape[0]
    spans = np.flatnonzero(knots[:-1] < knots[1:])
    spans = spans[(spans >= p) & (spans <= n - 1)]
    idx = spans[:, None] - p + np.arange(p + 1)[None, :]
    pieces = ctrl[idx]
    intervals = np.stack([knots[spans], knots[spans + 1]], axis=1)
    return pieces, intervals


class BSplineCurve:
    """A (rational) B-spline curve, immutable.

    Attributes:
        degree: p >= 1.
        knots: (n + p + 1,) non-decreasing; the domain is [knots[p], knots[n]].
        points: (n, d) control points, d = 2 or 3.
        weights: (n,) positive weights, or None for a polynomial curve.
    """

    __cg_members__ = (
        "degree",
        "dim",
        "domain",
        "rational",
        "evaluate",
        "derivative",
        "insert_knot",
        "sample",
    )

    __slots__ = ("degree", "knots", "points", "weights")

    def __init__(self, degree: Any, knots: Any, points: Any, weights: Any = None) -> None:
        p = _check_degree(degree, "degree")
        pts = _check_points(points, 2, "points")
        if pts.shape[0] < p + 1:
            raise ParameterError(
                f"degree {p} needs at least {p + 1} control points, got {pts.shape[0]}"
            )
        object.__setattr__(self, "degree", p)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "knots", _check_knots(knots, p, pts.shape[0], "knots"))
        object.__setattr__(self, "weights", _check_weights(weights, (pts.shape[0],), "weights"))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("BSplineCurve is immutable")

    def __repr__(self) -> str:
        kind = "rational " if self.rational else ""
        return f"<{kind}BSplineCurve degree {self.degree}, {len(self.points)} poles, {self.dim}D>"

    @property
    def dim(self) -> int:
        return int(self.points.shape[1])

    @property
    def rational(self) -> bool:
        return self.weights is not None

    @property
    def domain(self) -> tuple[float, float]:
        n = self.points.shape[0]
        return float(self.knots[self.degree]), float(self.knots[n])

    @property
    def homogeneous(self) -> np.ndarray:
        """(n, d+1): weight * point, weight."""
        w = np.ones(len(self.points)) if self.weights is None else self.weights
        return np.concatenate([self.points * w[:, None], w[:, None]], axis=1)

    def derivatives(self, t: Any, order: int = 1) -> np.ndarray:
        """Point and derivatives up to ``order``: (order+1, m, d) (m = number of params)."""
        if order < 0:
            raise ParameterError(f"the derivative order must be >= 0, got {order}")
        ts = np.atleast_1d(_params(t, self.knots, self.degree, len(self.points), "curve"))
        hom = self.homogeneous
        span, vals = local_basis(self.knots, self.degree, ts, order)
        local = hom[span[:, None] - self.degree + np.arange(self.degree + 1)[None, :]]
        h = [np.einsum("mr,mrd->md", v, local) for v in vals]
        return np.stack(_rational_derivatives(h))

    def evaluate(self, t: Any) -> np.ndarray:
        """Points at parameters ``t``: (m, d), or (d,) for a scalar."""
        out = self.derivatives(t, 0)[0]
        return out[0] if np.ndim(t) == 0 else out

    def derivative(self, t: Any, order: int = 1) -> np.ndarray:
        """The ``order``-th derivative at ``t``: (m, d), or (d,) for a scalar."""
        out = self.derivatives(t, order)[order]
        return out[0] if np.ndim(t) == 0 else out

    def sample(self, count: int = 64) -> np.ndarray:
        """``count`` points at equally spaced parameters over the domain."""
        if count < 2 or count > 10_000_000:
            raise ParameterError(f"sample count must be in [2, 1e7], got {count}")
        a, b = self.domain
        return self.evaluate(np.linspace(a, b, int(count)))

    def insert_knot(self, t: float, times: int = 1) -> BSplineCurve:
        """The same curve with knot ``t`` inserted ``times`` times (Boehm)."""
        t = float(_params(t, self.knots, self.degree, len(self.points), "insert_knot"))
        knots, hom = _insert_knot_axis(self.knots, self.degree, self.homogeneous, t, int(times))
        return self._from_homogeneous(knots, hom)

    def _from_homogeneous(self, knots: np.ndarray, hom: np.ndarray) -> BSplineCurve:
        w = hom[:, -1]
        return BSplineCurve(
            self.degree, knots, hom[:, :-1] / w[:, None], None if self.weights is None else w
        )

    def bezier_pieces(self) -> BezierCurves:
        """Bezier pieces (11.1): every distinct domain knot raised to multiplicity p."""
        pieces, intervals = _bezier_extract_axis(self.knots, self.degree, self.homogeneous)
        return BezierCurves(pieces, intervals)

    def bounding_box(self) -> np.ndarray:
        """(2, d): min and max corner of the control polygon (contains the curve)."""
        return np.stack([self.points.min(axis=0), self.points.max(axis=0)])


class BSplineSurface:
    """A (rational) tensor-product B-spline surface, immutable.

    Attributes:
        degree_u, degree_v: p, q >= 1.
        knots_u: (nu + p + 1,); knots_v: (nv + q + 1,).
        points: (nu, nv, d) control net, d = 2 or 3 (row i runs along v).
        weights: (nu, nv) positive weights, or None for a polynomial surface.
    """

    __cg_members__ = (
        "degree_u",
        "degree_v",
        "dim",
        "domain",
        "rational",
        "evaluate",
        "normal",
    )

    __slots__ = ("degree_u", "degree_v", "knots_u", "knots_v", "points", "weights")

    def __init__(
        self,
        degree_u: Any,
        degree_v: Any,
        knots_u: Any,
        knots_v: Any,
        points: Any,
        weights: Any = None,
    ) -> None:
        p = _check_degree(degree_u, "degree_u")
        q = _check_degree(degree_v, "degree_v")
        pts = _check_points(points, 3, "points")
        nu, nv = pts.shape[:2]
        if nu < p + 1 or nv < q + 1:
            raise ParameterError(
                f"degrees ({p}, {q}) need at least {p + 1} x {q + 1} control points, "
                f"got {nu} x {nv}"
            )
        object.__setattr__(self, "degree_u", p)
        object.__setattr__(self, "degree_v", q)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "knots_u", _check_knots(knots_u, p, nu, "knots_u"))
        object.__setattr__(self, "knots_v", _check_knots(knots_v, q, nv, "knots_v"))
        object.__setattr__(self, "weights", _check_weights(weights, (nu, nv), "weights"))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("BSplineSurface is immutable")

    def __repr__(self) -> str:
        kind = "rational " if self.rational else ""
        nu, nv = self.points.shape[:2]
        return f"<{kind}BSplineSurface degree ({self.degree_u}, {self.degree_v}), {nu}x{nv} poles>"

    @property
    def dim(self) -> int:
        return int(self.points.shape[2])

    @property
    def rational(self) -> bool:
        return self.weights is not None

    @property
    def domain(self) -> tuple[tuple[float, float], tuple[float, float]]:
        nu, nv = self.points.shape[:2]
        return (
            (float(self.knots_u[self.degree_u]), float(self.knots_u[nu])),
            (float(self.knots_v[self.degree_v]), float(self.knots_v[nv])),
        )

    @property
    def homogeneous(self) -> np.ndarray:
        """(nu, nv, d+1): weight * point, weight."""
        w = np.ones(self.points.shape[:2]) if self.weights is None else self.weights
        return np.concatenate([self.points * w[..., None], w[..., None]], axis=2)

    def derivatives(self, u: Any, v: Any, order: int = 1) -> dict[tuple[int, int], np.ndarray]:
        """Partial derivatives at paired parameters (u[k], v[k]).

        Returns:
            {(a, b): (m, d) array of d^(a+b) S / du^a dv^b} for a + b <= order.
        """
        nu, nv = self.points.shape[:2]
        uu, vv = np.broadcast_arrays(np.atleast_1d(u), np.atleast_1d(v))
        uu = _params(uu.ravel(), self.knots_u, self.degree_u, nu, "surface u")
        vv = _params(vv.ravel(), self.knots_v, self.degree_v, nv, "surface v")
        hom = self.homogeneous
        p, q = self.degree_u, self.degree_v
        su, bu = local_basis(self.knots_u, p, uu, order)
        sv, bv = local_basis(self.knots_v, q, vv, order)
        iu = su[:, None, None] - p + np.arange(p + 1)[None, :, None]
        iv = sv[:, None, None] - q + np.arange(q + 1)[None, None, :]
        local = hom[iu, iv]  # (m, p+1, q+1, D): the poles that act at each point
        h = {}
        for a in range(order + 1):
            rows = np.einsum("mr,mrsd->msd", bu[a], local)
            for b in range(order + 1 - a):
                h[(a, b)] = np.einsum("ms,msd->md", bv[b], rows)
        w = {key: val[:, -1:] for key, val in h.items()}
        out: dict[tuple[int, int], np.ndarray] = {}
        for total in range(order + 1):
            for a in range(total, -1, -1):
                b = total - a
                c = h[(a, b)][:, :-1].copy()
                for i in range(a + 1):
                    for j in range(b + 1):
                        if i == 0 and j == 0:
                            continue
                        c -= comb(a, i) * comb(b, j) * w[(i, j)] * out[(a - i, b - j)]
                out[(a, b)] = c / w[(0, 0)]
        return out

    def evaluate(self, u: Any, v: Any) -> np.ndarray:
        """Points at paired parameters: (m, d), or (d,) for scalars."""
        out = self.derivatives(u, v, 0)[(0, 0)]
        return out[0] if np.ndim(u) == 0 and np.ndim(v) == 0 else out

    def evaluate_grid(self, us: Any, vs: Any) -> np.ndarray:
        """Points on the grid us x vs: (len(us), len(vs), d)."""
        nu, nv = self.points.shape[:2]
        us = _params(np.atleast_1d(us), self.knots_u, self.degree_u, nu, "surface u")
        vs = _params(np.atleast_1d(vs), self.knots_v, self.degree_v, nv, "surface v")
        bu = basis_matrix(self.knots_u, self.degree_u, us)
        bv = basis_matrix(self.knots_v, self.degree_v, vs)
        h = np.einsum("ai,bj,ijd->abd", bu, bv, self.homogeneous)
        return h[..., :-1] / h[..., -1:]

    def normal(self, u: Any, v: Any) -> np.ndarray:
        """Unit normals S_u x S_v / |S_u x S_v| (3D surfaces); zero where degenerate."""
        if self.dim != 3:
            raise GeometryError("normal() needs a 3D surface")
        d = self.derivatives(u, v, 1)
        n = np.cross(d[(1, 0)], d[(0, 1)])
        ln = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
        return n[0] if np.ndim(u) == 0 and np.ndim(v) == 0 else n

    def _from_homogeneous(self, ku: np.ndarray, kv: np.ndarray, hom: np.ndarray) -> BSplineSurface:
        w = hom[..., -1]
        return BSplineSurface(
            self.degree_u,
            self.degree_v,
            ku,
            kv,
            hom[..., :-1] / w[..., None],
            None if self.weights is None else w,
        )

    def insert_knot_u(self, t: float, times: int = 1) -> BSplineSurface:
        """The same surface with u-knot ``t`` inserted ``times`` times."""
        nu = self.points.shape[0]
        t = float(_params(t, self.knots_u, self.degree_u, nu, "insert_knot_u"))
        ku, hom = _insert_knot_axis(self.knots_u, self.degree_u, self.homogeneous, t, int(times))
        return self._from_homogeneous(ku, self.knots_v, hom)

    def insert_knot_v(self, t: float, times: int = 1) -> BSplineSurface:
        """The same surface with v-knot ``t`` inserted ``times`` times."""
        nv = self.points.shape[1]
        t = float(_params(t, self.knots_v, self.degree_v, nv, "insert_knot_v"))
        hom_t = np.swapaxes(self.homogeneous, 0, 1)
        kv, hom_t = _insert_knot_axis(self.knots_v, self.degree_v, hom_t, t, int(times))
        return self._from_homogeneous(self.knots_u, kv, np.swapaxes(hom_t, 0, 1))

    def bezier_patches(self) -> BezierPatches:
        """Bezier patches (11.2): knot insertion in u, then in v."""
        pu, iu = _bezier_extract_axis(self.knots_u, self.degree_u, self.homogeneous)
        # pu: (ku, p+1, nv, D) -> extract along v for every (piece, row) at once.
        ku = pu.shape[0]
        rows = np.moveaxis(pu, 2, 0)  # (nv, ku, p+1, D)
        pv, iv = _bezier_extract_axis(self.knots_v, self.degree_v, rows)
        # pv: (kv, q+1, ku, p+1, D) -> (ku, kv, p+1, q+1, D)
        patches = np.transpose(pv, (2, 0, 3, 1, 4))
        assert patches.shape[0] == ku
        return BezierPatches(patches, iu, iv)

    def bounding_box(self) -> np.ndarray:
        """(2, d): min and max corner of the control net (contains the surface)."""
        flat = self.points.reshape(-1, self.dim)
        return np.stack([flat.min(axis=0), flat.max(axis=0)])


class BezierCurves:
    """Bezier pieces of a curve: homogeneous control points and parameter intervals.

    Attributes:
        control: (k, p+1, d+1) homogeneous control points (last column = weight).
        intervals: (k, 2) parameter interval of each piece on the original curve.
    """

    __slots__ = ("control", "intervals")

    def __init__(self, control: np.ndarray, intervals: np.ndarray) -> None:
        self.control = _ro(control)
        self.intervals = _ro(intervals)

    @property
    def degree(self) -> int:
        return self.control.shape[1] - 1

    def points(self) -> np.ndarray:
        """(k, p+1, d) Cartesian control points."""
        return self.control[..., :-1] / self.control[..., -1:]


class BezierPatches:
    """Bezier patches of a surface.

    Attributes:
        control: (ku, kv, p+1, q+1, d+1) homogeneous control nets.
        u_intervals: (ku, 2); v_intervals: (kv, 2) parameter intervals.
    """

    __slots__ = ("control", "u_intervals", "v_intervals")

    def __init__(self, control: np.ndarray, u_intervals: np.ndarray, v_intervals: np.ndarray):
        self.control = _ro(control)
        self.u_intervals = _ro(u_intervals)
        self.v_intervals = _ro(v_intervals)


def bezier_curve(points: Any, weights: Any = None) -> BSplineCurve:
    """A Bezier curve of degree len(points)-1 on [0, 1] as a clamped B-spline."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] < 2:
        raise GeometryError(f"a Bezier curve needs at least 2 control points, shape {pts.shape}")
    p = pts.shape[0] - 1
    return BSplineCurve(p, [0.0] * (p + 1) + [1.0] * (p + 1), pts, weights)


def bezier_surface(points: Any, weights: Any = None) -> BSplineSurface:
    """A Bezier patch of degree (nu-1, nv-1) on [0,1]^2 as a clamped B-spline surface."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[0] < 2 or pts.shape[1] < 2:
        raise GeometryError(f"a Bezier patch needs an (m+1, n+1, d) net, got shape {pts.shape}")
    p, q = pts.shape[0] - 1, pts.shape[1] - 1
    return BSplineSurface(
        p, q, [0.0] * (p + 1) + [1.0] * (p + 1), [0.0] * (q + 1) + [1.0] * (q + 1), pts, weights
    )


# ---------------------------------------------------------------- batch Bezier helpers


def bernstein_matrix(degree: int, t: np.ndarray) -> np.ndarray:
    """(m, degree+1) Bernstein basis values B_i^n(t)."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
    i = np.arange(degree + 1)[None, :]
    binom = np.array([comb(degree, k) for k in range(degree + 1)], dtype=np.float64)
    return binom * t**i * (1 - t) ** (degree - i)


def _halve(ctrl: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """de Casteljau at 1/2 along ``axis`` for a whole stack of nets at once."""
    c = np.moveaxis(ctrl, axis, 0)
    n = c.shape[0] - 1
    left = np.empty_like(c)
    right = np.empty_like(c)
    work = c.copy()
    left[0] = work[0]
    right[n] = work[n]
    for r in range(1, n + 1):
        work = 0.5 * (work[:-1] + work[1:])
        left[r] = work[0]
        right[n - r] = work[-1]
    return np.moveaxis(left, 0, axis), np.moveaxis(right, 0, axis)


def split_curves(ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Halve every curve of a (N, p+1, D) stack: (left, right), each (N, p+1, D)."""
    return _halve(ctrl, 1)


def split_patches(ctrl: np.ndarray) -> np.ndarray:
    """Quarter every patch of a (N, p+1, q+1, D) stack: (N, 4, p+1, q+1, D).

    Child c covers u-half (c % 2) and v-half (c // 2).
    """
    lu, hu = _halve(ctrl, 1)
    ll, lh = _halve(lu, 2)
    hl, hh = _halve(hu, 2)
    return np.stack([ll, hl, lh, hh], axis=1)


def eval_bezier_curves(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Homogeneous points of each curve at its own parameter: ctrl (N, p+1, D), t (N,)."""
    b = bernstein_matrix(ctrl.shape[1] - 1, t)
    return np.einsum("ni,nid->nd", b, ctrl)


def eval_bezier_patches(ctrl: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Homogeneous points of each patch at its own (u, v): ctrl (N, p+1, q+1, D)."""
    bu = bernstein_matrix(ctrl.shape[1] - 1, u)
    bv = bernstein_matrix(ctrl.shape[2] - 1, v)
    return np.einsum("ni,nj,nijd->nd", bu, bv, ctrl)


def control_boxes(ctrl_h: np.ndarray) -> np.ndarray:
    """Axis-aligned boxes of Cartesian control points of homogeneous nets.

    ctrl_h: (N, ..., D) homogeneous; returns (N, 2, D-1) min/max corners.
    """
    cart = ctrl_h[..., :-1] / ctrl_h[..., -1:]
    if cart.shape[0] == 0:
        return np.zeros((0, 2, cart.shape[-1]))
    flat = cart.reshape(cart.shape[0], -1, cart.shape[-1])
    return np.stack([flat.min(axis=1), flat.max(axis=1)], axis=1)


def _product_tensor(a: int, b: int) -> np.ndarray:
    """M[i, k, r] = C(a,i) C(b,k) / C(a+b,r) if i + k = r: Bernstein product coefficients."""
    m = np.zeros((a + 1, b + 1, a + b + 1))
    for i in range(a + 1):
        for k in range(b + 1):
            m[i, k, i + k] = comb(a, i) * comb(b, k) / comb(a + b, i + k)
    return m


def _tensor_product_mul(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bernstein coefficients of x*y for stacks of scalar patches (N, a+1, b+1), (N, c+1, e+1)."""
    mu = _product_tensor(x.shape[1] - 1, y.shape[1] - 1)
    mv = _product_tensor(x.shape[2] - 1, y.shape[2] - 1)
    return np.einsum("ikr,jms,nij,nkm->nrs", mu, mv, x, y, optimize=True)


def _hodographs(ctrl_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polynomial nets parallel to R_u and R_v of R = A / w (times w^2 > 0).

    w A_u - w_u A and w A_v - w_v A; for polynomial nets simply A_u and A_v.
    """
    a = ctrl_h[..., :3]
    w = ctrl_h[..., 3]
    p, q = ctrl_h.shape[1] - 1, ctrl_h.shape[2] - 1
    au = p * (a[:, 1:] - a[:, :-1])
    av = q * (a[:, :, 1:] - a[:, :, :-1])
    if np.allclose(w, w[:, :1, :1]):
        return au / w[:, :1, :1, None], av / w[:, :1, :1, None]
    wu = p * (w[:, 1:] - w[:, :-1])
    wv = q * (w[:, :, 1:] - w[:, :, :-1])
    tu = np.stack(
        [_tensor_product_mul(w, au[..., c]) - _tensor_product_mul(wu, a[..., c]) for c in range(3)],
        axis=-1,
    )
    tv = np.stack(
        [_tensor_product_mul(w, av[..., c]) - _tensor_product_mul(wv, a[..., c]) for c in range(3)],
        axis=-1,
    )
    return tu, tv


def normal_coefficients(ctrl_h: np.ndarray) -> np.ndarray:
    """Bernstein coefficients (N, r+1, s+1, 3) of a polynomial normal field of each patch.

    Every normal of the patch is a positive combination of these vectors.
    """
    tu, tv = _hodographs(ctrl_h)

    def mul(i: int, j: int) -> np.ndarray:
        return _tensor_product_mul(tu[..., i], tv[..., j])

    return np.stack([mul(1, 2) - mul(2, 1), mul(2, 0) - mul(0, 2), mul(0, 1) - mul(1, 0)], axis=-1)


def patch_normal_cones(ctrl_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cones containing every normal direction of each (rational) Bezier patch.

    The unnormalized normal of R = A / w is parallel to (w A_u - w_u A) x (w A_v - w_v A),
    a polynomial patch whose Bernstein coefficients are computed exactly here; every normal
    is a positive combination of those coefficients, so a cone around them contains all
    normals (11.12 uses this to rule out closed intersection loops).

    Args:
        ctrl_h: (N, p+1, q+1, 4) homogeneous 3D nets.

    Returns:
        axis (N, 3) unit vectors and half_angle (N,) in radians; half_angle = pi where no
        proper cone exists (all coefficients zero or directions spanning a half-space).
    """
    coef = normal_coefficients(ctrl_h)
    flat = coef.reshape(coef.shape[0], -1, 3)
    lens = np.linalg.norm(flat, axis=2)
    scale = lens.max(axis=1, keepdims=True)
    ok = lens > 1e-12 * np.maximum(scale, 1e-300)
    unit = np.divide(flat, lens[..., None], out=np.zeros_like(flat), where=ok[..., None])
    axis = unit.sum(axis=1)
    al = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.divide(axis, al, out=np.zeros_like(axis), where=al > 0)
    # Zero coefficients add no direction, so they are left out of the angle.
    cosang = np.where(ok, np.einsum("nkd,nd->nk", unit, axis), 1.0)
    half = np.arccos(np.clip(cosang.min(axis=1), -1.0, 1.0))
    bad = (~ok).all(axis=1) | (al[:, 0] <= 1e-12) | (half >= np.pi / 2)
    return axis, np.where(bad, np.pi, half)


def cones_may_share_direction(
    axis1: np.ndarray, half1: np.ndarray, axis2: np.ndarray, half2: np.ndarray
) -> np.ndarray:
    """True where cone 1 meets cone 2 or the mirrored cone -2 (beyond the apex).

    If False, no normal of surface 1 is parallel to a normal of surface 2 and, by
    Theorem 11.12.1, the pair has no closed intersection loop.
    """
    cos = np.clip(np.einsum("nd,nd->n", axis1, axis2), -1.0, 1.0)
    ang = np.arccos(np.abs(cos))  # angle to the nearer of +axis2 / -axis2
    return (half1 >= np.pi) | (half2 >= np.pi) | (ang <= half1 + half2)
