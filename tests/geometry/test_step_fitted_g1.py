"""Exact STEP of fitted Doo-Sabin surfaces, read back by OCCT: G1 across face edges within
0.5 degrees, and rational Doo-Sabin cages written (they were refused before).

Independent facts: OCCT reads the file (STEPControl_Reader); along every edge shared by
two faces, points of the edge's 3D curve (BRepAdaptor_Curve, dense near the ends, where
the gap peaks next to the extraordinary points) are projected onto both faces' surfaces
and GeomLProp_SLProps gives the normals there; the exact rational limit points are the
projected face centroids of a 6-level refinement of the homogeneous cage (w P, w).
"""

from __future__ import annotations

import numpy as np
import pytest
from step_readback import distances, read_faces

from cgdsl.geometry.step_exact import export_step
from cgdsl.kernel.subdivision.refine import refine_levels
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Surface

pytest.importorskip("OCP")

CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 10
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def ds_surface(topology, P, weights=None):
    cage = ControlMesh(vertices=np.asarray(P, float), topology=topology, weights=weights)
    return Surface(cage=cage, scheme="doo-sabin", levels=0, options={}, mesh=cage)


def knob_cage():
    """models/knob_doo_sabin.cg's cage: a 4 x 4 x 3 box cage bent onto a cylinder."""
    from cgdsl.eval.builtins.surfaces import box_cage_mesh

    m = box_cage_mesh((2.0, 2.0, 18.0), (4, 4, 3))
    V = np.asarray(m.vertices, dtype=float)
    r = np.abs(V[:, :2]).max(axis=1)
    a = np.arctan2(V[:, 1], V[:, 0])
    return m.topology, np.c_[16 * r * np.cos(a), 16 * r * np.sin(a), V[:, 2] + 9]


def edge_normal_gaps(shape) -> tuple[float, int]:
    """Largest angle (degrees) between the two faces' normals along every shared edge,
    at 17 even points and 2^-3 .. 2^-10 of the edge from both ends; (angle, edges)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.GeomLProp import GeomLProp_SLProps
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    edge_faces = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, edge_faces)
    near = 2.0 ** -np.arange(3, 11)
    frac = np.unique(np.r_[np.linspace(0, 1, 17), near, 1 - near])
    worst, checked = 0.0, 0
    for i in range(1, edge_faces.Extent() + 1):
        faces = list(edge_faces.FindFromIndex(i))
        edge = TopoDS.Edge_s(edge_faces.FindKey(i))
        if len(faces) != 2 or BRep_Tool.Degenerated_s(edge):
            continue
        curve = BRepAdaptor_Curve(edge)
        t0, t1 = curve.FirstParameter(), curve.LastParameter()
        normals = []
        for f in faces:
            surf = BRep_Tool.Surface_s(TopoDS.Face_s(f))
            rows = []
            for x in frac:
                proj = GeomAPI_ProjectPointOnSurf(curve.Value(float(t0 + (t1 - t0) * x)), surf)
                u, v = proj.LowerDistanceParameters()
                props = GeomLProp_SLProps(surf, u, v, 1, 1e-12)
                n = props.Normal() if props.IsNormalDefined() else None
                rows.append([np.nan] * 3 if n is None else [n.X(), n.Y(), n.Z()])
            normals.append(np.array(rows))
        # orientation-free: the angle between the two tangent planes
        c = np.clip(np.abs(np.einsum("kd,kd->k", *normals)), 0.0, 1.0)
        ang = np.degrees(np.arccos(c))
        worst = max(worst, float(np.nanmax(ang)))
        checked += 1
    return worst, checked


def test_knob_doo_sabin_step_faces_meet_within_half_a_degree(tmp_path):
    t, P = knob_cage()
    rep = export_step(ds_surface(t, P), tmp_path / "knob.step")
    assert rep["closed"] and rep["valid"] and rep["faces_fitted"] == 24
    assert rep["max_normal_gap_deg"] <= 0.5
    shape, solids, _, _ = read_faces(tmp_path / "knob.step")
    gap, edges = edge_normal_gaps(shape)
    print(f"knob_doo_sabin STEP: {edges} edges, G1 gap by OCCT {gap:.4f} deg, "
          f"reported {rep['max_normal_gap_deg']:.4f}, deviation {rep['max_deviation']:.3g} "
          f"at tol {rep['tol']:.3g}")
    assert solids == 1 and edges >= 40
    assert gap <= 0.5 and gap <= rep["max_normal_gap_deg"] + 1e-6


def test_rational_doo_sabin_cube_is_written_exact_on_its_limit(tmp_path):
    t = topology_from_faces(faces=CUBE_F)
    w = np.random.default_rng(3).uniform(0.5, 2.0, 8)
    rep = export_step(ds_surface(t, CUBE_V, w), tmp_path / "r.step")
    tol = rep["tol"]
    assert rep["closed"] and rep["valid"] and rep["faces_fitted"] == 24
    assert 0 < rep["max_deviation"] <= tol
    shape, solids, surfaces, kinds = read_faces(tmp_path / "r.step")
    assert solids == 1 and all(kinds)
    assert any(s.IsURational() or s.IsVRational() for s in surfaces)
    X = np.c_[CUBE_V * w[:, None], w]
    steps = refine_levels(t, "doo-sabin", 6)
    for st in steps:
        X = st.matrix @ X
    ft = steps[-1].topology
    c = np.add.reduceat(X[ft.face_vertices], ft.face_offsets[:-1], axis=0) / ft.face_sizes[:, None]
    lim = c[:, :3] / c[:, 3:4]
    pick = lim[np.random.default_rng(0).choice(len(lim), 150, replace=False)]
    d = distances(surfaces, pick)
    gap, edges = edge_normal_gaps(shape)
    print(f"rational Doo-Sabin cube STEP: deviation by OCCT {d.max():.3g} (reported "
          f"{rep['max_deviation']:.3g}, tol {tol:.3g}); G1 {gap:.4f} deg on {edges} edges")
    assert d.max() <= tol
    assert gap <= 0.5
