"""Evaluated values -> what the renderer and the viewer draw: shaded meshes and line sets.

A :class:`Scene` holds plain arrays only. It is built from cgdsl's geometry values (Solid,
Surface, ControlMesh, Polygon and lists of them) and from nothing else: the construction
tree of a solid is walked for the subdivision surfaces it was made of, so their control
cages, crease edges and knot intervals can be overlaid where the part is.

Layers (the ``show`` names of ``cgdsl render --show``):

* ``edges``     feature edges and silhouettes (drawn from the image by the renderer)
* ``cage``      control-cage wireframe of every subdivision surface (and of cages), the
                control net of B-spline surfaces
* ``creases``   crease edges coloured by sharpness (yellow 0 -> red 10, dark red = inf)
* ``knots``     cage edges coloured by knot interval (red 0 -> blue >= 2), NU schemes
* ``sections``  curves: cut curves, sections, intersection polylines; intersection
                points (records with ``points``) as magenta dots

Must not import cgdsl.eval (it takes values, not the evaluator) or cgdsl.kernel.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cgdsl.geometry.meshes import polygon_faces_to_triangles
from cgdsl.model import ControlMesh, Node, Polygon, Solid, Surface

__all__ = ["SHOW_LAYERS", "DEFAULT_SHOW", "MeshLayer", "LineLayer", "Scene", "build_scene",
           "parse_show", "DEFAULT_COLOR", "crease_color", "knot_color"]

SHOW_LAYERS = ("cage", "creases", "knots", "sections", "edges")
DEFAULT_SHOW = frozenset({"creases", "sections", "edges"})
DEFAULT_COLOR = (0.62, 0.70, 0.80)
CAGE_COLOR = (0.15, 0.35, 0.95)
CURVE_COLOR = (0.0, 0.62, 0.30)
POINT_COLOR = (0.85, 0.0, 0.55)


@dataclass
class MeshLayer:
    """Triangles of one part: vertices (V, 3), triangles (T, 3), RGB colour, and optional
    unit vertex normals (V, 3) (a subdivision surface's limit normals)."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    color: tuple[float, float, float]
    closed: bool
    normals: np.ndarray | None = None
    alpha: float = 1.0


@dataclass
class LineLayer:
    """Segments a[i] -> b[i] (S, 3) with colours (S, 3), of one ``kind`` (a show name)."""

    kind: str
    a: np.ndarray
    b: np.ndarray
    colors: np.ndarray


@dataclass
class Scene:
    meshes: list[MeshLayer] = field(default_factory=list)
    lines: list[LineLayer] = field(default_factory=list)

    def bounds(self) -> np.ndarray | None:
        """(2, 3) box of everything drawn, or None for an empty scene."""
        pts = [m.vertices for m in self.meshes if len(m.vertices)]
        pts += [ln.a for ln in self.lines if len(ln.a)] + [ln.b for ln in self.lines if len(ln.b)]
        if not pts:
            return None
        allp = np.concatenate(pts)
        return np.stack([allp.min(axis=0), allp.max(axis=0)])

    @property
    def n_triangles(self) -> int:
        return sum(len(m.triangles) for m in self.meshes)


def parse_show(text: str | Iterable[str] | None) -> frozenset[str]:
    """``"cage,creases"`` -> the layer set; ``"all"``, ``"none"``; None -> the default.

    Raises:
        ValueError: an unknown layer name.
    """
    if text is None:
        return DEFAULT_SHOW
    items = [s.strip() for s in (text.split(",") if isinstance(text, str) else text)]
    items = [s for s in items if s]
    if items == ["all"]:
        return frozenset(SHOW_LAYERS)
    if items in (["none"], []):
        return frozenset()
    bad = [s for s in items if s not in SHOW_LAYERS]
    if bad:
        raise ValueError(f"unknown layer '{bad[0]}' (use {', '.join(SHOW_LAYERS)}, all, none)")
    return frozenset(items)


def crease_color(sharpness: np.ndarray) -> np.ndarray:
    """Yellow (sharpness 0) to red (10); infinitely sharp (>= 10 or inf) dark red."""
    s = np.clip(np.nan_to_num(np.asarray(sharpness, float), posinf=10.0), 0, 10) / 10
    c = np.stack([np.full_like(s, 1.0) - 0.1 * s, 0.85 * (1 - s), np.zeros_like(s)], axis=1)
    inf = ~np.isfinite(np.asarray(sharpness, float)) | (np.asarray(sharpness, float) >= 10)
    c[inf] = (0.65, 0.0, 0.1)
    return c


def knot_color(interval: np.ndarray) -> np.ndarray:
    """Red (interval 0) through orange (1) to blue (>= 2)."""
    k = np.clip(np.asarray(interval, float), 0, 2) / 2
    return np.stack([1.0 - 0.8 * k, 0.2 + 0.4 * (1 - np.abs(2 * k - 1)), 0.1 + 0.85 * k], axis=1)


def _color_of(solid: Any) -> tuple[float, float, float]:
    c = getattr(solid, "color", None)
    if c is None:
        return DEFAULT_COLOR
    return (float(c[0]), float(c[1]), float(c[2]))


def _alpha_of(solid: Any) -> float:
    c = getattr(solid, "color", None)
    return float(c[3]) if c is not None and len(c) > 3 else 1.0


def _apply(m: np.ndarray | None, p: np.ndarray) -> np.ndarray:
    if m is None:
        return np.asarray(p, dtype=np.float64)
    return np.asarray(p, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]


def _surfaces_in(node: Node | None, matrix: np.ndarray | None = None
                 ) -> list[tuple[Surface, np.ndarray | None]]:
    """Every subdivision surface in a construction tree, with its accumulated matrix."""
    out: list[tuple[Surface, np.ndarray | None]] = []
    stack: list[tuple[Node | None, np.ndarray | None]] = [(node, matrix)]
    while stack:
        n, m = stack.pop()
        if n is None:
            continue
        if n.kind == "surface" and isinstance(n.params.get("surface"), Surface):
            out.append((n.params["surface"], m))
            continue
        mm = m
        if n.kind == "transform":
            t = np.asarray(n.params["matrix"], dtype=np.float64)
            mm = t if m is None else m @ t
        for child in reversed(n.children):
            stack.append((getattr(child, "node", None), mm))
    return out


def _cage_lines(cage: ControlMesh, m: np.ndarray | None, scene: Scene,
                show: frozenset[str]) -> None:
    v = _apply(m, cage.vertices)
    edges = np.asarray(cage.topology.edges, dtype=np.int64)
    if "cage" in show and len(edges):
        scene.lines.append(LineLayer("cage", v[edges[:, 0]], v[edges[:, 1]],
                                     np.tile(CAGE_COLOR, (len(edges), 1))))
    if "knots" in show and cage.knot_intervals and len(edges):
        if "edge" in cage.knot_intervals:
            k = np.asarray(cage.knot_intervals["edge"], dtype=np.float64)
            scene.lines.append(LineLayer("knots", v[edges[:, 0]], v[edges[:, 1]],
                                         knot_color(k)))
        elif "corner" in cage.knot_intervals:
            topo = cage.topology
            k = np.asarray(cage.knot_intervals["corner"], dtype=np.float64)
            a = np.asarray(topo.face_vertices)
            b = a[np.asarray(topo.corner_next)]
            # the half of each half-edge next to the vertex the interval belongs to
            mid = (v[a] + v[b]) / 2
            scene.lines.append(LineLayer("knots", v[a], mid, knot_color(k)))


def _crease_lines(surface: Surface, m: np.ndarray | None, scene: Scene,
                  show: frozenset[str]) -> None:
    """The creases on the surface (the refined mesh's crease edges, sharpness counted at
    the cage's level); the cage's own crease edges too when the cage is shown (or when the
    refined mesh carries none)."""
    mesh = surface.mesh
    on_surface = len(mesh.crease_edges) > 0
    if on_surface:
        v = _apply(m, mesh.vertices)
        e = np.asarray(mesh.crease_edges, dtype=np.int64)
        s = np.asarray(mesh.crease_sharpness, dtype=np.float64) + surface.levels
        scene.lines.append(LineLayer("creases", v[e[:, 0]], v[e[:, 1]], crease_color(s)))
    cage = surface.cage
    if len(cage.crease_edges) and ("cage" in show or not on_surface):
        v = _apply(m, cage.vertices)
        e = np.asarray(cage.crease_edges, dtype=np.int64)
        scene.lines.append(LineLayer("creases", v[e[:, 0]], v[e[:, 1]],
                                     crease_color(cage.crease_sharpness)))


def _mesh_of(cm: ControlMesh) -> tuple[np.ndarray, np.ndarray]:
    topo = cm.topology
    tris = polygon_faces_to_triangles(topo.face_offsets, topo.face_vertices, cm.vertices)
    return np.asarray(cm.vertices, dtype=np.float64), tris


def _add(value: Any, scene: Scene, show: frozenset[str], seen: set[int], name: str) -> None:
    if id(value) in seen:
        return
    seen.add(id(value))
    if isinstance(value, (list, tuple)):
        for i, x in enumerate(value):
            _add(x, scene, show, seen, f"{name}_{i}")
        return
    if isinstance(value, Solid):
        scene.meshes.append(MeshLayer(value.name or name, np.asarray(value.vertices, float),
                                      np.asarray(value.triangles, np.int64),
                                      _color_of(value), bool(value.closed),
                                      alpha=_alpha_of(value)))
        for surf, m in _surfaces_in(value.node):
            _cage_lines(surf.cage, m, scene, show)
            if "creases" in show:
                _crease_lines(surf, m, scene, show)
        return
    if isinstance(value, Surface):
        v, t = _mesh_of(value.mesh)
        normals = None
        if value.normals is not None and len(value.normals) == len(v):
            normals = np.asarray(value.normals, dtype=np.float64)
        scene.meshes.append(MeshLayer(name, v, t, _color_of(value),
                                      bool(value.mesh.topology.is_closed), normals))
        _cage_lines(value.cage, None, scene, show)
        if "creases" in show:
            _crease_lines(value, None, scene, show)
        return
    if isinstance(value, ControlMesh):
        v, t = _mesh_of(value)
        scene.meshes.append(MeshLayer(name, v, t, _color_of(value),
                                      bool(value.topology.is_closed)))
        # a cage shown as itself: its edges are always drawn (kind "wire")
        edges = np.asarray(value.topology.edges, dtype=np.int64)
        if len(edges):
            scene.lines.append(LineLayer("wire", v[edges[:, 0]], v[edges[:, 1]],
                                         np.tile(CAGE_COLOR, (len(edges), 1))))
        if "knots" in show:
            _cage_lines(value, None, scene, frozenset({"knots"}))
        if "creases" in show and len(value.crease_edges):
            e = np.asarray(value.crease_edges, dtype=np.int64)
            scene.lines.append(LineLayer("creases", v[e[:, 0]], v[e[:, 1]],
                                         crease_color(value.crease_sharpness)))
        return
    if isinstance(value, Mapping) and "points" in value:  # intersection points (a record)
        if "sections" not in show:
            return
        try:
            p = np.asarray(value["points"], dtype=np.float64).reshape(-1, value_dim(value))
        except (TypeError, ValueError):
            return
        if len(p) == 0:
            return
        if p.shape[1] == 2:
            p = np.concatenate([p, np.zeros((len(p), 1))], axis=1)
        scene.lines.append(LineLayer("points", p, p, np.tile(POINT_COLOR, (len(p), 1))))
        return
    if _is_grid_surface(value):
        v, t, normals = _grid_mesh(value)
        scene.meshes.append(MeshLayer(name, v, t, _color_of(value), False, normals))
        if "cage" in show:  # the control net: its rows and columns
            net = np.asarray(getattr(value, "points", np.zeros((0, 0, 3))), dtype=np.float64)
            if net.ndim == 3 and net.shape[2] in (2, 3) and min(net.shape[:2]) >= 1:
                if net.shape[2] == 2:
                    net = np.concatenate([net, np.zeros(net.shape[:2] + (1,))], axis=2)
                a = np.concatenate([net[:-1].reshape(-1, 3), net[:, :-1].reshape(-1, 3)])
                b = np.concatenate([net[1:].reshape(-1, 3), net[:, 1:].reshape(-1, 3)])
                scene.lines.append(LineLayer("cage", a, b, np.tile(CAGE_COLOR, (len(a), 1))))
        return
    if isinstance(value, Polygon) or _is_curve(value):
        if "sections" not in show:
            return
        if isinstance(value, Polygon):
            p, closed = np.asarray(value.points, dtype=np.float64), bool(value.closed)
        else:
            p, closed = np.asarray(value.sample(256), dtype=np.float64), False
        if len(p) < 2:
            return
        if p.shape[1] == 2:
            p = np.concatenate([p, np.zeros((len(p), 1))], axis=1)
        a, b = p[:-1], p[1:]
        if closed:
            a, b = np.concatenate([a, p[-1:]]), np.concatenate([b, p[:1]])
        scene.lines.append(LineLayer("sections", a, b, np.tile(CURVE_COLOR, (len(a), 1))))


def _grid_mesh(surface: Any, n: int = 48) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Triangles of a tensor-product surface value (``evaluate_grid``/``domain``) sampled
    on an n x n parameter grid."""
    (u0, u1), (v0, v1) = surface.domain
    us, vs = np.linspace(u0, u1, n), np.linspace(v0, v1, n)
    pts = np.asarray(surface.evaluate_grid(us, vs), dtype=np.float64)
    if pts.shape[-1] == 2:
        pts = np.concatenate([pts, np.zeros(pts.shape[:-1] + (1,))], axis=-1)
    v = pts.reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    b, c, d = a + n, a + n + 1, a + 1
    t = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    normals = None
    if hasattr(surface, "normal"):
        uu, vv = np.meshgrid(us, vs, indexing="ij")
        try:
            normals = np.asarray(surface.normal(uu.ravel(), vv.ravel()), dtype=np.float64)
        except Exception:  # noqa: BLE001  (2D or degenerate: computed from the mesh)
            normals = None
        if normals is not None and normals.shape != v.shape:
            normals = None
    return v, t, normals


def value_dim(record: Any) -> int:
    """2 or 3: the dimension of a record's ``points``."""
    pts = record["points"]
    first = pts[0] if len(pts) else (0, 0, 0)
    return 2 if len(first) == 2 else 3


def _is_grid_surface(value: Any) -> bool:
    return all(hasattr(value, k) for k in ("evaluate_grid", "domain", "degree_u"))


def _is_curve(value: Any) -> bool:
    return all(hasattr(value, k) for k in ("sample", "domain", "degree"))


EDGE_COLOR = (0.12, 0.13, 0.19)


def feature_edges(m: MeshLayer, angle: float = 30.0) -> LineLayer:
    """The mesh's boundary edges and the edges whose two faces meet at more than
    ``angle`` degrees, as a line layer of kind ``edges`` (the viewer's; the PNG renderer
    finds them in the image)."""
    v = np.asarray(m.vertices, dtype=np.float64)
    t = np.asarray(m.triangles, dtype=np.int64)
    if len(t) == 0:
        return LineLayer("edges", np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    fn = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    ln = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = np.divide(fn, ln, out=np.zeros_like(fn), where=ln > 0)
    a = t.ravel()
    b = t[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * len(v) + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    face = order // 3
    start = np.ones(len(ks), dtype=bool)
    start[1:] = ks[1:] != ks[:-1]
    first = np.flatnonzero(start)
    count = np.diff(np.append(first, len(ks)))
    pick = np.zeros(len(first), dtype=bool)
    pick |= count != 2  # boundary or non-manifold
    two = count == 2
    f0, f1 = face[first[two]], face[first[two] + 1]
    cosang = np.einsum("ij,ij->i", fn[f0], fn[f1])
    flat = (np.linalg.norm(fn[f0], axis=1) > 0) & (np.linalg.norm(fn[f1], axis=1) > 0)
    pick[np.flatnonzero(two)] = (cosang < np.cos(np.radians(angle))) & flat
    e = ks[first[pick]]
    i, j = e // len(v), e % len(v)
    return LineLayer("edges", v[i], v[j], np.tile(EDGE_COLOR, (len(e), 1)))


def build_scene(values: Iterable[Any], show: frozenset[str] = DEFAULT_SHOW) -> Scene:
    """The scene of some values (duplicates drawn once); other values are ignored."""
    scene = Scene()
    seen: set[int] = set()
    for i, value in enumerate(values):
        _add(value, scene, show, seen, f"part{i}")
    return scene
