"""``cgdsl build``/``check`` options as OpenSCAD users type them (cgdsl/cli_build.py).

Every written file is read back by trimesh (an independent STL/OFF reader) and compared
with analytic volumes and boxes; reports and dependency files are parsed as JSON / make
syntax.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

BOX = """\
param w = 2;
param label = "box";
part = cube([w, 3, 4]);
echo("w", w);
export(part, "box.stl");
"""

TWO = """\
a = cube([1, 2, 3]);
b = translate([10, 0, 0]) cube(2);
export(a, "a.stl");
export(b, "b.off");
"""


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[bytes]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "cgdsl", *args], capture_output=True,
                          cwd=cwd, env=env, timeout=300)


def volume_and_box(data: bytes, file_type: str) -> tuple[float, list[list[float]]]:
    mesh = trimesh.load(io.BytesIO(data), file_type=file_type)
    return float(mesh.volume), mesh.bounds.tolist()


@pytest.fixture
def box(tmp_path: Path) -> Path:
    path = tmp_path / "box.cg"
    path.write_text(BOX)
    return path


def test_o_with_extension_is_a_file(box: Path, tmp_path: Path) -> None:
    out = tmp_path / "sub" / "part.stl"
    proc = run_cli("build", str(box), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.is_file()  # not a folder `part.stl/` as before
    vol, bounds = volume_and_box(out.read_bytes(), "stl")
    assert vol == pytest.approx(24.0)
    assert bounds == [[0, 0, 0], [2, 3, 4]]
    assert sorted(p.name for p in out.parent.iterdir()) == ["part.stl"]  # no staging left


def test_o_folder_forms(box: Path, tmp_path: Path) -> None:
    for out in (tmp_path / "plain", f"{tmp_path / 'dotted.d'}/"):
        proc = run_cli("build", str(box), "-o", str(out))
        assert proc.returncode == 0, proc.stderr
        assert (Path(out) / "box.stl").is_file()


def test_o_file_picks_the_export_of_its_format(tmp_path: Path) -> None:
    script = tmp_path / "two.cg"
    script.write_text(TWO)
    proc = run_cli("build", str(script), "-o", str(tmp_path / "x.off"))
    assert proc.returncode == 0, proc.stderr
    vol, bounds = volume_and_box((tmp_path / "x.off").read_bytes(), "off")
    assert vol == pytest.approx(8.0) and bounds == [[10, 0, 0], [12, 2, 2]]
    # two exports and a format that matches neither: a usage error naming them
    proc = run_cli("build", str(script), "-o", str(tmp_path / "x.obj"))
    assert proc.returncode == 2
    assert b"a.stl, b.off" in proc.stderr and not (tmp_path / "x.obj").exists()


def test_o_dash_writes_stdout(box: Path) -> None:
    proc = run_cli("build", str(box), "-o", "-")
    assert proc.returncode == 0, proc.stderr
    vol, bounds = volume_and_box(proc.stdout, "stl")
    assert vol == pytest.approx(24.0) and bounds[1] == [2, 3, 4]
    assert b"echo: w 2" in proc.stderr  # echo moved off stdout


def test_export_format(box: Path, tmp_path: Path) -> None:
    proc = run_cli("build", str(box), "-o", "-", "--export-format", "off")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(b"OFF")
    vol, _ = volume_and_box(proc.stdout, "off")
    assert vol == pytest.approx(24.0)
    out = tmp_path / "part.model"
    proc = run_cli("build", str(box), "-o", str(out), "--export-format", "binstl")
    assert proc.returncode == 0, proc.stderr
    assert volume_and_box(out.read_bytes(), "stl")[0] == pytest.approx(24.0)
    proc = run_cli("build", str(box), "-o", str(tmp_path / "dir"), "--export-format", "stl")
    assert proc.returncode == 2 and b"--export-format needs -o FILE" in proc.stderr
    proc = run_cli("build", str(box), "-o", "-", "--export-format", "pdf")
    assert proc.returncode == 2


def test_customizer_parameter_sets(box: Path, tmp_path: Path) -> None:
    params = tmp_path / "box.json"
    params.write_text(json.dumps({
        "parameterSets": {"wide": {"w": "5", "label": "10"}, "bad": {"w": "true"}},
        "fileFormatVersion": "1"}))
    report = tmp_path / "r.json"
    proc = run_cli("build", str(box), "-p", str(params), "-P", "wide", "-o",
                   str(tmp_path / "p.stl"), "--report", str(report))
    assert proc.returncode == 0, proc.stderr
    assert volume_and_box((tmp_path / "p.stl").read_bytes(), "stl")[0] == pytest.approx(60.0)
    [script] = json.loads(report.read_text())["scripts"]
    # integers stay integers; a string parameter takes the text as it is
    assert script["params"] == {"w": 5, "label": "10"}
    assert isinstance(script["params"]["w"], int)
    # -D wins over the set
    proc = run_cli("build", str(box), "-p", str(params), "-P", "wide", "-D", "w=1",
                   "-o", str(tmp_path / "q.stl"))
    assert volume_and_box((tmp_path / "q.stl").read_bytes(), "stl")[0] == pytest.approx(12.0)
    proc = run_cli("build", str(box), "-p", str(params), "-P", "nope", "-o", str(tmp_path))
    assert proc.returncode == 2 and b"'wide'" in proc.stderr
    proc = run_cli("build", str(box), "-p", str(params), "-P", "bad", "-o", str(tmp_path))
    assert proc.returncode == 2 and b"expected number" in proc.stderr
    proc = run_cli("check", str(box), "-p", str(params), "-P", "wide")
    assert proc.returncode == 0 and b"echo: w 5" in proc.stdout


def test_openscad_example_parameter_file_reads(tmp_path: Path) -> None:
    """OpenSCAD's own Customizer file for candleStand (if installed) has the documented form."""
    from cgdsl.cli_build import customizer_defines

    path = Path("/usr/share/openscad/examples/Parametric/candleStand.json")
    if not path.exists():
        pytest.skip("openscad examples not installed")
    values = customizer_defines(path, "small")
    assert values["count"] == "7" and values["centerCandle"] == "true"


def test_dependency_file(tmp_path: Path) -> None:
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "parts.cg").write_text("function size() = 2;\n")
    trimesh.creation.box(extents=[1, 1, 1]).export(tmp_path / "cage mesh.stl")
    script = tmp_path / "main.cg"
    script.write_text('import "lib/parts.cg" as parts;\n'
                      'm = import_mesh("cage mesh.stl");\n'
                      'export(cube(parts.size()), "out.stl");\n')
    deps = tmp_path / "main.d"
    proc = run_cli("build", "main.cg", "-o", "out.stl", "-d", "main.d", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = deps.read_text()
    target, _, prereq = text.partition(":")
    assert target == "out.stl"
    names = [p.strip() for p in prereq.replace("\\\n", " ").split("  ") if p.strip()]
    assert names == ["main.cg", "cage\\ mesh.stl", "lib/parts.cg"]
    # make itself reads it: out.stl is older than a touched input, so it is remade
    makefile = tmp_path / "Makefile"
    makefile.write_text("include main.d\nout.stl:\n\t@echo remake\n")
    os.utime(tmp_path / "lib" / "parts.cg", (2e9, 2e9))
    made = subprocess.run(["make", "-q", "out.stl"], cwd=tmp_path, capture_output=True)
    assert made.returncode == 1  # -q: 1 means "needs remaking"


def test_keep_going(box: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.cg"
    bad.write_text('x = 1;\nexport(cube(x), "bad.stl");\ny = nope + 1;\n')
    out = tmp_path / "out"
    proc = run_cli("build", str(box), str(bad), "-o", str(out))
    assert proc.returncode == 1 and not out.exists()  # all or nothing by default
    report = tmp_path / "r.json"
    proc = run_cli("build", str(box), str(bad), "-o", str(out), "--keep-going",
                   "--report", str(report))
    assert proc.returncode == 1
    assert sorted(p.name for p in out.iterdir()) == ["box.stl"]
    assert volume_and_box((out / "box.stl").read_bytes(), "stl")[0] == pytest.approx(24.0)
    data = json.loads(report.read_text())
    assert data["ok"] is False and data["not_written"] == [f"{bad}: bad.stl"]
    good, failed = data["scripts"]
    assert good["ok"] and good["exports"][0]["written"]
    assert failed["error"]["at"] == {"file": str(bad), "line": 3, "column": 5}


def test_report_for_a_failed_build(tmp_path: Path) -> None:
    script = tmp_path / "fail.cg"
    script.write_text('n = 3;\nexport(cube(n), "a.stl");\nassert(n > 5, "too small");\n')
    report = tmp_path / "r.json"
    proc = run_cli("build", str(script), "-o", str(tmp_path / "out"), "--report", str(report))
    assert proc.returncode == 1
    data = json.loads(report.read_text())
    assert data["ok"] is False and data["exit_code"] == 1 and data["written"] == []
    [s] = data["scripts"]
    assert "too small" in s["error"]["message"]
    assert s["error"]["at"]["line"] == 3
    assert s["not_written"] == ["a.stl"]
    assert s["assertions"] == [{"passed": False, "message": "too small",
                                "at": {"file": str(script), "line": 3, "column": 1}}]


def test_report_contents_of_a_good_build(tmp_path: Path) -> None:
    script = tmp_path / "two.cg"
    script.write_text(TWO)
    report = tmp_path / "r.json"
    proc = run_cli("build", str(script), "-o", str(tmp_path / "out"), "--report", str(report))
    assert proc.returncode == 0, proc.stderr
    [s] = json.loads(report.read_text())["scripts"]
    assert s["inputs"] == [os.path.relpath(script)]
    a, b = s["exports"]
    assert a["bounding_box"] == [[0, 0, 0], [1, 2, 3]]
    assert b["bounding_box"] == [[10, 0, 0], [12, 2, 2]]
    assert all(e["written"] and e["seconds"] >= 0 for e in (a, b))
    assert a["volume"] == pytest.approx(6.0)


def test_check_report(box: Path, tmp_path: Path) -> None:
    report = tmp_path / "c.json"
    proc = run_cli("check", str(box), "--report", str(report), "-D", "w=7")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["command"] == "check" and data["ok"]
    [s] = data["scripts"]
    assert s["params"]["w"] == 7 and s["exports"][0]["written"] is False
    assert s["exports"][0]["bounding_box"] == [[0, 0, 0], [7, 3, 4]]
    assert not any(p.suffix == ".stl" for p in tmp_path.iterdir())


def test_keep_going_past_an_export_failure(box: Path, tmp_path: Path) -> None:
    bad = tmp_path / "flat.cg"
    bad.write_text('p = polygon([[0, 0], [1, 0], [0, 1]]);\nexport(p, "flat.stl");\n')
    out, report = tmp_path / "out", tmp_path / "r.json"
    proc = run_cli("build", str(bad), str(box), "-o", str(out), "--keep-going",
                   "--report", str(report))
    assert proc.returncode == 1
    assert sorted(p.name for p in out.iterdir()) == ["box.stl"]
    data = json.loads(report.read_text())
    failed, good = data["scripts"]
    assert failed["error"]["type"] == "ExportError"
    assert failed["error"]["at"]["line"] == 2 and failed["not_written"] == ["flat.stl"]
    assert good["ok"] and good["exports"][0]["written"]
