"""Staging folders (cgdsl.eval.staging): a killed build's folder is removed by the next build,
a running build's folder is left alone, and nothing is ever exported into one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cgdsl.eval.staging import LOCK_NAME, PREFIX, remove_stale

QUICK = 'export(cube(2), "cube.stl");\n'


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "cgdsl", *args], capture_output=True,
                          text=True, env=env, timeout=300)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _staging(out: Path) -> list[Path]:
    return sorted(p for p in out.iterdir() if p.name.startswith(PREFIX))


def test_a_stale_folder_of_a_dead_process_is_removed_by_the_next_build(tmp_path: Path):
    out = tmp_path / "out"
    stale = out / f"{PREFIX}{_dead_pid()}-abcdefgh"
    stale.mkdir(parents=True)
    (stale / "cube.stl").write_bytes(b"half-written")
    script = tmp_path / "quick.cg"
    script.write_text(QUICK)
    proc = run_cli("build", str(script), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert _staging(out) == []
    assert (out / "cube.stl").read_bytes()[:5] != b"half-"


def test_a_running_builds_folder_is_left_alone(tmp_path: Path):
    # another process holds a staging folder (locked) while this build runs
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from pathlib import Path\n"
         "from cgdsl.eval.staging import staging_folder\n"
         "with staging_folder(Path(sys.argv[1])) as f:\n"
         "    print(f, flush=True); sys.stdin.read()\n", str(tmp_path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        folder = Path(holder.stdout.readline().strip())  # type: ignore[union-attr]
        assert folder.is_dir() and (folder / LOCK_NAME).exists()
        assert remove_stale(tmp_path) == []
        script = tmp_path / "quick.cg"
        script.write_text(QUICK)
        proc = run_cli("build", str(script), "-o", str(tmp_path))
        assert proc.returncode == 0, proc.stderr
        assert folder.is_dir()
    finally:
        holder.communicate("", timeout=60)
    assert not folder.exists()  # removed by its own process on exit


def test_a_lock_left_by_a_dead_holder_is_stale_even_if_the_pid_is_running(tmp_path: Path):
    # pid reuse: the name says a running pid (ours), but nobody holds the lock
    folder = tmp_path / f"{PREFIX}{os.getpid()}-zzzzzzzz"
    folder.mkdir()
    (folder / LOCK_NAME).touch()
    assert remove_stale(tmp_path) == [folder] and not folder.exists()
    # without a lock file the pid decides: ours is running, so it stays
    folder.mkdir()
    assert remove_stale(tmp_path) == [] and folder.exists()


def test_legacy_folders_go_only_when_old_and_links_are_not_followed(tmp_path: Path):
    young = tmp_path / f"{PREFIX}k2j4h5g6"
    old = tmp_path / f"{PREFIX}a1b2c3d4"
    young.mkdir()
    old.mkdir()
    os.utime(old, (time.time() - 7200, time.time() - 7200))
    target = tmp_path / "precious"
    target.mkdir()
    (target / "keep.txt").write_text("x")
    (tmp_path / f"{PREFIX}{_dead_pid()}-linklink").symlink_to(target)
    assert remove_stale(tmp_path) == [old]
    assert young.is_dir() and (target / "keep.txt").exists()


def test_sigkill_mid_build_leaves_a_folder_that_the_next_build_removes(tmp_path: Path):
    out = tmp_path / "out"
    out.mkdir()
    script = tmp_path / "slow.cg"
    quick = tmp_path / "quick.cg"
    quick.write_text(QUICK)
    for exports in (40, 160, 640):
        script.write_text("s = sphere(10, fn = 160);\n" + "".join(
            f'export(translate([{i}, 0, 0]) s, "s{i}.obj");\n' for i in range(exports)))
        env = dict(os.environ)
        env.pop("CGDSL_DEBUG", None)
        proc = subprocess.Popen([sys.executable, "-m", "cgdsl", "build", str(script), "-o",
                                 str(out), "-q"], env=env, stderr=subprocess.DEVNULL)
        seen = False
        while proc.poll() is None:
            if any(next(p.glob("*.obj"), None) for p in _staging(out)):
                proc.send_signal(signal.SIGKILL)
                seen = True
                break
            time.sleep(0.005)
        proc.wait(timeout=120)
        if seen:
            break
        for p in out.iterdir():
            p.unlink()
    else:
        pytest.fail("the build never showed a staging folder with an export in it")
    assert proc.returncode == -signal.SIGKILL
    [left] = _staging(out)  # what SIGKILL leaves
    assert not list(out.glob("*.obj"))  # nothing was renamed into place
    proc2 = run_cli("build", str(quick), "-o", str(out))
    assert proc2.returncode == 0, proc2.stderr
    assert _staging(out) == [] and not left.exists()
    assert sorted(p.name for p in out.iterdir()) == ["cube.stl"]


def test_nothing_is_exported_into_a_staging_folder(tmp_path: Path):
    script = tmp_path / "bad.cg"
    script.write_text(f'export(cube(2), "{PREFIX}1-abcdefgh/cube.stl");\n')
    proc = run_cli("check", str(script))
    assert proc.returncode == 1
    assert f"{script}:1:" in proc.stderr and "staging" in proc.stderr
    quick = tmp_path / "quick.cg"
    quick.write_text(QUICK)
    inside = tmp_path / f"{PREFIX}99-abcdefgh" / "out"
    proc = run_cli("build", str(quick), "-o", str(inside))
    assert proc.returncode == 1 and "staging folder" in proc.stderr
    assert "internal error" not in proc.stderr and not inside.exists()
