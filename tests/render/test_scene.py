"""Scenes of geometry values: which overlays come from which value, where they lie."""

from __future__ import annotations

import numpy as np

import cgdsl
from cgdsl.render.scene import build_scene, knot_color, parse_show


def _names(src: str) -> dict:
    return cgdsl.run_source(src).names


def test_cage_of_a_transformed_boolean_is_moved_with_it() -> None:
    n = _names("s = catmull_clark(box_cage(size = [10, 10, 10]), levels = 2);\n"
               "p = translate([100, 0, 0], solid(s) - cube(3));\n")
    scene = build_scene([n["p"]], parse_show("cage"))
    cage = [ln for ln in scene.lines if ln.kind == "cage"]
    assert len(cage) == 1
    pts = np.concatenate([cage[0].a, cage[0].b])
    assert np.allclose(pts.min(axis=0), [95, -5, -5]) and np.allclose(pts.max(axis=0),
                                                                      [105, 5, 5])


def test_knot_intervals_colour_the_zero_edges_red() -> None:
    n = _names("c = box_cage(size = [10, 10, 10]);\n"
               "k = c.knots(edges = [[0, 1]], interval = 0);\n"
               "s = nu_catmull_clark(k, levels = 1);\n")
    scene = build_scene([n["s"]], parse_show("knots"))
    (knots,) = [ln for ln in scene.lines if ln.kind == "knots"]
    red = np.all(np.isclose(knots.colors, knot_color(np.array([0.0]))[0]), axis=1)
    assert red.sum() == 1
    v = np.asarray(n["c"].vertices)
    assert {tuple(knots.a[red][0]), tuple(knots.b[red][0])} == {tuple(v[0]), tuple(v[1])}


def test_curves_lie_at_z0_and_closed_ones_close() -> None:
    n = _names("sq = polygon([[0, 0], [4, 0], [4, 4], [0, 4]]);\n")
    (ln,) = build_scene([n["sq"]], parse_show("sections")).lines
    assert len(ln.a) == 4 and np.allclose(ln.a[:, 2], 0) and np.allclose(ln.b[-1], [0, 0, 0])
    assert build_scene([n["sq"]], parse_show("none")).lines == []


def test_bspline_surface_is_sampled_on_the_surface() -> None:
    n = _names("b = bspline_surface([for (i = [0 : 3]) [for (j = [0 : 3])"
               " [10 * i, 10 * j, 0]]], degree = 3);\n")
    (m,) = build_scene([n["b"]]).meshes
    assert np.allclose(m.vertices[:, 2], 0)
    assert np.allclose(m.vertices.min(axis=0)[:2], 0) and np.allclose(m.vertices.max(axis=0)[:2],
                                                                      30)


def test_intersection_points_and_a_cage_value_are_drawn() -> None:
    n = _names("a = bspline([[0, 0], [10, 8], [20, -8], [30, 8], [40, 0]]);\n"
               "b = bspline([[0, 0], [10, -8], [20, 8], [30, -8], [40, 0]]);\n"
               "hits = intersect(a, b, tol = 1e-9);\nc = box_cage(size = [2, 2, 2]);\n")
    (pts,) = build_scene([n["hits"]]).lines
    assert pts.kind == "points"
    assert np.allclose(pts.a, [[0, 0, 0], [20, 0, 0], [40, 0, 0]], atol=1e-6)
    wire = [ln for ln in build_scene([n["c"]], parse_show("none")).lines if ln.kind == "wire"]
    assert len(wire) == 1 and len(wire[0].a) == 12  # a cube cage's 12 edges


def test_feature_edges_of_a_box_a_sphere_and_an_open_sheet() -> None:
    from cgdsl.render.scene import feature_edges

    n = _names("b = cube(2); s = sphere(r = 5, fn = 48);\n"
               "q = bspline_surface([for (i = [0 : 3]) [for (j = [0 : 3])"
               " [10 * i, 10 * j, 0]]], degree = 3);\n")
    (box,) = build_scene([n["b"]]).meshes
    assert len(feature_edges(box).a) == 12  # the cube's edges, not its face diagonals
    (ball,) = build_scene([n["s"]]).meshes
    assert len(feature_edges(ball).a) == 0
    (sheet,) = build_scene([n["q"]]).meshes
    e = feature_edges(sheet)
    mid = (e.a + e.b) / 2  # all on the border of the 30 x 30 square
    on_border = np.isclose(mid[:, 0], 0) | np.isclose(mid[:, 0], 30) | np.isclose(
        mid[:, 1], 0) | np.isclose(mid[:, 1], 30)
    assert len(e.a) == 4 * 47 and on_border.all()


def test_bspline_control_net_is_the_cage_layer() -> None:
    n = _names("b = bspline_surface([for (i = [0 : 3]) [for (j = [0 : 4])"
               " [10 * i, 10 * j, i * j]]], degree = 3);\n")
    (cage,) = [ln for ln in build_scene([n["b"]], parse_show("cage")).lines]
    assert len(cage.a) == 3 * 5 + 4 * 4  # rows and columns of a 4 x 5 net
    pts = {tuple(p) for p in np.concatenate([cage.a, cage.b])}
    assert (30.0, 40.0, 12.0) in pts and (0.0, 0.0, 0.0) in pts
