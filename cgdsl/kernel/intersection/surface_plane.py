"""Sections of B-spline surfaces by planes (seed 11.8).

The signed distance to the plane is a B-spline function with the surface's knots (a
linear combination of the homogeneous control points), so the section is the zero set of
a scalar B-spline: its Bezier pieces are subdivided to flatness, the zero crossings linked
by the integer representation of 11.7, and every point refined onto the surface and the
plane. Critical points (tangent contacts) are found by Newton steps on the gradient.

Pure numpy; imports only :mod:`cgdsl.errors`, :mod:`cgdsl.kernel.bspline` and the
intersection modules it builds on.
"""

from __future__ import annotations

import warnings

import numpy as np

from cgdsl.errors import BudgetError, CgdslWarning, GeometryError
from cgdsl.kernel.bspline.splines import (
    BSplineSurface,
    eval_bezier_patches,
)
from cgdsl.kernel.intersection.curve_curve import (
    MAX_PAIRS,
    IntersectionCurve,
    SurfaceIntersection,
    check_size,
    check_tolerance,
)
from cgdsl.kernel.intersection.patch_pairs import (
    PatchStack,
    bounding_diagonal,
    leaf_flatness,
    newton_solve,
    read_only_as,
    surface_stack,
    unique_rows,
)
from cgdsl.kernel.intersection.surface_surface import (
    build_curves,
    cluster_points,
    join_dangling,
    link_chains,
    on_border,
)

__all__ = [
    "intersect_surface_plane",
]


def _plane_frame(origin, normal) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(origin, dtype=float).reshape(-1)
    n = np.asarray(normal, dtype=float).reshape(-1)
    if (
        o.shape != (3,)
        or n.shape != (3,)
        or not (np.all(np.isfinite(o)) and np.all(np.isfinite(n)))
    ):
        raise GeometryError(f"plane needs a finite 3D origin and normal, got {o} and {n}")
    ln = np.linalg.norm(n)
    if ln == 0:
        raise GeometryError("plane normal must not be the zero vector")
    return o, n / ln


def intersect_surface_plane(
    surface: BSplineSurface,
    origin,
    normal,
    tol: float = 1e-6,
    flatness: float | None = None,
) -> SurfaceIntersection:
    """Section of a B-spline surface by the plane through ``origin`` with ``normal`` (11.8).

    Algorithm 11.8.1: the plane becomes z = 0 (signed distances of the control points);
    the box test becomes "control values of both signs"; only the surface is subdivided.
    At the leaves the zero line is found on the cell edges from the signed distances of
    the grid points (one value per grid point, shared by the cells around it, so adjacent
    cells always agree), keyed by the integer representation of 11.7; every point is then
    moved onto the true section by Newton steps on n . (S(u, v) - origin) = 0.

    Returns:
        A :class:`SurfaceIntersection` whose curves have params2 None.
    """
    tol = check_tolerance(tol)
    o, n = _plane_frame(origin, normal)
    if not isinstance(surface, BSplineSurface):
        raise GeometryError("intersect_surface_plane needs a BSplineSurface")
    diag = bounding_diagonal(surface)
    check_size(tol, diag)
    eps = leaf_flatness(tol, diag, flatness)
    st = surface_stack(surface, eps)
    stats: dict[str, int] = {"depth1": st.depth}
    pad = tol
    for level in range(st.depth + 1):
        z = (st.cartesian() - o) @ n
        zf = z.reshape(len(z), -1)
        keep = (zf.min(1) <= pad) & (zf.max(1) >= -pad)
        st = PatchStack(st.ctrl[keep], st.box[keep], st.cell[keep], st.size, st.depth, st.grid)
        stats["patches_tested"] = stats.get("patches_tested", 0) + int(keep.size)
        if level == st.depth or len(st.ctrl) == 0:
            break
        if len(st.ctrl) * 4 > MAX_PAIRS:
            raise BudgetError(
                f"section needs more than {MAX_PAIRS} patches: the surface lies in the plane "
                "over a large region; use a larger tol"
            )
        st = st.split(np.arange(len(st.ctrl)))
    empty3, empty2 = np.zeros((0, 3)), np.zeros((0, 2))
    if len(st.ctrl) == 0:
        return SurfaceIntersection((), read_only_as(empty3), read_only_as(empty2), None, (),
                                   "subdivision", stats)
    # Leaves lying in the plane (every control point within tol): an overlap, not curves.
    in_plane = np.abs((st.cartesian() - o) @ n).reshape(len(st.ctrl), -1).max(1) <= tol
    overlaps = tuple((tuple(float(x) for x in b), None) for b in st.box[in_plane])
    stats["overlap_cells"] = int(in_plane.sum())
    st = PatchStack(
        st.ctrl[~in_plane], st.box[~in_plane], st.cell[~in_plane], st.size, st.depth, st.grid
    )
    if len(st.ctrl) == 0:
        return SurfaceIntersection(
            (), read_only_as(empty3), read_only_as(empty2), None, overlaps, "subdivision", stats
        )
    cart = st.cartesian()
    corners = np.stack([cart[:, 0, 0], cart[:, -1, 0], cart[:, -1, -1], cart[:, 0, -1]], 1)
    ci, cj = st.cell[:, 0], st.cell[:, 1]
    vkeys = np.stack(
        [
            np.stack([ci, cj], 1),
            np.stack([ci + 1, cj], 1),
            np.stack([ci + 1, cj + 1], 1),
            np.stack([ci, cj + 1], 1),
        ],
        1,
    )
    # One signed distance per grid point (first occurrence wins): neighbours agree exactly.
    uniq, first, inv = unique_rows(vkeys.reshape(-1, 2), return_index=True)
    zc = ((corners.reshape(-1, 3) - o) @ n)[first][inv.ravel()].reshape(-1, 4)
    box = st.box
    uvc = np.stack([box[:, [0, 2]], box[:, [1, 2]], box[:, [1, 3]], box[:, [0, 3]]], 1)
    sign = zc >= 0  # zero counts as positive: a consistent symbolic perturbation
    # Edge e joins corner e and e+1 (0: v = v0, 1: u = u1, 2: v = v1, 3: u = u0).
    a_idx, b_idx = np.arange(4), (np.arange(4) + 1) % 4
    cross = sign[:, a_idx] != sign[:, b_idx]
    za, zb = zc[:, a_idx], zc[:, b_idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(cross, za / (za - zb), 0.0)
    euv = uvc[:, a_idx] + lam[..., None] * (uvc[:, b_idx] - uvc[:, a_idx])
    ekey = np.stack(
        [
            np.stack([2 * ci + 1, 2 * cj], 1),
            np.stack([2 * ci + 2, 2 * cj + 1], 1),
            np.stack([2 * ci + 1, 2 * cj + 2], 1),
            np.stack([2 * ci, 2 * cj + 1], 1),
        ],
        1,
    )
    ncross = cross.sum(1)
    segs_a, segs_b = [], []
    two = np.flatnonzero(ncross == 2)
    if two.size:
        e_sorted = np.argsort(~cross[two], axis=1, kind="stable")[:, :2]
        segs_a.append(np.stack([two, e_sorted[:, 0]], 1))
        segs_b.append(np.stack([two, e_sorted[:, 1]], 1))
    four = np.flatnonzero(ncross == 4)
    if four.size:  # saddle: pair the crossings by the sign at the cell centre
        mid = eval_bezier_patches(st.ctrl[four], np.full(four.size, 0.5), np.full(four.size, 0.5))
        zmid = (mid[:, :3] / mid[:, 3:] - o) @ n
        same = (zmid >= 0) == sign[four, 0]
        first_pair = np.where(same[:, None], [[0, 1]], [[3, 0]])
        second_pair = np.where(same[:, None], [[2, 3]], [[1, 2]])
        for pr in (first_pair, second_pair):
            segs_a.append(np.stack([four, pr[:, 0]], 1))
            segs_b.append(np.stack([four, pr[:, 1]], 1))
    if not segs_a:
        curves: list[IntersectionCurve] = []
        pos = uv = None
        tangent_idx: list[int] = []
    else:
        sa, sb = np.concatenate(segs_a), np.concatenate(segs_b)
        keys = np.stack([ekey[sa[:, 0], sa[:, 1]], ekey[sb[:, 0], sb[:, 1]]], 1)
        chains, closed, uniq_nodes, _ = link_chains(keys)
        _, node = unique_rows(keys.reshape(-1, 2))
        start_uv = np.zeros((len(uniq_nodes), 2))
        start_uv[node] = np.stack([euv[sa[:, 0], sa[:, 1]], euv[sb[:, 0], sb[:, 1]]], 1).reshape(
            -1, 2
        )
        border = on_border(uniq_nodes, st.grid, None)[:, :2]
        uv, pos, resid = refine_onto_plane(surface, start_uv, ~border, o, n)
        ok = resid <= tol
        stats["nodes"], stats["nodes_rejected"] = len(uniq_nodes), int((~ok).sum())
        if (~ok).any():
            warnings.warn(
                f"section: {int((~ok).sum())} points did not converge to within tol = {tol}",
                CgdslWarning,
                stacklevel=2,
            )
        valid_chains = [c[ok[c]] for c in chains]
        chains = [c for c in valid_chains if len(c)]
        closed = [cl for c, cl in zip(valid_chains, closed) if len(c)]

        def border_end(k: int) -> bool:
            return bool(border[k].any())

        chains, closed, seams = join_dangling(chains, closed, pos, border_end, 10 * tol, True)
        stats["seam_joins"] = seams
        curves, tangent_idx = build_curves(chains, closed, pos, uv, None, ok, 10 * tol, 4 * tol)
    # Tangential contact: a critical point of the height n.(S - o) with |height| <= tol.
    crossed = ncross > 0
    cand = np.flatnonzero(~crossed)
    tp, tuv = np.zeros((0, 3)), np.zeros((0, 2))
    if cand.size:
        c_uv = np.stack([(box[cand, 0] + box[cand, 1]) / 2, (box[cand, 2] + box[cand, 3]) / 2], 1)
        t_uv, t_p, t_h, t_g = _plane_critical(surface, c_uv, o, n)
        hit = (np.abs(t_h) <= tol) & (t_g <= 1e-6 * max(diag, 1.0))
        tp, tuv = t_p[hit], t_uv[hit]
    if tangent_idx:
        tp, tuv = np.vstack([tp, pos[tangent_idx]]), np.vstack([tuv, uv[tangent_idx]])
    reps = cluster_points(tp, max(10 * tol, 1e-3 * eps))
    stats["curves"] = len(curves)
    return SurfaceIntersection(
        tuple(curves),
        read_only_as(tp[reps].reshape(-1, 3)),
        read_only_as(tuv[reps].reshape(-1, 2)),
        None,
        overlaps,
        "subdivision",
        stats,
    )


def refine_onto_plane(surface, uv, free, o, n, iters: int = 12):
    """Newton steps on n . (S(u, v) - o) = 0 (the free parameters only).

    Points drop out once their height is at the rounding floor (most need 3-4 of the 12
    steps); their points are those of that evaluation (uv no longer moves).
    """
    (a, b), (c, d) = surface.domain
    lo, hi = np.array([a, c]), np.array([b, d])
    uv = uv.astype(float)
    p = np.zeros((len(uv), 3))
    floor = 1e-13 * (1.0 + bounding_diagonal(surface) + float(np.abs(o).max()))
    active = np.arange(len(uv))
    for _ in range(iters):
        if active.size == 0:
            break
        ua = uv[active]
        g = surface.derivatives(ua[:, 0], ua[:, 1], 1)
        h = (g[(0, 0)] - o) @ n
        done = np.abs(h) <= floor
        if done.any():
            p[active[done]] = g[(0, 0)][done]
            go = ~done
            active, ua, h = active[go], ua[go], h[go]
            g = {k: x[go] for k, x in g.items()}
            if active.size == 0:
                break
        jac = np.stack([g[(1, 0)] @ n, g[(0, 1)] @ n], 1)[:, None, :]
        step = newton_solve(jac, h[:, None], free[active])
        uv[active] = np.clip(ua + step, lo, hi)
    if active.size:
        ua = uv[active]
        p[active] = surface.evaluate(ua[:, 0], ua[:, 1]).reshape(-1, 3)
    return uv, p, np.abs((p - o) @ n)


def _plane_critical(surface, uv, o, n, iters: int = 30):
    """Newton on grad of h = n.(S - o): critical points (touching points of the plane)."""
    (a, b), (c, d) = surface.domain
    lo, hi = np.array([a, c]), np.array([b, d])
    uv = uv.astype(float)
    # Starts drop out once they stop moving (a step below 1e-14 of the domain: converged,
    # clipped against the border, or a singular Hessian).
    still = 1e-14 * float(np.max(hi - lo))
    active = np.arange(len(uv))
    for _ in range(iters):
        if active.size == 0:
            break
        ua = uv[active]
        g = surface.derivatives(ua[:, 0], ua[:, 1], 2)
        grad = np.stack([g[(1, 0)] @ n, g[(0, 1)] @ n], 1)
        hess = np.stack(
            [
                np.stack([g[(2, 0)] @ n, g[(1, 1)] @ n], 1),
                np.stack([g[(1, 1)] @ n, g[(0, 2)] @ n], 1),
            ],
            1,
        )
        det = np.linalg.det(hess)
        safe = np.abs(det) > 1e-300
        step = np.zeros_like(ua)
        step[safe] = -np.linalg.solve(hess[safe], grad[safe][..., None])[..., 0]
        new = np.clip(ua + step, lo, hi)
        uv[active] = new
        active = active[np.abs(new - ua).max(1) > still]
    g = surface.derivatives(uv[:, 0], uv[:, 1], 1)
    grad = np.linalg.norm(np.stack([g[(1, 0)] @ n, g[(0, 1)] @ n], 1), axis=1)
    return uv, g[(0, 0)], (g[(0, 0)] - o) @ n, grad
