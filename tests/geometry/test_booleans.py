"""manifold3d booleans: analytic volumes, watertight results, n-ary batches, the open-mesh
check, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from cgdsl.errors import GeometryError
from cgdsl.geometry import booleans as B
from cgdsl.geometry import primitives as P
from cgdsl.geometry import transforms as T
from cgdsl.geometry.meshes import make_solid
from cgdsl.model import Node


def _check(s):
    m = trimesh.Trimesh(s.vertices, s.triangles, process=False)
    assert s.closed and m.is_watertight and m.is_winding_consistent
    return m.volume


def test_box_minus_cylinders_volume():
    n, r = 24, 2.0
    prism = n / 2 * r * r * math.sin(2 * math.pi / n)
    plate = P.box((30, 20, 4))
    holes = [T.translate([x, 10, -1], P.cylinder(h=6, r=r, fn=n)) for x in (8, 22)]
    d = B.difference(plate, *holes)
    assert _check(d) == pytest.approx(30 * 20 * 4 - 2 * 4 * prism, rel=1e-9)
    assert d.node.kind == "difference" and len(d.node.children) == 3


def test_union_and_intersection_of_boxes():
    a = P.box(2)
    b = T.translate([1, 1, 1], P.box(2))
    assert _check(B.union(a, b)) == pytest.approx(8 + 8 - 1, rel=1e-12)
    assert _check(B.intersection(a, b)) == pytest.approx(1, rel=1e-12)
    far = T.translate([10, 0, 0], P.box(1))
    empty = B.intersection(a, far)
    assert len(empty.triangles) == 0 and empty.closed
    # The empty solid is a neutral operand.
    assert _check(B.union(empty, a)) == pytest.approx(8)
    assert _check(B.difference(a, empty)) == pytest.approx(8)
    assert len(B.intersection(a, empty).triangles) == 0


def test_chain_reuses_manifolds_and_gives_same_result_as_batch():
    base = P.sphere(5, fn=48)
    cyls = [T.rotate([0, 90 * k, 0], P.cylinder(h=12, r=1, center=True, fn=16)) for k in range(2)]
    batch = B.difference(base, *cyls)
    chain = B.difference(B.difference(base, cyls[0]), cyls[1])
    assert _check(batch) == pytest.approx(_check(chain), rel=1e-9)


def test_open_mesh_is_refused_naming_the_operand():
    b = P.box(1)
    open_box = make_solid(b.vertices, b.triangles[:-1], Node("mesh", {}), name="lid")
    assert not open_box.closed
    with pytest.raises(GeometryError, match="boolean on an open mesh: the second operand.*lid"):
        B.difference(P.box(2), open_box)
    with pytest.raises(GeometryError, match="not a solid"):
        B.union(P.box(1), "x")


def test_boolean_is_deterministic():
    def make():
        return B.difference(P.sphere(3, fn=40), T.translate([0, 0, 2], P.box(3, center=True)))
    a, b = make(), make()
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.triangles, b.triangles)


def test_surfaces_take_part_as_their_meshes():
    from cgdsl.eval.builtins.surfaces import box_cage_mesh
    from cgdsl.eval.surfaces import subdivide

    shell = subdivide(box_cage_mesh((4.0, 4.0, 4.0), (1, 1, 1)), "catmull-clark", 3)
    rod = P.cylinder(h=10, r=0.5, center=True, fn=24)
    d = B.difference(shell, rod)
    first = d.node.children[0]
    assert first.node.kind == "surface" and first.node.params["surface"] is shell
    assert 0 < _check(d) < _check(first)


def test_open_operands_are_named_by_position():
    b = P.box(1)
    open_box = make_solid(b.vertices, b.triangles[:-1], Node("mesh", {}))
    with pytest.raises(GeometryError, match="the third operand of union"):
        B.union(P.box(1), T.translate([3, 0, 0], P.box(1)), open_box)


def test_a_solid_that_lies_about_being_closed_is_rejected_by_manifold():
    b = P.box(1)
    liar = make_solid(b.vertices, b.triangles[:-1], Node("mesh", {}), closed=True, name="liar")
    with pytest.raises(GeometryError, match="manifold3d rejects solid 'liar': NotManifold"):
        B.union(P.box(2), liar)


def test_hull_of_points_and_solids():
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    inner = np.random.default_rng(1).uniform(0.1, 0.9, (50, 3))
    assert _check(B.hull([np.vstack([corners, inner])])) == pytest.approx(1.0, rel=1e-12)
    # Two unit spheres 4 apart: a capsule, 4/3 pi + pi * 4 for the exact shape; the
    # inscribed polyhedra stay just below it.
    caps = B.hull([P.sphere(1, fn=64), T.translate([4, 0, 0], P.sphere(1, fn=64))])
    assert _check(caps) == pytest.approx(4 / 3 * math.pi + 4 * math.pi, rel=5e-3)
    with pytest.raises(GeometryError, match="flat"):
        B.hull([np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)])


def test_with_node_keeps_the_cached_manifold():
    import dataclasses

    d = B.difference(P.box(2), T.translate([1, 1, -1], P.cylinder(h=4, r=0.5, fn=12)))
    again = B.with_node(d, dataclasses.replace(d.node, params={"note": 1}))
    assert again.node.params == {"note": 1} and again.vertices is d.vertices
    assert B.to_manifold(again) is B.to_manifold(d)
