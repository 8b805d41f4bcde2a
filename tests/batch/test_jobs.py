"""Jobs as plain data and the one job function (cgdsl.batch.jobs)."""

from __future__ import annotations

import pickle
import shutil
from pathlib import Path

import pytest
from sweep_models import EXPORTS, LIB_CUBE, plain_build, write_model

from cgdsl.batch.jobs import Job, collect_inputs, library_versions, run_job


def _job(script: Path, params: dict[str, str], name: str = "v") -> Job:
    inputs = collect_inputs(script)
    return Job(name, inputs.script, inputs.files, inputs.labels, str(script.parent), params,
               versions=library_versions())


def test_inputs_are_the_script_its_imports_and_meshes_not_its_exports(tmp_path: Path) -> None:
    script = write_model(tmp_path)
    (tmp_path / "part.stl").write_bytes(b"an old build output")  # named only by export()
    (tmp_path / "unrelated.obj").write_text("v 0 0 0\n")
    inputs = collect_inputs(script)
    assert sorted(inputs.files) == ["cage.obj", "lib/parts.cg", "part.cg"]
    assert inputs.files["cage.obj"] == (tmp_path / "cage.obj").read_bytes()
    assert inputs.declared == ("width", "thick", "holes")


def test_a_job_carries_everything_it_needs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    src = tmp_path / "src"
    src.mkdir()
    script = write_model(src)
    expected = plain_build(script, {"width": "30", "holes": "false"}, tmp_path / "plain")
    job = _job(script, {"width": "30", "holes": "false"})
    shipped = pickle.loads(pickle.dumps(job))  # what an executor sends
    shutil.rmtree(src)  # the worker cannot read the originals any more
    result = run_job(shipped)
    assert result.ok, result.error_text
    assert sorted(result.files) == sorted(EXPORTS)
    for name in EXPORTS:
        assert result.files[name] == expected[name], name
    # the part is the box [0, 30] x [0, 10] x [0, 3]
    assert result.volume == pytest.approx(900.0, rel=1e-12)
    assert result.bbox == [[0.0, 0.0, 0.0], [30.0, 10.0, 3.0]]
    assert result.report["script"]["params"]["width"] == 30


def test_errors_name_the_submitters_files_not_the_temporary_ones(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    write_model(tmp_path)
    result = run_job(_job(Path("part.cg"), {"thick": "0"}))
    assert not result.ok
    line, col = LIB_CUBE
    assert result.error is not None
    assert result.error.startswith(f"lib/parts.cg:{line}:{col}: error: cube(): ")
    assert "cgdsl-job-" not in (result.error_text or "")
    assert "function plate(w, d, h) = cube([w, d, h]);" in (result.error_text or "")


def test_a_computed_file_name_is_not_shipped_and_the_hint_says_so(tmp_path: Path) -> None:
    write_model(tmp_path)
    script = tmp_path / "computed.cg"
    script.write_text('n = "cage";\nc = import_mesh(str(n, ".obj"));\nexport(c, "c.obj");\n')
    result = run_job(_job(script, {}))
    assert not result.ok
    assert "no such file: cage.obj" in (result.error or "")
    assert "computed at run time" in (result.error_text or "")


def test_a_worker_with_other_versions_refuses(tmp_path: Path) -> None:
    script = write_model(tmp_path)
    job = _job(script, {})
    other = Job(job.name, job.script, job.files, job.labels, job.folder, job.params,
                versions={**job.versions, "numpy": "0.0.1"})
    result = run_job(other)
    assert not result.ok
    assert "numpy" in (result.error or "") and "0.0.1" in (result.error or "")
