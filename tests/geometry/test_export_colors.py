"""Colours in mesh files: 3MF base materials read back by lib3mf, OBJ + MTL read back by
trimesh; the build moves the MTL with its OBJ; uncoloured files have no materials."""

from __future__ import annotations

import textwrap
import zipfile

import numpy as np
import pytest

import cgdsl

SCRIPT = textwrap.dedent(
    """
    a = color("red") cube(2);
    b = color([0, 0.5, 1, 0.5]) translate([3, 0, 0]) cylinder(r = 1, h = 2);
    c = translate([0, 5, 0]) cube(1);
    export([a, b, c], "abc.3mf");
    export(c, "plain.3mf");
    export(color("#ff8000") cube(1), "orange.obj");
    export(cube(1), "plain.obj");
    export(color("teal", 0.75) catmull_clark(box_cage(size = [2, 2, 2]), levels = 2), "s.obj");
    """
)


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    root = tmp_path_factory.mktemp("colors")
    (root / "c.cg").write_text(SCRIPT)
    res = cgdsl.run(root / "c.cg", out_dir=root / "out")
    assert not [w for w in res.warnings]
    return root / "out"


def test_3mf_materials_read_by_lib3mf(out):
    lib3mf = pytest.importorskip("lib3mf")
    model = lib3mf.get_wrapper().CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(out / "abc.3mf"))
    objs = model.GetMeshObjects()
    got = []
    while objs.MoveNext():
        obj = objs.GetCurrentMeshObject()
        rid, pid, has = obj.GetObjectLevelProperty()
        if not has:
            got.append((obj.GetName(), None))
            continue
        c = model.GetBaseMaterialGroupByID(rid).GetDisplayColor(pid)
        got.append((obj.GetName(), (c.Red, c.Green, c.Blue, c.Alpha)))
        assert obj.IsManifoldAndOriented()
    assert got == [
        ("part", (255, 0, 0, 255)),
        ("part 2", (0, 128, 255, 128)),
        ("part 3", None),
    ]
    with zipfile.ZipFile(out / "plain.3mf") as z:
        assert b"basematerials" not in z.read("3D/3dmodel.model")


def test_obj_with_mtl_read_by_trimesh(out):
    trimesh = pytest.importorskip("trimesh")
    assert (out / "orange.mtl").is_file() and (out / "s.mtl").is_file()
    assert not (out / "plain.mtl").exists()
    mesh = trimesh.load(out / "orange.obj", force="mesh", process=False)
    diffuse = np.asarray(mesh.visual.material.diffuse)
    np.testing.assert_array_equal(diffuse, [255, 128, 0, 255])
    assert len(mesh.faces) == 12
    surf = trimesh.load(out / "s.obj", force="mesh", process=False)
    np.testing.assert_array_equal(np.asarray(surf.visual.material.diffuse)[:3], [0, 128, 128])
    # trimesh 5.2 reads no MTL transparency; the MTL standard's dissolve line carries it
    assert "d 0.75" in (out / "s.mtl").read_text().splitlines()
    plain = trimesh.load(out / "plain.obj", force="mesh", process=False)
    assert getattr(plain.visual, "material", None) is None or (
        plain.visual.kind is None
    )
