"""Executors (cgdsl.batch.executors): real Dask clusters, the missing-extra error.

The Dask tests start real clusters of worker processes (a LocalCluster of two, and a
scheduler plus workers started with the ``dask`` commands); every variant's bytes are
compared with a plain build.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from sweep_models import EXPORTS, plain_build, write_model

import cgdsl
from cgdsl.batch import SweepUsageError
from cgdsl.batch.executors import DaskExecutor, InProcess, LocalPool, make_executor
from cgdsl.batch.jobs import Job, collect_inputs, library_versions

distributed = pytest.importorskip("distributed", reason="the cgdsl[cluster] extra")

GRID = {"width": [20, 30], "thick": [2, 3]}

#: The worker configuration docs/sweeps.md gives (unset Dask's MALLOC_TRIM_THRESHOLD_).
DASK_YAML = """\
distributed:
  nanny:
    pre-spawn-environ:
      MALLOC_TRIM_THRESHOLD_: null
"""


def _names_params() -> list[tuple[str, dict[str, str]]]:
    return [(f"width-{w}_thick-{t}", {"width": str(w), "thick": str(t)})
            for w in GRID["width"] for t in GRID["thick"]]


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, dict[str, bytes]]]:
    root = tmp_path_factory.mktemp("model")
    script = write_model(root)
    return script, {name: plain_build(script, params, root / "plain" / name)
                    for name, params in _names_params()}


def _check(out: Path, rows: list[dict], plain: dict[str, dict[str, bytes]]) -> None:
    assert [r["name"] for r in rows] == list(plain)
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    for name, files in plain.items():
        for f in EXPORTS:
            assert (out / name / f).read_bytes() == files[f], f"{name}/{f}"


def test_dask_local_cluster_builds_the_same_bytes(model, tmp_path: Path) -> None:
    script, plain = model
    out = tmp_path / "out"
    rows = cgdsl.sweep(script, grid=GRID, executor="dask-local", jobs=2, out_dir=out,
                       cache=False)
    _check(out, rows, plain)
    assert all(r["worker"].split(":")[1] != str(os.getpid()) for r in rows)
    # the workers run without Dask's malloc trim setting (TRIM_CONFIG)
    executor = DaskExecutor(None, 1)
    try:
        assert list(executor.client.run(
            lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_")).values()) == [None]
    finally:
        executor.close()


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[str]:
    """A scheduler and two workers started with the ``dask`` commands docs/sweeps.md shows.

    The scheduler runs where cgdsl cannot be imported at all; the workers have it.
    """
    info = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    no_cgdsl = ("import sys; sys.modules['cgdsl'] = None; "
                "from distributed.cli.dask_scheduler import main; main()")
    procs = [subprocess.Popen([sys.executable, "-c", no_cgdsl, "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(info)],
                              env=env, cwd=tmp_path, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        dask = Path(sys.executable).with_name("dask")
        # as docs/sweeps.md says: without Dask's malloc trim setting
        (tmp_path / "cgdsl-dask.yaml").write_text(DASK_YAML)
        worker_env = {**env, "DASK_CONFIG": str(tmp_path / "cgdsl-dask.yaml")}
        procs.append(subprocess.Popen([str(dask), "worker", address, "--nworkers", "2",
                                       "--nthreads", "1", "--no-dashboard"], env=worker_env,
                                      cwd="/", stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        with distributed.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
            trim = client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
            assert list(trim.values()) == [None, None]
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_an_existing_dask_cluster_gets_the_files_with_the_jobs(model, dask_cluster: str,
                                                               tmp_path: Path) -> None:
    script, plain = model
    out = tmp_path / "out"
    rows = cgdsl.sweep(script, grid=GRID, executor="dask", scheduler=dask_cluster,
                       out_dir=out, cache=False)
    _check(out, rows, plain)
    # the jobs carry the files: built from a copy that is gone before they run
    copy = tmp_path / "copy"
    shutil.copytree(script.parent, copy, ignore=shutil.ignore_patterns("plain"))
    inputs = collect_inputs(copy / script.name)
    jobs = [Job(name, inputs.script, inputs.files, inputs.labels, str(copy), params,
                versions=library_versions()) for name, params in _names_params()]
    shutil.rmtree(copy)
    executor = DaskExecutor(dask_cluster)
    try:
        results = dict(executor.run(jobs))
    finally:
        executor.close()
    for i, (name, _) in enumerate(_names_params()):
        assert results[i].ok, results[i].error_text
        assert results[i].files == {f: plain[name][f] for f in EXPORTS}


def test_an_unreachable_scheduler_is_a_usage_error(model, tmp_path: Path) -> None:
    script, _ = model
    with pytest.raises(SweepUsageError, match="cannot reach the Dask scheduler"):
        cgdsl.sweep(script, grid={"width": [20]}, executor="dask",
                    scheduler="tcp://127.0.0.1:9", out_dir=tmp_path, cache=False)


def test_local_pool_and_in_process_yield_every_job_once(tmp_path: Path) -> None:
    script = write_model(tmp_path)
    inputs = collect_inputs(script)
    jobs = [Job(f"v{w}", inputs.script, inputs.files, inputs.labels, str(tmp_path),
                {"width": str(w)}, versions=library_versions()) for w in (10, 11, 150)]
    for executor in (InProcess(), LocalPool(2)):
        try:
            got = dict(executor.run(jobs))
        finally:
            executor.close()
        assert sorted(got) == [0, 1, 2]
        assert [got[i].name for i in range(3)] == ["v10", "v11", "v150"]
        assert [got[i].ok for i in range(3)] == [True, True, False]
    assert isinstance(make_executor("local", 1), InProcess)


def test_dask_without_the_extra_is_a_usage_error_naming_it(tmp_path: Path) -> None:
    script = write_model(tmp_path)
    code = ("import sys; sys.modules['distributed'] = None; from cgdsl import cli; "
            f"sys.exit(cli.main(['sweep', {str(script)!r}, '--grid', 'width=[20]', "
            f"'--executor', 'dask-local', '-o', {str(tmp_path / 'out')!r}]))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "cgdsl[cluster]" in proc.stderr
    assert "Traceback" not in proc.stderr
