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
    # found by the fuzzing campaign (fuzz/)
    "member_ragged_argument": (
        "b = bspline_surface([for (i = [0 : 3]) [for (j = [0 : 3]) [i, j, 0]]]);"
        " m = b.normal([x -> x, 1], 2);", "must be a number or a list of numbers"),
    "matmul_inf_times_zero": ("m = [[0, 0, 0], [INF, 0, 0], [0, 1, 0]] * "
                              "[[0, 0, 0], [INF, 0, 0], [0, 1, 0]];", "not a number"),
    "mesh_off_huge_index": ('m = import_mesh("big_index.off");', "out of range"),
    "bspline_subdivide_denormal_tol": (  # fuzz seed 7, mutation 1848 (math domain error)
        "o = bspline_subdivide([[0, 0], [10, 8], [20, -8], [30, 8], [40, 0]], degree = 3,"
        " tol = 5e-324);", "out of reach"),
    "huge_nurbs_sphere_limit_mesh": (  # fuzz seed 6, mutation 1971 (IndexError in projection)
        "c = nurbs_sphere(1e308); s = nu_catmull_clark(c, limit = true);", "too large"),
    "huge_cage_subdivided": (
        "c = cage([[0, 0, 0], [1e200, 0, 0], [0, 1e200, 0], [0, 0, 1e200]],"
        " [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]); s = catmull_clark(c, levels = 1);",
        "too large"),
    "curve_negative_derivative": ("c = bspline([[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0]]);"
                                  " d = c.derivative(0.5, -1);", "order must be >= 0"),
    "curve_bool_parameter": ("c = bspline([[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0]]);"
                             " d = c.derivative(false, 1);", "must be a number"),
    "extrude_dense_outline": (  # fuzz: a 2^31 knot interval made 114,685 points
        "c = [[18, 0], [16, 13], [2, 24], [-15, 22], [-27, 8], [-28, -12], [-13, -29],"
        " [8, -34], [24, -22]];"
        " o = bspline_subdivide(c, degree = 3, knots = [1, 1, 1.2, 1.2, 2147483648, 0.8, 0,"
        " 0, 1], tol = 0.02); p = linear_extrude(o, height = 8);", "points, more than"),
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
    "big_index.off": "OFF\n8 6 0\n" + CUBE_V.replace("v ", "") + "".join(
        "4 " + " ".join(str(int(i) - 1) for i in f.split()[1:]) + "\n"
        for f in CUBE_F.splitlines()).replace("4 0 3 2 1", "4 0 3 2 -99999999999999999999"),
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
    # fuzz: a 1e20 mm floor overflowed the simplicity test's grid indices; it is a
    # valid (absurd) profile now, checked and revolved
    code, _, err = _run_cli("check", str(model), "-D", "floor_t=99999999999999999999")
    assert code in (0, 1) and "internal error" not in err and "Traceback" not in err, err
    if code == 1:
        assert_located(err, model, 1, code)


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


# ---------------------------------------------------------------------------------------
# Section 4: work hidden in one operation, huge scripts, budgets checked before the work

SHARED = "a0 = [1, 1, 1, 1, 1, 1, 1, 1, 1, 1];\n" + "".join(
    f"a{i} = [{', '.join([f'a{i - 1}'] * 10)}];\n" for i in range(1, 10))  # 10^10 items

RUNAWAY: dict[str, tuple[str, str]] = {
    "shared_sum": ("b = a9 + a9;", "expanded"),  # fine: shared, computed once
    "shared_equal": ("b = a9 == a9;", "expanded"),
    "shared_negate": ("b = -a9;", "expanded"),
    "shared_scale": ("b = 2 * a9;", "expanded"),
    "shared_flatten": ("b = flatten(a9);", "list items"),
    "shared_polygon": ("b = polygon(a9);", "list items"),
    "shared_export": ('export(a9, "x.json");', "list items"),
    "shared_dot": ("b = a9 * a9;", "list items"),
    "shared_str": ("b = str(a9);", "list items"),
    "flatten_big": ("a = [0 : 1999998]; b = [for (i = [0 : 999]) a]; c = flatten(b);",
                    "list items"),
    "flatten_over_list_limit": ("a = [0 : 999999]; c = flatten([a, a, a]);", "limit"),
    "doo_sabin_tol": ("v = doo_sabin(nurbs_torus(2, 0.5), levels = 7, tol = 1e-45);",
                      "level 8 would have"),
    "affine_frame_levels": (
        "t = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],"
        " [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);"
        " v = affine_frame(t, levels = 1e15, tol = 0.5);", "absurd"),
}


@pytest.mark.parametrize("name", sorted(RUNAWAY))
def test_work_over_shared_or_huge_lists_is_bounded(tmp_path: Path, name: str) -> None:
    body, word = RUNAWAY[name]
    script = tmp_path / f"{name}.cg"
    # the statement under test on line 12; an assertion after it fails on purpose where
    # the operation itself is fine (sharing kept), so every case ends in a located error
    script.write_text(FIRST + SHARED + body + "\nassert(false, \"expanded\");\n")
    out = tmp_path / "out"
    code, _, err = _run_cli("build", str(script), "-o", str(out))
    first = assert_located(err, script, 1, code)
    assert word in first, first
    if word == "expanded":
        assert f"{script}:13:" in first, first  # the operation itself succeeded
    else:
        assert f"{script}:12:" in first, first
    assert not out.exists() or not any(out.iterdir())


def test_shared_results_are_right() -> None:
    from cgdsl.eval.evaluator import evaluate_source

    result = evaluate_source(SHARED + "b = a9 + a9;\nc = -a9;\nd = 2 * a9;\ne = a9 == a9;\n"
                             "f = [a2, a2] == [a2, [for (x = a2) x]];\ng = reverse(a1);\n")
    names = result.names
    assert names["b"][9][9][9][9][9][9][9][9][9][9] == 2
    assert names["c"][0][1][2][3][4][5][6][7][8][9] == -1
    assert names["d"][3][3][3][3][3][3][3][3][3][3] == 2
    assert names["e"] is True and names["f"] is True
    assert names["g"] == names["a1"]


def test_a_long_list_literal_and_a_huge_script_are_refused_early(tmp_path: Path) -> None:
    # a 5 MB script: refused by the token count before the parser runs
    huge = tmp_path / "huge.cg"
    huge.write_text("x = 1" + " + 1" * 1_250_000 + ";\n")
    literal = tmp_path / "literal.cg"
    literal.write_text("x = [" + ", ".join(["1"] * 400_000) + "];\n")
    for script in (huge, literal):
        code, _, err = _run_cli("check", str(script))
        first = assert_located(err, script, 1, code)
        assert "the script is too long: more than 250,000 tokens" in first, first


def test_a_long_chain_says_long_not_deep(tmp_path: Path) -> None:
    script = tmp_path / "chain.cg"
    script.write_text("y = 2;\nx = 1" + " + 1" * 20_000 + ";\n")
    code, _, err = _run_cli("check", str(script))
    first = assert_located(err, script, 1, code)
    assert f"{script}:2:1: error: this statement is too long to parse: 20,000 operators" \
        in first, first
    deep = tmp_path / "deep.cg"
    deep.write_text("x = " + "[" * 5000 + "1" + "]" * 5000 + ";\n")
    code, _, err = _run_cli("check", str(deep))
    first = assert_located(err, deep, 1, code)
    assert "nested too deeply to parse (5,000 levels of brackets)" in first, first
    fine = tmp_path / "fine.cg"  # a chain of 1,500 parses and evaluates
    fine.write_text("x = 1" + " + 1" * 1500 + ";\nassert(x == 1501);\n")
    code, _, err = _run_cli("check", str(fine))
    assert code == 0, err


def test_export_count_and_bytes_budgets(tmp_path: Path) -> None:
    many = tmp_path / "many.cg"
    many.write_text("".join(f'export(cube(1), "c{i}.stl");\n' for i in range(1001)))
    code, _, err = _run_cli("check", str(many))
    first = assert_located(err, many, 1, code)
    assert first.startswith(f"{many}:1001:1: error: more than 1,000 exports"), first
    code, _, err = _run_cli("check", str(many), "--max-exports", "2000")
    assert code == 0, err
    two = tmp_path / "two.cg"
    two.write_text('export(cube(1), "a.stl");\nexport(sphere(1), "b.stl");\n')
    out = tmp_path / "out"
    code, _, err = _run_cli("build", str(two), "-o", str(out), "--max-output-bytes", "1K")
    first = assert_located(err, two, 1, code)
    assert "would write more than 1,024 bytes" in first, first
    assert not out.exists() or not any(out.iterdir())
    code, _, err = _run_cli("build", str(two), "-o", str(out), "--max-output-bytes", "1x")
    assert code == 2 and "expected a size like 500M" in err, err


def test_sigterm_during_a_long_boolean_stops_the_process(tmp_path: Path) -> None:
    # manifold3d holds the GIL: a Python SIGTERM handler waited for the call to return
    import time

    script = tmp_path / "long.cg"
    # 500 spheres: 1.98 M triangles, within the boolean budget; ~10 s in manifold3d
    script.write_text(FIRST + "x = union([for (i = [0 : 499]) translate([i * 0.5, 0, 0]) "
                      "sphere(1, fn = 64)]);\n")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cgdsl", "build", str(script), "-o",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env(), preexec_fn=_limit_memory)
    time.sleep(4)  # inside the spheres or the union by now
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)  # a hang guard, not a speed assertion
    assert proc.returncode in (-signal.SIGTERM, 143), (proc.returncode, err)
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


# ---------------------------------------------------------------------------------------
# Section 3: memory running short inside manifold3d: a located error, never a signal

MEMORY_CASES = {
    "spheres": "x = union([for (i = [0 : 2000]) translate([i * 0.5, 0, 0]) "
               "sphere(1, fn = 64)]);\n",
    "knob_deep_shaft": "models/knob.cg",
    "cam_long_cylinder": "models/cam_corner.cg",
    # found by the fuzzing campaign: a wide control point makes a 49,152-point profile
    # whose revolution (18.9 M triangles) segfaulted manifold3d under 3 GB
    "vase_wide_control_point": "models/vase_cut.cg",
    # fuzz: a control point 1e9 mm away, subdivided to tol: MemoryError under 3 GB
    "cam_far_control_point": "models/cam_corner.cg",
}
# cases that build once the primitives stay small (a success, still under the limit)
BUILDS_NOW = {"knob_deep_shaft"}
EDITS = {"cam_long_cylinder": ("cylinder(h = thickness + 2,",
                               "cylinder(h = thickness + 2147483648,"),
         "vase_wide_control_point": ("[47, 58]", "[4747, 58]"),
         "cam_far_control_point": ("[-13, -29]", "[-13, -1e9]")}


def _memory_case(tmp_path: Path, name: str) -> tuple[Path, list[str]]:
    text = MEMORY_CASES[name]
    if not text.startswith("models/"):
        script = tmp_path / f"{name}.cg"
        script.write_text(text)
        return script, []
    model = ROOT / text
    source = model.read_text()
    if name in EDITS:
        old, new = EDITS[name]
        assert old in source
        source = source.replace(old, new)
    script = tmp_path / model.name
    script.write_text(source)
    return script, (["-D", "depth=1e9"] if name == "knob_deep_shaft" else [])


@pytest.mark.parametrize("name", sorted(MEMORY_CASES))
def test_booleans_under_an_address_space_limit_exit_1(tmp_path: Path, name: str) -> None:
    script, extra = _memory_case(tmp_path, name)
    limit = 3 * 1024**3

    def limit_3gb() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "cgdsl", "build", str(script), *extra,
                           "-o", str(out)], capture_output=True, text=True,
                          env=_env(), timeout=300, preexec_fn=limit_3gb, cwd=tmp_path)
    if name in BUILDS_NOW:  # long rods are no longer split into millions of triangles
        assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
        return
    first = assert_located(proc.stderr, script, 1, proc.returncode)
    if name == "cam_far_control_point":
        assert "budget of 10,000,000 points" in first, first
    elif name != "cam_long_cylinder":  # that one ends in OCCT's exact STEP boolean
        assert "triangles" in first, first
    assert not out.exists() or not any(out.iterdir())


def test_the_memory_estimate_refuses_what_the_limit_cannot_hold(tmp_path: Path) -> None:
    # under 1.2 GB of address space a 1.5 M-triangle union (within the triangle budget)
    # does not fit: refused by the estimate, not by a crash
    script = tmp_path / "fine.cg"
    script.write_text("x = union([for (i = [0 : 380]) translate([i * 0.5, 0, 0]) "
                      "sphere(1, fn = 64)]);\n")
    limit = 1200 * 1024**2

    def limit_small() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "cgdsl", "check", str(script)],
                          capture_output=True, text=True, env=_env(), timeout=300,
                          preexec_fn=limit_small)
    first = assert_located(proc.stderr, script, 1, proc.returncode)
    assert "GiB of memory are left" in first or "out of memory" in first, first


# ---------------------------------------------------------------------------------------
# Answers (not errors) that used to run away or fail: each script asserts its result, runs
# in a subprocess under a 3 GB address-space limit and must exit 0 with no traceback.

SURFACES = ("ROWS = [for (i = [0 : 3]) [for (j = [0 : 3]) [i, j, (i - 1.5) * (j - 1.5) / 4]]];"
            " B = bspline_surface(ROWS); S = catmull_clark(box_cage(), levels = 1);\n")
ANSWERS: dict[str, tuple[str, str]] = {
    # a surface against itself: one overlap, no curves, no isolated tangent points (the
    # subdivision cut it to the leaf depth everywhere: out of memory under 3 GB at
    # tol = 1e-4 after 20 s of CPU; the default tol ran past the fuzz's CPU limit)
    "tangent_points_self": (
        SURFACES + "t = tangent_points(B, B); assert(t == []);\n"
        "u = tangent_points(S, S, tol = 1e-4); assert(u == []);\n"
        "i = intersect(S, S, tol = 1e-4); assert(i == []);\n"
        "assert(interferes(S, S, tol = 1e-4) && interferes(B, B));\n", "coincide everywhere"),
    # fuzz (seed 5): mu = 1e-45 made the face matrices singular (LinAlgError); Theorem
    # 18.5.1 holds for every mu in (0, 1/2): the face limits are the face centroids
    "affine_frame_tiny_mu": (
        "v0 = affine_frame(cage = box_cage(), mu = 1e-45, levels = 1, tol = 1e-45);\n"
        "L = affine_frame_limits(box_cage(), 1e-308);\n"
        "assert(L == [[-0.5, 0, 0], [0.5, 0, 0], [0, -0.5, 0], [0, 0.5, 0], [0, 0, -0.5],"
        " [0, 0, 0.5]]);\n", ""),
}


@pytest.mark.parametrize("name", sorted(ANSWERS))
def test_former_runaways_answer_under_a_memory_limit(tmp_path: Path, name: str) -> None:
    body, word = ANSWERS[name]
    script = tmp_path / f"{name}.cg"
    script.write_text(body)
    limit = 3 * 1024**3

    def limit_3gb() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "cgdsl", "check", str(script)],
                          capture_output=True, text=True, env=_env(), cwd=tmp_path,
                          timeout=CASE_SECONDS * 3, preexec_fn=limit_3gb)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for bad in ("Traceback", "internal error", "RuntimeWarning", "error:"):
        assert bad not in proc.stderr, proc.stderr
    assert word in proc.stderr, proc.stderr


FAN = ("f = cage(concat([[0, 0, 0]], [for (k = [0 : 39]) [cos(9 * k), sin(9 * k), 0]]),"
       " [for (k = [0 : 39]) [0, 1 + k, 1 + (k + 1) % 40]]);\n")


def _cc_vertex_counts(v: int, e: int, f: int, corners: int, levels: int) -> list[int]:
    """Vertices after each Catmull-Clark step, by counting: a vertex per old vertex, edge
    and face; an edge per half of an old edge and per face corner (face point to edge
    point); a quad per face corner."""
    out = []
    for _ in range(levels):
        v, e, f, corners = v + e + f, 2 * e + corners, corners, 4 * corners
        out.append(v)
    return out


def test_catmull_clark_tol_is_refused_before_the_work(tmp_path: Path) -> None:
    # A valence-40 fan: the distance to the limit falls only ~1.5-fold per level (the
    # subdominant eigenvalue), so tol = 1e-3 needs level 9, over the 5,000,000-vertex
    # budget. It was refused only after refining to level 8 (1.97 M vertices, 2.3 GB,
    # ~10 s); now after 3 cheap levels. Under a 1.5 GB address-space limit the old
    # refinement ran out of memory; the refusal needs none of it.
    script = tmp_path / "fan.cg"
    script.write_text(FIRST + FAN + "v = catmull_clark(f, levels = 1, tol = 1e-3);\n")
    limit = 1536 * 1024**2

    def limit_small() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "cgdsl", "build", str(script), "-o",
                           str(out)], capture_output=True, text=True, env=_env(),
                          cwd=tmp_path, timeout=CASE_SECONDS * 3, preexec_fn=limit_small)
    first = assert_located(proc.stderr, script, 1, proc.returncode)
    counts = _cc_vertex_counts(41, 80, 40, 120, 9)  # 41 vertices, 80 edges, 40 triangles
    assert f"{script}:3:5: error:" in first, first
    assert f"after 3 levels ({counts[2]:,} vertices)" in first, first
    assert f"level 9 would have {counts[8]:,} vertices (budget 5,000,000)" in first, first
    assert counts[7] <= 5_000_000 < counts[8]  # level 8 fits: the old run got that far
    assert not out.exists() or not any(out.iterdir())
    # reachable tolerances are not refused by the prediction
    from cgdsl.eval.evaluator import evaluate_source

    names = evaluate_source(FAN + "v = catmull_clark(f, levels = 1, tol = 0.01);\n"
                            "b = catmull_clark(box_cage(), tol = 1e-4);\n").names
    assert names["v"].options["deviation"] <= 0.01
    assert names["b"].options["deviation"] <= 1e-4
