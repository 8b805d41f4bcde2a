"""Corner-cutting curves: seed sections 18.1-18.2 (iteration, limit points, bounds, G1).

The iteration (18.1.1)/(18.1.2) replaces every vertex P_i of a polygon by two points::

    A_i = (1 - lam_i) P_i + lam_i P_{i-1}      (on the edge towards the previous vertex)
    B_i = (1 - mu_i)  P_i + mu_i  P_{i+1}      (on the edge towards the next vertex)

and the new polygon is A_0, B_0, A_1, B_1, ... (the seed's P_{2i-1} = A_i, P_{2i} = B_i,
written here with 0-based indices). So **lam is the cut towards P_{i-1}, mu the cut
towards P_{i+1}**, both measured from P_i as fractions of the edge. On the edge
P_i P_{i+1} the two cuts are mu_i (from P_i) and lam_{i+1} (from P_{i+1}); they must
not cross: lam, mu > 0 and mu_i + lam_{i+1} < 1 on every edge of every level.

Open polygons follow the seed: the end points are repeated (P_{-1} = P_0,
P_N = P_{N-1}), so A_0 = P_0 and B_{N-1} = P_{N-1}: the end points stay, and lam_0,
mu_{N-1} are unused (not checked). Both open and closed polygons of N vertices become
2N vertices per level; level k (counted from 1) cuts a polygon of N_k = N 2^(k-1)
vertices.

Parameters (``lam`` and ``mu`` separately) may be:

* a number: the same at every vertex and level;
* a 1-D numpy array: one value per vertex of the polygon cut at level j, i.e. of length
  N 2^(j-1) (length N: level 1). At later levels k > j each vertex takes the value of
  its ancestor (vertex i at level k descends from vertex i >> (k - j) at level j);
* a list or tuple: one entry per level (entry 0 is level 1), each a number or an array
  as above; levels after the last entry repeat the last entry (so the limit curve is
  defined);
* a callable ``f(k, i)``: k the level (from 1), i an int64 array of vertex indices of
  the polygon cut at level k. It is called **once per level with the whole array** and
  may return a number (broadcast) or an array of the same length. If the vectorized call
  raises a non-cgdsl exception, the schedule is called once per vertex with a Python int
  ``i`` instead (slow: one Python call per vertex; documented fallback). A
  :class:`~cgdsl.errors.CgdslError` raised by the schedule propagates unchanged.
  A :class:`Schedule` is a callable that also states the contraction factor it keeps,
  which the error bound needs.

Convergence and error (18.2.7)-(18.2.12): with B^(k) = max(lam_max + mu_max,
1 - lam_min - mu_min) over a level and M >= every B^(k), the polygon of level k is within
d(G^(k), C) <= M^(k+1) L^(0) / (1 - M) of the limit C (18.2.11), L^(0) the longest input
edge; (18.2.12) turns a tolerance into a level count. The same argument started at level
k gives the a-posteriori bound M L^(k) / (1 - M) (L^(k) measured), never larger. The
(18.2.11) bound is guaranteed but loose; ``stop="measured"`` instead uses
d(G^(k), C) <= sum_{j >= k} h^(j) (18.2.7) with the corner heights h^(k) of the current
polygon measured and the tail extrapolated by the last measured ratio h^(k) / h^(k-1):
it stops when h^(k) / (1 - ratio) <= tol (an estimate, not a guarantee). The result says
which rule was used.

G1 (Theorem 18.2.3, region Omega (18.2.22)): lam, mu > 0, 2 lam + mu < 1, lam + 2 mu < 1.
With constant parameters outside the closed region a :class:`~cgdsl.errors.CgdslWarning`
says the limit may have corners. The boundary itself is accepted: numerically the curve at
(1/3, 1/3) is still G1, and at (0.34, 0.34) it keeps corners (tests check both).

Pure numpy; no lark, OCP, trimesh, no I/O.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cgdsl.errors import BudgetError, CgdslError, CgdslWarning, GeometryError, ParameterError

__all__ = [
    "MAX_CURVE_POINTS",
    "CutResult",
    "Schedule",
    "CHAIKIN",
    "SQUARE_TO_CIRCLE",
    "SCHEDULES",
    "square_to_circle_parameter",
    "corner_cut",
    "corner_cut_result",
    "chaikin",
    "limit_points",
    "limit_segments",
    "levels_for_tolerance",
    "error_bound_18_2_11",
    "in_g1_region",
    "corner_heights",
    "check_polygon",
]

# Refuse cuts whose output would exceed this many points (before allocating): 50 M 3D
# points are 1.2 GB, about what one process may take on the build machines.
MAX_CURVE_POINTS = 50_000_000
# Past this level count even a 2-point polygon exceeds any budget; refusing early keeps the
# integer arithmetic of the budget check small.
_MAX_LEVELS = 62
# Slack on the closed G1 region and on constraint checks (rounding in user arithmetic).
_REGION_SLACK = 1e-12


@dataclass(frozen=True)
class Schedule:
    """A named per-level/per-vertex parameter schedule ``(k, i) -> value``.

    Attributes:
        name: shown in messages.
        function: ``f(k, i)`` with k the level (from 1) and i an int64 array; returns a
            number or an array like i.
        contraction: a number M < 1 with B^(k) <= M at every level when this schedule is
            used for both lam and mu (None if unknown); the error bound needs it.
    """

    name: str
    function: Callable[[int, np.ndarray], Any]
    contraction: float | None = None

    def __call__(self, k: int, i: np.ndarray) -> Any:
        return self.function(k, i)


def square_to_circle_parameter(k: Any) -> Any:
    """lam^k = mu^k = 1 / (2 (1 + cos(pi / 2^(k+1)))): the square-to-circle schedule (18.1).

    Cutting the square (+-1, +-1) with it keeps every level a regular polygon
    (2^(k+2) sides after k levels) with inradius 1, so the limit is the unit circle.
    """
    k = np.asarray(k, dtype=np.float64)
    return 1.0 / (2.0 * (1.0 + np.cos(np.pi / 2.0 ** (k + 1.0))))


# With lam = mu = c: B = max(2c, 1 - 2c) = 1 - 2c, and c^k increases from 0.2929 (k = 1)
# to 1/4, so every B^(k) < 1/2.
SQUARE_TO_CIRCLE = Schedule(
    "square_to_circle", lambda k, i: float(square_to_circle_parameter(k)), contraction=0.5
)
CHAIKIN = 0.25
SCHEDULES: dict[str, Any] = {"chaikin": CHAIKIN, "square_to_circle": SQUARE_TO_CIRCLE}


@dataclass(frozen=True)
class CutResult:
    """What :func:`corner_cut_result` made and how good it is.

    Attributes:
        points: (2^levels N, d) the polygon of the last level (read-only).
        closed: as given.
        levels: number of levels applied.
        error_bound: a bound on the distance to the limit curve: (18.2.11) with constant
            parameters, M L^(k) / (1 - M) otherwise (see ``bound_guaranteed``).
        bound_guaranteed: False when the parameters vary and the contraction M of the
            levels not computed was not known (taken from the computed levels).
        contraction: the M used in the bound.
        stop_rule: "levels" (given), "bound (18.2.12)" or "measured (corner heights)".
        error_estimate: the measured estimate when ``stop_rule`` is "measured", else None.
        heights: h^(j), j = 0..levels, the max corner height of polygon j (cut at level
            j + 1), when measured; else None.
    """

    points: np.ndarray
    closed: bool
    levels: int
    error_bound: float
    bound_guaranteed: bool
    contraction: float
    stop_rule: str
    error_estimate: float | None = None
    heights: np.ndarray | None = None


# --------------------------------------------------------------------------------------
# Validation


def check_polygon(points: Any, closed: bool, name: str = "points") -> np.ndarray:
    """A validated (N, d) float copy of ``points`` (d = 2 or 3, finite, N >= 2 or 3)."""
    try:
        p = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"{name} must be a list of 2D or 3D points ({exc})") from None
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise GeometryError(f"{name} must have shape (N, 2) or (N, 3), got {p.shape}")
    need = 3 if closed else 2
    if p.shape[0] < need:
        kind = "a closed" if closed else "an open"
        raise GeometryError(f"{kind} polygon needs at least {need} points, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        i = int(np.argwhere(~np.isfinite(p))[0][0])
        raise GeometryError(f"{name}[{i}] is not finite: {p[i].tolist()}")
    return p


def check_cut_levels(levels: Any) -> int:
    """``levels`` as an int, or ParameterError unless it is an integer >= 0 (shared with
    :mod:`.knot_curves`)."""
    if (
        isinstance(levels, bool)
        or not isinstance(levels, (int, float, np.integer, np.floating))
        or not float(levels).is_integer()
        or levels < 0
    ):
        raise ParameterError(f"levels must be an integer >= 0, got {levels!r}")
    return int(levels)


def _check_budget(n0: int, levels: int, dim: int) -> None:
    if levels > _MAX_LEVELS or n0 * 2**levels > MAX_CURVE_POINTS:
        count = f"{n0} * 2^{levels}" if levels > _MAX_LEVELS else f"{n0 * 2**levels:,}"
        raise BudgetError(
            f"{levels} levels of cutting a {n0}-point polygon give {count} points, "
            f"more than the budget of {MAX_CURVE_POINTS:,}; use fewer levels or a tol"
        )



# Per level, the measured estimate is assumed to fall at most this much when predicting
# how many levels a tolerance needs: faster than the 1/4 of Chaikin's corner heights, so
# a refusal only happens when even this optimistic rate cannot reach tol in budget.
_FASTEST_DECAY = 0.125


def _refuse_unreachable(n0: int, dim: int, k: int, estimate: float, tol: float,
                        rho: float) -> None:
    """BudgetError now when ``tol`` would need more levels than the point budget allows.

    Without this, a tolerance like 1e-300 was pursued level by level until the budget
    check fired at tens of millions of points (seconds and gigabytes spent first).
    """
    if not math.isfinite(estimate):
        raise GeometryError(
            f"the measured error estimate overflowed ({estimate}) after {k} levels: the "
            "coordinates are too large to cut to a tolerance; scale the polygon down")
    if not 0 < estimate or estimate <= tol:
        return
    rate = min(rho, _FASTEST_DECAY) if rho > 0 else _FASTEST_DECAY
    more = math.ceil(math.log(tol / estimate) / math.log(rate))
    try:
        _check_budget(n0, k + 1 + more, dim)
    except BudgetError:
        raise BudgetError(
            f"tol = {tol:g} is out of reach: the measured estimate is {estimate:.3g} after "
            f"{k} levels and falls by about {rho:.3g} per level, so at least {more} more "
            f"levels would be needed ({n0}-point polygon, budget {MAX_CURVE_POINTS:,} "
            "points); use a larger tol"
        ) from None

# --------------------------------------------------------------------------------------
# Parameter schedules


class _Param:
    """One of lam/mu resolved to values at (level, vertex indices)."""

    def __init__(self, spec: Any, name: str, n0: int):
        self.name = name
        self.n0 = n0
        self.spec = spec
        self.constant: float | None = None
        self.kind: str
        if isinstance(spec, bool):
            raise ParameterError(f"{name} must be a number, array, list or function, got {spec}")
        if isinstance(spec, (int, float, np.floating, np.integer)) or (
            isinstance(spec, np.ndarray) and spec.ndim == 0
        ):
            self.kind = "constant"
            self.constant = self._finite_scalar(float(spec), None)
        elif isinstance(spec, np.ndarray):
            self.kind = "array"
            self.array_level, self.array = self._array(spec, None)
        elif isinstance(spec, (list, tuple)):
            if len(spec) == 0:
                raise ParameterError(f"{name}: a per-level list needs at least one entry")
            self.kind = "levels"
            self.entries: list[tuple[int, Any]] = []
            for j, entry in enumerate(spec, start=1):
                if isinstance(entry, (list, tuple, np.ndarray)) and np.ndim(entry) > 0:
                    lvl, arr = self._array(np.asarray(entry, dtype=np.float64), j)
                    if lvl > j:
                        raise ParameterError(
                            f"{name}[{j - 1}] (level {j}) has {arr.size} values; level {j} "
                            f"cuts {n0 * 2 ** (j - 1)} vertices"
                        )
                    self.entries.append((lvl, arr))
                else:
                    if isinstance(entry, bool) or not isinstance(
                        entry, (int, float, np.floating, np.integer)
                    ):
                        raise ParameterError(
                            f"{name}[{j - 1}] (level {j}) must be a number or a list of "
                            f"numbers, got {type(entry).__name__}"
                        )
                    self.entries.append((0, self._finite_scalar(float(entry), j)))
            if all(lvl == 0 for lvl, _ in self.entries) and len(
                {float(v) for _, v in self.entries}
            ) == 1:
                self.kind = "constant"
                self.constant = float(self.entries[0][1])
        elif callable(spec):
            self.kind = "callable"
            self.vectorized = True
        else:
            raise ParameterError(
                f"{name} must be a number, array, list or function (k, i) -> value, "
                f"got {type(spec).__name__}"
            )

    def _finite_scalar(self, v: float, level: int | None) -> float:
        if not math.isfinite(v):
            where = "" if level is None else f"level {level}: "
            raise ParameterError(f"{where}{self.name} = {v} is not finite")
        return v

    def _array(self, a: np.ndarray, level: int | None) -> tuple[int, np.ndarray]:
        a = np.asarray(a, dtype=np.float64).ravel()
        ratio = a.size / self.n0
        j = int(round(math.log2(ratio))) + 1 if ratio >= 1 else -1
        if j < 1 or self.n0 * 2 ** (j - 1) != a.size:
            where = "" if level is None else f"[{level - 1}] (level {level})"
            raise ParameterError(
                f"{self.name}{where} has {a.size} values; give one per vertex: {self.n0} "
                f"(the input polygon) or {self.n0} * 2^(j-1) for level j"
            )
        if not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ParameterError(f"{self.name}[{bad}] = {a[bad]} is not finite")
        return j, a

    @property
    def varies(self) -> bool:
        return self.constant is None

    def values(self, k: int, idx: np.ndarray) -> np.ndarray:
        """Values at level k for vertex indices ``idx`` (int64 array)."""
        if self.kind == "constant":
            return np.full(idx.shape, self.constant)
        if self.kind == "array":
            return self._from_array(self.array_level, self.array, k, idx)
        if self.kind == "levels":
            lvl, entry = self.entries[min(k, len(self.entries)) - 1]
            if lvl == 0:
                return np.full(idx.shape, entry)
            return self._from_array(lvl, entry, k, idx)
        return self._call(k, idx)

    def _from_array(self, lvl: int, arr: np.ndarray, k: int, idx: np.ndarray) -> np.ndarray:
        if lvl > k:
            raise ParameterError(
                f"level {k}: {self.name} has {arr.size} values but level {k} cuts "
                f"{self.n0 * 2 ** (k - 1)} vertices"
            )
        return arr[idx >> (k - lvl)]

    def _call(self, k: int, idx: np.ndarray) -> np.ndarray:
        fn = self.spec
        out: Any = None
        if self.vectorized:
            try:
                out = fn(k, idx)
            except CgdslError:
                raise
            except Exception as exc:
                # Written for scalars (e.g. uses `if`): fall back to one call per vertex.
                self.vectorized = False
                warnings.warn(
                    f"schedule {self.name} does not take an array of vertex indices "
                    f"({type(exc).__name__}: {exc}); calling it once per vertex (slow)",
                    CgdslWarning,
                    stacklevel=2,
                )
        if not self.vectorized:
            vals = []
            for j in idx.tolist():
                try:
                    vals.append(fn(k, j))
                except CgdslError:
                    raise
                except Exception as exc:
                    raise ParameterError(
                        f"level {k}, vertex {j}: schedule {self.name} failed: "
                        f"{type(exc).__name__}: {exc}"
                    ) from exc
            out = vals
        try:
            arr = np.asarray(out, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError(
                f"level {k}: schedule {self.name} returned {type(out).__name__}, "
                "expected a number or one number per vertex"
            ) from None
        if arr.ndim == 0:
            arr = np.full(idx.shape, float(arr))
        elif arr.shape != idx.shape:
            raise ParameterError(
                f"level {k}: schedule {self.name} returned shape {arr.shape}, expected a "
                f"number or shape {idx.shape} (one value per vertex)"
            )
        if not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise ParameterError(
                f"level {k}, vertex {int(idx[bad])}: {self.name} = {arr[bad]} is not finite"
            )
        return arr

    def known_contraction(self) -> float | None:
        if isinstance(self.spec, Schedule):
            return self.spec.contraction
        return None


def _resolve(lam: Any, mu: Any, n0: int) -> tuple[_Param, _Param]:
    return _Param(lam, "lam", n0), _Param(mu, "mu", n0)


def _check_cut(k: int, lam: np.ndarray, mu: np.ndarray, closed: bool) -> float:
    """lam, mu > 0 on used vertices and mu_i + lam_{i+1} < 1 on every edge (error names it).

    Returns B^(k) = max(lam_max + mu_max, 1 - lam_min - mu_min) over the used entries.
    Reductions first (one pass each); the offending index is only searched on failure.
    """
    n = lam.size
    off = 0 if closed else 1
    lam_used = lam[off:]
    mu_used = mu if closed else mu[:-1]
    extremes = []
    for name, arr, shift in (("lam", lam_used, off), ("mu", mu_used, 0)):
        lo = float(arr.min())
        if not lo > 0:
            j = int(np.flatnonzero(~(arr > 0))[0])
            i = j + shift
            raise ParameterError(f"level {k}, vertex {i}: {name}_{i} = {arr[j]:g} must be > 0")
        extremes.append((lo, float(arr.max())))
    s = mu[:-1] + lam[1:]
    wrap = float(mu[-1] + lam[0]) if closed else -np.inf
    if (s.size and not s.max() < 1.0) or not wrap < 1.0:
        bad = np.flatnonzero(~(s < 1.0))
        e = int(bad[0]) if bad.size else n - 1
        nxt = (e + 1) % n
        raise ParameterError(
            f"level {k}, edge {e}: mu_{e} + lam_{nxt} = {mu[e]:g} + {lam[nxt]:g} >= 1 "
            f"(the two cuts of edge {e} would cross)"
        )
    (lmin, lmax), (mmin, mmax) = extremes
    return max(lmax + mmax, 1.0 - lmin - mmin)


# --------------------------------------------------------------------------------------
# The iteration


def cut_once(x: np.ndarray, closed: bool, lam: Any, mu: Any) -> np.ndarray:
    """One level of (18.1.2) on coordinates stored as rows: (d, N) -> (d, 2N), the
    columns ordered A_0, B_0, A_1, B_1, ...

    ``lam``/``mu`` are numbers or (N,) arrays. Coordinates as rows keep every operation a
    long 1-D loop (with (N, d) rows numpy runs an inner loop of d = 2 or 3 per vertex,
    5-10x slower); A_i = P_i - lam_i e_{i-1} and B_i = P_i + mu_i e_i, with the edge
    vectors e_i = P_{i+1} - P_i, are written by in-place multiply-adds straight into the
    interleaved output (no temporaries of the output's size).
    """
    d, n = x.shape
    out = np.empty((d, n, 2))
    a = out[:, :, 0]
    b = out[:, :, 1]
    edge = np.empty_like(x)
    np.subtract(x[:, 1:], x[:, :-1], out=edge[:, :-1])
    if closed:
        np.subtract(x[:, 0], x[:, -1], out=edge[:, -1])
    else:
        edge[:, -1] = 0.0  # P_N = P_{N-1}: the end point is kept
    lam_s = np.ndim(lam) == 0
    np.multiply(edge, mu, out=b)
    b += x
    np.multiply(edge[:, :-1], -lam if lam_s else -lam[1:], out=a[:, 1:])
    np.multiply(edge[:, -1], -lam if lam_s else -lam[0], out=a[:, 0])
    a += x
    if not closed:
        a[:, 0] = x[:, 0]  # P_{-1} = P_0
    return out.reshape(d, 2 * n)


def corner_heights(p: np.ndarray, closed: bool, lam: Any, mu: Any) -> np.ndarray:
    """h_i: distance from each vertex to its cut segment A_i B_i (Figure 18.2.4)."""
    nxt = np.roll(p, -1, axis=0)
    prv = np.roll(p, 1, axis=0)
    if not closed:
        nxt[-1] = p[-1]
        prv[0] = p[0]
    lam = np.broadcast_to(lam, (p.shape[0],))
    mu = np.broadcast_to(mu, (p.shape[0],))
    a = p + lam[:, None] * (prv - p)
    b = p + mu[:, None] * (nxt - p)
    v = b - a
    w = p - a
    vv = np.einsum("ij,ij->i", v, v)
    t = np.where(vv > 0, np.einsum("ij,ij->i", w, v) / np.where(vv > 0, vv, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(w - t[:, None] * v, axis=1)


def _max_edge(p: np.ndarray, closed: bool) -> float:
    e = np.diff(p, axis=0)
    lengths = np.sqrt(np.einsum("ij,ij->i", e, e))
    m = float(lengths.max()) if lengths.size else 0.0
    if closed:
        m = max(m, float(np.linalg.norm(p[0] - p[-1])))
    return m


def error_bound_18_2_11(levels: int, contraction: float, max_edge: float) -> float:
    """(18.2.11): d(G^(k), C) <= M^(k+1) L^(0) / (1 - M)."""
    return contraction ** (levels + 1) * max_edge / (1.0 - contraction)


def levels_for_tolerance(tol: float, contraction: float, max_edge: float) -> int:
    """The fewest levels k with k + 1 >= ln((1 - M) eps / L^(0)) / ln M (18.2.12).

    The text rounds this up once more; the smallest k satisfying the inequality already
    meets (18.2.11), which is re-checked here against rounding.
    """
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a number > 0, got {tol!r}")
    m = contraction
    if not 0 < m < 1:
        raise ParameterError(f"the contraction M = {m:g} must lie in (0, 1) for a bound")
    if max_edge == 0:
        return 0
    x = math.log((1.0 - m) * tol / max_edge) / math.log(m)
    k = max(0, math.ceil(x - 1.0 - 1e-12))
    while error_bound_18_2_11(k, m, max_edge) > tol:
        k += 1
    while k > 0 and error_bound_18_2_11(k - 1, m, max_edge) <= tol:
        k -= 1
    return k


def in_g1_region(lam: float, mu: float) -> bool:
    """(lam, mu) in the closure of Omega (18.2.22): lam, mu > 0, 2 lam + mu, lam + 2 mu <= 1."""
    return (
        lam > 0
        and mu > 0
        and 2 * lam + mu <= 1 + _REGION_SLACK
        and lam + 2 * mu <= 1 + _REGION_SLACK
    )


def _g1_warning(lam: _Param, mu: _Param) -> None:
    if lam.constant is None or mu.constant is None:
        return  # Theorem 18.2.3 is stated for constant parameters only.
    lv, mv = lam.constant, mu.constant
    if lv > 0 and mv > 0 and lv + mv < 1 and not in_g1_region(lv, mv):
        warnings.warn(
            f"lam = {lv:g}, mu = {mv:g} lie outside the G1 region of Theorem 18.2.3 "
            f"(2 lam + mu = {2 * lv + mv:g}, lam + 2 mu = {lv + 2 * mv:g}; both must be <= 1): "
            "the limit curve may have corners",
            CgdslWarning,
            stacklevel=3,
        )


def corner_cut_result(
    points: Any,
    *,
    closed: bool,
    lam: Any = 0.25,
    mu: Any = 0.25,
    levels: int | None = None,
    tol: float | None = None,
    stop: str = "bound",
    contraction: float | None = None,
) -> CutResult:
    """Cut the corners of a polygon, (18.1.1)/(18.1.2), and say how close it is to the limit.

    Args:
        points: (N, 2) or (N, 3) vertices.
        closed: closed polygon (last vertex joins the first) or open (ends kept).
        lam: cut towards P_{i-1}; number, array, per-level list or callable (module doc).
        mu: cut towards P_{i+1}; same forms.
        levels: number of levels; give exactly one of ``levels`` and ``tol``.
        tol: wanted distance to the limit curve.
        stop: with ``tol``: "bound" (levels from (18.2.12), guaranteed) or "measured"
            (stop when the extrapolated corner heights fall below ``tol``).
        contraction: an M < 1 with B^(k) <= M at every level, for varying parameters
            (needed with ``tol`` and ``stop="bound"`` when lam or mu is a callable that
            does not carry one).

    Returns:
        A :class:`CutResult`.

    Raises:
        GeometryError: bad points. ParameterError: parameters outside the constraints
        (message names level, edge and values), bad levels/tol/stop. BudgetError: output
        beyond :data:`MAX_CURVE_POINTS`.
    """
    p = check_polygon(points, closed)
    n0, dim = p.shape
    if (levels is None) == (tol is None):
        raise ParameterError("give exactly one of levels and tol")
    if stop not in ("bound", "measured"):
        raise ParameterError(f'stop must be "bound" or "measured", got {stop!r}')
    if contraction is not None and not (
        isinstance(contraction, (int, float)) and 0 < contraction < 1
    ):
        raise ParameterError(f"contraction must be a number in (0, 1), got {contraction!r}")
    lam_p, mu_p = _resolve(lam, mu, n0)
    _g1_warning(lam_p, mu_p)
    varies = lam_p.varies or mu_p.varies
    if not varies:
        # Constant parameters: one check (on a 4-vertex stand-in) serves every level.
        four = np.ones(4)
        _check_cut(1, four * lam_p.constant, four * mu_p.constant, closed)
    if contraction is None and lam is mu:
        # A Schedule's own contraction holds when it gives both parameters.
        contraction = lam_p.known_contraction()
    l0 = _max_edge(p, closed)

    known_m: float | None = None  # an M valid for every level, if we can know it
    if not varies:
        lv, mv = float(lam_p.constant), float(mu_p.constant)  # type: ignore[arg-type]
        known_m = max(lv + mv, 1.0 - lv - mv)
    elif contraction is not None:
        known_m = float(contraction)
    elif lam_p.kind in ("levels", "array", "constant") and mu_p.kind in (
        "levels",
        "array",
        "constant",
    ):
        # Finite data: every later level repeats the last entry, so M is computable.
        known_m = _data_contraction(lam_p, mu_p)

    stop_rule = "levels"
    if tol is not None:
        if not (isinstance(tol, (int, float)) and not isinstance(tol, bool)):
            raise ParameterError(f"tol must be a number > 0, got {tol!r}")
        if stop == "bound":
            if known_m is None:
                raise ParameterError(
                    "tol with a parameter function needs the contraction M (B^(k) <= M < 1 "
                    "at every level) for the bound (18.2.12)",
                    hint='pass contraction=M, or stop="measured"',
                )
            if not known_m < 1:
                raise ParameterError(
                    f"the parameters give B = {known_m:g} >= 1: (18.2.12) cannot bound them"
                )
            levels = levels_for_tolerance(float(tol), known_m, l0)
            stop_rule = "bound (18.2.12)"
        else:
            if not (math.isfinite(tol) and tol > 0):
                raise ParameterError(f"tol must be a number > 0, got {tol!r}")
            stop_rule = "measured (corner heights)"
    if levels is not None:
        levels = check_cut_levels(levels)
        _check_budget(n0, levels, dim)

    measured = stop_rule.startswith("measured")
    x = np.ascontiguousarray(p.T)  # coordinates as rows while cutting (see cut_once)
    heights: list[float] = []
    seen_m = 0.0
    k = 0
    estimate: float | None = None
    while True:
        if levels is not None and k >= levels:
            break
        if varies or measured:
            nk = x.shape[1]
            idx = np.arange(nk, dtype=np.int64)
            # A constant one stays a number for the cut; the checks see a stride-0 view.
            lv_arr = lam_p.constant if lam_p.constant is not None else lam_p.values(k + 1, idx)
            mv_arr = mu_p.constant if mu_p.constant is not None else mu_p.values(k + 1, idx)
            level_m = _check_cut(
                k + 1, np.broadcast_to(lv_arr, (nk,)), np.broadcast_to(mv_arr, (nk,)), closed
            )
        else:
            lv_arr, mv_arr = lam_p.constant, mu_p.constant
            level_m = known_m  # type: ignore[assignment]
        if measured:
            # d(G^(k), C) <= sum_{j >= k} h^(j) (18.2.7): h^(k) is measured on the current
            # polygon, the tail is extrapolated with the last measured ratio.
            h = float(corner_heights(x.T, closed, lv_arr, mv_arr).max())
            rho = heights[-1] and h / heights[-1] if heights else level_m
            rho = min(max(rho, 0.0), 0.95)
            heights.append(h)
            estimate = h / (1.0 - rho)
            if estimate <= tol:  # type: ignore[operator]
                break
            _check_budget(n0, k + 1, dim)
            if len(heights) >= 2:
                _refuse_unreachable(n0, dim, k, estimate, float(tol), rho)  # type: ignore[arg-type]
        seen_m = max(seen_m, level_m)
        x = cut_once(x, closed, lv_arr, mv_arr)
        k += 1
    p = np.ascontiguousarray(x.T)

    guaranteed = known_m is not None
    m_used = known_m if known_m is not None else seen_m
    if m_used >= 1 or m_used <= 0:
        bound = math.inf
    elif not varies:
        bound = error_bound_18_2_11(k, m_used, l0)
    else:
        bound = m_used * _max_edge(p, closed) / (1.0 - m_used)
    p.setflags(write=False)
    return CutResult(
        points=p,
        closed=closed,
        levels=k,
        error_bound=float(bound),
        bound_guaranteed=guaranteed,
        contraction=float(m_used),
        stop_rule=stop_rule,
        error_estimate=estimate,
        heights=np.array(heights) if measured else None,
    )


def _data_contraction(lam: _Param, mu: _Param) -> float:
    """max B^(k) over every level for parameters given as data (the last entry repeats).

    Uses each level's extremes (an array inherited by descendants keeps its extremes);
    taking the unused end entries of open polygons into account can only raise B.
    """

    def extremes(prm: _Param) -> list[tuple[float, float]]:
        if prm.kind == "constant":
            return [(float(prm.constant), float(prm.constant))]  # type: ignore[arg-type]
        if prm.kind == "array":
            return [(float(prm.array.min()), float(prm.array.max()))]
        out = []
        for _, entry in prm.entries:
            a = np.asarray(entry, dtype=np.float64)
            out.append((float(a.min()), float(a.max())))
        return out

    el, em = extremes(lam), extremes(mu)
    m = 0.0
    for j in range(max(len(el), len(em))):
        (lmin, lmax), (mmin, mmax) = el[min(j, len(el) - 1)], em[min(j, len(em) - 1)]
        m = max(m, lmax + mmax, 1.0 - lmin - mmin)
    return m


def corner_cut(
    points: Any,
    *,
    closed: bool,
    lam: Any = 0.25,
    mu: Any = 0.25,
    levels: int | None = None,
    tol: float | None = None,
    stop: str = "bound",
    contraction: float | None = None,
) -> np.ndarray:
    """The cut polygon only; see :func:`corner_cut_result` for arguments and the bound."""
    return corner_cut_result(
        points,
        closed=closed,
        lam=lam,
        mu=mu,
        levels=levels,
        tol=tol,
        stop=stop,
        contraction=contraction,
    ).points


def chaikin(
    points: Any, *, closed: bool, levels: int | None = None, tol: float | None = None,
    stop: str = "bound",
) -> CutResult:
    """Chaikin's algorithm: lam = mu = 1/4 at every vertex and level (a quadratic B-spline)."""
    return corner_cut_result(
        points, closed=closed, lam=CHAIKIN, mu=CHAIKIN, levels=levels, tol=tol, stop=stop
    )


# --------------------------------------------------------------------------------------
# Points on the limit without iterating (Theorem 18.2.1, Corollary 18.2.1)


def limit_segments(
    points: Any, *, closed: bool, lam: Any = 0.25, mu: Any = 0.25, max_levels: int = 60
) -> np.ndarray:
    """For every edge P_i P_{i+1}, the segment [P_i^l, P_i^r] of (18.2.1) on the limit curve.

    With parameters whose sums diverge (every constant schedule) the two ends coincide.
    For varying parameters the sums of (18.2.1) are followed level by level on the
    descendants of each edge (edge e at one level becomes edge 2e + 1 at the next) for
    up to ``max_levels`` levels or until the segment is below 1e-16 of the edge.

    Returns:
        (E, 2, d) with E = N (closed) or N - 1 (open).
    """
    p = check_polygon(points, closed)
    n0 = p.shape[0]
    lam_p, mu_p = _resolve(lam, mu, n0)
    edges = np.arange(n0 if closed else n0 - 1, dtype=np.int64)
    start = p[edges]
    vec = p[(edges + 1) % n0] - start
    if not (lam_p.varies or mu_p.varies):
        lv, mv = float(lam_p.constant), float(mu_p.constant)  # type: ignore[arg-type]
        _check_cut(1, np.full(n0, lv), np.full(n0, mv), closed)
        # (18.2.4): the fixed point of l <- l + mu (r - l), r <- r - lam (r - l).
        t = mv / (lv + mv)
        pt = start + t * vec
        return np.stack([pt, pt], axis=1)
    left = np.zeros(edges.size)
    right = np.ones(edges.size)
    e = edges.copy()
    nk = n0
    # Indices double per level: stay within int64.
    cap = min(max_levels, 62 - int(math.ceil(math.log2(max(n0, 2)))) - 1)
    for k in range(1, cap + 1):
        s = e
        t_end = (e + 1) % nk if closed else e + 1
        mv = mu_p.values(k, s)
        lv = lam_p.values(k, t_end)
        if np.any(mv <= 0) or np.any(lv <= 0) or np.any(mv + lv >= 1):
            bad = int(np.flatnonzero((mv <= 0) | (lv <= 0) | (mv + lv >= 1))[0])
            raise ParameterError(
                f"level {k}, edge {int(s[bad])}: mu = {mv[bad]:g}, lam = {lv[bad]:g} violate "
                "lam, mu > 0, mu + lam < 1"
            )
        width = right - left
        left = left + mv * width
        right = right - lv * width
        e = 2 * e + 1
        nk *= 2
        if float((right - left).max()) < 1e-16:
            break
    return np.stack([start + left[:, None] * vec, start + right[:, None] * vec], axis=1)


def limit_points(
    points: Any, *, closed: bool, lam: Any = 0.25, mu: Any = 0.25, max_levels: int = 60
) -> np.ndarray:
    """Exact points of the limit curve, one per edge, without iterating (Cor. 18.2.1).

    With constant lam, mu the point of edge P_i P_{i+1} dividing it at mu : lam,
    (lam P_i + mu P_{i+1}) / (lam + mu) (18.2.4), lies on the limit. For varying
    parameters the left end P_i^l of (18.2.1) (see :func:`limit_segments`).

    Returns:
        (E, d), E = N (closed) or N - 1 (open).
    """
    return limit_segments(points, closed=closed, lam=lam, mu=mu, max_levels=max_levels)[:, 0]
