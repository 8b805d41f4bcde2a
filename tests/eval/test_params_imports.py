"""`param` overrides (type-checked against the default) and namespaced, confined imports."""

from __future__ import annotations

from pathlib import Path

import pytest

from cgdsl.errors import EvalError, ImportFailed
from cgdsl.eval.evaluator import ParamError, evaluate_file, evaluate_source

SCRIPT = """
param width = 60;
param label = "box";
param holes = true;
param size = [10, 20];
param note = undef;
area = width * size[0];
"""


def test_defaults_are_used_without_overrides() -> None:
    result = evaluate_source(SCRIPT)
    assert result.params == {"width": 60.0, "label": "box", "holes": True,
                             "size": (10.0, 20.0), "note": None}


def test_overrides_from_text_are_parsed_as_expressions() -> None:
    result = evaluate_source(SCRIPT, params={"width": "2 * 31", "label": "lid",
                                             "holes": "false", "size": "[1, 2]",
                                             "note": "[1, 2, 3]"})
    assert result.params["width"] == 62.0
    assert result.params["label"] == "lid"  # a string parameter takes the text as is
    assert result.params["holes"] is False and result.params["size"] == (1.0, 2.0)
    assert result.params["note"] == (1.0, 2.0, 3.0)  # undef default: any type
    assert result.names["area"] == 62.0


def test_overrides_from_python_values() -> None:
    result = evaluate_source(SCRIPT, params={"width": 5, "size": [3, 4]})
    assert result.params["width"] == 5.0 and result.names["area"] == 15.0


@pytest.mark.parametrize(
    "name, raw, message",
    [
        ("width", '"wide"', "-D width: expected number like the default 60, got string \"wide\""),
        ("width", "true", "-D width: expected number like the default 60, got bool true"),
        ("holes", "1", "-D holes: expected bool like the default true, got number 1"),
        ("size", "[1, 2, 3]", "-D size: expected a list of 2 like the default [10, 20], "
                              "got 3 items"),
        ("size", "5", "-D size: expected list like the default [10, 20], got number 5"),
    ],
)
def test_override_type_checked_against_default(name: str, raw: str, message: str) -> None:
    with pytest.raises(ParamError) as info:
        evaluate_source(SCRIPT, "p.cg", params={name: raw})
    assert info.value.message == message
    assert info.value.span.file == "p.cg"  # points at the param declaration


def test_override_syntax_error_and_unknown_name() -> None:
    with pytest.raises(ParamError, match=r"-D width=\(1: unexpected end of file"):
        evaluate_source(SCRIPT, params={"width": "(1"})
    with pytest.raises(ParamError) as info:
        evaluate_source(SCRIPT, params={"widht": "3"})
    assert info.value.message == "-D widht: the script has no parameter `widht`"
    assert info.value.hint == "did you mean `width`?"


def test_override_that_fails_to_evaluate_is_a_param_error() -> None:
    with pytest.raises(ParamError) as info:
        evaluate_source(SCRIPT, params={"width": "abc"})
    assert info.value.message == "-D width=abc: unknown name `abc`"
    with pytest.raises(ParamError, match="division by zero"):
        evaluate_source(SCRIPT, params={"width": "1/0"})


def test_param_cannot_be_redefined() -> None:
    with pytest.raises(EvalError, match="already defined"):
        evaluate_source("param w = 1;\nw = 2;")


@pytest.fixture
def project(tmp_path: Path) -> Path:
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "shapes.cg").write_text(
        'import "consts.cg" as c;\n'
        "param size = 5;\n"
        "function double(x) = 2 * x;\n"
        "side = c.unit * size;\n"
        'echo("shapes loaded");\n'
        'export([1], "from_lib.json");\n'
    )
    (tmp_path / "lib" / "consts.cg").write_text("unit = 3;\n")
    (tmp_path / "main.cg").write_text(
        'import "lib/shapes.cg" as shapes;\n'
        'import "lib/shapes.cg" as again;\n'
        "param size = 1;\n"
        "a = shapes.double(size);\n"
        "b = shapes.side;\n"
        'export([a, b], "main.json");\n'
    )
    return tmp_path


def test_import_is_namespaced_and_cached(project: Path) -> None:
    result = evaluate_file(project / "main.cg", params={"size": "4"})
    # -D applies to the main script only; the library keeps its own default
    assert result.names["a"] == 8.0 and result.names["b"] == 15.0
    assert "double" not in result.names and "side" not in result.names
    # imported files run once even when imported twice; their exports are not recorded
    assert [e.text for e in result.echoes] == ["shapes loaded"]
    assert [e.name for e in result.exports] == ["main.json"]


def test_import_errors(project: Path) -> None:
    (project / "main2.cg").write_text('import "lib/shapes.cg" as s;\nx = s.doubel(1);\n')
    with pytest.raises(EvalError) as info:
        evaluate_file(project / "main2.cg")
    assert info.value.message == "`s` has no name `doubel`"
    assert info.value.hint == "did you mean `double`?"

    (project / "cyc_a.cg").write_text('import "cyc_b.cg" as b;\n')
    (project / "cyc_b.cg").write_text('import "cyc_a.cg" as a;\n')
    with pytest.raises(ImportFailed, match="import cycle"):
        evaluate_file(project / "cyc_a.cg")


def test_syntax_error_in_imported_file_points_into_it(project: Path) -> None:
    from cgdsl.errors import SyntaxError_

    (project / "bad.cg").write_text('import "lib/broken.cg" as b;\n')
    (project / "lib" / "broken.cg").write_text("x = ;\n")
    with pytest.raises(SyntaxError_) as info:
        evaluate_file(project / "bad.cg")
    assert info.value.span.file.endswith("broken.cg") and info.value.span.line == 1


def test_import_confined_to_the_script_tree(project: Path, tmp_path: Path) -> None:
    outside = tmp_path.parent / "outside_lib.cg"
    outside.write_text("x = 1;\n")
    try:
        (project / "escape.cg").write_text('import "../outside_lib.cg" as o;\n')
        with pytest.raises(ImportFailed, match="outside the script's folder tree"):
            evaluate_file(project / "escape.cg")
        (project / "abs.cg").write_text(f'import "{outside}" as o;\n')
        with pytest.raises(ImportFailed, match="absolute paths are not allowed"):
            evaluate_file(project / "abs.cg")
        # an imported file cannot climb out of the main script's tree either
        (project / "lib" / "climb.cg").write_text('import "../../outside_lib.cg" as o;\n')
        (project / "climb_main.cg").write_text('import "lib/climb.cg" as c;\n')
        with pytest.raises(ImportFailed, match="outside the script's folder tree"):
            evaluate_file(project / "climb_main.cg")
    finally:
        outside.unlink()


def test_missing_main_file() -> None:
    with pytest.raises(ImportFailed, match="no such file"):
        evaluate_file("/nonexistent/dir/x.cg")


def test_paths_in_a_library_are_relative_to_the_library(tmp_path: Path) -> None:
    from cgdsl.eval.registry import Ctx, builtin

    @builtin("_t_where")
    def _t_where(ctx: Ctx, path: str) -> str:
        return str(ctx.resolve(path))

    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "data.txt").write_text("x")
    (tmp_path / "lib" / "reader.cg").write_text('function read() = _t_where("data.txt");\n')
    (tmp_path / "main.cg").write_text('import "lib/reader.cg" as r;\nwhere = r.read();\n')
    from cgdsl.eval.registry import BUILTINS

    try:
        result = evaluate_file(tmp_path / "main.cg")
    finally:
        del BUILTINS["_t_where"]
    assert result.names["where"] == str((tmp_path / "lib" / "data.txt").resolve())


def test_no_python_escape_hatches() -> None:
    from cgdsl.eval.registry import BUILTINS

    for name in ("eval", "exec", "system", "open", "compile", "__import__", "getattr", "run"):
        assert name not in BUILTINS
    for src in ("x = sin.__globals__;", 'x = "a".format;', "x = [1].__class__;",
                "x = cube(1).__class__;", "x = (a -> a).__code__;"):
        with pytest.raises(EvalError, match="has no member"):
            evaluate_source(src)
