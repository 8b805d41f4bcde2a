"""The example scripts in README.md and docs/language.md evaluate as documented."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cgdsl.eval.evaluator import evaluate_source

ROOT = Path(__file__).resolve().parents[2]


def _scripts(path: Path) -> list[tuple[str, str]]:
    """Fenced blocks that are whole scripts: they start with a `// name.cg` comment."""
    text = path.read_text(encoding="utf-8")
    blocks = re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S)
    return [(f"{path.name}#{i}", b) for i, b in enumerate(blocks)
            if re.match(r"// \w+\.cg", b)]


EXAMPLES = _scripts(ROOT / "README.md") + _scripts(ROOT / "docs" / "language.md")


def test_there_are_examples() -> None:
    assert len(EXAMPLES) >= 2


@pytest.mark.parametrize("name, source", EXAMPLES, ids=[e[0] for e in EXAMPLES])
def test_documented_script_evaluates(name: str, source: str) -> None:
    from cgdsl.eval.builtins import loaded

    if "geometry" not in loaded:
        pytest.skip("geometry builtins not available")
    result = evaluate_source(source, name)
    assert result.exports, "the example exports something"
    assert all(a.passed for a in result.assertions)
    assert not result.warnings


def test_documented_expression_values() -> None:
    # claims made in prose in docs/language.md
    def value(expr: str) -> object:
        return evaluate_source(f"r = {expr};").names["r"]

    assert value("[0 : 0.25 : 1]") == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert value("[3 : 0]") == ()
    assert value("[for (i = [0 : 3]) if (i % 2 == 0) i * i]") == (0.0, 4.0)
    assert value("-2 ^ 2") == -4.0 and value("2 ^ 3 ^ 2") == 512.0
    assert value("true == 1") is False
    assert value("sin(30)") == 0.5 and value("atan2(1, 1)") == 45.0 and value("sin(180)") == 0.0


def test_builtin_table_in_language_md_is_the_registry_reference() -> None:
    # the table between the markers must be what `python -m cgdsl.eval.reference`
    # generates now: a new builtin or a changed signature fails here until regenerated
    # (`python -m cgdsl.eval.reference --update docs/language.md`)
    # (in a fresh interpreter: other tests register throw-away builtins and members)
    import subprocess
    import sys

    from cgdsl.eval.builtins import loaded

    if "geometry" not in loaded:
        pytest.skip("geometry builtins not available")
    text = (ROOT / "docs" / "language.md").read_text(encoding="utf-8")
    found = re.findall(r"<!-- builtins -->\n(.*?)<!-- /builtins -->", text, flags=re.S)
    assert len(found) == 1, "one pair of builtins markers"
    table = found[0]
    generated = subprocess.run(
        [sys.executable, "-m", "cgdsl.eval.reference"], cwd=ROOT, capture_output=True,
        text=True, check=True, encoding="utf-8",
    ).stdout
    assert table.count("\n| `") > 100  # a real table, not an empty marker pair
    assert table == generated, "docs/language.md is stale: run cgdsl.eval.reference --update"
