"""OpenSCAD's ``import()``: meshes (STL, OFF, OBJ, 3MF) as solids and drawings (DXF, SVG)
as 2D profiles.

Meshes are read by :mod:`cgdsl.geometry.mesh_io` (3MF here, with zipfile) and must be closed.
DXF drawings (ezdxf) take LINE, LWPOLYLINE, POLYLINE, CIRCLE, ARC, ELLIPSE and SPLINE
entities (block references expanded); open pieces are joined end to end into contours
(a contour left open is closed by a line, with a warning, as OpenSCAD closes it);
circles and arcs get OpenSCAD's fragment count (``fn/fa/fs``), other curves are
flattened. SVG files
(svgelements) give every closed subpath in millimetres, y up, scaled and placed as
OpenSCAD 2021 places them (see :func:`_svg_contours`). The contours of a drawing are
one profile read even-odd.

Adapter layer: may import ezdxf, svgelements; never lark or cgdsl.eval.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from cgdsl.errors import CgdslWarning, GeometryError, ImportFailed
from cgdsl.geometry.meshes import to_solid
from cgdsl.geometry.planar import as_profile
from cgdsl.geometry.primitives import DEFAULT_FA, DEFAULT_FS, fragments
from cgdsl.model import Node, Polygon, Solid, frozen_array

__all__ = ["MESH_FORMATS", "DRAWING_FORMATS", "import_file", "dxf_dim", "dxf_cross"]

MESH_FORMATS = (".stl", ".off", ".obj", ".3mf")
DRAWING_FORMATS = (".dxf", ".svg")


def import_file(
    path: Path,
    layer: str | None = None,
    fn: float = 0,
    fa: float = DEFAULT_FA,
    fs: float = DEFAULT_FS,
    dpi: float = 72.0,
    origin: tuple[float, float] = (0.0, 0.0),
    scale: float = 1.0,
) -> Solid | Polygon | tuple[Polygon, ...]:
    """Read ``path`` by its extension (see the module docstring). Drawings are moved and
    scaled as OpenSCAD does, ``(p - origin) * scale``, before circles are divided (so a
    scaled circle gets the fragments of its scaled radius)."""
    ext = path.suffix.lower()
    if ext in (".stl", ".off", ".obj"):
        from cgdsl.geometry.mesh_io import read_mesh

        mesh = read_mesh(path)
        try:
            return to_solid(mesh)
        except GeometryError as exc:
            raise ImportFailed(f"{path.name}: {exc.message}") from None
    if ext == ".3mf":
        return _read_3mf(path)
    if ext == ".dxf":
        return as_profile(_dxf_contours(path, layer, fn, fa, fs, np.asarray(origin, float),
                                        float(scale)))
    if ext == ".svg":
        polys = _svg_contours(path, dpi)
        return as_profile([_polygon((np.asarray(q.points) - origin) * scale) for q in polys])
    raise ImportFailed(
        f"{path.name}: cannot import '{ext}' files (meshes: {', '.join(MESH_FORMATS)}; "
        f"drawings: {', '.join(DRAWING_FORMATS)})")


#: A 3MF model part larger than this is refused before it is parsed (about 10 M triangles).
_MAX_3MF_MODEL_BYTES = 1_000_000_000


def _read_3mf(path: Path) -> Solid:
    """The mesh objects of a 3MF file, joined into one solid (build-item transforms are not
    applied). Read with zipfile and ElementTree (the 3MF core spec: a zip whose model part
    lists ``<object><mesh><vertices>/<triangles>``), so no 3MF library is needed at run
    time; the tests write their inputs with lib3mf, an independent writer."""
    import xml.etree.ElementTree as ET
    import zipfile

    from cgdsl.geometry.meshes import make_solid

    try:
        with zipfile.ZipFile(path) as zf:
            names = [n for n in zf.namelist() if n.lower().endswith(".model")]
            if not names:
                raise ImportFailed(f"{path.name}: not a 3MF file (no 3D model part)")
            parts = []
            for name in sorted(names):
                if zf.getinfo(name).file_size > _MAX_3MF_MODEL_BYTES:
                    raise ImportFailed(f"{path.name}: the model part {name} is over "
                                       f"{_MAX_3MF_MODEL_BYTES:,} bytes")
                parts.append(zf.read(name))
    except (zipfile.BadZipFile, OSError, KeyError) as exc:
        raise ImportFailed(f"{path.name}: not a readable 3MF file ({exc})") from None
    verts, tris, offset = [], [], 0
    for data in parts:
        try:
            root = ET.fromstring(data)
        except ET.ParseError as exc:
            raise ImportFailed(f"{path.name}: not a readable 3MF file ({exc})") from None
        for mesh in root.iter():
            if not mesh.tag.endswith("}mesh") and mesh.tag != "mesh":
                continue
            try:
                v = np.array([[float(e.get("x")), float(e.get("y")), float(e.get("z"))]
                              for e in mesh.iter() if e.tag.endswith("vertex")],
                             dtype=np.float64).reshape(-1, 3)
                t = np.array([[int(e.get("v1")), int(e.get("v2")), int(e.get("v3"))]
                              for e in mesh.iter() if e.tag.endswith("triangle")],
                             dtype=np.int64).reshape(-1, 3)
            except (TypeError, ValueError, OverflowError):
                raise ImportFailed(f"{path.name}: a vertex or triangle of the 3MF mesh is "
                                   "not numeric") from None
            if len(t) and (t.min() < 0 or t.max() >= len(v)):
                raise ImportFailed(f"{path.name}: a triangle index is outside the mesh's "
                                   f"{len(v)} vertices")
            if not np.isfinite(v).all():
                raise ImportFailed(f"{path.name}: a vertex of the 3MF mesh is not finite")
            if len(t):
                verts.append(v)
                tris.append(t + offset)
                offset += len(v)
    if not tris:
        raise ImportFailed(f"{path.name}: the 3MF file holds no triangles")
    solid = make_solid(np.concatenate(verts), np.concatenate(tris),
                       Node("mesh", {"file": path.name}))
    if not solid.closed:
        raise ImportFailed(f"{path.name}: the mesh is open: only a closed mesh makes a solid")
    return solid


def _polygon(points: np.ndarray) -> Polygon:
    return Polygon(points=frozen_array(np.asarray(points, dtype=np.float64)), closed=True)


def _dedupe(points: np.ndarray, tol: float) -> np.ndarray:
    keep = [0]
    for i in range(1, len(points)):
        if np.linalg.norm(points[i] - points[keep[-1]]) > tol:
            keep.append(i)
    out = points[keep]
    if len(out) > 1 and np.linalg.norm(out[0] - out[-1]) <= tol:
        out = out[:-1]
    return out


def _arc_points(cx: float, cy: float, r: float, a0: float, a1: float, fn: float, fa: float,
                fs: float) -> np.ndarray:
    sweep = (a1 - a0) % 360.0 or 360.0
    n = max(int(math.ceil(fragments(r, fn, fa, fs) * sweep / 360.0)), 1)
    t = np.radians(a0 + sweep * np.arange(n + 1) / n)
    return np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)])


def _dxf_contours(path: Path, layer: str | None, fn: float, fa: float, fs: float,
                  origin: np.ndarray, scale: float) -> list[Polygon]:
    try:
        import ezdxf
        from ezdxf import path as dxfpath
    except ImportError:  # pragma: no cover - ezdxf is a core dependency
        raise ImportFailed("reading DXF needs ezdxf") from None
    try:
        doc = ezdxf.readfile(str(path))
    except (OSError, ezdxf.DXFError) as exc:
        raise ImportFailed(f"{path.name}: not a readable DXF file ({exc})") from None
    closed: list[np.ndarray] = []
    pieces: list[np.ndarray] = []
    for e in _dxf_entities(doc.modelspace(), 0):
        if layer is not None and e.dxf.get("layer", "0") != layer:
            continue
        kind = e.dxftype()
        if kind in ("CIRCLE", "ARC"):
            cx, cy = (np.array([e.dxf.center.x, e.dxf.center.y]) - origin) * scale
            r = e.dxf.radius * abs(scale)
            if kind == "CIRCLE":
                closed.append(_arc_points(cx, cy, r, 0.0, 360.0, fn, fa, fs)[:-1])
            else:
                pieces.append(_arc_points(cx, cy, r, e.dxf.start_angle, e.dxf.end_angle,
                                          fn, fa, fs))
            continue
        if kind not in ("LINE", "LWPOLYLINE", "POLYLINE", "ELLIPSE", "SPLINE"):
            continue
        p = dxfpath.make_path(e)
        pts = np.array([[v.x, v.y] for v in p.flattening(0.01 / max(abs(scale), 1e-9))],
                       dtype=np.float64)
        pts = (pts - origin) * scale
        if len(pts) < 2:
            continue
        is_closed = bool(getattr(e, "closed", False)) or (
            kind in ("LWPOLYLINE", "POLYLINE") and e.is_closed)
        if is_closed or (len(pts) > 2 and np.allclose(pts[0], pts[-1])):
            closed.append(pts)
        else:
            pieces.append(pts)
    allpts = [q for q in closed + pieces if len(q)]
    if not allpts:
        raise ImportFailed(f"{path.name}: no outlines found"
                           + (f" on layer {layer!r}" if layer is not None else ""))
    size = float(np.ptp(np.concatenate(allpts), axis=0).max()) or 1.0
    tol = 1e-9 * size
    closed += _join_pieces(pieces, tol, path)
    out = []
    for q in closed:
        q = _dedupe(q, tol)
        if len(q) >= 3:
            out.append(_polygon(q))
    if not out:
        raise ImportFailed(f"{path.name}: no closed outlines found")
    return out


def _dxf_entities(entities: Any, depth: int) -> Any:
    """The entities with block references (INSERT) expanded, nested up to 16 deep."""
    for e in entities:
        if e.dxftype() == "INSERT":
            if depth < 16:
                yield from _dxf_entities(e.virtual_entities(), depth + 1)
        else:
            yield e


def _join_pieces(pieces: list[np.ndarray], tol: float, path: Path) -> list[np.ndarray]:
    """Chain open polylines end to end into closed loops."""
    loops = []
    todo = list(pieces)
    while todo:
        chain = todo.pop(0)
        grown = True
        while grown and not np.linalg.norm(chain[0] - chain[-1]) <= tol:
            grown = False
            for k, q in enumerate(todo):
                if np.linalg.norm(chain[-1] - q[0]) <= tol:
                    chain = np.concatenate([chain, q[1:]])
                elif np.linalg.norm(chain[-1] - q[-1]) <= tol:
                    chain = np.concatenate([chain, q[::-1][1:]])
                else:
                    continue
                todo.pop(k)
                grown = True
                break
        if np.linalg.norm(chain[0] - chain[-1]) > tol:
            # as OpenSCAD: an open outline is closed by a straight line back to its start
            (x0, y0), (x1, y1) = chain[0], chain[-1]
            warnings.warn(f"{path.name}: an open outline from [{x0:.6g}, {y0:.6g}] to "
                          f"[{x1:.6g}, {y1:.6g}] was closed", CgdslWarning, stacklevel=2)
            loops.append(chain)
            continue
        loops.append(chain[:-1])
    return loops


def _svg_root_size(path: Path) -> tuple[str | None, str | None]:
    """The root element's width and height attributes as written."""
    import xml.etree.ElementTree as ET

    try:
        for _, elem in ET.iterparse(str(path), events=("start",)):
            return elem.get("width"), elem.get("height")
    except ET.ParseError as exc:
        raise ImportFailed(f"{path.name}: not a readable SVG file ({exc})") from None
    return None, None


def _svg_contours(path: Path, dpi: float) -> list[Polygon]:
    """Closed subpaths in mm, y up, placed as OpenSCAD 2021.01 places them (measured):
    a width/height with a unit (mm, px, ...) gives CSS units (96 px per inch) and the
    page flipped about its height; a viewBox alone gives user units at ``dpi``; a
    unitless width/height keeps x as it is and flips y about height * 25.4 / dpi."""
    try:
        import svgelements as se
    except ImportError:  # pragma: no cover - a declared dependency
        raise ImportFailed("reading SVG needs svgelements") from None
    width, height = _svg_root_size(path)
    try:
        svg = se.SVG.parse(str(path), ppi=96.0)
    except Exception as exc:  # svgelements raises many kinds for a broken file
        raise ImportFailed(f"{path.name}: not a readable SVG file ({exc})") from None
    page_h = float(svg.height)
    def unitless(v: str | None) -> bool:
        return v is not None and v.strip().replace(".", "", 1).isdigit()
    if width is None and height is None:
        sx = sy = 25.4 / dpi
        y0 = page_h * sy
    elif unitless(width) and unitless(height):
        sx, sy = 1.0, 1.0
        y0 = page_h * 25.4 / dpi
    else:
        sx = sy = 25.4 / 96.0
        unit = (width or height or "").strip()[-2:].lower()
        if unit in ("mm", "cm"):
            # svgelements rounds the millimetre to 3.7795296 px; use 96 / 25.4 exactly
            sx = sy = sx * (96.0 / 25.4) / float(se.Length("1mm").value(ppi=96.0))
        y0 = page_h * sy
    out: list[Polygon] = []
    for element in svg.elements():
        if not isinstance(element, se.Shape):
            continue
        shape = se.Path(element)
        shape.reify()
        for sub in shape.as_subpaths():
            pts = _svg_points(se.Path(sub))
            if len(pts) < 3:
                continue
            raw = np.asarray(pts, dtype=np.float64)
            q = np.column_stack([raw[:, 0] * sx, y0 - raw[:, 1] * sy])
            size = float(np.ptp(q, axis=0).max()) or 1.0
            q = _dedupe(q, 1e-9 * size)
            if len(q) >= 3:
                out.append(_polygon(q))
    if not out:
        raise ImportFailed(f"{path.name}: no closed outlines found")
    return out


def _svg_points(sub: Any) -> list[tuple[float, float]]:
    import svgelements as se

    pts: list[tuple[float, float]] = []
    for seg in sub:
        if isinstance(seg, se.Move):
            pts.append((seg.end.x, seg.end.y))
        elif isinstance(seg, (se.Line, se.Close)):
            if seg.end is not None:
                pts.append((seg.end.x, seg.end.y))
        elif seg.end is not None:
            n = 16
            for k in range(1, n + 1):
                p = seg.point(k / n)
                pts.append((p.x, p.y))
    return pts


def _dxf_doc(path: Path) -> Any:
    import ezdxf

    try:
        return ezdxf.readfile(str(path))
    except (OSError, ezdxf.DXFError) as exc:
        raise ImportFailed(f"{path.name}: not a readable DXF file ({exc})") from None


def _xy(entity: Any, attr: str) -> np.ndarray:
    v = entity.dxf.get(attr, None)
    return np.zeros(2) if v is None else np.array([v.x, v.y], dtype=np.float64)


def dxf_dim(path: Path, name: str, layer: str | None = None) -> float:
    """OpenSCAD's ``dxf_dim``: the value of the DIMENSION entity whose text is ``name``
    (linear/rotated: the definition points' distance along the dimension's angle;
    aligned, radius, diameter: the distance; angular: the angle between its two lines,
    in degrees)."""
    for e in _dxf_entities(_dxf_doc(path).modelspace(), 0):
        if e.dxftype() != "DIMENSION" or e.dxf.get("text", "") != name:
            continue
        if layer is not None and e.dxf.get("layer", "0") != layer:
            continue
        kind = int(e.dxf.get("dimtype", 0)) & 7
        p0, p3, p4, p5 = (_xy(e, a) for a in ("defpoint", "defpoint2", "defpoint3",
                                                "defpoint4"))
        if kind == 0:
            a = math.radians(float(e.dxf.get("angle", 0.0)))
            d = p4 - p3
            return abs(d[0] * math.cos(a) + d[1] * math.sin(a))
        if kind == 1:
            return float(np.linalg.norm(p4 - p3))
        if kind == 2:
            a1 = math.atan2(p0[0] - p5[0], p0[1] - p5[1])
            a2 = math.atan2(p4[0] - p3[0], p4[1] - p3[1])
            return abs(a1 - a2) * 180.0 / math.pi
        if kind in (3, 4):
            return float(np.linalg.norm(p5 - p0))
        raise ImportFailed(f"{path.name}: dimension {name!r} has a type ({kind}) that "
                           "dxf_dim does not read (linear, aligned, angular, radius, "
                           "diameter)")
    raise ImportFailed(f"{path.name}: no dimension named {name!r}"
                       + (f" on layer {layer!r}" if layer is not None else ""))


def dxf_cross(path: Path, layer: str | None = None) -> tuple[float, float]:
    """OpenSCAD's ``dxf_cross``: the crossing point of the first two LINEs (on
    ``layer``)."""
    lines = []
    for e in _dxf_entities(_dxf_doc(path).modelspace(), 0):
        if e.dxftype() == "LINE" and (layer is None or e.dxf.get("layer", "0") == layer):
            lines.append((_xy(e, "start"), _xy(e, "end")))
        if len(lines) == 2:
            break
    if len(lines) < 2:
        raise ImportFailed(f"{path.name}: dxf_cross needs two lines"
                           + (f" on layer {layer!r}" if layer is not None else ""))
    (a, b), (c, d) = lines
    m = np.array([b - a, c - d]).T
    if abs(np.linalg.det(m)) < 1e-12 * (np.abs(m).max() ** 2 or 1.0):
        raise ImportFailed(f"{path.name}: the two lines are parallel")
    s = np.linalg.solve(m, c - a)[0]
    x, y = a + s * (b - a)
    return float(x), float(y)
