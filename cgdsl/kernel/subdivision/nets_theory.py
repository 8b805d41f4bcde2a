"""The smoothness regions, limit points and error bounds of rectangular-net cutting (18.3-18.4).

The regions Omega_1 / Omega_2 of the cutting ratios in which the limit surface is
smooth (:func:`check_net_smoothness`), the exact limit points and normals of the
constant-ratio schemes (:func:`net_limit_points`, :func:`net_limit_normals`), the
a-priori distance bound of the refined net to its limit (:func:`net_error_bound`) and
the exact B-spline form of Chaikin nets (:func:`chaikin_net_bspline`).

Pure numpy; imports only :mod:`cgdsl.errors` and :mod:`.topology` (:class:`.nets.RectNet`
for type hints only).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from cgdsl.errors import CgdslWarning, GeometryError, ParameterError

if TYPE_CHECKING:
    from cgdsl.kernel.subdivision.nets import RectNet



__all__ = [
    "net_limit_points",
    "net_limit_normals",
    "check_net_smoothness",
    "in_omega1",
    "in_omega2",
    "net_differences",
    "net_error_bound",
    "chaikin_net_bspline",
]


# Region boundaries are decided with this slack so that ratios typed as 1/3 count as
# lying on the line (a closed boundary is then inside, an open one outside).
EDGE_EPS = 1e-12


def omega1_mask(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Where the ratio pairs (x, y) lie in the smoothness region Omega_1 (18.3), elementwise."""
    e = EDGE_EPS
    return (x > 0) & (x < 1) & (y > 0) & (y < 1) & (x + 2 * y <= 1 + e) & (y + 2 * x <= 1 + e)


def omega2_mask(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Where the pairs (R, r) lie in the region Omega_2 of affine-frame cutting, elementwise."""
    e = EDGE_EPS
    return ((x > 0) & (x < 1) & (y > 0) & (y < 1) & (x < 2 * (1 - y) - e)
            & (y < 2 * (1 - x) - e))


def cross3(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cross product of (..., 3) arrays (componentwise: np.cross is slow on big arrays)."""
    u0, u1, u2 = u[..., 0], u[..., 1], u[..., 2]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0], axis=-1)


def in_omega1(x: float, y: float) -> bool:
    """(18.4.20): 0 < x, y < 1, x + 2y <= 1, y + 2x <= 1 (closed on the lines)."""
    return bool(omega1_mask(np.float64(x), np.float64(y)))


def in_omega2(x: float, y: float) -> bool:
    """(18.4.21): 0 < x, y < 1, x < 2 (1 - y), y < 2 (1 - x) (open)."""
    return bool(omega2_mask(np.float64(x), np.float64(y)))


def check_net_smoothness(lam: float, mu: float, sigma: float, tau: float,
                         method: str = "affine-frame", level: int | None = None) -> bool:
    """Warn (CgdslWarning) when constant ratios leave the regions of Section 18.4.

    affine-frame: Theorem 18.4.1 (lam + mu < 1, sigma + tau < 1: convergence) and
    Theorem 18.4.3 (quasi-G1 iff (lam, mu), (tau, sigma) in Omega_1 (18.4.20) and
    (lam + mu, sigma + tau) in Omega_2 (18.4.21)). The tensor-product methods (one-way,
    cross, parallel-line) are G1 where each curve direction is: (lam, mu) and
    (tau, sigma) in Omega_1, the closure of the curve region (18.2.22).

    Returns:
        True when inside (no warning).
    """
    at = "" if level is None else f" at level {level}"
    R, r = lam + mu, sigma + tau
    msgs = []
    if method == "affine-frame" and not (R < 1 and r < 1):
        msgs.append(
            f"lam + mu = {R:.6g}, sigma + tau = {r:.6g}: Theorem 18.4.1 needs both < 1 for "
            "the nets to converge"
        )
    if not in_omega1(lam, mu):
        msgs.append(f"(lam, mu) = ({lam:.6g}, {mu:.6g}) is outside Omega_1 (18.4.20): "
                    "x + 2y <= 1 and y + 2x <= 1")
    if not in_omega1(tau, sigma):
        msgs.append(f"(tau, sigma) = ({tau:.6g}, {sigma:.6g}) is outside Omega_1 (18.4.20): "
                    "x + 2y <= 1 and y + 2x <= 1")
    if method == "affine-frame" and not in_omega2(R, r):
        msgs.append(f"(lam + mu, sigma + tau) = ({R:.6g}, {r:.6g}) is outside Omega_2 "
                    "(18.4.21): x < 2(1 - y) and y < 2(1 - x)")
    if msgs:
        warnings.warn(
            f"{method} cutting{at}: the surface may not be (quasi-)G1: " + "; ".join(msgs),
            CgdslWarning,
            stacklevel=3,
        )
        return False
    return True


def net_cells(net: RectNet) -> tuple[np.ndarray, ...]:
    """The four corner arrays (p00, p01, p10, p11) of every cell of ``net`` (wrapping where
    closed), shared by the limit formulas here and the volume in :mod:`.nets`."""
    P = net.points
    N, M = net.shape
    ci = np.arange(N if net.closed_i else N - 1)
    cj = np.arange(M if net.closed_j else M - 1)
    I, J = np.meshgrid(ci, cj, indexing="ij")
    return P[I, J], P[I, (J + 1) % M], P[(I + 1) % N, J], P[(I + 1) % N, (J + 1) % M]


def _const(lam: float, mu: float, sigma: float, tau: float) -> None:
    for v, nm in ((lam, "lam"), (mu, "mu"), (sigma, "sigma"), (tau, "tau")):
        if not (np.ndim(v) == 0 and np.isfinite(v) and 0 < v < 1):
            raise ParameterError(
                f"the exact limit formulas of Section 18.4 need constant ratios in (0, 1); "
                f"`{nm}` = {v!r}"
            )
    if lam + mu >= 1 or sigma + tau >= 1:
        raise ParameterError(
            f"Theorem 18.4.2 needs lam + mu < 1 and sigma + tau < 1, got {lam + mu:.6g} and "
            f"{sigma + tau:.6g}"
        )


def net_limit_points(net: RectNet, lam: float = 0.25, mu: float = 0.25, sigma: float = 0.25,
                     tau: float = 0.25) -> np.ndarray:
    """Exact limit point of every cell (Theorem 18.4.2, (18.4.7)) for constant ratios:

        P*_ij = (tau lam P_ij + tau mu P_i,j+1 + sigma lam P_i+1,j + sigma mu P_i+1,j+1)
                / ((tau + sigma)(lam + mu)).

    Valid for affine-frame cutting and (the fixed point of the tensor product of the two
    curve rules) for cross and one-way cutting. Returns (cells_i, cells_j, d).
    """
    _const(lam, mu, sigma, tau)
    p00, p01, p10, p11 = net_cells(net)
    return (tau * lam * p00 + tau * mu * p01 + sigma * lam * p10 + sigma * mu * p11) / (
        (tau + sigma) * (lam + mu)
    )


def net_limit_normals(net: RectNet, lam: float = 0.25, mu: float = 0.25, sigma: float = 0.25,
                      tau: float = 0.25) -> np.ndarray:
    """Unit normal of the limit surface at each cell's limit point (Theorem 18.4.4):
    T1 x T2 / |T1 x T2| with (18.4.25)

        T1 = tau (P_i,j+1 - P_ij) - sigma (P_i+1,j - P_i+1,j+1),
        T2 = mu (P_i+1,j+1 - P_i,j+1) - lam (P_ij - P_i+1,j).

    Needs 3D nets and ratios in the quasi-G1 region (warns otherwise). Returns
    (cells_i, cells_j, 3).

    Raises:
        GeometryError: a cell whose T1 x T2 vanishes (degenerate cell).
    """
    _const(lam, mu, sigma, tau)
    if net.dim != 3:
        raise GeometryError("limit normals need a 3D net")
    check_net_smoothness(lam, mu, sigma, tau, "affine-frame")
    scale = float(np.abs(net.points).max()) or 1.0
    p00, p01, p10, p11 = (p / scale for p in net_cells(net))  # directions only: unit size
    T1 = tau * (p01 - p00) - sigma * (p10 - p11)
    T2 = mu * (p11 - p01) - lam * (p00 - p10)
    n = cross3(T1, T2)
    ln = np.linalg.norm(n, axis=-1)
    bad = np.argwhere(ln <= 1e-300)
    if len(bad):
        i, j = (int(v) for v in bad[0])
        raise GeometryError(f"cell ({i}, {j}) is degenerate: its limit tangents are parallel")
    return n / ln[..., None]


def net_differences(net: RectNet) -> tuple[float, float]:
    """(Delta, nabla) of (18.4.4)/(18.4.5): the longest net edge and the largest twist
    |P_i+1,j+1 - P_i+1,j - P_i,j+1 + P_ij| (periodic directions wrap)."""
    P = net.points
    d1 = np.diff(P, axis=0)
    d2 = np.diff(P, axis=1)
    if net.closed_i:
        d1 = np.concatenate([d1, P[:1] - P[-1:]], axis=0)
    if net.closed_j:
        d2 = np.concatenate([d2, P[:, :1] - P[:, -1:]], axis=1)
    delta = max(float(np.linalg.norm(d1, axis=-1).max()), float(np.linalg.norm(d2, axis=-1).max()))
    p00, p01, p10, p11 = net_cells(net)
    nabla = float(np.linalg.norm(p11 - p10 - p01 + p00, axis=-1).max())
    return delta, nabla


def net_error_bound(net: RectNet, lam: float = 0.25, mu: float = 0.25, sigma: float = 0.25,
                    tau: float = 0.25) -> float:
    """A guaranteed bound on how far affine-frame cutting with constant ratios moves any
    point from the vertex of ``net`` it descends from: every point of every finer net, and
    so every point of the limit surface, lies within this distance of its ancestor vertex.

    From the recurrences of Theorem 18.4.1's proof, Delta_k+1 <= B (Delta_k + nabla_k) and
    nabla_k+1 <= C nabla_k with B = max(lam+mu, sigma+tau, 1-lam-mu, 1-sigma-tau) and
    C = max(lam+mu, sigma+tau, |1-lam-mu-sigma-tau|), and a step of at most
    s Delta_k, s = max(lam, mu) + max(sigma, tau) (the new point P + a (P' - P) + b (P'' - P)),
    summing the geometric series:

        E = s / (1 - B) * (Delta + B nabla / (1 - C)).

    (The seed's own statement, 4 Delta_k in (18.4.6), rests on a sloppy convex-hull step;
    this one follows the ancestor chain.) The recurrences are checked in the tests.
    """
    _const(lam, mu, sigma, tau)
    B = max(lam + mu, sigma + tau, 1 - lam - mu, 1 - sigma - tau)
    C = max(lam + mu, sigma + tau, abs(1 - lam - mu - sigma - tau))
    step = max(lam, mu) + max(sigma, tau)
    delta, nabla = net_differences(net)
    return step / (1 - B) * (delta + B * nabla / (1 - C))


def chaikin_net_bspline(net: RectNet) -> Any:
    """The exact limit of cross (or one-way) cutting with Chaikin ratios (all 1/4): a
    uniform biquadratic B-spline surface (a kernel ``BSplineSurface``, for exact STEP).

    Each cut is midpoint knot insertion, so the limit is the B-spline of the net with
    uniform knots. An open direction uses the boundary rule P_-1 = P_0: the polygon with
    doubled end points (P_0, P_0, P_1, .., P_n-1, P_n-1), whose first and last spans are
    the straight pieces from P_0 towards (P_0 + P_1) / 2; a closed direction wraps two
    points. Knots are 0, 1, 2, ...; the domain is [2, n + 2] in each direction (n points).
    The limit point (18.4.7) of cell (i, j) is at the knots (i + 3, j + 3) of an open net,
    (i + 2, j + 2) of a closed one.
    """
    from cgdsl.kernel.bspline.splines import BSplineSurface

    if net.dim != 3:
        raise GeometryError("the exact B-spline form needs a 3D net")
    P = net.points
    idx = []
    for n, closed in ((P.shape[0], net.closed_i), (P.shape[1], net.closed_j)):
        idx.append(np.arange(n + 2) % n if closed else np.r_[0, np.arange(n), n - 1])
    ctrl = P[idx[0]][:, idx[1]]
    ku = np.arange(ctrl.shape[0] + 3, dtype=np.float64)
    kv = np.arange(ctrl.shape[1] + 3, dtype=np.float64)
    return BSplineSurface(2, 2, ku, kv, ctrl)
