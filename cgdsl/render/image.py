"""Scene -> RGB image: shading with smooth normals, feature edges, overlays, axes hint.

Shading normals: a subdivision surface's limit normals when it has them, otherwise
:func:`cgdsl.render.normals.corner_normals`. Feature edges are found in the image: where
neighbouring pixels' face normals differ by more than 30 degrees, or part meets background.

Must not import cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cgdsl.render.camera import Camera, look_at, named_view
from cgdsl.render.font import draw_text, text_width
from cgdsl.render.normals import corner_normals
from cgdsl.render.raster import barycentric, draw_lines, rasterize_triangles
from cgdsl.render.scene import Scene

__all__ = ["RenderOptions", "render_scene", "contact_sheet", "make_camera"]

BACKGROUND = np.array([0.97, 0.97, 0.975])
EDGE_COLOR = np.array([0.12, 0.13, 0.16])
_COS_FEATURE = math.cos(math.radians(30))


@dataclass(frozen=True)
class RenderOptions:
    """What to draw: ``view`` name or ``camera`` (eye, center, up), image size, layers."""

    width: int = 1024
    height: int = 768
    view: str = "iso"
    camera: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] | None = None
    show: frozenset[str] = frozenset({"creases", "sections", "edges"})
    axes: bool = True
    #: supersampling: draw at this many times the size, then average (anti-aliasing)
    supersample: int = 1


def make_camera(scene: Scene, opts: RenderOptions) -> Camera:
    bounds = scene.bounds()
    if bounds is None:
        bounds = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
    if opts.camera is not None:
        eye, center, up = (np.asarray(x, dtype=np.float64) for x in opts.camera)
        return look_at(eye, center, up, opts.width, opts.height)
    return named_view(opts.view, bounds, opts.width, opts.height)


def _shade(normals: np.ndarray, colors: np.ndarray, cam: Camera,
           points: np.ndarray) -> np.ndarray:
    """Two-sided Lambert + Blinn highlight with two lights fixed to the camera."""
    r = cam.rotation
    if cam.fov is None:
        to_eye = np.broadcast_to(r[2], normals.shape)
    else:
        d = cam.eye - points
        to_eye = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    facing = np.einsum("ij,ij->i", normals, to_eye)
    n = np.where(facing[:, None] < 0, -normals, normals)
    key = r.T @ np.array([-0.45, 0.6, 0.66])
    key /= np.linalg.norm(key)
    fill = r.T @ np.array([0.6, -0.2, 0.77])
    fill /= np.linalg.norm(fill)
    diff = 0.72 * np.clip(n @ key, 0, 1) + 0.28 * np.clip(n @ fill, 0, 1)
    half = key + to_eye
    half /= np.maximum(np.linalg.norm(half, axis=1, keepdims=True), 1e-300)
    spec = 0.22 * np.clip(np.einsum("ij,ij->i", n, half), 0, 1) ** 40
    c = colors * (0.30 + 0.78 * diff[:, None]) + spec[:, None]
    return np.clip(c, 0, 1)


def _nice_length(x: float) -> float:
    if x <= 0 or not math.isfinite(x):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**e <= x:
            return m * 10**e
    return 10**e


def _fmt_len(x: float) -> str:
    return (f"{x:.0f}" if x >= 1 else f"{x:g}") + " mm"


def _axes_hint(img: np.ndarray, cam: Camera) -> None:
    h, w = img.shape[:2]
    size = max(18, min(w, h) // 14)
    ox, oy = 12 + size, h - 12 - size
    cols = ((0.85, 0.1, 0.1), (0.1, 0.6, 0.1), (0.1, 0.25, 0.9))
    depth = np.full((h, w), np.inf)
    for k, name in enumerate("XYZ"):
        e = np.zeros(3)
        e[k] = 1.0
        d = cam.rotation @ e
        end = np.array([[ox + size * d[0], oy - size * d[1]]])
        draw_lines(img, depth, np.array([[ox, oy]], float), np.zeros(1), end, np.zeros(1),
                   np.array([cols[k]]), width_px=2)
        if abs(d[0]) + abs(d[1]) > 0.2:
            draw_text(img, name, int(end[0, 0] + 4 * d[0] - 2), int(end[0, 1] - 4 * d[1] - 3),
                      cols[k])
    if cam.fov is None:
        target = 0.18 * w / cam.scale
        length = _nice_length(target)
        px = length * cam.scale
        x0, y0 = w - 14 - px, h - 16
        bar = np.array([[x0, y0]]), np.array([[x0 + px, y0]])
        draw_lines(img, depth, bar[0], np.zeros(1), bar[1], np.zeros(1),
                   np.array([EDGE_COLOR]), width_px=2)
        for xx in (x0, x0 + px):
            draw_lines(img, depth, np.array([[xx, y0 - 4]]), np.zeros(1),
                       np.array([[xx, y0 + 3]]), np.zeros(1), np.array([EDGE_COLOR]))
        label = _fmt_len(length)
        draw_text(img, label, int(x0 + px / 2 - text_width(label) / 2), int(y0 - 12),
                  tuple(EDGE_COLOR))


def render_scene(scene: Scene, opts: RenderOptions, cam: Camera | None = None) -> np.ndarray:
    """The (H, W, 3) uint8 picture of ``scene``."""
    s = max(1, int(opts.supersample))
    if s == 1:
        img = _draw(scene, opts, cam or make_camera(scene, opts), 1)
    else:
        big = RenderOptions(opts.width * s, opts.height * s, opts.view, opts.camera,
                            opts.show, False, 1)
        full = _draw(scene, big, make_camera(scene, big), s)
        img = full.reshape(opts.height, s, opts.width, s, 3).mean(axis=(1, 3))
        cam = cam or make_camera(scene, opts)
    if opts.axes:
        _axes_hint(img, cam or make_camera(scene, opts))
    return np.round(img * 255).astype(np.uint8)


def _draw(scene: Scene, opts: RenderOptions, cam: Camera, line_scale: int) -> np.ndarray:
    """The (H, W, 3) float picture without the axes hint; lines ``line_scale`` as wide."""
    w, h = opts.width, opts.height
    img = np.empty((h, w, 3))
    img[:] = BACKGROUND
    bounds = scene.bounds()
    diag = float(np.linalg.norm(bounds[1] - bounds[0])) if bounds is not None else 1.0
    depth = np.full((h, w), np.inf)
    tri_id = np.full((h, w), -1, np.int64)
    fn = np.zeros((0, 3))
    if scene.meshes:
        offs = np.cumsum([0] + [len(m.vertices) for m in scene.meshes])
        v = np.concatenate([m.vertices for m in scene.meshes])
        t = np.concatenate([m.triangles + o for m, o in zip(scene.meshes, offs[:-1])])
        tri_layer = np.repeat(np.arange(len(scene.meshes)), [len(m.triangles)
                                                             for m in scene.meshes])
        closed = np.array([m.closed for m in scene.meshes])[tri_layer]
        tri_src = np.arange(len(t))  # index in the concatenation of the layers' triangles
        layer_start = np.cumsum([0] + [len(m.triangles) for m in scene.meshes])
        xy, z = cam.project(v)
        if cam.fov is not None:
            closed = closed & False  # perspective: visibility of back faces is not by sign
            front = z > 0
            t_ok = front[t].all(axis=1)
            t, tri_layer, closed = t[t_ok], tri_layer[t_ok], closed[t_ok]
            tri_src = tri_src[t_ok]
        tri_id, depth = rasterize_triangles(xy, z, t, w, h, cull_back=closed)
        hit = tri_id >= 0
        py, px = np.nonzero(hit)
        ids = tri_id[py, px]
        visible, local = np.unique(ids, return_inverse=True)
        fn, cn = corner_normals(v, t, visible)
        for i, m in enumerate(scene.meshes):  # limit normals where the surface has them
            if m.normals is not None:
                mine = np.flatnonzero(tri_layer[visible] == i)
                own = tri_src[visible[mine]] - layer_start[i]  # index in the layer
                given = m.normals[m.triangles[own]]
                ok = np.linalg.norm(given, axis=2) > 0.5
                cn[mine] = np.where(ok[:, :, None], given, cn[mine])
        bary = barycentric(xy, t, ids, px, py)
        nrm = np.einsum("nk,nkj->nj", bary, cn[local])
        ln = np.linalg.norm(nrm, axis=1, keepdims=True)
        nrm = np.where(ln > 1e-12, nrm / np.where(ln > 1e-12, ln, 1), fn[ids])
        pts = np.einsum("nk,nkj->nj", bary, v[t[ids]])
        colors = np.array([m.color for m in scene.meshes], dtype=np.float64)[tri_layer[ids]]
        alphas = np.array([m.alpha for m in scene.meshes])[tri_layer[ids]]
        shaded = _shade(nrm, colors, cam, pts)
        img[py, px] = alphas[:, None] * shaded + (1 - alphas[:, None]) * img[py, px]
        if "edges" in opts.show and len(t):
            _feature_edges(img, tri_id, fn, tri_layer, line_scale)
    bias = 4e-3 * diag
    order = {"cage": 0, "knots": 1, "sections": 2, "creases": 3, "points": 4}
    for layer in sorted(scene.lines, key=lambda ln: order.get(ln.kind, 9)):
        shown = "sections" if layer.kind == "points" else layer.kind
        if shown not in opts.show and layer.kind != "wire":  # a cage value's own edges
            continue
        a_xy, a_z = cam.project(layer.a)
        b_xy, b_z = cam.project(layer.b)
        width_px = {"cage": 2, "wire": 2, "points": 7}.get(layer.kind, 3) * line_scale
        faint = 0.35 if layer.kind in ("cage", "knots", "wire") else 0.25
        draw_lines(img, depth, a_xy, a_z, b_xy, b_z, layer.colors, width_px=width_px,
                   bias=bias, hidden_alpha=faint)
    return img


def _feature_edges(img: np.ndarray, tri_id: np.ndarray, fn: np.ndarray,
                   tri_layer: np.ndarray, width: int = 1) -> None:
    hit = tri_id >= 0
    safe = np.where(hit, tri_id, 0)
    n = fn[safe]
    n[~hit] = 0
    flat = np.einsum("ijk,ijk->ij", n, n) > 0.5  # zero-area slivers have no normal
    edge = np.zeros(hit.shape, dtype=bool)
    for axis in (0, 1):
        a = [slice(None), slice(None)]
        b = [slice(None), slice(None)]
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        ha, hb = hit[tuple(a)], hit[tuple(b)]
        ta, tb = tri_id[tuple(a)], tri_id[tuple(b)]
        dot = np.einsum("ijk,ijk->ij", n[tuple(a)], n[tuple(b)])
        lay_a = tri_layer[safe[tuple(a)]]
        lay_b = tri_layer[safe[tuple(b)]]
        fa, fb = flat[tuple(a)], flat[tuple(b)]
        e = (ha != hb) | (ha & hb & (ta != tb) & (((np.abs(dot) < _COS_FEATURE) & fa & fb)
                                                  | (lay_a != lay_b)))
        # mark the pixel on the part side (both for part/part edges)
        ea = e & (ha | ~hb)
        eb = e & (hb | ~ha)
        edge[tuple(a)] |= ea & ha
        edge[tuple(b)] |= eb & hb
    for _ in range(width - 1):  # thicker for supersampled pictures
        grown = edge.copy()
        grown[1:] |= edge[:-1]
        grown[:, 1:] |= edge[:, :-1]
        edge = grown
    img[edge] = 0.25 * img[edge] + 0.75 * EDGE_COLOR


def contact_sheet(tiles: list[tuple[str, np.ndarray]], columns: int | None = None) -> np.ndarray:
    """Tiles (label, (h, w, 3) uint8, all the same size) in a grid, labelled."""
    if not tiles:
        raise ValueError("no tiles")
    th, tw = tiles[0][1].shape[:2]
    cols = columns or math.ceil(math.sqrt(len(tiles)))
    rows = math.ceil(len(tiles) / cols)
    sheet = np.empty((rows * th, cols * tw, 3), dtype=np.uint8)
    sheet[:] = np.round(BACKGROUND * 255).astype(np.uint8)
    for i, (label, tile) in enumerate(tiles):
        r, c = divmod(i, cols)
        sheet[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = tile
        f = sheet[r * th:(r + 1) * th, c * tw:(c + 1) * tw].astype(np.float64) / 255
        draw_text(f, label, 8, 8, tuple(EDGE_COLOR), scale=2)
        f[:, -1] = 0.7
        f[-1, :] = 0.7
        sheet[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = np.round(f * 255).astype(np.uint8)
    return sheet
