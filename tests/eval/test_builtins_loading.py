"""The builtin domains load on demand (cgdsl/eval/builtins/__init__.py, index.py).

Each check runs in a fresh interpreter: what a process has imported is the fact under
test, and the test process itself has every domain loaded already.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("scipy", "manifold3d", "trimesh", "OCP", "build123d", "cgdsl.kernel",
         "cgdsl.geometry")


def fresh(code: str) -> dict:
    """Run ``code`` in a new interpreter; it prints one JSON object as its last line."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_index_is_up_to_date() -> None:
    # a builtin added without regenerating the index still works (see below), but loads
    # every domain on first use: the index must name it
    run = subprocess.run([sys.executable, "-m", "cgdsl.eval.builtins", "--check"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stderr


def test_a_plain_script_imports_no_kernel_scipy_or_adapters() -> None:
    got = fresh(
        "import sys, json, cgdsl\n"
        "r = cgdsl.run_source('x = [for (i = [0 : 3]) sin(30 * i)]; echo(len(x));')\n"
        f"print(json.dumps({{'heavy': [m for m in sys.modules if m.split('.')[0] in "
        f"{HEAVY!r} or m.startswith({HEAVY!r})], 'echo': r.echoes[0].text}}))")
    assert got["heavy"] == []
    assert got["echo"] == "4"


def test_domains_load_when_a_script_uses_them() -> None:
    got = fresh(
        "import sys, json, cgdsl\n"
        "r = cgdsl.run_source('s = cube(2); v = s.volume; echo(v);')\n"
        "from cgdsl.eval.builtins import domains_loaded\n"
        "print(json.dumps({'echo': r.echoes[0].text, 'loaded': domains_loaded()}))")
    assert float(got["echo"]) == 8.0  # a 2 mm cube
    assert "geometry" in got["loaded"] and "nonuniform" not in got["loaded"]


def test_member_and_scheme_of_a_domain_not_yet_loaded() -> None:
    # box_cage is a surfaces builtin; .knots is a member the nonuniform domain adds, and
    # nu-catmull-clark a scheme it registers: neither name is looked up by the index
    got = fresh(
        "import json, cgdsl\n"
        "r = cgdsl.run_source('c = box_cage(size = [2, 2, 2], divisions = [1, 1, 1]);"
        " k = c.knots(interval = 1); s = subdivide(k, scheme = \"nu-catmull-clark\","
        " levels = 1); echo(len(s.vertices));')\n"
        "print(json.dumps({'echo': r.echoes[0].text}))")
    assert got["echo"] == "26"  # a cube's 8 + 12 edge + 6 face points after one step


def test_stale_index_still_finds_every_builtin_and_hints() -> None:
    got = fresh(
        "import json, cgdsl\n"
        "from cgdsl.eval.builtins import index\n"
        "index.NAMES.clear()  # as if every builtin were added after the index\n"
        "r = cgdsl.run_source('p = chaikin(polygon([[0, 0], [1, 0], [1, 1]]), levels = 1);"
        " echo(len(p.points));')\n"
        "from cgdsl.errors import CgdslError\n"
        "try:\n"
        "    cgdsl.run_source('q = chaikn(1);')\n"
        "    hint = None\n"
        "except CgdslError as e:\n"
        "    hint = e.hint\n"
        "print(json.dumps({'echo': r.echoes[0].text, 'hint': hint}))")
    assert got["echo"] == "6"  # Chaikin doubles a closed triangle's corners
    assert "chaikin" in got["hint"]


def test_loaded_lists_every_domain() -> None:
    got = fresh(
        "import json\n"
        "import cgdsl.eval.builtins as b\n"
        "from cgdsl.eval.registry import BUILTINS\n"
        "before = 'chaikin' in BUILTINS\n"
        "print(json.dumps({'before': before, 'loaded': b.loaded,"
        " 'after': 'chaikin' in BUILTINS}))")
    assert got["before"] is False and got["after"] is True
    assert got["loaded"][0] == "core" and {"geometry", "curves", "surfaces"} <= set(got["loaded"])
