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
    flipped = T.mirror([1, 0, 0], cage)
    assert flipped.topology.n_edges == cage.topology.n_edges  # same edges, faces reversed
    np.testing.assert_array_equal(flipped.topology.edges, cage.topology.edges)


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


def test_mirrored_cage_subdivides_to_the_mirrored_surface():
    """Reflection commutes with Catmull-Clark (the rules are symmetric), and the mirrored
    cage keeps its faces outward (positive volume), creases included."""
    import trimesh

    from cgdsl.eval.surfaces import subdivide
    from cgdsl.geometry.meshes import to_solid
    from cgdsl.geometry.transforms import mirror, mirror_matrix
    from cgdsl.kernel.subdivision.topology import topology_from_faces
    from cgdsl.model import ControlMesh, frozen_array

    faces = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    v = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0],
                  [0, 0, 1], [2, 0, 1], [2, 1, 1.5], [0, 1, 1]], float)
    cage = ControlMesh(frozen_array(v), topology_from_faces(faces=faces),
                       crease_edges=frozen_array([[0, 1], [1, 2]], np.int64),
                       crease_sharpness=frozen_array([np.inf, np.inf]))
    m = mirror_matrix([1, 0, 0])
    a = subdivide(mirror([1, 0, 0], cage), "catmull-clark", 3)
    b = subdivide(cage, "catmull-clark", 3)
    mirrored_b = b.mesh.vertices @ m[:3, :3].T
    _same_point_sets(a.mesh.vertices, mirrored_b)
    sa, sb = to_solid(a), to_solid(b)
    ta = trimesh.Trimesh(sa.vertices, sa.triangles, process=False)
    tb = trimesh.Trimesh(sb.vertices, sb.triangles, process=False)
    assert ta.is_watertight and ta.is_winding_consistent
    assert ta.volume > 0 and np.isclose(ta.volume, tb.volume, rtol=1e-12)
    # A surface value mirrors the same way.
    s = mirror([1, 0, 0], b)
    np.testing.assert_allclose(s.mesh.vertices, mirrored_b, atol=1e-12)  # moved in place
    assert trimesh.Trimesh(*_tri(to_solid(s)), process=False).volume > 0


def _same_point_sets(p, q):
    # Fine vertices come in the order of the (reversed) fine faces: compare as sets.
    from scipy.spatial import cKDTree

    assert p.shape == q.shape
    d, _ = cKDTree(q).query(p)
    e, _ = cKDTree(p).query(q)
    assert max(d.max(), e.max()) < 1e-12


def _tri(solid):
    return solid.vertices, solid.triangles


def test_exact_curves_follow_affine_transforms():
    """B-splines are affinely invariant: the moved exact curve equals the scipy B-spline of
    the moved control polygon (periodic uniform quadratic for Chaikin)."""
    from scipy.interpolate import BSpline

    import cgdsl

    square = np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float)

    r = cgdsl.run_source(
        "c = chaikin(polygon([[0, 0], [4, 0], [4, 3], [0, 3]]), levels = 3);"
        "m = translate([1, 2, 5]) rotate([30, 0, 40]) c;"
    )
    moved = r.names["m"]
    assert moved.exact is not None and moved.exact.points.shape[1] == 3
    M = T.translation_matrix([1, 2, 5]) @ T.rotation_matrix([30, 0, 40])
    P = np.column_stack([square, np.zeros(4), np.ones(4)]) @ M.T
    Pw = np.vstack([P[:, :3], P[:2, :3]])
    ref = BSpline(np.arange(len(Pw) + 3, dtype=float), Pw, 2)
    t0, t1 = moved.exact.domain
    ts = np.linspace(t0, t1, 101)
    ours = moved.exact.evaluate(ts)
    dense = ref(np.linspace(2, 6, 20001))
    from scipy.spatial import cKDTree

    d, _ = cKDTree(dense).query(ours)
    assert d.max() < 2e-3  # dense spacing ~ 7e-4 along a 14-unit curve
    # and the transformed polygon still lies within its error bound of the exact curve
    d2, _ = cKDTree(moved.exact.evaluate(np.linspace(t0, t1, 20001))).query(moved.points)
    assert d2.max() <= r.names["c"].error_bound + 1e-9
