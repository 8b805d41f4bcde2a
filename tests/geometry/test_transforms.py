"""Transforms against scipy's rotations and plain linear algebra; orientation under
mirrors; construction-tree nodes; errors."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from cgdsl.errors import GeometryError
from cgdsl.geometry import primitives as P
from cgdsl.geometry import transforms as T
from cgdsl.model import Polygon, frozen_array


def test_translate_moves_every_vertex_and_records_the_node():
    b = P.box(1)
    t = T.translate([1, 2, 3], b)
    np.testing.assert_allclose(t.vertices, b.vertices + [1, 2, 3])
    assert t.node.kind == "transform" and t.node.children == (b,)
    np.testing.assert_allclose(t.node.params["matrix"][:3, 3], [1, 2, 3])
    assert not np.shares_memory(t.vertices, b.vertices)


@pytest.mark.parametrize("angles", [[10, 20, 30], [90, 0, 0], [-45, 120, 7]])
def test_rotate_xyz_is_extrinsic_x_then_y_then_z(angles):
    # OpenSCAD: rotate([ax, ay, az]) = Rz Ry Rx, i.e. scipy's extrinsic "xyz".
    expected = Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
    np.testing.assert_allclose(T.rotation_matrix(angles)[:3, :3], expected, atol=1e-15)


def test_rotate_about_axis_matches_rotvec():
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    expected = Rotation.from_rotvec(np.radians(33) * axis).as_matrix()
    np.testing.assert_allclose(T.rotation_matrix(33, [1, 2, 2])[:3, :3], expected, atol=1e-15)


def test_quarter_turns_are_exact():
    m = T.rotation_matrix([0, 0, 90])[:3, :3]
    assert np.array_equal(m @ [1, 0, 0], [0, 1, 0])


def test_mirror_keeps_outward_orientation():
    s = T.translate([3, 0, 0], P.sphere(1, fn=16))
    m = T.mirror([1, 0, 0], s)
    tm = trimesh.Trimesh(m.vertices, m.triangles, process=False)
    assert tm.is_winding_consistent and tm.volume > 0
    np.testing.assert_allclose(m.vertices[:, 0], -s.vertices[:, 0])


def test_scale_and_multmatrix():
    b = P.box(1)
    s = T.scale([2, 3, 4], b)
    assert trimesh.Trimesh(s.vertices, s.triangles).volume == pytest.approx(24)
    m = [[1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0]]
    np.testing.assert_allclose(T.multmatrix(m, b).vertices, b.vertices + [5, 0, 0])


def test_polygon_2d_stays_2d_under_planar_transforms():
    p = Polygon(frozen_array([[0, 0], [1, 0], [0, 1]]), True)
    q = T.rotate(90, p)
    assert q.points.shape == (3, 2)
    np.testing.assert_allclose(q.points, [[0, 0], [0, 1], [-1, 0]], atol=1e-15)
    assert T.rotate([90, 0, 0], p).points.shape == (3, 3)


@pytest.mark.parametrize(
    "call",
    [
        lambda: T.scale([1, 0, 1], P.box(1)),
        lambda: T.mirror([0, 0, 0], P.box(1)),
        lambda: T.multmatrix(np.zeros((4, 4)), P.box(1)),
        lambda: T.multmatrix([[1, 0, 0], [0, 1, 0]], P.box(1)),
        lambda: T.translate([float("nan"), 0, 0], P.box(1)),
        lambda: T.rotate(10, P.box(1), axis=[0, 0, 0]),
        lambda: T.translate([1, 2, 3], "box"),
    ],
)
def test_bad_transforms_raise(call):
    with pytest.raises(GeometryError):
        call()


def test_cages_and_surfaces_move_with_their_tags():
    from cgdsl.eval.builtins.surfaces import box_cage_mesh
    from cgdsl.eval.surfaces import subdivide

    cage = box_cage_mesh((2.0, 2.0, 2.0), (1, 1, 1))
    moved = T.translate([1, 0, 0], cage)
    np.testing.assert_allclose(moved.vertices, cage.vertices + [1, 0, 0])
    assert moved.topology is cage.topology
    surf = subdivide(cage, "catmull-clark", 1)
    turned = T.rotate([0, 0, 90], surf)
    np.testing.assert_allclose(turned.mesh.vertices[:, 0], -surf.mesh.vertices[:, 1], atol=1e-15)
    np.testing.assert_allclose(turned.cage.vertices[:, 1], surf.cage.vertices[:, 0], atol=1e-15)
    with pytest.raises(GeometryError, match="mirror the built solid"):
        T.mirror([1, 0, 0], cage)


def test_overflowing_transforms_are_geometry_errors_not_numpy_warnings():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would fail the test
        far = T.translate([1e308, 1e308, 1e308], P.box(1))
        with pytest.raises(GeometryError, match="floating-point range"):
            T.translate([1e308, 1e308, 1e308], far)
        with pytest.raises(GeometryError, match="singular or overflows"):
            T.scale(1e308, P.box(1))
        with pytest.raises(GeometryError, match="singular"):
            T.scale(1e-300, P.box(1))
