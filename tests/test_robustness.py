"""Robustness of the whole chain against bad input: every builtin, every member, the CLI.

Facts checked (the issues' "Errors" and "Bad input" clauses): every error a user can
cause is reported as ``FILE:LINE:COL: error: message`` with the source line and a caret
(or, for cage files given to ``cgdsl subdivide``, with the file and line), exit code 1
(2 for command-line mistakes), no Python traceback, no "internal error", no hang, no
memory exhaustion, and nothing written when the run fails. A success must not smuggle
NaN or infinite coordinates into geometry.

The builtin sweep (`tests/robustness_cases.py`) is generated from the registry, so new
builtins are covered without editing this file; it runs in two worker processes
(sharded, address space limited to 4 GB) that evaluate each case in-process with an
alarm against hangs. The CLI is exercised in subprocesses for a sample of cases.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests import robustness_cases as rc

ROOT = Path(__file__).resolve().parent.parent
MEMORY_LIMIT = 4 * 1024**3
N_SHARDS = 2
# A whole shard may take this long before the sweep counts as hung (far above its run
# time; per case the worker's alarm fires after rc.CASE_TIMEOUT seconds).
SHARD_TIMEOUT = 900

# Cases whose fix belongs to an area whose owner was still at work when this test was
# written; they are listed in the robustness report instead of being presented as
# covered. Each entry is a label prefix of tests/robustness_cases.py.
KNOWN_GAPS: dict[str, str] = {}


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _known_gap(label: str) -> bool:
    return any(label.startswith(prefix) for prefix in KNOWN_GAPS)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """Run every case in N_SHARDS worker processes; returns all records."""
    folder = tmp_path_factory.mktemp("sweep")
    procs = []
    for shard in range(N_SHARDS):
        out = open(folder / f"out{shard}.jsonl", "w")  # noqa: SIM115  (closed below)
        err = open(folder / f"err{shard}.jsonl", "w")  # noqa: SIM115
        proc = subprocess.Popen(
            [sys.executable, "-m", "tests.robustness_cases", str(shard), str(N_SHARDS),
             str(folder / f"w{shard}")],
            stdout=out, stderr=err, cwd=ROOT, env=_env(), preexec_fn=_limit_memory)
        procs.append((proc, out, err))
    records: list[dict] = []
    registered: set[str] = set()
    for shard, (proc, out, err) in enumerate(procs):
        try:
            code = proc.wait(timeout=SHARD_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
        out.close()
        err.close()
        lines = (folder / f"out{shard}.jsonl").read_text().splitlines()
        records.extend(r for r in map(json.loads, lines) if "builtins" not in r)
        registered.update(*(r["builtins"] for r in map(json.loads, lines) if "builtins" in r))
        if code != 0:
            # the worker died (memory limit, segfault, shard timeout): blame the running case
            begun = [json.loads(line) for line in
                     (folder / f"err{shard}.jsonl").read_text().splitlines()
                     if line.startswith('{"begin"')]
            done = {r["label"] for r in records}
            running = [b for b in begun if b["begin"] not in done]
            label = running[-1]["begin"] if running else f"shard {shard}"
            script = running[-1]["script"] if running else ""
            records.append({"label": label, "script": script, "outcome": "worker died",
                            "detail": f"exit code {code}"})
    SWEEP_BUILTINS.update(registered)
    return records


# The builtins the sweep's workers registered (filled by the fixture).
SWEEP_BUILTINS: set[str] = set()


def test_sweep_covers_every_builtin(sweep: list[dict]) -> None:
    # the workers' registry, not this process's (tests here register test-only builtins)
    assert {"chaikin", "catmull_clark", "intersect", "cube", "net", "knots"} <= SWEEP_BUILTINS
    covered = {r["label"].split(":")[0] for r in sweep}
    missing = sorted(SWEEP_BUILTINS - covered)
    assert not missing, f"builtins without cases: {missing}"
    assert len(sweep) > 5000  # every parameter of every builtin, many values each


def test_every_bad_input_is_a_clean_error_or_a_valid_result(sweep: list[dict]) -> None:
    failures = [r for r in sweep
                if r["outcome"] not in ("ok", "error") and not _known_gap(r["label"])]
    lines = [f"{r['outcome']}: {r['label']}\n    {(r['script'].splitlines() or [''])[-1]}\n    "
             + (r.get("detail") or "").split("\n")[0][:300] for r in failures]
    assert not failures, f"{len(failures)} cases failed:\n" + "\n".join(lines[:60])


def test_valid_calls_succeed(sweep: list[dict]) -> None:
    # the base calls must be valid, else the sweep would test only argument parsing
    # (only the hand-written ones: arguments derived from annotations may be invalid)
    failed = [r for r in sweep if r["label"].endswith(": valid call")
              and r["label"].split(":")[0] in rc.BASE_ARGS
              and r["label"].split(":")[0] != "error" and r["outcome"] != "ok"]
    assert not failed, [(r["label"], (r.get("detail") or "")[:200]) for r in failed]


def test_known_gaps_still_fail(sweep: list[dict]) -> None:
    # a gap that got fixed must leave the list (so the list stays honest)
    for prefix in KNOWN_GAPS:
        matching = [r for r in sweep if r["label"].startswith(prefix)]
        assert matching, f"no case matches the known gap {prefix!r}"
        assert any(r["outcome"] not in ("ok", "error") for r in matching), (
            f"{prefix!r} passes now: remove it from KNOWN_GAPS")


# ---------------------------------------------------------------------------------------
# The CLI: a few runs in subprocesses (what a user sees, exit codes included), the many
# broken inputs through cgdsl.cli.main in-process (same code path, no start-up cost)


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cgdsl", *args], capture_output=True,
                          text=True, cwd=cwd, env=_env(), timeout=300,
                          preexec_fn=_limit_memory)


@dataclass
class Ran:
    returncode: int
    stdout: str
    stderr: str


def cli_here(capsys: pytest.CaptureFixture[str], *args: str) -> Ran:
    from cgdsl import cli as cli_module

    capsys.readouterr()
    code = cli_module.main(list(args))
    captured = capsys.readouterr()
    return Ran(code, captured.out, captured.err)


def assert_clean(proc: subprocess.CompletedProcess[str] | Ran, code: int) -> None:
    text = proc.stdout + proc.stderr
    assert proc.returncode == code, (proc.returncode, text)
    assert "Traceback" not in text, text
    assert "internal error" not in text, text


# Script errors, each checked through `cgdsl check` (all in one subprocess).
CLI_SCRIPTS = {
    "syntax.cg": "x = ;\n",
    "unknown.cg": "x = widht * 2;\n",
    "type.cg": "b = cube(size = \"big\");\n",
    "levels.cg": "c = box_cage();\ns = catmull_clark(c, levels = 1e9);\n",
    "inf.cg": "p = polygon([[0, 0], [INF, 0], [1, 1]]);\nq = chaikin(p, levels = 2);\n",
    "open_boolean.cg": "t = polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]);\n"
                       "r = cube(1) - t;\n",
    "recursion.cg": "function f(x) = f(x + 1);\ny = f(0);\n",
    "assert.cg": "assert(1 > 2, \"one is not more than two\");\n",
    "missing_mesh.cg": "m = import_mesh(\"nope.obj\");\n",
    "warning_loop.cg": "b = cut_bound([[0, 0, 0], [1e300, 0, 0], [0, 1e300, 0]]);\n"
                       "assert(false, \"stop\");\n",
}


def _error_block(stderr: str, script: Path) -> list[str]:
    lines = stderr.split("\n")
    starts = [i for i, line in enumerate(lines) if line.startswith(f"{script}:")
              and ": error: " in line]
    assert starts, f"no error for {script} in:\n{stderr}"
    return lines[starts[0]:starts[0] + 3]


def test_check_reports_every_script_error_at_its_place(tmp_path: Path) -> None:
    scripts = []
    for name, text in sorted(CLI_SCRIPTS.items()):
        script = tmp_path / name
        script.write_text(text)
        scripts.append(script)
    proc = cli("check", *map(str, scripts))
    assert_clean(proc, 1)
    for script in scripts:
        head, source, caret = _error_block(proc.stderr, script)
        _file, lineno, col = head.split(": error: ")[0].rsplit(":", 2)
        assert lineno.isdigit() and col.isdigit(), head
        assert "|" in source and "^" in caret, (head, source, caret)


@pytest.mark.parametrize("name", sorted(CLI_SCRIPTS))
def test_check_exit_code_per_script(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                    name: str) -> None:
    script = tmp_path / name
    script.write_text(CLI_SCRIPTS[name])
    ran = cli_here(capsys, "check", str(script))
    assert_clean(ran, 1)
    _error_block(ran.stderr, script)


def test_build_failure_writes_nothing(tmp_path: Path) -> None:
    good = tmp_path / "good.cg"
    good.write_text("export(cube(1), \"good.stl\");\n")
    bad = tmp_path / "bad.cg"
    bad.write_text("export(cube(2), \"bad.stl\");\nx = catmull_clark(box_cage(), levels = 99);\n")
    out = tmp_path / "out"
    proc = cli("build", str(good), str(bad), "-o", str(out))
    assert_clean(proc, 1)
    assert proc.stderr.startswith(f"{bad}:2:"), proc.stderr
    assert not out.exists() or not any(out.iterdir())


def test_build_export_failure_writes_nothing(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    # the error arises at export (an unknown format, an open mesh as a STEP solid): no
    # half-written file and no partial set of files may remain
    out = tmp_path / "out"
    for second in ('export(cube(1), "c.nope");',
                   'export(polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]), '
                   '"open.step");',
                   'export(cube(1), "a.stl");'):
        script = tmp_path / "exports.cg"
        script.write_text(f'export(cube(1), "a.stl");\n{second}\n')
        ran = cli_here(capsys, "build", str(script), "-o", str(out))
        assert_clean(ran, 1)
        assert ran.stderr.startswith(f"{script}:2:"), ran.stderr
        assert not out.exists() or not any(out.iterdir()), list(out.iterdir())


def test_usage_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert_clean(cli("frobnicate"), 2)
    script = tmp_path / "p.cg"
    script.write_text("param width = 60;\nparam holes = true;\nparam size = [1, 2];\n"
                      "assert(width > 0);\n")
    for args in (["frobnicate"], ["check", "--no-such-flag", str(script)], ["check"],
                 ["check", str(script), "-D", "width=true"],
                 ["check", str(script), "-D", "holes=1"],
                 ["check", str(script), "-D", "size=[1, 2, 3]"],
                 ["check", str(script), "-D", "width=INF - INF"],
                 ["check", str(script), "-D", "width=(((("],
                 ["check", str(script), "-D", "width=1/0"],
                 ["check", str(script), "-D", "widht=3"],
                 ["check", str(script), "-D", "=3"],
                 ["check", str(script), "-D", "width"],
                 ["subdivide", str(script), "--scheme", "catmull-clark", "--levels", "x",
                  "-o", str(tmp_path / "x.obj")],
                 ["subdivide", str(script), "--scheme", "no-such", "--levels", "1",
                  "-o", str(tmp_path / "x.obj")],
                 ["subdivide", str(script), "--scheme", "catmull-clark", "--levels", "-1",
                  "-o", str(tmp_path / "x.obj")]):
        ran = cli_here(capsys, *args)
        assert_clean(ran, 2)
        assert ran.stderr.strip(), args
    assert not (tmp_path / "x.obj").exists()


def test_missing_input_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert_clean(cli_here(capsys, "check", str(tmp_path / "nope.cg")), 1)
    out = tmp_path / "o.obj"
    ran = cli_here(capsys, "subdivide", str(tmp_path / "nope.obj"), "--scheme",
                   "catmull-clark", "--levels", "1", "-o", str(out))
    assert_clean(ran, 1)
    assert not out.exists()


CUBE_V = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n")
CUBE_F = "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
BROKEN_CAGES = {
    "bad_index.obj": CUBE_V + "f 1 2 99\n",
    "zero_index.obj": CUBE_V + "f 0 1 2\n",
    "nan.obj": CUBE_V.replace("v 1 1 1", "v 1 nan 1") + CUBE_F,
    "inf.obj": CUBE_V.replace("v 1 1 1", "v 1 inf 1") + CUBE_F,
    "zero_weight.obj": CUBE_V.replace("v 1 1 1", "v 1 1 1 0") + CUBE_F,
    "text.obj": CUBE_V.replace("v 1 1 1", "v 1 one 1") + CUBE_F,
    "nonmanifold.obj": CUBE_V + "v 0 -1 0\nv 0 0 -1\n" + CUBE_F + "f 1 2 9\nf 2 1 10\n",
    "degenerate.obj": CUBE_V + "f 1 1 2\n",
    "crease_missing_edge.obj": CUBE_V + CUBE_F + "t crease 2/1/0 0 6 10\n",
    "crease_bad_vertex.obj": CUBE_V + CUBE_F + "t crease 2/1/0 0 99 10\n",
    "corner_bad_vertex.obj": CUBE_V + CUBE_F + "t corner 1/1/0 99 10\n",
    "crease_negative.obj": CUBE_V + CUBE_F + "t crease 2/1/0 0 1 -3\n",
    "no_faces.obj": CUBE_V,
    "empty.obj": "",
    "binary.obj": "\x00\x01\x02garbage\xff",
    "bad_count.off": "OFF\n8 1 0\n0 0 0\n1 0 0\n",
    "bad_index.off": "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
    "nan.off": "OFF\n3 1 0\n0 0 nan\n1 0 0\n0 1 0\n3 0 1 2\n",
    "huge_count.off": "OFF\n999999999999 999999999999 0\n0 0 0\n",
    "truncated.stl": "solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0\n",
}


def test_subdivide_refuses_a_broken_cage_in_a_subprocess(tmp_path: Path) -> None:
    cage = tmp_path / "nan.obj"
    cage.write_text(BROKEN_CAGES["nan.obj"])
    out = tmp_path / "out.obj"
    proc = cli("subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "2",
               "-o", str(out))
    assert_clean(proc, 1)
    assert "error" in proc.stderr and "nan.obj" in proc.stderr, proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("name", sorted(BROKEN_CAGES))
def test_subdivide_refuses_broken_cages(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        name: str) -> None:
    cage = tmp_path / name
    cage.write_bytes(BROKEN_CAGES[name].encode("latin-1"))
    out = tmp_path / "out.obj"
    ran = cli_here(capsys, "subdivide", str(cage), "--scheme", "catmull-clark", "--levels",
                   "2", "-o", str(out))
    assert_clean(ran, 1)
    assert "error" in ran.stderr and name in ran.stderr, ran.stderr
    assert not out.exists()


@pytest.mark.parametrize("scheme", ["catmull-clark", "doo-sabin", "affine-frame",
                                    "nu-catmull-clark", "nu-doo-sabin"])
def test_subdivide_refuses_huge_levels(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       scheme: str) -> None:
    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_V + CUBE_F)
    out = tmp_path / "out.stl"
    for levels in ("1000000000", "60"):
        ran = cli_here(capsys, "subdivide", str(cage), "--scheme", scheme, "--levels", levels,
                       "-o", str(out))
        assert_clean(ran, 1)
        assert "error" in ran.stderr
        assert not out.exists()


def test_subdivide_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_V + CUBE_F)
    out = tmp_path / "out.obj"
    knots = tmp_path / "knots.json"
    for text in ('{"0,7": 2}', '{"0,1": -1}', '{"0,1": "x"}', "[1, 2", '{"a,b": 1}',
                 '{"0,1": NaN}', '{"0,1": Infinity}', "[]", "3"):
        knots.write_text(text)
        ran = cli_here(capsys, "subdivide", str(cage), "--scheme", "nu-catmull-clark",
                       "--levels", "1", "--knots", str(knots), "-o", str(out))
        assert ran.returncode in (1, 2), (text, ran.stderr)
        assert_clean(ran, ran.returncode)
        assert not out.exists(), text
    for args in (["--mu", "-1"], ["--mu", "nan"], ["--mu", "inf"], ["--mu", "0.5"]):
        ran = cli_here(capsys, "subdivide", str(cage), "--scheme", "affine-frame", "--levels",
                       "1", *args, "-o", str(out))
        assert ran.returncode in (1, 2), (args, ran.stderr)
        assert_clean(ran, ran.returncode)
        assert not out.exists(), args
    for args in (["--tol", "0"], ["--tol", "-1"], ["--tol", "nan"]):
        ran = cli_here(capsys, "subdivide", str(cage), "--scheme", "catmull-clark",
                       "--levels", "1", *args, "-o", str(out))
        assert ran.returncode in (0, 1, 2), (args, ran.stderr)
        assert_clean(ran, ran.returncode)
        assert ran.returncode == 0 or not out.exists(), args
        out.unlink(missing_ok=True)
    bad_out = tmp_path / "out.nope"
    ran = cli_here(capsys, "subdivide", str(cage), "--scheme", "catmull-clark", "--levels",
                   "1", "-o", str(bad_out))
    assert ran.returncode in (1, 2)
    assert_clean(ran, ran.returncode)
    assert not bad_out.exists()


def test_build_with_an_unwritable_report_writes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    script = tmp_path / "ok.cg"
    script.write_text('export(cube(1), "a.stl");\n')
    out = tmp_path / "out"
    for report in ("/proc/report.json", str(out), str(tmp_path)):
        ran = cli_here(capsys, "build", str(script), "-o", str(out), "--report", report)
        assert_clean(ran, 2)
        assert "--report" in ran.stderr
        assert not out.exists() or not any(out.iterdir())


# Source texts the parser and evaluator must refuse (or accept) without a traceback.
ODD_SOURCES = {
    "deep_list.cg": ("x = " + "[" * 50_000 + "1" + "]" * 50_000 + ";\n").encode(),
    "deep_negation.cg": ("x = " + "-" * 50_000 + "1;\n").encode(),
    "nul.cg": b"x = 1;\x00\ny = 2;\n",
    "bad_utf8.cg": b"x = \xff\xfe 1;\n",
    "unterminated_string.cg": b'x = "abc;\n',
    "unterminated_comment.cg": b"x = 1; /* never closed\n",
    "bad_escape.cg": b'x = "a\\q";\n',
    "self_application.cg": b"f = x -> x(x);\ny = f(f);\n",
    "step_budget.cg": b"function f(n) = n == 0 ? 0 : f(n - 1) + f(n - 1);\ny = f(40);\n",
    "list_budget.cg": b"y = [for (i = [0:1999]) for (j = [0:1999]) i];\n",
}


@pytest.mark.parametrize("name", sorted(ODD_SOURCES))
def test_odd_sources_are_clean_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      name: str) -> None:
    script = tmp_path / name
    script.write_bytes(ODD_SOURCES[name])
    ran = cli_here(capsys, "check", str(script))
    assert_clean(ran, 1)
    head = ran.stderr.split("\n")[0]
    assert head.startswith(f"{script}:") and ": error: " in head, ran.stderr[:300]


# ---------------------------------------------------------------------------------------
# The Python API and the kernel entry points, below the language


def test_python_api_refuses_nan_parameters(tmp_path: Path) -> None:
    import cgdsl
    from cgdsl.eval.evaluator import ParamError

    script = tmp_path / "p.cg"
    script.write_text("param w = 1;\nparam v = [1, 2];\nc = cube(w);\n")
    for params in ({"w": float("nan")}, {"v": [1.0, float("nan")]}):
        with pytest.raises(ParamError, match="NaN"):
            cgdsl.run(script, params=params)
    assert cgdsl.run(script, params={"w": 2.0}).params["w"] == 2.0


CUBE_FACES = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
CUBE_POINTS = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1],
               [0, 1, 1]]


@pytest.mark.parametrize("faces", [[[0.5, 1, 2]], [[0, 1, 2], [0, 2, float("inf")]],
                                   [[0, 1, 2], [2, 1, 1e300]], [[0, 1]], [[0, 0, 1]],
                                   [[-1, 0, 1]], [], [[0, 1, 2], [0, 1, 2]],
                                   [[0, 1, 2], [0, 1, 3], [0, 1, 4]], [["a", 1, 2]]])
def test_topology_refuses_bad_faces(faces: list) -> None:
    from cgdsl.errors import TopologyError
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    with pytest.raises(TopologyError):
        topology_from_faces(faces=faces)


@pytest.mark.parametrize("scheme", ["catmull-clark", "doo-sabin", "affine-frame",
                                    "nu-catmull-clark", "nu-doo-sabin"])
def test_schemes_refuse_broken_cages_built_in_python(scheme: str) -> None:
    import numpy as np

    import cgdsl.eval.builtins  # noqa: F401  (registers the schemes)
    from cgdsl.errors import KernelError
    from cgdsl.eval import surfaces
    from cgdsl.kernel.subdivision.topology import topology_from_faces
    from cgdsl.model import ControlMesh, frozen_array

    topology = topology_from_faces(faces=CUBE_FACES)
    points = np.array(CUBE_POINTS, dtype=np.float64)
    with_nan = points.copy()
    with_nan[3, 1] = np.nan
    broken = [
        ControlMesh(vertices=frozen_array(with_nan), topology=topology),
        ControlMesh(vertices=frozen_array(points[:, :2]), topology=topology),
        ControlMesh(vertices=frozen_array(points[:5]), topology=topology),
        ControlMesh(vertices=frozen_array(points), topology=topology,
                    weights=frozen_array(np.r_[0.0, np.ones(7)])),
        ControlMesh(vertices=frozen_array(points), topology=topology,
                    weights=frozen_array(np.r_[np.nan, np.ones(7)])),
        ControlMesh(vertices=frozen_array(points), topology=topology,
                    crease_edges=frozen_array(np.array([[0, 6]]), np.int64),
                    crease_sharpness=frozen_array(np.array([1.0]))),
    ]
    if scheme.startswith("nu-"):
        broken.append(ControlMesh(vertices=frozen_array(points), topology=topology,
                                  knot_intervals={"edge": np.r_[np.nan, np.ones(11)]}))
    for cage in broken:
        with pytest.raises(KernelError):
            surfaces.subdivide(cage, scheme, 1)
    with pytest.raises(KernelError):
        surfaces.subdivide(ControlMesh(vertices=frozen_array(points), topology=topology),
                           scheme, 10**9)


def test_a_python_warning_inside_a_builtin_does_not_hang() -> None:
    # Re-emitting a non-cgdsl warning while still recording appended to the list being
    # looped over: any numpy RuntimeWarning inside a builtin hung the evaluator.
    import signal
    import warnings

    from cgdsl.errors import CgdslWarning
    from cgdsl.eval.evaluator import Interpreter
    from cgdsl.eval.registry import BuiltinFunction, Ctx

    def noisy(ctx: Ctx, x: float) -> float:
        warnings.warn("overflow encountered (a stand-in for numpy)", RuntimeWarning,
                      stacklevel=2)
        warnings.warn("outside the G1 region (a stand-in)", CgdslWarning, stacklevel=2)
        return 2 * x

    def on_alarm(signum: int, frame: object) -> None:
        raise TimeoutError("the builtin call did not return: the warning loop hangs")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(20)
    try:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            interp = Interpreter({"noisy": BuiltinFunction("noisy", noisy)})
            result = interp.run_source("param noisy = undef;\ny = noisy(3);\n", "w.cg")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert result.names["y"] == 6
    # the cgdsl warning is reported at the call, the Python one passed on once
    assert [w.message for w in result.warnings] == [
        "noisy(): outside the G1 region (a stand-in)"]
    assert sum(issubclass(w.category, RuntimeWarning) for w in seen) == 1


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_build_stopped_while_writing_leaves_nothing(tmp_path: Path, sig: str) -> None:
    import signal
    import time

    script = tmp_path / "big.cg"
    script.write_text('export(cube(1), "a.stl");\n'
                      "s = catmull_clark(box_cage(), levels = 8);\n"
                      'export(s, "big.stl");\nexport(s, "big.obj");\nexport(s, "big.3mf");\n')
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "cgdsl", "build", str(script), "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
        # default SIGINT handling even when the test runner ignores it
        preexec_fn=lambda: (signal.signal(signal.SIGINT, signal.SIG_DFL), _limit_memory()))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.is_dir() and any(p.name.startswith(".cgdsl-staging-") for p in out.iterdir()):
            break  # the writing has begun
        time.sleep(0.005)
    assert proc.poll() is None, "the build ended before it could be stopped while writing"
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == (143 if sig == "SIGTERM" else 130), err
    assert "Traceback" not in err
    assert not any(out.iterdir()), sorted(p.name for p in out.iterdir())
