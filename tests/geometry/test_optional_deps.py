"""A missing optional extra is a located user error naming the extra (cgdsl.geometry.optional_deps).

The extras are made missing for real: each case runs cgdsl in a fresh interpreter whose import
system refuses the module (a meta-path finder raising ModuleNotFoundError, what Python raises
when the package is not installed); cgdsl itself is not patched.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = """\
part = cube(4) - translate([1, 1, -1]) cylinder(r = 1, h = 6);
export(part, "part.stl");
export(part, "part.step");
"""

# Runs `cgdsl ARGS...` with the named top-level modules not importable.
_RUNNER = """\
import sys

BLOCKED = set(sys.argv[1].split(","))


class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


sys.meta_path.insert(0, Blocker())
from cgdsl.cli import main

sys.exit(main(sys.argv[2:]))
"""

STEP_ERROR = 'error: STEP export needs cgdsl[step]: pip install "cgdsl[step]"'


def run_blocked(blocked: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-c", _RUNNER, blocked, *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=300)


@pytest.fixture
def script(tmp_path: Path) -> Path:
    path = tmp_path / "part.cg"
    path.write_text(SCRIPT)
    return path


def test_build_without_ocp_is_a_located_error_naming_the_extra(script: Path, tmp_path: Path):
    out = tmp_path / "out"
    proc = run_blocked("OCP", "build", str(script), "-o", str(out), cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    # the span of the export's file name: line 3, column 14
    assert f"{script}:3:14: {STEP_ERROR}" in proc.stderr
    assert "No module named 'OCP" in proc.stderr  # the hint says what failed
    assert "internal error" not in proc.stderr and "Traceback" not in proc.stderr
    # all or nothing: not even the STL was written
    assert not out.exists() or list(out.iterdir()) == []


def test_check_finds_the_missing_extra_too(script: Path, tmp_path: Path):
    proc = run_blocked("OCP", "check", str(script), cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert f"{script}:3:14: {STEP_ERROR}" in proc.stderr
    assert "ok:" not in proc.stdout


def test_the_core_formats_do_not_need_the_extras(tmp_path: Path):
    path = tmp_path / "core.cg"
    path.write_text('export(cube(2), "c.stl");\n'
                    'export(polygon([[0, 0], [2, 0], [2, 2]]), "s.dxf");\n')
    out = tmp_path / "out"
    proc = run_blocked("OCP,cadquery,build123d", "build", str(path), "-o", str(out),
                       cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["c.stl", "s.dxf"]


def test_subdivide_to_step_without_ocp_names_the_file_and_the_extra(tmp_path: Path):
    cage = tmp_path / "cube.obj"
    cage.write_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
        "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
    )
    out = tmp_path / "cube.step"
    proc = run_blocked("OCP", "subdivide", str(cage), "--scheme", "catmull-clark",
                       "--levels", "1", "-o", str(out), cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert f"{out}: {STEP_ERROR}" in proc.stderr
    assert "internal error" not in proc.stderr and not out.exists()


def test_cadquery_hand_off_without_cadquery_names_the_extra(tmp_path: Path):
    code = (
        "import sys\n"
        "class B:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'cadquery':\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "sys.meta_path.insert(0, B())\n"
        "from cgdsl.errors import CgdslError\n"
        "from cgdsl.geometry.cadquery_adapter import to_cadquery\n"
        "from cgdsl.geometry.primitives import box\n"
        "try:\n"
        "    to_cadquery(box(2))\n"
        "except ImportError as exc:\n"
        "    assert isinstance(exc, CgdslError)\n"
        "    print(exc.message)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == (
        'the CadQuery hand-off needs cgdsl[cadquery]: pip install "cgdsl[cadquery]"'
    )


# Loads everything a cube build needs, then leaves the process 64 MB of address space above
# what it maps now: OCCT's shared libraries (hundreds of MB) cannot be mapped.
_STARVED_RUNNER = """\
import resource, sys
from cgdsl.cli import main

main(["check", "-q", sys.argv[1]])  # warm: the core's modules are loaded and mapped
with open("/proc/self/status") as status:
    size = next(int(line.split()[1]) for line in status if line.startswith("VmSize"))
limit = (size + 64 * 1024) * 1024
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_an_extra_that_cannot_be_loaded_for_lack_of_memory_is_not_called_missing(tmp_path: Path):
    pytest.importorskip("OCP.STEPControl")  # installed: only memory keeps it from loading
    warm = tmp_path / "warm.cg"
    warm.write_text('part = cube(4);\nexport(part, "warm.stl");\n')
    script = tmp_path / "part.cg"
    script.write_text('part = cube(4);\nexport(part, "part.step");\n')
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-c", _STARVED_RUNNER, str(warm), "build", "-q", "-o", str(out),
         str(script)],
        capture_output=True, text=True, cwd=tmp_path, timeout=300,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "part.cg:2:1: error: export(): STEP export: out of memory" in proc.stderr
    assert "pip install" not in proc.stderr
    assert not out.exists() or not any(out.iterdir())
