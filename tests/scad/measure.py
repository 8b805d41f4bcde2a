"""Volumes, areas and bounding boxes of exported files, read by independent readers.

STL/OFF through trimesh, DXF through ezdxf (OpenSCAD writes 2D as LINE segments; cgdsl as
polylines); and OpenSCAD itself (``openscad -o``) for the reference of an example. Shared by
tests/scad/test_examples.py and tests/scad/make_reference.py.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

EXAMPLES = Path("/usr/share/openscad/examples")


def example_names() -> list[str]:
    """Every example as FOLDER/NAME (without .scad), sorted."""
    return sorted(str(p.relative_to(EXAMPLES).with_suffix("")) for p in EXAMPLES.glob("*/*.scad"))


def measure_mesh(path: Path) -> dict[str, Any]:
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    return {"dim": 3, "volume": float(abs(mesh.volume)), "bbox": mesh.bounds.tolist()}


def _signed_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _inside(p: np.ndarray, poly: np.ndarray) -> bool:
    x, y = p
    xs, ys = poly[:, 0], poly[:, 1]
    xs2, ys2 = np.roll(xs, -1), np.roll(ys, -1)
    cross = (ys > y) != (ys2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = xs + (y - ys) * (xs2 - xs) / (ys2 - ys)
    return bool(np.count_nonzero(cross & (x < xint)) % 2)


def even_odd_area(contours: list[np.ndarray]) -> float:
    total = 0.0
    for i, c in enumerate(contours):
        probe = c[0] + 1e-7 * (c[1] - c[0])
        depth = sum(1 for j, o in enumerate(contours) if j != i and _inside(probe, o))
        total += abs(_signed_area(c)) * (-1 if depth % 2 else 1)
    return total


def measure_dxf(path: Path) -> dict[str, Any]:
    """Area and box of a DXF: LINE segments summed by Green's theorem (OpenSCAD writes
    outlines counter-clockwise, holes clockwise), polylines read even-odd."""
    import ezdxf

    doc = ezdxf.readfile(str(path))
    seg_area = 0.0
    points: list[tuple[float, float]] = []
    contours: list[np.ndarray] = []
    for e in doc.modelspace():
        kind = e.dxftype()
        if kind == "LINE":
            a, b = e.dxf.start, e.dxf.end
            seg_area += 0.5 * (a[0] * b[1] - b[0] * a[1])
            points += [(a[0], a[1]), (b[0], b[1])]
        elif kind in ("LWPOLYLINE", "POLYLINE", "SPLINE"):
            if kind == "SPLINE":
                raw = [(p[0], p[1]) for p in e.flattening(0.0005)]
            elif kind == "LWPOLYLINE":
                raw = [(p[0], p[1]) for p in e.get_points("xy")]
            else:
                raw = [(v.dxf.location[0], v.dxf.location[1]) for v in e.vertices]
            pts = np.array(raw)
            if len(pts) > 1 and np.allclose(pts[0], pts[-1]):
                pts = pts[:-1]
            contours.append(pts)
            points += [tuple(p) for p in pts]
    if not points:
        return {"dim": 2, "area": 0.0, "bbox": None}
    area = abs(seg_area) + even_odd_area(contours)
    arr = np.array(points)
    return {"dim": 2, "area": area, "bbox": [arr.min(axis=0).tolist(), arr.max(axis=0).tolist()]}


def openscad_reference(scad: Path, work: Path, timeout: float = 600) -> dict[str, Any]:
    """OpenSCAD's own export of ``scad``: STL for 3D, DXF for 2D, or ``{"dim": 0}`` (empty)."""
    exe = shutil.which("openscad")
    if exe is None:
        raise RuntimeError("openscad is not installed")
    work.mkdir(parents=True, exist_ok=True)
    stl = work / (scad.stem + ".ref.stl")
    proc = subprocess.run([exe, "-o", str(stl), str(scad)], capture_output=True, text=True,
                          timeout=timeout, cwd=scad.parent)
    if proc.returncode == 0 and stl.exists():
        return measure_mesh(stl)
    if "not a 3D object" in proc.stderr:
        dxf = work / (scad.stem + ".ref.dxf")
        proc = subprocess.run([exe, "-o", str(dxf), str(scad)], capture_output=True,
                              text=True, timeout=timeout, cwd=scad.parent)
        if proc.returncode == 0:
            return measure_dxf(dxf)
    if "top level object is empty" in proc.stderr:
        return {"dim": 0}
    return {"dim": -1, "error": proc.stderr.strip().splitlines()[-1:]}


def relative_gap(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-12)


def bbox_gap(a: list[list[float]], b: list[list[float]]) -> float:
    """Largest corner difference relative to the reference box's diagonal."""
    aa, bb = np.array(a, dtype=float), np.array(b, dtype=float)
    diag = float(np.linalg.norm(bb[1] - bb[0])) or 1.0
    return float(np.abs(aa - bb).max()) / diag
