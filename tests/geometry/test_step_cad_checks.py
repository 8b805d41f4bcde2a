"""The demo's STEP files as CAD checks them (issue 12): every models/*.cg STEP export,
read back by OCCT (BRepCheck_Analyzer, BOPAlgo_ArgumentAnalyzer with every test on,
p-curves in the file) and by FreeCAD 0.20 in ONE freecadcmd process (Shape.check(True),
a boolean cut with a box, offsets of +-0.5 mm, a fillet, its volume against ours).

Every check passes except the ones listed in KNOWN, each with what was measured. The
volumes the FreeCAD check compares with are checked themselves against independent
values where the demo has one (the exact sphere and torus, the cam's outline integrated
by sampling its exact B-spline).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.geometry import cad_checks

pytest.importorskip("OCP")

# (file, check) -> why it fails (measured 2026-12-24; see the issue-12 reports). FreeCAD
# 0.20 runs OCCT 7.6.3; OCP here is OCCT 7.9.3. "G1 gap at the extraordinary vertex":
# the angle between the two faces' normals along an edge ending at a cage vertex of
# valence != 4, at 41 points (the fitted faces' own report samples miss that end).
# OCCT's offset calls an edge tangent below 4 asin(tol / (|d| / 2)) = 0.092 deg
# (tol 1e-4, d 0.5): an edge tangent at one end and not at the other is refused
# (BRepOffset_MixedConnectivity).
_G1 = ("BRepOffset_MixedConnectivity (OCCT 7.9.3): fitted faces meet at {gap} deg at "
       "the extraordinary vertices, 0.05-0.2 deg along their edges, 0 at the other end")
KNOWN = {
    ("bracket.step", "offset_out"):
        "OCCT 7.9.3 and 7.6.3 give a null shape; FreeCAD fails the same way on the "
        "bracket built from its own primitives",
    ("cam_corner_outline.step", "cut"): "a curve has no volume to cut",
    ("cam_corner_outline.step", "offset_out"): "a curve, not a solid",
    ("cam_corner_outline.step", "offset_in"): "a curve, not a solid",
    ("crease_by_knots.step", "offset_out"): _G1.format(gap="up to 14.3"),
    ("crease_by_knots.step", "offset_in"):
        "FreeCAD's result is wrong (dV 7x area x d); OCCT 7.9.3: " + _G1.format(gap="14.3"),
    ("knob.step", "offset_out"):
        "OCCT 7.6.3 (FreeCAD) gives an invalid shape; OCCT 7.9.3 offsets it (valid, "
        "dV 1435.7 vs area x d 1411.3): no tangent edges, all faces exact",
    ("knob.step", "offset_in"): "OCCT 7.6.3 and 7.9.3 give an invalid shape",
    ("knob_doo_sabin.step", "offset_out"):
        "null shape in OCCT 7.9.3 and 7.6.3; fitted faces meet at up to 1.08 deg at the "
        "extraordinary vertices (inward works)",
    ("mouse.step", "offset_out"):
        "failed on the coarser fits (" + _G1.format(gap="6.4") + "); PASSED in one run on "
        "the finer 0.5-degree fits merged since (2026-12-24): listed until it is seen to "
        "hold on repeated runs (OCCT's offset can differ from run to run)",
    ("mouse.step", "offset_in"): _G1.format(gap="6.4") + "; null shape also at tol 0.001",
    ("soap_bar.step", "offset_in"): _G1.format(gap="5.9"),
    ("soap_bar.step", "fillet"):
        "failed on the coarser fits (BRep_API: command not done on the bottom-rim crease "
        "edges, the fillet running into the side faces' 5.9-degree G1 gaps); PASSED in one "
        "run on the finer fits merged since (2026-12-24): listed until it holds on repeated "
        "runs",
    ("vase_cut.step", "offset_out"):
        "a revolved polyline (the corner-cut profile is not a B-spline): 768 conical bands "
        "meeting at 2.3 deg, each needing a joint; null shape in OCCT 7.9.3 too",
    ("vase_cut.step", "offset_in"): "same",
}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("cad_checks")
    reports = cad_checks.build_demo_steps(out)
    return out, reports


@pytest.fixture(scope="module")
def occt(demo):
    out, reports = demo
    return {name: cad_checks.occt_checks(out / name) for name in reports}


@pytest.fixture(scope="module")
def freecad(demo):
    if not cad_checks.freecad_available():
        pytest.skip("freecadcmd is not installed (apt-get install freecad)")
    out, reports = demo
    files = {out / n: r.get("volume") for n, r in reports.items()}
    return cad_checks.freecad_checks(files, out)


def _failures(results, checks):
    bad = []
    for name, res in sorted(results.items()):
        for check in checks:
            ok, msg = res.get(check, (False, "not run"))
            if not ok and (name, check) not in KNOWN:
                bad.append(f"{name} {check}: {msg[:300]}")
    return bad


def test_occt_analyzers(occt):
    assert not _failures(occt, cad_checks.OCCT_CHECKS)


def test_freecad_checks(freecad, demo):
    _, reports = demo
    assert set(freecad) == set(reports)
    assert not _failures(freecad, cad_checks.FREECAD_CHECKS)


def _diagonal(shape):
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    return math.dist((x0, y0, z0), (x1, y1, z1))


def test_tolerances_tight_and_reported(demo, occt):
    out, reports = demo
    for name, rep in reports.items():
        if rep.get("kind") != "exact" or not rep.get("closed"):
            continue
        # the writer's own largest tolerances, capped at the export tolerance (1e-5 of
        # the size for parts without fitted faces)
        size = _diagonal(cad_checks._read(out / name))
        assert rep["max_edge_tolerance"] <= max(rep["tol"], 1e-5 * size) * (1 + 1e-9), name
        assert rep["max_vertex_tolerance"] <= max(rep["tol"], 1e-5 * size) * (1 + 1e-9), name
        # what a reader sees: 1e-7 except where the fitted/boolean edges need more
        assert occt[name]["max_edge_tol"] <= 1e-4, name


def test_reference_volumes_are_right(demo):
    """The volumes FreeCAD is compared with, against independent values."""
    out, reports = demo
    R, ring_R, ring_r = 20.0, 30.0, 6.0  # models/rational_sphere.cg
    assert reports["rational_sphere.step"]["volume"] == pytest.approx(
        4 / 3 * math.pi * R**3, rel=1e-9)
    assert reports["rational_torus.step"]["volume"] == pytest.approx(
        2 * math.pi**2 * ring_R * ring_r**2, rel=1e-9)
    # cam: the outline's area by 200,001 samples of its exact B-spline (OCCT evaluation of
    # the curves read back from cam_corner_outline.step) x thickness 8 minus the d = 8 bore
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopoDS import TopoDS

    shape = cad_checks._read(out / "cam_corner_outline.step")
    area = 0.0
    for e in cad_checks._explore(shape, TopAbs_EDGE):
        c = BRep_Tool.Curve_s(TopoDS.Edge_s(e), 0.0, 0.0)
        t = np.linspace(c.FirstParameter(), c.LastParameter(), 200_001)
        p = np.array([c.Value(x).Coord()[:2] for x in t.tolist()])
        area += 0.5 * float(np.sum(p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1]))
    cam = abs(area) * 8 - math.pi * 4**2 * 8
    assert reports["cam_corner.step"]["volume"] == pytest.approx(cam, rel=1e-6)
