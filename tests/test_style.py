"""House style: ruff clean, one-way imports without cycles or private names, a pure kernel."""

import subprocess
import sys
from pathlib import Path

from tests.import_rules import (
    forbidden_imports,
    import_cycles,
    private_imports,
    private_imports_by,
)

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
        "for m in pkgutil.walk_packages(cgdsl.kernel.__path__, 'cgdsl.kernel.'):\n"
        "    importlib.import_module(m.name)\n"
        f"bad = [n for n in {forbidden!r} if n in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""


def test_kernel_does_no_file_io() -> None:
    for path in (ROOT / "cgdsl" / "kernel").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        for word in ("open(", "read_text(", "write_text(", "read_bytes(", "write_bytes("):
            assert word not in text, f"{path.name} uses {word}"


def test_no_import_cycles() -> None:
    """No cycle among cgdsl modules, lazy (function-level) imports included."""
    assert import_cycles(ROOT) == []


def test_no_private_names_across_modules() -> None:
    """What modules share is public and documented where it is defined."""
    assert private_imports(ROOT) == []


def test_tests_benchmarks_and_fuzzers_take_no_private_names() -> None:
    """Tests, benchmarks and fuzzers use what cgdsl makes public (no ``import _x``)."""
    assert private_imports_by(ROOT) == []


def test_kernel_imports_no_other_layer() -> None:
    """grammar -> eval -> kernel, one way: the kernel knows no eval, geometry, grammar or CLI,
    and no lark/trimesh/manifold3d/OCP (read from the source, lazy imports included)."""
    forbidden = ("cgdsl.eval", "cgdsl.geometry", "cgdsl.grammar", "cgdsl.cli", "cgdsl.model",
                 "lark", "trimesh", "manifold3d", "OCP", "build123d", "cadquery")
    assert forbidden_imports(ROOT, "cgdsl.kernel", forbidden) == []


def test_kernel_files_fit_one_sitting() -> None:
    """Kernel modules stay under about 1,000 lines (split by responsibility)."""
    long = {str(p.relative_to(ROOT)): n for p in (ROOT / "cgdsl" / "kernel").rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 1000}
    assert long == {}


def test_kernel_packages_state_their_role() -> None:
    """Each kernel package's __init__ says what lives there and what it must not import."""
    for init in (ROOT / "cgdsl" / "kernel").rglob("__init__.py"):
        doc = init.read_text(encoding="utf-8")
        assert doc.startswith('"""') and "import" in doc.split('"""')[1], init
