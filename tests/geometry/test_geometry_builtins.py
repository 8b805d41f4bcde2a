"""The geometry builtins through the language: each builtin, the transform chain form,
booleans as operators and functions, import_mesh, and errors at the call position."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from cgdsl.errors import CgdslError
from cgdsl.eval.diagnostics import render_error
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.model import ControlMesh, Polygon, Solid


def run(text: str, root=None):
    return evaluate_source(text, "t.cg", root=root) if root else evaluate_source(text, "t.cg")


def names(text: str, root=None) -> dict:
    return run(text, root).names


def volume(s: Solid) -> float:
    m = trimesh.Trimesh(s.vertices, s.triangles, process=False)
    assert m.is_watertight and m.is_winding_consistent
    return m.volume


def error(text: str, root=None) -> str:
    with pytest.raises(CgdslError) as info:
        run(text, root)
    err = info.value
    assert err.span is not None, "errors must point at the script"
    return render_error(err, {"t.cg": text})


def test_primitives_and_options():
    n = names(
        "a = cube(2); b = box([1, 2, 3], center = true); c = sphere(d = 4, fn = 64);"
        "d = cylinder(h = 2, d = 2, fn = 6); e = cone(h = 3, r1 = 1, fn = 12);"
        "f = torus(R = 3, r = 1, fn = 32); g = cylinder(h = 1, r1 = 1, r2 = 0.5, fn = 8);"
    )
    assert volume(n["a"]) == pytest.approx(8)
    np.testing.assert_allclose(n["b"].vertices.min(axis=0), [-0.5, -1, -1.5])
    assert np.linalg.norm(n["c"].vertices, axis=1).max() == pytest.approx(2)
    assert volume(n["d"]) == pytest.approx(2 * 6 / 2 * math.sin(2 * math.pi / 6))  # hexagon
    assert volume(n["e"]) == pytest.approx(3 / 3 * 6 * math.sin(math.pi / 6))
    assert all(isinstance(v, Solid) for v in n.values())


def test_transform_chains_and_function_form():
    n = names(
        "a = translate([1, 2, 3]) cube(1);"
        "b = translate([1, 2, 3], cube(1));"
        "c = rotate([0, 0, 90]) translate([1, 0, 0]) cube(1);"
        "d = rotate(90, [1, 0, 0], cube(1));"
        "e = scale(2) cube(1); f = mirror([1, 0, 0]) cube(1);"
        "g = multmatrix([[1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]) cube(1);"
        "h = rotate(90, cube(1), v = [0, 1, 0]);"
    )
    np.testing.assert_allclose(n["a"].vertices, n["b"].vertices)
    np.testing.assert_allclose(n["a"].vertices.min(axis=0), [1, 2, 3])
    np.testing.assert_allclose(n["c"].vertices.min(axis=0), [-1, 1, 0], atol=1e-15)
    np.testing.assert_allclose(n["d"].vertices.min(axis=0), [0, -1, 0], atol=1e-15)
    assert volume(n["e"]) == pytest.approx(8) and volume(n["f"]) == pytest.approx(1)
    np.testing.assert_allclose(n["g"].vertices.min(axis=0), [5, 0, 0])
    np.testing.assert_allclose(n["h"].vertices.min(axis=0), [0, 0, -1], atol=1e-15)


def test_booleans_operators_and_lists():
    n = names(
        "plate = cube([20, 10, 2]);"
        "holes = [for (x = [5, 15]) translate([x, 5, -1]) cylinder(h = 4, r = 1, fn = 16)];"
        "a = difference(plate, holes);"
        "b = plate - holes[0] - holes[1];"
        "c = cube(2) + translate([1, 0, 0]) cube(2);"
        "d = cube(2) & translate([1, 1, 1]) cube(2);"
        "e = union(cube(1), [translate([2, 0, 0]) cube(1), translate([4, 0, 0]) cube(1)]);"
    )
    prism = 16 / 2 * math.sin(2 * math.pi / 16)
    assert volume(n["a"]) == pytest.approx(400 - 2 * 2 * prism)
    assert volume(n["b"]) == pytest.approx(volume(n["a"]))
    assert volume(n["c"]) == pytest.approx(12) and volume(n["d"]) == pytest.approx(1)
    assert volume(n["e"]) == pytest.approx(3)


def test_polygon_extrudes_and_members():
    n = names(
        "p = polygon([[0, 0], [4, 0], [4, 3]]);"
        "q = polygon([[0, 0, 0], [1, 1, 1]], closed = false);"
        "a = linear_extrude(height = 2) p; b = linear_extrude(2, p);"
        "c = rotate_extrude(polygon([[1, 0], [2, 0], [2, 1], [1, 1]]), fn = 200);"
        "area = p.area; v = a.volume; s = cube(1).area;"
    )
    assert isinstance(n["p"], Polygon) and n["p"].closed and not n["q"].closed
    assert volume(n["a"]) == pytest.approx(12) and volume(n["b"]) == pytest.approx(12)
    assert volume(n["c"]) == pytest.approx(2 * math.pi * 1.5 * 1, rel=1e-3)
    assert n["area"] == 6 and n["v"] == pytest.approx(12) and n["s"] == pytest.approx(6)


def test_polyhedron_validation_and_clockwise_faces():
    pts = "[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]"
    ccw = "[[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]"
    cw = "[[0, 1, 2], [0, 3, 1], [1, 3, 2], [0, 2, 3]]"
    n = names(f"a = polyhedron({pts}, {ccw});")
    assert volume(n["a"]) == pytest.approx(1 / 6)
    result = run(f"b = polyhedron({pts}, {cw});")
    assert volume(result.names["b"]) == pytest.approx(1 / 6)
    assert any("clockwise" in w.message for w in result.warnings)


@pytest.mark.parametrize(
    "faces, message",
    [
        ("[[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 7]]", "face 3 uses vertex index 7"),
        ("[[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 3]]", "face 3 is degenerate"),
        ("[[0, 2, 1], [0, 3, 1], [1, 2, 3], [0, 3, 2]]", "inconsistent orientation"),
        ("[[0, 1]]", "face 0 has 2 vertices"),
        ("[[0, 2, 1.5]]", "not an integer in range"),
        ("[[0, 2, 1e300]]", "not an integer in range"),
        # three faces on the edge 0-1: named with its vertices and every face on it
        ("[[0, 1, 2], [1, 0, 3], [0, 1, 3]]",
         "non-manifold edge (0, 1): shared by 3 faces (0, 1, 2)"),
    ],
)
def test_polyhedron_errors_point_at_the_call(faces, message):
    head = "a = polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "
    text = f"{head}{faces});"
    rendered = error(text)
    # the caret sits under the faces argument: column of its first character, 1-based
    assert message in rendered and f"t.cg:1:{len(head) + 1}:" in rendered
    assert rendered.splitlines()[2].endswith("^" * len(faces))


def test_polyhedron_refuses_zero_area_faces():
    from cgdsl.errors import GeometryError

    # the audit's case: two copies of a collinear triangle close up into a volume-0 part
    head = "a = polyhedron([[0, 0, 0], [2, 0, 0], [1, 0, 0]], "
    text = head + "[[0, 2, 1], [0, 1, 2]]);"
    with pytest.raises(GeometryError) as info:
        run(text)
    assert info.value.span is not None and info.value.span.column == len(head) + 1
    assert "face 0 has zero area" in info.value.message
    # a closed tetrahedron whose last vertex is pushed onto the line 0-1: faces 1 (0, 1, 3)
    # becomes collinear while face 0 keeps its area
    with pytest.raises(GeometryError, match="face 1 has zero area"):
        run("a = polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, 0, 0]],"
            " [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]);")


def test_polyhedron_keeps_planar_ngons_and_small_parts():
    # a hexagonal prism: two planar hexagons and six planar quads, as a cage would have
    ring = [[math.cos(k * math.pi / 3), math.sin(k * math.pi / 3)] for k in range(6)]
    pts = [[x, y, 0] for x, y in ring] + [[x, y, 1] for x, y in ring]
    faces = [[5, 4, 3, 2, 1, 0], [6, 7, 8, 9, 10, 11]]
    faces += [[k, (k + 1) % 6, (k + 1) % 6 + 6, k + 6] for k in range(6)]
    v = volume(names(f"a = polyhedron({pts}, {faces});")["a"])
    assert v == pytest.approx(3 * math.sqrt(3) / 2)  # regular hexagon of side 1, height 1
    # a tetrahedron 1e-7 across: absolute areas ~1e-14, relative to its size they are fine
    n = names("a = scale(1) polyhedron([[0, 0, 0], [1e-7, 0, 0], [0, 1e-7, 0], [0, 0, 1e-7]],"
              " [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]);")
    assert volume(n["a"]) == pytest.approx(1e-21 / 6)


@pytest.mark.parametrize(
    "expr",
    ["sphere(1)", "sphere(1, fn = 5)", "sphere(r = 3, fn = 64)", "cylinder(h = 2, r = 1)",
     "cylinder(h = 2, r1 = 1, r2 = 0)", "cone(h = 2, r1 = 1, r2 = 0)", "torus(3, 1)",
     "cube(1)", "rotate([30, 40, 50]) scale([1, 2, 3]) sphere(1)",
     "rotate_extrude(polygon([[0, 0], [1, 0], [1, 1], [0, 1]]))",
     "linear_extrude(2, scale = 0) polygon([[0, 0], [1, 0], [0, 1]])"],
)
def test_primitives_make_no_zero_area_triangles(expr):
    # why the zero-area check lives in polyhedron() and import_mesh only: primitives
    # (poles, apexes, axis points included) and transforms never produce such faces
    s = names(f"a = {expr};")["a"]
    p, t = s.vertices, s.triangles
    area = 0.5 * np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]), axis=1)
    diag2 = np.sum((p.max(axis=0) - p.min(axis=0)) ** 2)
    assert area.min() > 1e-6 * diag2


def test_import_mesh_refuses_zero_area_faces(tmp_path):
    from cgdsl.errors import GeometryError

    # a closed tetrahedron with vertex 4 on the segment 1-2 (1-based): face 2 is collinear
    (tmp_path / "flat.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0.5 0 0\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n")
    text = 'c = import_mesh("flat.obj");'
    with pytest.raises(GeometryError) as info:
        evaluate_source(text, str(tmp_path / "t.cg"), root=tmp_path)
    assert "face 1 has zero area" in info.value.message and "flat.obj" in info.value.message
    assert info.value.span is not None and info.value.span.column == 5


@pytest.mark.parametrize(
    "text, message",
    [
        ("a = cube(1) - polyhedron([[0,0,0],[1,0,0],[0,1,0]], [[0,1,2]]);",
         "boolean on an open mesh"),
        ("a = sphere(r = -1);", "sphere radius r must be a finite number > 0"),
        ("a = translate([1, 2], 5);", "must be a solid, polygon, mesh or surface"),
        ("a = linear_extrude(height = 1) polygon([[0,0],[1,1],[1,0],[0,1]]);", "not simple"),
        ("a = rotate_extrude(polygon([[-1, 0], [1, 0], [1, 1]]));", "crosses the axis"),
        ("a = cylinder(h = 1, r = 1, d = 2);", "either r or d"),
        ("a = multmatrix([[1, 0], [0, 1]], cube(1));", "4x4 or 3x4"),
        ('a = import_mesh("missing.obj");', "missing.obj"),
    ],
)
def test_errors_at_the_call(text, message):
    rendered = error(text)
    assert message in rendered and "t.cg:1:" in rendered


def test_import_mesh_relative_to_the_script(tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "tet.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n"
        "t crease 2/1/0 0 1 10\n")
    script = tmp_path / "m.cg"
    script.write_text('cage = import_mesh("parts/tet.obj"); s = solid(cage);\n')
    import cgdsl

    result = cgdsl.run(script)
    cage = result.names["cage"]
    assert isinstance(cage, ControlMesh) and cage.topology.n_faces == 4
    assert cage.crease_sharpness[0] == math.inf
    assert volume(result.names["s"]) == pytest.approx(1 / 6)
    (tmp_path / "bad.cg").write_text('c = import_mesh("../../etc/passwd.obj");\n')
    with pytest.raises(CgdslError):
        cgdsl.run(tmp_path / "bad.cg")


def test_hull_builtin():
    n = names("a = hull(cube(1), translate([2, 0, 0]) cube(1));"
              "b = hull([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]);")
    assert volume(n["a"]) == pytest.approx(3.0)
    assert volume(n["b"]) == pytest.approx(1 / 6)
    assert "flat" in error("a = hull([[0, 0, 0], [1, 0, 0], [0, 1, 0]]);")


def test_offset_builtin():
    n = names("p = offset(polygon([[0, 0], [4, 0], [4, 4], [0, 4]]), delta = 1); a = p.area;"
              "s = linear_extrude(height = 1) offset(polygon([[0, 0], [4, 0], [4, 4]]), r = 0.5);")
    assert n["a"] == pytest.approx(36)
    assert isinstance(n["s"], Solid) and volume(n["s"]) > 8
    assert "removed the whole profile" in error(
        "p = offset(polygon([[0, 0], [1, 0], [1, 1]]), delta = -5);")


def test_named_transform_arguments_with_chains():
    n = names(
        "a = translate(v = [1, 0, 0]) cube(1);"
        "b = rotate(a = 90) cube(1);"
        "c = rotate(a = 90, v = [1, 0, 0]) cube(1);"
        "d = scale(v = [2, 1, 1]) cube(1);"
        "e = mirror(v = [0, 0, 1]) cube(1);"
    )
    np.testing.assert_allclose(n["a"].vertices.min(axis=0), [1, 0, 0])
    np.testing.assert_allclose(n["b"].vertices.min(axis=0), [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(n["c"].vertices.min(axis=0), [0, -1, 0], atol=1e-15)
    assert volume(n["d"]) == pytest.approx(2) and volume(n["e"]) == pytest.approx(1)
    assert "rotate takes" in error("a = rotate(cube(1));")


def test_booleans_of_one_solid_and_of_none():
    n = names("a = union([cube(1)]); b = difference(cube(2));")
    assert volume(n["a"]) == pytest.approx(1) and volume(n["b"]) == pytest.approx(8)
    assert "at least one solid" in error("a = union([]);")
