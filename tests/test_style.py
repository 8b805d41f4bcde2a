"""House style: the code base is `ruff check` clean (config in pyproject.toml)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_clean() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "cgdsl", "tests", "bench", "fuzz"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_kernel_imports_no_outside_world() -> None:
    """The kernel is pure numerics: no lark, trimesh, manifold3d, OCP or build123d."""
    forbidden = ("lark", "trimesh", "manifold3d", "OCP", "build123d", "cadquery")
    code = (
        "import sys, cgdsl.kernel, pkgutil, importlib\n"
        "for m in pkgutil.iter_modules(cgdsl.kernel.__path__):\n"
        "    importlib.import_module('cgdsl.kernel.' + m.name)\n"
        f"bad = [n for n in {forbidden!r} if n in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""


def test_kernel_does_no_file_io() -> None:
    for path in (ROOT / "cgdsl" / "kernel").glob("*.py"):
        text = path.read_text(encoding="utf-8")
        for word in ("open(", "read_text(", "write_text(", "read_bytes(", "write_bytes("):
            assert word not in text, f"{path.name} uses {word}"
