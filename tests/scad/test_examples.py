"""OpenSCAD's own 48 example files: translated, built, compared with OpenSCAD's export.

Each example either translates and builds to a part whose volume (2D: area) and bounding
box match OpenSCAD's own export of the original within 1e-3 relative (text: 2%, fonts
differ), or is refused at FILE:LINE:COL naming the construct. The reference
(tests/scad/openscad_reference.json) was made by OpenSCAD 2021.01 itself
(tests/scad/make_reference.py, about 5 minutes); a few examples are also compared with a
live OpenSCAD run here. Known misses are strict xfails with their reason.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from tests.scad.examples import run_example
from tests.scad.measure import EXAMPLES, example_names, openscad_reference

REFERENCE = json.loads(Path(__file__).with_name("openscad_reference.json").read_text())
NAMES = sorted(REFERENCE["examples"])

#: refused, and the construct the refusal must name
REFUSED: dict[str, str] = {}
#: examples that need a library package (the reference was made with it installed)
NEEDS = {"Old/example023": Path("/usr/share/openscad/libraries/MCAD")}
#: neither matched nor refused, and why (strict: a fix makes the test fail until listed)
KNOWN: dict[str, str] = {
}

needs_examples = pytest.mark.skipif(not EXAMPLES.is_dir(),
                                    reason="OpenSCAD's examples are not installed "
                                    "(apt-get install openscad)")


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    work = tmp_path_factory.mktemp("scad_examples")
    return {name: run_example(name, work, REFERENCE["examples"][name]) for name in NAMES}


@needs_examples
def test_reference_covers_every_example() -> None:
    assert NAMES == example_names()
    assert "2021.01" in REFERENCE["openscad"]


def _params() -> list[Any]:
    return [pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=KNOWN[n]))
            if n in KNOWN else n for n in NAMES]


@needs_examples
@pytest.mark.parametrize("name", _params())
def test_example(name: str, results: dict[str, dict[str, Any]]) -> None:
    r = results[name]
    if name in NEEDS and not NEEDS[name].is_dir():
        # without the library the translator refuses it by name (OpenSCAD draws nothing)
        assert r["status"] == "refused" and "use <MCAD/fonts.scad>" in r["message"], r
        pytest.skip(f"{NEEDS[name]} is not installed (apt-get install openscad-mcad): "
                    "compared with OpenSCAD only with it")
    if name in REFUSED:
        assert r["status"] == "refused", r
        # FILE:LINE:COL: and the construct's name
        assert r["message"].split(":")[0].endswith(".scad") and REFUSED[name] in r["message"]
        return
    assert r["status"] == "matched", r


@needs_examples
def test_count(results: dict[str, dict[str, Any]]) -> None:
    counts: dict[str, int] = {}
    for r in results.values():
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    print("OpenSCAD examples:", counts)
    missing = sum(1 for path in NEEDS.values() if not path.is_dir())
    assert counts.get("matched", 0) == len(NAMES) - len(REFUSED) - len(KNOWN) - missing >= 40
    assert counts.get("refused", 0) == len(REFUSED) + missing


LIVE = ["Old/example001", "Basics/CSG-modules", "Old/example024", "Advanced/offset"]


@needs_examples
@pytest.mark.skipif(shutil.which("openscad") is None, reason="openscad is not installed")
@pytest.mark.parametrize("name", LIVE)
def test_live_openscad(name: str, tmp_path: Path) -> None:
    """OpenSCAD run now (not the stored reference) against cgdsl's build of the translation."""
    ref = openscad_reference(EXAMPLES / f"{name}.scad", tmp_path / "ref")
    stored = REFERENCE["examples"][name]
    key = "volume" if ref["dim"] == 3 else "area"
    assert ref[key] == pytest.approx(stored[key], rel=1e-6)
    assert ref["bbox"][0] == pytest.approx(stored["bbox"][0], abs=1e-4)
    assert ref["bbox"][1] == pytest.approx(stored["bbox"][1], abs=1e-4)
    r = run_example(name, tmp_path, ref)
    assert r["status"] == "matched", r
