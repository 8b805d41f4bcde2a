"""STEP identity (cgdsl.geometry.step_xde through export): product names, XDE colours and
assemblies, read back by OCCT's own XDE reader (STEPCAFControl_Reader); each shape checked
by BRepCheck_Analyzer and measured by BRepGProp against analytic volumes; the same
script gives the same bytes in one process and across processes."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import pytest

import cgdsl

pytest.importorskip("OCP")

SCRIPT = textwrap.dedent(
    """
    a = color("red") cube(2);
    b = color([0, 0.5, 1, 0.5]) translate([3, 0, 0]) cylinder(r = 1, h = 2);
    s = color("#ff8000") translate([0, 5, 0])
        catmull_clark(box_cage(size = [4, 4, 4], divisions = [1, 1, 1]), levels = 2);
    m = translate([0, -5, 0]) polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                         [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);
    export(a, "lid.step", name = "lid");
    export(s, "blob.step");
    export([a, b, s, m], "set.step", names = ["box", "pin", "blob", "tet"]);
    export([a, b, a], "same.step");
    """
)


def _xde_read(path):
    """[(assembly name or None, [(component name, product name, rgba or None, shape)])]."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Quantity import Quantity_ColorRGBA, Quantity_TOC_sRGB
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFDoc import XCAFDoc_ColorType, XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    reader.SetColorMode(True)
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    assert reader.Transfer(doc)
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())

    def name(label):
        attr = TDataStd_Name()
        if label.FindAttribute(TDataStd_Name.GetID_s(), attr):
            return attr.Get().ToExtString()
        return None

    def color(label):
        c = Quantity_ColorRGBA()
        if not XCAFDoc_DocumentTool.ColorTool_s(doc.Main()).GetColor_s(
            label, XCAFDoc_ColorType.XCAFDoc_ColorSurf, c
        ):
            return None
        return (*c.GetRGB().Values(Quantity_TOC_sRGB), c.Alpha())

    out = []
    free = TDF_LabelSequence()
    shapes.GetFreeShapes(free)
    for i in range(1, free.Length() + 1):
        label = free.Value(i)
        if not shapes.IsAssembly_s(label):
            out.append((None, [(None, name(label), color(label), shapes.GetShape_s(label))]))
            continue
        comps = TDF_LabelSequence()
        shapes.GetComponents_s(label, comps)
        parts = []
        for j in range(1, comps.Length() + 1):
            comp = comps.Value(j)
            ref = TDF_Label()
            assert shapes.GetReferredShape_s(comp, ref)
            parts.append((name(comp), name(ref), color(ref), shapes.GetShape_s(ref)))
        out.append((name(label), parts))
    return out


def _valid_volume(shape):
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    assert BRepCheck_Analyzer(shape).IsValid()
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, 1e-9)
    return props.Mass()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("xde")
    (root / "parts.cg").write_text(SCRIPT)
    out = root / "out"
    cgdsl.run(root / "parts.cg", out_dir=out)
    return root, out


def test_single_part_named_and_coloured(built):
    _, out = built
    (only,) = _xde_read(out / "lid.step")
    assert only[0] is None
    (_, product, rgba, shape) = only[1][0]
    assert product == "lid"
    assert rgba == pytest.approx((1.0, 0.0, 0.0, 1.0), abs=1e-6)
    assert _valid_volume(shape) == pytest.approx(8.0, rel=1e-9)
    # a surface without a name takes the file's stem; its colour is kept
    ((_, [(_, product, rgba, shape)]),) = _xde_read(out / "blob.step")
    assert product == "blob"
    assert rgba == pytest.approx((1.0, 128 / 255, 0.0, 1.0), abs=1e-6)
    assert shape.ShapeType().name == "TopAbs_SOLID"


def test_assembly_labels_names_colours_shapes(built):
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    _, out = built
    ((asm, parts),) = _xde_read(out / "set.step")
    assert asm == "set"
    assert [p[1] for p in parts] == ["box", "pin", "blob", "tet"]
    assert [p[0] for p in parts] == ["box", "pin", "blob", "tet"]  # instance names too
    expected = [(1, 0, 0, 1), (0, 0.5, 1, 0.5), (1, 128 / 255, 0, 1), None]
    for (_, _, rgba, _), want in zip(parts, expected):
        if want is None:
            assert rgba is None
        else:
            assert rgba == pytest.approx(want, abs=1e-6)
    vols = [_valid_volume(p[3]) for p in parts]
    assert vols[0] == pytest.approx(8.0, rel=1e-9)
    # the cylinder is exact (two discs and its side as two cylindrical halves: closed
    # faces are split for FreeCAD), not 24 planes
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.TopoDS import TopoDS

    kinds = []
    ex = TopExp_Explorer(parts[1][3], TopAbs_FACE)
    while ex.More():
        kinds.append(BRepAdaptor_Surface(TopoDS.Face_s(ex.Current())).GetType().name)
        ex.Next()
    assert sorted(kinds) == ["GeomAbs_Cylinder"] * 2 + ["GeomAbs_Plane"] * 2
    assert vols[1] == pytest.approx(2 * math.pi, rel=1e-9)
    assert vols[3] == pytest.approx(1 / 6, rel=1e-9)
    # the subdivision part is exact B-spline faces, inside its cage
    assert 0 < vols[2] < 64


def test_repeated_names_made_distinct(built):
    _, out = built
    ((asm, parts),) = _xde_read(out / "same.step")
    assert asm == "same"
    assert [p[1] for p in parts] == ["part", "part 2", "part 3"]
    assert parts[0][2] == parts[2][2] == pytest.approx((1, 0, 0, 1), abs=1e-6)


def test_same_bytes_in_process_and_across_processes(built, tmp_path):
    root, out = built
    again = tmp_path / "again"
    cgdsl.run(root / "parts.cg", out_dir=again)
    env = dict(os.environ, PYTHONHASHSEED="12345")
    third = tmp_path / "third"
    subprocess.run(
        [sys.executable, "-m", "cgdsl", "build", str(root / "parts.cg"), "-o", str(third), "-q"],
        check=True, env=env, timeout=600,
    )
    for name in ("lid.step", "blob.step", "set.step", "same.step"):
        first = (out / name).read_bytes()
        assert (again / name).read_bytes() == first, name
        assert (third / name).read_bytes() == first, name


def test_names_option_checked(tmp_path):
    from cgdsl.errors import CgdslError

    (tmp_path / "bad.cg").write_text(
        'export([cube(1), cube(2)], "x.step", names = ["a"]);\n'
    )
    with pytest.raises(CgdslError, match="2 parts"):
        cgdsl.run(tmp_path / "bad.cg", out_dir=tmp_path / "o")
    (tmp_path / "bad2.cg").write_text('export(cube(1), "x.step", names = ["a"]);\n')
    with pytest.raises(CgdslError, match="assembly"):
        cgdsl.run(tmp_path / "bad2.cg", out_dir=tmp_path / "o2")
    assert not (tmp_path / "o" / "x.step").exists()
