"""Marching intersection of B-spline surfaces: moving affine frame tracer (11.11) with the
loop detection of 11.12, and the sphere transform used to converge point pairs.

Strategy ("affine-frame"):

1. Loop detection (Theorem 11.12.1). Pairs of Bezier patches whose boxes meet are
   quartered until, for every remaining pair, the normal cones of the two patches (and
   the mirrored cone) share no direction; such a pair has no closed intersection loop, so
   each piece of intersection inside it reaches the pair's boundary ("closed to open").
   Pairs still undecided at the depth limit are kept and reported in the stats.
2. Seeds: every intersection curve inside a loop-free pair crosses a boundary curve of
   one of its two patches. Those boundary curves are iso-parameter lines, so the seeds
   are found by subdividing each boundary curve against the partner patch (chords
   against the two triangles of each leaf cell) and refining with Newton steps in which
   the boundary parameter is held fixed.
3. Tracing (algorithm 11.11.1): from each seed, step along T = n1 x n2 by delta (Step 2),
   map the predicted point back to parameters of both surfaces through their tangent
   frames (11.11.6)-(11.11.8) (Step 3), and converge the point pair with the sphere
   transform (11.11.2)-(11.11.9) (Step 1) until |P1 - P2| < tol. The step adapts to the
   turning of T. A trace stops at a surface border (the last point is put on the border
   with that parameter held) or when it returns to its start (a closed curve). Seeds that
   lie on an already traced curve are skipped.

Pure numpy; no lark, trimesh, OCP, no I/O.
"""

from __future__ import annotations

import numpy as np

from cgdsl.errors import BudgetError
from cgdsl.kernel.bspline.splines import (
    BSplineSurface,
    cones_may_share_direction,
    control_boxes,
    patch_normal_cones,
)
from cgdsl.kernel.intersection.curve_curve import (
    MAX_PAIRS,
    IntersectionCurve,
    SurfaceIntersection,
    check_tolerance,
)
from cgdsl.kernel.intersection.patch_pairs import (
    PatchStack,
    bounding_diagonal,
    boxes_overlap,
    clip_to_domain,
    leaf_flatness,
    refine_pairs,
    surface_stack,
)
from cgdsl.kernel.intersection.surface_surface import intersect_surfaces_subdivision

__all__ = [
    "sphere_transform",
    "loop_free_pairs",
    "intersect_surfaces_marching",
]

# Depth limit of the loop-detection subdivision (4^6 sub-patches per Bezier piece).
MAX_LOOP_DEPTH = 6
# Largest turn of the tangent per step (radians) before the step is halved.
MAX_TURN = 0.15
MAX_STEPS = 100_000


def _frames(s: BSplineSurface, uv: np.ndarray):
    d = s.derivatives(uv[:, 0], uv[:, 1], 1)
    return d[(0, 0)], d[(1, 0)], d[(0, 1)]


def _to_params(x: np.ndarray, p: np.ndarray, ru: np.ndarray, rv: np.ndarray) -> np.ndarray:
    """(11.11.7)/(11.11.8): x - p = ru du + rv dv in the tangent frame (mixed products)."""
    n = np.cross(ru, rv)
    nn = np.einsum("kd,kd->k", n, n)
    rel = x - p
    du = np.einsum("kd,kd->k", rel, np.cross(rv, n)) / nn
    dv = -np.einsum("kd,kd->k", rel, np.cross(ru, n)) / nn
    return np.stack([du, dv], 1)


def sphere_transform(
    s1: BSplineSurface,
    s2: BSplineSurface,
    uv1: np.ndarray,
    uv2: np.ndarray,
    tol: float,
    iters: int = 30,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Iterate the sphere transform (11.11.2)-(11.11.9) on point pairs (batched).

    For P_i = r_i(u_i, v_i) with normals n_i and T = n1 x n2:
    d1 = n2.(P1 - P2) / (n1, n2, T), d2 = n1.(P1 - P2) / (n1, n2, T) (as printed, checked),
    Q_i = P_i + d_i (n_i x T) are the feet on the line of the two tangent planes,
    Q = (Q1 + Q2) / 2, and the new pair is r_i(u_i + du_i, v_i + dv_i) with du_i, dv_i
    from (11.11.7)/(11.11.8).

    Returns:
        uv1, uv2, the distances |P1 - P2| (K,), and the number of iterations used (K,).
    """
    uv1, uv2 = uv1.astype(float).copy(), uv2.astype(float).copy()
    used = np.zeros(len(uv1), dtype=np.int64)
    active = np.ones(len(uv1), bool)
    dist = np.full(len(uv1), np.inf)
    for _ in range(iters):
        if not active.any():
            break
        k = np.flatnonzero(active)
        p1, u1, v1 = _frames(s1, uv1[k])
        p2, u2, v2 = _frames(s2, uv2[k])
        dist[k] = np.linalg.norm(p1 - p2, axis=1)
        done = dist[k] < tol
        active[k[done]] = False
        k, keep = k[~done], ~done
        if k.size == 0:
            break
        p1, u1, v1, p2, u2, v2 = p1[keep], u1[keep], v1[keep], p2[keep], u2[keep], v2[keep]
        n1, n2 = np.cross(u1, v1), np.cross(u2, v2)
        t = np.cross(n1, n2)
        triple = np.einsum("kd,kd->k", np.cross(n1, n2), t)
        ok = np.abs(triple) > 1e-300
        with np.errstate(divide="ignore", invalid="ignore"):
            d1 = np.einsum("kd,kd->k", n2, p1 - p2) / triple
            d2 = np.einsum("kd,kd->k", n1, p1 - p2) / triple
        q1 = p1 + d1[:, None] * np.cross(n1, t)
        q2 = p2 + d2[:, None] * np.cross(n2, t)
        q = 0.5 * (q1 + q2)
        step1 = _to_params(q, p1, u1, v1)
        step2 = _to_params(q, p2, u2, v2)
        good = ok & np.all(np.isfinite(step1), 1) & np.all(np.isfinite(step2), 1)
        uv1[k[good]] = clip_to_domain(s1, uv1[k[good]] + step1[good])
        uv2[k[good]] = clip_to_domain(s2, uv2[k[good]] + step2[good])
        active[k[~good]] = False  # parallel normals: the transform is undefined here
        used[k] += 1
    p1 = s1.evaluate(uv1[:, 0], uv1[:, 1]).reshape(-1, 3)
    p2 = s2.evaluate(uv2[:, 0], uv2[:, 1]).reshape(-1, 3)
    return uv1, uv2, np.linalg.norm(p1 - p2, axis=1), used


# ---------------------------------------------------------------- loop detection (11.12)


def _stack(surface: BSplineSurface, depth: int) -> PatchStack:
    st = surface_stack(surface, 1.0)  # depth is set below, only the pieces are needed
    size = 2**depth
    ku = st.grid[0] // st.size if st.size else 1
    kv = st.grid[1] // st.size if st.size else 1
    cell = (st.cell // st.size) * size
    return PatchStack(st.ctrl, st.box, cell, size, depth, (ku * size, kv * size))


def loop_free_pairs(
    s1: BSplineSurface, s2: BSplineSurface, pad: float, max_depth: int = MAX_LOOP_DEPTH
) -> tuple[PatchStack, PatchStack, np.ndarray, int]:
    """Sub-patch pairs with disjoint normal cones (Theorem 11.12.1), box-pruned.

    Returns:
        The two patch stacks, the (K, 2) pairs, and a (K,) mask of the pairs still
        undecided at ``max_depth`` (their cones still meet: a loop may hide there, or
        the surfaces touch or coincide).
    """
    st1, st2 = _stack(s1, max_depth), _stack(s2, max_depth)
    pairs = np.stack(
        np.meshgrid(np.arange(len(st1.ctrl)), np.arange(len(st2.ctrl)), indexing="ij"), -1
    ).reshape(-1, 2)
    done_1, done_2, done_pairs = [], [], []
    for level in range(max_depth + 1):
        b1, b2 = control_boxes(st1.ctrl), control_boxes(st2.ctrl)
        pairs = pairs[boxes_overlap(b1[pairs[:, 0]], b2[pairs[:, 1]], pad)]
        if pairs.size == 0:
            break
        a1, h1 = patch_normal_cones(st1.ctrl)
        a2, h2 = patch_normal_cones(st2.ctrl)
        may = cones_may_share_direction(
            a1[pairs[:, 0]], h1[pairs[:, 0]], a2[pairs[:, 1]], h2[pairs[:, 1]]
        )
        last = level == max_depth
        free = pairs if last else pairs[~may]
        if free.size:
            done_1.append((st1, free[:, 0]))
            done_2.append((st2, free[:, 1]))
            done_pairs.append(may.copy() if last else np.zeros(len(free), bool))
        if last:
            break
        pairs = pairs[may]
        if pairs.size == 0:
            break
        if len(pairs) * 16 > MAX_PAIRS:
            raise BudgetError("loop detection needs too many patch pairs (surfaces coincide?)")
        used1, inv1 = np.unique(pairs[:, 0], return_inverse=True)
        used2, inv2 = np.unique(pairs[:, 1], return_inverse=True)
        st1, st2 = st1.split(used1), st2.split(used2)
        c = np.arange(4)
        pairs = np.stack(
            [
                np.repeat(inv1 * 4, 16) + np.tile(np.repeat(c, 4), len(inv1)),
                np.repeat(inv2 * 4, 16) + np.tile(np.tile(c, 4), len(inv2)),
            ],
            1,
        )
    # Gather the decided pairs into one pair of stacks.
    if not done_pairs:
        empty = PatchStack(st1.ctrl[:0], st1.box[:0], st1.cell[:0], 1, max_depth, st1.grid)
        return empty, empty, np.zeros((0, 2), dtype=np.int64), np.zeros(0, bool)
    out1 = _concat(
        [s.__class__(s.ctrl[i], s.box[i], s.cell[i], s.size, s.depth, s.grid) for s, i in done_1]
    )
    out2 = _concat(
        [s.__class__(s.ctrl[i], s.box[i], s.cell[i], s.size, s.depth, s.grid) for s, i in done_2]
    )
    n = len(out1.ctrl)
    return out1, out2, np.stack([np.arange(n), np.arange(n)], 1), np.concatenate(done_pairs)


def _concat(stacks: list[PatchStack]) -> PatchStack:
    s0 = stacks[0]
    return PatchStack(
        np.concatenate([s.ctrl for s in stacks]),
        np.concatenate([s.box for s in stacks]),
        np.concatenate([s.cell for s in stacks]),
        s0.size,
        s0.depth,
        s0.grid,
    )


# ----------------------------------------------------------------------------- seeds


def _boundary_seeds(s1, s2, st1, st2, pairs, tol, eps, levels: int):
    """Seed candidates: chords of the four border iso-lines of each patch that may cross
    its partner patch.

    Returns None or [uv1 (K, 2), uv2 (K, 2), free (K, 4), chord midpoints (K, 3), chord
    half lengths (K,), running parameter column (K,), its range lo (K,), hi (K,)]; the
    candidates are refined lazily (:func:`refine_seeds`), most never need it.
    """
    pieces = []
    if len(pairs) == 0:
        return None
    for own, other, s_own, flip in ((st1, st2, s1, False), (st2, st1, s2, True)):
        ia, ib = (pairs[:, 0], pairs[:, 1]) if not flip else (pairs[:, 1], pairs[:, 0])
        box = own.box[ia]
        # Four iso-lines per patch: (fixed column, fixed value, running range).
        lines = []
        for col, val_idx, run in ((0, 0, (2, 3)), (0, 1, (2, 3)), (1, 2, (0, 1)), (1, 3, (0, 1))):
            lines.append((col, box[:, val_idx], box[:, run[0]], box[:, run[1]]))
        for col, val, r0, r1 in lines:
            n = len(val)
            # Sample each iso-line, cut it into chords, test chords against the partner's
            # sub-patches after subdividing those to the leaf level.
            m = 2**levels
            ts = np.linspace(0, 1, m + 1)
            run = r0[:, None] + (r1 - r0)[:, None] * ts[None]
            fixed = np.repeat(val[:, None], m + 1, 1)
            uv = np.stack([fixed, run], -1) if col == 0 else np.stack([run, fixed], -1)
            pts = s_own.evaluate(uv[..., 0].ravel(), uv[..., 1].ravel()).reshape(n, m + 1, 3)
            # Candidate partner points: nearest approach of each chord to the partner patch,
            # found by projecting chord midpoints with distance minimisation (Newton).
            a, b = pts[:, :-1], pts[:, 1:]
            other_ctrl = other.ctrl[ib]
            ob = control_boxes(other_ctrl)
            lo = np.minimum(a, b) - (eps + tol)
            hi = np.maximum(a, b) + (eps + tol)
            near = np.all((lo <= ob[:, None, 1]) & (ob[:, None, 0] <= hi), axis=-1)
            # ... and whose ends lie on both sides of (or close to) the partner's related
            # quadrilateral plane: a chord that stays on one side cannot cross it.
            oc = other_ctrl[..., :3] / other_ctrl[..., 3:]
            qa, qb, qc, qd = oc[:, 0, 0], oc[:, -1, 0], oc[:, -1, -1], oc[:, 0, -1]
            nrm = np.cross(qc - qa, qd - qb)
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
            centre = 0.25 * (qa + qb + qc + qd)
            height = np.abs(
                np.einsum("kjd,kd->kj", oc.reshape(len(oc), -1, 3) - centre[:, None], nrm)
            ).max(1)
            sa_ = np.einsum("ksd,kd->ks", a - centre[:, None], nrm)
            sb_ = np.einsum("ksd,kd->ks", b - centre[:, None], nrm)
            slack = (height + eps + tol)[:, None]
            near &= (np.minimum(sa_, sb_) <= slack) & (np.maximum(sa_, sb_) >= -slack)
            rows, segs = np.nonzero(near)
            if rows.size == 0:
                continue
            uv_own = 0.5 * (uv[rows, segs] + uv[rows, segs + 1])
            obox = other.box[ib[rows]]
            uv_oth = np.stack([(obox[:, 0] + obox[:, 1]) / 2, (obox[:, 2] + obox[:, 3]) / 2], 1)
            free = np.ones((rows.size, 4), bool)
            free[:, col] = False  # stay on the iso-line
            run_col = 1 - col
            if flip:
                u1s, u2s = uv_oth, uv_own
                free = free[:, [2, 3, 0, 1]]
                run_col += 2
            else:
                u1s, u2s = uv_own, uv_oth
            lo_run = np.minimum(uv[rows, segs, 1 - col], uv[rows, segs + 1, 1 - col])
            hi_run = np.maximum(uv[rows, segs, 1 - col], uv[rows, segs + 1, 1 - col])
            pieces.append(
                (
                    u1s,
                    u2s,
                    free,
                    0.5 * (a[rows, segs] + b[rows, segs]),
                    0.5 * np.linalg.norm(b[rows, segs] - a[rows, segs], axis=1),
                    np.full(rows.size, run_col),
                    lo_run,
                    hi_run,
                )
            )
    if not pieces:
        return None
    return [np.concatenate([p[k] for p in pieces]) for k in range(8)]


def refine_seeds(s1, s2, cand, idx: np.ndarray, tol: float):
    """Newton onto the intersection for candidates ``idx``, each on its iso-line."""
    u1s, u2s, free, _, _, run_col, lo_run, hi_run = cand
    r1, r2, _, res = refine_pairs(s1, s2, u1s[idx], u2s[idx], free[idx], iters=15)
    both = np.concatenate([r1, r2], 1)
    run = both[np.arange(len(idx)), run_col[idx]]
    span = hi_run[idx] - lo_run[idx]
    # Keep hits that stayed on (near) their chord's stretch of the iso-line.
    on = (run >= lo_run[idx] - 0.5 * span) & (run <= hi_run[idx] + 0.5 * span)
    ok = (res <= tol) & on
    return r1[ok], r2[ok]


def seed_candidates(s1, s2, tol: float, eps: float, flatness, stats: dict[str, int]):
    """The start both tracers share: loop-free patch pairs (11.12), subdivision inside
    the pairs loop detection left undecided, and the boundary seed candidates.

    Returns (candidates or None, regions). regions is None when the surfaces (nearly)
    coincide over a large region: the caller then hands the pair to
    :func:`delegate_to_subdivision`.
    """
    st1, st2, pairs, undecided = loop_free_pairs(s1, s2, eps + tol)
    stats["loop_free_pairs"], stats["loop_undecided"] = len(pairs), int(undecided.sum())
    regions = undecided_regions(s1, s2, st1, st2, pairs[undecided], tol, flatness)
    if regions is None:
        return None, None
    return _boundary_seeds(s1, s2, st1, st2, pairs, tol, eps, levels=1), regions


def delegate_to_subdivision(s1, s2, tol: float, flatness) -> SurfaceIntersection:
    """The subdivision method's result, marked in its stats as delegated by a tracer."""
    res = intersect_surfaces_subdivision(s1, s2, tol, flatness)
    res.stats["delegated_to_subdivision"] = 1
    return res


def midpoints(s1, s2, uv1: np.ndarray, uv2: np.ndarray) -> np.ndarray:
    """(N, 3) points halfway between s1(uv1) and s2(uv2) (the refined seeds' positions)."""
    if not len(uv1):
        return np.zeros((0, 3))
    return 0.5 * (
        s1.evaluate(uv1[:, 0], uv1[:, 1]).reshape(-1, 3)
        + s2.evaluate(uv2[:, 0], uv2[:, 1]).reshape(-1, 3)
    )


# --------------------------------------------------------------------------- tracing


def _tangent(s1, s2, uv1, uv2):
    _, u1, v1 = _frames(s1, uv1[None])
    _, u2, v2 = _frames(s2, uv2[None])
    t = np.cross(np.cross(u1, v1)[0], np.cross(u2, v2)[0])
    ln = np.linalg.norm(t)
    return t / ln if ln > 0 else t, ln


def _outside(s: BSplineSurface, uv: np.ndarray) -> np.ndarray:
    (a, b), (c, d) = s.domain
    return np.array([uv[0] < a, uv[0] > b, uv[1] < c, uv[1] > d])


def _point_frames(s1, s2, uv1, uv2):
    """Points, tangent frames and the unit curve tangent n1 x n2 at one parameter pair."""
    q1, ru1, rv1 = _frames(s1, uv1[None])
    q2, ru2, rv2 = _frames(s2, uv2[None])
    t = np.cross(np.cross(ru1, rv1)[0], np.cross(ru2, rv2)[0])
    ln = float(np.linalg.norm(t))
    return (q1, ru1, rv1), (q2, ru2, rv2), (t / ln if ln > 0 else t), ln


def _trace(s1, s2, uv1, uv2, sign, step, tol, start_point, stats):
    """One direction of algorithm 11.11.1 from a converged pair; returns points and params."""
    pts, par1, par2 = [], [], []
    delta = step
    f1, f2, t_dir, t_len = _point_frames(s1, s2, uv1, uv2)  # evaluated once per point
    p = 0.5 * (f1[0][0] + f2[0][0])
    t_prev = sign * t_dir
    closed = False
    for _ in range(MAX_STEPS):
        if t_len == 0:
            break  # tangential contact: the direction is undefined
        t_dir = t_dir if np.dot(t_dir, t_prev) >= 0 else -t_dir
        h = p + delta * t_dir  # Step 2
        # Step 3: parameters of H on both surfaces through their tangent frames.
        n1 = uv1 + _to_params(h[None], *f1)[0]
        n2 = uv2 + _to_params(h[None], *f2)[0]
        out1, out2 = _outside(s1, n1), _outside(s2, n2)
        c1, c2 = clip_to_domain(s1, n1[None])[0], clip_to_domain(s2, n2[None])[0]
        a1, a2, dist, _ = sphere_transform(s1, s2, c1[None], c2[None], tol * 0.5)
        stats["sphere_iterations"] = stats.get("sphere_iterations", 0) + 1
        if dist[0] >= tol * 0.5 or out1.any() or out2.any():
            if out1.any() or out2.any():
                # Put the last point on the border: hold the crossed parameter there.
                free = np.ones((1, 4), bool)
                free[0, :2] &= ~(out1[[0, 2]] | out1[[1, 3]])
                free[0, 2:] &= ~(out2[[0, 2]] | out2[[1, 3]])
                b1, b2, bp, res = refine_pairs(s1, s2, c1[None], c2[None], free, iters=15)
                if res[0] <= tol and np.linalg.norm(bp[0] - p) <= 2 * delta:
                    pts.append(bp[0])
                    par1.append(b1[0])
                    par2.append(b2[0])
                    break
            delta *= 0.5
            if delta < 1e-7 * step:
                break
            continue
        new_uv1, new_uv2 = a1[0], a2[0]
        g1, g2, t_new, t_new_len = _point_frames(s1, s2, new_uv1, new_uv2)
        new_p = 0.5 * (g1[0][0] + g2[0][0])
        turn = np.arccos(np.clip(abs(np.dot(t_new, t_dir)), -1, 1)) if t_new_len > 0 else 0.0
        if turn > MAX_TURN and delta > 1e-4 * step:
            delta *= 0.5
            continue
        # Closed curve: back next to the start after having left it.
        if len(pts) > 3 and np.linalg.norm(new_p - start_point) <= 1.01 * delta:
            closed = True
            break
        uv1, uv2, p, t_prev = new_uv1, new_uv2, new_p, t_dir
        f1, f2, t_dir, t_len = g1, g2, t_new, t_new_len
        pts.append(p)
        par1.append(uv1)
        par2.append(uv2)
        if turn < MAX_TURN / 3:
            delta = min(delta * 1.5, step)
    return pts, par1, par2, closed


def near_polyline(x: np.ndarray, poly: np.ndarray, radius: float, per_point=None) -> np.ndarray:
    """Points within ``radius`` (plus ``per_point`` (k,) if given) of a polyline."""
    if per_point is not None:
        radius = radius + per_point
    if len(poly) == 0:
        return np.zeros(len(x), bool)
    if len(poly) == 1:
        return np.linalg.norm(x - poly[0], axis=1) <= radius
    a, b = poly[:-1], poly[1:]
    ab = b - a
    den = np.maximum(np.einsum("sd,sd->s", ab, ab), 1e-300)
    out = np.zeros(len(x), bool)
    rad = np.broadcast_to(radius, (len(x),))
    chunk = max(1, 2_000_000 // len(a))  # bound the (points x segments) work arrays
    for k in range(0, len(x), chunk):
        xs = x[k : k + chunk]
        t = np.clip(np.einsum("ksd,sd->ks", xs[:, None] - a[None], ab) / den, 0, 1)
        d = np.linalg.norm(xs[:, None] - a[None] - t[..., None] * ab[None], axis=2)
        out[k : k + chunk] = d.min(1) <= rad[k : k + chunk]
    return out


def intersect_surfaces_marching(
    s1: BSplineSurface,
    s2: BSplineSurface,
    tol: float = 1e-6,
    flatness: float | None = None,
    step: float | None = None,
) -> SurfaceIntersection:
    """Intersection curves by the moving affine frame tracer (see the module docstring).

    Args:
        s1, s2: 3D surfaces.
        tol: every returned point is within tol of both surfaces.
        flatness: tolerance for the seed search (default as for subdivision).
        step: largest tracing step (default 1/64 of the pair's size).
    """
    tol = check_tolerance(tol)
    diag = bounding_diagonal(s1, s2)
    eps = leaf_flatness(tol, diag, flatness)
    step = float(step) if step is not None else diag / 64
    stats: dict[str, int] = {}
    cand, regions = seed_candidates(s1, s2, tol, eps, flatness, stats)
    if regions is None:  # the surfaces (nearly) coincide over a large region
        return delegate_to_subdivision(s1, s2, tol, flatness)
    curves: list[IntersectionCurve] = []
    stats["seed_candidates"] = 0 if cand is None else len(cand[0])
    stats["seeds"] = 0
    alive = np.zeros(0, bool) if cand is None else np.ones(len(cand[0]), bool)
    while alive.any():
        batch = np.flatnonzero(alive)[:4096]
        alive[batch] = False
        seeds1, seeds2 = refine_seeds(s1, s2, cand, batch, tol)
        stats["seeds"] += len(seeds1)
        sp = midpoints(s1, s2, seeds1, seeds2)
        todo = np.ones(len(seeds1), bool)
        for c in curves:  # seeds on curves traced from earlier batches
            todo &= ~near_polyline(
                sp,
                np.vstack([c.points, c.points[:1]]) if c.closed else c.points,
                max(20 * tol, step * 0.05),
            )
        for k in range(len(seeds1)):
            if not todo[k]:
                continue
            start = sp[k]
            fw, f1, f2, closed = _trace(s1, s2, seeds1[k], seeds2[k], 1.0, step, tol, start, stats)
            if closed:
                pts, p1, p2 = [start] + fw, [seeds1[k]] + f1, [seeds2[k]] + f2
            else:
                bw, b1, b2, closed = _trace(
                    s1, s2, seeds1[k], seeds2[k], -1.0, step, tol, start, stats
                )
                if closed:  # the backward trace went all the way round
                    pts, p1, p2 = [start] + bw, [seeds1[k]] + b1, [seeds2[k]] + b2
                else:
                    pts = bw[::-1] + [start] + fw
                    p1 = b1[::-1] + [seeds1[k]] + f1
                    p2 = b2[::-1] + [seeds2[k]] + f2
            # Drop repeated points (a step that landed exactly on a border, then the
            # border point itself).
            arr = np.array(pts)
            keep = np.r_[True, np.linalg.norm(np.diff(arr, axis=0), axis=1) > tol]
            pts = [x for x, kk in zip(pts, keep) if kk]
            p1 = [x for x, kk in zip(p1, keep) if kk]
            p2 = [x for x, kk in zip(p2, keep) if kk]
            poly = np.array(pts)
            poly_c = np.vstack([poly, poly[:1]]) if closed else poly
            todo &= ~near_polyline(sp, poly_c, max(20 * tol, step * 0.05))
            todo[k] = False
            # Candidates whose chord lies along the new curve need no refinement.
            if alive.any():
                rest = np.flatnonzero(alive)
                near = near_polyline(cand[3][rest], poly_c, 0.0, cand[4][rest] + eps)
                alive[rest[near]] = False
            if len(poly) >= 2:
                curves.append(
                    IntersectionCurve(_ro(poly), _ro(np.array(p1)), _ro(np.array(p2)), bool(closed))
                )
    curves, joins = join_polylines(curves, 10 * tol)
    stats["seam_joins"] = joins
    return finish_traced(curves, regions, "affine-frame", stats, max(20 * tol, 2 * eps))


# More undecided pairs than this: the surfaces nearly coincide; use subdivision instead.
MAX_UNDECIDED = 256


def _sub_surface(ctrl_h: np.ndarray) -> BSplineSurface:
    w = ctrl_h[..., 3]
    p, q = ctrl_h.shape[0] - 1, ctrl_h.shape[1] - 1
    return BSplineSurface(
        p,
        q,
        [0.0] * (p + 1) + [1.0] * (p + 1),
        [0.0] * (q + 1) + [1.0] * (q + 1),
        ctrl_h[..., :3] / w[..., None],
        None if np.allclose(w, 1.0) else w,
    )


def _to_global(box: np.ndarray, uv: np.ndarray) -> np.ndarray:
    return np.stack(
        [box[0] + uv[:, 0] * (box[1] - box[0]), box[2] + uv[:, 1] * (box[3] - box[2])], 1
    )


def undecided_regions(s1, s2, st1, st2, pairs, tol, flatness):
    """Subdivision (11.7.1) inside the pairs loop detection could not separate.

    There the normal cones still meet at the depth limit: the surfaces may touch, coincide,
    or hold a tiny loop. Returns (closed curves, tangent points, their params, overlaps) in
    the parameters of s1/s2, or None when there are too many such pairs.
    """
    if len(pairs) > MAX_UNDECIDED:
        return None
    loops, tps, tp1, tp2, overlaps = [], [], [], [], []
    for i, j in pairs:
        b1, b2 = st1.box[i], st2.box[j]
        res = intersect_surfaces_subdivision(
            _sub_surface(st1.ctrl[i]), _sub_surface(st2.ctrl[j]), tol, flatness
        )
        for c in res.curves:
            if c.closed:
                loops.append(
                    IntersectionCurve(
                        _ro(c.points),
                        _ro(_to_global(b1, c.params1)),
                        _ro(_to_global(b2, c.params2)),
                        True,
                    )
                )
        if len(res.tangent_points):
            tps.append(res.tangent_points)
            tp1.append(_to_global(b1, res.tangent_params1))
            tp2.append(_to_global(b2, res.tangent_params2))
        for o1, o2 in res.overlaps:
            g1 = _to_global(b1, np.array([[o1[0], o1[2]], [o1[1], o1[3]]]))
            g2 = _to_global(b2, np.array([[o2[0], o2[2]], [o2[1], o2[3]]]))
            overlaps.append(
                ((g1[0, 0], g1[1, 0], g1[0, 1], g1[1, 1]), (g2[0, 0], g2[1, 0], g2[0, 1], g2[1, 1]))
            )

    def cat(x: list[np.ndarray], width: int) -> np.ndarray:
        return np.concatenate(x) if x else np.zeros((0, width))

    return loops, cat(tps, 3), cat(tp1, 2), cat(tp2, 2), overlaps


def finish_traced(curves, regions, method, stats, near):
    """Traced curves plus what the undecided regions add (loops not traced, contacts)."""
    loops, tps, tp1, tp2, overlaps = regions
    for loop in loops:
        if not any(near_polyline(loop.points[:1], c.points, near)[0] for c in curves):
            curves.append(loop)  # a small loop the seeds could not reach
    stats["curves"] = len(curves)
    return SurfaceIntersection(
        tuple(curves), _ro(tps), _ro(tp1), _ro(tp2), tuple(overlaps), method, stats
    )


def join_polylines(
    curves: list[IntersectionCurve], radius: float
) -> tuple[list[IntersectionCurve], int]:
    """Join open curves whose end points meet (traces stopped at seams of closed surfaces)."""
    items = [[c.points, c.params1, c.params2, c.closed] for c in curves]
    joins = 0
    while True:
        ends = [(k, e) for k, it in enumerate(items) if not it[3] for e in (0, -1)]
        best = None
        for a in range(len(ends)):
            ka, ea = ends[a]
            pa = items[ka][0][ea]
            for b in range(a + 1, len(ends)):
                kb, eb = ends[b]
                if ka == kb and len(items[ka][0]) < 3:
                    continue
                d = np.linalg.norm(items[kb][0][eb] - pa)
                if d <= radius and (best is None or d < best[0]):
                    best = (d, a, b)
        if best is None:
            break
        _, a, b = best
        (ka, ea), (kb, eb) = ends[a], ends[b]
        joins += 1
        if ka == kb:
            it = items[ka]
            items[ka] = [it[0][:-1], it[1][:-1], it[2][:-1], True]
            continue
        first = [x[::-1] for x in items[ka][:3]] if ea == 0 else items[ka][:3]
        second = items[kb][:3] if eb == 0 else [x[::-1] for x in items[kb][:3]]
        merged = [np.concatenate([f, s_[1:]]) for f, s_ in zip(first, second)]
        items[ka] = merged + [False]
        del items[kb]
    out = [IntersectionCurve(_ro(p), _ro(q), _ro(r), bool(c)) for p, q, r, c in items]
    return out, joins


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a
