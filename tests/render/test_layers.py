"""The layering of the picture adapters, read from the source (tests/import_rules.py):
the renderer and the viewer never reach into the kernel, OpenGL or the big 3D libraries;
only the two modules that run scripts talk to the evaluator; cgdsl.display (imported by
cgdsl.model) imports no other cgdsl module."""

from __future__ import annotations

from pathlib import Path

from tests.import_rules import forbidden_imports

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("cgdsl.kernel", "lark", "trimesh", "manifold3d", "OCP", "vtk", "OpenGL", "pyrender",
         "matplotlib")


def test_render_and_viewer_import_no_kernel_or_3d_library() -> None:
    for layer in ("cgdsl.render", "cgdsl.viewer"):
        assert forbidden_imports(ROOT, layer, HEAVY) == []


def test_only_the_script_runners_import_the_evaluator() -> None:
    found = forbidden_imports(ROOT, "cgdsl.render", ("cgdsl.eval",))
    users = {f.split(":")[0] for f in found}
    assert users <= {"cgdsl.render.evaluate"}, found
    assert forbidden_imports(ROOT, "cgdsl.viewer", ("cgdsl.eval",)) == []


def test_display_imports_no_other_cgdsl_module() -> None:
    assert forbidden_imports(ROOT, "cgdsl.display", ("cgdsl",)) == []
