"""``cgdsl from-scad`` on the command line: files written, stdout, refusals, exit codes."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

EXAMPLE = Path("/usr/share/openscad/examples/Parametric/candleStand.scad")


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "cgdsl", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=300)


def test_translate_then_build(tmp_path: Path) -> None:
    (tmp_path / "part.scad").write_text(
        "size = 10;\ndifference() { cube(size); translate([2, 2, -1]) cube([6, 6, 12]); }\n")
    proc = run_cli("from-scad", "part.scad", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"wrote {Path('part.cg')}"
    proc = run_cli("build", "part.cg", "-o", "part.stl", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    mesh = trimesh.load(tmp_path / "part.stl")
    assert mesh.volume == pytest.approx(1000 - 360)


def test_output_file_and_stdout(tmp_path: Path) -> None:
    (tmp_path / "a.scad").write_text("sphere(2);\n")
    proc = run_cli("from-scad", "a.scad", "-o", "sub/b.cg", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "sub" / "b.cg").read_text()
    proc = run_cli("from-scad", "a.scad", "-o", "-", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout == text
    assert 'export(model, "a.stl");' in text


def test_refusal_exit_1_with_location_and_nothing_written(tmp_path: Path) -> None:
    (tmp_path / "bad.scad").write_text("cube(1);\nwobble(3) cube(2);\n")
    proc = run_cli("from-scad", "bad.scad", cwd=tmp_path)
    assert proc.returncode == 1
    assert "bad.scad:2:1: error: cannot translate the unknown module `wobble`" in proc.stderr
    assert "wobble(3) cube(2);" in proc.stderr  # the source line is shown
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "bad.cg").exists()
    proc = run_cli("from-scad", "missing.scad", cwd=tmp_path)
    assert proc.returncode == 1 and "no such file" in proc.stderr


def test_data_files_relative_to_the_output(tmp_path: Path) -> None:
    (tmp_path / "src").mkdir()
    trimesh.creation.box(extents=[2, 2, 2]).export(tmp_path / "src" / "block.stl")
    (tmp_path / "src" / "m.scad").write_text('translate([1, 1, 1]) import("block.stl");\n')
    proc = run_cli("from-scad", "src/m.scad", "-o", "m.cg", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert 'import("src/block.stl")' in (tmp_path / "m.cg").read_text()
    proc = run_cli("build", "m.cg", "-o", "m.stl", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    mesh = trimesh.load(tmp_path / "m.stl")
    assert mesh.volume == pytest.approx(8.0)
    assert mesh.bounds.tolist() == [[0, 0, 0], [2, 2, 2]]


@pytest.mark.skipif(shutil.which("openscad") is None or not EXAMPLE.is_file(),
                    reason="openscad and its examples are not installed")
def test_customizer_parameter_set_as_openscad(tmp_path: Path) -> None:
    """Top-level literals become `param`s, so OpenSCAD's own Customizer file drives the
    translation like the original: `-p candleStand.json -P small` gives OpenSCAD's part."""
    for name in ("candleStand.scad", "candleStand.json"):
        shutil.copy(EXAMPLE.parent / name, tmp_path / name)
    ref = tmp_path / "ref.stl"
    done = subprocess.run(["openscad", "-p", "candleStand.json", "-P", "small", "-o", str(ref),
                           "candleStand.scad"], capture_output=True, text=True, cwd=tmp_path,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    assert run_cli("from-scad", "candleStand.scad", cwd=tmp_path).returncode == 0
    text = (tmp_path / "candleStand.cg").read_text()
    assert "param radius = 25;" in text and "param centerCandle = true;" in text
    proc = run_cli("build", "candleStand.cg", "-p", "candleStand.json", "-P", "small",
                   "-o", "small.stl", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    want, got = trimesh.load(ref), trimesh.load(tmp_path / "small.stl")
    assert got.volume == pytest.approx(want.volume, rel=1e-5)
    assert got.bounds == pytest.approx(want.bounds, abs=1e-3)
    default = trimesh.load_mesh(io.BytesIO(run_cli_bytes(
        "build", "candleStand.cg", "-o", "-", cwd=tmp_path)), file_type="stl")
    assert default.volume > 1.5 * got.volume  # the set changed the part (radius 16, not 25)


def run_cli_bytes(*args: str, cwd: Path) -> bytes:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "cgdsl", *args], capture_output=True,
                          cwd=cwd, env=env, timeout=300, check=True).stdout


@pytest.mark.skipif(not EXAMPLE.is_file(), reason="OpenSCAD's examples are not installed")
def test_same_output_across_processes_and_hash_seeds(tmp_path: Path) -> None:
    outputs = set()
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        env.pop("CGDSL_DEBUG", None)
        proc = subprocess.run([sys.executable, "-m", "cgdsl", "from-scad",
                               str(EXAMPLE.parents[1] / "Old" / "example020.scad"), "-o", "-"],
                              capture_output=True, text=True, env=env, timeout=300,
                              cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        outputs.add(proc.stdout)
    assert len(outputs) == 1
