"""The notebook orbit view (``_repr_html_``) in a real browser: Debian's chromium driven by
Playwright loads the cell output on its own (no network), the canvas shows the part, and a
drag turns it. Skipped, saying why, where chromium or playwright is missing."""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import numpy as np
import pytest

import cgdsl

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium"
                                        if Path("/usr/bin/chromium").exists() else None)


def _html() -> str:
    r = cgdsl.run_source('c = box_cage(size = [20, 12, 8]);\n'
                         'export(catmull_clark(c, levels = 3), "s.obj");\n')
    return r._repr_html_()


def test_orbit_view_is_self_contained() -> None:
    out = _html()
    assert "<canvas" in out and "<script>" in out
    assert "http://" not in out and "https://" not in out and "import " not in out


def test_big_parts_fall_back_to_pictures(monkeypatch) -> None:
    from cgdsl.render import notebook

    monkeypatch.setattr(notebook, "MAX_HTML_TRIANGLES", 10)
    out = _html()
    assert "<canvas" not in out and out.count("<button") == 4


def test_orbit_view_draws_and_turns_in_chromium(tmp_path: Path) -> None:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright is not installed (pip: requirements)")
    from PIL import Image

    page_file = tmp_path / "cell.html"
    page_file.write_text(f"<!doctype html><html><body>{_html()}</body></html>")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        try:
            page = browser.new_page(viewport={"width": 800, "height": 600})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_file.as_uri())
            page.wait_for_function("Number(document.querySelector('.cgdsl-view')"
                                   ".dataset.frames || 0) > 0", timeout=60_000)

            def shot() -> np.ndarray:
                png = page.locator(".cgdsl-view canvas").screenshot()
                return np.array(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

            before = shot()
            bg = np.array([247, 247, 249])
            part = np.abs(before - bg).sum(axis=2) > 30
            assert part.mean() > 0.05 and part[part.shape[0] // 2, part.shape[1] // 2]
            box = page.locator(".cgdsl-view canvas").bounding_box()
            cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            page.mouse.move(cx, cy)
            page.mouse.down()
            page.mouse.move(cx + 120, cy + 40, steps=5)
            page.mouse.up()
            page.wait_for_timeout(300)
            after = shot()
            assert np.abs(after - before).sum(axis=2).astype(bool).mean() > 0.02
            assert not errors, errors
        finally:
            browser.close()
