"""Curve-only STEP files as edge-based wireframes (cgdsl.geometry.step_wireframe).

A closed non-uniform cubic B-spline with two corners (zero knot intervals: the curve
passes through those control vertices) is written as its C1 pieces; read back by OCCT
they must form one wire whose pieces share their end vertices, at the corner vertices,
and pass BOPAlgo_ArgumentAnalyzer (the curve-set form gave coincident, unshared vertices
that it reports as self-intersecting).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cgdsl
from tests.geometry import cad_checks

pytest.importorskip("OCP")

CTRL = [[18, 0], [16, 13], [2, 24], [-15, 22], [-27, 8], [-28, -12], [-13, -29],
        [8, -34], [24, -22]]
SCRIPT = f"""
ctrl = {CTRL};
// zero intervals on the edges at vertices 2 and 7: corners there
c = bspline_subdivide(ctrl, degree = 3, knots = [1, 0, 0, 1.2, 1, 0.8, 0, 0, 1], tol = 0.02);
export(c, "two_corners.step");
"""


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("wireframe")
    (d / "w.cg").write_text(SCRIPT)
    cgdsl.run(d / "w.cg", out_dir=d / "out")
    return d / "out" / "two_corners.step"


def test_outline_reads_back_as_one_wire_with_shared_vertices(written: Path):
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_VERTEX, TopAbs_WIRE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape

    text = written.read_text()
    assert "EDGE_BASED_WIREFRAME_MODEL" in text and "GEOMETRIC_CURVE_SET" not in text
    shape = cad_checks._read(written)
    assert shape.ShapeType() == TopAbs_WIRE
    edges = cad_checks._explore(shape, TopAbs_EDGE)
    # cut at the two corners and where the closed curve's clamped form starts
    assert len(edges) == 3
    vertices = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_VERTEX, vertices)
    assert vertices.Extent() == 3  # each shared by two edges: a closed wire
    points = np.array([
        BRep_Tool.Pnt_s(TopoDS.Vertex_s(vertices.FindKey(i))).Coord()[:2]
        for i in range(1, vertices.Extent() + 1)
    ])
    # two of them are the corners, the control vertices 2 and 7 (zero intervals
    # interpolate them)
    for corner in (CTRL[2], CTRL[7]):
        assert np.min(np.linalg.norm(points - corner, axis=1)) < 1e-9
    checks = cad_checks.occt_checks(written)
    assert checks["bop_analyzer"] == (True, "")
    assert checks["brepcheck"] == (True, "")


def test_solid_files_are_left_alone(tmp_path: Path):
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox

    from cgdsl.geometry.step_faceted import write_step_shape
    from cgdsl.geometry.step_wireframe import edge_based_wireframe

    write_step_shape(BRepPrimAPI_MakeBox(1.0, 2.0, 3.0).Shape(), tmp_path / "b.step", "b")
    text = (tmp_path / "b.step").read_bytes()
    assert edge_based_wireframe(text) == text
