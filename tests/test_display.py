"""Notebook display and short reprs: what IPython's own display formatter gets from run
results and geometry values, and the Python-side solid queries against analytic values."""

from __future__ import annotations

import base64
import io
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import cgdsl
from cgdsl.display import NOTEBOOK_SIZE

ROOT = Path(__file__).resolve().parents[1]


def test_reprs_are_short() -> None:
    r = cgdsl.run(ROOT / "models" / "crease_by_knots.cg")
    assert len(repr(r)) < 400
    for e in r.exports:
        assert len(repr(e)) < 400, repr(e)[:200]
        assert len(repr(e.value)) < 200
    assert repr(r.exports[0].value).startswith("Solid(")
    assert "16,680 vertices" in repr(r.exports[0].value)  # the knob's own count
    assert len(r.exports[0].value.vertices) == 16_680
    assert len(repr(r.names)) < 2000


def test_solid_queries_match_analytic_values_and_the_script() -> None:
    r = cgdsl.run_source("b = translate([1, 2, 3]) cube([2, 3, 4]);\n"
                         "v = b.volume; a = b.area; bb = b.bounds;\n")
    b = r.names["b"]
    assert b.volume == pytest.approx(24.0)
    assert b.area == pytest.approx(2 * (6 + 8 + 12))
    assert np.allclose(b.bounds, [[1, 2, 3], [3, 5, 7]])
    assert b.volume == pytest.approx(r.names["v"]) and b.area == pytest.approx(r.names["a"])
    assert np.allclose(b.bounds, np.asarray(r.names["bb"], dtype=float))


def _formatted(obj: object) -> dict:
    ipy = pytest.importorskip("IPython.core.interactiveshell")
    shell = ipy.InteractiveShell.instance()
    data, _ = shell.display_formatter.format(obj)
    return data


def _png_size(data: bytes) -> tuple[int, int]:
    return Image.open(io.BytesIO(data)).size


def test_ipython_shows_a_picture_of_a_run_result() -> None:
    r = cgdsl.run_source('export(sphere(r = 5), "s.stl");\necho("hello");\n')
    data = _formatted(r)
    assert _png_size(data["image/png"]) == NOTEBOOK_SIZE
    assert data["text/plain"].startswith("EvalResult(")
    html = data["text/html"]
    pics = re.findall(r'(?:base64,|data-png=")([A-Za-z0-9+/=]+)', html)
    assert len(pics) == 5  # iso shown + one per view button
    for p in pics:
        assert _png_size(base64.b64decode(p)) == NOTEBOOK_SIZE
    assert "hello" in html


@pytest.mark.parametrize("src", [
    'x = cube(3);',
    'x = catmull_clark(box_cage(size = [4, 4, 4]), levels = 2);',
    'x = box_cage(size = [4, 4, 4]);',
    'x = chaikin(polygon([[0, 0], [10, 0], [10, 10], [0, 10]]), levels = 3);',
])
def test_ipython_shows_geometry_values(src: str) -> None:
    value = cgdsl.run_source(src).names["x"]
    data = _formatted(value)
    img = np.array(Image.open(io.BytesIO(data["image/png"])).convert("RGB"))
    assert img.shape[:2] == (NOTEBOOK_SIZE[1], NOTEBOOK_SIZE[0])
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 3  # something is drawn
    assert len(data["text/plain"]) < 200
