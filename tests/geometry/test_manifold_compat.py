"""cgdsl.geometry.manifold_compat: the same results from manifold3d 3.x and 4.x (this runs
against whichever is installed; .ci/fresh_install.sh builds every model with the newest and
the lowest allowed versions)."""

from __future__ import annotations

import math

import manifold3d
import numpy as np
import pytest
import trimesh

from cgdsl.errors import GeometryError
from cgdsl.geometry.booleans import to_manifold
from cgdsl.geometry.extrude import linear_extrude, rotate_extrude
from cgdsl.geometry.manifold_compat import even_odd_section, revolve
from cgdsl.geometry.meshes import make_solid
from cgdsl.model import Node, Polygon, frozen_array


def volume(s: object) -> float:
    return float(trimesh.Trimesh(s.vertices, s.triangles, process=False).volume)  # type: ignore[attr-defined]


def square(half: float) -> np.ndarray:
    return np.array([[-half, -half], [half, -half], [half, half], [-half, half]], float)


def test_even_odd_nested_squares_alternate_filled_and_hole():
    # all counter-clockwise: even-odd reads the 6-square as outline, 4 as hole, 2 as island
    cs = even_odd_section([square(3), square(2), square(1)])
    assert cs.area() == pytest.approx(36 - 16 + 4, rel=1e-12)
    assert cs.num_contour() == 3


def test_revolve_puts_exactly_the_divisions_on_the_arc():
    cs = manifold3d.CrossSection([np.array([[1, 0], [2, 0], [2, 1], [1, 1]], float)])
    m = revolve(cs, 9, 90.0)
    v = np.asarray(m.to_mesh().vert_properties)[:, :3]
    angles = np.unique(np.round(np.degrees(np.arctan2(v[:, 1], v[:, 0])), 6))
    assert len(angles) == 10 and angles.min() == pytest.approx(0) and angles.max() == 90


def test_rotate_extrude_gives_a_partial_arc_its_share_of_fn():
    # OpenSCAD's rule: fn counts the full circle; a 90-degree sweep gets fn / 4 divisions
    profile = Polygon(points=frozen_array(np.array([[1, 0], [2, 0], [2, 1], [1, 1]], float)),
                      closed=True)
    s = rotate_extrude(profile, angle=90, fn=36)
    angles = np.unique(np.round(np.degrees(np.arctan2(s.vertices[:, 1], s.vertices[:, 0])), 6))
    assert len(angles) == 10
    # the chord-shortened quarter annulus, times the height: 9 wedges of 10 degrees
    wedge = 0.5 * math.sin(math.radians(10)) * (2**2 - 1**2)
    assert volume(s) == pytest.approx(9 * wedge * 1.0, rel=1e-9)


def test_linear_extrude_of_a_profile_with_a_hole():
    outer = Polygon(points=frozen_array(square(5)), closed=True)
    hole = Polygon(points=frozen_array(square(2)), closed=True)
    assert volume(linear_extrude([outer, hole], 3)) == pytest.approx((100 - 16) * 3, rel=1e-12)


def test_a_mesh_manifold3d_rejects_is_a_geometry_error():
    # two triangles sharing an edge the same way round: not an oriented 2-manifold
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 1, 3]])
    bad = make_solid(v, t, Node("mesh", {}), closed=True, name="liar")
    with pytest.raises(GeometryError, match="manifold3d rejects solid 'liar'"):
        to_manifold(bad)
