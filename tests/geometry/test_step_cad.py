"""Small facts about cgdsl.geometry.step_cad (the demo-wide CAD checks are in
test_step_cad_checks.py)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("OCP")


def _surface(nu: int, nv: int, knots_u: list[float], mults_u: list[int]):
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    poles = TColgp_Array2OfPnt(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            poles.SetValue(i + 1, j + 1, gp_Pnt(i, j, 0.3 * np.sin(i + 2 * j)))

    def arrays(values, mults):
        k = TColStd_Array1OfReal(1, len(values))
        m = TColStd_Array1OfInteger(1, len(values))
        for i, (a, b) in enumerate(zip(values, mults), start=1):
            k.SetValue(i, a)
            m.SetValue(i, b)
        return k, m

    ku, mu = arrays(knots_u, mults_u)
    kv, mv = arrays([0.0, 1.0], [4, 4])
    return Geom_BSplineSurface(poles, ku, kv, mu, mv, 3, 3)


def _point_normal(surface, u: float, v: float):
    from OCP.gp import gp_Pnt, gp_Vec

    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    surface.D1(u, v, p, du, dv)
    n = np.cross(du.Coord(), dv.Coord())
    return p, n / np.linalg.norm(n)


def test_spans_moved_to_v_same_surface_same_side():
    """Three spans in u, one in v: exchanged so the spans run along v (FreeCAD's
    fixed-order volume), the same points (OCCT projection) and the same normals."""
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf

    from cgdsl.geometry.step_cad import c0_free_pieces

    s = _surface(6, 4, [0.0, 1 / 3, 2 / 3, 1.0], [4, 1, 1, 4])
    (t,) = c0_free_pieces(s.Copy())
    assert (t.NbUKnots(), t.NbVKnots()) == (2, 4)
    for u, v in ((0.2, 0.3), (0.7, 0.9), (0.5, 0.05)):
        p, n = _point_normal(s, u, v)
        proj = GeomAPI_ProjectPointOnSurf(p, t)
        assert proj.LowerDistance() < 1e-12
        _, m = _point_normal(t, *proj.LowerDistanceParameters())
        assert float(n @ m) > 1 - 1e-12
