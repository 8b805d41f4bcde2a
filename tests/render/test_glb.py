"""GLB checked by the Khronos glTF validator (0 errors, 0 warnings) and read back by
trimesh: normals against analytic ones, units and axes, one named node and material per
part."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh

import cgdsl
from cgdsl.geometry.export import write_export
from cgdsl.render.glb import glb_bytes
from cgdsl.render.scene import build_scene, feature_edges, parse_show

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "tests" / "tools"


def _validate(path: Path) -> dict:
    node = shutil.which("node")
    if node is None or not (TOOLS / "node_modules" / "gltf-validator").is_dir():
        pytest.skip("the glTF validator is not installed (needs node; "
                    "`npm install --prefix tests/tools`, done by .ci/run and `make tools`)")
    proc = subprocess.run([node, str(TOOLS / "validate_gltf.mjs"), str(path)],
                          capture_output=True, text=True, timeout=120, check=True)
    return json.loads(proc.stdout)


def _json_chunk(data: bytes) -> dict:
    assert data[:4] == b"glTF"
    (n,) = struct.unpack("<I", data[12:16])
    assert data[16:20] == b"JSON"
    return json.loads(data[20:20 + n])


def _values(src: str) -> list:
    return [e.value for e in cgdsl.run_source(src).exports]


def _coloured(solid, rgba):
    # Solid.color comes with color() (another branch); the writer reads it with getattr
    object.__setattr__(solid, "color", rgba)
    return solid


@pytest.mark.parametrize("src", [
    'export(cube(10), "c.glb");',
    'export(sphere(r = 5, fn = 32), "s.glb");',
    'export(catmull_clark(box_cage(size = [20, 12, 8]), levels = 3), "s.glb");',
    # an open surface (double-sided material)
    'export(bspline_surface([for (i = [0 : 4]) [for (j = [0 : 4]) [10 * i, 10 * j,'
    ' (i - 2) * (j - 2)]]], degree = 3), "b.glb");',
])
def test_validator_reports_nothing(tmp_path: Path, src: str) -> None:
    value = _values(src)[0]
    path = tmp_path / "x.glb"
    write_export(value, path, {})
    report = _validate(path)
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]


def test_parts_colours_and_overlays_validate(tmp_path: Path) -> None:
    a, b = _values('export(cube(10), "a.stl"); export(translate([20, 0, 0]) sphere(4), "b.stl");')
    _coloured(a, (0.9, 0.1, 0.1, 1.0))
    _coloured(b, (0.1, 0.2, 0.9, 0.5))
    surf = _values('c = box_cage(size = [20, 20, 10]);\n'
                   'export(catmull_clark(c.crease(edges = [[0, 1]]), levels = 2), "s.obj");')[0]
    hits = cgdsl.run_source(
        "h = intersect(bspline([[0, 0], [10, 8], [20, -8], [30, 8], [40, 0]]),"
        " bspline([[0, 0], [10, -8], [20, 8], [30, -8], [40, 0]]), tol = 1e-9);").names["h"]
    cage = _values('export(box_cage(size = [3, 3, 3]), "c.obj");')[0]
    scene = build_scene([a, b, surf, hits, cage], parse_show("all"))
    path = tmp_path / "x.glb"
    data = glb_bytes(scene.meshes, scene.lines + [feature_edges(m) for m in scene.meshes])
    path.write_bytes(data)
    report = _validate(path)
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]
    doc = _json_chunk(data)
    names = [n["name"] for n in doc["nodes"]]
    assert names[0] == "cgdsl" and {"cage", "creases", "edges", "points", "wire"} <= set(names)
    mats = doc["materials"]
    # glTF colours are linear: sRGB 0.9 -> 0.7874, 0.1 -> 0.01002 (IEC 61966-2-1)
    assert mats[0]["pbrMetallicRoughness"]["baseColorFactor"] == pytest.approx(
        [0.787412, 0.010023, 0.010023, 1.0], abs=1e-5)
    assert mats[1]["pbrMetallicRoughness"]["baseColorFactor"][3] == pytest.approx(0.5)
    assert mats[1]["alphaMode"] == "BLEND"


def test_one_named_node_per_part(tmp_path: Path) -> None:
    a, b = _values('export(cube(10), "a.stl"); export(translate([20, 0, 0]) cube(4), "b.stl");')
    object.__setattr__(a, "name", "lid")
    object.__setattr__(b, "name", "base")
    path = tmp_path / "two.glb"
    write_export([a, b], path, {})
    doc = _json_chunk(path.read_bytes())
    root = doc["nodes"][0]
    assert [doc["nodes"][i]["name"] for i in root["children"]] == ["lid", "base"]
    scene = trimesh.load(path)  # an independent reader keeps the two nodes
    assert len(scene.geometry) == 2


def test_metres_and_y_up(tmp_path: Path) -> None:
    (box,) = _values('export(translate([0, 0, 5]) cube([10, 20, 30]), "b.stl");')
    path = tmp_path / "b.glb"
    write_export(box, path, {})
    tm = trimesh.load(path, force="mesh")
    # cgdsl (x, y, z) in mm -> glTF (x, z, -y) in m: 10 wide, 30 tall (Y), 20 deep
    assert np.allclose(tm.bounds, [[0, 0.005, -0.020], [0.010, 0.035, 0]], atol=1e-7)


def test_smooth_parts_have_analytic_normals_and_boxes_stay_sharp(tmp_path: Path) -> None:
    (ball,) = _values('export(sphere(r = 10, fn = 48), "s.stl");')
    path = tmp_path / "s.glb"
    write_export(ball, path, {})
    tm = trimesh.load(path, force="mesh", process=False)
    n = np.asarray(tm.vertex_normals)  # trimesh reads the file's NORMAL accessor
    radial = tm.vertices / np.linalg.norm(tm.vertices, axis=1, keepdims=True)
    cos = np.einsum("ij,ij->i", n, radial)
    assert np.median(cos) > 0.9995 and cos.min() > 0.99  # smooth: not faceted
    (box,) = _values('export(cube(10, center = true), "c.stl");')
    write_export(box, tmp_path / "c.glb", {})
    tb = trimesh.load(tmp_path / "c.glb", force="mesh", process=False)
    nb = np.asarray(tb.vertex_normals)
    assert len(tb.vertices) == 24  # 8 corners x 3 faces: split, not averaged
    assert np.allclose(np.sort(np.abs(nb), axis=1), [0, 0, 1], atol=1e-6)


def test_same_bytes_twice(tmp_path: Path) -> None:
    (s,) = _values('export(catmull_clark(box_cage(size = [20, 12, 8]), levels = 2), "s.obj");')
    write_export(s, tmp_path / "a.glb", {})
    write_export(s, tmp_path / "b.glb", {})
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()
