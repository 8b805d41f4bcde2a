"""Pictures checked against independent facts: the silhouette against PIL's own polygon
fill of the projected triangles, overlay colours where the cage and creases project, PNG
bytes read back by Pillow, and the same bytes from processes with other hash seeds."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageDraw

import cgdsl
from cgdsl.render import RenderOptions, parse_show, render_image, render_png
from cgdsl.render.image import BACKGROUND
from cgdsl.render.scene import CAGE_COLOR, crease_color

ROOT = Path(__file__).resolve().parents[2]
W, H = 320, 240
MARGIN = 0.08  # the documented fit: the box's projection fills the image up to 8 %


def _values(src: str) -> list:
    r = cgdsl.run_source(src)
    return [e.value for e in r.exports]


def _basis(view: str) -> np.ndarray:
    """Screen right / up / towards-eye rows, written out per view (not the renderer's)."""
    if view == "front":  # looking along +Y, Z up
        return np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    if view == "top":  # looking down -Z, Y up
        return np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    if view == "iso":  # from (1, -1, 0.8), Z up
        back = np.array([1.0, -1.0, 0.8]) / np.linalg.norm([1.0, -1.0, 0.8])
        right = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
        return np.stack([right, np.cross(back, right), back])
    raise AssertionError(view)


def _expected_mask(v: np.ndarray, t: np.ndarray, view: str) -> np.ndarray:
    r = _basis(view)
    lo, hi = v.min(axis=0), v.max(axis=0)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    q = corners @ r.T
    ext = q.max(axis=0) - q.min(axis=0)
    mid = (q.max(axis=0) + q.min(axis=0)) / 2
    s = min(W * (1 - 2 * MARGIN) / ext[0], H * (1 - 2 * MARGIN) / ext[1])
    p = v @ r.T
    sx = W / 2 + (p[:, 0] - mid[0]) * s
    sy = H / 2 - (p[:, 1] - mid[1]) * s
    img = Image.new("1", (W, H), 0)
    draw = ImageDraw.Draw(img)
    for a, b, c in t:
        draw.polygon([(sx[a], sy[a]), (sx[b], sy[b]), (sx[c], sy[c])], fill=1)
    return np.array(img, dtype=bool)


def _part_mask(img: np.ndarray) -> np.ndarray:
    bg = np.round(BACKGROUND * 255).astype(np.uint8)
    return (np.abs(img.astype(int) - bg).sum(axis=2) > 3)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


@pytest.mark.parametrize("view", ["front", "top", "iso"])
@pytest.mark.parametrize("src", [
    'export(torus(R = 10, r = 3, fn = 40, fn_minor = 16), "t.stl");',
    'export(cube([20, 10, 6]) - translate([5, -1, 2]) cube([6, 12, 10]), "c.stl");',
    'export(catmull_clark(box_cage(size = [20, 12, 8], divisions = [2, 1, 1]), levels = 3),'
    ' "s.obj");',
])
def test_silhouette_matches_an_independent_projection(src: str, view: str) -> None:
    values = _values(src)
    from cgdsl.render.scene import build_scene

    scene = build_scene(values, frozenset())
    v = np.concatenate([m.vertices for m in scene.meshes])
    t = np.concatenate([m.triangles for m in scene.meshes])
    img = render_image(values, RenderOptions(W, H, view, None, frozenset({"edges"}),
                                             axes=False))
    iou = _iou(_part_mask(img), _expected_mask(v, t, view))
    assert iou >= 0.95, iou


def test_silhouette_with_a_hole_keeps_the_hole() -> None:
    # seen from the top, the torus's hole is background in the picture as in the projection
    values = _values('export(torus(R = 10, r = 3, fn = 40, fn_minor = 16), "t.stl");')
    img = render_image(values, RenderOptions(W, H, "top", None, frozenset(), axes=False))
    assert not _part_mask(img)[H // 2, W // 2]
    assert _part_mask(img)[H // 2, W // 2 + int(0.42 * min(W, H) * 10 / 13)]


def _near(mask: np.ndarray, points: np.ndarray, radius: int) -> np.ndarray:
    """For each (x, y) point, whether ``mask`` has a pixel within ``radius``."""
    out = []
    for x, y in points:
        x0, y0 = int(round(x)), int(round(y))
        win = mask[max(0, y0 - radius):y0 + radius + 1, max(0, x0 - radius):x0 + radius + 1]
        out.append(bool(win.any()))
    return np.array(out)


CREASED = """
c = box_cage(size = [20, 20, 10]);
top = select_edges(c, (p, q) -> p[2] > 0 && q[2] > 0);
export(catmull_clark(c.crease(edges = top), levels = 3), "s.obj");
"""


def test_crease_and_cage_colours_lie_where_the_geometry_projects() -> None:
    values = _values(CREASED)
    surf = values[0]
    img = render_image(values, RenderOptions(W, H, "top", None, parse_show("creases"),
                                             axes=False)).astype(int)
    with_cage = render_image(values, RenderOptions(W, H, "top", None,
                                                   parse_show("cage,creases"),
                                                   axes=False)).astype(int)
    # the top view projects (x, y) -> pixels by the documented fit of the drawn box
    v = np.asarray(surf.mesh.vertices)
    cage_v = np.asarray(surf.cage.vertices)

    def projector(pts: np.ndarray):
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        s = min(W * (1 - 2 * MARGIN) / (hi[0] - lo[0]), H * (1 - 2 * MARGIN) / (hi[1] - lo[1]))
        mid = (lo + hi) / 2
        return lambda p: np.stack([W / 2 + (p[:, 0] - mid[0]) * s,
                                   H / 2 - (p[:, 1] - mid[1]) * s], 1)

    px = projector(v)

    def colour_mask(rgb: tuple[float, float, float], tol: int = 12) -> np.ndarray:
        c = np.round(np.asarray(rgb) * 255).astype(int)
        return np.abs(img - c).sum(axis=2) <= tol

    # creases: the refined mesh's crease edges (the top loop), infinitely sharp colour
    crease_rgb = tuple(crease_color(np.array([np.inf]))[0])
    cm = colour_mask(crease_rgb)
    e = np.asarray(surf.mesh.crease_edges)
    assert len(e) > 0
    mids = px((v[e[:, 0]] + v[e[:, 1]]) / 2)
    assert _near(cm, mids, 2).mean() > 0.9
    # and the crease colour is nowhere far from a crease
    ys, xs = np.nonzero(cm)
    all_pts = px(np.concatenate([v[e[:, 0]] + (v[e[:, 1]] - v[e[:, 0]]) * f
                                 for f in np.linspace(0, 1, 9)]))
    d = np.min(np.hypot(xs[:, None] - all_pts[None, :, 0], ys[:, None] - all_pts[None, :, 1]),
               axis=1)
    assert d.max() < 4
    # cage: drawn where its edges project, in the cage colour (the top edges are in front)
    img = with_cage
    px = projector(np.concatenate([v, cage_v]))
    cm = colour_mask(crease_rgb)
    cg = colour_mask(CAGE_COLOR)
    ce = np.asarray(surf.cage.topology.edges)
    on_top = (cage_v[ce[:, 0], 2] > 0) & (cage_v[ce[:, 1], 2] > 0)
    cmid = px((cage_v[ce[on_top, 0]] + cage_v[ce[on_top, 1]]) / 2)
    assert _near(cg | cm, cmid, 2).all()


def test_png_reads_back_with_pillow() -> None:
    values = _values('export(sphere(r = 5), "s.stl");')
    opts = RenderOptions(200, 120, "iso")
    data = render_png(values, opts)
    back = np.array(Image.open(io.BytesIO(data)).convert("RGB"))
    assert back.shape == (120, 200, 3)
    assert (back == render_image(values, opts)).all()


def test_contact_sheet_has_a_tile_per_view() -> None:
    values = _values('export(cube(10), "c.stl");')
    data = render_png(values, RenderOptions(100, 80), ["iso", "front", "top"])
    img = np.array(Image.open(io.BytesIO(data)).convert("RGB"))
    assert img.shape == (160, 200, 3)  # 2 x 2 grid, one tile empty
    assert _part_mask(img[:80, :100]).any() and _part_mask(img[80:, :100]).any()
    assert not _part_mask(img[82:158, 102:198]).any()


_SCRIPT = """
import sys
from cgdsl.render import RenderOptions, render_png, parse_show
import cgdsl
r = cgdsl.run(sys.argv[1])
sys.stdout.buffer.write(render_png([e.value for e in r.exports],
                        RenderOptions(240, 180, "iso", None, parse_show("all"))))
"""


def test_same_bytes_in_other_processes() -> None:
    model = ROOT / "models" / "crease_by_knots.cg"
    outs = []
    for seed in ("0", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": seed, "PYTHONPATH": str(ROOT)}
        proc = subprocess.run([sys.executable, "-c", _SCRIPT, str(model)], env=env,
                              capture_output=True, check=True, timeout=300)
        outs.append(proc.stdout)
    assert outs[0][:8] == b"\x89PNG\r\n\x1a\n"
    assert outs[0] == outs[1]


def test_crease_colour_follows_the_sharpness() -> None:
    src = ("c = box_cage(size = [20, 20, 10]);\n"
           "top = select_edges(c, (p, q) -> p[2] > 0 && q[2] > 0);\n"
           "export(catmull_clark(c.crease(edges = top, sharpness = {s}), levels = 2),"
           " \"s.obj\");\n")
    found = {}
    for s in (3, 8):
        values = _values(src.format(s=s))
        img = render_image(values, RenderOptions(W, H, "top", None, parse_show("creases"),
                                                 axes=False)).astype(int)
        for other in (3, 8):
            c = np.round(crease_color(np.array([float(other)]))[0] * 255).astype(int)
            found[(s, other)] = int((np.abs(img - c).sum(axis=2) <= 6).sum())
    # each picture holds its own sharpness's colour along the crease, not the other's
    assert found[(3, 3)] > 50 and found[(8, 8)] > 50
    assert found[(3, 8)] == 0 and found[(8, 3)] == 0


def test_supersampled_silhouette_still_matches() -> None:
    values = _values('export(torus(R = 10, r = 3, fn = 40, fn_minor = 16), "t.stl");')
    from cgdsl.render.scene import build_scene

    (m,) = build_scene(values, frozenset()).meshes
    img = render_image(values, RenderOptions(W, H, "iso", None, frozenset(), axes=False,
                                             supersample=3))
    assert img.shape == (H, W, 3)
    assert _iou(_part_mask(img), _expected_mask(m.vertices, m.triangles, "iso")) >= 0.95
