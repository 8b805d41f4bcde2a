"""Exporters: each format read back by an independent reader (trimesh, lib3mf, OCP,
ezdxf, xml, json), same input -> same bytes, atomic failure, option checking."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
import trimesh

from cgdsl.errors import ExportError
from cgdsl.geometry import booleans as B
from cgdsl.geometry import primitives as P
from cgdsl.geometry import transforms as T
from cgdsl.geometry.export import write_export
from cgdsl.geometry.meshes import make_solid, signed_volume
from cgdsl.geometry.step_faceted import read_step, shape_is_valid, shape_volume
from cgdsl.model import Node, Polygon, frozen_array


@pytest.fixture(scope="module")
def part():
    plate = P.box((30, 20, 4))
    holes = [T.translate([x, 10, -1], P.cylinder(h=6, r=2, fn=24)) for x in (8, 22)]
    return B.difference(plate, *holes)


SQUARE = Polygon(frozen_array([[0, 0], [10, 0], [10, 5], [0, 5]]), True)
ARC = Polygon(frozen_array([[0, 0, 0], [1, 1, 0.5], [2, 0, 1]]), False)


def _twice(value, tmp_path, name, options=None):
    a, b = tmp_path / "a" / name, tmp_path / "b" / name
    ra = write_export(value, a, dict(options or {}))
    write_export(value, b, dict(options or {}))
    assert a.read_bytes() == b.read_bytes(), f"{name} is not deterministic"
    return a, ra


def test_stl_binary_watertight_and_deterministic(tmp_path, part):
    path, report = _twice(part, tmp_path, "p.stl")
    tm = trimesh.load(path)
    assert tm.is_watertight and tm.is_winding_consistent
    assert report["watertight"] and report["triangles"] == len(part.triangles)
    assert tm.volume == pytest.approx(signed_volume(part.vertices, part.triangles), rel=1e-6)
    assert path.read_bytes()[:5] != b"solid"  # binary


def test_3mf_read_by_lib3mf(tmp_path, part):
    import lib3mf

    path, report = _twice(part, tmp_path, "p.3mf")
    with zipfile.ZipFile(path) as z:
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    wrapper = lib3mf.get_wrapper()
    model = wrapper.CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(path))
    objs = model.GetMeshObjects()
    assert objs.MoveNext()
    mesh = objs.GetCurrentMeshObject()
    assert mesh.GetTriangleCount() == len(part.triangles)
    assert mesh.GetVertexCount() == len(part.vertices)
    assert mesh.IsManifoldAndOriented()
    v = np.array([mesh.GetVertex(i).Coordinates[0:3] for i in range(mesh.GetVertexCount())])
    np.testing.assert_allclose(v, part.vertices, rtol=1e-7, atol=1e-6)


def test_faceted_step_is_a_valid_solid_with_the_mesh_volume(tmp_path, part):
    path, report = _twice(part, tmp_path, "p.step", {"faceted": True})
    text = path.read_text()
    assert "FILE_NAME('part','2000-01-01T00:00:00'" in text
    assert "AUTOMOTIVE_DESIGN" in text and "PRODUCT('part','part'" in text
    assert "SI_UNIT(.MILLI.,.METRE.)" in text
    shape = read_step(path)
    assert shape_is_valid(shape)
    assert shape_volume(shape) == pytest.approx(signed_volume(part.vertices, part.triangles),
                                                rel=1e-9)
    assert report["faces"] < len(part.triangles)  # coplanar triangles merged


def test_exact_step_of_primitives_and_booleans_by_default(tmp_path, part):
    from cgdsl.geometry.step_exact import exact_volume

    path, report = _twice(part, tmp_path, "e.step")
    assert report["kind"] == "exact"
    shape = read_step(path)
    assert shape_is_valid(shape)
    # 30 x 20 x 4 plate minus two through holes of radius 2 (analytic cylinders).
    assert exact_volume(shape) == pytest.approx(30 * 20 * 4 - 2 * np.pi * 4 * 4, rel=1e-9)


def test_step_refuses_open_meshes(tmp_path):
    b = P.box(1)
    open_box = make_solid(b.vertices, b.triangles[:-2], Node("mesh", {}))
    with pytest.raises(ExportError, match="closed solid"):
        write_export(open_box, tmp_path / "o.step", {})
    assert not (tmp_path / "o.step").exists()


def test_polyline_step_wires(tmp_path):
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer

    path, report = _twice([SQUARE, ARC], tmp_path, "c.step")
    shape = read_step(path)
    ex = TopExp_Explorer(shape, TopAbs_EDGE)
    n = 0
    while ex.More():
        n += 1
        ex.Next()
    assert n == 4 + 2 and report["polylines"] == 2


def test_obj_off_glb(tmp_path, part):
    for name in ("p.obj", "p.off", "p.glb"):
        path, _ = _twice(part, tmp_path, name)
        tm = trimesh.load(path, force="mesh", process=True)
        assert tm.is_watertight
        assert tm.volume == pytest.approx(signed_volume(part.vertices, part.triangles), rel=1e-5)


def test_svg_paths_flip_y(tmp_path):
    path, report = _twice([SQUARE, Polygon(frozen_array([[0, 0], [3, 4]]), False)], tmp_path,
                          "s.svg")
    root = ET.parse(path).getroot()
    paths = [e.get("d") for e in root.iter("{http://www.w3.org/2000/svg}path")]
    assert len(paths) == 2 and paths[0].endswith("Z") and not paths[1].endswith("Z")
    # The point (0, 0) is at the bottom-left: largest SVG y.
    first = [float(x) for x in paths[0][2:].split(" L ")[0].split()]
    second = [float(x) for x in paths[0][2:].split(" L ")[2].split()]
    assert first[1] > second[1]
    with pytest.raises(ExportError, match="2D"):
        write_export(ARC, tmp_path / "bad.svg", {})
    contour = Polygon(frozen_array([[0, 0, 10], [1, 0, 10], [0, 1, 10]]), True)
    write_export(contour, tmp_path / "z10.svg", {})
    (d,) = [e.get("d") for e in ET.parse(tmp_path / "z10.svg").getroot().iter(
        "{http://www.w3.org/2000/svg}path")]
    assert d.count(" L ") == 2 and d.endswith("Z")


def test_dxf_read_by_ezdxf(tmp_path):
    import ezdxf

    path, report = _twice([SQUARE, ARC], tmp_path, "d.dxf")
    doc = ezdxf.readfile(path)
    kinds = sorted(e.dxftype() for e in doc.modelspace())
    assert kinds == ["LWPOLYLINE", "POLYLINE"]
    lw = next(e for e in doc.modelspace() if e.dxftype() == "LWPOLYLINE")
    assert lw.closed and [tuple(p[:2]) for p in lw.get_points()] == [
        (0, 0), (10, 0), (10, 5), (0, 5)]


def test_dxf_writes_exact_splines(tmp_path):
    import ezdxf
    from scipy.interpolate import BSpline

    from cgdsl.kernel.bspline.splines import BSplineCurve

    knots = [0, 0, 0, 0.3, 0.7, 1, 1, 1]
    ctrl = [[0, 0], [1, 2], [3, 3], [4, 1], [6, 0]]
    curve = BSplineCurve(2, knots, ctrl)
    poly = Polygon(frozen_array(ctrl), False, exact=curve)
    path, report = _twice(poly, tmp_path, "sp.dxf")
    assert report["splines"] == 1
    (spline,) = list(ezdxf.readfile(path).modelspace())
    assert spline.dxftype() == "SPLINE"
    tool = spline.construction_tool()
    t = np.linspace(0, 1, 11)
    ours = np.array([tuple(p)[:2] for p in tool.points(t)])
    np.testing.assert_allclose(ours, BSpline(np.array(knots, float), np.array(ctrl, float), 2)(t),
                               atol=1e-12)


def test_json_query_results(tmp_path):
    path, report = _twice((SQUARE, (1.5, 2.0), {"n": 3}), tmp_path, "q.json")
    data = json.loads(path.read_text())
    assert data[0]["closed"] is True and data[0]["points"][2] == [10, 5]
    assert data[1] == [1.5, 2.0] and data[2] == {"n": 3}
    with pytest.raises(ExportError, match="query results"):
        write_export(P.box(1), tmp_path / "b.json", {})


def test_unknown_format_and_option(tmp_path, part):
    with pytest.raises(ExportError, match="unknown export format '.xyz'"):
        write_export(part, tmp_path / "p.xyz", {})
    with pytest.raises(ExportError, match="unknown option 'colour'"):
        write_export(part, tmp_path / "p.stl", {"colour": 1})
    with pytest.raises(ExportError, match="cannot write Polygon as STL"):
        write_export(SQUARE, tmp_path / "p.stl", {})
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_faceted_step_welds_coincident_pole_vertices(tmp_path):
    # A pyramid whose apex is a collapsed ring of 4 vertices plus a pole (as subdivided
    # NURBS spheres have): closed by indices, with zero-length edges OCCT cannot face.
    base = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    v = np.array(base + [[0, 0, 1]] * 5, dtype=float)
    tris = [[0, 2, 1], [0, 3, 2]]
    for i in range(4):
        j = (i + 1) % 4
        tris += [[i, j, 4 + j], [i, 4 + j, 4 + i], [8, 4 + i, 4 + j]]
    solid = make_solid(v, tris, Node("mesh", {}))
    assert solid.closed
    path, report = _twice(solid, tmp_path, "pyr.step")
    shape = read_step(path)
    assert shape_is_valid(shape)
    assert shape_volume(shape) == pytest.approx(4 / 3, rel=1e-12)


def test_stl_of_a_list_of_solids_holds_every_shell(tmp_path):
    parts = [P.box(1), T.translate([3, 0, 0], P.sphere(1, fn=16))]
    report = write_export(parts, tmp_path / "two.stl", {})
    tm = trimesh.load(tmp_path / "two.stl")
    assert report["watertight"] and len(tm.split(only_watertight=False)) == 2
    assert tm.volume == pytest.approx(sum(signed_volume(p.vertices, p.triangles) for p in parts))


def test_empty_solid(tmp_path):
    empty = B.intersection(P.box(1), T.translate([5, 0, 0], P.box(1)))
    report = write_export(empty, tmp_path / "e.stl", {})
    assert report["triangles"] == 0
    with pytest.raises(ExportError, match="empty"):
        write_export(empty, tmp_path / "e.step", {})


def test_step_of_several_solids(tmp_path):
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    parts = [P.box(1), T.translate([3, 0, 0], P.box(2))]
    path, report = _twice(parts, tmp_path, "two.step")
    shape = read_step(path)
    assert shape_is_valid(shape)
    ex, n = TopExp_Explorer(shape, TopAbs_SOLID), 0
    while ex.More():
        n += 1
        ex.Next()
    assert n == 2 and shape_volume(shape) == pytest.approx(9.0, rel=1e-12)


def test_3mf_objects_get_distinct_names(tmp_path):
    import lib3mf

    write_export([P.box(1), T.translate([2, 0, 0], P.box(1))], tmp_path / "two.3mf", {})
    model = lib3mf.get_wrapper().CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(tmp_path / "two.3mf"))
    objects, names = model.GetMeshObjects(), []
    while objects.MoveNext():
        names.append(objects.GetCurrentMeshObject().GetName())
    assert names == ["part", "part 2"]


def test_float32_formats_refuse_coordinates_they_cannot_hold(tmp_path):
    """STL and glTF store float32: a part reaching 1e39 would be written as INF."""
    huge = T.scale([1e39, 1e39, 1e39], P.box((1, 1, 1)))
    for name in ("big.stl", "big.glb"):
        with pytest.raises(ExportError, match="float32 coordinates"):
            write_export(huge, tmp_path / name, {})
        assert not (tmp_path / name).exists()


def test_stl_normals_agree_with_the_stored_float32_corners(tmp_path):
    """A thin triangle far from the origin: rounding its corners to float32 turns its
    normal by more than 1e-3, so the stored normal must come from the stored corners."""
    v = np.array([
        [-26.00930997635675, -12.826371099072606, 139.99999928831923],
        [-26.792506102701108, -11.097819376337096, 139.9999998466529],
        [-26.791915344594813, -11.097574181601727, 139.9986000991874],
        [-26.4, -12.0, 100.0],
    ])  # float64 corners: the float64 normal of face 0 differs from the float32 one by 1.7e-3
    t = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    from cgdsl.geometry.mesh_io import stl_bytes

    data = stl_bytes(v, t)
    rec = np.frombuffer(
        data[84:], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    )
    p = rec["v"].astype(np.float64)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.abs(n - rec["n"]).max() < 1e-6
