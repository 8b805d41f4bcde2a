"""Volumes of exact OCCT solids, for the build report and the tests.

:func:`exact_volume` is what the STEP report gives: the divergence-theorem integral of
the exact faces (:func:`quadrature_volume`: exact tensor Gauss rules on whole-rectangle
faces, Green's theorem on trimmed planes, a triangle rule with boundary slivers on the
other trimmed faces), always confirmed by a second, independent integration (OCCT's
adaptive ``BRepGProp``, or our triangle rule). :func:`tessellated_volume` is the plain
divergence-theorem volume of a BRepMesh tessellation with its error bound.

Must not import cgdsl.grammar or cgdsl.eval.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from cgdsl.errors import ExportError
from cgdsl.geometry.step_integrands import Integrand, face_integrand

__all__ = ["exact_volume", "quadrature_volume", "tessellated_volume"]


def exact_volume(shape: Any, eps: float = 1e-7) -> float:
    """Enclosed volume, always confirmed by a second, independent integration.

    Where every face has an exact or converged rule of its own (:func:`_quadrature`
    without a triangulation: whole-rectangle B-spline, plane, cylinder and extrusion
    faces, trimmed planes), that value is reported when OCCT's adaptive integration at
    a loose 1e-4 (a few ms) agrees to 1e-5, or else our triangulation rule (independent
    of the exact rules) agrees to 1e-6. Otherwise, as before: OCCT's adaptive
    integration at ``eps`` where our quadrature confirms it to 1e-6, else that
    quadrature on a finer triangulation.

    OCCT's adaptive ``BRepGProp`` integration is accurate to 1e-9 on exact rational
    tori and spheres, where the fixed-order default is ~0.1 % off; but on prisms with
    B-spline sides it was measured 12 % off (an extruded Chaikin outline: 186.9 for
    166.67) and, on the cam demo, 15680.5 / 15655.3 for eps 1e-7 / 1e-9 against the
    15678.66 of its exact outline. The triangulation rule integrates the exact
    surfaces over their parameter-plane triangulations with the boundary slivers
    added: on the cam 1.6e-9 off at a deflection of 1e-3 of its size, on the exact
    rational sphere 3e-12; the exact rules are exact to rounding (the sphere: 3e-16).
    """
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    def adaptive(tol: float) -> float:
        props = GProp_GProps()
        BRepGProp.VolumeProperties_s(shape, props, tol)
        return float(props.Mass())

    coarse, meshed = _quadrature(shape, 1e-3)
    if not meshed:
        if abs(adaptive(1e-4) - coarse) <= 1e-5 * abs(coarse):
            return coarse
        tri, _ = _quadrature(shape, 1e-3, exact_rules=False)
        if abs(tri - coarse) <= 1e-6 * abs(coarse):
            return coarse
        coarse, meshed = tri, True  # the two rules disagree: the triangulation's way
    occt = adaptive(eps)
    if abs(occt - coarse) <= 1e-6 * abs(coarse):
        return occt
    return _quadrature(shape, 3e-4, exact_rules=False)[0]


# Dunavant's 7-point rule on a triangle (exact for polynomials of degree 5): barycentric
# coordinates and weights (summing to 1).
_A1, _B1, _W1 = 0.059715871789770, 0.470142064105115, 0.132394152788506
_A2, _B2, _W2 = 0.797426985353087, 0.101286507323456, 0.125939180544827
_GAUSS_BARY = np.array(
    [[1 / 3, 1 / 3, 1 / 3],
     [_A1, _B1, _B1], [_B1, _A1, _B1], [_B1, _B1, _A1],
     [_A2, _B2, _B2], [_B2, _A2, _B2], [_B2, _B2, _A2]]
)
_GAUSS_W = np.array([0.225, _W1, _W1, _W1, _W2, _W2, _W2])


def quadrature_volume(shape: Any, rel_deflection: float = 1e-3) -> float:
    """Enclosed volume by the divergence theorem (see :func:`_quadrature`)."""
    return _quadrature(shape, rel_deflection)[0]


def _quadrature(
    shape: Any, rel_deflection: float, exact_rules: bool = True
) -> tuple[float, bool]:
    """(volume, whether a triangulation was used); ``exact_rules`` False: every face
    on its triangulation.

    Enclosed volume by the divergence theorem, V = 1/3 sum over faces of the integral
    of P . (P_u x P_v) du dv, the EXACT surfaces evaluated at every quadrature point.

    A face whose domain is a whole parameter rectangle (the B-spline faces of a
    subdivision surface, split or not) is integrated by tensor Gauss-Legendre rules on
    the knot spans: exact for polynomial B-splines (the integrand has degree 3p - 1 in
    each direction), checked against a higher-order rule on rational ones. Other faces
    (trimmed by booleans or profiles) use a degree-5 rule on each triangle of their
    parameter-plane triangulation (BRepMesh, deflection ``rel_deflection`` of the size),
    with the slivers between the triangulation's polygon and the p-curves added
    (:func:`_boundary_slivers`); trimmed planes by Green's theorem on their p-curves
    (:func:`_plane_integral`). B-spline and plane faces are evaluated with numpy from
    the surface's own poles, knots and weights (spot-checked against OCCT's D1 on each
    face), others point by point through OCCT.
    """
    from OCP.Bnd import Bnd_Box
    from OCP.BRep import BRep_Tool
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    size = float(np.hypot.reduce([x1 - x0, y1 - y0, z1 - z0]))
    # Integrate about the box centre: the integrand P . n is then O(size), not O(offset).
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2])
    faces = []
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        faces.append(TopoDS.Face_s(explorer.Current()))
        explorer.Next()
    integrands = [face_integrand(face, c) for face in faces]
    rects = [_natural_rectangle(face) for face in faces]
    exact = [
        None if not exact_rules
        else _rectangle_integral(f, rect) if rect is not None
        else _plane_integral(face, f.linear) if f.linear is not None
        else None
        for face, f, rect in zip(faces, integrands, rects)
    ]
    meshed = any(e is None for e in exact)
    if meshed:
        BRepMesh_IncrementalMesh(shape, max(rel_deflection * size, 1e-6), False, 0.5, True)
    total = 0.0
    for face, f, face_integral in zip(faces, integrands, exact):
        if face_integral is None:
            tri = BRep_Tool.Triangulation_s(face, TopLoc_Location())
            if tri is None or not tri.HasUVNodes():
                BRepMesh_IncrementalMesh(face, max(rel_deflection * size, 1e-6), False, 0.5, True)
                tri = BRep_Tool.Triangulation_s(face, TopLoc_Location())
            if tri is None or not tri.HasUVNodes():
                raise ExportError("exact STEP: OCCT could not tessellate a face for its volume")
            face_integral = _triangulation_integral(face, tri, f)
        face_integral /= 3.0
        total += -face_integral if face.Orientation() == TopAbs_REVERSED else face_integral
    return total, meshed


def _triangulation_integral(face: Any, tri: Any, f: Integrand) -> float:
    """The integral of ``f`` over a face's parameter-plane triangulation plus the slivers
    between its boundary chords and the p-curves."""
    uv = np.array([tri.UVNode(i).Coord() for i in range(1, tri.NbNodes() + 1)])
    t = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)]) - 1
    a, b, d = uv[t[:, 0]], uv[t[:, 1]], uv[t[:, 2]]
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1])
                        - (b[:, 1] - a[:, 1]) * (d[:, 0] - a[:, 0]))
    pts = np.einsum("qk,tkj->tqj", _GAUSS_BARY, np.stack([a, b, d], axis=1))
    vals = f(pts[..., 0].reshape(-1), pts[..., 1].reshape(-1)).reshape(pts.shape[:2])
    return float(np.sum(area * (vals @ _GAUSS_W))) + _boundary_slivers(face, tri, uv, f)


# Gauss-Legendre nodes and weights on [0, 1] (3 points: exact for degree 5).
_GL_X = np.array([0.5 - 0.5 * np.sqrt(0.6), 0.5, 0.5 + 0.5 * np.sqrt(0.6)])
_GL_W = np.array([5 / 18, 8 / 18, 5 / 18])


def _boundary_slivers(face: Any, tri: Any, uv: np.ndarray, f: Integrand) -> float:
    """The integral of P . (P_u x P_v) over the slivers between each boundary segment of
    the parameter-plane triangulation (a chord between two boundary nodes) and the
    p-curve it stands for, signed: positive where the face's domain reaches past the
    chord. A face lies to the left of its edges (in its own orientation) in the
    parameter plane, so a p-curve bulging to the left of the chord removes area.

    Without it the triangulation's polygon is the domain and the volume error falls
    only linearly with the deflection (a torus minus a cylinder: 3e-5 of the volume at
    1e-3, still 4e-6 at 3e-5); with it the rule is high-order on trimmed faces too.
    """
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    fwd = TopoDS.Face_s(face.Oriented(TopAbs_FORWARD))
    total = 0.0
    scale = float(np.ptp(uv, axis=0).max()) or 1.0
    explorer = TopExp_Explorer(fwd, TopAbs_EDGE)
    while explorer.More():
        edge = TopoDS.Edge_s(explorer.Current())
        explorer.Next()
        if BRep_Tool.Degenerated_s(edge):
            continue
        poly = BRep_Tool.PolygonOnTriangulation_s(edge, tri, TopLoc_Location())
        pc = BRep_Tool.CurveOnSurface_s(edge, fwd, 0.0, 0.0)
        if poly is None or pc is None or not poly.HasParameters():
            continue
        nodes = np.array([poly.Node(i) for i in range(1, poly.NbNodes() + 1)]) - 1
        ts = np.array([poly.Parameter(i) for i in range(1, poly.NbNodes() + 1)])
        chord = uv[nodes]
        ends = np.array([pc.Value(t).Coord() for t in ts.tolist()])
        if np.abs(chord - ends).max() > 1e-6 * scale:
            continue  # the other side of a seam: its nodes belong to the other p-curve
        sign = -1.0 if edge.Orientation() == TopAbs_REVERSED else 1.0
        # segments k, Gauss points s along the chord, Gauss points tau chord -> curve
        t0, t1 = ts[:-1], ts[1:]
        tq = t0[:, None] + _GL_X[None, :] * (t1 - t0)[:, None]  # (k, s)
        flat = tq.reshape(-1).tolist()
        q = np.array([pc.Value(t).Coord() for t in flat]).reshape(*tq.shape, 2)
        dq = np.array([pc.DN(t, 1).Coord() for t in flat]).reshape(*tq.shape, 2)
        a, b = chord[:-1], chord[1:]
        m = a[:, None, :] + _GL_X[None, :, None] * (b - a)[:, None, :]  # (k, s, 2)
        delta = q - m  # chord -> curve at this s
        ds_c = (b - a)[:, None, :]
        ds_q = dq * (t1 - t0)[:, None, None]
        tau = _GL_X[None, None, :, None]
        pts = m[:, :, None, :] + tau * delta[:, :, None, :]  # (k, s, tau, 2)
        qs = (1 - tau) * ds_c[:, :, None, :] + tau * ds_q[:, :, None, :]  # dQ/ds
        jac = qs[..., 0] * delta[:, :, None, 1] - qs[..., 1] * delta[:, :, None, 0]
        vals = f(pts[..., 0].reshape(-1), pts[..., 1].reshape(-1)).reshape(jac.shape)
        w = _GL_W[:, None] * _GL_W[None, :]
        # left of the travel direction is inside: bulging left removes area
        total -= sign * float(np.einsum("kst,st->", vals * jac, w))
    return total


def _natural_rectangle(face: Any) -> tuple[float, float, float, float] | None:
    """(u0, u1, v0, v1) when the face's domain is that whole parameter rectangle: one
    wire of straight axis-parallel p-curves on the rectangle's sides enclosing its full
    area (a natural face, or one split along iso-lines); else None (trimmed)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools
    from OCP.Geom2d import Geom2d_BSplineCurve, Geom2d_Line, Geom2d_TrimmedCurve
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FORWARD, TopAbs_REVERSED, TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    fwd = TopoDS.Face_s(face.Oriented(TopAbs_FORWARD))
    wires = TopExp_Explorer(fwd, TopAbs_WIRE)
    wires.Next()
    if wires.More():
        return None
    u0, u1, v0, v1 = BRepTools.UVBounds_s(fwd)
    du, dv = u1 - u0, v1 - v0
    if not (du > 0 and dv > 0):
        return None
    eps = 1e-9
    area = 0.0
    explorer = TopExp_Explorer(fwd, TopAbs_EDGE)
    while explorer.More():
        edge = TopoDS.Edge_s(explorer.Current())
        explorer.Next()
        pc = BRep_Tool.CurveOnSurface_s(edge, fwd, 0.0, 0.0)
        first, last = BRep_Tool.Range_s(edge, fwd)
        (a0, b0), (a1, b1) = pc.Value(first).Coord(), pc.Value(last).Coord()
        while isinstance(pc, Geom2d_TrimmedCurve):
            pc = pc.BasisCurve()
        if isinstance(pc, Geom2d_Line):
            a, b = np.array([a0, a1]), np.array([b0, b1])
        elif isinstance(pc, Geom2d_BSplineCurve):  # sewing merges segments into these
            a, b = np.array([pc.Pole(i).Coord() for i in range(1, pc.NbPoles() + 1)]).T
        else:
            return None
        # the whole curve on one side line (a B-spline inside its poles' hull)
        on_u = np.ptp(a) <= eps * du and min(abs(a0 - u0), abs(a0 - u1)) <= eps * du
        on_v = np.ptp(b) <= eps * dv and min(abs(b0 - v0), abs(b0 - v1)) <= eps * dv
        if not (on_u or on_v):
            return None
        if edge.Orientation() == TopAbs_REVERSED:
            a0, b0, a1, b1 = a1, b1, a0, b0
        # (u dv - v du) / 2 along a straight line depends on the end points only
        area += 0.5 * (a0 * b1 - a1 * b0)
    if abs(area - du * dv) > 1e-9 * du * dv:
        return None
    return u0, u1, v0, v1


@functools.lru_cache(maxsize=32)
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


def _plane_integral(face: Any, linear: tuple[float, float, float]) -> float | None:
    """The integral of f = d0 + du u + dv v over a (trimmed) planar face's domain by
    Green's theorem: d0 * area + du * int u + dv * int v, with area = oint u dv,
    int u = oint u^2 / 2 dv and int v = -oint v^2 / 2 du along its p-curves (Gauss rules
    on the p-curves' knot spans, exact on lines and polynomial B-splines, two orders
    that must agree elsewhere); None where they do not."""
    from OCP.BRep import BRep_Tool
    from OCP.Geom2d import Geom2d_BSplineCurve, Geom2d_Line, Geom2d_TrimmedCurve
    from OCP.gp import gp_Pnt2d, gp_Vec2d
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    d0, du, dv = linear
    fwd = TopoDS.Face_s(face.Oriented(TopAbs_FORWARD))
    P2, V2 = gp_Pnt2d(), gp_Vec2d()
    moments = np.zeros(3)  # area, int u, int v
    explorer = TopExp_Explorer(fwd, TopAbs_EDGE)
    while explorer.More():
        edge = TopoDS.Edge_s(explorer.Current())
        explorer.Next()
        pc = BRep_Tool.CurveOnSurface_s(edge, fwd, 0.0, 0.0)
        if pc is None:
            return None
        first, last = BRep_Tool.Range_s(edge, fwd)
        basis = pc
        while isinstance(basis, Geom2d_TrimmedCurve):
            basis = basis.BasisCurve()
        if isinstance(basis, Geom2d_Line):
            breaks, orders = np.array([first, last]), (2,)
        elif isinstance(basis, Geom2d_BSplineCurve):
            k = np.array([basis.Knot(i) for i in range(1, basis.NbKnots() + 1)])
            breaks = np.concatenate([[first], k[(k > first) & (k < last)], [last]])
            d = basis.Degree()
            orders = (8, 12) if basis.IsRational() else ((3 * d) // 2 + 1,)
        else:  # circles, ellipses...: smooth, by converging rules
            breaks, orders = np.linspace(first, last, 9), (8, 12)

        def rule(breaks: np.ndarray, n: int, pc: Any = pc) -> tuple[np.ndarray, float]:
            t, w = _gauss_nodes(breaks, n)
            uv = np.empty((len(t), 4))
            for i, x in enumerate(t.tolist()):
                pc.D1(x, P2, V2)
                uv[i] = P2.X(), P2.Y(), V2.X(), V2.Y()
            u, v, u_t, v_t = uv.T
            terms = np.stack([u * v_t, 0.5 * u * u * v_t, -0.5 * v * v * u_t])
            return terms @ w, float(np.abs(terms).sum(axis=0) @ w)

        for _ in range(4):
            got = [rule(breaks, n) for n in orders]
            if len(got) == 1 or np.abs(got[0][0] - got[1][0]).max() <= 1e-13 * got[1][1]:
                break
            breaks = np.sort(np.concatenate([breaks, (breaks[:-1] + breaks[1:]) / 2]))
        else:
            return None
        part = got[-1][0]
        moments += -part if edge.Orientation() == TopAbs_REVERSED else part
    return float(d0 * moments[0] + du * moments[1] + dv * moments[2])


def _gauss_nodes(breaks: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights of n points on each interval of ``breaks``."""
    x, w = _leggauss(n)
    a, b = breaks[:-1, None], breaks[1:, None]
    return ((a + b) / 2 + (b - a) / 2 * x).reshape(-1), ((b - a) / 2 * w).reshape(-1)


def _rectangle_integral(f: Integrand, rect: tuple[float, float, float, float]) -> float | None:
    """The integral of f over the rectangle by tensor Gauss rules on the knot spans:
    exact where ``f.order`` is set (polynomial B-splines, planes); otherwise rules of
    increasing order on ever finer spans until two agree to 1e-13, or None."""
    u0, u1, v0, v1 = rect

    def breaks(knots: np.ndarray, a: float, b: float) -> np.ndarray:
        inner = knots[(knots > a) & (knots < b)]
        return np.concatenate([[a], inner, [b]])

    bu, bv = breaks(f.knots_u, u0, u1), breaks(f.knots_v, v0, v1)

    def rule(bu: np.ndarray, bv: np.ndarray, nu: int, nv: int) -> tuple[float, float]:
        xu, wu = _gauss_nodes(bu, nu)
        xv, wv = _gauss_nodes(bv, nv)
        vals = f.grid(xu, xv)
        return float(wu @ vals @ wv), float(wu @ np.abs(vals) @ wv)

    if f.order[0] > 0:
        return rule(bu, bv, *f.order)[0]
    if not len(f.knots_u):
        return None  # a D1-evaluated analytic surface: the triangulation rule
    # rational: two orders on the same spans must agree, else the spans are halved
    for _ in range(4):
        low, _mag = rule(bu, bv, 8, 8)
        high, mag = rule(bu, bv, 12, 12)
        if abs(high - low) <= 1e-12 * mag:
            return high
        bu = np.sort(np.concatenate([bu, (bu[:-1] + bu[1:]) / 2]))
        bv = np.sort(np.concatenate([bv, (bv[:-1] + bv[1:]) / 2]))
    return None


def tessellated_volume(shape: Any, rel_deflection: float = 1e-4) -> tuple[float, float]:
    """(volume, error bound) from a BRepMesh tessellation by the divergence theorem.

    Every tessellation point lies within the deflection d of the surface, so the volume
    differs from the true one by at most about d x area.
    """
    from OCP.Bnd import Bnd_Box
    from OCP.BRep import BRep_Tool
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    d = rel_deflection * float(np.hypot.reduce([x1 - x0, y1 - y0, z1 - z0]))
    # BRepMesh refuses deflections at OCCT's confusion tolerance (1e-7) with a
    # Standard_NumericError: parts below ~1e-3 in size got one; the bound uses d as is
    d = max(d, 1e-6)
    # The bound needs only the linear deflection d; an angular deflection of 0.1 rad on
    # top of it took 149 s on the thin fitted strips of a NU fin (0.5 rad: 5 s).
    BRepMesh_IncrementalMesh(shape, d, False, 0.5, True)
    volume = 0.0
    area = 0.0
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        face = TopoDS.Face_s(explorer.Current())
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None:
            raise ExportError("exact STEP: OCCT could not tessellate a face")
        trsf = loc.Transformation()
        pts = np.array(
            [tri.Node(i).Transformed(trsf).Coord() for i in range(1, tri.NbNodes() + 1)]
        )
        t = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)]) - 1
        if face.Orientation() == TopAbs_REVERSED:
            t = t[:, ::-1]
        a, b, c = pts[t[:, 0]], pts[t[:, 1]], pts[t[:, 2]]
        volume += float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0
        area += float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()) / 2.0
        explorer.Next()
    return volume, d * area
