"""Mesh files: OBJ (n-gons, weights, OpenSubdiv tags), OFF, STL; errors with file and line;
round trips; meshes written by trimesh (an independent writer) read back."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import trimesh

from cgdsl.errors import CgdslWarning, ImportFailed, TopologyError
from cgdsl.geometry import primitives as P
from cgdsl.geometry.mesh_io import read_mesh, write_mesh

CUBE_OBJ = """\
# a cube cage with one n-gon-free quad mesh, a weight, a crease and a corner
v -1 -1 -1
v 1 -1 -1
v 1 1 -1
v -1 1 -1
v -1 -1 1
v 1 -1 1 2.5
v 1 1 1
v -1 1 1
vn 0 0 1
f 1/1/1 4 3 2
f 5 6 7 8
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f -5 -8 -4 -1
t crease 2/1/0 0 1 10
t crease 3/1/0 4 5 6 1.5
t corner 1/1/0 6 2.5
"""


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_obj_cage_with_weights_tags_and_negative_indices(tmp_path):
    m = read_mesh(write(tmp_path, "cube.obj", CUBE_OBJ))
    t = m.topology
    assert (t.n_vertices, t.n_edges, t.n_faces) == (8, 12, 6)
    assert t.is_closed and t.euler_characteristic() == 2
    assert t.faces()[5] == [3, 0, 4, 7]
    np.testing.assert_array_equal(m.weights, [1, 1, 1, 1, 1, 2.5, 1, 1])
    np.testing.assert_array_equal(m.crease_edges, [[0, 1], [4, 5], [5, 6]])
    np.testing.assert_array_equal(m.crease_sharpness, [math.inf, 1.5, 1.5])
    np.testing.assert_array_equal(m.corner_vertices, [6])
    np.testing.assert_array_equal(m.corner_sharpness, [2.5])


def test_obj_round_trip_keeps_everything(tmp_path):
    m = read_mesh(write(tmp_path, "cube.obj", CUBE_OBJ))
    write_mesh(m, tmp_path / "again.obj")
    text = (tmp_path / "again.obj").read_text()
    assert "v 1.0 -1.0 1.0 2.5" in text and "t crease 2/1/0 0 1 10.0" in text
    m2 = read_mesh(tmp_path / "again.obj")
    np.testing.assert_array_equal(m2.vertices, m.vertices)
    np.testing.assert_array_equal(m2.weights, m.weights)
    assert m2.topology.faces() == m.topology.faces()
    np.testing.assert_array_equal(m2.crease_edges, m.crease_edges)
    np.testing.assert_array_equal(m2.crease_sharpness, m.crease_sharpness)
    np.testing.assert_array_equal(m2.corner_sharpness, m.corner_sharpness)


def test_mixed_degree_faces_keep_their_order(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4\nf 2 5 6\nf 2 6 3\n"
    m = read_mesh(write(tmp_path, "mix.obj", text))
    for ext in ("obj", "off"):
        write_mesh(m, tmp_path / f"mix2.{ext}")
        assert read_mesh(tmp_path / f"mix2.{ext}").topology.faces() == m.topology.faces()


@pytest.mark.parametrize(
    "text, error, match",
    [
        ("v 0 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", ImportFailed, r"w.obj:1: vertex weight"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", TopologyError, r"w.obj:4: face 0 uses vertex 3"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", ImportFailed, r"w.obj:4: .*start at 1"),
        ("v 0 0\n", ImportFailed, r"w.obj:1: a vertex needs 3"),
        ("v 0 0 x\n", ImportFailed, r"w.obj:1: bad vertex"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 2 1 4\n", TopologyError,
         r"w.obj:5: non-manifold edge \(0, 1\).*\[lines 5, 6, 7\]"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2\n", TopologyError, r"w.obj:4: face 0 is degenerate"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nt crease 2/1/0 0 5 1\n", TopologyError,
         r"w.obj:5: tag names vertex 5"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4\nf 1 4 3\nt crease 2/1/0 1 2 1\n",
         TopologyError, r"w.obj:7: crease \(1, 2\) is not an edge"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nt crease 2/1/0 0 1\n", ImportFailed,
         r"w.obj:5: tag 'crease' announces 3 arguments, has 2"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nt corner 1/1/0 0 -1\n", ImportFailed,
         r"w.obj:5: sharpness"),
        ("# nothing\n", ImportFailed, r"no faces"),
    ],
)
def test_obj_errors_name_file_and_line(tmp_path, text, error, match):
    with pytest.raises(error, match=match):
        read_mesh(write(tmp_path, "w.obj", text))


def test_unused_vertices_are_dropped_with_a_warning_and_tags_remapped(tmp_path):
    text = "v 9 9 9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 2 3 4\nt corner 1/1/0 3 1\nt hole 1/0/0 0\n"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = read_mesh(write(tmp_path, "u.obj", text))
    messages = [str(w.message) for w in caught if issubclass(w.category, CgdslWarning)]
    assert any("used by no face" in s for s in messages)
    assert any("tag 'hole'" in s for s in messages)
    assert m.topology.n_vertices == 3
    np.testing.assert_array_equal(m.corner_vertices, [2])


def test_off_reading_and_errors(tmp_path):
    text = "OFF\n# comment\n4 4 6\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 0 3 2\n"
    m = read_mesh(write(tmp_path, "t.off", text))
    assert m.topology.is_closed and m.topology.n_faces == 4
    with pytest.raises(ImportFailed, match="first line must be 'OFF'"):
        read_mesh(write(tmp_path, "bad.off", "PLY\n"))
    with pytest.raises(ImportFailed, match="announces 4 vertices"):
        read_mesh(write(tmp_path, "short.off", "OFF\n4 1 0\n0 0 0\n"))


@pytest.mark.parametrize("binary", [True, False])
def test_stl_from_trimesh_is_merged_into_a_closed_cage(tmp_path, binary):
    src = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / "ico.stl"
    path.write_bytes(trimesh.exchange.stl.export_stl(src) if binary
                     else trimesh.exchange.stl.export_stl_ascii(src).encode())
    m = read_mesh(path)
    assert m.topology.n_vertices == len(src.vertices)
    assert m.topology.n_faces == len(src.faces) and m.topology.is_closed
    assert m.topology.euler_characteristic() == 2


def test_written_stl_read_by_trimesh(tmp_path):
    s = P.torus(3, 1, fn=20)
    write_mesh(s, tmp_path / "t.stl")
    tm = trimesh.load(tmp_path / "t.stl")
    assert tm.is_watertight and tm.volume == pytest.approx(
        trimesh.Trimesh(s.vertices, s.triangles).volume, rel=1e-6)


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(ImportFailed, match="no such file"):
        read_mesh(tmp_path / "nope.obj")
    with pytest.raises(ImportFailed, match="unknown mesh format"):
        read_mesh(write(tmp_path, "x.ply", "ply"))


def test_write_errors_are_export_errors(tmp_path):
    from cgdsl.errors import ExportError

    with pytest.raises(ExportError, match="unknown mesh format"):
        write_mesh(P.box(1), tmp_path / "x.ply")
    with pytest.raises(ExportError, match="cannot write a str"):
        write_mesh("box", tmp_path / "x.obj")
    assert list(tmp_path.iterdir()) == []


def test_vectorized_and_line_readers_agree(tmp_path):
    from cgdsl.geometry.mesh_io import read_obj_fast, read_obj_lines

    text = (
        "# header\nv 0 0 0 1\nv 1 0 0 2\nv 1 1 0 1\nv 0 1 0 1\nv 2 0 0 0.5\nv 2 1 0 1\n"
        "vt 0 0\nf 1/1 2/1 3/1 4/1\nf 2//1 5//1 6//1\nf 2 6 3\nt crease 2/1/0 0 1 3\n"
        "t corner 1/1/0 4 10\n"
    )
    path = write(tmp_path, "m.obj", text)
    fast = read_obj_fast(path, text)
    slow = read_obj_lines(path, text)
    assert fast is not None
    np.testing.assert_array_equal(fast.vertices, slow.vertices)
    np.testing.assert_array_equal(fast.weights, slow.weights)
    assert fast.topology.faces() == slow.topology.faces() == [[0, 1, 2, 3], [1, 4, 5], [1, 5, 2]]
    np.testing.assert_array_equal(fast.crease_edges, slow.crease_edges)
    np.testing.assert_array_equal(fast.corner_sharpness, [math.inf])
    # Files the vectorized reader leaves to the line reader.
    for odd in ("  v 0 0 0\n", "v 0 0 0\nf -1 -2 -3\n", "v 0 0 0 # c\nf 1 2 3 # c\n", "x 1\n"):
        assert read_obj_fast(path, odd) is None


def test_huge_files_are_refused_before_reading(tmp_path, monkeypatch):
    from cgdsl.errors import BudgetError
    from cgdsl.geometry import mesh_io

    monkeypatch.setattr(mesh_io, "MAX_FILE_BYTES", 100)
    path = write(tmp_path, "big.obj", "v 0 0 0\n" * 50)
    with pytest.raises(BudgetError, match="big.obj"):
        read_mesh(path)
