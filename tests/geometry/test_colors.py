"""cgdsl.geometry.colors: OpenSCAD's colour forms against independent facts (the CSS
named-colour table as matplotlib ships it, hex arithmetic)."""

from __future__ import annotations

import pytest

from cgdsl.errors import ParameterError
from cgdsl.geometry.colors import CSS_COLORS, color_hex, parse_color


def test_css_table_matches_matplotlib():
    colors = pytest.importorskip("matplotlib.colors")
    theirs = {k: v[1:].lower() for k, v in colors.CSS4_COLORS.items()}
    assert CSS_COLORS == theirs


@pytest.mark.parametrize(
    "spec, alpha, expected",
    [
        ("red", 1.0, (1.0, 0.0, 0.0, 1.0)),
        ("Red", 0.5, (1.0, 0.0, 0.0, 0.5)),
        ("SteelBlue", 1.0, (70 / 255, 130 / 255, 180 / 255, 1.0)),
        ("#ff8000", 1.0, (1.0, 128 / 255, 0.0, 1.0)),
        ("#f80", 0.25, (1.0, 136 / 255, 0.0, 0.25)),
        ("#ff800040", 1.0, (1.0, 128 / 255, 0.0, 64 / 255)),
        ("#f804", 1.0, (1.0, 136 / 255, 0.0, 68 / 255)),
        ((0.0, 0.5, 1.0), 0.3, (0.0, 0.5, 1.0, 0.3)),
        ((0.0, 0.5, 1.0, 0.2), 0.9, (0.0, 0.5, 1.0, 0.2)),  # a 4-vector's alpha wins
        ("transparent", 1.0, (0.0, 0.0, 0.0, 0.0)),
    ],
)
def test_forms(spec, alpha, expected):
    assert parse_color(spec, alpha) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize(
    "spec, alpha, words",
    [
        ("rde", 1.0, "did you mean 'red'"),
        ("#ff80", 1.0, None),  # 4 hex digits are #rgba: valid, checked below
        ("#ff8g00", 1.0, "not a hex colour"),
        ("#12345", 1.0, "not a hex colour"),
        ((1.0, 0.0), 1.0, "3 or 4 components"),
        ((255.0, 0.0, 0.0), 1.0, "divide by 255"),
        ("red", 1.5, "alpha must be in 0..1"),
    ],
)
def test_errors(spec, alpha, words):
    if words is None:
        assert parse_color(spec, alpha) == pytest.approx((1.0, 1.0, 8 / 15, 0.0))
        return
    with pytest.raises(ParameterError, match=words.replace("(", r"\(")):
        parse_color(spec, alpha)


def test_hex_round_trip():
    assert color_hex((1.0, 128 / 255, 0.0, 1.0)) == "#FF8000FF"
