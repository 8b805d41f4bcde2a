"""Exact STEP export of subdivision surfaces (cgdsl.geometry.step_exact).

Files are read back with OCCT (and FreeCAD when installed) and compared with facts
computed here independently: the Catmull-Clark limit-position formula (18.6.12) applied
to the subdivision engineer's refinement, polyhedral volumes, manifold3d's booleans.
"""

from __future__ import annotations

import pathlib
import shutil
import subprocess

import numpy as np
import pytest
from step_readback import (
    CUBE_F,
    CUBE_V,
    PRISM_F,
    PRISM_V,
    PYR_F,
    PYR_V,
    distances,
    mesh_volume_area,
    read_faces,
    torus_cage,
    volume,
)

from cgdsl.errors import ExportError
from cgdsl.geometry.step_exact import export_step
from cgdsl.kernel.subdivision.refine import refine_levels
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Node, Solid, Surface

pytest.importorskip("OCP")




def surface(P, faces):
    cage = ControlMesh(vertices=np.asarray(P, float), topology=topology_from_faces(faces=faces))
    return Surface(cage=cage, scheme="catmull-clark", levels=0, options={}, mesh=cage)


def nu_surface(c):
    """The NU Catmull-Clark Surface (level 0: the cage itself) of a RationalCage."""
    cage = ControlMesh(
        vertices=c.points,
        topology=c.topology,
        weights=c.weights,
        knot_intervals={"edge": c.intervals},
    )
    return Surface(cage=cage, scheme="nu-catmull-clark", levels=0, options={}, mesh=cage)


def sampled_points(surfaces, n, seed=0):
    """(len(surfaces) * n, 3) points of the OCCT surfaces at random parameters."""
    rng = np.random.default_rng(seed)
    out = []
    for srf in surfaces:
        u0, u1, v0, v1 = srf.Bounds()
        for u, v in zip(rng.uniform(u0, u1, n), rng.uniform(v0, v1, n)):
            p = srf.Value(u, v)
            out.append((p.X(), p.Y(), p.Z()))
    return np.array(out)


def cc_limit(P, faces):
    """(18.6.12) on a closed quad mesh, written here with plain loops."""
    nbrs = {v: set() for v in range(len(P))}
    diag = {v: [] for v in range(len(P))}
    for f in faces:
        for k in range(4):
            nbrs[f[k]].update((f[(k + 1) % 4], f[(k - 1) % 4]))
            diag[f[k]].append(f[(k + 2) % 4])
    out = np.empty_like(P)
    for v in range(len(P)):
        n = len(nbrs[v])
        out[v] = (n * n * P[v] + 4 * sum(P[w] for w in nbrs[v]) + sum(P[w] for w in diag[v])) / (
            n * (n + 5)
        )
    return out


def refined_limit(P, faces, levels):
    t = topology_from_faces(faces=faces)
    steps = refine_levels(t, "catmull-clark", levels)
    X = np.asarray(P, float)
    for s in steps:
        X = s.matrix @ X
    fine = steps[-1].topology.faces()
    return cc_limit(X, fine), fine


def test_torus_exports_few_bspline_faces_through_the_limit_points(tmp_path):
    P, faces = torus_cage()
    rep = export_step(surface(P, faces), tmp_path / "torus.step", {})
    assert rep["faces"] == 4 and rep["faces_fitted"] == 0 and rep["closed"]
    shape, solids, surfaces, kinds = read_faces(tmp_path / "torus.step")
    assert solids == 1 and all(kinds) and len(surfaces) == 4
    assert distances(surfaces, cc_limit(P, faces)).max() < 1e-9
    # Denser independent samples: two levels of refinement pushed to the limit.
    X, _ = refined_limit(P, faces, 2)
    assert distances(surfaces, X[::7]).max() < 1e-9
    assert volume(shape) > 0


@pytest.mark.parametrize(
    "name,P,faces",
    [("cube", CUBE_V, CUBE_F), ("pyramid", PYR_V, PYR_F), ("prism", PRISM_V, PRISM_F)],
)
def test_extraordinary_cages_give_valid_solids_within_tol(tmp_path, name, P, faces):
    path = tmp_path / f"{name}.step"
    rep = export_step(surface(P, faces), path, {})
    tol = rep["tol"]
    assert rep["closed"] and rep["valid"] and rep["max_deviation"] <= tol
    shape, solids, surfaces, kinds = read_faces(path)
    assert solids == 1 and all(kinds)
    # Limit points at dyadic parameters from three levels of refinement.
    X, fine = refined_limit(P, faces, 3)
    d = distances(surfaces, X)
    assert d.max() <= tol, (d.max(), tol)
    # Volume against the polyhedron of the limit points of a fine refinement.
    Xf, finef = refined_limit(P, faces, 5)
    vol, area = mesh_volume_area(Xf, finef)
    assert abs(volume(shape) - vol) <= tol * area


def test_bytes_are_deterministic(tmp_path):
    s = surface(CUBE_V, CUBE_F)
    export_step(s, tmp_path / "a.step", {"name": "cube"})
    export_step(s, tmp_path / "b.step", {"name": "cube"})
    a, b = (tmp_path / "a.step").read_bytes(), (tmp_path / "b.step").read_bytes()
    assert a == b
    assert b"AUTOMOTIVE_DESIGN" in a and b"PRODUCT('cube','cube'" in a
    assert b"SI_UNIT(.MILLI.,.METRE.)" in a


def test_shell_minus_cylinder_matches_manifold_volume(tmp_path):
    manifold3d = pytest.importorskip("manifold3d")
    from cgdsl.geometry.primitives import cylinder

    P, faces = torus_cage(16, 8, R=30, r=10)
    s = surface(P, faces)
    X, fine = refined_limit(P, faces, 4)
    tris = np.array([[f[0], f[1], f[2]] for f in fine] + [[f[0], f[2], f[3]] for f in fine])
    shell = Solid(X, tris, True, node=Node("surface", {"surface": s}), name="shell")
    cyl = cylinder(h=40, r=4, center=True, fn=256)
    moved = Solid(
        cyl.vertices + np.array([30.0, 0, 0]),
        cyl.triangles,
        True,
        node=Node(
            "transform",
            {"matrix": np.array([[1, 0, 0, 30.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])},
            children=(cyl,),
        ),
    )
    part = Solid(X, tris, True, node=Node("difference", {}, children=(shell, moved)), name="part")
    rep = export_step(part, tmp_path / "part.step", {})
    assert rep["valid"] and rep["closed"]
    shape, solids, surfaces, _ = read_faces(tmp_path / "part.step")
    assert solids == 1
    m = manifold3d.Manifold(
        manifold3d.Mesh(vert_properties=X.astype(np.float32), tri_verts=tris.astype(np.uint32))
    ) - manifold3d.Manifold(
        manifold3d.Mesh(
            vert_properties=moved.vertices.astype(np.float32),
            tri_verts=np.asarray(moved.triangles, np.uint32),
        )
    )
    mv = m.volume()
    # Tolerance: the mesh sits on the limit points (chords inside), the cylinder has 256
    # segments; both differ from the exact solid by far less than 0.5 %.
    assert abs(rep["volume"] - mv) < 5e-3 * abs(mv)
    assert abs(volume(shape) - rep["volume"]) < 1e-6 * abs(mv)


def test_failing_construction_step_is_an_error_unless_fallback(tmp_path):
    P, faces = torus_cage()
    node = Node("extrude-something", {}, span=None)
    X, fine = refined_limit(P, faces, 1)
    tris = np.array([[f[0], f[1], f[2]] for f in fine] + [[f[0], f[2], f[3]] for f in fine])
    odd = Solid(X, tris, True, node=node)
    with pytest.raises(ExportError, match="faceted_fallback"):
        export_step(odd, tmp_path / "x.step", {})
    rep = export_step(odd, tmp_path / "x.step", {"faceted_fallback": True})
    assert rep["valid"] and any("faceted fallback" in n for n in rep["notes"])


@pytest.mark.skipif(shutil.which("freecadcmd") is None, reason="FreeCAD not installed")
def test_freecad_reads_a_valid_solid(tmp_path):
    path = tmp_path / "pyr.step"
    export_step(surface(PYR_V, PYR_F), path, {})
    script = tmp_path / "check.py"
    out = tmp_path / "out.txt"
    script.write_text(
        "import Part\n"
        f"s = Part.Shape(); s.read({str(path)!r})\n"
        f"open({str(out)!r}, 'w').write('%d %d %.9g' % (s.isValid(), len(s.Solids), s.Volume))\n"
    )
    subprocess.run(["freecadcmd", str(script)], capture_output=True, timeout=120, check=False)
    valid, n_solids, vol = out.read_text().split()
    assert valid == "1" and n_solids == "1"
    _, fine = refined_limit(PYR_V, PYR_F, 1)
    shape, *_ = read_faces(path)
    # FreeCAD's Shape.Volume uses OCCT's default (fixed-order) integration, ~1e-4 off on
    # B-spline faces; ours is adaptive.
    assert abs(float(vol) - volume(shape)) < 2e-3 * abs(volume(shape))


def test_reports_are_plain_data(tmp_path):
    rep = export_step(surface(CUBE_V, CUBE_F), pathlib.Path(tmp_path) / "c.step", {"rel_tol": 1e-2})
    assert rep["faces"] == rep["faces_exact"] + rep["faces_fitted"]
    assert rep["max_deviation"] <= rep["tol"]
    assert rep["max_normal_gap_deg"] >= 0


def test_rational_torus_step_faces_lie_on_the_torus(tmp_path):
    from cgdsl.geometry.step_exact import exact_volume
    from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_torus_cage

    R, r = 30.0, 10.0
    c = nurbs_torus_cage(R, r)
    s = nu_surface(c)
    rep = export_step(s, tmp_path / "torus.step", {})
    assert rep["faces"] == 4 and rep["faces_fitted"] == 0
    shape, solids, surfaces, kinds = read_faces(tmp_path / "torus.step")
    assert solids == 1 and all(kinds)
    x, y, z = sampled_points(surfaces, 50).T
    assert np.abs(np.hypot(np.hypot(x, y) - R, z) - r).max() < 1e-9
    assert abs(exact_volume(shape) - 2 * np.pi**2 * R * r * r) < 1e-7 * 2 * np.pi**2 * R * r * r


def test_deviation_holds_next_to_extraordinary_points(tmp_path):
    """The fit is checked at sample points; check it again, independently, at level-5
    limit points within 3 % of the size of each extraordinary point of the cube."""
    path = tmp_path / "cube.step"
    rep = export_step(surface(CUBE_V, CUBE_F), path, {})
    _, _, surfaces, _ = read_faces(path)
    X, _ = refined_limit(CUBE_V, CUBE_F, 5)
    corners = cc_limit(CUBE_V, CUBE_F)  # the 8 extraordinary points
    size = np.linalg.norm(CUBE_V.max(0) - CUBE_V.min(0))
    near = np.linalg.norm(X[:, None] - corners[None], axis=2).min(axis=1) < 0.03 * size
    assert near.sum() > 100
    assert distances(surfaces, X[near]).max() <= rep["tol"]


def test_polygon_with_exact_curve_becomes_a_bspline_edge(tmp_path):
    from scipy.interpolate import BSpline as SciBSpline

    from cgdsl.kernel.bspline.splines import BSplineCurve
    from cgdsl.model import Polygon

    rng = np.random.default_rng(2)
    ctrl = rng.normal(size=(7, 3))
    knots = np.arange(7 + 3, dtype=float)  # uniform, unclamped quadratic (Chaikin's limit)
    curve = BSplineCurve(2, knots, ctrl)
    poly = Polygon(points=ctrl, closed=False, exact=curve)
    path = tmp_path / "curve.step"
    export_step(poly, path, {"name": "curve"})
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GeomAbs import GeomAbs_BSplineCurve
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from cgdsl.geometry.step_faceted import read_step

    shape = read_step(path)
    ex = TopExp_Explorer(shape, TopAbs_EDGE)
    edge = TopoDS.Edge_s(ex.Current())
    adaptor = BRepAdaptor_Curve(edge)
    assert adaptor.GetType() == GeomAbs_BSplineCurve
    a, b = adaptor.FirstParameter(), adaptor.LastParameter()
    # Independent evaluator: scipy on the original (unclamped) curve over [t_p, t_n].
    ref = SciBSpline(knots, ctrl, 2)
    xs = np.linspace(2.0, 7.0, 11)
    vals = [adaptor.Value(a + (b - a) * (x - 2) / 5) for x in xs]
    got = np.array([[v.X(), v.Y(), v.Z()] for v in vals])
    assert np.abs(got - ref(xs)).max() < 1e-9


def test_open_cage_gives_a_valid_shell_with_the_boundary_curve(tmp_path):
    from cgdsl.geometry.step_faceted import read_step, shape_is_valid

    nx, ny = 5, 4
    rng = np.random.default_rng(1)
    P = np.array([[i, j, rng.normal(scale=0.3)] for i in range(nx + 1) for j in range(ny + 1)])
    F = [
        [i * (ny + 1) + j, (i + 1) * (ny + 1) + j, (i + 1) * (ny + 1) + j + 1, i * (ny + 1) + j + 1]
        for i in range(nx)
        for j in range(ny)
    ]
    cage = ControlMesh(vertices=P, topology=topology_from_faces(faces=F))
    s = Surface(
        cage=cage, scheme="catmull-clark", levels=0, options={"boundary": "edge-only"}, mesh=cage
    )
    rep = export_step(s, tmp_path / "grid.step", {})
    assert rep["valid"] and not rep["closed"] and rep["max_deviation"] <= rep["tol"]
    shape = read_step(tmp_path / "grid.step")
    assert shape_is_valid(shape)
    _, _, surfaces, _ = read_faces(tmp_path / "grid.step")
    # Edge-only boundary: the limit boundary is the cubic B-spline of the boundary
    # polygon (points (a + 4 v + b) / 6 at the boundary vertices away from the corners).
    bottom = P[[i * (ny + 1) for i in range(nx + 1)]]
    pts = (bottom[:-2] + 4 * bottom[1:-1] + bottom[2:]) / 6
    assert distances(surfaces, pts[1:-1]).max() < 1e-9


def test_regular_doo_sabin_torus_is_exact_biquadratic(tmp_path):
    from scipy.interpolate import BSpline as SciBSpline

    nu, nv = 12, 8
    P, faces = torus_cage(nu, nv)
    P = P + np.random.default_rng(3).normal(scale=0.05, size=P.shape)
    cage = ControlMesh(vertices=P, topology=topology_from_faces(faces=faces))
    s = Surface(cage=cage, scheme="doo-sabin", levels=0, options={}, mesh=cage)
    rep = export_step(s, tmp_path / "ds.step", {})
    assert rep["closed"] and rep["faces"] == 4  # packed: the vertex grid in 4 blocks
    _, solids, surfaces, kinds = read_faces(tmp_path / "ds.step")
    assert solids == 1 and all(kinds)
    net = P.reshape(nu, nv, 3)
    ext = np.concatenate([net[-1:], net, net[:2]], axis=0)
    ext = np.concatenate([ext[:, -1:], ext, ext[:, :2]], axis=1)
    Tu, Tv = np.arange(nu + 6) - 2.0, np.arange(nv + 6) - 2.0
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, nu, 25), rng.uniform(0, nv, 25)
    bu = SciBSpline.design_matrix(u, Tu, 2).toarray()
    bv = SciBSpline.design_matrix(v, Tv, 2).toarray()
    assert distances(surfaces, np.einsum("ki,ijd,kj->kd", bu, ext, bv)).max() < 1e-9


def test_semi_sharp_crease_is_fitted_within_tol(tmp_path):
    from cgdsl.kernel.subdivision.refine import Tags

    P, faces = torus_cage(12, 6)
    t = topology_from_faces(faces=faces)
    ring = np.array([[i * 6, ((i + 1) % 12) * 6] for i in range(12)])  # outer equator
    sharp = np.full(12, 1.5)
    cage = ControlMesh(vertices=P, topology=t, crease_edges=ring, crease_sharpness=sharp)
    s = Surface(cage=cage, scheme="catmull-clark", levels=0, options={}, mesh=cage)
    rep = export_step(s, tmp_path / "semi.step", {})
    assert rep["closed"] and rep["faces_fitted"] > 0 and rep["max_deviation"] <= rep["tol"]
    _, solids, surfaces, _ = read_faces(tmp_path / "semi.step")
    assert solids == 1
    # Independent samples: refine with the crease tags until the sharpness has decayed
    # (1.5 -> 0.5 -> 0), then the smooth limit formula holds at every vertex.
    es = np.zeros(t.n_edges)
    es[t.edge_index(ring)] = 1.5
    steps = refine_levels(t, "catmull-clark", 4, Tags(edge_sharpness=es))
    X = P
    for st in steps:
        X = st.matrix @ X
    lim = cc_limit(X, steps[-1].topology.faces())
    near = np.abs(lim[:, 2]) < 0.3  # the band around the crease
    assert distances(surfaces, lim[near][::17]).max() <= rep["tol"]


def test_boolean_failure_is_reported_at_the_node_span(tmp_path):
    from cgdsl.errors import Span

    P, faces = torus_cage()
    X, fine = refined_limit(P, faces, 1)
    tris = np.array([[f[0], f[1], f[2]] for f in fine] + [[f[0], f[2], f[3]] for f in fine])
    span = Span("part.cg", 3, 5, 3, 20)
    odd = Solid(X, tris, True, node=Node("warp", {}, span=span))
    with pytest.raises(ExportError) as info:
        export_step(odd, tmp_path / "x.step", {})
    assert info.value.span == span


def test_rational_sphere_step_is_an_exact_solid(tmp_path):
    from cgdsl.geometry.step_exact import exact_volume
    from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage

    R = 20.0
    c = nurbs_sphere_cage(R)
    s = nu_surface(c)
    rep = export_step(s, tmp_path / "sphere.step", {})
    assert rep["closed"] and rep["faces_fitted"] == 0
    shape, solids, surfaces, kinds = read_faces(tmp_path / "sphere.step")
    assert solids == 1 and all(kinds)
    samples = sampled_points(surfaces, 60)
    assert np.abs(np.linalg.norm(samples, axis=1) - R).max() < 1e-9
    assert abs(exact_volume(shape) - 4 / 3 * np.pi * R**3) < 1e-7 * 4 / 3 * np.pi * R**3


_BOOL_SRC = """cage = box_cage(size=[20, 20, 20], divisions=[2, 2, 2]);
s = catmull_clark(cage, levels = 2);
part = s - cylinder(r = 2, h = 40, center = true);
"""


class _NotDone:
    """Stands in for BRepAlgoAPI_Cut: the algorithm ran and reports failure."""

    def __init__(self, *args):
        pass

    def IsDone(self):  # noqa: N802 (OCCT's name)
        return False


class _Raises:
    """Stands in for BRepAlgoAPI_Cut: OCCT throws a Standard_Failure."""

    def __init__(self, *args):
        from OCP.Standard import Standard_Failure

        raise Standard_Failure("BOPAlgo: self-interfering arguments")


@pytest.mark.parametrize("fake, needle", [(_NotDone, "OCCT difference failed"),
                                          (_Raises, "self-interfering")])
def test_occt_boolean_failure_is_at_the_operator_and_falls_back_only_if_allowed(
    tmp_path, monkeypatch, fake, needle
):
    import OCP.BRepAlgoAPI

    from cgdsl.eval.evaluator import evaluate_source

    part = evaluate_source(_BOOL_SRC, "part.cg").names["part"]
    monkeypatch.setattr(OCP.BRepAlgoAPI, "BRepAlgoAPI_Cut", fake)
    with pytest.raises(ExportError) as info:
        export_step(part, tmp_path / "p.step", {})
    err = info.value
    # the `s - cylinder(...)` expression: line 3, from column 8
    assert (err.span.file, err.span.line, err.span.column) == ("part.cg", 3, 8)
    assert needle in err.message and "faceted_fallback=true" in err.message
    assert not (tmp_path / "p.step").exists()
    rep = export_step(part, tmp_path / "p.step", {"faceted_fallback": True})
    assert rep["valid"] and any("faceted fallback" in n and needle in n for n in rep["notes"])
    # the fallback is the manifold3d mesh of the part: its volume, read back by OCCT
    shape, solids, _surfaces, kinds = read_faces(tmp_path / "p.step")
    assert solids == 1 and not any(kinds)  # triangles, no B-spline faces
    mesh_vol, _ = mesh_volume_area(part.vertices, part.triangles)
    assert abs(volume(shape) - mesh_vol) < 1e-6 * abs(mesh_vol)


def measured_edge_normal_jumps(shape, samples: int = 9) -> tuple[float, int]:
    """Largest angle (degrees) between the normals of the two faces on each shared edge.

    Independent of our fitting: points along each edge (BRepAdaptor_Curve) are projected
    onto both faces' surfaces (GeomAPI_ProjectPointOnSurf) and the normals taken there by
    GeomLProp_SLProps, flipped for reversed faces. Returns (worst angle, edges checked).
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.GeomLProp import GeomLProp_SLProps
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    edge_faces = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, edge_faces)
    worst, checked = 0.0, 0
    for i in range(1, edge_faces.Extent() + 1):
        faces = list(edge_faces.FindFromIndex(i))
        edge = TopoDS.Edge_s(edge_faces.FindKey(i))
        if len(faces) != 2 or BRep_Tool.Degenerated_s(edge):
            continue
        curve = BRepAdaptor_Curve(edge)
        ts = np.linspace(curve.FirstParameter(), curve.LastParameter(), samples)[1:-1]
        normals = []
        for f in faces:
            face = TopoDS.Face_s(f)
            surf = BRep_Tool.Surface_s(face)
            sign = -1.0 if face.Orientation() == TopAbs_REVERSED else 1.0
            rows = []
            for t in ts:
                proj = GeomAPI_ProjectPointOnSurf(curve.Value(float(t)), surf)
                u, v = proj.LowerDistanceParameters()
                n = GeomLProp_SLProps(surf, u, v, 1, 1e-9).Normal()
                rows.append(sign * np.array([n.X(), n.Y(), n.Z()]))
            normals.append(np.array(rows))
        cos = np.clip(np.einsum("kd,kd->k", *normals), -1, 1)
        worst = max(worst, float(np.degrees(np.arccos(cos)).max()))
        checked += 1
    return worst, checked


@pytest.mark.parametrize("cage", ["cube", "pyramid"])
def test_reported_normal_gap_bounds_the_measured_jump_across_face_edges(tmp_path, cage):
    # Measured: cube 0.31 deg across its 12 edges (reported 0.47), pyramid 0.14 (0.35).
    V, F = (CUBE_V, CUBE_F) if cage == "cube" else (PYR_V, PYR_F)
    rep = export_step(surface(V, F), tmp_path / "c.step", {})
    assert rep["faces_fitted"] > 0
    shape, *_ = read_faces(tmp_path / "c.step")
    jump, edges = measured_edge_normal_jumps(shape)
    assert edges == (12 if cage == "cube" else 32)
    assert 0 < jump <= rep["max_normal_gap_deg"] + 1e-6  # the report is an upper bound
    assert rep["max_normal_gap_deg"] < 2.0  # and small: near-G1 faces


def face_shapes(shape) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Per face: area, isoperimetric ratio 4 pi A / P^2; non-degenerate edge lengths;
    bounding-box diagonal (OCCT's own measures of the read-back shape)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    def mass(s, surface):
        g = GProp_GProps()
        (BRepGProp.SurfaceProperties_s if surface else BRepGProp.LinearProperties_s)(s, g)
        return g.Mass()

    areas, ratios, edges = [], [], []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        a, p = mass(ex.Current(), True), mass(ex.Current(), False)
        areas.append(a)
        ratios.append(4 * np.pi * a / p**2)
        ex.Next()
    ex = TopExp_Explorer(shape, TopAbs_EDGE)
    while ex.More():
        edges.append(mass(ex.Current(), False))
        ex.Next()
    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    e = np.array(edges)
    diag = float(np.linalg.norm([x1 - x0, y1 - y0, z1 - z0]))
    return np.array(areas), np.array(ratios), e[e > 0], diag


@pytest.mark.parametrize("model", ["cube", "pyramid", "mouse"])
def test_no_step_face_is_a_sliver(tmp_path, model):
    # Measured: the mouse's thinnest face has 4 pi A / P^2 = 0.28 (a 1:30 rectangle has
    # 0.10), its smallest face 4.3 % of the largest, its shortest edge 6.8 % of the size.
    if model == "mouse":
        from cgdsl.eval.evaluator import evaluate_source

        src = (pathlib.Path(__file__).parents[2] / "models" / "mouse.cg").read_text()
        value = evaluate_source(src, "mouse.cg", params={"levels": 2}).names["part"]
    else:
        value = surface(*((CUBE_V, CUBE_F) if model == "cube" else (PYR_V, PYR_F)))
    export_step(value, tmp_path / "m.step", {})
    shape, *_ = read_faces(tmp_path / "m.step")
    areas, ratios, edges, diag = face_shapes(shape)
    assert ratios.min() > 0.1
    assert areas.min() > 0.01 * areas.max()
    assert edges.min() > 0.01 * diag
