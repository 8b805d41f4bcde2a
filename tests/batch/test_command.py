"""The ``cgdsl sweep`` command (cgdsl.batch.command): exit codes, messages, cache flags."""

from __future__ import annotations

import json
import os
import pty
import subprocess
import sys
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


def _python(code: str, **kw: object) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=120, **kw)  # type: ignore[call-overload]


def test_layers_eval_knows_no_executor_and_the_cli_loads_sweeps_lazily() -> None:
    proc = _python(
        "import sys, cgdsl.eval.evaluator, cgdsl.eval.build, cgdsl.eval.builtins\n"
        "print(sorted(m for m in sys.modules if m.startswith(('cgdsl.batch', 'distributed',"
        " 'dask'))))\n"
        "from cgdsl import cli\n"
        "try:\n"
        "    cli.main(['--version'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith(('cgdsl.batch.runner', "
        "'distributed'))))\n")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")
    assert lines[0] == "[]" and lines[1].startswith("cgdsl ") and lines[2] == "[]", lines


def test_a_progress_bar_is_drawn_when_stderr_is_a_terminal(tmp_path: Path) -> None:
    script = write_model(tmp_path)
    master, slave = pty.openpty()
    try:
        code = (f"from cgdsl import cli; import sys; sys.exit(cli.main(['sweep', "
                f"{str(script)!r}, '--grid', 'width=[20,21,22]', '-j', '1', '-q', "
                f"'-o', {str(tmp_path / 'out')!r}]))")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "COLUMNS": "100"}
        proc = subprocess.Popen([sys.executable, "-c", code], stderr=slave,
                                stdout=subprocess.PIPE, env=env, text=True)
        os.close(slave)
        slave = -1
        chunks = []
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO: the child closed the terminal
                break
            if not data:
                break
            chunks.append(data)
        out, _ = proc.communicate(timeout=120)
    finally:
        os.close(master)
        if slave != -1:
            os.close(slave)
    assert proc.returncode == 0
    drawn = b"".join(chunks).decode("utf-8", "replace")
    assert "sweep" in drawn and "/3" in drawn  # the bar's label and its "n/3" count
    assert "3 variants: 3 ok" in out
    # and nothing of it when stderr is not a terminal
    plain = _python(code.replace("'-q', ", "'-q', '--no-cache', "))
    assert plain.returncode == 0 and plain.stderr == ""
