"""The divergence-theorem integrand (P - c) . (P_u x P_v) of an OCCT face, vectorized.

:func:`face_integrand` reads a face's surface once (poles, knots, weights of B-spline
surfaces; the frames of planes, cylinders, cones and extrusions of B-spline curves) and
evaluates the integrand with numpy at arrays of parameter points; other surfaces go
through OCCT's ``D1`` point by point. Each numpy form is checked against ``D1`` on the
face before it is used. :mod:`cgdsl.geometry.step_volume` integrates it.

Must not import cgdsl.grammar or cgdsl.eval.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["Integrand", "basis_functions", "face_integrand"]


class Integrand:
    """f(u, v) = (P - c) . (P_u x P_v) of one face's surface, vectorized over points.

    ``knots_u`` / ``knots_v`` are the parameter values where f may lose smoothness (the
    surface's distinct knots; none for analytic surfaces) and ``order`` the Gauss points
    per span and direction that integrate f exactly, or 0 where no finite rule does.
    """

    def __init__(self, fn: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 knots_u: np.ndarray, knots_v: np.ndarray, order: tuple[int, int],
                 grid: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> None:
        self.fn = fn
        self.knots_u = knots_u
        self.knots_v = knots_v
        self.order = order
        self._grid = grid
        # (d0, du, dv) where f = d0 + du u + dv v (planes): integrable along the boundary
        self.linear: tuple[float, float, float] | None = None

    def __call__(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.fn(np.asarray(u, float), np.asarray(v, float))

    def grid(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """f on the tensor grid u x v, shape (len(u), len(v))."""
        if self._grid is not None:
            return self._grid(u, v)
        U, V = np.meshgrid(u, v, indexing="ij")
        return self(U.reshape(-1), V.reshape(-1)).reshape(U.shape)


def face_integrand(face: Any, c: np.ndarray) -> Integrand:
    """The divergence-theorem integrand of a face about the point ``c``: numpy on the
    poles, knots and weights of B-spline surfaces and on planes (the face's location
    applied), OCCT's ``D1`` point by point on other surfaces. The numpy forms are
    checked against ``D1`` at three points of the face; where they disagree (a surface
    form not foreseen here) the face is evaluated through OCCT."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools
    from OCP.Geom import (
        Geom_BSplineCurve,
        Geom_BSplineSurface,
        Geom_ConicalSurface,
        Geom_CylindricalSurface,
        Geom_Plane,
        Geom_RectangularTrimmedSurface,
        Geom_SurfaceOfLinearExtrusion,
    )
    from OCP.gp import gp_Pnt, gp_Vec

    surf = BRep_Tool.Surface_s(face)  # a located copy where the face has a location
    adaptor = BRepAdaptor_Surface(face)
    P, Du, Dv = gp_Pnt(), gp_Vec(), gp_Vec()

    def occt(u: np.ndarray, v: np.ndarray, mags: list[float] | None = None) -> np.ndarray:
        out = np.empty(len(u))
        for k, (uu, vv) in enumerate(zip(u.tolist(), v.tolist())):
            adaptor.D1(uu, vv, P, Du, Dv)
            n = Du.Crossed(Dv)
            dx, dy, dz = P.X() - c[0], P.Y() - c[1], P.Z() - c[2]
            out[k] = dx * n.X() + dy * n.Y() + dz * n.Z()
            if mags is not None:  # the size of the terms, for a rounding-aware check
                mags.append(float(np.sqrt(dx * dx + dy * dy + dz * dz)) * n.Magnitude())
        return out

    fallback = Integrand(occt, np.zeros(0), np.zeros(0), (0, 0))
    fast: Integrand | None = None
    if isinstance(surf, Geom_BSplineSurface) and not (surf.IsUPeriodic() or surf.IsVPeriodic()):
        fast = _bspline_integrand(surf, c)
    elif isinstance(surf, Geom_Plane):
        pos = surf.Position()
        o = np.array(pos.Location().Coord()) - c
        ex, ey = np.array(pos.XDirection().Coord()), np.array(pos.YDirection().Coord())
        n = np.cross(ex, ey)
        d0, du, dv = float(o @ n), float(ex @ n), float(ey @ n)

        def plane(u: np.ndarray, v: np.ndarray) -> np.ndarray:
            return d0 + du * u + dv * v

        fast = Integrand(plane, np.zeros(0), np.zeros(0), (1, 1))
        fast.linear = (d0, du, dv)
    else:
        basis = surf
        while isinstance(basis, Geom_RectangularTrimmedSurface):
            basis = basis.BasisSurface()  # same parametrization
        if isinstance(basis, Geom_CylindricalSurface):
            fast = _cone_integrand(basis, c, basis.Radius(), 0.0)
        elif isinstance(basis, Geom_ConicalSurface):
            fast = _cone_integrand(basis, c, basis.RefRadius(), basis.SemiAngle())
        elif isinstance(basis, Geom_SurfaceOfLinearExtrusion):
            curve = basis.BasisCurve()
            if isinstance(curve, Geom_BSplineCurve) and not curve.IsPeriodic():
                fast = _extrusion_integrand(curve, np.array(basis.Direction().Coord()), c)
    if fast is None:
        return fallback
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    us = np.array([u0, 0.3 * u0 + 0.7 * u1, 0.5 * (u0 + u1)])
    vs = np.array([0.6 * v0 + 0.4 * v1, 0.5 * (v0 + v1), 0.1 * v0 + 0.9 * v1])
    mags: list[float] = []
    ref, got = occt(us, vs, mags), fast(us, vs)
    scale = max(mags) or 1.0
    return fast if float(np.abs(ref - got).max()) <= 1e-9 * scale else fallback


def _cone_integrand(surf: Any, c: np.ndarray, radius: float, angle: float) -> Integrand:
    """OCCT's cone P = O + (r + v sin a)(cos u X + sin u Y) + v cos a Z (a cylinder is
    a = 0): trigonometric in u (no exact finite rule: breaks every pi / 4 for the
    converging rules), quadratic in v."""
    pos = surf.Position()
    o = np.array(pos.Location().Coord()) - c
    X, Y = np.array(pos.XDirection().Coord()), np.array(pos.YDirection().Coord())
    Z = np.array(pos.Direction().Coord())
    sa, ca = np.sin(angle), np.cos(angle)

    def fn(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        cu, su = np.cos(u)[:, None], np.sin(u)[:, None]
        radial = cu * X + su * Y
        rho = (radius + v * sa)[:, None]
        P = o + rho * radial + (v * ca)[:, None] * Z
        Pu = rho * (-su * X + cu * Y)
        Pv = sa * radial + ca * Z
        return np.einsum("mx,mx->m", P, np.cross(Pu, Pv))

    quarter = np.pi / 4
    return Integrand(fn, quarter * np.arange(-16, 33), np.zeros(0), (0, 0))


def _extrusion_integrand(curve: Any, D: np.ndarray, c: np.ndarray) -> Integrand:
    """P = C(u) + v D for a non-periodic B-spline curve C: f = (C - c) . (C' x D), the
    same for every v; degree 2d - 1 in u on a polynomial span."""
    d = curve.Degree()
    n = curve.NbPoles()
    Hc = np.empty((n, 4))
    Hc[:, :3] = np.array([curve.Pole(i).Coord() for i in range(1, n + 1)]) - c
    rational = bool(curve.IsRational())
    Hc[:, 3] = [curve.Weight(i) for i in range(1, n + 1)] if rational else 1.0
    Hc[:, :3] *= Hc[:, 3:]
    k = np.array([curve.Knot(i) for i in range(1, curve.NbKnots() + 1)])
    t = np.repeat(k, [curve.Multiplicity(i) for i in range(1, curve.NbKnots() + 1)])

    def fn(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        span, N, dN = basis_functions(t, d, u)
        W = Hc[span[:, None] - d + np.arange(d + 1)]  # (m, d+1, 4)
        A = np.einsum("mi,mix->mx", N, W)
        Au = np.einsum("mi,mix->mx", dN, W)
        w = A[:, 3:]
        C = A[:, :3] / w
        Cu = (Au[:, :3] - C * Au[:, 3:]) / w
        return np.einsum("mx,mx->m", C + v[:, None] * D, np.cross(Cu, D))

    return Integrand(fn, k, np.zeros(0), (0, 0) if rational else (d, 1))


def _bspline_integrand(surf: Any, c: np.ndarray) -> Integrand:
    """numpy evaluation of a non-periodic ``Geom_BSplineSurface``'s integrand."""
    nu, nv = surf.NbUPoles(), surf.NbVPoles()
    p, q = surf.UDegree(), surf.VDegree()
    pole = surf.Pole
    H = np.empty((nu, nv, 4))
    H[:, :, :3] = np.array(
        [[pole(i, j).Coord() for j in range(1, nv + 1)] for i in range(1, nu + 1)]
    ) - c
    rational = bool(surf.IsURational() or surf.IsVRational())
    if rational:
        weight = surf.Weight
        H[:, :, 3] = [[weight(i, j) for j in range(1, nv + 1)] for i in range(1, nu + 1)]
        H[:, :, :3] *= H[:, :, 3:]
    else:
        H[:, :, 3] = 1.0
    ku = np.array([surf.UKnot(i) for i in range(1, surf.NbUKnots() + 1)])
    kv = np.array([surf.VKnot(i) for i in range(1, surf.NbVKnots() + 1)])
    tu = np.repeat(ku, [surf.UMultiplicity(i) for i in range(1, surf.NbUKnots() + 1)])
    tv = np.repeat(kv, [surf.VMultiplicity(i) for i in range(1, surf.NbVKnots() + 1)])

    def fn(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        su, Nu, dNu = basis_functions(tu, p, u)
        sv, Nv, dNv = basis_functions(tv, q, v)
        iu = su[:, None] - p + np.arange(p + 1)  # (m, p+1)
        iv = sv[:, None] - q + np.arange(q + 1)
        W = H[iu[:, :, None], iv[:, None, :]]  # (m, p+1, q+1, 4)
        A = np.einsum("mi,mj,mijx->mx", Nu, Nv, W)
        Au = np.einsum("mi,mj,mijx->mx", dNu, Nv, W)
        Av = np.einsum("mi,mj,mijx->mx", Nu, dNv, W)
        w = A[:, 3:]
        X = A[:, :3] / w
        Xu = (Au[:, :3] - X * Au[:, 3:]) / w
        Xv = (Av[:, :3] - X * Av[:, 3:]) / w
        return np.einsum("mx,mx->m", X, np.cross(Xu, Xv))

    def grid(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        Bu, dBu = _dense_basis(tu, p, u, nu)
        Bv, dBv = _dense_basis(tv, q, v, nv)
        T, dT = Bu @ H.reshape(nu, -1), dBu @ H.reshape(nu, -1)  # (a, nv * 4)
        T, dT = T.reshape(len(u), nv, 4), dT.reshape(len(u), nv, 4)
        A = np.einsum("ajx,bj->abx", T, Bv)
        Au = np.einsum("ajx,bj->abx", dT, Bv)
        Av = np.einsum("ajx,bj->abx", T, dBv)
        w = A[..., 3:]
        X = A[..., :3] / w
        Xu = (Au[..., :3] - X * Au[..., 3:]) / w
        Xv = (Av[..., :3] - X * Av[..., 3:]) / w
        return np.einsum("abx,abx->ab", X, np.cross(Xu, Xv))

    # (P - c) . (P_u x P_v): degree 3p - 1 in u on a polynomial span
    order = (0, 0) if rational else ((3 * p) // 2 + 1, (3 * q) // 2 + 1)
    return Integrand(fn, ku, kv, order, grid)


def _dense_basis(
    t: np.ndarray, p: int, x: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Dense (len(x), n) matrices of the basis functions and their derivatives at x."""
    span, N, dN = basis_functions(t, p, x)
    rows = np.repeat(np.arange(len(x)), p + 1)
    cols = (span[:, None] - p + np.arange(p + 1)).reshape(-1)
    B = np.zeros((len(x), n))
    dB = np.zeros((len(x), n))
    B[rows, cols] = N.reshape(-1)
    dB[rows, cols] = dN.reshape(-1)
    return B, dB


def basis_functions(
    t: np.ndarray, p: int, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(span, N, dN) at the points x for the flat knot vector t and degree p: N[m, k]
    and dN[m, k] the value and derivative of basis function span[m] - p + k (the
    kernel's vectorized local basis)."""
    from cgdsl.kernel.bspline.splines import local_basis

    span, (N, dN) = local_basis(t, p, x, 1)
    return span, N, dN
