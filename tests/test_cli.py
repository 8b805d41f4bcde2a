"""The cgdsl command line: exit codes, messages, -D, all-or-nothing builds, determinism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import cgdsl
from cgdsl import cli

PART = """\
param size = 10;
b = cube([size, size, 4], center = true);
hole = translate([0, 0, -5]) cylinder(r = 2, h = 10);
part = b - hole;
echo("size", size);
assert(part.closed, "the part must be watertight");
export(part, "part.stl");
export(part, "part.3mf");
export(part, "part.step");
"""


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "cgdsl", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=300)


@pytest.fixture
def part(tmp_path: Path) -> Path:
    path = tmp_path / "part.cg"
    path.write_text(PART)
    return path


def test_version_and_usage_exit_codes() -> None:
    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"cgdsl {cgdsl.__version__}"
    assert run_cli().returncode == 2
    proc = run_cli("build")  # missing FILE
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_build_writes_exports_and_report(part: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = run_cli("build", str(part), "-o", str(out), "--report", str(out / "report.json"),
                   "-D", "size=12")
    assert proc.returncode == 0, proc.stderr
    assert f"{part}:5: echo: size 12" in proc.stdout
    assert sorted(p.name for p in out.iterdir()) == [
        "part.3mf", "part.step", "part.stl", "report.json"]
    report = json.loads((out / "report.json").read_text())
    [script] = report["scripts"]
    assert script["params"] == {"size": 12.0}
    assert [e["name"] for e in script["exports"]] == ["part.stl", "part.3mf", "part.step"]
    assert script["assertions"][0]["passed"] is True
    # the STL is a watertight solid of the expected size (independent reader: trimesh)
    import trimesh

    mesh = trimesh.load(out / "part.stl")
    assert mesh.is_watertight
    assert mesh.bounds[1][0] - mesh.bounds[0][0] == pytest.approx(12.0)


def test_build_is_byte_deterministic(part: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli.main(["build", str(part), "-o", str(a), "-q"]) == 0
    assert cli.main(["build", str(part), "-o", str(b), "-q"]) == 0
    for name in ("part.stl", "part.3mf", "part.step"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_syntax_error_exit_1_with_caret_and_no_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.cg"
    bad.write_text("x = 1;\ny = (2;\n")
    proc = run_cli("check", str(bad))
    assert proc.returncode == 1
    assert proc.stderr == (f"{bad}:2:7: error: unexpected `;`, expected `)`\n"
                           "    2 | y = (2;\n"
                           "      |       ^\n")


def test_failed_assertion_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "a.cg"
    f.write_text('assert(1 > 2, "nope");\n')
    assert cli.main(["check", str(f)]) == 1
    assert "error: assertion failed: nope" in capsys.readouterr().err


def test_check_reports_ok(part: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["check", str(part)]) == 0
    out = capsys.readouterr().out
    assert f"ok: {part} (1 assertion passed, 3 exports)" in out
    assert not list(part.parent.glob("*.stl"))  # check writes nothing


@pytest.mark.parametrize(
    "define, code, message",
    [
        ("size=12", 0, None),
        ("siz=12", 2, "error: -D siz: the script has no parameter `siz`"),
        ('size="big"', 2, "error: -D size: expected number like the default 10"),
        ("size", 2, "-D needs name=value"),
        ("9x=1", 2, "not a valid parameter name"),
        ("size=(", 2, "-D size=(: unexpected end of file"),
    ],
)
def test_define_overrides(part: Path, define: str, code: int, message: str | None,
                          capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["check", str(part), "-q", "-D", define]) == code
    if message:
        assert message in capsys.readouterr().err


def test_nothing_written_when_evaluation_fails(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "good.cg"
    good.write_text('export(cube(1), "good.stl");\n')
    bad = tmp_path / "bad.cg"
    bad.write_text('export(cube(1), "bad.stl");\nx = 1 / 0;\n')
    out = tmp_path / "out"
    assert cli.main(["build", str(good), str(bad), "-o", str(out)]) == 1
    assert not out.exists() or not any(out.iterdir())
    assert "nothing written" in capsys.readouterr().err


def test_nothing_written_when_an_export_fails(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "x.cg"
    # the first export is fine; the second cannot be written (a number is no mesh)
    f.write_text('export(cube(1), "a.stl");\nexport(3, "b.stl");\n')
    out = tmp_path / "out"
    assert cli.main(["build", str(f), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{f}:2:1: error:" in err and "nothing written" in err
    assert list(out.iterdir()) == []  # no partial files, no staging folder left behind


def test_two_scripts_exporting_the_same_name(tmp_path: Path) -> None:
    for n in ("a", "b"):
        (tmp_path / f"{n}.cg").write_text('export(cube(1), "same.stl");\n')
    out = tmp_path / "out"
    assert cli.main(["build", str(tmp_path / "a.cg"), str(tmp_path / "b.cg"), "-o",
                     str(out), "-q"]) == 1
    assert not (out / "same.stl").exists()


def test_define_shared_by_several_scripts(tmp_path: Path) -> None:
    (tmp_path / "a.cg").write_text('param w = 1;\nexport(cube(w), "a.stl");\n')
    (tmp_path / "b.cg").write_text('export(cube(2), "b.stl");\n')
    out = tmp_path / "out"
    args = ["build", str(tmp_path / "a.cg"), str(tmp_path / "b.cg"), "-o", str(out), "-q"]
    assert cli.main([*args, "-D", "w=3"]) == 0  # b.cg need not declare w
    assert cli.main([*args, "-D", "nobody=3"]) == 2


def test_internal_error_is_reported_without_traceback(
    monkeypatch: pytest.MonkeyPatch, part: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("CGDSL_DEBUG", raising=False)

    def explode(*args: object, **kw: object) -> None:
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(cli, "_cmd_check", explode)
    assert cli.main(["check", str(part)]) == 1
    err = capsys.readouterr().err
    assert "internal error: RuntimeError: simulated bug" in err and "Traceback" not in err


CUBE_OBJ = """\
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
f 1 4 3 2
f 5 6 7 8
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 8
"""


def _obj_vertices(path: Path) -> list[list[float]]:
    return [[float(x) for x in s.split()[1:4]] for s in path.read_text().splitlines()
            if s.startswith("v ")]


def _cube_level1_by_hand():
    """One Catmull-Clark step on the cube [0, 1]^3, from the rules written out: face
    points are face centres; an edge point averages the edge's ends and its two face
    points; a valence-3 vertex goes to (Q + 2 R) / 3 (Q: mean of face points, R: mean of
    edge midpoints), i.e. 5/9 of the way from the centre towards the corner."""
    import itertools

    import numpy as np

    c, h = 0.5, 0.5
    pts = []
    for axis in range(3):
        for sign in (-1, 1):
            e = np.zeros(3)
            e[axis] = sign
            pts.append(c + h * e)  # face centres
    for axis in range(3):  # edges parallel to `axis`
        others = [a for a in range(3) if a != axis]
        for s1, s2 in itertools.product((-1, 1), repeat=2):
            e = np.zeros(3)
            e[others[0]], e[others[1]] = s1, s2
            # (two corners: mean e, plus two face points e1, e2) / 4 = 3/4 e
            pts.append(c + h * 0.75 * e)
    for signs in itertools.product((-1, 1), repeat=3):
        pts.append(c + h * 5 / 9 * np.array(signs, dtype=float))
    return np.array(pts)


def _same_point_sets(got, want, tol: float = 1e-12) -> bool:
    import numpy as np
    from scipy.spatial import cKDTree

    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    if got.shape != want.shape:
        return False
    d, idx = cKDTree(want).query(got)
    return bool(d.max() <= tol and len(set(idx.tolist())) == len(want))


def test_subdivide_command(tmp_path: Path) -> None:
    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_OBJ)
    out = tmp_path / "cube_l1.obj"
    assert cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "1",
                     "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    n_v = sum(1 for s in lines if s.startswith("v "))
    n_f = sum(1 for s in lines if s.startswith("f "))
    # one Catmull-Clark step on a cube: V + E + F = 8 + 12 + 6 vertices, 4 quads per face
    assert (n_v, n_f) == (26, 24)
    assert _same_point_sets(_obj_vertices(out), _cube_level1_by_hand())


def _torus_cage(path: Path, n: int = 8, m: int = 6, R: float = 3.0, r: float = 1.0):
    """A closed regular quad torus cage (every vertex valence 4), written as OBJ;
    returns its (n, m, 3) control grid."""
    import numpy as np

    phi = 2 * np.pi * np.arange(n) / n
    theta = 2 * np.pi * np.arange(m) / m
    grid = np.stack([
        (R + r * np.cos(theta))[None, :] * np.cos(phi)[:, None],
        (R + r * np.cos(theta))[None, :] * np.sin(phi)[:, None],
        np.broadcast_to(r * np.sin(theta)[None, :], (n, m)),
    ], axis=-1)
    vid = lambda i, j: (i % n) * m + (j % m) + 1  # noqa: E731
    text = "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in grid.reshape(-1, 3).tolist())
    text += "".join(f"f {vid(i, j)} {vid(i, j + 1)} {vid(i + 1, j + 1)} {vid(i + 1, j)}\n"
                    for i in range(n) for j in range(m))
    path.write_text(text)
    return grid


def test_subdivide_limit_is_the_bicubic_bspline(tmp_path: Path) -> None:
    # On a regular closed quad cage the Catmull-Clark limit surface is the uniform bicubic
    # tensor-product B-spline of the cage (periodic in both directions): evaluate it with
    # scipy's cubic B-spline basis and compare with `--limit` after one level, whose
    # vertices sit at the integer and half-integer parameters.
    import numpy as np
    from scipy.interpolate import BSpline

    grid = _torus_cage(tmp_path / "torus.obj")
    n, m = grid.shape[:2]
    basis = BSpline.basis_element([-2.0, -1.0, 0.0, 1.0, 2.0], extrapolate=False)

    def surface(u: float, v: float) -> np.ndarray:
        out = np.zeros(3)
        for i in range(int(np.floor(u)) - 2, int(np.floor(u)) + 3):
            wu = np.nan_to_num(basis(u - i))
            for j in range(int(np.floor(v)) - 2, int(np.floor(v)) + 3):
                out += wu * np.nan_to_num(basis(v - j)) * grid[i % n, j % m]
        return out

    want = [surface(a / 2, b / 2) for a in range(2 * n) for b in range(2 * m)]
    out = tmp_path / "torus_limit.obj"
    assert cli.main(["subdivide", str(tmp_path / "torus.obj"), "--scheme", "catmull-clark",
                     "--levels", "1", "--limit", "-o", str(out)]) == 0
    assert _same_point_sets(_obj_vertices(out), want, tol=1e-12)
    # without --limit the vertices are the level-1 control points, off the surface
    plain = tmp_path / "torus_l1.obj"
    assert cli.main(["subdivide", str(tmp_path / "torus.obj"), "--scheme", "catmull-clark",
                     "--levels", "1", "-o", str(plain)]) == 0
    assert not _same_point_sets(_obj_vertices(plain), want, tol=1e-3)


def test_subdivide_boundary_edge_and_corner_keeps_corners(tmp_path: Path) -> None:
    # an open flat 3 x 3 grid of unit quads; its corner (0, 0) has valence 2
    vid = lambda i, j: 4 * j + i + 1  # noqa: E731
    text = "".join(f"v {i} {j} 0\n" for j in range(4) for i in range(4))
    text += "".join(f"f {vid(i, j)} {vid(i + 1, j)} {vid(i + 1, j + 1)} {vid(i, j + 1)}\n"
                    for j in range(3) for i in range(3))
    cage = tmp_path / "grid.obj"
    cage.write_text(text)

    def level1(boundary: str) -> list[list[float]]:
        out = tmp_path / f"grid_{boundary}.obj"
        assert cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "1",
                         "--boundary", boundary, "-o", str(out)]) == 0
        return _obj_vertices(out)

    def has(points: list[list[float]], p: tuple[float, float, float]) -> bool:
        return any(max(abs(a - b) for a, b in zip(q, p)) < 1e-12 for q in points)

    corner_kept = level1("edge-and-corner")
    smooth = level1("edge-only")
    # edge-and-corner: a valence-2 boundary vertex is a corner and stays put
    assert has(corner_kept, (0, 0, 0)) and has(corner_kept, (3, 3, 0))
    # edge-only: it follows the boundary curve's cubic B-spline rule
    # (P_prev + 6 P + P_next) / 8 with the neighbours (1, 0) and (0, 1)
    assert not has(smooth, (0, 0, 0)) and has(smooth, (1 / 8, 1 / 8, 0))
    # a boundary vertex of valence 3 moves by the same rule in both: (0 + 6 + 2) / 8 = 1
    assert has(smooth, (1, 0, 0)) and has(corner_kept, (1, 0, 0))
    assert len(smooth) == len(corner_kept) == 16 + 24 + 9


def test_subdivide_off_and_stl_round_trip(tmp_path: Path) -> None:
    import numpy as np
    import trimesh

    want = _cube_level1_by_hand()
    pts = np.array(_obj_vertices_text(CUBE_OBJ))
    faces = [[int(x) - 1 for x in s.split()[1:]] for s in CUBE_OBJ.splitlines()
             if s.startswith("f ")]
    off_in = tmp_path / "cube.off"
    off_in.write_text("OFF\n8 6 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in pts)
                      + "".join("4 " + " ".join(map(str, f)) + "\n" for f in faces))
    # OFF in, OFF out: the header's counts and the positions from the rules by hand
    off_out = tmp_path / "cube_l1.off"
    assert cli.main(["subdivide", str(off_in), "--scheme", "catmull-clark", "--levels", "1",
                     "-o", str(off_out)]) == 0
    body = [s for s in off_out.read_text().splitlines() if s.strip() and not s.startswith("#")]
    assert body[0].strip() == "OFF"
    nv, nf = (int(x) for x in body[1].split()[:2])
    assert (nv, nf) == (26, 24)
    verts = [[float(x) for x in s.split()[:3]] for s in body[2:2 + nv]]
    assert _same_point_sets(verts, want)
    assert all(s.split()[0] == "4" for s in body[2 + nv:2 + nv + nf])
    # OFF in, STL out: read back by trimesh (merging the STL's repeated corners)
    stl_out = tmp_path / "cube_l1.stl"
    assert cli.main(["subdivide", str(off_in), "--scheme", "catmull-clark", "--levels", "1",
                     "-o", str(stl_out)]) == 0
    mesh = trimesh.load(stl_out, force="mesh")
    assert len(mesh.faces) == 48 and mesh.is_watertight
    assert _same_point_sets(mesh.vertices, want, tol=1e-6)  # STL stores float32
    # STL in (the cube as 12 triangles), OFF out: one CC step gives V + E + F = 8 + 18 + 12
    # vertices and 3 quads per triangle; the face points are the triangle centroids
    tris = np.array([[f[0], f[k], f[k + 1]] for f in faces for k in (1, 2)])
    stl_in = tmp_path / "cube.stl"
    trimesh.Trimesh(pts, tris, process=False).export(stl_in)
    tri_out = tmp_path / "tri_l1.off"
    assert cli.main(["subdivide", str(stl_in), "--scheme", "catmull-clark", "--levels", "1",
                     "-o", str(tri_out)]) == 0
    body = [s for s in tri_out.read_text().splitlines() if s.strip() and not s.startswith("#")]
    nv, nf = (int(x) for x in body[1].split()[:2])
    assert (nv, nf) == (38, 36)
    verts = np.array([[float(x) for x in s.split()[:3]] for s in body[2:2 + nv]])
    centroids = pts[tris].mean(axis=1)
    d = np.min(np.linalg.norm(verts[None, :, :] - centroids[:, None, :], axis=2), axis=1)
    assert d.max() < 1e-6


def _obj_vertices_text(text: str) -> list[list[float]]:
    return [[float(x) for x in s.split()[1:4]] for s in text.splitlines() if s.startswith("v ")]


def test_subdivide_to_step_uses_tol_as_export_tolerance(tmp_path: Path) -> None:
    import numpy as np

    from cgdsl.geometry.step_faceted import read_step, shape_is_valid, shape_volume
    from cgdsl.kernel.subdivision.refine import refine_levels, subdivide_points
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_OBJ)
    out = tmp_path / "cube.step"
    tol = 0.01
    assert cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "0",
                     "--tol", str(tol), "-o", str(out)]) == 0
    shape = read_step(out)
    assert shape_is_valid(shape)
    # Independent reference: the volume of a fine Catmull-Clark refinement (level 6), whose
    # distance to the limit is far below tol; the STEP solid may differ by tol x area.
    lines = CUBE_OBJ.splitlines()
    pts = np.array([[float(x) for x in s.split()[1:4]] for s in lines if s.startswith("v ")])
    faces = [[int(x) - 1 for x in s.split()[1:]] for s in lines if s.startswith("f ")]
    steps = refine_levels(topology_from_faces(faces=faces), "catmull-clark", 6)
    fine_top, fine = steps[-1].topology, subdivide_points(steps, pts)
    tri = [(f[0], f[i], f[i + 1]) for f in fine_top.faces() for i in range(1, len(f) - 1)]
    a, b, c = (fine[[t[k] for t in tri]] for k in range(3))
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)
    area = float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() / 2)
    assert abs(shape_volume(shape) - volume) <= tol * area


def test_subdivide_usage_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_OBJ)
    code = cli.main(["subdivide", str(cage), "--scheme", "catmul-clark", "--levels", "1",
                     "-o", str(tmp_path / "o.obj")])
    assert code == 2
    assert "unknown scheme `catmul-clark`" in capsys.readouterr().err
    assert cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "1",
                     "--boundary", "sideways", "-o", str(tmp_path / "o.obj")]) == 2
    assert cli.main(["subdivide", str(tmp_path / "none.obj"), "--scheme", "catmull-clark",
                     "--levels", "1", "-o", str(tmp_path / "o.obj")]) in (1, 2)


def test_subdivide_help_lists_schemes() -> None:
    proc = run_cli("subdivide", "--help")
    assert proc.returncode == 0
    assert "schemes:" in proc.stdout
    listed = proc.stdout.split("schemes:", 1)[1].split()
    for name in ("catmull-clark", "doo-sabin", "affine-frame", "nu-catmull-clark",
                 "nu-doo-sabin"):
        assert name in listed, name


def test_python_api_run(part: Path, tmp_path: Path) -> None:
    result = cgdsl.run(part, params={"size": 8})
    assert [e.name for e in result.exports] == ["part.stl", "part.3mf", "part.step"]
    assert result.params == {"size": 8.0} and result.written == []
    assert [e.text for e in result.echoes] == ["size 8"]
    assert not list(tmp_path.glob("**/*.stl"))
    out = tmp_path / "api_out"
    result = cgdsl.run(part, out_dir=out)
    assert sorted(w["name"] for w in result.written) == ["part.3mf", "part.step", "part.stl"]
    assert (out / "part.stl").is_file()


def test_silent_on_stderr_when_not_a_terminal(part: Path, tmp_path: Path) -> None:
    proc = run_cli("build", str(part), "-o", str(tmp_path / "o"))
    assert proc.returncode == 0 and proc.stderr == ""


def test_progress_display_on_a_terminal(part: Path, tmp_path: Path) -> None:
    import pty

    master, slave = pty.openpty()
    try:
        env = dict(os.environ, COLUMNS="80", TERM="xterm")
        proc = subprocess.run(
            [sys.executable, "-m", "cgdsl", "build", str(part), "-o", str(tmp_path / "t")],
            stdout=subprocess.PIPE, stderr=slave, env=env, timeout=300)
        os.close(slave)
        slave = -1
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
    finally:
        if slave >= 0:
            os.close(slave)
        os.close(master)
    assert proc.returncode == 0
    shown = b"".join(chunks).decode("utf-8", "replace")
    assert "evaluating" in shown or "writing" in shown


def test_exporter_errors_point_at_the_export_call(tmp_path: Path) -> None:
    from cgdsl.errors import ExportError

    f = tmp_path / "opt.cg"
    f.write_text('p = cube(1);\nexport(p, "p.stl", colour = "red");\n')
    with pytest.raises(ExportError) as info:
        cgdsl.run(f, out_dir=tmp_path / "o")
    assert info.value.span is not None and info.value.span.line == 2
    assert not (tmp_path / "o" / "p.stl").exists()


def test_subdivide_option_checks_warnings_and_budget(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from cgdsl.eval.surfaces import SCHEMES

    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_OBJ)
    out = str(tmp_path / "o.obj")
    # the three schemes are always registered: no silent skips
    assert {"doo-sabin", "affine-frame", "catmull-clark"} <= set(SCHEMES)
    assert SCHEMES["doo-sabin"].options is not None
    assert cli.main(["subdivide", str(cage), "--scheme", "doo-sabin", "--levels", "1",
                     "--mu", "0.3", "-o", out]) == 2
    assert "does not take --mu" in capsys.readouterr().err
    # mu = 0.3 is outside the quasi-G1 region for a cube (valence 3): a warning, not
    # an error, rendered as `IN: warning: ...` (no Python warning line)
    assert cli.main(["subdivide", str(cage), "--scheme", "affine-frame", "--levels", "1",
                     "--mu", "0.3", "-o", out]) == 0
    err = capsys.readouterr().err
    assert f"{cage}: warning:" in err and "CgdslWarning" not in err
    # an absurd level count is refused before allocating (exit 1, no traceback)
    assert cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "40",
                     "-o", out]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err


def test_exports_into_subfolders_and_unwritable_output(tmp_path: Path) -> None:
    from cgdsl.errors import ExportError

    f = tmp_path / "sub.cg"
    f.write_text('export(cube(1), "parts/a/cube.stl");\n')
    result = cgdsl.run(f, out_dir=tmp_path / "o")
    assert (tmp_path / "o" / "parts" / "a" / "cube.stl").is_file()
    assert [p.name for p in (tmp_path / "o").iterdir()] == ["parts"]  # no staging left
    assert result.written[0]["name"] == "parts/a/cube.stl"
    blocker = tmp_path / "file_not_dir"
    blocker.write_text("x")
    with pytest.raises(ExportError, match="cannot create the output folder"):
        cgdsl.run(f, out_dir=blocker)


def test_output_piped_into_a_closed_reader(tmp_path: Path) -> None:
    f = tmp_path / "many.cg"
    f.write_text("x = [for (i = [0:20000]) echo(i)];\n")
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    proc = subprocess.Popen([sys.executable, "-m", "cgdsl", "check", str(f)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.read(100)
    proc.stdout.close()  # like `cgdsl check ... | head -1`
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0
    assert "internal error" not in err and "Traceback" not in err


def test_max_steps_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "loop.cg"
    f.write_text("x = [for (i = [0 : 999]) i * i];\n")
    assert cli.main(["check", "-q", str(f), "--max-steps", "100"]) == 1
    assert "evaluation step budget exhausted (100 steps)" in capsys.readouterr().err
    assert cli.main(["check", "-q", str(f), "--max-steps", "100000"]) == 0
    assert cli.main(["check", "-q", str(f), "--max-steps", "0"]) == 2
    with pytest.raises(Exception, match="step budget"):
        cgdsl.run(f, max_steps=100)


def test_subdivide_step_faceted_fallback(tmp_path: Path) -> None:
    """A 40-valent fan has no exact STEP form: exit 1 with the reason, or, with
    --faceted-fallback, a valid faceted solid of the refined mesh."""
    import numpy as np

    from cgdsl.geometry.step_faceted import read_step, shape_is_valid

    n = 40
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.vstack([np.c_[np.cos(ang), np.sin(ang), np.zeros(n)], [0, 0, 1], [0, 0, -1]])
    faces = [[i, (i + 1) % n, n] for i in range(n)] + [[(i + 1) % n, i, n + 1] for i in range(n)]
    cage = tmp_path / "fan.obj"
    cage.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in pts)
                    + "".join("f " + " ".join(str(i + 1) for i in f) + "\n" for f in faces))
    out = tmp_path / "fan.step"
    base = ["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "2", "-o", str(out)]
    assert cli.main(base) == 1 and not out.exists()
    assert cli.main([*base, "--faceted-fallback"]) == 0
    assert shape_is_valid(read_step(out))
