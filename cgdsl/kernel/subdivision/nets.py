"""Cutting of rectangular control nets (seed sections 18.3 and 18.4).

A rectangular control net is an (N, M) grid of points ``P[i, j]`` (:class:`RectNet`).
Four cutting methods refine it to a denser grid; every one level is a linear map of the
points, built here as a scipy.sparse matrix ``S`` so that ``fine = S @ coarse`` (rows
sum to 1):

* ``one-way`` (Algorithm 18.3.1): k cuts of every column-direction polygon (fixed i,
  along j), then h cuts of every row-direction polygon (fixed j, along i);
* ``cross`` (Algorithm 18.3.2): one cut along j then one along i, per level; with
  parameters uniform per row/column this is the matrix (18.3.2), i.e. the Kronecker
  product of the two curve matrices (:func:`cross_cut_matrix`), and the order of the
  two half-steps does not matter;
* ``parallel-line`` (Algorithm 18.3.3): like ``cross`` (along i first) but the
  parameters are propagated cell by cell so that the cut lines run parallel to the
  net's edges; planar cells stay planar. Its parameters depend on the geometry, so its
  matrix is valid for the geometry it was built from only;
* ``affine-frame`` (Algorithm 18.3.4, (18.3.7)): each vertex makes four points in the
  affine frames of its four corners, four parameters per vertex per level.

Parameter convention (one for all methods, that of (18.3.7) and Section 18.4): at vertex
(i, j), ``lam`` cuts towards (i, j-1), ``mu`` towards (i, j+1), ``tau`` towards (i-1, j)
and ``sigma`` towards (i+1, j). The seed's Algorithms 18.3.1-18.3.3 name the two
row-direction ratios the other way round (their tau_ij cuts from i towards i+1); here the
names keep one meaning everywhere. Vertex k of a polygon makes the fine points 2k
(towards k-1) and 2k+1 (towards k+1), 0-based.

Edge constraints (the two cuts of an edge must not cross): ``mu[i, j] + lam[i, j+1] < 1``
and ``sigma[i, j] + tau[i+1, j] < 1`` on every edge, all ratios in (0, 1); the printed
indices of Algorithm 18.3.4 are a typo (KERNEL.md). Violations raise ParameterError
naming level, edge and values.

Boundary rule for open nets (all methods): neighbour indices are clamped, ``P[-1] =
P[0]`` (the seed's max(1, min(N, i)) rule and the open-polygon rule of (18.1.1)), so
each boundary row/column of the fine net is the corner cut of the coarse boundary
polygon: the boundary is a curve of the matching curve scheme and the four corners of
the net are interpolated. For parallel-line cutting the first row/column use the given
(constant) ratios, the last ones the propagated ratios. Closed (periodic) directions
wrap instead (not for parallel-line cutting, whose propagated ratios would not close).

Exact evaluation for constant parameters (affine-frame and the tensor-product methods):
:func:`net_limit_points` (18.4.7) and :func:`net_limit_normals` (Theorem 18.4.4 with
(18.4.25)), and :func:`check_net_smoothness` (Theorem 18.4.1, quasi-G1 regions
(18.4.18)-(18.4.21)) which warns with :class:`~cgdsl.errors.CgdslWarning` outside them.

Pure numpy/scipy: must not import lark, trimesh, manifold3d or OCP, nor do I/O.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from cgdsl.errors import BudgetError, CgdslWarning, GeometryError, ParameterError
from cgdsl.kernel.subdivision.nets_theory import (
    check_net_smoothness,
    cross3,
    net_cells,
    net_error_bound,
    omega1_mask,
    omega2_mask,
)
from cgdsl.kernel.subdivision.topology import Topology, topology_from_faces

__all__ = [
    "RectNet",
    "check_levels",
    "ParamSpec",
    "NET_METHODS",
    "MAX_NET_POINTS",
    "make_net",
    "net_topology",
    "axis_cut_matrix",
    "affine_frame_net_matrix",
    "cross_cut_matrix",
    "net_refinement_matrix",
    "parallel_line_level",
    "PARALLEL_ANCHORS",
    "cut_net",
    "cell_planarity",
    "planar_quad_net",
    "net_signed_volume",
]


#: Largest number of fine net points any call may produce (about 400 MB at 3D doubles
#: plus the sparse matrix); more is refused with BudgetError before allocating.
MAX_NET_POINTS = 1 << 24


NET_METHODS = ("one-way", "cross", "parallel-line", "affine-frame")


#: A cutting parameter: a number; an (N, M) array for the level-0 vertices (later levels
#: inherit: fine points take the ratios of the vertex that made them); a sequence with one
#: number or array per level; or a function ``f(level, I, J)`` of the level and the integer
#: index grids of that level's vertices, returning an array broadcastable to I's shape.
ParamSpec = float | np.ndarray | Sequence[Any] | Callable[[int, np.ndarray, np.ndarray], Any]


# Relative non-planarity of a cell (distance of the fourth point from the plane of the
# other three over the cell diameter) above which parallel-line cutting warns.
_PLANAR_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class RectNet:
    """A rectangular control net.

    Attributes:
        points: (N, M, d) float, d in {2, 3}, read-only; ``points[i, j]`` is P_ij.
        closed_i: the i direction is periodic (row N-1 joins row 0).
        closed_j: the j direction is periodic.
    """

    points: np.ndarray
    closed_i: bool = False
    closed_j: bool = False

    __cg_members__ = ("rows", "columns", "dim", "closed_i", "closed_j", "grid")

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.points.shape[0]), int(self.points.shape[1]))

    @property
    def rows(self) -> int:
        """N, the number of points along i."""
        return int(self.points.shape[0])

    @property
    def columns(self) -> int:
        """M, the number of points along j."""
        return int(self.points.shape[1])

    @property
    def dim(self) -> int:
        return int(self.points.shape[2])

    @property
    def grid(self) -> np.ndarray:
        """The points as an (N, M, d) array (a copy a script may read)."""
        return np.array(self.points)

    def flat(self) -> np.ndarray:
        """(N*M, d) points in row-major order (index i*M + j)."""
        return self.points.reshape(-1, self.points.shape[2])


def make_net(points: Any, closed_i: bool = False, closed_j: bool = False) -> RectNet:
    """Validate and freeze a grid of points.

    Args:
        points: (N, M, d) array-like, d in {2, 3}.
        closed_i, closed_j: periodic directions (need at least 3 points along them).

    Raises:
        GeometryError: wrong shape, fewer than 2 points along a direction, non-finite
            coordinates (naming the first bad point).
    """
    try:
        arr = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"a net must be a rectangular grid of points ({exc})") from None
    if arr.ndim != 3 or arr.shape[2] not in (2, 3):
        raise GeometryError(
            f"a net must be an N x M grid of 2D or 3D points, got an array of shape {arr.shape}"
        )
    N, M = arr.shape[:2]
    if N < 2 or M < 2:
        raise GeometryError(f"a net needs at least 2 x 2 points, got {N} x {M}")
    if (closed_i and N < 3) or (closed_j and M < 3):
        raise GeometryError("a closed direction of a net needs at least 3 points")
    bad = np.argwhere(~np.isfinite(arr).all(axis=2))
    if len(bad):
        i, j = (int(v) for v in bad[0])
        raise GeometryError(f"net point ({i}, {j}) is not finite: {arr[i, j].tolist()}")
    arr.setflags(write=False)
    return RectNet(arr, bool(closed_i), bool(closed_j))


def _frozen_net(P: np.ndarray, closed_i: bool = False, closed_j: bool = False) -> RectNet:
    """A net from refined points (convex combinations of checked points: no re-check)."""
    P = np.ascontiguousarray(P, dtype=np.float64)
    P.setflags(write=False)
    return RectNet(P, closed_i, closed_j)


def net_topology(
    shape: tuple[int, int], closed_i: bool = False, closed_j: bool = False, flip: bool = False
) -> Topology:
    """Quad topology of an (N, M) net, vertex i*M + j.

    Faces are listed cyclically (P_ij, P_i,j+1, P_i+1,j+1, P_i+1,j), the order of the
    corrected (18.4.8); their normals point along T1 x T2 of (18.4.25). ``flip`` lists
    them the other way round (for closed nets whose T1 x T2 points inwards).
    """
    N, M = shape
    ci = np.arange(N if closed_i else N - 1)
    cj = np.arange(M if closed_j else M - 1)
    I, J = np.meshgrid(ci, cj, indexing="ij")
    I1, J1 = (I + 1) % N, (J + 1) % M
    corners = [I * M + J, I * M + J1, I1 * M + J1, I1 * M + J]
    if flip:
        corners = corners[::-1]
    quads = np.stack(corners, axis=-1).reshape(-1)
    offsets = np.arange(0, len(quads) + 1, 4, dtype=np.int64)
    return topology_from_faces(offsets, quads.astype(np.int64), n_vertices=N * M)


def net_signed_volume(net: RectNet) -> float:
    """Signed volume enclosed by a net's quads (each split into two triangles) in the
    orientation of :func:`net_topology`; meaningful for nets closed in both directions."""
    if net.dim != 3:
        return 0.0
    scale = float(np.abs(net.points).max()) or 1.0
    p00, p01, p10, p11 = (p / scale for p in net_cells(net))  # unit size: no overflow
    tri = np.einsum("...k,...k->...", p00, cross3(p01, p11)) + np.einsum(
        "...k,...k->...", p00, cross3(p11, p10))
    with np.errstate(over="ignore"):  # +-inf for astronomic nets keeps the sign
        return float(np.float64(tri.sum() / 6.0) * np.float64(scale) ** 3)


def _resolve(spec: Any, name: str, level: int, shape: tuple[int, int]) -> np.ndarray:
    """The (N, M) array of parameter ``name`` at ``level`` from a :data:`ParamSpec`."""
    from_list = False
    if isinstance(spec, (list, tuple)):
        if level >= len(spec):
            raise ParameterError(
                f"`{name}` gives {len(spec)} per-level values but level {level} needs one"
            )
        spec, from_list = spec[level], True
    if callable(spec):
        I, J = np.indices(shape)
        try:
            val = np.broadcast_to(np.asarray(spec(level, I, J), dtype=np.float64), shape)
        except ValueError as exc:
            raise ParameterError(
                f"`{name}` function gave a value of the wrong shape at level {level} ({exc})"
            ) from None
        return _finite(val.copy(), name, level)
    try:
        arr = np.asarray(spec, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be a number, an array or a function") from None
    if arr.ndim == 0:
        return _finite(np.full(shape, float(arr)), name, level)
    if arr.shape == shape:
        return _finite(arr.copy(), name, level)
    if not from_list and arr.ndim == 2 and arr.shape[0] and arr.shape[1]:
        # A level-0 array at a later level: the fine points inherit the ratios of the
        # vertex that made them (a vertex makes 2 points along each refined direction).
        fi, fj = shape[0] // arr.shape[0], shape[1] // arr.shape[1]
        if (arr.shape[0] * fi, arr.shape[1] * fj) == shape:
            return _finite(np.repeat(np.repeat(arr, fi, axis=0), fj, axis=1), name, level)
    raise ParameterError(
        f"`{name}` has shape {arr.shape} but the net at level {level} has {shape[0]} x "
        f"{shape[1]} vertices"
    )


def _finite(a: np.ndarray, name: str, level: int) -> np.ndarray:
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        i, j = (int(v) for v in bad[0])
        raise ParameterError(
            f"`{name}` is not finite at level {level}, vertex ({i}, {j}): {a[i, j]}"
        )
    return a


def _inherit(a: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """Fine-vertex parameters: each of the two points vertex k makes along ``axes`` keeps
    k's ratio."""
    for ax in axes:
        a = np.repeat(a, 2, axis=ax)
    return a


def _check_axis(back: np.ndarray, fwd: np.ndarray, axis: int, closed: bool, level: int,
                names: tuple[str, str], method: str, grid: str = "") -> None:
    """Ratios in (0, 1) where used and no crossing cuts on any edge along ``axis``."""
    n = back.shape[axis]
    # At an open end the cut towards the outside is clamped away: that ratio is unused.
    used_back = np.ones(back.shape, bool)
    used_fwd = np.ones(fwd.shape, bool)
    if not closed:
        sl0 = [slice(None)] * 2
        sl0[axis] = 0
        used_back[tuple(sl0)] = False
        sl1 = [slice(None)] * 2
        sl1[axis] = n - 1
        used_fwd[tuple(sl1)] = False
    for arr, used, nm in ((back, used_back, names[0]), (fwd, used_fwd, names[1])):
        bad = np.argwhere(used & ~((arr > 0) & (arr < 1)))  # NaN counts as outside
        if len(bad):
            i, j = (int(v) for v in bad[0])
            raise ParameterError(
                f"{method} cutting, level {level}: `{nm}` = {arr[i, j]:.6g} at vertex "
                f"({i}, {j}){grid} is outside (0, 1)"
            )
    nxt = np.roll(back, -1, axis=axis)  # back ratio of the next vertex along the axis
    s = fwd + nxt
    valid = np.ones(s.shape, bool)
    if not closed:
        sl = [slice(None)] * 2
        sl[axis] = n - 1
        valid[tuple(sl)] = False
    bad = np.argwhere(valid & ~(s < 1))
    if len(bad):
        i, j = (int(v) for v in bad[0])
        i2, j2 = ((i + 1) % n, j) if axis == 0 else (i, (j + 1) % n)
        raise ParameterError(
            f"{method} cutting, level {level}: the cuts cross on the edge between vertices "
            f"({i}, {j}) and ({i2}, {j2}){grid}: {names[1]} = {fwd[i, j]:.6g} + {names[0]} = "
            f"{back[i2, j2]:.6g} = {s[i, j]:.6g} >= 1 (every edge needs "
            f"{names[1]}[k] + {names[0]}[k+1] < 1)"
        )


def _neighbours(k: np.ndarray, n: int, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    if closed:
        return (k - 1) % n, (k + 1) % n
    return np.maximum(k - 1, 0), np.minimum(k + 1, n - 1)


def _rows_csr(cols: np.ndarray, vals: np.ndarray, n_cols: int) -> sp.csr_matrix:
    """CSR from per-row entry blocks already in fine-row order: cols, vals (R, k).

    Built directly (no COO sort). Clamped neighbours may repeat a column inside a row;
    they are summed so the matrix is canonical.
    """
    R, k = cols.shape
    m = sp.csr_matrix(
        (vals.ravel(), cols.ravel(), np.arange(0, R * k + 1, k, dtype=np.int64)),
        shape=(R, n_cols),
    )
    m.sum_duplicates()
    return m


def axis_cut_matrix(shape: tuple[int, int], axis: int, back: Any, fwd: Any,
                    closed: bool = False) -> sp.csr_matrix:
    """One corner cut of every polygon of an (N, M) net along ``axis`` (the curve rule
    (18.1.1) applied to rows or columns).

    Vertex k of each polygon makes fine point 2k = P_k + back_k (P_{k-1} - P_k) and
    2k+1 = P_k + fwd_k (P_{k+1} - P_k); open polygons clamp P_{-1} = P_0, P_n = P_{n-1}.

    Args:
        shape: (N, M) coarse grid.
        axis: 0 (cut along i: back = tau, fwd = sigma) or 1 (along j: lam, mu).
        back, fwd: numbers or (N, M) arrays of ratios.
        closed: the polygons along ``axis`` are closed.

    Returns:
        CSR matrix (fine points x N*M), fine grid (2N, M) or (N, 2M) in row-major order.
    """
    N, M = shape
    back = np.broadcast_to(np.asarray(back, dtype=np.float64), shape)
    fwd = np.broadcast_to(np.asarray(fwd, dtype=np.float64), shape)
    I, J = np.indices(shape)
    n = shape[axis]
    km, kp = _neighbours(I if axis == 0 else J, n, closed)
    c0 = I * M + J
    cm, cp = (km * M + J, kp * M + J) if axis == 0 else (I * M + km, I * M + kp)
    # Entries per fine point, shaped (N, M, 2 points, 2 entries).
    cols = np.stack([np.stack([c0, cm], -1), np.stack([c0, cp], -1)], -2)
    vals = np.stack([np.stack([1.0 - back, back], -1), np.stack([1.0 - fwd, fwd], -1)], -2)
    if axis == 0:  # fine row-major order is (i, point, j)
        cols, vals = cols.transpose(0, 2, 1, 3), vals.transpose(0, 2, 1, 3)
    return _rows_csr(cols.reshape(-1, 2), vals.reshape(-1, 2), N * M)


def affine_frame_net_matrix(shape: tuple[int, int], lam: Any, mu: Any, sigma: Any, tau: Any,
                            closed_i: bool = False, closed_j: bool = False) -> sp.csr_matrix:
    """One level of affine-frame cutting (18.3.7) on an (N, M) net.

    Vertex (i, j) makes the fine point (2i+a, 2j+b) =
    P_ij + alpha (P_i,j+-1 - P_ij) + beta (P_i+-1,j - P_ij) with alpha = lam (b = 0,
    towards j-1) or mu (b = 1), beta = tau (a = 0, towards i-1) or sigma (a = 1).
    Returns a CSR matrix (4*N*M x N*M), fine grid (2N, 2M) row-major.
    """
    N, M = shape
    lam_, mu_, sig_, tau_ = (np.broadcast_to(np.asarray(p, dtype=np.float64), shape)
                             for p in (lam, mu, sigma, tau))
    I, J = np.indices(shape)
    im, ip = _neighbours(I, N, closed_i)
    jm, jp = _neighbours(J, M, closed_j)
    c0 = I * M + J
    cols = np.empty((N, 2, M, 2, 3), dtype=np.int64)  # (i, a, j, b, entry): fine order
    vals = np.empty((N, 2, M, 2, 3))
    for a, beta, inb in ((0, tau_, im), (1, sig_, ip)):
        for b, alpha, jnb in ((0, lam_, jm), (1, mu_, jp)):
            cols[:, a, :, b] = np.stack([c0, I * M + jnb, inb * M + J], -1)
            vals[:, a, :, b] = np.stack([1.0 - alpha - beta, alpha, beta], -1)
    return _rows_csr(cols.reshape(-1, 3), vals.reshape(-1, 3), N * M)


def cross_cut_matrix(lam: Any, mu: Any, sigma: Any, tau: Any,
                     closed_i: bool = False, closed_j: bool = False) -> sp.csr_matrix:
    """One level of cross cutting with parameters uniform per row/column: (18.3.2).

    Args:
        lam, mu: (M,) ratios of each column j (constant along i), towards j-1 / j+1.
        sigma, tau: (N,) ratios of each row i (constant along j), towards i+1 / i-1.

    The 4x4 block (18.3.2) of each cell is the product of the two curve weights, so the
    whole level is the Kronecker product of the two one-dimensional matrices: the order of
    the two half-steps does not matter. Returns CSR (4NM x NM), fine grid (2N, 2M).
    """
    lam = np.atleast_1d(np.asarray(lam, dtype=np.float64))
    mu = np.broadcast_to(np.asarray(mu, dtype=np.float64), lam.shape)
    sigma = np.atleast_1d(np.asarray(sigma, dtype=np.float64))
    tau = np.broadcast_to(np.asarray(tau, dtype=np.float64), sigma.shape)
    Si = axis_cut_matrix((len(sigma), 1), 0, tau[:, None], sigma[:, None], closed_i)
    Sj = axis_cut_matrix((1, len(lam)), 1, lam[None, :], mu[None, :], closed_j)
    return sp.kron(Si, Sj, format="csr")


def cell_planarity(points: np.ndarray, closed_i: bool = False,
                   closed_j: bool = False) -> np.ndarray:
    """(cells_i, cells_j) relative non-planarity of each cell: the distance of P_i+1,j+1
    from the plane of P_ij, P_i,j+1, P_i+1,j over the cell's longest diagonal (0 for 2D)."""
    P = np.asarray(points, dtype=np.float64)
    P = P / (float(np.abs(P).max()) or 1.0)  # a relative measure: unit size avoids overflow
    N, M, d = P.shape
    ci = np.arange(N if closed_i else N - 1)
    cj = np.arange(M if closed_j else M - 1)
    I, J = np.meshgrid(ci, cj, indexing="ij")
    p00 = P[I, J]
    p01 = P[I, (J + 1) % M]
    p10 = P[(I + 1) % N, J]
    p11 = P[(I + 1) % N, (J + 1) % M]
    if d == 2:
        return np.zeros(I.shape)
    nrm = cross3(p01 - p00, p10 - p00)
    nn = np.linalg.norm(nrm, axis=-1)
    size = np.maximum(np.linalg.norm(p11 - p00, axis=-1), np.linalg.norm(p01 - p10, axis=-1))
    dist = np.abs(np.einsum("...k,...k->...", p11 - p00, nrm)) / np.where(nn > 0, nn, 1.0)
    return np.where((nn > 0) & (size > 0), dist / np.where(size > 0, size, 1.0), 0.0)


def planar_quad_net(first_row: Any, first_column: Any, alpha: Any = 1.0,
                    beta: Any = 1.0) -> RectNet:
    """A net of planar quads from its first row, its first column and affine coordinates.

    Each new point is put in the plane of the other three corners of its cell:
    P_i+1,j+1 = P_ij + alpha_ij (P_i,j+1 - P_ij) + beta_ij (P_i+1,j - P_ij), so every
    cell is flat (a discrete conjugate net; alpha = beta = 1 gives parallelograms). Built
    one anti-diagonal at a time (N + M vectorized steps).

    Args:
        first_row: (M, 3) points P_0j. first_column: (N, 3) points P_i0 (P_00 shared; the
            row's wins).
        alpha, beta: numbers or (N-1, M-1) arrays.
    """
    row = np.asarray(first_row, dtype=np.float64)
    col = np.asarray(first_column, dtype=np.float64)
    if row.ndim != 2 or col.ndim != 2 or row.shape[1] != 3 or col.shape[1] != 3:
        raise GeometryError("planar_quad_net needs a first row and a first column of 3D points")
    N, M = len(col), len(row)
    if N < 2 or M < 2:
        raise GeometryError(f"a net needs at least 2 x 2 points, got {N} x {M}")
    al = np.broadcast_to(np.asarray(alpha, dtype=np.float64), (N - 1, M - 1))
    be = np.broadcast_to(np.asarray(beta, dtype=np.float64), (N - 1, M - 1))
    if not (np.isfinite(al).all() and np.isfinite(be).all()):
        raise ParameterError("planar_quad_net: alpha and beta must be finite")
    P = np.empty((N, M, 3))
    P[0] = row
    P[1:, 0] = col[1:]
    I, J = np.meshgrid(np.arange(N - 1), np.arange(M - 1), indexing="ij")
    diag = (I + J).ravel()
    order = np.argsort(diag, kind="stable")
    Is, Js, ds = I.ravel()[order], J.ravel()[order], diag[order]
    bounds = np.searchsorted(ds, np.arange(N + M - 1))
    for d in range(N + M - 3):  # cells (i, j) with i + j = d only need earlier diagonals
        sl = slice(bounds[d], bounds[d + 1])
        i, j = Is[sl], Js[sl]
        p = P[i, j]
        P[i + 1, j + 1] = (p + al[i, j, None] * (P[i, j + 1] - p)
                           + be[i, j, None] * (P[i + 1, j] - p))
    return make_net(P)


def _as3(P: np.ndarray) -> np.ndarray:
    if P.shape[-1] == 3:
        return P
    return np.concatenate([P, np.zeros(P.shape[:-1] + (1,))], axis=-1)




def _ratio(b: np.ndarray, c: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """t such that t c - b is parallel to a, in the least-squares sense:
    t = (b x a).(c x a) / |c x a|^2, which is |b x a| / |c x a| for a planar convex cell.
    Returns (numerator, denominator)."""
    bxa = cross3(b, a)
    cxa = cross3(c, a)
    den = np.einsum("...k,...k->...", cxa, cxa)
    num = np.einsum("...k,...k->...", bxa, cxa)
    return num, den


#: Where parallel-line cutting takes the given ratios: "first" (the seed: first row and
#: column, the rest propagated) or "balanced" (each edge row/column scaled so that its
#: propagated ratios are centred, geometrically, on the given value; parallelism only fixes
#: ratios up to one factor per edge row, so this is as flat and reaches more levels).
PARALLEL_ANCHORS = ("first", "balanced")


def _propagate(first: np.ndarray, num: np.ndarray, den: np.ndarray, level: int,
               what: str, edge_axis: int, anchor: str = "first") -> np.ndarray:
    """Cumulative products of the cell ratios along the propagation axis (axis 1 of the
    (edges, cells) arrays), starting from ``first`` (or centred on it: ``anchor``)."""
    bad = np.argwhere(~(den > 0) | ~np.isfinite(num) | ~np.isfinite(den))
    if len(bad):
        e, c = (int(v) for v in bad[0])
        cell = (e, c) if edge_axis == 0 else (c, e)
        raise GeometryError(
            f"parallel-line cutting, level {level}: cell {cell} is degenerate (an edge is "
            f"parallel to its neighbour or has zero length), the {what} recurrence is undefined"
        )
    r = num / den
    prod = np.ones((first.shape[0], r.shape[1] + 1))
    prod[:, 1:] = np.cumprod(r, axis=1)
    if anchor == "balanced" and np.all(prod > 0):
        # Geometric centre of each row's range: max / target = target / min.
        centre = np.sqrt(prod.max(axis=1) * prod.min(axis=1))
        return first[:, None] * prod / centre[:, None]
    return first[:, None] * prod


def parallel_line_level(P: np.ndarray, lam: float, mu: float, sigma: float, tau: float,
                        level: int = 0, anchor: str = "first"
                        ) -> tuple[sp.csr_matrix, dict[str, np.ndarray]]:
    """One level of parallel-line cutting as one matrix; see :func:`_parallel_line_steps`
    (which documents the recurrences) for the two half-steps."""
    Si, Sj, _, ratios = _parallel_line_steps(P, lam, mu, sigma, tau, level, anchor)
    return (Sj @ Si).tocsr(), ratios


def _parallel_line_steps(
    P: np.ndarray, lam: float, mu: float, sigma: float, tau: float, level: int = 0,
    anchor: str = "first",
) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray, dict[str, np.ndarray]]:
    """One level of parallel-line cutting (Algorithm 18.3.3) of an open (N, M) net.

    Step 1 cuts along i: on the edge (i, i+1) of column j the point near i is at ratio
    s_ij (our ``sigma``, the seed's tau_ij) and the point near i+1 at t_ij (our ``tau`` of
    vertex i+1, the seed's sigma_i+1,j). Column 0 takes the given ``sigma``, ``tau``; the
    other columns follow from the parallelism constraints, derived afresh because both
    lines of the printed (18.3.5) are garbled (KERNEL.md): with a = P_i,j+1 - P_ij,
    a' = P_i+1,j+1 - P_i+1,j, b = P_i+1,j - P_ij, c = P_i+1,j+1 - P_i,j+1,

        s_i,j+1 = s_ij |b x a| / |c x a|,   t_i,j+1 = t_ij |b x a'| / |c x a'|.

    Step 2 cuts the intermediate net Q (2N x M) along j the same way with ``mu``/``lam``
    on row 0 and (18.3.6) (printed correctly) for the other rows. The ratios are taken in
    the least-squares form t = (b x a).(c x a) / |c x a|^2, which equals the above on
    planar convex cells.

    Returns:
        (Si, Sj, Q, ratios): the two half-step CSR matrices of this level for this
        geometry (fine = Sj @ Si @ coarse), the intermediate net Q = Si @ coarse (2N, M, 3)
        and the per-vertex ratio arrays used ("sigma", "tau" on the coarse grid, "mu",
        "lam" on Q).

    Raises:
        ParameterError: a propagated ratio leaves (0, 1) or two cuts of an edge cross
            (naming level, edge and values).
        GeometryError: a degenerate cell.
    """
    P3 = _as3(np.asarray(P, dtype=np.float64))
    N, M = P3.shape[:2]
    # The ratios are scale-invariant: take them from unit-sized copies so that the cross
    # products cannot overflow (or underflow) for extreme coordinates.
    scale = float(np.abs(P3).max()) or 1.0
    Ps = P3 / scale
    # Step 1: along i. Edges (i, i+1) for i < N-1, propagated along j.
    a = Ps[:-1, 1:] - Ps[:-1, :-1]
    a2 = Ps[1:, 1:] - Ps[1:, :-1]
    b = Ps[1:, :-1] - Ps[:-1, :-1]
    c = Ps[1:, 1:] - Ps[:-1, 1:]
    s = _propagate(np.full(N - 1, float(sigma)), *_ratio(b, c, a), level, "sigma", 0, anchor)
    t = _propagate(np.full(N - 1, float(tau)), *_ratio(b, c, a2), level, "tau", 0, anchor)
    sig_v = np.full((N, M), float(sigma))
    tau_v = np.full((N, M), float(tau))
    sig_v[:-1] = s
    tau_v[1:] = t
    _check_axis(tau_v, sig_v, 0, False, level, ("tau", "sigma"), "parallel-line")
    Si = axis_cut_matrix((N, M), 0, tau_v, sig_v, False)
    Q = (Si @ P3.reshape(-1, 3)).reshape(2 * N, M, 3)
    # Step 2: along j on Q. Edges (j, j+1), propagated along i (axis 0 of Q).
    Qs = Q / scale
    aq = Qs[1:, :-1] - Qs[:-1, :-1]
    aq2 = Qs[1:, 1:] - Qs[:-1, 1:]
    bq = Qs[:-1, 1:] - Qs[:-1, :-1]
    cq = Qs[1:, 1:] - Qs[1:, :-1]
    # _propagate wants (edges, cells) with cells along axis 1: transpose.
    m = _propagate(np.full(M - 1, float(mu)), *(x.T for x in _ratio(bq, cq, aq)),
                   level, "mu", 1, anchor).T
    lq = _propagate(np.full(M - 1, float(lam)), *(x.T for x in _ratio(bq, cq, aq2)),
                    level, "lam", 1, anchor).T
    mu_v = np.full((2 * N, M), float(mu))
    lam_v = np.full((2 * N, M), float(lam))
    mu_v[:, :-1] = m
    lam_v[:, 1:] = lq
    _check_axis(lam_v, mu_v, 1, False, level, ("lam", "mu"), "parallel-line",
                grid=" of the intermediate 2N x M net (after the cut along i)")
    Sj = axis_cut_matrix((2 * N, M), 1, lam_v, mu_v, False)
    return Si, Sj, Q, {"sigma": sig_v, "tau": tau_v, "mu": mu_v, "lam": lam_v}


def _budget(n_points: int, what: str) -> None:
    if n_points > MAX_NET_POINTS:
        raise BudgetError(
            f"{what} would make {n_points:,} net points, more than the budget of "
            f"{MAX_NET_POINTS:,}; use fewer levels"
        )


def check_levels(levels: Any, name: str = "levels") -> int:
    """``levels`` as an int: a whole number >= 0 and at most 40.

    Raises:
        ParameterError: not a whole number >= 0 (naming ``name`` and the value).
        BudgetError: over 40 levels (every level multiplies the points by about 4).
    """
    try:
        whole = not isinstance(levels, bool) and float(levels).is_integer() and levels >= 0
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise ParameterError(f"`{name}` must be a whole number >= 0, got {levels!r}")
    if levels > 40:  # 4^40 points: refuse before any size arithmetic on absurd counts
        raise BudgetError(f"`{name}` = {levels:g} levels would exceed any memory budget")
    return int(levels)


def net_refinement_matrix(
    shape: tuple[int, int],
    method: str,
    lam: ParamSpec = 0.25,
    mu: ParamSpec = 0.25,
    sigma: ParamSpec = 0.25,
    tau: ParamSpec = 0.25,
    levels: int = 1,
    levels_i: int | None = None,
    closed_i: bool = False,
    closed_j: bool = False,
    check: bool = False,
) -> tuple[tuple[int, int], list[sp.csr_matrix]]:
    """The per-level matrices of a linear cutting method ("one-way", "cross",
    "affine-frame") on a net of the given shape; they do not depend on the points.

    For "one-way", ``levels`` cuts are made along j, then ``levels_i`` (default
    ``levels``) along i (Algorithm 18.3.1); the parameters' level index counts the cuts
    of each direction separately. With ``check``, warn (once) where a level's ratios
    leave the regions of :func:`check_net_smoothness`.

    Returns:
        (fine_shape, matrices) with ``fine = matrices[-1] @ ... @ matrices[0] @ coarse``:
        one matrix per level for "affine-frame", one per cut for "one-way", and two per
        level (along j, then along i) for "cross".

    Raises:
        ParameterError: unknown method, bad levels, ratios outside (0, 1), crossing cuts.
        BudgetError: the fine net would exceed :data:`MAX_NET_POINTS`.
    """
    if method not in NET_METHODS:
        raise ParameterError(f"unknown net cutting method {method!r}; use one of {NET_METHODS}")
    if method == "parallel-line":
        raise ParameterError("parallel-line cutting depends on the points: use cut_net")
    levels = check_levels(levels)
    h = levels if levels_i is None else check_levels(levels_i, "levels_i")
    N, M = shape
    if method == "one-way":
        _budget(N * M * 2 ** (levels + h), f"{method} cutting with {levels} + {h} levels")
    else:
        _budget(N * M * 4**levels, f"{method} cutting with {levels} levels")
    mats: list[sp.csr_matrix] = []
    cur = (N, M)
    if method == "one-way":
        for lv in range(levels):
            lam_a = _resolve(lam, "lam", lv, cur)
            mu_a = _resolve(mu, "mu", lv, cur)
            _check_axis(lam_a, mu_a, 1, closed_j, lv, ("lam", "mu"), method)
            if check and _check_arrays(method, lv, lam=lam_a, mu=mu_a):
                check = False
            mats.append(axis_cut_matrix(cur, 1, lam_a, mu_a, closed_j))
            cur = (cur[0], 2 * cur[1])
        for lv in range(h):
            tau_a = _resolve(tau, "tau", lv, cur)
            sig_a = _resolve(sigma, "sigma", lv, cur)
            _check_axis(tau_a, sig_a, 0, closed_i, lv, ("tau", "sigma"), method)
            if check and _check_arrays(method, lv, sigma=sig_a, tau=tau_a):
                check = False
            mats.append(axis_cut_matrix(cur, 0, tau_a, sig_a, closed_i))
            cur = (2 * cur[0], cur[1])
        return cur, mats
    for lv in range(levels):
        lam_a, mu_a, sig_a, tau_a = (
            _resolve(spec, nm, lv, cur)
            for spec, nm in ((lam, "lam"), (mu, "mu"), (sigma, "sigma"), (tau, "tau"))
        )
        _check_axis(lam_a, mu_a, 1, closed_j, lv, ("lam", "mu"), method)
        _check_axis(tau_a, sig_a, 0, closed_i, lv, ("tau", "sigma"), method)
        if check and _check_arrays(method, lv, lam_a, mu_a, sig_a, tau_a):
            check = False
        if method == "affine-frame":
            mats.append(affine_frame_net_matrix(cur, lam_a, mu_a, sig_a, tau_a, closed_i, closed_j))
        else:
            # Cross cutting: along j (lam, mu), then along i with the ratios of the vertex
            # each intermediate point came from.
            # (Two half-step matrices: cheaper to apply in turn than to multiply out.)
            mats.append(axis_cut_matrix(cur, 1, lam_a, mu_a, closed_j))
            mid = (cur[0], 2 * cur[1])
            mats.append(
                axis_cut_matrix(mid, 0, _inherit(tau_a, (1,)), _inherit(sig_a, (1,)), closed_i)
            )
        cur = (2 * cur[0], 2 * cur[1])
    return cur, mats


def cut_net(
    net: RectNet,
    method: str = "affine-frame",
    lam: ParamSpec = 0.25,
    mu: ParamSpec = 0.25,
    sigma: ParamSpec = 0.25,
    tau: ParamSpec = 0.25,
    levels: int = 3,
    levels_i: int | None = None,
    check: bool = True,
    tol: float | None = None,
    anchor: str = "first",
) -> RectNet:
    """Refine a net ``levels`` times with one of :data:`NET_METHODS`.

    Args:
        net: the control net.
        method: "one-way", "cross", "parallel-line" or "affine-frame".
        lam, mu, sigma, tau: cutting ratios (:data:`ParamSpec`); see the module docstring
            for their directions. For "parallel-line" they must be numbers or one number
            per level: they are the ratios of the first row/column, the rest propagate.
        levels: refinement levels (for "one-way": cuts along j).
        levels_i: "one-way" only: cuts along i (default ``levels``).
        check: warn (CgdslWarning) outside the convergence / quasi-G1 conditions and, for
            parallel-line cutting, when the net's cells are not planar.
        tol: affine-frame with constant ratios only: refine (at least ``levels`` times)
            until :func:`net_error_bound` of the fine net is <= tol, so every limit point
            is within tol of a vertex of the result; BudgetError if the budget is reached
            first.
        anchor: parallel-line only, one of :data:`PARALLEL_ANCHORS`: "first" (the seed:
            the given ratios on the first row/column) or "balanced" (each edge row's
            propagated ratios centred on the given value: as flat, fewer crossing cuts).

    Returns:
        The fine net (same periodicity).

    Raises:
        ParameterError, GeometryError, BudgetError: as described in the module docstring.
    """
    if not isinstance(net, RectNet):
        net = make_net(net)
    if method not in NET_METHODS:
        raise ParameterError(f"unknown net cutting method {method!r}; use one of {NET_METHODS}")
    levels = check_levels(levels)
    N, M = net.shape
    if anchor not in PARALLEL_ANCHORS:
        raise ParameterError(f"`anchor` must be one of {PARALLEL_ANCHORS}, got {anchor!r}")
    if anchor != "first" and method != "parallel-line":
        raise ParameterError("`anchor` applies to parallel-line cutting only")
    if tol is not None:
        return _cut_to_tolerance(net, method, lam, mu, sigma, tau, levels, float(tol), check)
    if method == "parallel-line":
        if net.closed_i or net.closed_j:
            raise ParameterError(
                "parallel-line cutting needs an open net: its propagated ratios do not close "
                "around a periodic direction"
            )
        _budget(N * M * 4**levels, f"{method} cutting with {levels} levels")
        P = net.points
        if check and P.shape[2] == 3:
            pl = cell_planarity(P)
            if pl.size and pl.max() > _PLANAR_TOL:
                i, j = (int(v) for v in np.unravel_index(np.argmax(pl), pl.shape))
                n_bad = int((pl > _PLANAR_TOL).sum())
                warnings.warn(
                    f"parallel-line cutting assumes planar cells, but {n_bad}"
                    f" of {pl.size} cells are not planar (worst: cell ({i}, {j}), its fourth "
                    f"point is {pl[i, j]:.3g} of the cell size off the plane); the ratios are "
                    "fitted in the least-squares sense and fine cells will not be planar",
                    CgdslWarning,
                    stacklevel=2,
                )
        X = P
        for lv in range(levels):
            vals = [_scalar_level(spec, nm, lv) for spec, nm in
                    ((lam, "lam"), (mu, "mu"), (sigma, "sigma"), (tau, "tau"))]
            if check:
                check_net_smoothness(*vals, method=method, level=lv)
            try:
                _, Sj, Q, _ = _parallel_line_steps(X, *vals, level=lv, anchor=anchor)
            except ParameterError as exc:
                if exc.hint is None:
                    exc.hint = ("propagated ratios grow where cells narrow: try "
                                "anchor=\"balanced\", smaller ratios or fewer levels"
                                if anchor == "first" else
                                "try smaller ratios or fewer levels")
                raise
            n, m = X.shape[:2]
            d = X.shape[2]
            X = (Sj @ Q[..., :d].reshape(-1, d)).reshape(2 * n, 2 * m, d)
        return _frozen_net(X)
    shape, mats = net_refinement_matrix(
        (N, M), method, lam, mu, sigma, tau, levels, levels_i, net.closed_i, net.closed_j,
        check=check,
    )
    X = net.flat()
    for S in mats:
        X = S @ X
    return _frozen_net(X.reshape(shape[0], shape[1], net.dim), net.closed_i, net.closed_j)


def _cut_to_tolerance(net: RectNet, method: str, lam: Any, mu: Any, sigma: Any, tau: Any,
                      levels: int, tol: float, check: bool) -> RectNet:
    if method != "affine-frame" or not all(
        np.ndim(v) == 0 and not callable(v) for v in (lam, mu, sigma, tau)
    ):
        raise ParameterError(
            "`tol` needs affine-frame cutting with constant ratios (the bound of Theorem "
            "18.4.1); give `levels` for the other methods"
        )
    if not (np.isfinite(tol) and tol > 0):
        raise ParameterError(f"`tol` must be a positive number, got {tol}")
    prm = tuple(float(v) for v in (lam, mu, sigma, tau))
    out = cut_net(net, method, *prm, levels=levels, check=check)
    bound = _finite_bound(out, prm)
    B = max(prm[0] + prm[1], prm[2] + prm[3], 1 - prm[0] - prm[1], 1 - prm[2] - prm[3])
    while bound > tol:
        # Predict the levels still needed from the bound's observed rate (never slower
        # than B per level once the twist term has died out) and refuse early, before
        # refining towards a budget that cannot be met.
        nxt = cut_net(out, method, *prm, levels=1, check=False) if out.rows * out.columns * 4 \
            <= MAX_NET_POINTS else None
        if nxt is None:
            need = None
        else:
            nb = _finite_bound(nxt, prm)
            rate = min(max(nb / bound, B), 0.999) if bound > 0 else B
            need = 0 if nb <= tol else int(np.ceil(np.log(tol / nb) / np.log(rate)))
        if nxt is None or nxt.rows * nxt.columns * 4**need > MAX_NET_POINTS:
            raise BudgetError(
                f"affine-frame cutting: tolerance {tol:g} is out of reach within the budget "
                f"of {MAX_NET_POINTS:,} points (bound {bound:.3g} at {out.rows} x "
                f"{out.columns} points); ask for a larger tol"
            )
        out, bound = nxt, nb
    return out


def _finite_bound(net: RectNet, prm: tuple[float, ...]) -> float:
    """:func:`net_error_bound`, refused when it is not a finite number (coordinates so
    large that the squared point differences overflow: no level count follows from it)."""
    with np.errstate(over="ignore", invalid="ignore"):
        bound = float(net_error_bound(net, *prm))
    if not math.isfinite(bound):
        size = float(np.abs(net.points).max())
        raise GeometryError(
            f"affine-frame cutting to a tolerance: the net is too large for its error bound "
            f"(coordinates up to {size:.3g}: the distances between its points overflow); "
            "scale the net down, or give levels instead of tol")
    return bound


def _scalar_level(spec: Any, name: str, level: int) -> float:
    if isinstance(spec, (list, tuple)):
        if level >= len(spec):
            raise ParameterError(
                f"`{name}` gives {len(spec)} per-level values but level {level} needs one"
            )
        spec = spec[level]
    if callable(spec):
        spec = spec(level, np.zeros((1, 1), int), np.zeros((1, 1), int))
    arr = np.asarray(spec, dtype=np.float64)
    if arr.size != 1:
        raise ParameterError(
            f"parallel-line cutting takes one `{name}` per level (the ratio of the first "
            "row/column; the others are propagated), not an array"
        )
    v = float(arr.reshape(-1)[0])
    if not np.isfinite(v):
        raise ParameterError(f"`{name}` is not finite at level {level}: {v}")
    return v






def _check_arrays(method: str, level: int, lam: np.ndarray | None = None,
                  mu: np.ndarray | None = None, sigma: np.ndarray | None = None,
                  tau: np.ndarray | None = None) -> bool:
    """Pointwise :func:`check_net_smoothness` on one level's ratio arrays (the theorems
    assume constant ratios; varying ones are checked vertex by vertex). Warns once, at
    the first vertex outside; returns True if it warned."""
    safe = np.full(1, 0.25)
    lam_, mu_, sig_, tau_ = (safe if a is None else a for a in (lam, mu, sigma, tau))
    lam_, mu_, sig_, tau_ = np.broadcast_arrays(lam_, mu_, sig_, tau_)
    bad = ~omega1_mask(lam_, mu_) | ~omega1_mask(tau_, sig_)
    if method == "affine-frame":
        R, r = lam_ + mu_, sig_ + tau_
        bad |= ~((R < 1) & (r < 1) & omega2_mask(R, r))
    if not bad.any():
        return False
    k = int(np.argmax(bad.ravel()))
    check_net_smoothness(float(lam_.flat[k]), float(mu_.flat[k]), float(sig_.flat[k]),
                         float(tau_.flat[k]), method, level)
    return True
