"""Viewer-ready binary glTF (GLB 2.0), written by hand: deterministic and validator-clean.

* one node per part, named after the part, under a root node ``cgdsl`` whose matrix turns
  cgdsl's millimetres, +Z up into glTF's metres, +Y up (scale 0.001, (x, y, z) -> (x, z, -y));
* per-vertex normals (corners split where the surface has a feature edge; a subdivision
  surface's limit normals when it has them), so smooth parts look smooth;
* a PBR material per part from its colour (``Solid.color``, RGBA 0..1 sRGB, read with
  getattr: grey-blue when it has none; written linear as glTF wants; alpha < 1 blends);
* optional line sets (mode LINES with per-vertex colours; POINTS for intersection points)
  for the viewer's overlays, one node per kind with ``extras.overlay``.

Same input, same bytes: no time stamps, fixed JSON key order, float32 data.

Must not import cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from cgdsl.render.normals import COS_SMOOTH, smooth_normals
from cgdsl.render.scene import DEFAULT_COLOR, LineLayer, MeshLayer

__all__ = ["glb_bytes", "split_vertices", "srgb_to_linear", "ROOT_MATRIX"]

#: column-major: x -> x, y -> -z, z -> y, times 0.001 (mm -> m)
ROOT_MATRIX = [0.001, 0.0, 0.0, 0.0, 0.0, 0.0, -0.001, 0.0, 0.0, 0.001, 0.0, 0.0,
               0.0, 0.0, 0.0, 1.0]

_FLOAT, _UINT, _USHORT = 5126, 5125, 5123
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


class _Builder:
    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(self, data: np.ndarray, kind: str, component: int, target: int,
            minmax: bool = False) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        while len(self.blob) % 4:
            self.blob.append(0)
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(raw),
                           "target": target})
        self.blob.extend(raw)
        acc: dict[str, Any] = {"bufferView": len(self.views) - 1, "componentType": component,
                               "count": int(len(data)), "type": kind}
        if minmax:
            acc["min"] = [float(x) for x in data.min(axis=0)]
            acc["max"] = [float(x) for x in data.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def srgb_to_linear(c: Any) -> np.ndarray:
    """sRGB components in 0..1 (cgdsl's colours, as OpenSCAD's) -> linear (glTF's)."""
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _unit(n: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = n.astype(np.float64)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.where(ln > 1e-12, n / np.where(ln > 1e-12, ln, 1), fallback)
    ln2 = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(ln2 > 0.5, out, np.array([0.0, 0.0, 1.0]))


def split_vertices(m: MeshLayer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, normals, triangles): a vertex per distinct (position, normal) pair.

    A corner whose face is within 45 degrees of its vertex's smooth normal (or that has a
    limit normal) shares the vertex; the others get one vertex per distinct face normal.
    """
    v = np.asarray(m.vertices, dtype=np.float64)
    t = np.asarray(m.triangles, dtype=np.int64)
    fn, vn = smooth_normals(v, t)
    if m.normals is not None and len(m.normals) == len(v):
        given = np.asarray(m.normals, dtype=np.float64)
        ok = np.linalg.norm(given, axis=1) > 0.5
        vn = np.where(ok[:, None], given, vn)
        smooth = ok[t] | (np.einsum("tkj,tj->tk", vn[t], fn) > COS_SMOOTH)
    else:
        smooth = np.einsum("tkj,tj->tk", vn[t], fn) > COS_SMOOTH
    vn = _unit(vn, np.broadcast_to(np.array([0.0, 0.0, 1.0]), vn.shape))
    corner_v = t.ravel()
    smooth = smooth.ravel()
    new_index = np.empty(len(corner_v), dtype=np.int64)
    # smooth corners: their vertex, renumbered densely
    used = np.zeros(len(v), dtype=bool)
    used[corner_v[smooth]] = True
    dense = np.cumsum(used) - 1
    new_index[smooth] = dense[corner_v[smooth]]
    positions = [v[used]]
    normals = [vn[used]]
    # sharp corners: one vertex per (vertex, face normal), face normals quantised
    sharp = np.flatnonzero(~smooth)
    if len(sharp):
        f = _unit(fn[sharp // 3], np.broadcast_to(np.array([0.0, 0.0, 1.0]), (len(sharp), 3)))
        q = np.round(f * 2**20).astype(np.int64)
        key = np.stack([corner_v[sharp], q[:, 0], q[:, 1], q[:, 2]])
        order = np.lexsort(key[::-1])
        ks = key[:, order]
        start = np.ones(len(order), dtype=bool)
        start[1:] = (ks[:, 1:] != ks[:, :-1]).any(axis=0)
        group = np.cumsum(start) - 1
        firsts = order[start]
        new_index[sharp[order]] = int(used.sum()) + group
        positions.append(v[corner_v[sharp[firsts]]])
        normals.append(f[firsts])
    pos = np.concatenate(positions).astype(np.float32)
    nrm = np.concatenate(normals).astype(np.float32)
    # renormalise in float32 (the validator checks unit length)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return pos, nrm, new_index.reshape(-1, 3)


def glb_bytes(meshes: Sequence[MeshLayer], lines: Sequence[LineLayer] = ()) -> bytes:
    """The GLB file of some mesh layers (and line layers, one node per kind)."""
    b = _Builder()
    nodes: list[dict[str, Any]] = [{"name": "cgdsl", "matrix": ROOT_MATRIX, "children": []}]
    gl_meshes: list[dict[str, Any]] = []
    materials: list[dict[str, Any]] = []
    used_names: dict[str, int] = {}

    def unique(name: str) -> str:
        n = used_names.get(name, 0)
        used_names[name] = n + 1
        return name if n == 0 else f"{name}_{n}"

    for m in meshes:
        if len(m.triangles) == 0:
            continue
        pos, nrm, tri = split_vertices(m)
        small = len(pos) < 65536
        idx = tri.astype(np.uint16 if small else np.uint32).ravel()
        a_pos = b.add(pos, "VEC3", _FLOAT, _ARRAY_BUFFER, minmax=True)
        a_nrm = b.add(nrm, "VEC3", _FLOAT, _ARRAY_BUFFER)
        a_idx = b.add(idx, "SCALAR", _USHORT if small else _UINT, _ELEMENT_ARRAY_BUFFER)
        rgb = srgb_to_linear(list(m.color if m.color is not None else DEFAULT_COLOR)[:3])
        color = [float(x) for x in rgb] + [float(np.clip(m.alpha, 0.0, 1.0))]
        mat: dict[str, Any] = {
            "name": f"{m.name} material",
            "pbrMetallicRoughness": {"baseColorFactor": [float(c) for c in color],
                                     "metallicFactor": 0.0, "roughnessFactor": 0.55},
        }
        if m.alpha < 1:
            mat["alphaMode"] = "BLEND"
        if not m.closed:
            mat["doubleSided"] = True
        materials.append(mat)
        gl_meshes.append({"name": m.name, "primitives": [{
            "attributes": {"POSITION": a_pos, "NORMAL": a_nrm}, "indices": a_idx,
            "material": len(materials) - 1, "mode": 4}]})
        nodes[0]["children"].append(len(nodes))
        nodes.append({"name": unique(m.name), "mesh": len(gl_meshes) - 1})

    by_kind: dict[str, list[LineLayer]] = {}
    for ln in lines:
        if len(ln.a):
            by_kind.setdefault(ln.kind, []).append(ln)
    for kind in sorted(by_kind):
        layers = by_kind[kind]
        a = np.concatenate([ln.a for ln in layers])
        bb = np.concatenate([ln.b for ln in layers])
        col = np.concatenate([ln.colors for ln in layers])
        if kind == "points":  # markers: glTF POINTS, one vertex each
            pos, cols, mode = a.astype(np.float32), col.astype(np.float32), 0
        else:
            pos = np.stack([a, bb], axis=1).reshape(-1, 3).astype(np.float32)
            cols = np.repeat(col, 2, axis=0).astype(np.float32)
            mode = 1
        a_pos = b.add(pos, "VEC3", _FLOAT, _ARRAY_BUFFER, minmax=True)
        a_col = b.add(srgb_to_linear(cols).astype(np.float32), "VEC3", _FLOAT, _ARRAY_BUFFER)
        gl_meshes.append({"name": kind, "primitives": [{
            "attributes": {"POSITION": a_pos, "COLOR_0": a_col}, "mode": mode}]})
        nodes[0]["children"].append(len(nodes))
        nodes.append({"name": unique(kind), "mesh": len(gl_meshes) - 1,
                      "extras": {"overlay": kind}})

    while len(b.blob) % 4:
        b.blob.append(0)
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "cgdsl"},
        "scene": 0,
        "scenes": [{"name": "cgdsl", "nodes": [0]}],
        "nodes": nodes,
    }
    if not nodes[0]["children"]:
        del nodes[0]["children"]
    if gl_meshes:
        doc["meshes"] = gl_meshes
    if materials:
        doc["materials"] = materials
    if b.accessors:
        doc["accessors"] = b.accessors
        doc["bufferViews"] = b.views
        doc["buffers"] = [{"byteLength": len(b.blob)}]
    js = json.dumps(doc, separators=(",", ":"), sort_keys=False).encode("utf-8")
    js += b" " * (-len(js) % 4)
    out = bytearray(b"glTF" + struct.pack("<II", 2, 0))
    out += struct.pack("<I", len(js)) + b"JSON" + js
    if b.blob:
        out += struct.pack("<I", len(b.blob)) + b"BIN\x00" + bytes(b.blob)
    out[8:12] = struct.pack("<I", len(out))
    return bytes(out)
