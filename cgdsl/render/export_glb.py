"""``export(x, "x.glb")``: the GLB writer of cgdsl.geometry.export's format table
(:mod:`cgdsl.render.glb`: metres, +Y up, normals, a named node and material per part).

Must not import cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

import pathlib
from typing import Any

import numpy as np

from cgdsl.errors import ExportError

__all__ = ["write_glb"]


def write_glb(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    from cgdsl.geometry.files import atomic_write_bytes
    from cgdsl.geometry.mesh_io import as_float32
    from cgdsl.geometry.meshes import is_closed_oriented, signed_volume
    from cgdsl.model import ControlMesh, Solid, Surface
    from cgdsl.render.glb import glb_bytes
    from cgdsl.render.scene import build_scene

    values = list(value) if isinstance(value, (list, tuple)) else [value]
    bad = [x for x in values if not isinstance(x, (Solid, Surface, ControlMesh))
           and not hasattr(x, "evaluate_grid")]
    if bad or not values:
        what = type(bad[0]).__name__ if bad else "an empty list"
        raise ExportError(f"cannot write {what} as GLB: expected a solid, surface or mesh "
                          "(or a list of them)")
    meshes = build_scene(values, frozenset()).meshes
    if "name" in options and len(meshes) == 1:
        meshes[0].name = str(options["name"])
    for m in meshes:
        as_float32(m.vertices, "GLB")
    atomic_write_bytes(path, glb_bytes(meshes))
    n_v = sum(len(m.vertices) for m in meshes)
    n_t = sum(len(m.triangles) for m in meshes)
    closed = all(is_closed_oriented(m.triangles, len(m.vertices)) for m in meshes)
    report: dict[str, Any] = {"format": "glb", "vertices": n_v, "triangles": n_t,
                              "watertight": bool(closed), "parts": len(meshes),
                              "units": "m", "up": "+Y"}
    if closed:
        report["volume"] = float(np.sum([signed_volume(m.vertices, m.triangles)
                                         for m in meshes]))
    return report
