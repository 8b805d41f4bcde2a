"""Language builtins of the curves area: corner cutting (18.1-18.2) and B-spline curve
subdivision by knot intervals (18.6.1, 18.7.1).

Script functions::

    cut(poly, lam=1/4, mu=1/4, levels=undef, tol=undef, stop="bound", schedule=undef,
        contraction=undef, closed=true)                      -> a Polygon
    chaikin(poly, levels=undef, tol=undef, stop="bound", closed=true)   -> a Polygon
    bspline_subdivide(poly, degree=3, knots=undef, levels=undef, tol=undef,
                      closed=true, weights=undef)            -> a Polygon
    cut_limit_points(poly, lam=1/4, mu=1/4, closed=true)     -> points on the limit curve
    cut_bound(poly, lam=1/4, mu=1/4, levels=..)              -> the (18.2.11) bound

``poly`` is a polygon value (its own ``closed`` wins) or a list of points (``closed``
says which). ``lam`` is the cut towards the previous vertex, ``mu`` towards the next,
as fractions of the edges (kernel: :mod:`cgdsl.kernel.curves.corner_cutting`). A parameter is a
number, a list with one entry per level (each a number or a list with one number per
vertex of that level's polygon; later levels repeat the last entry, and a per-vertex list
is inherited by the vertices cut from it), or a function ``(k, i) -> number`` of the level
(from 1) and the 0-based vertex index. Script functions are called once per vertex and
level (the interpreter cannot vectorize them), so keep them for moderate polygons.
``schedule="chaikin"`` or ``"square_to_circle"`` sets both parameters.

Give ``levels`` or ``tol`` (neither: 4 levels). With ``tol`` the number of levels comes
from the bound (18.2.12) (``stop="bound"``, guaranteed) or from the measured corner
heights (``stop="measured"``, an estimate, reported as a warning); a function schedule
with ``stop="bound"`` needs ``contraction=M`` (every level's max(lam+mu, 1-lam-mu) <= M
< 1). For Chaikin parameters ``stop="bspline"`` (the default of ``chaikin``) uses the
guaranteed control-polygon bound of the quadratic B-spline, which needs far fewer levels
than (18.2.12).

``bspline_subdivide`` inserts a knot in the middle of every knot interval: ``knots`` are
the intervals (quadratic: one per vertex; cubic: one per edge, N - 1 for an open
polygon; default all 1 = uniform). A zero interval is a repeated knot: a corner at that
vertex for degree 2, and for degree 3 two zero intervals in a row make a corner at the
vertex between them. ``weights`` make the curve rational (the rules act on homogeneous
points), e.g. an exact circle. ``tol`` subdivides until the guaranteed polygon-to-curve
bound is below it.

Results are polygons usable wherever polygons are (extrusions, booleans, export). Their
``error_bound`` is a guaranteed distance to the limit curve, and where the limit is a
B-spline (Chaikin, ``bspline_subdivide``) ``exact`` holds it, so STEP and DXF export write
the curve itself; scripts read it as ``poly.exact`` (a B-spline value with ``degree``,
``domain``, ``evaluate(t)``), undef otherwise.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.eval.guards import finite_extent
from cgdsl.eval.registry import Ctx, Function, builtin, member
from cgdsl.eval.values import is_number, show
from cgdsl.kernel.curves import corner_cutting as kc
from cgdsl.kernel.curves import knot_curves as kk
from cgdsl.model import Polygon, frozen_array

DEFAULT_LEVELS = 4


def _polygon(ctx: Ctx, poly: Any, closed: bool) -> tuple[np.ndarray, bool]:
    if isinstance(poly, Polygon):
        pts, is_closed = np.asarray(poly.points), bool(poly.closed)
    else:
        pts, is_closed = ctx.points(poly, "poly"), bool(closed)
    finite_extent(pts, ctx.arg_spans.get("poly", ctx.span), f"{ctx.name}(): `poly`")
    return pts, is_closed


def _parameter(ctx: Ctx, value: Any, name: str) -> Any:
    """A script parameter as a kernel schedule (see the module docstring)."""
    if is_number(value):
        return float(value)
    if isinstance(value, Function):

        def call(k: int, i: Any) -> Any:
            if np.ndim(i) == 0:
                return _number(ctx, ctx.call(value, float(k), float(i)), name, k, int(i))
            return np.array(
                [_number(ctx, ctx.call(value, float(k), float(j)), name, k, j) for j in i.tolist()]
            )

        return kc.Schedule(f"`{name}`", call)
    if isinstance(value, tuple) and value:
        entries: list[Any] = []
        for j, v in enumerate(value):
            if is_number(v):
                entries.append(float(v))
            elif isinstance(v, tuple) and v and all(is_number(x) for x in v):
                entries.append(np.array(v, dtype=np.float64))
            else:
                raise ctx.error(
                    f"`{name}`[{j}] (level {j + 1}) must be a number or a list of numbers "
                    f"(one per vertex), got {show(v, 60)}",
                    arg=name,
                )
        return entries
    raise ctx.error(
        f"`{name}` must be a number, a list (one entry per level) or a function (k, i), "
        f"got {show(value, 60)}",
        arg=name,
    )


def _polyline(points: np.ndarray, closed: bool) -> np.ndarray:
    """The points without consecutive duplicates (a frozen copy).

    Zero knot intervals and degenerate cuts repeat vertices (the curve passes through
    them); as a polyline the repeats carry nothing and would give extrusions zero-length
    edges, so they are dropped (the error bound is unaffected: same point set).
    """
    p = np.asarray(points)
    scale = 1e-12 * max(1.0, float(np.abs(p).max()))
    # hypot scales (no overflow warning at coordinates near 1e300)
    step = np.hypot.reduce(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], step > scale])
    q = p[keep]
    if closed and len(q) > 1 and float(np.hypot.reduce(q[-1] - q[0])) <= scale:
        q = q[:-1]
    return frozen_array(q)


def _number(ctx: Ctx, r: Any, name: str, k: int, i: int) -> float:
    if not is_number(r):
        raise ctx.error(
            f"`{name}` function must return a number, got {show(r, 60)} for (k, i) = ({k}, {i})",
            arg=name,
        )
    return float(r)


def _levels_or_tol(levels: int | None, tol: float | None) -> tuple[int | None, float | None]:
    if levels is None and tol is None:
        return DEFAULT_LEVELS, None
    return levels, tol


def _chaikin_exact(pts: np.ndarray, closed: bool) -> Any:
    """Chaikin's limit: the uniform quadratic B-spline of the polygon (seed ends if open)."""
    return kk.to_bspline(kk.knot_curve(pts, degree=2, closed=closed))


@builtin("cut")
def cut(
    ctx: Ctx,
    poly: Any,
    lam: Any = 0.25,
    mu: Any = 0.25,
    levels: int | None = None,
    tol: float | None = None,
    stop: str = "bound",
    schedule: str | None = None,
    contraction: float | None = None,
    closed: bool = True,
) -> Polygon:
    """Cut the corners of a polygon again and again (18.1.1): ``lam`` towards the previous
    vertex, ``mu`` towards the next; numbers, one per level, or functions (k, i). Give
    ``levels`` or ``tol`` (guaranteed by (18.2.12), or ``stop="measured"``)."""
    pts, is_closed = _polygon(ctx, poly, closed)
    if schedule is not None:
        if schedule not in kc.SCHEDULES:
            raise ctx.error(
                f"unknown schedule {schedule!r}; known: {', '.join(sorted(kc.SCHEDULES))}",
                arg="schedule",
            )
        lam_spec = mu_spec = kc.SCHEDULES[schedule]
    else:
        lam_spec, mu_spec = _parameter(ctx, lam, "lam"), _parameter(ctx, mu, "mu")
    levels, tol = _levels_or_tol(levels, tol)
    if stop == "bspline":
        if not (isinstance(lam_spec, float) and isinstance(mu_spec, float)
                and lam_spec == mu_spec == kc.CHAIKIN):
            raise ctx.error('stop="bspline" needs Chaikin parameters (lam = mu = 1/4)',
                            arg="stop")
        return _chaikin_bspline(ctx, pts, is_closed, levels, tol)
    res = kc.corner_cut_result(
        pts,
        closed=is_closed,
        lam=lam_spec,
        mu=mu_spec,
        levels=levels,
        tol=tol,
        stop=stop,
        contraction=contraction,
    )
    return _result(ctx, pts, is_closed, res, lam_spec, mu_spec)


def _result(
    ctx: Ctx, pts: np.ndarray, closed: bool, res: kc.CutResult, lam: Any, mu: Any
) -> Polygon:
    exact = None
    bound: float | None = res.error_bound if res.bound_guaranteed else None
    if isinstance(lam, float) and isinstance(mu, float) and lam == mu == kc.CHAIKIN:
        # Chaikin is the uniform quadratic B-spline: exact curve, and a second guaranteed
        # bound (control polygon vs B-spline) that is usually much tighter.
        exact = _chaikin_exact(pts, closed)
        fine = kk.KnotCurve(2, np.array(res.points), np.ones(len(res.points)), closed)
        bound = min(bound if bound is not None else np.inf, kk.polygon_error_bound(fine))
    if not res.bound_guaranteed:
        ctx.warn(
            f"no guaranteed error bound: the schedule's contraction is unknown (measured "
            f"M = {res.contraction:.4g} on the computed levels); pass contraction=M"
        )
    if res.stop_rule.startswith("measured"):
        ctx.warn(
            f"stopped by the measured rule after {res.levels} levels (estimated error "
            f"{res.error_estimate:.3g}); the guaranteed bound there is {res.error_bound:.3g}"
        )
    return Polygon(
        points=_polyline(res.points, closed), closed=closed, exact=exact, error_bound=bound
    )


def _chaikin_bspline(
    ctx: Ctx, pts: np.ndarray, closed: bool, levels: int | None, tol: float | None
) -> Polygon:
    """Chaikin through the uniform quadratic B-spline: the same polygons, with levels
    chosen by the (guaranteed, much tighter) control-polygon bound of the B-spline."""
    curve = kk.knot_curve(pts, degree=2, closed=closed)
    if tol is not None:
        fine, bound = kk.subdivide_to_tolerance(curve, float(tol))
    else:
        fine = kk.subdivide_knot_curve(curve, levels)
        bound = kk.polygon_error_bound(fine)
    return Polygon(
        points=_polyline(fine.points, closed), closed=closed, exact=kk.to_bspline(curve),
        error_bound=bound,
    )


@builtin("chaikin")
def chaikin(
    ctx: Ctx,
    poly: Any,
    levels: int | None = None,
    tol: float | None = None,
    stop: str = "bspline",
    closed: bool = True,
) -> Polygon:
    """Chaikin's algorithm (lam = mu = 1/4): the uniform quadratic B-spline, kept exact.
    With ``tol``, ``stop="bspline"`` (default) picks the levels by the guaranteed
    control-polygon bound of that B-spline; "bound" by (18.2.12); "measured" by heights."""
    pts, is_closed = _polygon(ctx, poly, closed)
    levels, tol = _levels_or_tol(levels, tol)
    if stop == "bspline":
        return _chaikin_bspline(ctx, pts, is_closed, levels, tol)
    res = kc.corner_cut_result(
        pts, closed=is_closed, lam=kc.CHAIKIN, mu=kc.CHAIKIN, levels=levels, tol=tol, stop=stop
    )
    return _result(ctx, pts, is_closed, res, kc.CHAIKIN, kc.CHAIKIN)


@builtin("bspline_subdivide", aliases=("knot_subdivide",))
def bspline_subdivide(
    ctx: Ctx,
    poly: Any,
    degree: int = 3,
    knots: list | None = None,
    levels: int | None = None,
    tol: float | None = None,
    closed: bool = True,
    weights: list | None = None,
) -> Polygon:
    """Subdivide a B-spline control polygon by midpoint knot insertion (18.6.1, 18.7.1):
    ``knots`` are knot intervals (degree 2: one per vertex; degree 3: one per edge);
    ``weights`` (one per point) make it a NURBS curve (exact circles and conics)."""
    pts, is_closed = _polygon(ctx, poly, closed)
    for name, values in (("knots", knots), ("weights", weights)):
        if values is not None and not all(is_number(v) for v in values):
            raise ctx.error(f"`{name}` must be a list of numbers", arg=name)
    curve = kk.knot_curve(
        pts, degree=int(degree), closed=is_closed, intervals=knots, weights=weights
    )
    exact = kk.to_bspline(curve)
    if levels is not None and tol is not None:
        raise ctx.error("give only one of `levels` and `tol`")
    if tol is not None:
        fine, bound = kk.subdivide_to_tolerance(curve, float(tol))
    else:
        fine = kk.subdivide_knot_curve(curve, DEFAULT_LEVELS if levels is None else levels)
        bound = kk.polygon_error_bound(fine)
    return Polygon(
        points=_polyline(fine.points, is_closed), closed=is_closed, exact=exact, error_bound=bound
    )


@builtin("cut_limit_points")
def cut_limit_points(
    ctx: Ctx, poly: Any, lam: Any = 0.25, mu: Any = 0.25, closed: bool = True
) -> np.ndarray:
    """Exact points of the cut curve without iterating, one per edge (Corollary 18.2.1):
    with constant parameters the point dividing the edge at mu : lam."""
    pts, is_closed = _polygon(ctx, poly, closed)
    return kc.limit_points(
        pts, closed=is_closed, lam=_parameter(ctx, lam, "lam"), mu=_parameter(ctx, mu, "mu")
    )


@builtin("cut_bound")
def cut_bound(
    ctx: Ctx, poly: Any, lam: float = 0.25, mu: float = 0.25, levels: int = DEFAULT_LEVELS,
    closed: bool = True,
) -> float:
    """The bound (18.2.11) M^(k+1) L / (1 - M) on the distance after ``levels`` cuts with
    constant parameters (M = max(lam + mu, 1 - lam - mu), L the longest edge)."""
    pts, is_closed = _polygon(ctx, poly, closed)
    if levels < 0:
        raise ctx.error(f"levels must be >= 0, got {levels}", arg="levels")
    q = np.concatenate([pts, pts[:1]]) if is_closed else pts
    # hypot.reduce scales: a plain norm overflowed for coordinates near 1e300
    longest = float(np.hypot.reduce(np.diff(q, axis=0), axis=1).max())
    m = max(lam + mu, 1.0 - lam - mu)
    if not (lam > 0 and mu > 0 and lam + mu < 1):
        raise ctx.error(f"lam = {lam:g}, mu = {mu:g} must be > 0 with lam + mu < 1")
    return kc.error_bound_18_2_11(int(levels), m, longest)


@member(Polygon, "exact", property=True)
def polygon_exact(ctx: Ctx, poly: Polygon) -> Any:
    """The exact B-spline curve (degree, domain, evaluate(t)) of the polygon, or undef."""
    return poly.exact
