"""The ``cgdsl sweep`` command (cgdsl.batch.command): exit codes, messages, cache flags."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from sweep_models import ASSERT_LINE, write_model

from cgdsl import cli


def test_success_prints_each_variant_and_the_summary(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    script = write_model(tmp_path)
    out = tmp_path / "out"
    argv = ["sweep", str(script), "--grid", "width=20:30:10", "-o", str(out), "-j", "1"]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "ok width-20" in text and "ok width-30" in text
    assert "2 variants: 2 ok (0 from the cache), 0 failed" in text
    assert cli.main(argv) == 0
    assert "2 variants: 2 ok (2 from the cache)" in capsys.readouterr().out
    assert (out / ".cache").is_dir()
    # --no-cache builds again; --cache DIR puts the cache elsewhere
    assert cli.main([*argv, "--no-cache"]) == 0
    assert "(0 from the cache)" in capsys.readouterr().out
    assert cli.main([*argv, "--cache", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c").is_dir()


def test_a_failing_variant_exits_1_after_writing_the_others(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    write_model(tmp_path)
    code = cli.main(["sweep", "part.cg", "--grid", "width=[150,20]", "-o", "out", "-j", "1",
                     "--no-cache"])
    assert code == 1
    captured = capsys.readouterr()
    assert f"variant width-150: part.cg:{ASSERT_LINE}:1: error: assertion failed" \
        in captured.err
    assert "Traceback" not in captured.err
    assert (tmp_path / "out" / "width-20" / "part.stl").is_file()
    summary = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert [r["status"] for r in summary["rows"]] == ["failed", "ok"]


@pytest.mark.parametrize("args, message", [
    (["--grid", "widht=[1,2]"], "did you mean `width`"),
    (["--grid", "width=1:2:0"], "step must not be 0"),
    (["--table", "missing.csv"], "cannot read"),
    (["--executor", "dask", "--grid", "width=[1]"], "--scheduler"),
    (["--scheduler", "tcp://127.0.0.1:9", "--grid", "width=[1]"], "--executor dask"),
    (["-j", "0"], "-j must be at least 1"),
])
def test_usage_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                             monkeypatch: pytest.MonkeyPatch, args: list[str],
                             message: str) -> None:
    monkeypatch.chdir(tmp_path)
    write_model(tmp_path)
    assert cli.main(["sweep", "part.cg", "-o", "out", "--no-cache", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cgdsl sweep: error: ") and message in err
    assert not (tmp_path / "out" / "sweep.json").exists()


def test_a_missing_script_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sweep", str(tmp_path / "nope.cg"), "-o", str(tmp_path / "o")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_help_lists_the_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sweep", "--help"]) == 0
    text = capsys.readouterr().out
    assert "--grid" in text and "--executor" in text and "--no-cache" in text
