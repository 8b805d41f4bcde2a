"""Exact STEP of extrusions and revolutions (cgdsl.geometry.step_exact, export.py).

Checks against analytic volumes and an independent B-spline evaluator (scipy), and that
OCCT reads the files back as valid solids with the expected surface types.
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BSpline

import cgdsl
from cgdsl.geometry.step_exact import exact_volume, tessellated_volume
from cgdsl.geometry.step_faceted import read_step, shape_is_valid

SCRIPT = """
sq = polygon([[0,0],[10,0],[10,5],[0,5]]);
hole = polygon([[2,1],[4,1],[4,3],[2,3]]);
export(linear_extrude([sq, hole], height=3), "plate.step");
ring = polygon([[5,0],[8,0],[8,10],[5,10]]);
export(rotate_extrude(ring), "ring.step");
export(rotate_extrude(ring, angle=90), "quarter.step");
outline = chaikin(polygon([[0,0],[10,0],[10,10],[0,10]]), levels=4);
export(linear_extrude(outline, height=2, center=true), "rounded.step");
export(linear_extrude(sq, height=3, twist=30), "twisted.step");
"""


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, dict]]:
    d = tmp_path_factory.mktemp("profiles")
    src = d / "p.cg"
    src.write_text(SCRIPT)
    res = cgdsl.run(src, out_dir=d / "out")
    return d / "out", {r["name"]: r for r in res.written}


def _surface_types(shape) -> list[str]:
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        out.append(BRepAdaptor_Surface(TopoDS.Face_s(ex.Current())).GetType().name)
        ex.Next()
    return sorted(out)


@pytest.mark.parametrize(
    "name, volume, types",
    [
        ("plate.step", (50 - 4) * 3, ["GeomAbs_Plane"] * 10),
        ("ring.step", np.pi * (64 - 25) * 10, None),
        ("quarter.step", np.pi * (64 - 25) * 10 / 4, None),
    ],
)
def test_polygon_profiles_are_exact(built, name, volume, types):
    out, reports = built
    assert reports[name]["kind"] == "exact"
    shape = read_step(out / name)
    assert shape_is_valid(shape)
    assert exact_volume(shape) == pytest.approx(volume, rel=1e-9)
    st = _surface_types(shape)
    if types is not None:
        assert st == types
    else:  # a revolved rectangle: two cylinders and planar annuli (and end caps); a full
        # turn's cylinders are closed faces, split in two halves for FreeCAD (step_cad)
        halves = 2 if name == "ring.step" else 1
        assert st.count("GeomAbs_Cylinder") == 2 * halves and "GeomAbs_BSplineSurface" not in st


def test_chaikin_outline_extrudes_to_its_exact_quadratic_bspline(built):
    out, reports = built
    assert reports["rounded.step"]["kind"] == "exact"
    shape = read_step(out / "rounded.step")
    assert shape_is_valid(shape)
    # Area inside the uniform quadratic B-spline of the 10 x 10 square: the square minus
    # four corner regions, each 1/3 of the 12.5 triangle cut off by the parabola.
    v_true = (100 - 4 * 12.5 / 3) * 2
    v, bound = tessellated_volume(shape)
    assert abs(v - v_true) <= bound
    assert abs(exact_volume(shape) - v_true) <= bound
    # The side edge at z = -1 lies on the periodic quadratic B-spline (scipy) of the square.
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    P = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    Pw = np.vstack([P, P[:2]])
    ref = BSpline(np.arange(len(Pw) + 3, dtype=float), Pw, 2)
    dense = ref(np.linspace(2, 6, 40001))
    ex = TopExp_Explorer(shape, TopAbs_EDGE)
    checked = 0
    while ex.More():
        edge = TopoDS.Edge_s(ex.Current())
        curve, a, b = BRep_Tool.Curve_s(edge, 0.0, 1.0), *BRep_Tool.Range_s(edge)
        for t in np.linspace(a, b, 25):
            p = curve.Value(t)
            if abs(p.Z() + 1) < 1e-9:
                d = np.min(np.linalg.norm(dense - [p.X(), p.Y()], axis=1))
                assert d < 1e-3  # sampling spacing ~ 1e-3; the level-4 polygon is ~1e-2 off
                checked += 1
        ex.Next()
    assert checked >= 25


def test_twisted_extrusion_is_written_faceted(built):
    out, reports = built
    assert reports["twisted.step"]["kind"] == "faceted"
    assert shape_is_valid(read_step(out / "twisted.step"))
