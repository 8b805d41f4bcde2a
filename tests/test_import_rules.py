"""The import-rule checks of tests/test_style.py catch what they are for, on copies of the
real source tree with one deliberate break each."""

import shutil
from pathlib import Path

import pytest

from tests.import_rules import (
    forbidden_imports,
    import_cycles,
    private_imports,
    private_imports_by,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def tree(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "cgdsl", tmp_path / "cgdsl",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text(encoding="utf-8") + text, encoding="utf-8")


def test_real_tree_is_clean(tree: Path) -> None:
    assert import_cycles(tree) == [] and private_imports(tree) == []


def test_lazy_cycle_is_found(tree: Path) -> None:
    # The old refine -> catmull_clark knot: the machinery importing a scheme inside a function.
    _append(tree / "cgdsl/kernel/subdivision/refine.py",
            "\n\ndef _load_schemes():\n    import cgdsl.kernel.subdivision.catmull_clark  # noqa\n")
    assert import_cycles(tree) == [["cgdsl.kernel.subdivision.catmull_clark",
                                    "cgdsl.kernel.subdivision.refine"]]


def test_cycle_through_three_modules_is_found(tree: Path) -> None:
    _append(tree / "cgdsl/kernel/bspline/splines.py",
            "\nfrom cgdsl.kernel.intersection.surfaces import densify  # noqa\n")
    cycles = import_cycles(tree)
    assert len(cycles) == 1
    assert {"cgdsl.kernel.bspline.splines", "cgdsl.kernel.intersection.surfaces"} <= set(
        cycles[0])


def test_type_checking_import_is_no_cycle(tree: Path) -> None:
    _append(tree / "cgdsl/kernel/subdivision/topology.py",
            "\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
            "    from cgdsl.kernel.subdivision.refine import Tags  # noqa\n")
    assert import_cycles(tree) == []


def test_private_import_is_found(tree: Path) -> None:
    _append(tree / "cgdsl/kernel/intersection/marching.py",
            "\n\ndef _late():\n    from cgdsl.kernel.intersection.surface_surface import "
            "_leaf_segments  # noqa\n")
    found = private_imports(tree)
    assert len(found) == 1 and "_leaf_segments" in found[0]
    assert found[0].startswith("cgdsl.kernel.intersection.marching:")


def test_private_import_by_a_test_is_found(tmp_path: Path) -> None:
    (tmp_path / "tests" / "eval").mkdir(parents=True)
    (tmp_path / "bench").mkdir()
    (tmp_path / "tests" / "eval" / "test_x.py").write_text(
        "from cgdsl.eval.registry import convert, _Hidden\n"
        "from tests.helpers import _local\n"  # the tests' own helpers are not the package
        "def test_y():\n    from cgdsl.geometry import extrude, _inner  # noqa\n")
    (tmp_path / "bench" / "b.py").write_text("from cgdsl.kernel import __version__\n")
    assert private_imports_by(tmp_path, ("tests", "bench", "fuzz")) == [
        "tests/eval/test_x.py:1 imports _Hidden from cgdsl.eval.registry",
        "tests/eval/test_x.py:4 imports _inner from cgdsl.geometry",
    ]


def test_kernel_reaching_into_eval_is_found(tree: Path) -> None:
    _append(tree / "cgdsl/kernel/arrays.py", "\n\ndef _late():\n    import lark  # noqa\n"
            "    from cgdsl.eval import surfaces  # noqa\n")
    found = forbidden_imports(tree, "cgdsl.kernel", ("cgdsl.eval", "lark"))
    assert sorted(f.split(" imports ")[1] for f in found) == ["cgdsl.eval", "lark"]
