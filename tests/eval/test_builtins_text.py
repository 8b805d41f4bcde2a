"""text(): against OpenSCAD 2021.01 rendering the same text in the same font (DejaVu Sans
is installed system-wide, and bundled here), and the exact outlines against fontTools'
own area of the glyphs (AreaPen integrates the quadratic curves exactly)."""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.errors import CgdslError
from cgdsl.eval.evaluator import evaluate_source
from tests.openscad_ref import cg_names, cg_run, mesh_volume, openscad_stl, requires_openscad

TEXTS = [
    ('"H"', ""),
    ('"HiO"', ', halign = "center", valign = "center", spacing = 1.2'),
    ('"AV"', ""),  # a kerning pair
    ('"Og 42"', ', size = 7, halign = "right", valign = "top"'),
    ('"Box"', ', size = 12, valign = "bottom", $fn = 32'),
    ('"ab"', ', font = "DejaVu Sans:style=Bold"'),
]


@requires_openscad
@pytest.mark.parametrize("text, args", TEXTS, ids=[t[0].strip('"') for t in TEXTS])
def test_text_matches_openscad(tmp_path, text: str, args: str) -> None:
    font = "" if "font" in args else ', font = "DejaVu Sans"'
    scad_args = args + font
    part = cg_names(f"part = linear_extrude(2) text({text}{args});\n", tmp_path)["part"]
    ref_volume, ref_bounds = openscad_stl(
        f"linear_extrude(2) text({text}{scad_args});", tmp_path)
    v = np.asarray(part.vertices)
    volume = mesh_volume(v[np.asarray(part.triangles)])
    assert volume == pytest.approx(ref_volume, rel=1e-3)
    np.testing.assert_allclose([v.min(axis=0), v.max(axis=0)], ref_bounds, atol=2e-3)


def test_exact_outlines_have_the_glyph_area() -> None:
    from fontTools.pens.areaPen import AreaPen
    from fontTools.ttLib import TTFont

    from cgdsl.geometry.text import FONT_DIR
    from cgdsl.kernel import BSplineCurve

    font = TTFont(str(FONT_DIR / "DejaVuSans.ttf"))
    glyphs = font.getGlyphSet()
    pen = AreaPen(glyphs)
    glyphs["g"].draw(pen)
    scale = 10 / 0.72 / font["head"].unitsPerEm
    expected = -pen.value * scale * scale  # TrueType outlines run clockwise
    profile = evaluate_source('p = text("g", size = 10, $fn = 64);\n').names["p"]
    polys = profile if isinstance(profile, tuple) else (profile,)
    exact_area = 0.0
    for poly in polys:
        curve = poly.exact
        assert isinstance(curve, BSplineCurve) and curve.degree == 2
        # the polygon's points lie on the exact curve: OpenSCAD's 9 segments per piece
        # for $fn = 64 (64 // 8 + 1) are among 72 samples per unit knot span
        from scipy.spatial import cKDTree

        lo, hi = curve.domain
        pts = curve.evaluate(np.linspace(lo, hi, int(round(hi - lo)) * 72 + 1))
        d, _ = cKDTree(pts).query(np.asarray(poly.points))
        assert d.max() < 1e-9
        x, y = pts.T
        exact_area += 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))
    assert exact_area == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("src, message", [
    ('x = text("a", halign = "middle");', "halign must be"),
    ('x = text("a", size = 0);', "size must be"),
])
def test_text_errors(src: str, message: str) -> None:
    with pytest.raises(CgdslError, match=message):
        evaluate_source(src + "\n")


@requires_openscad
def test_unknown_font_falls_back_to_dejavu_with_a_warning(tmp_path) -> None:
    # OpenSCAD gets a substitute from fontconfig (DejaVu Sans on this system): the same
    src = 'linear_extrude(1) text("Fg", font = "Bank Gothic")'
    result = cg_run(f"part = {src};\n", tmp_path)
    assert any("not bundled; using DejaVu Sans" in w.message for w in result.warnings)
    ref_volume, _ = openscad_stl(src + ";", tmp_path)
    part = result.names["part"]
    v = np.asarray(part.vertices)
    assert mesh_volume(v[np.asarray(part.triangles)]) == pytest.approx(ref_volume, rel=1e-3)


def test_text_is_deterministic_and_empty_text_is_empty() -> None:
    n = evaluate_source('a = text("cgdsl");\nb = text("cgdsl");\nc = text("");\n'
                        'd = text(" ");\n').names
    for p, q in zip(n["a"], n["b"]):
        np.testing.assert_array_equal(p.points, q.points)
    assert n["c"] == () and n["d"] == ()
