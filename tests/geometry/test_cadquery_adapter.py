"""CadQuery handoff: a built part becomes a cq.Workplane that CadQuery can measure and
combine with its own solids."""

from __future__ import annotations

import pytest

from cgdsl.errors import GeometryError
from cgdsl.geometry import booleans as B
from cgdsl.geometry import primitives as P
from cgdsl.geometry import transforms as T
from cgdsl.geometry.meshes import make_solid, signed_volume
from cgdsl.model import Node

cq = pytest.importorskip("cadquery")

from cgdsl.geometry.cadquery_adapter import to_cadquery  # noqa: E402


def test_part_to_workplane_volume_and_cadquery_boolean():
    part = B.difference(P.box((40, 20, 5)), T.translate([10, 10, -1], P.cylinder(h=7, r=3, fn=32)))
    wp = to_cadquery(part)
    assert isinstance(wp, cq.Workplane)
    solid = wp.val()
    assert isinstance(solid, cq.Solid) and solid.isValid()
    expected = signed_volume(part.vertices, part.triangles)
    assert solid.Volume() == pytest.approx(expected, rel=1e-9)
    # CadQuery's own boolean: a 5 mm cube centred on the origin overlaps one octant.
    combined = wp.union(cq.Workplane("XY").box(5, 5, 5)).val()
    assert combined.Volume() == pytest.approx(expected + 125 - 125 / 8, rel=1e-9)


def test_open_mesh_is_refused():
    b = P.box(1)
    with pytest.raises(GeometryError, match="open mesh"):
        to_cadquery(make_solid(b.vertices, b.triangles[:-1], Node("mesh", {})))
