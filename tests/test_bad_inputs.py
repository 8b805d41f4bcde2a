"""The reproducers of issue 11 (sections 2 and 4): each is a clean, located user error.

Facts checked for every case: exit code 1 (2 for a ``-D`` mistake, a usage error), the
first error line is ``FILE:LINE:COL: error:`` (scripts) or ``FILE: error`` / ``error:
FILE...`` naming the file (meshes, knot files), no Python traceback, no "internal
error", no raw numpy ``RuntimeWarning`` on stderr, nothing written, an answer within a
time limit (and, in the subprocess runs, under a 4 GB address-space limit).

Each script starts with an export so that "nothing written" means something: a build
that fails must not leave that first file behind.
"""

from __future__ import annotations

import os
import re
import resource
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
MEMORY_LIMIT = 4 * 1024**3
CASE_SECONDS = 60  # far above what any case takes; a hang is what this catches

FIRST = 'export(cube(1), "first.stl");\n'

# name -> (script after FIRST, a word the message must contain)
SCRIPTS: dict[str, tuple[str, str]] = {
    "tiny_radius": ("v = cylinder(r = 5e-324);", "too small"),
    "empty_min_distance": (
        "v = min_distance(cube(1) & translate([5, 0, 0]) cube(1), cube(1));", "empty"),
    "singular_face_matrix": ("v = affine_frame_limits(box_cage(), 1e-308);", "singular"),
    "huge_net_refine": ("n = net([for (i = [0 : 3]) [for (j = [0 : 3]) [i * 1e300, j, 0]]]);"
                        " v = refine_net(n, tol = 0.01);", "too large"),
    "huge_net_cut": ("n = net([for (i = [0 : 3]) [for (j = [0 : 3]) [i * 1e300, j, 0]]]);"
                     " v = cut_net(n, tol = 0.01);", "too large"),
    "inf_remainder": ("v = INF % 1;", "not a number"),
    "sum_overflow": ("s = sum([1e308, 1e308]);", "overflow"),
    "cut_huge_polygon": ("p = polygon([[0, 0], [5, 0], [5, 1e308], [0, 1e308]]);"
                         " v = cut(p, tol = 0.1);", "too large"),
    "inf_divisions": ("c = box_cage(divisions = [4, INF, 4]);", "divisions"),
    "planar_bspline_surface": (
        "n = [for (i = [0 : 6]) [for (j = [0 : 6]) [i * j, 1]]];"
        " cap = bspline_surface(n, degree = 3);"
        " s = section(cap, plane(normal = [1, 0, 0], offset = 3));", "3D points"),
    "dot_overflow": ("v = dot([1, 2], [3, 1e308]);", "overflow"),
    "cross_overflow": ("v = cross([1e200, 0, 0], [0, 1e200, 0]);", "overflow"),
    "lerp_overflow": ("v = lerp(-1e308, 1e308, 2);", "overflow"),
    "knot_subdivide_huge": (
        "v = knot_subdivide(polygon([[0, 0], [1e308, 0], [1e308, 1e308], [0, 1e308]]),"
        " levels = 2);", "too large"),
    "long_file_name": ('m = import_mesh("' + "a" * 300 + '.obj");', "too long"),
    "deep_file_name": ('m = import_mesh("' + "/".join(["a"] * 3000) + '.obj");', "too long"),
    "symlink_loop": ('m = import_mesh("loop1.obj");', "loop"),
    "mesh_huge_index": ('m = import_mesh("big_index.obj");', "out of range"),
    "mesh_negative_weight": ('m = import_mesh("negative_weight.obj");', "weight"),
    "mesh_dev_zero": ('m = import_mesh("zero.obj");', "outside"),  # the link leaves the tree
    "mesh_fifo": ('m = import_mesh("fifo.obj");', "regular file"),
    "import_fifo": ('import "fifo.cg" as lib;', "regular file"),
}

CUBE_V = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
CUBE_F = "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
MESHES = {
    "big_index.obj": CUBE_V + CUBE_F.replace("f 1 4 3 2", "f 1 4 3 99999999999999999999"),
    "big_negative_index.obj": CUBE_V + CUBE_F.replace("f 1 4 3 2",
                                                      "f 1 4 3 -99999999999999999999"),
    "negative_weight.obj": CUBE_V.replace("v 1 1 1", "v 0 0 0 -1") + CUBE_F,
}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


@contextmanager
def _time_limit(seconds: int) -> Iterator[None]:
    def on_alarm(signum: int, frame: object) -> None:
        raise TimeoutError(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _folder(tmp: Path) -> Path:
    """A script folder with the meshes and links the cases read."""
    for name, text in MESHES.items():
        (tmp / name).write_text(text)
    (tmp / "loop1.obj").symlink_to("loop2.obj")
    (tmp / "loop2.obj").symlink_to("loop1.obj")
    (tmp / "zero.obj").symlink_to("/dev/zero")
    os.mkfifo(tmp / "fifo.obj")
    os.mkfifo(tmp / "fifo.cg")
    return tmp


def assert_located(stderr: str, script: Path, code: int, returncode: int) -> str:
    """The first error names the script with line and column; returns the message."""
    assert returncode == code, (returncode, stderr)
    assert "Traceback" not in stderr, stderr
    assert "internal error" not in stderr, stderr
    assert "RuntimeWarning" not in stderr, stderr
    errors = [line for line in stderr.splitlines() if ": error: " in line]
    assert errors, stderr
    assert re.match(re.escape(str(script)) + r":\d+:\d+: error: ", errors[0]), stderr
    return errors[0]


def _run_cli(*args: str) -> tuple[int, str, str]:
    """cgdsl.cli.main in this process, under a time limit; (code, stdout, stderr)."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from cgdsl import cli

    out, err = io.StringIO(), io.StringIO()
    with _time_limit(CASE_SECONDS), redirect_stdout(out), redirect_stderr(err):
        code = cli.main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_script_reproducer_is_a_located_error(tmp_path: Path, name: str) -> None:
    folder = _folder(tmp_path)
    script = folder / f"{name}.cg"
    body, word = SCRIPTS[name]
    script.write_text(FIRST + body + "\n")
    out = tmp_path / "out"
    code, _, err = _run_cli("build", str(script), "-o", str(out))
    first = assert_located(err, script, 1, code)
    assert word in first, first
    assert f"{script}:2:" in first, first  # at the statement, not at the export
    assert not out.exists() or not any(out.iterdir())


def test_reproducers_in_one_subprocess_under_a_memory_limit(tmp_path: Path) -> None:
    # one `cgdsl check` over every script: real stderr (warnings included), 4 GB limit
    folder = _folder(tmp_path)
    scripts = []
    for name, (body, _) in sorted(SCRIPTS.items()):
        script = folder / f"{name}.cg"
        script.write_text(FIRST + body + "\n")
        scripts.append(script)
    proc = subprocess.run([sys.executable, "-m", "cgdsl", "check", *map(str, scripts)],
                          capture_output=True, text=True, env=_env(), cwd=tmp_path,
                          timeout=CASE_SECONDS * 3, preexec_fn=_limit_memory)
    assert proc.returncode == 1, proc.stderr
    for bad in ("Traceback", "internal error", "RuntimeWarning", "MemoryError"):
        assert bad not in proc.stderr, proc.stderr
    for script in scripts:
        assert re.search("^" + re.escape(str(script)) + r":2:\d+: error: ", proc.stderr,
                         flags=re.MULTILINE), (script, proc.stderr)


def test_vase_with_a_huge_negative_floor_is_a_located_error(tmp_path: Path) -> None:
    model = ROOT / "models" / "vase_cut.cg"
    code, _, err = _run_cli("check", str(model), "-D", "floor_t=-1e308")
    first = assert_located(err, model, 1, code)
    assert "too large" in first, first


def test_define_with_a_trailing_semicolon_is_a_usage_error(tmp_path: Path) -> None:
    script = tmp_path / "p.cg"
    script.write_text("param w = 2;\nassert(w > 0);\n")
    code, _, err = _run_cli("check", str(script), "-D", "w=1;")
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert err.startswith("-D w:1:2: error: -D w=1;: unexpected `;`"), err


@pytest.mark.parametrize("name", sorted(MESHES))
def test_subdivide_names_the_file_and_line_of_a_bad_mesh(tmp_path: Path, name: str) -> None:
    cage = _folder(tmp_path) / name
    out = tmp_path / "out.obj"
    code, _, err = _run_cli("subdivide", str(cage), "--scheme", "catmull-clark",
                            "--levels", "1", "-o", str(out))
    assert code == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert re.match(r"error: " + re.escape(str(cage)) + r":\d+: ", err), err
    assert not out.exists()


@pytest.mark.parametrize("kind", ["dev_zero", "fifo", "loop", "folder"])
def test_subdivide_and_knots_refuse_what_is_not_a_regular_file(tmp_path: Path,
                                                               kind: str) -> None:
    target = tmp_path / f"{kind}.obj"
    if kind == "dev_zero":
        target.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "loop":
        target.symlink_to(target)
    else:
        target.mkdir()
    cube = tmp_path / "cube.obj"
    cube.write_text(CUBE_V + CUBE_F)
    out = tmp_path / "out.obj"
    for args in (["subdivide", str(target), "--scheme", "catmull-clark"],
                 ["subdivide", str(cube), "--scheme", "nu-catmull-clark", "--knots",
                  str(target)]):
        code, _, err = _run_cli(*args, "--levels", "1", "-o", str(out))
        assert code == 1, err
        assert "Traceback" not in err and "internal error" not in err, err
        assert str(target) in err.split("\n")[0], err
        assert not out.exists()


def test_check_refuses_a_fifo_script(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.cg"
    os.mkfifo(fifo)
    code, _, err = _run_cli("check", str(fifo))
    assert code == 1, err
    assert err.startswith(f"error: {fifo}: not a regular file"), err
