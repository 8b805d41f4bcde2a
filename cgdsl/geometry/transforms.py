"""Affine transforms of geometry values: translate, rotate (degrees), scale, mirror,
multmatrix.

Each transform is a 4x4 matrix applied to a copy of the value; nothing is modified in
place. Solids gain ``Node("transform", {"matrix": M}, children=(solid,))`` so the exact STEP
back end can replay the tree; a matrix with negative determinant (a mirror) reverses the
triangles so they stay counter-clockwise seen from outside. Polygons (2D or 3D), control
meshes and surfaces are transformed too (a 2D polygon stays 2D when the matrix keeps z = 0
in the plane, else it becomes 3D).

Angles are in degrees, and ``rotate([ax, ay, az])`` turns about x, then y, then z
(M = Rz Ry Rx), as in OpenSCAD.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from cgdsl.errors import GeometryError
from cgdsl.geometry.meshes import make_solid
from cgdsl.model import ControlMesh, Node, Polygon, Solid, Surface, frozen_array

__all__ = [
    "translation_matrix",
    "rotation_matrix",
    "scale_matrix",
    "mirror_matrix",
    "as_matrix",
    "transform",
    "translate",
    "rotate",
    "scale",
    "mirror",
    "multmatrix",
]


def _vec(v: Any, name: str, n: int = 3, fill: float = 0.0) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).ravel()
    if a.size == 1 and n > 1 and name == "scale":
        a = np.repeat(a, n)
    if a.size == 2 and n == 3:
        a = np.append(a, fill)
    if a.size != n or not np.isfinite(a).all():
        raise GeometryError(f"{name} expects a finite {n}-vector, got {np.asarray(v).tolist()}")
    return a


def translation_matrix(v: Any) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = _vec(v, "translate")
    return m


def _axis_rotation(deg: float, axis: np.ndarray) -> np.ndarray:
    """Rodrigues' rotation by ``deg`` degrees about the unit ``axis`` (right-handed)."""
    # Exact values at multiples of 90 degrees keep boxes axis-aligned to the last bit.
    q = deg / 90.0
    if q == round(q):
        k = int(round(q)) % 4
        c, s = (1.0, 0.0, -1.0, 0.0)[k], (0.0, 1.0, 0.0, -1.0)[k]
    else:
        t = math.radians(deg)
        c, s = math.cos(t), math.sin(t)
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) * c + s * K + (1 - c) * np.outer(axis, axis)


def rotation_matrix(angles: Any, axis: Any = None) -> np.ndarray:
    """OpenSCAD's rotate: ``angles`` = [ax, ay, az] (x, then y, then z) or a number about
    ``axis`` (default z)."""
    m = np.eye(4)
    a = np.asarray(angles, dtype=np.float64).ravel()
    if axis is not None or a.size == 1:
        if a.size != 1 or not np.isfinite(a).all():
            raise GeometryError(f"rotate about an axis expects one angle, got {a.tolist()}")
        ax = np.array([0.0, 0.0, 1.0]) if axis is None else _vec(axis, "rotate axis")
        norm = np.linalg.norm(ax)
        if norm == 0:
            raise GeometryError("rotate axis must not be the zero vector")
        m[:3, :3] = _axis_rotation(float(a[0]), ax / norm)
        return m
    a = _vec(a, "rotate")
    e = np.eye(3)
    rx, ry, rz = (_axis_rotation(float(a[i]), e[i]) for i in range(3))
    m[:3, :3] = rz @ ry @ rx
    return m


def scale_matrix(v: Any) -> np.ndarray:
    s = _vec(v, "scale", fill=1.0)
    if (s == 0).any():
        raise GeometryError(f"scale factor 0 flattens the geometry: {s.tolist()}")
    return np.diag(np.append(s, 1.0))


def mirror_matrix(normal: Any) -> np.ndarray:
    """Reflection in the plane through the origin with normal ``normal``."""
    n = _vec(normal, "mirror")
    norm = np.linalg.norm(n)
    if norm == 0:
        raise GeometryError("mirror normal must not be the zero vector")
    n = n / norm
    m = np.eye(4)
    m[:3, :3] -= 2.0 * np.outer(n, n)
    return m


def as_matrix(m: Any, what: str = "multmatrix") -> np.ndarray:
    """A 4x4 float matrix from a 4x4 or 3x4 nested list (OpenSCAD's multmatrix)."""
    a = np.asarray(m, dtype=np.float64)
    if a.shape == (3, 4):
        a = np.vstack([a, [0.0, 0.0, 0.0, 1.0]])
    if a.shape != (4, 4) or not np.isfinite(a).all():
        raise GeometryError(f"{what} expects a finite 4x4 or 3x4 matrix, got shape {a.shape}")
    if not np.allclose(a[3], [0, 0, 0, 1]):
        raise GeometryError(f"{what}: last row must be [0, 0, 0, 1], got {a[3].tolist()}")
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        det = np.linalg.det(a[:3, :3])
    if not np.isfinite(det) or abs(det) < 1e-300:
        raise GeometryError(f"{what}: the matrix is singular or overflows (det = {det:.3g})")
    return a


def _apply(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    # Overflow is reported as a non-finite vertex by make_solid, not as a numpy warning.
    with np.errstate(over="ignore", invalid="ignore"):
        out = p @ m[:3, :3].T + m[:3, 3]
    if not np.isfinite(out).all():
        raise GeometryError("the transform moves vertices out of the floating-point range")
    return out


def transform(value: Any, m: np.ndarray) -> Any:
    """Apply the 4x4 matrix ``m`` to a Solid, Polygon, ControlMesh or Surface (a new value).

    Lists/tuples of values are transformed element by element.
    """
    m = as_matrix(m, "transform")
    if isinstance(value, (list, tuple)):
        return tuple(transform(v, m) for v in value)
    if isinstance(value, Solid):
        tris = value.triangles
        if np.linalg.det(m[:3, :3]) < 0:
            tris = tris[:, ::-1]
        node = Node("transform", {"matrix": frozen_array(m)}, children=(value,))
        return make_solid(
            _apply(m, value.vertices), tris, node, closed=value.closed, name=value.name
        )
    if isinstance(value, Polygon):
        p = value.points
        if p.shape[1] == 2:
            p3 = _apply(m, np.column_stack([p, np.zeros(len(p))]))
            planar = np.allclose(m[2, :2], 0) and m[2, 3] == 0
            out = p3[:, :2] if planar else p3
        else:
            out = _apply(m, p)
        return dataclasses.replace(
            value,
            points=frozen_array(out),
            exact=_transformed_curve(value.exact, m, out.shape[1]),
            params=None,  # surface parameters belonged to the points before the move
        )
    if isinstance(value, ControlMesh):
        moved = dataclasses.replace(value, vertices=frozen_array(_apply(m, value.vertices)))
        if np.linalg.det(m[:3, :3]) < 0:
            # A reflection turns outward faces inward: list every face the other way round.
            return _reversed_faces(moved)
        return moved
    if isinstance(value, Surface):
        return dataclasses.replace(
            value, cage=transform(value.cage, m), mesh=transform(value.mesh, m)
        )
    raise GeometryError(f"cannot transform a {type(value).__name__}")


def _transformed_curve(curve: Any, m: np.ndarray, dim: int) -> Any:
    """The exact B-spline moved by ``m``: B-splines (rational ones too, weights kept) are
    affinely invariant, so transforming the control points transforms the curve exactly."""
    if curve is None:
        return None
    from cgdsl.kernel.bspline.splines import BSplineCurve

    if not isinstance(curve, BSplineCurve):
        return None  # unknown kind of curve: drop it rather than lie
    p = np.asarray(curve.points, dtype=np.float64)
    p3 = np.column_stack([p, np.zeros(len(p))]) if p.shape[1] == 2 else p
    q = _apply(m, p3)[:, :dim]
    return BSplineCurve(curve.degree, curve.knots, q, curve.weights)


def _reversed_faces(mesh: ControlMesh) -> ControlMesh:
    """The same mesh with every face listed in the opposite order (first vertex kept).

    Per-edge data (creases, per-edge knot intervals) are unchanged: the edge set and its
    sorted order are the same. Per-corner data cannot follow a reversal (a corner's
    outgoing edge becomes its incoming one), so meshes carrying it are refused.
    """
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    per_corner = [k for k in (mesh.knot_intervals or {}) if k != "edge"]
    if per_corner or mesh.face_params:
        raise GeometryError(
            "mirroring a control mesh with per-corner data (Doo-Sabin knot intervals or "
            "cutting parameters) is not supported; mirror the built solid"
        )
    top = mesh.topology
    sizes = top.face_sizes
    start = np.repeat(top.face_offsets[:-1], sizes)
    k = np.arange(top.n_corners) - start
    n = np.repeat(sizes, sizes)
    order = start + (n - k) % n
    flipped = topology_from_faces(
        top.face_offsets, top.face_vertices[order], n_vertices=top.n_vertices, allow_isolated=True
    )
    return dataclasses.replace(mesh, topology=flipped)


def translate(v: Any, value: Any) -> Any:
    return transform(value, translation_matrix(v))


def rotate(angles: Any, value: Any, axis: Any = None) -> Any:
    return transform(value, rotation_matrix(angles, axis))


def scale(v: Any, value: Any) -> Any:
    return transform(value, scale_matrix(v))


def mirror(normal: Any, value: Any) -> Any:
    return transform(value, mirror_matrix(normal))


def multmatrix(m: Any, value: Any) -> Any:
    return transform(value, as_matrix(m, "multmatrix"))
