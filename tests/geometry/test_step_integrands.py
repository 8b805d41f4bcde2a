"""The numpy integrands of OCCT faces (cgdsl.geometry.step_integrands) against OCCT's
own surface evaluation (BRepAdaptor_Surface.D1) and scipy's B-spline basis."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

pytest.importorskip("OCP")

from cgdsl.geometry.step_integrands import basis_functions, face_integrand  # noqa: E402


def _faces(shape):
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        out.append(TopoDS.Face_s(ex.Current()))
        ex.Next()
    return out


def _d1_integrand(face, c, u, v):
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.gp import gp_Pnt, gp_Vec

    s = BRepAdaptor_Surface(face)
    P, Du, Dv = gp_Pnt(), gp_Vec(), gp_Vec()
    out = []
    for a, b in zip(u, v):
        s.D1(a, b, P, Du, Dv)
        out.append((np.array(P.Coord()) - c) @ np.array(Du.Crossed(Dv).Coord()))
    return np.array(out)


def _shapes():
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeEdge,
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.BRepPrimAPI import (
        BRepPrimAPI_MakeBox,
        BRepPrimAPI_MakeCone,
        BRepPrimAPI_MakeCylinder,
        BRepPrimAPI_MakePrism,
    )
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt, gp_Vec
    from OCP.TColgp import TColgp_Array1OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    # a closed cubic B-spline outline (clamped, first pole = last), extruded
    pts = [(0, 0), (4, -1), (8, 0), (9, 4), (8, 8), (4, 9), (0, 8), (-1, 4), (0, 0)]
    poles = TColgp_Array1OfPnt(1, len(pts))
    for i, (x, y) in enumerate(pts, 1):
        poles.SetValue(i, gp_Pnt(x, y, 0))
    knots = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    mults = [4, 1, 1, 1, 1, 1, 4]
    k, m = TColStd_Array1OfReal(1, 7), TColStd_Array1OfInteger(1, 7)
    for i, (a, b) in enumerate(zip(knots, mults), 1):
        k.SetValue(i, a)
        m.SetValue(i, b)
    curve = Geom_BSplineCurve(poles, k, m, 3)
    wire = BRepBuilderAPI_MakeWire(BRepBuilderAPI_MakeEdge(curve).Edge()).Wire()
    prism = BRepPrimAPI_MakePrism(BRepBuilderAPI_MakeFace(wire).Face(), gp_Vec(0, 0, 3)).Shape()
    from cgdsl.geometry.step_exact import build_exact
    from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage
    from cgdsl.model import ControlMesh, Surface

    c = nurbs_sphere_cage(7.0)
    cage = ControlMesh(vertices=c.points, topology=c.topology, weights=c.weights,
                       knot_intervals={"edge": c.intervals})
    sphere, _ = build_exact(
        Surface(cage=cage, scheme="nu-catmull-clark", levels=0, options={}, mesh=cage)
    )
    return {
        "box": BRepPrimAPI_MakeBox(3.0, 4.0, 5.0).Shape(),
        "cylinder": BRepPrimAPI_MakeCylinder(2.0, 5.0).Shape(),
        # a cone on a tilted axis, narrowing upwards
        "cone": BRepPrimAPI_MakeCone(
            gp_Ax2(gp_Pnt(1, 2, 3), gp_Dir(0.3, -0.2, 0.9)), 3.0, 1.0, 4.0
        ).Shape(),
        "prism": prism,
        "rational sphere": sphere,
    }


@pytest.mark.parametrize("name", ["box", "cylinder", "cone", "prism", "rational sphere"])
def test_numpy_integrand_matches_occt(name):
    from OCP.BRepTools import BRepTools

    rng = np.random.default_rng(1)
    c = np.array([0.3, -0.2, 0.7])
    for face in _faces(_shapes()[name]):
        f = face_integrand(face, c)
        assert f.fn.__name__ != "occt"  # a numpy form exists for each of these surfaces
        u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
        u, v = rng.uniform(u0, u1, 40), rng.uniform(v0, v1, 40)
        ref = _d1_integrand(face, c, u, v)
        scale = np.abs(ref).max() + 1.0
        assert np.abs(f(u, v) - ref).max() < 1e-11 * scale
        grid = f.grid(u[:5], v[:7])
        U, V = np.meshgrid(u[:5], v[:7], indexing="ij")
        assert np.abs(grid - _d1_integrand(face, c, U.ravel(), V.ravel()).reshape(5, 7)).max() \
            < 1e-11 * scale


@pytest.mark.parametrize("p", [1, 2, 3, 5])
def test_basis_functions_match_scipy(p):
    t = np.concatenate([[0.0] * (p + 1), [0.5, 1.0, 1.0, 2.5, 3.0], [4.0] * (p + 1)])
    n = len(t) - p - 1
    x = np.concatenate([np.linspace(0, 4, 57), [0.5, 1.0, 3.0, 4.0]])
    span, N, dN = basis_functions(t, p, x)
    dense = np.zeros((len(x), n))
    ddense = np.zeros((len(x), n))
    for k in range(p + 1):
        dense[np.arange(len(x)), span - p + k] = N[:, k]
        ddense[np.arange(len(x)), span - p + k] = dN[:, k]
    ref = BSpline(t, np.eye(n), p, extrapolate=True)
    assert np.abs(dense - ref(x)).max() < 1e-13
    # derivatives: one-sided at knots of multiplicity > 1 differ; compare inside spans
    inside = ~np.isin(x, t)
    assert np.abs(ddense[inside] - ref(x[inside], 1)).max() < 1e-11
