"""Boolean intersection edges re-computed onto both faces (cgdsl.geometry.step_edges).

The case: a NURBS sphere (R = 10, OCCT's own sphere converted) cut by a tilted cylinder
(r = 3). Facts checked independently of the module: the edges' points against the
analytic sphere and cylinder, their 3D curves against their p-curves (BRepCheck's
measure), and OCCT's BOPAlgo_ArgumentAnalyzer on the STEP file read back (the reader
gives every edge the file's 1e-7 tolerance).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from tests.geometry import cad_checks

pytest.importorskip("OCP")

R, RC = 10.0, 3.0
ORIGIN = np.array([6.5, 0.0, -20.0])
AXIS = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0])


def _cut():
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    sphere = BRepBuilderAPI_NurbsConvert(BRepPrimAPI_MakeSphere(R).Shape(), True).Shape()
    cyl = BRepPrimAPI_MakeCylinder(
        gp_Ax2(gp_Pnt(*ORIGIN.tolist()), gp_Dir(*AXIS.tolist())), RC, 40.0
    ).Shape()
    return BRepAlgoAPI_Cut(sphere, cyl).Shape()


def _intersection_edges(shape):
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_BSplineSurface, GeomAbs_Cylinder

    from cgdsl.geometry.step_edges import edge_faces

    out = []
    for edge, faces in edge_faces(shape):
        kinds = {BRepAdaptor_Surface(f).GetType() for f in faces}
        if kinds == {GeomAbs_BSplineSurface, GeomAbs_Cylinder}:
            out.append((edge, faces))
    return out


def _analytic_error(edge) -> float:
    """Largest distance of the edge's 3D curve points from the sphere and the cylinder."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    c = BRepAdaptor_Curve(edge)
    worst = 0.0
    for t in np.linspace(c.FirstParameter(), c.LastParameter(), 201).tolist():
        p = np.array(c.Value(t).Coord())
        q = p - ORIGIN
        radial = np.linalg.norm(q - (q @ AXIS) * AXIS)
        worst = max(worst, abs(np.linalg.norm(p) - R), abs(radial - RC))
    return worst


def _pcurve_error(edges) -> float:
    from cgdsl.geometry.step_edges import curve_on_surface_distance

    return max(curve_on_surface_distance(e, f, 256) for e, faces in edges for f in faces)


def test_boolean_edges_lie_on_both_faces(tmp_path):
    from cgdsl.geometry.step_edges import TARGET, refit_off_surface_edges
    from cgdsl.geometry.step_faceted import shape_is_valid, write_step_shape

    raw = _cut()
    write_step_shape(raw, tmp_path / "raw.step", "raw", pcurves=True)
    before = _intersection_edges(raw)
    assert len(before) == 2  # the cylinder enters and leaves the sphere
    # what OCCT's boolean leaves: p-curves 8e-7 from the 3D curves (measured), more
    # than the 1e-7 a reader allows
    assert _pcurve_error(before) > 2e-7

    fixed = _cut()
    assert refit_off_surface_edges(fixed, 2 * R) == 2
    assert shape_is_valid(fixed)
    after = _intersection_edges(fixed)
    assert len(after) == 2
    assert _pcurve_error(after) <= TARGET
    assert max(_analytic_error(e) for e, _ in after) <= TARGET

    # the reader's view: the analyzer's curve-on-surface test passes on the re-computed
    # edges and fails on the boolean's own (it also reports the converted sphere's C0
    # knot lines, which the exporter splits: step_cad.c0_free_pieces)
    write_step_shape(fixed, tmp_path / "fixed.step", "fixed", pcurves=True)
    _, msg = cad_checks.occt_checks(tmp_path / "fixed.step")["bop_analyzer"]
    assert re.fullmatch(r"(BOPAlgo_GeomAbs_C0 x\d+)?", msg), msg
    _, msg = cad_checks.occt_checks(tmp_path / "raw.step")["bop_analyzer"]
    assert "InvalidCurveOnSurface" in msg


def test_intersection_point_of_plane_and_cylinder():
    """Newton onto both surfaces: a point near the circle x^2 + y^2 = 4, z = 1."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.Geom import Geom_CylindricalSurface, Geom_Plane
    from OCP.gp import gp_Ax3, gp_Dir, gp_Pnt

    from cgdsl.geometry.step_edges import FaceSurface, intersection_point

    plane = BRepBuilderAPI_MakeFace(Geom_Plane(gp_Pnt(0, 0, 1), gp_Dir(0, 0, 1)), 1e-7).Face()
    cyl = BRepBuilderAPI_MakeFace(
        Geom_CylindricalSurface(gp_Ax3(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 2.0), 1e-7
    ).Face()
    x0 = np.array([2.3, 0.4, 1.2])
    hit = intersection_point(x0, FaceSurface(plane), np.array([2.3, 0.4]), FaceSurface(cyl),
                              np.array([0.2, 1.2]), 2.0)
    assert hit is not None
    x = hit[0]
    assert abs(x[2] - 1.0) < 1e-12
    assert abs(np.hypot(x[0], x[1]) - 2.0) < 1e-12


DETERMINISM = """
body = solid(catmull_clark(box_cage(size = [20, 20, 12], divisions = [2, 2, 2]), levels = 2));
export(body - rotate([8, 5, 0]) cylinder(h = 40, r = 3, center = true), "cut.step");
c = bspline_subdivide([[0, 0], [10, 0], [12, 8], [4, 12], [-3, 6]], degree = 3,
                      knots = [1, 0, 0, 1, 1], tol = 0.05);
export(c, "outline.step");
"""


def test_same_bytes_across_processes_and_hash_seeds(tmp_path):
    """The re-computed edges (step_edges) and the wireframe rewrite (step_wireframe)
    give the same file in separate processes with different hash seeds."""
    import os
    import subprocess
    import sys

    (tmp_path / "d.cg").write_text(DETERMINISM)
    outs = []
    for seed in ("1", "2"):
        out = tmp_path / f"out{seed}"
        subprocess.run(
            [sys.executable, "-m", "cgdsl", "build", str(tmp_path / "d.cg"), "-o", str(out), "-q"],
            check=True, timeout=900, env=dict(os.environ, PYTHONHASHSEED=seed),
        )
        outs.append(out)
    for name in ("cut.step", "outline.step"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    assert "EDGE_BASED_WIREFRAME_MODEL" in (outs[0] / "outline.step").read_text()
    assert cad_checks.occt_checks(outs[0] / "cut.step")["bop_analyzer"] == (True, "")
