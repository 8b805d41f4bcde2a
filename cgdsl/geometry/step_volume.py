"""Volumes of exact OCCT solids, for the build report and the tests.

:func:`exact_volume` is what the STEP report gives: OCCT's adaptive integration where an
independent quadrature of the exact faces (:func:`quadrature_volume`) confirms it,
else that quadrature. :func:`tessellated_volume` is the plain divergence-theorem volume
of a BRepMesh tessellation with its error bound.

Must not import cgdsl.grammar or cgdsl.eval.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.errors import ExportError

__all__ = ["exact_volume", "quadrature_volume", "tessellated_volume"]


def exact_volume(shape: Any, eps: float = 1e-7) -> float:
    """Enclosed volume: OCCT's adaptive integration where an independent quadrature of
    the exact faces confirms it to 1e-6, else that quadrature.

    OCCT's adaptive ``BRepGProp`` integration is accurate to 1e-9 on exact rational
    tori and spheres, where the fixed-order default is ~0.1 % off; but on prisms with
    B-spline sides it was measured 12 % off (an extruded Chaikin outline: 186.9 for
    166.67) and, on the cam demo, 15680.5 / 15655.3 for eps 1e-7 / 1e-9 against the
    15678.66 of its exact outline. :func:`quadrature_volume` integrates the exact
    surfaces over their parameter-plane triangulations with the boundary slivers
    added: on the cam 1.6e-9 off at a deflection of 1e-3 of its size, on the exact
    rational sphere 3e-12.
    """
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, eps)
    adaptive = float(props.Mass())
    coarse = quadrature_volume(shape, 1e-3)
    if abs(adaptive - coarse) <= 1e-6 * abs(coarse):
        return adaptive
    return quadrature_volume(shape, 3e-4)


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
    """Enclosed volume by the divergence theorem, V = 1/3 sum over faces of the integral
    of P . (P_u x P_v) du dv, with a degree-5 Gauss rule on each triangle of the faces'
    parameter-plane triangulations and the EXACT surfaces evaluated at its points.

    The triangulation's polygon in the parameter plane differs from a trimmed face's
    domain by slivers along its p-curves; :func:`_boundary_slivers` integrates those
    too. Used where OCCT's own integration is unreliable (see :func:`exact_volume`).
    """
    from OCP.Bnd import Bnd_Box
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.gp import gp_Pnt, gp_Vec
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    size = float(np.hypot.reduce([x1 - x0, y1 - y0, z1 - z0]))
    BRepMesh_IncrementalMesh(shape, max(rel_deflection * size, 1e-6), False, 0.5, True)
    # Integrate about the box centre: the integrand P . n is then O(size), not O(offset).
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2])
    total = 0.0
    P, Du, Dv = gp_Pnt(), gp_Vec(), gp_Vec()
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        face = TopoDS.Face_s(explorer.Current())
        explorer.Next()
        tri = BRep_Tool.Triangulation_s(face, TopLoc_Location())
        if tri is None or not tri.HasUVNodes():
            raise ExportError("exact STEP: OCCT could not tessellate a face for its volume")
        uv = np.array([tri.UVNode(i).Coord() for i in range(1, tri.NbNodes() + 1)])
        t = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)]) - 1
        a, b, d = uv[t[:, 0]], uv[t[:, 1]], uv[t[:, 2]]
        area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1])
                            - (b[:, 1] - a[:, 1]) * (d[:, 0] - a[:, 0]))
        pts = np.einsum("qk,tkj->tqj", _GAUSS_BARY, np.stack([a, b, d], axis=1))
        surf = BRepAdaptor_Surface(face)  # includes the face's location
        vals = np.empty(pts.shape[:2])
        flat = pts.reshape(-1, 2).tolist()
        out = vals.reshape(-1)
        for k, (u, v) in enumerate(flat):
            surf.D1(u, v, P, Du, Dv)
            n = Du.Crossed(Dv)
            out[k] = ((P.X() - c[0]) * n.X() + (P.Y() - c[1]) * n.Y()
                      + (P.Z() - c[2]) * n.Z())
        face_integral = float(np.sum(area * (vals @ _GAUSS_W)))
        face_integral += _boundary_slivers(face, tri, uv, surf, c)
        face_integral /= 3.0
        total += -face_integral if face.Orientation() == TopAbs_REVERSED else face_integral
    return total


# Gauss-Legendre nodes and weights on [0, 1] (3 points: exact for degree 5).
_GL_X = np.array([0.5 - 0.5 * np.sqrt(0.6), 0.5, 0.5 + 0.5 * np.sqrt(0.6)])
_GL_W = np.array([5 / 18, 8 / 18, 5 / 18])


def _boundary_slivers(face: Any, tri: Any, uv: np.ndarray, surf: Any, c: np.ndarray) -> float:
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
    from OCP.gp import gp_Pnt, gp_Vec
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS

    fwd = TopoDS.Face_s(face.Oriented(TopAbs_FORWARD))
    P, Du, Dv = gp_Pnt(), gp_Vec(), gp_Vec()
    total = 0.0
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
        ends = np.array([pc.Value(t).Coord() for t in ts])
        scale = float(np.ptp(uv, axis=0).max()) or 1.0
        if np.abs(chord - ends).max() > 1e-6 * scale:
            continue  # the other side of a seam: its nodes belong to the other p-curve
        sign = -1.0 if edge.Orientation() == TopAbs_REVERSED else 1.0
        for k in range(len(ts) - 1):
            a, b = chord[k], chord[k + 1]
            t0, t1 = ts[k], ts[k + 1]
            for s_, ws in zip(_GL_X.tolist(), _GL_W.tolist()):
                t = t0 + s_ * (t1 - t0)
                q = pc.Value(t).Coord()
                dq = pc.DN(t, 1).Coord()
                m = a + s_ * (b - a)
                delta = np.array(q) - m  # chord -> curve at this s
                ds_c = b - a
                ds_q = np.array(dq) * (t1 - t0)
                for tau, wt in zip(_GL_X.tolist(), _GL_W.tolist()):
                    u, v = m + tau * delta
                    qs = (1 - tau) * ds_c + tau * ds_q  # dQ/ds
                    jac = qs[0] * delta[1] - qs[1] * delta[0]  # det(dQ/ds, dQ/dtau)
                    surf.D1(u, v, P, Du, Dv)
                    n = Du.Crossed(Dv)
                    f = ((P.X() - c[0]) * n.X() + (P.Y() - c[1]) * n.Y()
                         + (P.Z() - c[2]) * n.Z())
                    # left of the travel direction is inside: bulging left removes area
                    total -= sign * ws * wt * f * jac
    return total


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
