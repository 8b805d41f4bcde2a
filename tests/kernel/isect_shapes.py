"""Shared test shapes for the intersection tests: exact rational spheres and cylinders,
random bicubic height fields, and converters to OCCT geometry (independent evaluator)."""

from __future__ import annotations

import numpy as np

from cgdsl.kernel.bspline.splines import BSplineCurve, BSplineSurface

W = np.sqrt(0.5)
# Unit circle as a 9-pole rational quadratic (four 90-degree arcs).
CIRCLE = np.array(
    [[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]], dtype=float
)
CIRCLE_W = np.array([1, W, 1, W, 1, W, 1, W, 1])
CIRCLE_KNOTS = [0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1, 1, 1]


def sphere(r: float = 1.0, centre=(0.0, 0.0, 0.0)) -> BSplineSurface:
    """Exact rational biquadratic sphere (u around the axis, v from south to north pole)."""
    mer = np.array([[0, -1], [1, -1], [1, 0], [1, 1], [0, 1]], dtype=float)
    mer_w = np.array([1, W, 1, W, 1])
    pts = np.zeros((9, 5, 3))
    pts[..., 0] = CIRCLE[:, None, 0] * mer[None, :, 0] * r
    pts[..., 1] = CIRCLE[:, None, 1] * mer[None, :, 0] * r
    pts[..., 2] = mer[None, :, 1] * r
    w = CIRCLE_W[:, None] * mer_w[None, :]
    return BSplineSurface(
        2, 2, CIRCLE_KNOTS, [0, 0, 0, 0.5, 0.5, 1, 1, 1], pts + np.asarray(centre), w
    )


def cylinder(r: float, z0: float, z1: float, axis: str = "z") -> BSplineSurface:
    """Exact rational cylinder of radius r along the z (or x) axis from z0 to z1."""
    pts = np.zeros((9, 2, 3))
    for j, z in enumerate((z0, z1)):
        ring = np.c_[CIRCLE * r, np.full(9, z)]
        pts[:, j] = ring if axis == "z" else ring[:, [2, 0, 1]]
    w = np.repeat(CIRCLE_W[:, None], 2, 1)
    return BSplineSurface(2, 1, CIRCLE_KNOTS, [0, 0, 1, 1], pts, w)


def plane_patch(z: float, half: float = 2.0) -> BSplineSurface:
    g = np.array([-half, half])
    u, v = np.meshgrid(g, g, indexing="ij")
    return BSplineSurface(
        1, 1, [0, 0, 1, 1], [0, 0, 1, 1], np.stack([u, v, np.full_like(u, z)], -1)
    )


def height_field(
    rng: np.random.Generator, n: int = 8, amp: float = 0.3, tilt=(0.0, 0.0), offset: float = 0.0
) -> BSplineSurface:
    """A wavy bicubic height field over [0, 1]^2 with n x n poles."""
    g = np.linspace(0, 1, n)
    u, v = np.meshgrid(g, g, indexing="ij")
    z = amp * rng.uniform(-1, 1, (n, n)) + tilt[0] * u + tilt[1] * v + offset
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n - 2)[1:-1], [1.0] * 4]
    return BSplineSurface(3, 3, knots, knots, np.stack([u, v, z], -1))


def bump(height: float = 0.2, n: int = 8) -> BSplineSurface:
    """A flat bicubic patch with a low round bump in the middle."""
    g = np.linspace(0, 1, n)
    u, v = np.meshgrid(g, g, indexing="ij")
    z = height * np.exp(-((u - 0.5) ** 2 + (v - 0.5) ** 2) / 0.03)
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n - 2)[1:-1], [1.0] * 4]
    return BSplineSurface(3, 3, knots, knots, np.stack([u, v, z], -1))


# ------------------------------------------------------------------------------ OCCT


def _occ_knots(knots):
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    vals, mult = np.unique(np.asarray(knots), return_counts=True)
    kv = TColStd_Array1OfReal(1, len(vals))
    km = TColStd_Array1OfInteger(1, len(vals))
    for i, (v, m) in enumerate(zip(vals, mult)):
        kv.SetValue(i + 1, float(v))
        km.SetValue(i + 1, int(m))
    return kv, km


def occ_curve(c: BSplineCurve):
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array1OfPnt
    from OCP.TColStd import TColStd_Array1OfReal

    poles = TColgp_Array1OfPnt(1, len(c.points))
    for i, p in enumerate(c.points):
        q = list(map(float, p)) + [0.0] * (3 - len(p))
        poles.SetValue(i + 1, gp_Pnt(*q))
    kv, km = _occ_knots(c.knots)
    if c.weights is None:
        return Geom_BSplineCurve(poles, kv, km, c.degree)
    w = TColStd_Array1OfReal(1, len(c.points))
    for i, x in enumerate(c.weights):
        w.SetValue(i + 1, float(x))
    return Geom_BSplineCurve(poles, w, kv, km, c.degree)


def occ_surface(s: BSplineSurface):
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt
    from OCP.TColStd import TColStd_Array2OfReal

    nu, nv = s.points.shape[:2]
    poles = TColgp_Array2OfPnt(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            poles.SetValue(i + 1, j + 1, gp_Pnt(*map(float, s.points[i, j])))
    ku, mu = _occ_knots(s.knots_u)
    kv, mv = _occ_knots(s.knots_v)
    if s.weights is None:
        return Geom_BSplineSurface(poles, ku, kv, mu, mv, s.degree_u, s.degree_v)
    w = TColStd_Array2OfReal(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            w.SetValue(i + 1, j + 1, float(s.weights[i, j]))
    return Geom_BSplineSurface(poles, w, ku, kv, mu, mv, s.degree_u, s.degree_v)


def occ_intss_points(s1: BSplineSurface, s2: BSplineSurface, tol: float, per_curve: int = 40):
    """Points sampled on OCCT's GeomAPI_IntSS curves: (k, 3)."""
    from OCP.GeomAPI import GeomAPI_IntSS

    inter = GeomAPI_IntSS(occ_surface(s1), occ_surface(s2), tol)
    pts = []
    for k in range(1, inter.NbLines() + 1):
        c = inter.Line(k)
        a, b = c.FirstParameter(), c.LastParameter()
        for t in np.linspace(a, b, per_curve):
            p = c.Value(float(t))
            pts.append([p.X(), p.Y(), p.Z()])
    return np.array(pts).reshape(-1, 3), inter.NbLines()


def occ_distance_to_surface(s: BSplineSurface, pts: np.ndarray) -> np.ndarray:
    """OCCT point-to-surface distances (independent of our evaluator)."""
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    surf = occ_surface(s)
    out = []
    for p in pts:
        proj = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), surf)
        out.append(proj.LowerDistance() if proj.NbPoints() else np.inf)
    return np.array(out)
