"""Shading normals of a triangle mesh, per corner: smooth across smooth regions, sharp
across feature edges (used by the PNG renderer and the GLB writer).

Vertex normals are averaged (angle-weighted) over the faces within 45 degrees of a first
average, and used only at corners whose face is within 45 degrees of them; elsewhere the
face normal. A cube or a cylinder's rim stays sharp, a tessellated sphere looks smooth.

Pure numpy; must not import anything of cgdsl.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["COS_SMOOTH", "corner_normals", "smooth_normals"]

COS_SMOOTH = math.cos(math.radians(45))


def _normalized(a: np.ndarray) -> np.ndarray:
    ln = np.sqrt(np.einsum("ij,ij->i", a, a))[:, None]
    return np.divide(a, ln, out=np.zeros_like(a), where=ln > 0)


def smooth_normals(v: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(face normals (T, 3), smooth vertex normals (V, 3)); a corner uses the vertex
    normal where it is within 45 degrees of the corner's face normal."""
    v = np.asarray(v, dtype=np.float64)
    t = np.asarray(t, dtype=np.int64)
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    e01, e02, e12 = p1 - p0, p2 - p0, p2 - p1
    fn = _normalized(np.cross(e01, e02))
    # corner angles as weights (the angle at each corner, from unit edge vectors)
    u01, u02, u12 = _normalized(e01), _normalized(e02), _normalized(e12)
    ang = np.empty((len(t), 3))
    ang[:, 0] = np.arccos(np.clip(np.einsum("ij,ij->i", u01, u02), -1, 1))
    ang[:, 1] = np.arccos(np.clip(-np.einsum("ij,ij->i", u01, u12), -1, 1))
    ang[:, 2] = np.pi - ang[:, 0] - ang[:, 1]
    del p0, p1, p2, e01, e02, e12, u01, u02, u12
    idx = t.ravel()
    n_v = len(v)

    def accumulate(weights: np.ndarray) -> np.ndarray:
        w = weights.ravel()
        out = np.empty((n_v, 3))
        for k in range(3):
            out[:, k] = np.bincount(idx, np.repeat(fn[:, k], 3) * w, minlength=n_v)
        return _normalized(out)

    n1 = accumulate(ang)
    agree = np.einsum("tkj,tj->tk", n1[t], fn) > COS_SMOOTH
    return fn, accumulate(ang * agree)


def corner_normals(v: np.ndarray, t: np.ndarray, subset: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(face normals (T, 3), per-corner shading normals (S, 3, 3)) of the triangles
    ``subset`` (indices into ``t``; all when None). Vertex normals use every triangle."""
    t = np.asarray(t, dtype=np.int64)
    fn, n2 = smooth_normals(v, t)
    sel = slice(None) if subset is None else np.asarray(subset, dtype=np.int64)
    ts, fs = t[sel], fn[sel]
    cn = n2[ts]
    use = np.einsum("tkj,tj->tk", cn, fs) > COS_SMOOTH
    cn = np.where(use[:, :, None], cn, fs[:, None, :])
    return fn, cn
