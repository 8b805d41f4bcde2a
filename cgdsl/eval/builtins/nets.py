"""Language builtins of the nets / affine-frame area (seed 18.3-18.5).

Script functions::

    net(points, closed_i=false, closed_j=false)        -> a rectangular control net
    cut_net(net, method="affine-frame", lam=1/4, mu=1/4, sigma=1/4, tau=1/4,
            levels=3, levels_i=undef, check=true, tol=undef, anchor="first",
            limit=false)                               -> a Surface (the refined net)
    refine_net(net, ...same...)                        -> the refined net itself
    net_mesh(net)                                      -> the net as a quad cage
    net_limit_points(net, lam, mu, sigma, tau)         -> exact cell limit points (18.4.7)
    net_limit_normals(net, lam, mu, sigma, tau)        -> their unit normals (Thm 18.4.4)
    affine_frame(cage, mu=1/4, lam=undef, levels=3, tol=undef) -> a Surface (18.5, any topology)
    affine_frame_limits(cage, mu=1/4, lam=undef)       -> exact face limit points (Thm 18.5.1)
    net_planarity(net)                                 -> largest relative non-planarity of a cell
    planar_quad_net(first_row, first_column, alpha=1, beta=1) -> a net of flat quads
    net_bspline(net)                -> exact limit of Chaikin cross cutting (biquadratic B-spline)

``points`` is a list of rows (index i) of 2D or 3D points (index j). Methods:
"one-way", "cross", "parallel-line", "affine-frame". Directions of the ratios at vertex
(i, j): ``lam`` towards (i, j-1), ``mu`` towards (i, j+1), ``tau`` towards (i-1, j),
``sigma`` towards (i+1, j). A ratio is a number, a list with one number per level, a
grid (list of rows) of numbers for the net's vertices (fine points inherit them), or a
function ``(k, i, j) -> number`` of the level and the vertex (called once per vertex and
level: keep it for moderate nets). For "parallel-line" only numbers (or one per level):
they are the ratios of the first row/column, the others are propagated so planar cells
stay planar. For ``affine_frame`` a ratio is a number or one number per face corner
(in the cage's face order).

Members of a net: ``rows``, ``columns``, ``dim``, ``closed_i``, ``closed_j``, ``grid``
(the points as rows), ``mesh`` (the quad cage).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.eval import surfaces as registry_surfaces
from cgdsl.eval.guards import finite_extent
from cgdsl.eval.registry import Ctx, Function, builtin, member
from cgdsl.eval.values import is_number, show
from cgdsl.kernel.subdivision.affine_frame import face_limit_points
from cgdsl.kernel.subdivision.nets import (
    NET_METHODS,
    RectNet,
    cell_planarity,
    cut_net,
    make_net,
    net_signed_volume,
    net_topology,
    planar_quad_net,
)
from cgdsl.kernel.subdivision.nets_theory import (
    chaikin_net_bspline,
    net_error_bound,
    net_limit_normals,
    net_limit_points,
)
from cgdsl.model import ControlMesh, Surface, frozen_array

#: Refuse control nets with more points than this (they are inputs, not outputs).
MAX_NET_INPUT_POINTS = 1_000_000


def _grid(ctx: Ctx, value: Any, name: str) -> np.ndarray:
    """A list of rows of points as an (N, M, d) array, errors at the argument."""
    if isinstance(value, RectNet):
        return np.asarray(value.points)
    grid = _grid_points(ctx, value, name)
    finite_extent(grid, ctx.arg_spans.get(name, ctx.span), f"{ctx.name}(): `{name}`")
    return grid


def _grid_points(ctx: Ctx, value: Any, name: str) -> np.ndarray:
    if not isinstance(value, tuple) or len(value) < 2:
        raise ctx.error(f"`{name}` must be a list of at least 2 rows of points", arg=name)
    rows = [ctx.points(r, name, dims=(2, 3)) for r in value]
    m, d = rows[0].shape
    for k, r in enumerate(rows):
        if r.shape != (m, d):
            raise ctx.error(
                f"`{name}`: row {k} has {r.shape[0]} points of dimension {r.shape[1]}, row 0 "
                f"has {m} of dimension {d}; a net needs equal rows",
                arg=name,
            )
    if len(rows) * m > MAX_NET_INPUT_POINTS:
        raise ctx.error(f"`{name}`: {len(rows) * m:,} points is over the net budget", arg=name)
    return np.stack(rows)


def _as_net(ctx: Ctx, value: Any, name: str = "net") -> RectNet:
    if isinstance(value, RectNet):
        return value
    return make_net(_grid(ctx, value, name))


def _number_grid(value: tuple) -> np.ndarray | None:
    """A list of rows of numbers as a 2D array, or None if it is not one."""
    if value and all(isinstance(r, tuple) and r and all(is_number(v) for v in r) for r in value):
        lens = {len(r) for r in value}
        if len(lens) == 1:
            return np.array(value, dtype=np.float64)
    return None


def _ratio(ctx: Ctx, value: Any, name: str) -> Any:
    """A script ratio as a kernel ParamSpec (see the module docstring)."""
    if is_number(value):
        return float(value)
    if isinstance(value, Function):

        def call(level: int, I: np.ndarray, J: np.ndarray) -> np.ndarray:
            out = np.empty(I.shape)
            for idx in np.ndindex(I.shape):
                r = ctx.call(value, float(level), float(I[idx]), float(J[idx]))
                if not is_number(r):
                    raise ctx.error(
                        f"`{name}` function must return a number, got {show(r, 60)} for "
                        f"(k, i, j) = ({level}, {int(I[idx])}, {int(J[idx])})",
                        arg=name,
                    )
                out[idx] = float(r)
            return out

        return call
    if isinstance(value, tuple) and value:
        g = _number_grid(value)
        if g is not None:
            return g
        items = []
        for k, v in enumerate(value):
            if is_number(v):
                items.append(float(v))
            elif isinstance(v, tuple) and (g := _number_grid(v)) is not None:
                items.append(g)
            else:
                raise ctx.error(
                    f"`{name}`: level {k} must be a number or a grid of numbers, got {show(v, 60)}",
                    arg=name,
                )
        return items
    raise ctx.error(
        f"`{name}` must be a number, a list (one per level), a grid of numbers or a "
        f"function (k, i, j), got {show(value, 60)}",
        arg=name,
    )


def _scalar_option(spec: Any) -> Any:
    """Plain values for Surface.options (numbers; lists of numbers; else a label)."""
    if isinstance(spec, float):
        return spec
    if isinstance(spec, list) and all(isinstance(v, float) for v in spec):
        return tuple(spec)
    return "per-vertex" if isinstance(spec, (list, np.ndarray)) else "function"


def net_to_mesh(net: RectNet, flip: bool | None = None) -> ControlMesh:
    """A net as a quad ControlMesh (2D nets at z = 0), faces (P_ij, P_i,j+1, P_i+1,j+1,
    P_i+1,j). A net closed in both directions is a closed surface: its faces are turned
    (``flip`` None: decided here) so that the enclosed volume is positive, i.e. the
    normals point outwards, as solids and booleans expect."""
    P = net.flat()
    if P.shape[1] == 2:
        P = np.concatenate([P, np.zeros((len(P), 1))], axis=1)
    if flip is None:
        flip = net.closed_i and net.closed_j and net_signed_volume(net) < 0
    return ControlMesh(vertices=frozen_array(P),
                       topology=net_topology(net.shape, net.closed_i, net.closed_j, flip))


@builtin("net")
def net(ctx: Ctx, points: Any, closed_i: bool = False, closed_j: bool = False) -> RectNet:
    """A rectangular control net from a list of rows of 2D/3D points (periodic
    directions with ``closed_i`` / ``closed_j``)."""
    return make_net(_grid(ctx, points, "points"), closed_i, closed_j)


def _cut(ctx: Ctx, net_: Any, method: str, lam: Any, mu: Any, sigma: Any, tau: Any,
         levels: int, levels_i: int | None, check: bool,
         tol: float | None = None, anchor: str = "first") -> tuple[RectNet, RectNet, dict]:
    if method not in NET_METHODS:
        import difflib

        close = difflib.get_close_matches(method, NET_METHODS, n=1)
        raise ctx.error(
            f"unknown method {method!r} (use one of {', '.join(NET_METHODS)})",
            hint=f"did you mean `{close[0]}`?" if close else None,
            arg="method",
        )
    coarse = _as_net(ctx, net_)
    specs = {k: _ratio(ctx, v, k) for k, v in
             (("lam", lam), ("mu", mu), ("sigma", sigma), ("tau", tau))}
    fine = cut_net(coarse, method, levels=levels, levels_i=levels_i, check=check, tol=tol,
                   anchor=anchor, **specs)
    options = {"method": method, **{k: _scalar_option(v) for k, v in specs.items()}}
    if levels_i is not None:
        options["levels_i"] = levels_i
    if method == "parallel-line":
        options["anchor"] = anchor
    if tol is not None:
        # Levels actually made, and the guaranteed distance of the limit from the net.
        options["levels"] = int(round(np.log2(fine.rows / coarse.rows)))
        options["tol"] = float(tol)
        options["error_bound"] = net_error_bound(fine, *(specs[k] for k in
                                                         ("lam", "mu", "sigma", "tau")))
    options.update(rows=fine.rows, columns=fine.columns)
    return coarse, fine, options


@builtin("cut_net")
def cut_net_builtin(
    ctx: Ctx,
    net: Any,
    method: str = "affine-frame",
    lam: Any = 0.25,
    mu: Any = 0.25,
    sigma: Any = 0.25,
    tau: Any = 0.25,
    levels: int = 3,
    levels_i: int | None = None,
    check: bool = True,
    tol: float | None = None,
    anchor: str = "first",
    limit: bool = False,
) -> Surface:
    """Cut a rectangular net (18.3): the refined net as a Surface (quad mesh) for export,
    booleans and queries. Warns outside the convergence / quasi-G1 regions of 18.4 and,
    for "parallel-line", on non-planar cells. ``tol`` (affine-frame, constant ratios):
    refine until every limit point is guaranteed within tol of a vertex of the result
    (the bound of Theorem 18.4.1's proof; ``options.error_bound`` holds the bound).
    ``anchor`` (parallel-line): "first" (the seed) or "balanced" (see docs/nets.md).
    ``limit`` (constant numeric ratios; affine-frame, cross, one-way): the output vertices
    are the exact limit points (18.4.7) of the last level's cells, so they lie on the limit
    surface (an open net then has one row and column fewer)."""
    coarse, fine, options = _cut(ctx, net, method, lam, mu, sigma, tau, levels, levels_i, check,
                                 tol, anchor)
    levels = options.get("levels", levels)
    if limit:
        prm = [options.get(k) for k in ("lam", "mu", "sigma", "tau")]
        if method == "parallel-line" or not all(isinstance(v, float) for v in prm):
            raise ctx.error(
                "limit=true needs constant numeric ratios and a method with exact limit "
                "points (affine-frame, cross, one-way)",
                arg="limit",
            )
        pts = net_limit_points(fine, *prm)
        fine = make_net(pts, fine.closed_i, fine.closed_j)
        options["limit"] = True
    # Cage and result share one orientation, decided on the refined (closer) surface.
    flip = fine.closed_i and fine.closed_j and net_signed_volume(fine) < 0
    options.update(rows=fine.rows, columns=fine.columns)
    return Surface(cage=net_to_mesh(coarse, flip), scheme=method, levels=levels,
                   options=options, mesh=net_to_mesh(fine, flip), limit=limit)


@builtin("refine_net")
def refine_net(
    ctx: Ctx,
    net: Any,
    method: str = "affine-frame",
    lam: Any = 0.25,
    mu: Any = 0.25,
    sigma: Any = 0.25,
    tau: Any = 0.25,
    levels: int = 1,
    levels_i: int | None = None,
    check: bool = True,
    tol: float | None = None,
    anchor: str = "first",
) -> RectNet:
    """Like ``cut_net`` but returns the refined net (to cut again or evaluate limits)."""
    return _cut(ctx, net, method, lam, mu, sigma, tau, levels, levels_i, check, tol,
                anchor)[1]


@builtin("net_mesh")
def net_mesh(ctx: Ctx, net: Any) -> ControlMesh:
    """The net as a quad cage (for the subdivision schemes, export, booleans)."""
    return net_to_mesh(_as_net(ctx, net))


@member(RectNet, "mesh", property=True)
def _net_mesh_member(ctx: Ctx, net: RectNet) -> ControlMesh:
    return net_to_mesh(net)


@builtin("net_limit_points")
def net_limit_points_builtin(ctx: Ctx, net: Any, lam: float = 0.25, mu: float = 0.25,
                             sigma: float = 0.25, tau: float = 0.25) -> Any:
    """Exact limit point of every cell for constant ratios (18.4.7): rows of points."""
    return net_limit_points(_as_net(ctx, net), lam, mu, sigma, tau)


@builtin("net_limit_normals")
def net_limit_normals_builtin(ctx: Ctx, net: Any, lam: float = 0.25, mu: float = 0.25,
                              sigma: float = 0.25, tau: float = 0.25) -> Any:
    """Unit normal of the limit surface at each cell's limit point (Theorem 18.4.4)."""
    return net_limit_normals(_as_net(ctx, net), lam, mu, sigma, tau)


def _corner_ratio(ctx: Ctx, value: Any, name: str) -> Any:
    if value is None or is_number(value):
        return None if value is None else float(value)
    if isinstance(value, tuple) and all(is_number(v) for v in value):
        return np.array(value, dtype=np.float64)
    raise ctx.error(f"`{name}` must be a number or one number per face corner", arg=name)


@builtin("affine_frame")
def affine_frame_builtin(ctx: Ctx, cage: ControlMesh, mu: Any = 0.25, lam: Any = None,
                         levels: int = 3, tol: float | None = None) -> Surface:
    """Affine-frame cutting on a cage of any topology (18.5): NFF/NEF/NVF faces, ratios
    per corner; warns outside the quasi-G1 bound of Theorem 18.5.2. ``tol`` refines on
    (levels is then the minimum) until a bound on every vertex's distance to the limit
    surface, from the face limits of Theorem 18.5.1, is <= tol."""
    mu_v = _corner_ratio(ctx, mu, "mu")
    lam_v = _corner_ratio(ctx, lam, "lam")
    if isinstance(mu_v, np.ndarray) or isinstance(lam_v, np.ndarray):
        fp = dict(cage.face_params or {})
        fp["mu"] = mu_v if mu_v is not None else np.full(cage.topology.n_corners, 0.25)
        if lam_v is not None:
            fp["lam"] = lam_v
        cage = ControlMesh(
            vertices=cage.vertices, topology=cage.topology, weights=cage.weights,
            crease_edges=cage.crease_edges, crease_sharpness=cage.crease_sharpness,
            corner_vertices=cage.corner_vertices, corner_sharpness=cage.corner_sharpness,
            knot_intervals=cage.knot_intervals, face_params=fp,
        )
        return registry_surfaces.subdivide(cage, "affine-frame", levels, tol=tol)
    return registry_surfaces.subdivide(cage, "affine-frame", levels, mu=mu_v, lam=lam_v,
                                       tol=tol)


@builtin("affine_frame_limits")
def affine_frame_limits(ctx: Ctx, cage: ControlMesh, mu: Any = 0.25, lam: Any = None) -> Any:
    """Exact limit point of every face without a boundary edge (Theorem 18.5.1: the
    centroid for one ratio; per-corner ratios: the face matrix's fixed vector). Faces
    with a boundary edge are left out."""
    mu_v = _corner_ratio(ctx, mu, "mu")
    lam_v = _corner_ratio(ctx, lam, "lam")
    pts = face_limit_points(cage.topology, np.asarray(cage.vertices), mu_v, lam_v)
    return pts[np.isfinite(pts).all(axis=1)]


@builtin("net_planarity")
def net_planarity(ctx: Ctx, net: Any) -> float:
    """The largest relative non-planarity of a net's cells (distance of a cell's fourth
    point from the plane of the other three over the cell size; 0 for flat cells).

    ``net`` is a net, a list of rows of points, or a Surface made by ``cut_net``.
    """
    if isinstance(net, Surface):
        rows, cols = net.options.get("rows"), net.options.get("columns")
        if net.scheme not in NET_METHODS or rows is None or cols is None:
            raise ctx.error("`net` must be a net or a surface made by cut_net", arg="net")
        grid = np.asarray(net.mesh.vertices).reshape(int(rows), int(cols), 3)
        coarse = make_net(grid)
    else:
        coarse = _as_net(ctx, net)
    pl = cell_planarity(coarse.points, coarse.closed_i, coarse.closed_j)
    return float(pl.max()) if pl.size else 0.0


def _cell_values(ctx: Ctx, value: Any, name: str, shape: tuple[int, int]) -> np.ndarray:
    """A number, a grid of numbers or a function (i, j) -> number for every cell."""
    if is_number(value):
        return np.full(shape, float(value))
    if isinstance(value, Function):
        out = np.empty(shape)
        for i, j in np.ndindex(shape):
            r = ctx.call(value, float(i), float(j))
            if not is_number(r):
                raise ctx.error(
                    f"`{name}` must return a number, got {show(r, 60)} at cell ({i}, {j})",
                    arg=name)
            out[i, j] = float(r)
        return out
    g = _number_grid(value) if isinstance(value, tuple) else None
    if g is None or g.shape != shape:
        raise ctx.error(
            f"`{name}` must be a number, a function (i, j) or a {shape[0]} x {shape[1]} grid "
            "of numbers (one per cell)",
            arg=name,
        )
    return g


@builtin("planar_quad_net")
def planar_quad_net_builtin(ctx: Ctx, first_row: Any, first_column: Any, alpha: Any = 1.0,
                            beta: Any = 1.0) -> RectNet:
    """A net of flat quads: the first row and column are free, and each further point is
    P[i+1][j+1] = P[i][j] + alpha (P[i][j+1] - P[i][j]) + beta (P[i+1][j] - P[i][j]),
    in the plane of the cell's other three corners. ``alpha``, ``beta``: numbers, a grid
    with one number per cell, or functions (i, j) -> number."""
    row = ctx.points(first_row, "first_row", dims=3)
    col = ctx.points(first_column, "first_column", dims=3)
    if len(row) * len(col) > MAX_NET_INPUT_POINTS:
        raise ctx.error("the net is over the net budget", arg="first_row")
    shape = (max(len(col) - 1, 1), max(len(row) - 1, 1))
    return planar_quad_net(row, col, _cell_values(ctx, alpha, "alpha", shape),
                           _cell_values(ctx, beta, "beta", shape))


@builtin("net_bspline")
def net_bspline(ctx: Ctx, net: Any) -> Any:
    """The exact limit of cross (or one-way) cutting with Chaikin ratios (all 1/4): a
    uniform biquadratic B-spline surface (domain [2, n + 2] per direction); open
    boundaries follow the rule P[-1] = P[0]."""
    return chaikin_net_bspline(_as_net(ctx, net))
