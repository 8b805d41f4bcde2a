"""A z-buffer triangle and line rasterizer in numpy: the renderer's only drawing engine.

Chosen by measurement over VTK offscreen, matplotlib and pyrender (bench/bench_render.py):
it needs no GPU, display or OpenGL library, and its output is a pure function of the input
arrays (integer z-buffer resolution, no threads), so the same scene gives the same bytes in
every process.

Triangles are resolved per pixel centre: every triangle is expanded into the pixel centres
of its screen bounding box (in chunks), the three edge functions test coverage and the
winning triangle of each pixel is the one with the smallest depth (ties: lowest triangle
index), found with one ``np.minimum.at`` on a packed int64 key (32-bit depth, 31-bit index).

Must not import cgdsl.eval, cgdsl.geometry or cgdsl.kernel: it draws arrays.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rasterize_triangles", "barycentric", "draw_lines"]

# samples expanded at once (memory ~ 120 bytes each)
_CHUNK = 1 << 22
_IDX_BITS = 31
_SLACK = 1e-7


def rasterize_triangles(
    xy: np.ndarray, z: np.ndarray, tris: np.ndarray, width: int, height: int,
    cull_back: bool | np.ndarray = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Visible triangle per pixel.

    Args:
        xy: (V, 2) screen coordinates in pixels (x right, y down; pixel (i, j) has its
            centre at (i + 0.5, j + 0.5)).
        z: (V,) depth, smaller is nearer; any finite range.
        tris: (T, 3) vertex indices.
        cull_back: drop triangles seen from behind (counter-clockwise in a y-up view is
            the front); a bool, or one bool per triangle.

    Returns:
        (tri_id, depth): (H, W) int64 index of the visible triangle (-1 for none) and
        (H, W) float64 depth there (inf for none).
    """
    n_pix = width * height
    key = np.full(n_pix, np.iinfo(np.int64).max, dtype=np.int64)
    tris = np.asarray(tris, dtype=np.int64)
    if len(tris) == 0 or n_pix == 0:
        return np.full((height, width), -1, np.int64), np.full((height, width), np.inf)
    if len(tris) >= (1 << _IDX_BITS):
        raise ValueError("too many triangles to render")
    x = np.asarray(xy[:, 0], dtype=np.float64)
    y = np.asarray(xy[:, 1], dtype=np.float64)
    zf = np.asarray(z, dtype=np.float64)
    z_lo = float(zf.min()) if len(zf) else 0.0
    z_span = float(zf.max()) - z_lo if len(zf) else 1.0
    z_scale = (2.0**32 - 2) / z_span if z_span > 0 else 0.0

    x0, x1, x2 = x[tris[:, 0]], x[tris[:, 1]], x[tris[:, 2]]
    y0, y1, y2 = y[tris[:, 0]], y[tris[:, 1]], y[tris[:, 2]]
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)  # < 0: front-facing
    # pixel-centre bounding boxes, clipped to the screen
    xmin = np.maximum(np.ceil(np.minimum(np.minimum(x0, x1), x2) - 0.5), 0)
    xmax = np.minimum(np.floor(np.maximum(np.maximum(x0, x1), x2) - 0.5), width - 1)
    ymin = np.maximum(np.ceil(np.minimum(np.minimum(y0, y1), y2) - 0.5), 0)
    ymax = np.minimum(np.floor(np.maximum(np.maximum(y0, y1), y2) - 0.5), height - 1)
    keep = (xmax >= xmin) & (ymax >= ymin) & (area != 0)
    if isinstance(cull_back, np.ndarray):
        keep &= ~cull_back | (area < 0)
    elif cull_back:
        keep &= area < 0
    ids = np.flatnonzero(keep)
    if len(ids) == 0:
        return np.full((height, width), -1, np.int64), np.full((height, width), np.inf)
    xmin, ymin = xmin[ids].astype(np.int64), ymin[ids].astype(np.int64)
    nx = xmax[ids].astype(np.int64) - xmin + 1
    ny = ymax[ids].astype(np.int64) - ymin + 1
    counts = nx * ny
    # edge functions w_k(px, py) = a_k px + b_k py + c_k, normalised to sum to 1
    inv = 1.0 / area[ids]
    xs = (x0[ids], x1[ids], x2[ids])
    ys = (y0[ids], y1[ids], y2[ids])
    coef = np.empty((len(ids), 9))
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        coef[:, k] = (ys[i] - ys[j]) * inv
        coef[:, 3 + k] = (xs[j] - xs[i]) * inv
        coef[:, 6 + k] = (xs[i] * ys[j] - xs[j] * ys[i]) * inv
    zt = zf[tris[ids]]
    zq = (zt - z_lo) * z_scale  # (n, 3) quantised depth at the corners
    tri_bits = ids.astype(np.int64)

    bounds = np.cumsum(counts)
    start = 0
    while start < len(ids):
        # a chunk of triangles whose samples fit in _CHUNK (at least one triangle)
        base = bounds[start - 1] if start else 0
        stop = int(np.searchsorted(bounds, base + _CHUNK, side="right"))
        stop = max(stop, start + 1)
        sl = slice(start, stop)
        c = counts[sl]
        total = int(c.sum())
        owner = np.repeat(np.arange(stop - start), c)
        first = np.cumsum(c) - c
        local = np.arange(total, dtype=np.int64) - first[owner]
        nxo = nx[sl][owner]
        py = local // nxo
        px = local - py * nxo
        px += xmin[sl][owner]
        py += ymin[sl][owner]
        cx = px + 0.5
        cy = py + 0.5
        cf = coef[sl][owner]
        w0 = cf[:, 0] * cx + cf[:, 3] * cy + cf[:, 6]
        w1 = cf[:, 1] * cx + cf[:, 4] * cy + cf[:, 7]
        w2 = 1.0 - w0 - w1
        # a little slack: pixel centres on a shared edge are covered by both triangles
        # (their edge functions round differently), never by neither
        inside = (w0 >= -_SLACK) & (w1 >= -_SLACK) & (w2 >= -_SLACK)
        o = owner[inside]
        zz = zq[sl][o]
        d = zz[:, 0] * w0[inside] + zz[:, 1] * w1[inside] + zz[:, 2] * w2[inside]
        dq = np.clip(d, 0, 2.0**32 - 2).astype(np.int64)
        k = (dq << _IDX_BITS) | tri_bits[sl][o]
        np.minimum.at(key, py[inside] * width + px[inside], k)
        start = stop

    hit = key != np.iinfo(np.int64).max
    tri_id = np.where(hit, key & ((1 << _IDX_BITS) - 1), -1)
    depth = np.where(hit, (key >> _IDX_BITS).astype(np.float64) / (z_scale or 1.0) + z_lo, np.inf)
    return tri_id.reshape(height, width), depth.reshape(height, width)


def barycentric(
    xy: np.ndarray, tris: np.ndarray, tri_id: np.ndarray, px: np.ndarray, py: np.ndarray
) -> np.ndarray:
    """(N, 3) barycentric coordinates of pixel centres (px, py) in triangles tri_id."""
    t = np.asarray(tris)[tri_id]
    p0, p1, p2 = xy[t[:, 0]], xy[t[:, 1]], xy[t[:, 2]]
    cx, cy = px + 0.5, py + 0.5
    area = ((p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1])
            - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1]))
    area = np.where(area == 0, 1.0, area)
    w0 = ((p1[:, 0] - cx) * (p2[:, 1] - cy) - (p2[:, 0] - cx) * (p1[:, 1] - cy)) / area
    w1 = ((p2[:, 0] - cx) * (p0[:, 1] - cy) - (p0[:, 0] - cx) * (p2[:, 1] - cy)) / area
    w = np.stack([w0, w1, 1.0 - w0 - w1], axis=1)
    return np.clip(w, 0.0, 1.0)


def draw_lines(
    image: np.ndarray, depth: np.ndarray, a_xy: np.ndarray, a_z: np.ndarray, b_xy: np.ndarray,
    b_z: np.ndarray, colors: np.ndarray, width_px: int = 2, bias: float = 0.0,
    hidden_alpha: float = 0.0,
) -> np.ndarray:
    """Draw segments a -> b over ``image`` (H, W, 3 float) with a depth test.

    A line pixel is drawn in full where its depth is at most ``depth + bias`` and blended
    with ``hidden_alpha`` where the surface hides it. Returns the mask of drawn pixels.
    """
    h, w = depth.shape
    drawn = np.zeros((h, w), dtype=bool)
    ok = np.isfinite(a_xy).all(axis=1) & np.isfinite(b_xy).all(axis=1)
    ok &= (np.abs(a_xy) < 1e7).all(axis=1) & (np.abs(b_xy) < 1e7).all(axis=1)
    if not ok.all():  # off-screen beyond any use (a camera inside or far away)
        a_xy, a_z, b_xy, b_z, colors = a_xy[ok], a_z[ok], b_xy[ok], b_z[ok], colors[ok]
    if len(a_xy) == 0:
        return drawn
    d = b_xy - a_xy
    n = np.ceil(np.abs(d).max(axis=1)).astype(np.int64) + 1
    n = np.minimum(n, 4 * (w + h))
    owner = np.repeat(np.arange(len(n)), n)
    first = np.cumsum(n) - n
    t = (np.arange(int(n.sum())) - first[owner]) / np.maximum(n[owner] - 1, 1)
    px = a_xy[owner, 0] + d[owner, 0] * t
    py = a_xy[owner, 1] + d[owner, 1] * t
    pz = a_z[owner] + (b_z - a_z)[owner] * t
    width_px = max(1, int(width_px))
    lo = -((width_px - 1) // 2)
    offsets = [(ox, oy) for oy in range(lo, lo + width_px) for ox in range(lo, lo + width_px)]
    shift = 0.5 if width_px % 2 == 0 else 0.0  # even widths straddle the line
    ix0 = np.floor(px - shift).astype(np.int64)
    iy0 = np.floor(py - shift).astype(np.int64)
    for ox, oy in offsets:
        ix, iy = ix0 + ox, iy0 + oy
        ok = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        ix, iy, z, o = ix[ok], iy[ok], pz[ok], owner[ok]
        visible = z <= depth[iy, ix] + bias
        image[iy[visible], ix[visible]] = colors[o[visible]]
        drawn[iy[visible], ix[visible]] = True
        if hidden_alpha > 0:
            hid = ~visible
            hx, hy = ix[hid], iy[hid]
            image[hy, hx] = (1 - hidden_alpha) * image[hy, hx] + hidden_alpha * colors[o[hid]]
    return drawn
