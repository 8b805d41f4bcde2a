"""Build every models/*.cg through cgdsl.run into a temporary folder and check each
exported file with an independent reader: STL watertight (trimesh, and ADMesh finds no
open, degenerate or reversed facets and fixes nothing) for closed solids,
STEP read back by OCP and valid under BRepCheck_Analyzer (its volume close to the mesh's),
3MF read by lib3mf, OBJ/OFF by our reader, SVG as XML, DXF by ezdxf, JSON, GLB by trimesh."""

from __future__ import annotations

import json
import pathlib
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest
import trimesh

import cgdsl
from cgdsl.model import Solid

MODELS = sorted((pathlib.Path(__file__).resolve().parent.parent / "models").glob("*.cg"))


def _admesh_stats(path) -> dict[str, float] | None:
    """ADMesh's check of an STL (its 'Original' column: the file as written), or None
    when admesh is not installed (.ci/run installs it)."""
    exe = shutil.which("admesh")
    if exe is None:
        return None
    out = subprocess.run([exe, str(path)], capture_output=True, text=True, check=True).stdout
    stats = {}
    for line in out.splitlines():
        m = re.match(r"\s*([A-Za-z][A-Za-z0-9 ]*?)\s*:\s*(-?[0-9.]+)", line)
        if m and m.group(1) not in stats:
            stats[m.group(1)] = float(m.group(2))
    return stats


def _check_stl(path, value, report):
    mesh = trimesh.load(path, force="mesh")
    assert len(mesh.faces) > 0
    if isinstance(value, Solid) and value.closed:
        assert mesh.is_watertight, f"{path.name} is not watertight"
        assert mesh.is_winding_consistent
        assert mesh.volume > 0
        stats = _admesh_stats(path)
        if stats is not None:  # a second, independent reader of the same file
            assert stats["Total disconnected facets"] == 0, f"{path.name}: open edges"
            assert stats["Degenerate facets"] == 0, f"{path.name}: degenerate facets"
            for fix in ("Edges fixed", "Facets reversed", "Backwards edges", "Normals fixed"):
                assert stats[fix] == 0, f"{path.name}: admesh {fix.lower()}"
            assert stats["Number of facets"] == len(mesh.faces)


def _check_step(path, value, report):
    from cgdsl.geometry.step_faceted import read_step, shape_is_valid, shape_volume

    shape = read_step(path)
    assert not shape.IsNull()
    assert shape_is_valid(shape), f"{path.name}: BRepCheck_Analyzer reports an invalid shape"
    if isinstance(value, Solid) and value.closed:
        mesh_volume = trimesh.Trimesh(value.vertices, value.triangles, process=False).volume
        # Exact faces and the mesh differ by the tessellation error: 2 % covers the coarsest
        # model resolution used here.
        assert shape_volume(shape) == pytest.approx(mesh_volume, rel=0.02)


def _check_3mf(path, value, report):
    import lib3mf

    model = lib3mf.get_wrapper().CreateModel()
    model.QueryReader("3mf").ReadFromFile(str(path))
    objects = model.GetMeshObjects()
    count = 0
    while objects.MoveNext():
        mesh = objects.GetCurrentMeshObject()
        assert mesh.GetTriangleCount() > 0
        if isinstance(value, Solid) and value.closed:
            assert mesh.IsManifoldAndOriented()
        count += 1
    assert count == (len(value) if isinstance(value, tuple) else 1)


def _check_mesh_file(path, value, report):
    from cgdsl.geometry.mesh_io import read_mesh

    assert read_mesh(path).topology.n_faces == report["faces"]


def _check_svg(path, value, report):
    root = ET.parse(path).getroot()
    assert root.tag.endswith("svg")
    assert len(list(root.iter("{http://www.w3.org/2000/svg}path"))) == report["polylines"]


def _check_dxf(path, value, report):
    import ezdxf

    entities = list(ezdxf.readfile(path).modelspace())
    assert len(entities) == report["polylines"] + report["splines"]


def _check_json(path, value, report):
    json.loads(path.read_text())


def _check_glb(path, value, report):
    assert len(trimesh.load(path, force="mesh").faces) > 0


CHECKS = {
    ".stl": _check_stl,
    ".step": _check_step,
    ".stp": _check_step,
    ".3mf": _check_3mf,
    ".obj": _check_mesh_file,
    ".off": _check_mesh_file,
    ".svg": _check_svg,
    ".dxf": _check_dxf,
    ".json": _check_json,
    ".glb": _check_glb,
}


def test_there_are_models():
    assert len(MODELS) >= 5


@pytest.mark.parametrize("model", MODELS, ids=[m.stem for m in MODELS])
def test_model_builds_and_exports_valid_files(model, tmp_path):
    result = cgdsl.run(model, out_dir=tmp_path)
    assert result.exports, f"{model.name} exports nothing"
    assert all(a.passed for a in result.assertions)
    written = {w["name"]: w for w in result.written}
    for export in result.exports:
        path = tmp_path / export.name
        assert path.is_file() and path.stat().st_size > 0, f"{export.name} was not written"
        check = CHECKS.get(path.suffix.lower())
        assert check is not None, f"no check for {path.suffix}"
        check(path, export.value, written[export.name])


def test_same_model_same_bytes(tmp_path):
    model = next(m for m in MODELS if m.stem == "box_lid")
    first = cgdsl.run(model, out_dir=tmp_path / "a")
    cgdsl.run(model, out_dir=tmp_path / "b")
    for export in first.exports:
        a = (tmp_path / "a" / export.name).read_bytes()
        b = (tmp_path / "b" / export.name).read_bytes()
        assert a == b, f"{export.name} differs between two builds"
