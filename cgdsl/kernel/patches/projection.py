"""Points of a limit surface: closest points on B-spline patches, with their normals.

A refined control mesh lies near its limit surface, not on it. Where the limit surface is
known as B-spline patches (the exact patches of :mod:`.exact`: uniform and non-uniform,
polynomial or rational; fitted ones of :mod:`.fitting` / :mod:`.nonuniform` elsewhere),
:func:`project_to_patches` moves each point to its closest point on the patches and
returns the surface normal there. The foot point is a point *of the surface* (to
rounding), so ``distance`` is an upper bound of the true distance of the input point to
the surface (a proven bound, not an estimate); it is the exact distance when the
Gauss-Newton iteration found the global closest point, which the candidate starts make
likely but do not prove.

Method: every patch is sampled on a grid of ``samples`` points per knot span and
direction; each point starts from its ``candidates`` nearest samples (a k-d tree), and
Gauss-Newton on ``|S(u, v) - p|^2`` (the parameter clipped to the patch domain) runs a
fixed number of steps from each start; the nearest result wins (ties: the lowest patch,
so the result does not depend on anything but the input). A result clipped to a patch
border whose residual is not along the normal (the closest point is on a neighbour no
start came from) is tried again on every patch from that patch's nearest sample.
Points that are near a surface (the refined vertices: distances of the order of the cell
size squared) converge in a few steps.

Normals: ``S_u x S_v`` normalised; where that vanishes (a collapsed pole row, the apex
of a NURBS sphere) the normal is taken a tiny step (1e-9 of the domain) towards the
patch's centre, which is the limit normal at the pole. Orientation is the caller's
(``reference``: e.g. the mesh's vertex normals; each normal is flipped to agree).

Pure numpy/scipy: no lark, trimesh, manifold3d or OCP, no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from cgdsl.errors import GeometryError, ParameterError
from cgdsl.kernel.bspline.splines import local_basis
from cgdsl.kernel.patches.exact import BSplinePatch
from cgdsl.kernel.patches.knots import bspline_basis

__all__ = ["Projection", "patch_frames", "project_to_patches", "mesh_vertex_normals"]


@dataclass(frozen=True, eq=False)
class Projection:
    """Closest points on patches.

    Attributes:
        positions: (k, 3) foot points (on the surface).
        normals: (k, 3) unit normals there (oriented like ``reference`` when given).
        distance: (k,) |input - foot point|: an upper bound of the distance to the surface.
        patch: (k,) index of the patch holding each foot point.
        u, v: (k,) its parameters.
    """

    positions: np.ndarray
    normals: np.ndarray
    distance: np.ndarray
    patch: np.ndarray
    u: np.ndarray
    v: np.ndarray


def patch_frames(
    patch: BSplinePatch, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point and first derivatives (S, S_u, S_v), each (k, 3), at (u[i], v[i])."""
    (u0, u1), (v0, v1) = patch.domain
    p, q = patch.degree
    uu = np.clip(np.asarray(u, dtype=float), u0, u1)
    vv = np.clip(np.asarray(v, dtype=float), v0, v1)
    # Local support: the (p+1) x (q+1) poles under each point, not dense basis rows
    # (the fitter's gap checks call this on ~1e5 points of 30 x 30-pole patches).
    su_, (bu, du) = local_basis(patch.knots_u, p, uu, 1)
    sv_, (bv, dv) = local_basis(patch.knots_v, q, vv, 1)
    h = patch.homogeneous_poles()
    iu = su_[:, None] - p + np.arange(p + 1)
    iv = sv_[:, None] - q + np.arange(q + 1)
    win = h[iu[:, :, None], iv[:, None, :]]  # (k, p+1, q+1, 4)
    rows_u = np.einsum("ki,kijd->kjd", bu, win)
    x = np.einsum("kjd,kj->kd", rows_u, bv)
    xu = np.einsum("kjd,kj->kd", np.einsum("ki,kijd->kjd", du, win), bv)
    xv = np.einsum("kjd,kj->kd", rows_u, dv)
    w = x[:, 3:4]
    s = x[:, :3] / w
    # quotient rule: d(X/w) = (dX - (X/w) dw) / w
    su = (xu[:, :3] - s * xu[:, 3:4]) / w
    sv = (xv[:, :3] - s * xv[:, 3:4]) / w
    return s, su, sv


def _grid(patch: BSplinePatch, gu: np.ndarray, gv: np.ndarray) -> np.ndarray:
    """Points on the tensor grid gu x gv, (len(gu) * len(gv), 3), u major."""
    p, q = patch.degree
    bu = bspline_basis(patch.knots_u, p, gu)
    bv = bspline_basis(patch.knots_v, q, gv)
    h = patch.homogeneous_poles()
    x = np.einsum("ai,ijd,bj->abd", bu, h, bv, optimize=True).reshape(-1, 4)
    return x[:, :3] / x[:, 3:4]


def _spans(knots: np.ndarray, degree: int, samples: int) -> np.ndarray:
    """Parameters: ``samples`` per non-empty knot span, ends included."""
    k = np.unique(knots[degree : len(knots) - degree])
    out = [np.linspace(a, b, samples + 1)[:-1] for a, b in zip(k[:-1], k[1:], strict=True)]
    out.append(k[-1:])
    return np.concatenate(out)


def _gauss_newton(patch: BSplinePatch, pts: np.ndarray, u: np.ndarray, v: np.ndarray,
                  steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    (u0, u1), (v0, v1) = patch.domain
    u, v = u.copy(), v.copy()
    active = np.arange(len(pts))
    su_span, sv_span = max(u1 - u0, 1e-300), max(v1 - v0, 1e-300)
    for _ in range(steps):
        if not len(active):
            break
        s, tu, tv = patch_frames(patch, u[active], v[active])
        r = pts[active] - s
        a = np.einsum("kd,kd->k", tu, tu)
        b = np.einsum("kd,kd->k", tu, tv)
        c = np.einsum("kd,kd->k", tv, tv)
        gu = np.einsum("kd,kd->k", r, tu)
        gv = np.einsum("kd,kd->k", r, tv)
        # Levenberg term: keeps the 2x2 system solvable at collapsed pole rows
        m = 1e-12 * (a + c) + 1e-300
        det = (a + m) * (c + m) - b * b
        nu = np.clip(u[active] + ((c + m) * gu - b * gv) / det, u0, u1)
        nv = np.clip(v[active] + ((a + m) * gv - b * gu) / det, v0, v1)
        moved = np.maximum(np.abs(nu - u[active]) / su_span, np.abs(nv - v[active]) / sv_span)
        u[active], v[active] = nu, nv
        # each point stops when its own step is below rounding
        active = active[moved >= 1e-15]
    s = patch_frames(patch, u, v)[0]
    return s, u, v


def _normals(patch: BSplinePatch, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    _, su, sv = patch_frames(patch, u, v)
    n = np.cross(su, sv)
    ln = np.linalg.norm(n, axis=1)
    # relative to the larger tangent: a collapsed row has a tangent of rounding size
    scale = np.maximum(np.linalg.norm(su, axis=1), np.linalg.norm(sv, axis=1)) ** 2
    bad = ~(ln > 1e-9 * scale) | ~(scale > 0)
    if bad.any():
        # collapsed rows (poles): the limit normal, a tiny step into the domain
        (u0, u1), (v0, v1) = patch.domain
        um, vm = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
        eps = 1e-9
        ub = u[bad] + eps * (um - u[bad]) * 2
        vb = v[bad] + eps * (vm - v[bad]) * 2
        _, su2, sv2 = patch_frames(patch, ub, vb)
        n[bad] = np.cross(su2, sv2)
        ln = np.linalg.norm(n, axis=1)
    return np.divide(n, ln[:, None], out=np.zeros_like(n), where=ln[:, None] > 0)


def _tangential(patches: Sequence[BSplinePatch], x: np.ndarray, foot: np.ndarray,
                pid: np.ndarray, u: np.ndarray, v: np.ndarray, floor: float) -> np.ndarray:
    """(k,) bool: the residual x - foot has a tangential part (not a closest point)."""
    out = np.zeros(len(x), dtype=bool)
    for i in np.unique(pid):
        rows = np.flatnonzero(pid == i)
        _, su, sv = patch_frames(patches[int(i)], u[rows], v[rows])
        r = x[rows] - foot[rows]
        lr = np.linalg.norm(r, axis=1)
        tu = np.abs(np.einsum("kd,kd->k", r, su)) / np.maximum(np.linalg.norm(su, axis=1),
                                                                1e-300)
        tv = np.abs(np.einsum("kd,kd->k", r, sv)) / np.maximum(np.linalg.norm(sv, axis=1),
                                                                1e-300)
        out[rows] = np.maximum(tu, tv) > 1e-6 * lr + floor
    return out


def project_to_patches(
    points: np.ndarray,
    patches: Sequence[BSplinePatch],
    reference: np.ndarray | None = None,
    samples: int = 8,
    candidates: int = 3,
    steps: int = 40,
) -> Projection:
    """Closest points of ``points`` (k, 3) on ``patches`` and the normals there.

    Args:
        reference: (k, 3) normals the results are oriented by (flipped where the dot
            product is negative), or None to keep the patches' ``S_u x S_v``.
        samples: start samples per knot span and direction.
        candidates: nearest starts tried per point.
        steps: Gauss-Newton steps at most per start.

    Raises:
        ParameterError: no patches, or points not (k, 3) finite.
    """
    x = np.asarray(points, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3 or not np.isfinite(x).all():
        raise ParameterError(f"points must be finite (k, 3), got shape {x.shape}")
    if not patches:
        raise ParameterError("no patches to project onto")
    sp, su, sv, sxyz = [], [], [], []
    cell_diagonals: list[float] = []
    for i, patch in enumerate(patches):
        gu = _spans(patch.knots_u, patch.degree[0], samples)
        gv = _spans(patch.knots_v, patch.degree[1], samples)
        uu, vv = np.meshgrid(gu, gv, indexing="ij")
        uu, vv = uu.ravel(), vv.ravel()
        g = _grid(patch, gu, gv)
        sxyz.append(g)
        q = g.reshape(len(gu), len(gv), 3)
        diag = 0.0
        if len(gu) > 1 and len(gv) > 1:
            diag = max(float(np.linalg.norm(q[1:, 1:] - q[:-1, :-1], axis=2).max()),
                       float(np.linalg.norm(q[1:, :-1] - q[:-1, 1:], axis=2).max()))
        cell_diagonals.append(diag)
        sp.append(np.full(len(uu), i, dtype=np.int64))
        su.append(uu)
        sv.append(vv)
    s_patch = np.concatenate(sp)
    s_u, s_v = np.concatenate(su), np.concatenate(sv)
    s_xyz = np.concatenate(sxyz)
    if not np.isfinite(s_xyz).all():
        raise GeometryError("a patch evaluates to a non-finite point")
    k = min(candidates, len(s_xyz))
    _, idx = cKDTree(s_xyz).query(x, k=k)
    idx = np.asarray(idx).reshape(len(x), k)
    best_d = np.full(len(x), np.inf)
    best_p = np.zeros((len(x), 3))
    best_i = np.zeros(len(x), dtype=np.int64)
    best_u = np.zeros(len(x))
    best_v = np.zeros(len(x))
    for c in range(k):
        start = idx[:, c]
        pid = s_patch[start]
        for i in np.unique(pid):
            rows = np.flatnonzero(pid == i)
            s, u, v = _gauss_newton(patches[int(i)], x[rows], s_u[start[rows]],
                                    s_v[start[rows]], steps)
            d = np.linalg.norm(x[rows] - s, axis=1)
            # strictly nearer wins; equal: the lower patch index
            win = (d < best_d[rows]) | ((d == best_d[rows]) & (i < best_i[rows]))
            r = rows[win]
            best_d[r], best_p[r], best_i[r] = d[win], s[win], i
            best_u[r], best_v[r] = u[win], v[win]
    # A foot point clipped to a patch border with the residual not along the normal is
    # no closest point: the true one is on a neighbour that no start sample was from.
    # Those points try every patch, from its own nearest sample.
    size = float(np.hypot.reduce(s_xyz.max(axis=0) - s_xyz.min(axis=0)))
    stuck = _tangential(patches, x, best_p, best_i, best_u, best_v, 1e-12 * size)
    if stuck.any():
        all_rows = np.flatnonzero(stuck)
        for i in range(len(patches)):
            own = np.flatnonzero(s_patch == i)
            tree = cKDTree(s_xyz[own])
            # a patch whose nearest sample is farther than the best distance plus the
            # largest cell diagonal of its sample grid holds no nearer point
            spacing = cell_diagonals[i]
            near, j = tree.query(x[all_rows])
            keep = near <= best_d[all_rows] + spacing
            rows = all_rows[keep]
            if not len(rows):
                continue
            start = own[np.asarray(j)[keep]]
            s, u, v = _gauss_newton(patches[i], x[rows], s_u[start], s_v[start], steps)
            d = np.linalg.norm(x[rows] - s, axis=1)
            win = d < best_d[rows]
            r = rows[win]
            best_d[r], best_p[r], best_i[r] = d[win], s[win], i
            best_u[r], best_v[r] = u[win], v[win]
    normals = np.zeros_like(best_p)
    for i in np.unique(best_i):
        rows = np.flatnonzero(best_i == i)
        normals[rows] = _normals(patches[int(i)], best_u[rows], best_v[rows])
    if reference is not None:
        ref = np.asarray(reference, dtype=float)
        if ref.shape != x.shape:
            raise ParameterError(f"reference normals must be {x.shape}, got {ref.shape}")
        flip = np.einsum("kd,kd->k", normals, ref) < 0
        normals[flip] *= -1.0
    return Projection(best_p, normals, best_d, best_i, best_u, best_v)


def mesh_vertex_normals(topology, points: np.ndarray) -> np.ndarray:
    """(V, 3) area-weighted vertex normals of a polygon mesh (counter-clockwise faces
    point outward); zero rows at vertices without area around them."""
    t = topology
    x = np.asarray(points, dtype=float)
    fv = t.face_vertices
    off = t.face_offsets
    sizes = np.diff(off)
    pos = np.arange(len(fv)) - np.repeat(off[:-1], sizes)
    nxt = np.repeat(off[:-1], sizes) + (pos + 1) % np.repeat(sizes, sizes)
    prv = np.repeat(off[:-1], sizes) + (pos - 1) % np.repeat(sizes, sizes)
    corner_n = np.cross(x[fv[nxt]] - x[fv], x[fv[prv]] - x[fv])
    n = np.zeros_like(x)
    np.add.at(n, fv, corner_n)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
