"""``cgdsl view`` end to end in a real browser: Playwright drives Debian's chromium
(headless, software WebGL) against the command run as a subprocess.

Checks: the page loads and the canvas draws non-background pixels (a screenshot), saving
the script changes the model (the vertex count the page reports equals the GLB's), a
syntax error shows its FILE:LINE:COL and keeps the model, a parameter edit in the form
rebuilds. Skipped (saying why) only where chromium or playwright is missing.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import struct
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium"
                                        if Path("/usr/bin/chromium").exists() else None)


def _glb_vertex_count(data: bytes) -> int:
    (n,) = struct.unpack("<I", data[12:16])
    doc = json.loads(data[20:20 + n])
    count = 0
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            if prim.get("mode", 4) == 4:
                count += doc["accessors"][prim["attributes"]["POSITION"]]["count"]
    return count


@pytest.fixture()
def served(tmp_path: Path):
    script = tmp_path / "part.cg"
    script.write_text('param n = 3;\necho("n is", n);\n'
                      'export(sphere(r = 10, fn = 12 * n), "p.stl");\n')
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "cgdsl", "view", str(script), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert " at http://127.0.0.1:" in line, line + proc.stderr.read()
        url = line.split(" at ")[1].split()[0]
        yield url, script
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


def _save(path: Path, text: str) -> None:
    old = path.stat().st_mtime_ns
    path.write_text(text)
    if path.stat().st_mtime_ns == old:
        os.utime(path, ns=(old + 10_000_000, old + 10_000_000))


def test_page_in_chromium(served) -> None:
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does)")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright is not installed (pip: requirements)")
    from PIL import Image

    url, script = served
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        try:
            page = browser.new_page(viewport={"width": 900, "height": 600})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(url)
            page.wait_for_function("window.cgdslViewer && window.cgdslViewer.vertexCount > 0",
                                   timeout=60_000)
            # the canvas shows the part: pixels other than the background colour
            time.sleep(0.3)
            shot = np.array(Image.open(io.BytesIO(page.locator("#view").screenshot()))
                            .convert("RGB")).astype(int)
            bg = np.array([0xF6, 0xF6, 0xF8])
            part = np.abs(shot - bg).sum(axis=2) > 30
            assert part.mean() > 0.05, part.mean()
            assert part[shot.shape[0] // 2, shot.shape[1] // 2]
            # the page's vertex count is that of the served GLB
            glb = urllib.request.urlopen(url + "api/model.glb", timeout=30).read()  # noqa: S310
            first = page.evaluate("window.cgdslViewer.vertexCount")
            assert first == _glb_vertex_count(glb)
            assert "n is 3" in page.locator("#echo").inner_text()

            # saving the script changes the model and keeps the camera (moved here first)
            cam0 = page.evaluate("window.cgdslViewer.camera()")
            page.mouse.move(600, 300)
            page.mouse.down()
            page.mouse.move(660, 330)
            page.mouse.up()
            cam = page.evaluate("window.cgdslViewer.camera()")
            assert cam != pytest.approx(cam0)  # the drag orbited
            _save(script, script.read_text().replace("fn = 12 * n", "fn = 20 * n"))
            page.wait_for_function(f"window.cgdslViewer.vertexCount !== {first}",
                                   timeout=60_000)
            second = page.evaluate("window.cgdslViewer.vertexCount")
            glb2 = urllib.request.urlopen(url + "api/model.glb", timeout=30).read()  # noqa: S310
            assert second == _glb_vertex_count(glb2) and second > first
            assert page.evaluate("window.cgdslViewer.camera()") == pytest.approx(cam)

            # a syntax error shows its location and keeps the model
            good = script.read_text()
            _save(script, "param n = 3;\nx = ;\n")
            page.wait_for_function("window.cgdslViewer.error !== null", timeout=60_000)
            shown = page.locator("#error").inner_text()
            assert f"{script}:2:" in shown and "error" in shown
            assert page.evaluate("window.cgdslViewer.vertexCount") == second

            # fixing it and editing a parameter in the form rebuilds
            _save(script, good)
            page.wait_for_function("window.cgdslViewer.error === null", timeout=60_000)
            page.fill("#params input[name=n]", "5")
            page.press("#params input[name=n]", "Enter")
            page.locator("#params input[name=n]").blur()
            page.wait_for_function(f"window.cgdslViewer.vertexCount !== {second}",
                                   timeout=60_000)
            assert "n is 5" in page.locator("#echo").inner_text()

            # a warning shows with its location
            _save(script, "1 + 2;\n" + good)
            page.wait_for_function("document.querySelector('#warnings').innerText"
                                   ".includes('warning')", timeout=60_000)
            assert f"{script}:1:1: warning" in page.locator("#warnings").inner_text()
            assert not errors, errors
        finally:
            browser.close()


def test_usage_errors_exit_2(tmp_path: Path, capsys) -> None:
    import socket

    from cgdsl.cli import main

    assert main(["view", str(tmp_path / "missing.cg")]) == 2
    assert "no such file" in capsys.readouterr().err
    script = tmp_path / "p.cg"
    script.write_text('export(cube(1), "c.stl");\n')
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["view", str(script), "--port", str(port)]) == 2
    assert f"cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err
    assert main(["view", str(script), "--port", "70000"]) == 2
