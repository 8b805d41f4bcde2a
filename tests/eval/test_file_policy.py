"""Scripts may not read hard-linked files (cgdsl.eval.file_policy): a hard link in the
script's folder to a file outside it reads as an ordinary file, so link count > 1 is
refused; symbolic links that leave the tree were already refused by resolve_path."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

CUBE_OBJ = (
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
    "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
)


def run_check(script: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "cgdsl", "check", str(script)],
                          capture_output=True, text=True, env=env, timeout=300)


def _layout(tmp_path: Path) -> tuple[Path, Path]:
    outside = tmp_path / "private"
    outside.mkdir()
    project = tmp_path / "project"
    project.mkdir()
    return outside, project


def test_a_hard_link_to_a_file_outside_is_refused(tmp_path: Path):
    outside, project = _layout(tmp_path)
    (outside / "secret.obj").write_text(CUBE_OBJ)
    os.link(outside / "secret.obj", project / "cage.obj")
    script = project / "main.cg"
    script.write_text('m = import_mesh("cage.obj");\necho(m);\n')
    proc = run_check(script)
    assert proc.returncode == 1, proc.stdout
    assert f"{script}:1:5: error: cage.obj has 2 hard links" in proc.stderr
    assert "copy the file" in proc.stderr and "echo:" not in proc.stdout
    assert "internal error" not in proc.stderr


def test_a_hard_linked_import_is_refused_and_a_copy_is_read(tmp_path: Path):
    outside, project = _layout(tmp_path)
    (outside / "lib.cg").write_text("function w() = 3;\n")
    os.link(outside / "lib.cg", project / "lib.cg")
    script = project / "main.cg"
    script.write_text('import "lib.cg" as lib;\necho(lib.w());\n')
    proc = run_check(script)
    assert proc.returncode == 1 and "lib.cg has 2 hard links" in proc.stderr
    # the same content as a plain file (one link) is fine
    (project / "lib.cg").unlink()
    (project / "lib.cg").write_text((outside / "lib.cg").read_text())
    proc = run_check(script)
    assert proc.returncode == 0, proc.stderr
    assert f"{script}:2: echo: 3" in proc.stdout


def test_a_symlink_out_of_the_tree_is_still_refused(tmp_path: Path):
    outside, project = _layout(tmp_path)
    (outside / "secret.obj").write_text(CUBE_OBJ)
    (project / "cage.obj").symlink_to(outside / "secret.obj")
    script = project / "main.cg"
    script.write_text('m = import_mesh("cage.obj");\n')
    proc = run_check(script)
    assert proc.returncode == 1 and "outside the script's folder tree" in proc.stderr
