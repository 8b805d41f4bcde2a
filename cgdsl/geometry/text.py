"""Text outlines from the bundled DejaVu fonts, laid out as OpenSCAD's ``text()``.

The glyphs are read with fontTools from ``fonts/`` (DejaVu Sans, regular and bold;
licence in ``fonts/LICENSE-DejaVu.txt``). A TrueType contour is a closed piecewise
quadratic curve; each contour becomes a closed polygon whose points lie on it (each
quadratic piece split into ``per_curve`` segments, OpenSCAD's count) and whose ``exact``
is that curve as a clamped quadratic B-spline (double knots at the on-curve points,
lines as quadratics with a middle control point).

Layout as OpenSCAD 2021 with FreeType and HarfBuzz (measured on its STL output): the em
square is ``size / 0.72`` (FreeType at 100 dpi for a size in points); glyphs advance by
their advance width times ``spacing`` plus the font's kerning pair (the legacy ``kern``
table; no other shaping: ligatures and complex scripts are not applied), advances
scaled by 1000/1024 as OpenSCAD's are; ``halign`` moves by the total advance, ``valign``
by the outlines' bounding box (both scaled by 1000/1024; ``baseline`` keeps y = 0).
``direction`` "ltr"/"rtl" (reversed order) and "ttb"/"btt" (one glyph per line,
advancing by the font's line height) are supported.

Adapter layer: may import fontTools and numpy; never lark or cgdsl.eval.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from cgdsl.errors import GeometryError
from cgdsl.kernel import BSplineCurve
from cgdsl.model import Polygon, frozen_array

__all__ = ["FONTS", "FONT_DIR", "text_outlines", "curve_segments"]

FONT_DIR = Path(__file__).with_name("fonts")

#: font names (OpenSCAD's "Family:style=Style" spelling) -> bundled file
FONTS = {
    "dejavu sans": "DejaVuSans.ttf",
    "dejavu sans:style=book": "DejaVuSans.ttf",
    "dejavu sans:style=regular": "DejaVuSans.ttf",
    "dejavu sans:style=bold": "DejaVuSans-Bold.ttf",
    "liberation sans": "DejaVuSans.ttf",  # OpenSCAD's default family, mapped to ours
    "liberation sans:style=regular": "DejaVuSans.ttf",
    "liberation sans:style=bold": "DejaVuSans-Bold.ttf",
    "bitstream vera sans": "DejaVuSans.ttf",  # DejaVu Sans is derived from it
    "bitstream vera sans:style=roman": "DejaVuSans.ttf",
    "bitstream vera sans:style=bold": "DejaVuSans-Bold.ttf",
}

#: OpenSCAD 2021.01 places glyphs with advances (and kerning, and the alignment offsets)
#: scaled by 1000/1024 relative to the outlines (measured on its STL output: "HiO" and
#: "AV" of DejaVu Sans); cgdsl reproduces it so that the same text is the same shape.
_QUIRK = 1000.0 / 1024.0

#: Largest number of characters one text() call lays out.
MAX_CHARACTERS = 10_000


def curve_segments(size: float, fragments: int) -> int:
    """Segments per quadratic piece for OpenSCAD's fragment count of radius ``size``:
    max(2, floor(fragments / 8) + 1) (measured on OpenSCAD 2021.01's STL output)."""
    return max(2, fragments // 8 + 1)


@functools.lru_cache(maxsize=4)
def _font(file: str):  # type: ignore[no-untyped-def]
    import io

    from fontTools.ttLib import TTFont

    # read into memory: a lazily read font keeps its file open for the process's life
    return TTFont(io.BytesIO((FONT_DIR / file).read_bytes()), lazy=True)


def _font_file(font: str | None) -> str:
    """The bundled file for an OpenSCAD font name ("Family:style=Style"): a bundled family
    by name, any other family as DejaVu Sans with a warning (fontconfig substitutes a
    system font for OpenSCAD the same way); "bold" in the style picks the bold file."""
    if font is None or font.strip() == "":
        return "DejaVuSans.ttf"
    key = " ".join(font.lower().split())
    if key in FONTS:
        return FONTS[key]
    family, _, style = key.partition(":")
    bold = "bold" in style
    if family.strip() not in {k.split(":")[0] for k in FONTS}:
        import warnings

        from cgdsl.errors import CgdslWarning

        known = ", ".join(sorted({k.split(":")[0].title() for k in FONTS}))
        warnings.warn(f"font {font!r} is not bundled; using DejaVu Sans{' Bold' if bold else ''}"
                      f" (bundled: {known})", CgdslWarning, stacklevel=3)
    return "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"


def _contour_pieces(coords: np.ndarray, on: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    """The quadratic pieces (p0, control, p1) of one closed TrueType contour; lines get
    their midpoint as control point."""
    n = len(coords)
    if n < 2:
        return []
    # rotate so that the contour starts at an on-curve point
    if not on.any():
        start_pt = (coords[0] + coords[1]) / 2.0
        pts = [start_pt]
        flags = [True]
        seq = list(range(n))
    else:
        first = int(np.flatnonzero(on)[0])
        seq = [(first + k) % n for k in range(n)]
        pts, flags = [], []
    for i in seq:
        if pts and not flags[-1] and not on[i]:
            pts.append((pts[-1] + coords[i]) / 2.0)  # implied on-curve midpoint
            flags.append(True)
        pts.append(coords[i])
        flags.append(bool(on[i]))
    # close back to the start
    if not flags[-1] and not flags[0]:
        pts.append((pts[-1] + pts[0]) / 2.0)
        flags.append(True)
    pts.append(pts[0])
    flags.append(True)
    pieces = []
    k = 0
    while k < len(pts) - 1:
        if flags[k + 1]:
            p0, p1 = pts[k], pts[k + 1]
            if not np.array_equal(p0, p1):
                pieces.append((p0, (p0 + p1) / 2.0, p1))
            k += 1
        else:
            pieces.append((pts[k], pts[k + 1], pts[k + 2]))
            k += 2
    return pieces


def _contour_polygon(pieces: list[tuple[np.ndarray, ...]], per_curve: int) -> Polygon | None:
    lines = []
    for p0, c, p1 in pieces:
        straight = np.allclose(c, (p0 + p1) / 2.0)
        steps = 1 if straight else per_curve
        t = np.arange(1, steps + 1)[:, None] / steps
        lines.append((1 - t) ** 2 * p0 + 2 * t * (1 - t) * c + t ** 2 * p1)
    pts = np.concatenate(lines)
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    pts = pts[keep]
    if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) < 3:
        return None
    pts = np.roll(pts, 1, axis=0)  # start at the contour's first on-curve point
    ctrl = [pieces[0][0]]
    knots = [0.0, 0.0, 0.0]
    for k, (_, c, p1) in enumerate(pieces):
        ctrl += [c, p1]
        knots += [k + 1.0, k + 1.0]
    knots.append(float(len(pieces)))
    exact = BSplineCurve(2, np.array(knots), np.array(ctrl, dtype=np.float64))
    return Polygon(points=frozen_array(pts), closed=True, exact=exact)


def _glyph_contours(font, name: str) -> list[list[tuple[np.ndarray, ...]]]:  # type: ignore[no-untyped-def]
    glyf = font["glyf"]
    glyph = glyf[name]
    coords, ends, flags = glyph.getCoordinates(glyf)
    coords = np.asarray(coords, dtype=np.float64).reshape(-1, 2)
    on = (np.asarray(flags, dtype=np.int64) & 1).astype(bool)
    out = []
    start = 0
    for end in ends:
        piece = _contour_pieces(coords[start:end + 1], on[start:end + 1])
        if piece:
            out.append(piece)
        start = end + 1
    return out


def text_outlines(
    text: str,
    size: float = 10.0,
    font: str | None = None,
    halign: str = "left",
    valign: str = "baseline",
    spacing: float = 1.0,
    direction: str = "ltr",
    fragments: int = 30,
) -> list[Polygon]:
    """The contours of ``text`` (outlines counter-clockwise, holes clockwise: TrueType
    draws outlines clockwise, so every contour is reversed)."""
    if not (math.isfinite(size) and size > 0):
        raise GeometryError(f"text: size must be a finite number > 0, got {size}")
    if not math.isfinite(spacing):
        raise GeometryError(f"text: spacing must be finite, got {spacing}")
    if len(text) > MAX_CHARACTERS:
        raise GeometryError(f"text: {len(text):,} characters exceed the limit of "
                            f"{MAX_CHARACTERS:,}")
    f = _font(_font_file(font))
    upem = float(f["head"].unitsPerEm)
    scale = size / 0.72 / upem
    cmap = f.getBestCmap()
    hmtx = f["hmtx"]
    line = (f["hhea"].ascent - f["hhea"].descent + f["hhea"].lineGap) * scale
    per_curve = curve_segments(size, fragments)
    chars = list(text)
    if direction == "rtl":
        chars = chars[::-1]
    elif direction not in ("ltr", "ttb", "btt"):
        raise GeometryError(f"text: direction must be ltr, rtl, ttb or btt, got {direction!r}")
    kern = _kerning(f)
    polys: list[Polygon] = []
    pen = np.zeros(2)
    total = 0.0
    prev: str | None = None
    for ch in chars:
        name = cmap.get(ord(ch), ".notdef")
        advance = hmtx[name][0] * scale
        if prev is not None and direction in ("ltr", "rtl"):
            pen = pen + [kern.get((prev, name), 0) * scale * _QUIRK, 0.0]
        prev = name
        for pieces in _glyph_contours(f, name):
            moved = [tuple(q * scale + pen for q in piece) for piece in pieces]
            poly = _contour_polygon(moved, per_curve)
            if poly is not None:
                polys.append(poly)
        if direction in ("ttb", "btt"):
            pen = pen + [0.0, -line * spacing if direction == "ttb" else line * spacing]
        else:
            pen = pen + [advance * spacing * _QUIRK, 0.0]
    if not polys:
        return []
    total = float(pen[0])
    allp = np.concatenate([p.points for p in polys])
    dx = {"left": 0.0, "center": -total / 2.0, "right": -total}.get(halign)
    if dx is None:
        raise GeometryError(f"text: halign must be left, center or right, got {halign!r}")
    ymin, ymax = float(allp[:, 1].min()), float(allp[:, 1].max())
    dy = {"baseline": 0.0, "top": -ymax * _QUIRK, "center": -(ymin + ymax) / 2.0 * _QUIRK,
          "bottom": -ymin * _QUIRK}.get(valign)
    if dy is None:
        raise GeometryError(
            f"text: valign must be baseline, top, center or bottom, got {valign!r}")
    from cgdsl.geometry.transforms import translate

    return [translate(np.array([dx, dy]), _reversed(p)) for p in polys]


def _kerning(font) -> dict[tuple[str, str], int]:  # type: ignore[no-untyped-def]
    """The font's legacy `kern` pairs (DejaVu has them), or none."""
    if "kern" not in font:
        return {}
    out: dict[tuple[str, str], int] = {}
    for table in font["kern"].kernTables:
        out.update(getattr(table, "kernTable", {}))
    return out


def _reversed(p: Polygon) -> Polygon:
    pts = np.asarray(p.points)[::-1].copy()
    exact = p.exact
    if exact is not None:
        k = np.asarray(exact.knots)
        exact = BSplineCurve(exact.degree, (k[-1] + k[0]) - k[::-1],
                             np.asarray(exact.points)[::-1].copy())
    return Polygon(points=frozen_array(pts), closed=True, exact=exact)
