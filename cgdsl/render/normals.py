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

__all__ = ["corner_normals"]

_COS_SMOOTH = math.cos(math.radians(45))


def corner_normals(v: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(face normals (T, 3), per-corner shading normals (T, 3, 3))."""
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    fn = np.cross(p1 - p0, p2 - p0)
    ln = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = np.where(ln > 0, fn / np.where(ln > 0, ln, 1), 0.0)
    # corner angles as weights
    ang = np.empty((len(t), 3))
    for k, (a, b, c) in enumerate(((p0, p1, p2), (p1, p2, p0), (p2, p0, p1))):
        e1, e2 = b - a, c - a
        cosv = np.einsum("ij,ij->i", e1, e2) / np.maximum(
            np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1), 1e-300)
        ang[:, k] = np.arccos(np.clip(cosv, -1, 1))
    idx = t.ravel()
    n_v = len(v)

    def accumulate(weights: np.ndarray) -> np.ndarray:
        wn = (fn[:, None, :] * weights[:, :, None]).reshape(-1, 3)
        out = np.stack([np.bincount(idx, wn[:, k], minlength=n_v) for k in range(3)], axis=1)
        ln2 = np.linalg.norm(out, axis=1, keepdims=True)
        return np.where(ln2 > 0, out / np.where(ln2 > 0, ln2, 1), 0.0)

    n1 = accumulate(ang)
    agree = np.einsum("tkj,tj->tk", n1[t], fn) > _COS_SMOOTH
    n2 = accumulate(ang * agree)
    cn = n2[t]
    use = np.einsum("tkj,tj->tk", cn, fn) > _COS_SMOOTH
    cn = np.where(use[:, :, None], cn, fn[:, None, :])
    return fn, cn
