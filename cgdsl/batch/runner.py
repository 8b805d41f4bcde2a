"""Running a sweep: variants -> jobs -> cache or executor -> output folder.

Output layout of ``sweep(..., out_dir=DIR)``::

    DIR/<variant>/            the variant's exports, as ``cgdsl build -D ...`` writes them
    DIR/<variant>/cgdsl-report.json   its report (params, exports, echoes, assertions,
                              warnings, stats, or the error with FILE:LINE:COL)
    DIR/sweep.json            the summary: one row per variant, cache hits and misses
    DIR/sweep.csv             the same rows as a table
    DIR/.cache/               the build cache (default; ``cache=PATH`` or ``False``)

Each variant folder is replaced as a whole (staged, then renamed), so it never mixes the
files of two runs; a failed variant's folder holds only its report. A failing variant
does not stop the others.

Imports :mod:`cgdsl.batch` modules, :mod:`cgdsl.errors` and the evaluator's name hints;
never the CLI.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from cgdsl.batch.cache import Cache, job_key
from cgdsl.batch.executors import ExecutorUnavailable, make_executor
from cgdsl.batch.jobs import (
    REPORT_NAME,
    Job,
    collect_inputs,
    library_versions,
    warm_modules,
)
from cgdsl.batch.variants import VariantSpecError, make_variants, parse_grid, read_table
from cgdsl.version import __version__

__all__ = ["sweep", "SweepUsageError", "CSV_FIXED_COLUMNS"]

#: The columns of sweep.csv besides one column per parameter (after ``name``).
CSV_FIXED_COLUMNS = ("status", "cached", "error", "volume", "xmin", "ymin", "zmin",
                     "xmax", "ymax", "zmax", "files", "seconds", "cpu_seconds")


class SweepUsageError(ValueError):
    """The sweep was asked wrongly: bad grid/table, unknown parameter, executor options."""


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _write_variant(out: Path, name: str, files: Mapping[str, bytes],
                   report: dict[str, Any]) -> None:
    """Replace ``out/name`` by a folder holding ``files`` and the report."""
    stage = Path(tempfile.mkdtemp(prefix=f".staging-{name[:40]}-", dir=out))
    try:
        root = stage.resolve()
        for rel, data in files.items():
            target = (stage / rel).resolve()
            if not target.is_relative_to(root):  # pragma: no cover (checked by the build)
                raise OSError(f"export {rel} leaves the variant folder")
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        (stage / REPORT_NAME).write_text(json.dumps(report, indent=2, sort_keys=True) + "\n",
                                         encoding="utf-8")
        final = out / name
        if final.exists() or final.is_symlink():
            old = Path(tempfile.mkdtemp(prefix=".old-", dir=out))
            os.replace(final, old / "variant")
            shutil.rmtree(old, ignore_errors=True)
        os.replace(stage, final)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _row(job: Job, status: str, cached: bool, report: Mapping[str, Any],
         files: Sequence[str], seconds: float, worker: str, cpu: float = 0.0
         ) -> dict[str, Any]:
    return {
        "name": job.name,
        "params": dict(job.params),
        "status": status,
        "cached": cached,
        "error": report.get("error"),
        "volume": report.get("volume"),
        "bbox": report.get("bbox"),
        "files": [f"{job.name}/{f}" for f in files],
        "seconds": round(seconds, 6),
        "cpu_seconds": round(cpu, 6),
        "worker": worker,
    }


def _csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    names: list[str] = []
    for row in rows:
        names.extend(k for k in row["params"] if k not in names)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["name", *names, *CSV_FIXED_COLUMNS])
    for row in rows:
        bbox = row["bbox"] or [[None] * 3, [None] * 3]
        cells = [row["name"], *(row["params"].get(n, "") for n in names), row["status"],
                 "true" if row["cached"] else "false", row["error"] or "",
                 "" if row["volume"] is None else repr(row["volume"]),
                 *("" if c is None else repr(c) for c in [*bbox[0], *bbox[1]]),
                 ";".join(row["files"]), repr(row["seconds"]), repr(row["cpu_seconds"])]
        writer.writerow(cells)
    return buf.getvalue()


def _check_names(declared: Sequence[str] | None, used: Sequence[str], label: str) -> None:
    if declared is None:
        return  # the script does not parse: every variant reports that, at its place
    from cgdsl.eval.registry import did_you_mean

    for name in used:
        if name not in declared:
            hint = did_you_mean(name, list(declared))
            have = ("parameters: " + ", ".join(declared)) if declared else \
                "it declares no `param`"
            raise SweepUsageError(f"`{name}`: {label} has no parameter `{name}` "
                                  f"({hint or have})")


def sweep(
    path: str | Path,
    grid: Mapping[str, Any] | Sequence[str] | None = None,
    table: str | Path | Sequence[Mapping[str, Any]] | Mapping[str, Any] | None = None,
    executor: str = "local",
    jobs: int | None = None,
    out_dir: str | Path = "sweep",
    cache: bool | str | Path = True,
    scheduler: str | None = None,
    max_steps: int | None = None,
    on_result: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Build every variant of a script; returns one summary row per variant.

    Args:
        path: the .cg script.
        grid: axes of a product: ``{"width": "40:80:10", "holes": [True, False]}``, or
            ``--grid`` texts ``["width=40:80:10", "holes=[true,false]"]``.
        table: rows of parameters: a .csv/.json file (OpenSCAD Customizer parameter sets
            accepted) or a list of dicts; each row is combined with every grid point.
        executor: ``"local"`` (``jobs`` processes; 1 runs here), ``"dask"`` (with
            ``scheduler="tcp://HOST:PORT"``) or ``"dask-local"`` (a LocalCluster of
            ``jobs`` workers).
        jobs: worker processes (default: the number of cores).
        out_dir: where the variant folders and ``sweep.json``/``sweep.csv`` go.
        cache: True (``out_dir/.cache``), a cache folder, or False.
        scheduler: the Dask scheduler address for ``executor="dask"``.
        max_steps: the evaluation step budget of each variant.
        on_result: called with ``(row, report)`` as each variant finishes.

    Returns:
        The rows of ``sweep.json`` in variant order: name, params, status (``ok`` or
        ``failed``), cached, error (``FILE:LINE:COL: error: ...``), volume, bbox, files
        (relative to ``out_dir``), seconds, worker.

    Raises:
        SweepUsageError: a bad grid or table, a parameter the script does not declare,
            an executor that cannot be used (Dask missing: the ``cgdsl[cluster]`` extra).
        cgdsl.errors.CgdslError: the script cannot be read.
        OSError: the output folder cannot be written.
    """
    if jobs is not None and jobs < 1:
        raise SweepUsageError("-j must be at least 1")
    if max_steps is not None and max_steps < 1:
        raise SweepUsageError("--max-steps must be at least 1")
    try:
        axes = parse_grid(grid or {})
        rows_in = read_table(table) if table is not None else None
        variants = make_variants(axes, rows_in)
    except VariantSpecError as exc:
        raise SweepUsageError(str(exc)) from None
    inputs = collect_inputs(path)
    used: list[str] = []
    for v in variants:
        used.extend(k for k in v.params if k not in used)
    _check_names(inputs.declared, used, inputs.label)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store: Cache | None = None
    if cache is True:
        store = Cache(out / ".cache")
    elif cache is not False and cache is not None:
        store = Cache(Path(cache))
    versions = library_versions()
    folder = str(Path(path).parent)
    all_jobs: list[Job] = []
    for v in variants:
        job = Job(v.name, inputs.script, inputs.files, inputs.labels, folder, dict(v.params),
                  max_steps, "", versions)
        all_jobs.append(dataclasses.replace(job, key=job_key(job)))

    rows: list[dict[str, Any] | None] = [None] * len(all_jobs)
    hits = 0
    misses: list[int] = []
    for i, job in enumerate(all_jobs):
        entry = store.load(job.key) if store is not None else None
        if entry is None:
            misses.append(i)
            continue
        started = time.perf_counter()
        report = {**entry.report, "cached": True, "variant": job.name}
        _write_variant(out, job.name, entry.files, _with_paths(report, out, job.name))
        rows[i] = _row(job, "ok", True, report, list(entry.files),
                       time.perf_counter() - started, "cache")
        hits += 1
        if on_result is not None:
            on_result(rows[i], report)

    description = "nothing (every variant was cached)"
    if misses:
        try:
            runner = make_executor(executor, jobs, scheduler, warm_modules(inputs.outputs))
        except (ValueError, ExecutorUnavailable) as exc:
            raise SweepUsageError(str(exc)) from None
        description = runner.description
        try:
            todo = [all_jobs[i] for i in misses]
            for k, result in runner.run(todo):
                i = misses[k]
                job = all_jobs[i]
                report = dict(result.report)
                if result.ok and REPORT_NAME in result.files:
                    result.ok = False
                    report = {"variant": job.name, "params": dict(job.params),
                              "status": "failed", "cache_key": job.key,
                              "error": f"error: the script exports {REPORT_NAME}, the "
                                       "name of the sweep's report"}
                    result.files = {}
                report["cached"] = False
                if result.ok and store is not None:
                    try:
                        store.store(job.key, result.files, result.report)
                    except OSError:
                        pass  # a cache that cannot be written only costs time
                _write_variant(out, job.name, result.files,
                               _with_paths(report, out, job.name))
                rows[i] = _row(job, "ok" if result.ok else "failed", False, report,
                               list(result.files), result.seconds, result.worker,
                               result.cpu_seconds)
                if on_result is not None:
                    on_result(rows[i], report)
        finally:
            runner.close()

    done = [r for r in rows if r is not None]
    summary = {
        "cgdsl": __version__,
        "script": inputs.label,
        "executor": description,
        "variants": len(done),
        "ok": sum(1 for r in done if r["status"] == "ok"),
        "failed": sum(1 for r in done if r["status"] != "ok"),
        "cache": {"dir": None if store is None else str(store.root), "hits": hits,
                  "misses": len(misses)},
        "shipped_files": sorted(inputs.files),
        "rows": done,
    }
    _atomic_write(out / "sweep.json", json.dumps(summary, indent=2) + "\n")
    _atomic_write(out / "sweep.csv", _csv_text(done))
    return done


def _with_paths(report: dict[str, Any], out: Path, name: str) -> dict[str, Any]:
    """The report with each export's path where this run wrote it."""
    script = report.get("script")
    if not isinstance(script, dict):
        return report
    exports = [{**e, "path": str(out / name / e["name"])} for e in script.get("exports", [])]
    return {**report, "script": {**script, "exports": exports}}
