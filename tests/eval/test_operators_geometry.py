"""Boolean operators on surfaces: `shell - cylinder(...)` without an explicit solid()."""

from pathlib import Path

import numpy as np
import trimesh

import cgdsl
from cgdsl.model import Solid


def _volume(s: Solid) -> float:
    return float(trimesh.Trimesh(s.vertices, s.triangles, process=False).volume)


def test_surface_minus_cylinder_is_a_closed_solid(tmp_path: Path):
    src = tmp_path / "op.cg"
    src.write_text(
        "cage = box_cage(size=[20, 20, 20], divisions=[2, 2, 2]);\n"
        "shell = catmull_clark(cage, levels=3);\n"
        "hole = cylinder(r=3, h=40, center=true);\n"
        "part = shell - hole;\n"
        "both = shell & hole;\n"
        "whole = solid(shell);\n"
        "export(part, \"part.stl\");\n"
    )
    res = cgdsl.run(src)
    names = res.names
    exports = {e.name: e.value for e in res.exports}
    part = exports["part.stl"]
    assert isinstance(part, Solid) and part.closed
    mesh = trimesh.Trimesh(part.vertices, part.triangles, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    v_whole = _volume(names["whole"])
    v_both = _volume(names["both"])
    # Inclusion-exclusion on volumes: |A - B| = |A| - |A & B|.
    assert np.isclose(_volume(part), v_whole - v_both, rtol=1e-6)
    # The removed core is at most the cylinder inside the cage's 20 mm extent.
    assert 0 < v_both < np.pi * 9 * 20
