"""Benchmark: how long ``cgdsl view`` takes from a save of the script to the new model on
the page (headless chromium driven by Playwright), for a small and a larger part.

Prints the delay of five saves each (the file watcher polls every 0.2 s, the page every
0.25 s; the target is under 1 s for small parts). A benchmark, never a test.

Run: .venv/bin/python bench/bench_view.py   (needs /usr/bin/chromium and playwright)
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

SIZES = {"sphere fn 48..96 (2 k..9 k triangles)": 12,
         "sphere fn 400..800 (80 k..320 k triangles)": 100}


def main() -> int:
    chromium = shutil.which("chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("playwright is not installed")
        return 0
    if chromium is None:
        print("chromium is not installed")
        return 0
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=[
            "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        for label, step in SIZES.items():
            script = Path(tmp) / "part.cg"
            script.write_text(f'export(sphere(r = 10, fn = {3 * step}), "p.stl");\n')
            proc = subprocess.Popen([sys.executable, "-m", "cgdsl", "view", str(script),
                                     "--port", "0"], stdout=subprocess.PIPE, text=True)
            try:
                url = proc.stdout.readline().split(" at ")[1].split()[0]
                page = browser.new_page()
                page.goto(url)
                page.wait_for_function("window.cgdslViewer.vertexCount > 0", timeout=120_000)
                delays, loads, builds = [], [], []
                for k in range(5):
                    before = page.evaluate("window.cgdslViewer.vertexCount")
                    script.write_text(f'export(sphere(r = 10, fn = {(3 + k + 1) * step}),'
                                      ' "p.stl");\n')
                    t0 = time.perf_counter()
                    page.wait_for_function(f"window.cgdslViewer.vertexCount !== {before}",
                                           timeout=120_000, polling=10)
                    delays.append(time.perf_counter() - t0)
                    loads.append(page.evaluate("window.cgdslViewer.loadSeconds"))
                    builds.append(json.loads(urllib.request.urlopen(  # noqa: S310 (loopback)
                        url + "api/state", timeout=30).read())["seconds"])
                    time.sleep(0.3)
                page.close()
            finally:
                proc.terminate()
                proc.wait(10)
            print(f"{label:40s} save -> new model: "
                  + " ".join(f"{d:.2f}" for d in delays) + " s; of which the server's build "
                  + " ".join(f"{d:.2f}" for d in builds) + " s, the page's load "
                  + " ".join(f"{d:.2f}" for d in loads) + " s")
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
