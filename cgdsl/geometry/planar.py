"""2D shapes and OpenSCAD-style operations on solids and profiles, through manifold3d.

Circles and squares as OpenSCAD lays them out, polygons with paths (holes), 2D convex
hulls, projections of solids onto the xy plane (outline or cut at z = 0), Minkowski
sums (3D: manifold3d; 2D: hulls of convex pieces), resizing to a bounding box, and
``surface()`` height maps from DAT text or PNG images.

A 2D profile is a closed :class:`~cgdsl.model.Polygon` or a tuple of them read even-odd
(outlines counter-clockwise, holes clockwise), as :mod:`cgdsl.geometry.extrude` reads
it. Adapter layer: may import manifold3d, numpy, PIL; never lark or cgdsl.eval.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import manifold3d
import numpy as np

from cgdsl.errors import BudgetError, GeometryError, ImportFailed
from cgdsl.geometry.booleans import from_manifold, to_manifold
from cgdsl.geometry.extrude import check_profile
from cgdsl.geometry.manifold_compat import even_odd_section
from cgdsl.geometry.meshes import check_triangle_budget, make_solid, to_solid
from cgdsl.geometry.primitives import DEFAULT_FA, DEFAULT_FS, fragments
from cgdsl.model import ControlMesh, Node, Polygon, Solid, Surface, frozen_array

__all__ = [
    "circle",
    "square",
    "polygon_paths",
    "profile_points",
    "as_profile",
    "is_profile",
    "hull2d",
    "projection",
    "minkowski",
    "resize_factors",
    "bounds_of",
    "surface",
    "MAX_HEIGHTMAP_CELLS",
]

#: Largest height map (cells) surface() builds (4 triangles per cell plus the walls).
MAX_HEIGHTMAP_CELLS = 1_000_000


def _polygon(points: np.ndarray) -> Polygon:
    return Polygon(points=frozen_array(np.asarray(points, dtype=np.float64)), closed=True)


def as_profile(polys: Sequence[Polygon]) -> Polygon | tuple[Polygon, ...]:
    """One polygon when there is one contour, else the tuple (the empty tuple for none)."""
    polys = list(polys)
    return polys[0] if len(polys) == 1 else tuple(polys)


def _cross_section_polys(cs: manifold3d.CrossSection) -> Polygon | tuple[Polygon, ...]:
    return as_profile([_polygon(np.asarray(c, dtype=np.float64)) for c in cs.to_polygons()])


def circle(r: float, fn: float = 0, fa: float = DEFAULT_FA, fs: float = DEFAULT_FS) -> Polygon:
    """OpenSCAD's circle: ``fragments(r)`` vertices at angles 360 i / n, the first on +x."""
    if not (math.isfinite(r) and r > 0):
        raise GeometryError(f"circle: the radius must be a finite number > 0, got {r}")
    n = fragments(r, fn, fa, fs)
    t = np.arange(n) * (2.0 * math.pi / n)
    pts = np.column_stack([r * np.cos(t), r * np.sin(t)])
    # exact quarter points (cos 90 degrees is 6e-17 in floating point)
    pts[np.abs(pts) < 1e-15 * r] = 0.0
    return _polygon(pts)


def square(size: tuple[float, float], center: bool = False) -> Polygon:
    """OpenSCAD's square: corner at the origin (or centred), counter-clockwise."""
    x, y = (float(size[0]), float(size[1]))
    if not (math.isfinite(x) and math.isfinite(y) and x > 0 and y > 0):
        raise GeometryError(f"square: the size must be finite and > 0, got [{x}, {y}]")
    pts = np.array([[0, 0], [x, 0], [x, y], [0, y]], dtype=np.float64)
    if center:
        pts -= [x / 2, y / 2]
    return _polygon(pts)


def polygon_paths(points: np.ndarray, paths: Sequence[Sequence[int]]) -> Polygon | tuple:
    """OpenSCAD's ``polygon(points, paths)``: each path a list of point indices; several
    paths are read even-odd (the second and later inside the first are holes)."""
    polys = []
    n = len(points)
    for k, path in enumerate(paths):
        idx = [int(i) for i in path]
        bad = [i for i in idx if not 0 <= i < n]
        if bad:
            raise GeometryError(f"polygon: path {k} has index {bad[0]} (there are {n} points)")
        if len(idx) < 3:
            raise GeometryError(f"polygon: path {k} needs at least 3 points, got {len(idx)}")
        polys.append(_polygon(points[idx]))
    if not polys:
        raise GeometryError("polygon: `paths` is empty")
    return as_profile(polys)


def is_profile(value: Any) -> bool:
    """A closed 2D polygon or a non-empty tuple of them."""
    if isinstance(value, Polygon):
        return value.dim == 2 and value.closed
    return (isinstance(value, tuple) and bool(value)
            and all(isinstance(p, Polygon) and p.dim == 2 for p in value))


def profile_points(profile: Polygon | Sequence[Polygon]) -> list[np.ndarray]:
    polys = [profile] if isinstance(profile, Polygon) else list(profile)
    return [np.asarray(p.points, dtype=np.float64) for p in polys]


def _cross_section(profile: Polygon | Sequence[Polygon], what: str) -> manifold3d.CrossSection:
    polys = [profile] if isinstance(profile, Polygon) else list(profile)
    pts = [check_profile(p, what) for p in polys]
    return even_odd_section(pts)


def hull2d(items: Sequence[Any]) -> Polygon:
    """Convex hull of 2D profiles and/or (N, 2) point arrays."""
    pts = []
    for x in items:
        if isinstance(x, np.ndarray):
            pts.append(x)
        else:
            pts.extend(profile_points(x))
    allp = np.concatenate(pts) if pts else np.zeros((0, 2))
    cs = manifold3d.CrossSection.hull_points(np.ascontiguousarray(allp, dtype=np.float64))
    if cs.is_empty() or cs.area() <= 0:
        raise GeometryError("hull: the points are collinear or fewer than 3 (the hull is flat)")
    out = _cross_section_polys(cs)
    assert isinstance(out, Polygon)
    return out


def _solid(x: Any) -> Solid:
    if isinstance(x, Solid):
        return x
    if isinstance(x, (Surface, ControlMesh)):
        return to_solid(x)
    raise GeometryError(f"expected a solid, got {type(x).__name__}")


def projection(obj: Any, cut: bool = False) -> Polygon | tuple[Polygon, ...]:
    """The shadow of a solid on the xy plane (``cut=false``) or its section by z = 0."""
    m = to_manifold(_solid(obj))
    cs = m.slice(0.0) if cut else m.project()
    return _cross_section_polys(cs)


def _convex_pieces_2d(profile: Any) -> list[np.ndarray]:
    """Triangles covering a profile (convex pieces for the 2D Minkowski sum)."""
    cs = _cross_section(profile, "minkowski")
    contours = [np.asarray(c, dtype=np.float64) for c in cs.to_polygons()]
    tris = np.asarray(manifold3d.triangulate(contours), dtype=np.int64)
    allp = np.concatenate(contours)
    return [allp[t] for t in tris]


def _is_convex_2d(profile: Any) -> bool:
    cs = _cross_section(profile, "minkowski")
    hull = cs.hull()
    return math.isclose(cs.area(), hull.area(), rel_tol=1e-9) and cs.num_contour() == 1


def minkowski(a: Any, b: Any) -> Any:
    """Minkowski sum of two solids (manifold3d) or two 2D profiles (exact: the union of
    the convex hulls of pairwise sums of convex pieces)."""
    if is_profile(a) and is_profile(b):
        if _is_convex_2d(a) and _is_convex_2d(b):
            pa = np.concatenate(profile_points(a))
            pb = np.concatenate(profile_points(b))
            pieces_a, pieces_b = [pa], [pb]
        else:
            pieces_a, pieces_b = _convex_pieces_2d(a), _convex_pieces_2d(b)
        if len(pieces_a) * len(pieces_b) > 200_000:
            raise BudgetError("minkowski: too many convex pieces "
                              f"({len(pieces_a)} x {len(pieces_b)})")
        hulls = [
            manifold3d.CrossSection.hull_points(
                np.ascontiguousarray((pa_[:, None, :] + pb_[None, :, :]).reshape(-1, 2)))
            for pa_ in pieces_a for pb_ in pieces_b
        ]
        return _cross_section_polys(manifold3d.CrossSection.batch_boolean(
            hulls, manifold3d.OpType.Add))
    if is_profile(a) or is_profile(b):
        raise GeometryError("minkowski: both operands must be 2D profiles or both solids")
    sa, sb = _solid(a), _solid(b)
    out = to_manifold(sa).minkowski_sum(to_manifold(sb))
    return from_manifold(out, Node("mesh", {"op": "minkowski"}, children=(sa, sb)))


def bounds_of(obj: Any) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) corners of a solid (3D) or profile (2D)."""
    if is_profile(obj):
        pts = np.concatenate(profile_points(obj))
    else:
        pts = np.asarray(_solid(obj).vertices)
    if len(pts) == 0:
        raise GeometryError("resize: the object is empty")
    return pts.min(axis=0), pts.max(axis=0)


def resize_factors(size: np.ndarray, newsize: Sequence[float], auto: Sequence[bool]) -> np.ndarray:
    """OpenSCAD's resize rule: axes with a new size > 0 scale to it; an axis with 0 keeps
    its size unless ``auto`` is set for it, then it takes the largest given factor."""
    dim = len(size)
    factors = np.ones(dim)
    given = []
    for i in range(dim):
        target = float(newsize[i]) if i < len(newsize) else 0.0
        if target > 0:
            if size[i] <= 0:
                raise GeometryError(f"resize: the object is flat along axis {i}")
            factors[i] = target / size[i]
            given.append(factors[i])
        elif target < 0:
            raise GeometryError(f"resize: sizes must be >= 0, got {target}")
    if given:
        top = max(given)
        for i in range(dim):
            target = float(newsize[i]) if i < len(newsize) else 0.0
            if target == 0 and i < len(auto) and auto[i]:
                factors[i] = top
    return factors


def _read_heightmap(path: Path) -> tuple[np.ndarray, bool]:
    """Heights (rows, cols) and whether they came from an image (row 0 at the top)."""
    if path.suffix.lower() == ".png":
        try:
            from PIL import Image
        except ImportError:  # pragma: no cover - pillow is installed with trimesh's extras
            raise ImportFailed(f"{path.name}: reading PNG needs pillow") from None
        try:
            with Image.open(path) as img:
                rgb = np.asarray(img.convert("RGBA"), dtype=np.float64)
        except OSError as exc:
            raise ImportFailed(f"{path.name}: not a readable PNG image ({exc})") from None
        # OpenSCAD: luminance 0.2126 R + 0.7152 G + 0.0722 B, in percent of white
        lum = (0.2126 * rgb[..., 0] + 0.7152 * rgb[..., 1] + 0.0722 * rgb[..., 2]) / 255.0
        return 100.0 * lum, True
    rows: list[list[float]] = []
    text = path.read_text(encoding="utf-8", errors="replace")
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:
            raise ImportFailed(f"{path.name}:{lineno}: expected numbers separated by spaces"
                               ) from None
    if not rows:
        raise ImportFailed(f"{path.name}: no height values")
    width = len(rows[0])
    for k, r in enumerate(rows):
        if len(r) != width:
            raise ImportFailed(f"{path.name}: row {k + 1} has {len(r)} values, row 1 has "
                               f"{width}")
    data = np.array(rows, dtype=np.float64)
    if not np.isfinite(data).all():
        raise ImportFailed(f"{path.name}: heights must be finite")
    return data, False


def surface(path: Path, center: bool = False, invert: bool = False) -> Solid:
    """OpenSCAD's ``surface()``: a height map as a solid.

    A DAT file holds rows of heights; value (row i, column j) is the point
    (x = j, y = i). A PNG image gives heights of 0..100 (luminance in percent, row 0 at
    the top: y = rows - 1 - i); ``invert`` (images only, as OpenSCAD 2021) uses
    100/255 minus it (measured on OpenSCAD's output). Each grid cell is four triangles
    around its centre (the mean of its corners); the floor is at z = 0, or one unit below
    the lowest height when that is below 1 (OpenSCAD's min(0, min - 1)). ``center``
    centres it in x, y.
    """
    h, image = _read_heightmap(path)
    if image:
        if invert:
            h = 100.0 / 255.0 - h
        h = h[::-1]
    rows, cols = h.shape
    if rows < 2 or cols < 2:
        raise GeometryError(f"surface: {path.name} needs at least 2 x 2 heights, got "
                            f"{rows} x {cols}")
    if (rows - 1) * (cols - 1) > MAX_HEIGHTMAP_CELLS:
        raise BudgetError(f"surface: {rows} x {cols} heights exceed the limit of "
                          f"{MAX_HEIGHTMAP_CELLS:,} cells")
    check_triangle_budget(4 * (rows - 1) * (cols - 1) + 4 * (rows + cols), "surface")
    floor = min(0.0, float(h.min()) - 1.0)
    jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
    top = np.column_stack([jj.ravel(), ii.ravel(), h.ravel()]).astype(np.float64)
    centres_h = (h[:-1, :-1] + h[1:, :-1] + h[:-1, 1:] + h[1:, 1:]) / 4.0
    cj, ci = np.meshgrid(np.arange(cols - 1) + 0.5, np.arange(rows - 1) + 0.5)
    centres = np.column_stack([cj.ravel(), ci.ravel(), centres_h.ravel()])
    n_top = len(top)
    bottom = top.copy()
    bottom[:, 2] = floor
    verts = np.concatenate([top, centres, bottom])
    c0 = n_top
    b0 = n_top + len(centres)
    ii, jj2 = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (ii * cols + jj2).ravel()
    b, d = a + 1, a + cols
    c = d + 1
    m = c0 + (ii * (cols - 1) + jj2).ravel()
    cells = np.stack([
        np.column_stack([a, b, m]), np.column_stack([b, c, m]),
        np.column_stack([c, d, m]), np.column_stack([d, a, m]),
        np.column_stack([b0 + a, b0 + d, b0 + c]),  # floor, facing down
        np.column_stack([b0 + a, b0 + c, b0 + b]),
    ], axis=1).reshape(-1, 3)
    # walls along the border, walked counter-clockwise seen from above (facing outwards)
    border = ([(0, j) for j in range(cols)] + [(i, cols - 1) for i in range(1, rows)]
              + [(rows - 1, j) for j in range(cols - 2, -1, -1)]
              + [(i, 0) for i in range(rows - 2, 0, -1)])
    ring = np.array([i * cols + j for i, j in border], dtype=np.int64)
    nxt = np.roll(ring, -1)
    walls = np.stack([np.column_stack([nxt, ring, b0 + ring]),
                      np.column_stack([nxt, b0 + ring, b0 + nxt])], axis=1).reshape(-1, 3)
    tris = np.concatenate([cells, walls])
    tri = np.array(tris, dtype=np.int64)
    if center:
        verts[:, 0] -= (cols - 1) / 2.0
        verts[:, 1] -= (rows - 1) / 2.0
    node = Node("mesh", {"op": "surface", "file": path.name})
    return make_solid(verts, tri, node, closed=True)
