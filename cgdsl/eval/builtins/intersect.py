"""Intersection builtins: explicit Bezier/B-spline curves and surfaces, planes, and
intersection queries for sections, interference checks and CI asserts.

Script functions::

    bezier(points, weights=undef)                 -> curve (list of points) or surface (net)
    bspline(points, degree=3, knots=undef, weights=undef)            -> B-spline curve
    bspline_surface(points, degree=[3, 3], knots_u=undef, knots_v=undef, weights=undef)
    plane(normal=[0, 0, 1], offset=0, origin=undef)                  -> a plane
    intersect(a, b, tol=1e-6, method="subdivision")
        curve x curve   -> {points, params, tangential, overlaps, count}
        surface x surface, surface x plane -> list of polygons (the intersection curves)
    section(surface, plane, tol=1e-6, frame="world", sag=undef)  -> list of polygons
        frame="plane" gives 2D polygons in the plane's own axes (for SVG/DXF drawings);
        sag bounds the chord-to-curve distance of the polygons (intersect takes it too)
    tangent_points(a, b, tol=1e-6)                -> points where two surfaces touch
    interferes(a, b, min_volume=0)                -> bool (solids: boolean volume)
    min_distance(a, b)                            -> number (solids: manifold3d min_gap)

Curves and surfaces may be the kernel B-splines made here, polygons (cut curves: their
exact B-spline when the curve builtins attach one, else the polyline itself, with its
error bound added to the tolerance), and subdivision surfaces: Catmull-Clark surfaces
through their exact bicubic patches plus patches fitted at the caller's tol near
extraordinary points (cgdsl.kernel.patches.exact.catmull_clark_limit_patches, the STEP
engineer's extraction; best effort with a warning when tol is beyond the fit's budget),
and Doo-Sabin surfaces through their exact biquadratic patches plus fitted ones around
extraordinary points (closed, non-rational cages; elsewhere those regions are left out,
with a warning). Results are Polygon values
(exportable as JSON, SVG/DXF for planar sections, STEP/DXF curves) whose ``error_bound``
is the distance tolerance the points meet.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.eval.registry import Ctx, builtin
from cgdsl.geometry import queries
from cgdsl.kernel.bspline.splines import BSplineCurve, BSplineSurface
from cgdsl.kernel.intersection.curve_curve import (
    IntersectionCurve,
    check_tolerance,
    intersect_curves,
)
from cgdsl.kernel.intersection.marching import join_polylines
from cgdsl.kernel.intersection.surface_plane import intersect_surface_plane
from cgdsl.kernel.intersection.surfaces import (
    METHODS,
    densify,
    intersect_surfaces,
    same_surface,
)
from cgdsl.model import Polygon, Solid, Surface, frozen_array

Method = Literal["subdivision", "affine-frame", "difference"]
assert set(METHODS) == {"subdivision", "affine-frame", "difference"}


@dataclass(frozen=True, eq=False)
class Plane:
    """A plane through ``origin`` with unit ``normal``; ``axes`` are its in-plane x, y."""

    origin: np.ndarray
    normal: np.ndarray

    __cg_members__ = ("origin", "normal", "offset")

    @property
    def offset(self) -> float:
        return float(self.origin @ self.normal)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Orthonormal e1, e2 with e1 x e2 = normal; (x, y) when the normal is +z."""
        n = self.normal
        helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e2 = np.cross(n, helper)
        e2 /= np.linalg.norm(e2)
        e1 = np.cross(e2, n)
        if abs(n[2]) > 1 - 1e-12:  # keep drawings of horizontal sections in x, y
            e1 = np.array([1.0, 0.0, 0.0])
            e2 = np.cross(n, e1)
        return e1, e2


def _clamped_knots(n: int, degree: int) -> np.ndarray:
    inner = np.linspace(0.0, 1.0, n - degree + 1)[1:-1]
    return np.r_[[0.0] * (degree + 1), inner, [1.0] * (degree + 1)]


def _array(ctx: Ctx, value: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ctx.error(f"`{name}` must be a list of numbers or points", arg=name) from None
    return arr


@builtin("bezier")
def bezier(ctx: Ctx, points: Any, weights: Any = None) -> Any:
    """A Bezier curve (list of points) or Bezier surface (list of rows of points)."""
    pts = _array(ctx, points, "points")
    w = None if weights is None else _array(ctx, weights, "weights")
    if pts.ndim == 2:
        p = pts.shape[0] - 1
        return BSplineCurve(p, [0.0] * (p + 1) + [1.0] * (p + 1), pts, w)
    if pts.ndim == 3:
        p, q = pts.shape[0] - 1, pts.shape[1] - 1
        return BSplineSurface(
            p, q, [0.0] * (p + 1) + [1.0] * (p + 1), [0.0] * (q + 1) + [1.0] * (q + 1), pts, w
        )
    raise ctx.error(
        "`points` must be a list of points (curve) or of rows of points (surface)", arg="points"
    )


@builtin("bspline")
def bspline(
    ctx: Ctx, points: Any, degree: int = 3, knots: Any = None, weights: Any = None
) -> BSplineCurve:
    """A B-spline curve; without knots a clamped uniform knot vector on [0, 1]."""
    pts = _array(ctx, points, "points")
    if pts.ndim != 2:
        raise ctx.error("`points` must be a list of 2D or 3D points", arg="points")
    if degree < 1 or degree >= len(pts):
        raise ParameterError(
            f"degree must be in 1..{len(pts) - 1} for {len(pts)} points, got {degree}"
        )
    k = _clamped_knots(len(pts), degree) if knots is None else _array(ctx, knots, "knots")
    w = None if weights is None else _array(ctx, weights, "weights")
    return BSplineCurve(degree, k, pts, w)


@builtin("bspline_surface")
def bspline_surface(
    ctx: Ctx,
    points: Any,
    degree: Any = 3,
    knots_u: Any = None,
    knots_v: Any = None,
    weights: Any = None,
) -> BSplineSurface:
    """A B-spline surface from a net (rows along v); degree is a number or [du, dv]."""
    pts = _array(ctx, points, "points")
    if pts.ndim != 3 or pts.shape[2] != 3:
        got = f" (points of {pts.shape[2]} coordinates)" if pts.ndim == 3 else ""
        raise ctx.error(f"`points` must be a list of rows of 3D points{got}", arg="points")
    deg = np.atleast_1d(_array(ctx, degree, "degree"))
    if (
        deg.ndim != 1
        or deg.size not in (1, 2)
        or not np.all(np.isfinite(deg))
        or not np.all(deg == np.round(deg))
    ):
        raise ctx.error("`degree` must be an integer or a pair [du, dv]", arg="degree")
    p, q = (int(deg[0]), int(deg[-1]))
    nu, nv = pts.shape[:2]
    if not (1 <= p < nu and 1 <= q < nv):
        raise ParameterError(
            f"degrees ({p}, {q}) need more than ({p}, {q}) rows/columns of points, got {nu} x {nv}"
        )
    ku = _clamped_knots(nu, p) if knots_u is None else _array(ctx, knots_u, "knots_u")
    kv = _clamped_knots(nv, q) if knots_v is None else _array(ctx, knots_v, "knots_v")
    w = None if weights is None else _array(ctx, weights, "weights")
    return BSplineSurface(p, q, ku, kv, pts, w)


@builtin("plane")
def plane(
    ctx: Ctx, normal: list = (0.0, 0.0, 1.0), offset: float = 0.0, origin: list | None = None
) -> Plane:
    """The plane normal . x = offset (or through ``origin``)."""
    n = _array(ctx, normal, "normal").reshape(-1)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        raise ctx.error("`normal` must be a non-zero 3D vector", arg="normal")
    n = n / np.linalg.norm(n)
    if origin is not None:
        o = _array(ctx, origin, "origin").reshape(-1)
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise ctx.error("`origin` must be a finite 3D point", arg="origin")
    else:
        if not np.isfinite(offset):
            # n * INF put NaN (0 * INF) into the origin
            raise ctx.error(f"`offset` must be finite, got {offset}", arg="offset")
        o = n * float(offset)
    return Plane(frozen_array(o), frozen_array(n))


# ------------------------------------------------------------------------ conversions


def _as_curve(value: Any) -> tuple[BSplineCurve, float] | None:
    """A kernel curve and the extra tolerance it carries, or None if not a curve."""
    if isinstance(value, BSplineCurve):
        return value, 0.0
    if isinstance(value, Polygon):
        exact = value.exact
        if isinstance(exact, BSplineCurve):
            return exact, 0.0
        ctrl = getattr(exact, "control_points", getattr(exact, "points", None))
        if exact is not None and ctrl is not None and hasattr(exact, "knots"):
            return BSplineCurve(
                exact.degree, exact.knots, ctrl, getattr(exact, "weights", None)
            ), 0.0
        pts = np.asarray(value.points, dtype=float)
        if value.closed:
            pts = np.vstack([pts, pts[:1]])
        if len(pts) < 2:
            raise GeometryError("a polygon with fewer than 2 points is not a curve")
        # The polyline stands for its limit curve: allow its error bound on top of tol.
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        if s[-1] == 0:
            raise GeometryError("a polygon whose points all coincide is not a curve")
        _, keep = np.unique(s, return_index=True)
        pts, s = pts[np.sort(keep)], s[np.sort(keep)]
        knots = np.r_[0.0, s / s[-1], 1.0]
        return BSplineCurve(1, knots, pts), float(value.error_bound or 0.0)
    return None


def _patch_surface(patch: Any) -> BSplineSurface:
    p, q = patch.degree
    return BSplineSurface(p, q, patch.knots_u, patch.knots_v, patch.poles, patch.weights)


def _fit_at(ctx: Ctx, fit: Any, tol: float, what: str) -> Any:
    """Limit patches of a subdivision surface with the irregular regions fitted to ``tol``.

    The fit has a fixed budget (at most 32 knot spans a side and 6 sample levels, see
    catmull_clark_limit_patches), so it cannot hang; when ``tol`` is out of its reach the
    best fit it reached is used (``best_effort``), with a warning that says how far from
    the limit it is (that distance is added to the result's error bound).
    """
    layout = fit(tol)
    if layout.max_deviation > tol:
        ctx.warn(
            f"{len(layout.fitted)} {what} are fitted patches that reach only "
            f"{layout.max_deviation:.3g} of the limit surface, not tol {tol:.3g} (the fit's "
            f"budget); points there are within {tol + layout.max_deviation:.3g}"
        )
    elif len(layout.fitted):
        ctx.warn(
            f"{len(layout.fitted)} {what} use fitted patches within "
            f"{layout.max_deviation:.3g} of the limit surface (tol {tol:.3g})"
        )
    return layout


def _as_surfaces(ctx: Ctx, value: Any, tol: float) -> tuple[list[BSplineSurface], float] | None:
    """Kernel surfaces standing for ``value`` and the extra tolerance they carry."""
    if isinstance(value, BSplineSurface):
        return [value], 0.0
    if not isinstance(value, Surface):
        return None
    from cgdsl.kernel.patches import doo_sabin as doo_sabin_patches
    from cgdsl.kernel.patches import fitting as fitting_patches

    cage = value.cage
    scheme = value.scheme
    if scheme == "catmull-clark":

        def cc(fit_tol: float | None):
            return fitting_patches.catmull_clark_limit_patches(
                cage.topology,
                cage.vertices,
                cage.crease_edges,
                cage.crease_sharpness,
                cage.corner_vertices,
                cage.corner_sharpness,
                cage.weights,
                boundary=str(value.options.get("boundary", "edge-only")),
                tol=fit_tol,
                best_effort=True,
            )

        layout = _fit_at(ctx, cc, tol, "faces near extraordinary points")
        return [_patch_surface(p) for p in (*layout.exact, *layout.fitted)], float(
            layout.max_deviation
        )
    if scheme == "doo-sabin":
        if cage.topology.is_closed:
            layout = _fit_at(
                ctx,
                lambda t: doo_sabin_patches.doo_sabin_limit_patches(
                    cage.topology, cage.vertices, tol=t, best_effort=True,
                    weights=cage.weights,
                ),
                tol,
                "Doo-Sabin patches next to extraordinary points",
            )
            surfs = [_patch_surface(p) for p in (*layout.exact, *layout.fitted)]
            return surfs, float(layout.max_deviation)
        layout = doo_sabin_patches.doo_sabin_patches(
            cage.topology, cage.vertices, weights=cage.weights
        )
        if len(layout.irregular_faces):
            ctx.warn(
                f"intersect: {len(layout.irregular_faces)} irregular Doo-Sabin regions "
                "(around extraordinary points) have no exact patch and are LEFT OUT: curves "
                "there are missing (only closed Doo-Sabin cages are fitted)"
            )
        return [_patch_surface(p) for p in layout.patches], 0.0
    raise ctx.error(
        f"intersection of a '{scheme}' surface is not supported: only Catmull-Clark and "
        "Doo-Sabin surfaces have B-spline patches",
        hint="use section() on a bspline_surface, or a catmull_clark / doo_sabin surface",
    )


def _tagged(curve: IntersectionCurve, patch1: int, patch2: int | None) -> IntersectionCurve:
    """The curve with each parameter row prefixed by its patch index: (N, 3) [patch, u, v].

    Curves of neighbouring patches are joined later; the index keeps every (u, v)
    meaningful after the join (it is a parameter of that patch)."""

    def tag(uv: np.ndarray | None, k: int | None) -> np.ndarray | None:
        if uv is None or k is None:
            return None
        uv = np.asarray(uv, dtype=float)
        return np.column_stack([np.full(len(uv), float(k)), uv])

    return IntersectionCurve(
        curve.points, tag(curve.params1, patch1), tag(curve.params2, patch2), curve.closed
    )


def _polygons(
    curves: list[IntersectionCurve],
    bound: float,
    frame: Plane | None,
    patches: tuple[int, int | None] = (1, 1),
) -> tuple:
    """Polygons carrying the (u, v) of every point on both surfaces (and patch indices
    when a surface is several patches): JSON export writes them."""
    out = []
    for c in curves:
        pts = np.asarray(c.points)
        if frame is not None:
            e1, e2 = frame.axes()
            rel = pts - frame.origin
            pts = np.stack([rel @ e1, rel @ e2], axis=1)
        params: dict[str, Any] = {}
        for k, (uv, count) in enumerate(((c.params1, patches[0]), (c.params2, patches[1])), 1):
            if uv is None or count is None:
                params[f"surface{k}"] = None
                continue
            uv = np.asarray(uv, dtype=float)
            params[f"surface{k}"] = frozen_array(uv[:, 1:])
            params[f"patch{k}"] = frozen_array(uv[:, 0], np.int64) if count > 1 else None
        out.append(Polygon(frozen_array(pts), bool(c.closed), None, float(bound), params))
    return tuple(out)


def _boxes_meet(a: BSplineSurface, b: BSplineSurface, pad: float) -> bool:
    ba, bb = a.bounding_box(), b.bounding_box()
    return bool(np.all(ba[0] <= bb[1] + pad) and np.all(bb[0] <= ba[1] + pad))


def _surface_curves(
    ctx, s1s, s2s, tol, method, sag: float | None = None
) -> tuple[list[IntersectionCurve], list]:
    if len(s1s) == len(s2s) and all(same_surface(a, b) for a, b in zip(s1s, s2s)):
        # A surface against itself (or an equal copy): it coincides everywhere. The curves
        # along its patch seams and the contacts there are part of that overlap.
        ctx.warn("the surfaces are the same surface: they coincide everywhere, an overlap "
                 "returned neither as curves nor as tangent points")
        return [], []
    curves: list[IntersectionCurve] = []
    touch: list[np.ndarray] = []
    overlap_cells: list[np.ndarray] = []  # 3D samples (centre + corners) of coincident cells
    for ia, a in enumerate(s1s):
        for ib, b in enumerate(s2s):
            if not _boxes_meet(a, b, tol):
                continue
            res = intersect_surfaces(a, b, tol, method=method)
            if sag is not None:
                res = densify(res, a, b, sag, tol)
            curves.extend(_tagged(c, ia, ib) for c in res.curves)
            touch.extend(res.tangent_points)
            for box1, _box2 in res.overlaps:
                u0, u1, v0, v1 = box1
                us = np.array([(u0 + u1) / 2, u0, u1, u0, u1])
                vs = np.array([(v0 + v1) / 2, v0, v0, v1, v1])
                overlap_cells.append(np.asarray(a.evaluate(us, vs), dtype=float))
    if overlap_cells:
        # Coincident regions are an overlap, not curves or contacts: say so once, and drop
        # the contact points that lie in them (patch borders inside an overlap touch).
        ctx.warn(
            f"the surfaces coincide over {len(overlap_cells)} cells: an overlap, which is "
            "returned neither as curves nor as tangent points (contact points found next to "
            "coincident regions may belong to the overlap)"
        )
        if touch:
            cells = np.stack(overlap_cells)  # (k, 5, 3)
            centre = cells[:, 0]
            radius = np.linalg.norm(cells[:, 1:] - centre[:, None], axis=2).max(1)
            pts = np.asarray(touch, dtype=float)
            d = np.linalg.norm(pts[:, None, :] - centre[None], axis=2)
            keep = ~(d <= 1.5 * radius[None] + tol).any(1)
            touch = [t for t, k in zip(touch, keep) if k]
    # Curves of neighbouring patches meet on the shared borders: join them.
    joined, _ = join_polylines(curves, 10 * tol)
    return joined, touch


def _section_curves(
    surfs, pl: Plane, tol, sag: float | None = None
) -> tuple[list[IntersectionCurve], list]:
    curves: list[IntersectionCurve] = []
    touch: list[np.ndarray] = []
    for k, s in enumerate(surfs):
        res = intersect_surface_plane(s, pl.origin, pl.normal, tol)
        if sag is not None:
            res = densify(res, s, None, sag, tol, plane=(pl.origin, pl.normal))
        curves.extend(_tagged(c, k, None) for c in res.curves)
        touch.extend(res.tangent_points)
    # join_polylines needs params2; sections have none, so give them a placeholder.
    staged = [IntersectionCurve(c.points, c.params1, c.params1, c.closed) for c in curves]
    joined, _ = join_polylines(staged, 10 * tol)
    joined = [IntersectionCurve(c.points, c.params1, None, c.closed) for c in joined]
    return joined, touch


@builtin("intersect")
def intersect(
    ctx: Ctx,
    a: Any,
    b: Any,
    tol: float = 1e-6,
    method: Method = "subdivision",
    sag: float | None = None,
) -> Any:
    """Intersection of two curves, two surfaces, or a surface and a plane.

    ``sag`` (surfaces) inserts true curve points until every chord of the returned
    polygons is within sag of the curve."""
    tol = check_tolerance(tol)
    ca, cb = _as_curve(a), _as_curve(b)
    if ca is not None and cb is not None:
        res = intersect_curves(ca[0], cb[0], tol + ca[1] + cb[1])
        return {
            "points": res.points,
            "params": res.params,
            "tangential": tuple(bool(x) for x in res.tangential),
            "overlaps": tuple(tuple(tuple(iv) for iv in o) for o in res.overlaps),
            "count": res.count,
        }
    if isinstance(a, Plane) or isinstance(b, Plane):
        surf, pl = (b, a) if isinstance(a, Plane) else (a, b)
        return section(ctx, surf, pl, tol, sag=sag)
    # a surface against itself is fitted once (the patches then coincide pair by pair)
    sa = _as_surfaces(ctx, a, tol)
    sb = sa if b is a else _as_surfaces(ctx, b, tol)
    if sa is None or sb is None:
        bad = a if sa is None else b
        raise ctx.error(
            f"cannot intersect {type(bad).__name__}: give two curves, two surfaces, or a "
            "surface and a plane",
            hint="for solids use interferes(a, b) or min_distance(a, b)",
        )
    curves, _ = _surface_curves(ctx, sa[0], sb[0], tol, method, sag)
    return _polygons(curves, tol + sa[1] + sb[1], None, (len(sa[0]), len(sb[0])))


@builtin("section")
def section(
    ctx: Ctx,
    surface: Any,
    plane: Plane,
    tol: float = 1e-6,
    frame: Literal["world", "plane"] = "world",
    sag: float | None = None,
) -> tuple:
    """Section curves of a surface by a plane (11.8), as polygons.

    frame="plane" returns 2D polygons in the plane's axes (x, y for horizontal planes);
    ``sag`` inserts true curve points until every chord is within sag of the curve.
    """
    tol = check_tolerance(tol)
    surfs = _as_surfaces(ctx, surface, tol)
    if surfs is None:
        raise ctx.error(f"section() needs a surface, got {type(surface).__name__}", arg="surface")
    curves, _ = _section_curves(surfs[0], plane, tol, sag)
    return _polygons(
        curves, tol + surfs[1], plane if frame == "plane" else None, (len(surfs[0]), None)
    )


@builtin("tangent_points")
def tangent_points(ctx: Ctx, a: Any, b: Any, tol: float = 1e-6) -> tuple:
    """Isolated points where two surfaces (or a surface and a plane) touch."""
    tol = check_tolerance(tol)
    if isinstance(a, Plane) or isinstance(b, Plane):
        surf, pl = (b, a) if isinstance(a, Plane) else (a, b)
        surfs = _as_surfaces(ctx, surf, tol)
        if surfs is None:
            raise ctx.error(f"tangent_points() needs surfaces, got {type(surf).__name__}")
        _, touch = _section_curves(surfs[0], pl, tol)
    else:
        sa = _as_surfaces(ctx, a, tol)
        sb = sa if b is a else _as_surfaces(ctx, b, tol)
        if sa is None or sb is None:
            raise ctx.error("tangent_points() needs two surfaces or a surface and a plane")
        _, touch = _surface_curves(ctx, sa[0], sb[0], tol, "subdivision")
    return tuple(tuple(float(x) for x in p) for p in touch)


@builtin("interferes")
def interferes(ctx: Ctx, a: Any, b: Any, min_volume: float = 0.0, tol: float = 1e-6) -> bool:
    """True when two solids overlap (boolean volume > min_volume), or two curves or
    surfaces intersect."""
    if isinstance(a, Solid) and isinstance(b, Solid):
        return queries.interferes(a, b, min_volume)
    if a is b and (isinstance(a, (Surface, BSplineSurface)) or _as_curve(a) is not None):
        return True  # a curve or surface meets itself everywhere (an overlap, no curves)
    res = intersect(ctx, a, b, tol)
    if isinstance(res, dict):
        return res["count"] > 0 or len(res["overlaps"]) > 0
    return len(res) > 0


@builtin("min_distance")
def min_distance(ctx: Ctx, a: Solid, b: Solid) -> float:
    """Smallest distance between two solids (0 when they touch or overlap)."""
    return queries.min_distance(a, b)
