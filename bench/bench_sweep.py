"""Benchmark: 16 variants of models/mouse.cg through ``cgdsl sweep`` with each executor.

Every configuration runs as the user runs it, a fresh ``python -m cgdsl sweep`` process,
and its wall time includes starting the workers (process spawn, Dask LocalCluster):

1. ``-j 1`` (built in the sweep's own process) against ``-j 2`` (two worker processes):
   the speed-up (aim: >= 1.8x on 2 cores).
2. ``--executor dask-local -j 2`` (a LocalCluster of two worker processes) against
   ``-j 2``: the Dask overhead (aim: <= 15 %).
3. ``-j 2`` with the cache, a cold run and then a second run: the second as a share of
   the first (aim: <= 5 %).
4. Inside one worker process: a variant built after another of the same cage topology
   (the kernel's refinement matrices cached) against one built after
   ``cgdsl.kernel.subdivision.refine.clear_cache()`` (the matrices computed again).

It also checks that every configuration wrote the same bytes for every variant. The
machine may be shared with other work: the figures are noisy, compare ratios measured in
the same run. A benchmark, never a test: nothing here fails on a time.

The default builds the mouse at 5 Catmull-Clark levels (a few seconds per variant), so
that the work, not the workers' start-up (imports, OCP), is what is measured.

Run: .venv/bin/python bench/bench_sweep.py [--quick] [--section]
(--quick: 4 variants, levels 3; --section: 16 variants of models/section_query.cg instead,
a heavier model, ~3 CPU s per variant of intersection queries, a few kB of output)
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
QUICK = "--quick" in sys.argv
SECTION = "--section" in sys.argv
LEVELS = 3 if QUICK else 5
if SECTION:  # CPU-bound queries, small output: ~3 CPU s per variant
    MODEL = ROOT / "models" / "section_query.cg"
    GRID = ["--grid", "level=4:4.75:0.25" if QUICK else "level=4:7.75:0.25"]
else:
    MODEL = ROOT / "models" / "mouse.cg"
    GRID = ["--grid", "width=50:53:1" if QUICK else "width=50:65:1",
            "--grid", f"levels=[{LEVELS}]"]


def _job_seconds(out: Path) -> tuple[float, float]:
    """(sum of the variants' wall seconds, sum of their CPU seconds) from sweep.json."""
    rows = json.loads((out / "sweep.json").read_text())["rows"]
    return sum(r["seconds"] for r in rows), sum(r["cpu_seconds"] for r in rows)


def _sweep(out: Path, *args: str) -> float:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    started = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "cgdsl", "sweep", str(MODEL), *GRID,
                           "-o", str(out), "-q", *args], capture_output=True, text=True,
                          env=env, timeout=3600)
    elapsed = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"sweep {' '.join(args)} failed:\n{proc.stdout}{proc.stderr}")
    return elapsed


def _digests(out: Path) -> dict[str, str]:
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()
            and p.name != "cgdsl-report.json" and not p.name.startswith("sweep.")
            and ".cache" not in p.parts}


def _kernel_cache_effect() -> tuple[float, float]:
    """(seconds of a variant after clear_cache(), seconds of one after a same-topology one)."""
    sys.path.insert(0, str(ROOT))
    from cgdsl.batch.jobs import Job, collect_inputs, library_versions, run_job
    from cgdsl.kernel.subdivision.refine import clear_cache

    inputs = collect_inputs(MODEL)

    def job(width: int) -> Job:
        params = {"level": str(4 + (width - 50) / 4)} if SECTION else \
            {"width": str(width), "levels": str(LEVELS)}
        return Job(f"w{width}", inputs.script, inputs.files, inputs.labels, str(MODEL.parent),
                   params, versions=library_versions())

    assert run_job(job(50)).ok  # imports, OCP, first-use costs
    clear_cache()
    cold = run_job(job(51))
    warm = run_job(job(52))
    assert cold.ok and warm.ok
    return cold.seconds, warm.seconds


def main() -> None:
    n = 4 if QUICK else 16
    print(f"bench_sweep: {n} variants of models/{MODEL.name} ({' '.join(GRID)}), "
          f"{os.cpu_count()} cores reported; a shared machine: figures are noisy")
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        rows: list[tuple[str, float]] = []
        loads: list[float] = []
        runs = {
            "-j 1": ("j1", "-j", "1", "--no-cache"),
            "-j 2": ("j2", "-j", "2", "--no-cache"),
            "dask-local, 2 workers": ("dask", "--executor", "dask-local", "-j", "2",
                                      "--no-cache"),
        }
        outs: dict[str, Path] = {}
        jobs: dict[str, tuple[float, float]] = {}
        for label, (folder, *args) in runs.items():
            outs[label] = base / folder
            loads.append(os.getloadavg()[0])
            rows.append((label, _sweep(outs[label], *args)))
            jobs[label] = _job_seconds(outs[label])
        loads.append(os.getloadavg()[0])
        cold = _sweep(base / "cached", "-j", "2")
        jobs["-j 2, cache cold"] = _job_seconds(base / "cached")
        warm = _sweep(base / "cached", "-j", "2")
        jobs["-j 2, cache hit (2nd run)"] = _job_seconds(base / "cached")
        loads.append(os.getloadavg()[0])
        rows += [("-j 2, cache cold", cold), ("-j 2, cache hit (2nd run)", warm)]
        outs["cache"] = base / "cached"
        reference = _digests(outs["-j 1"])
        same = all(_digests(o) == reference for o in outs.values())
        print(f"\n{'configuration':<30}{'wall s':>10}{'jobs wall s':>13}{'jobs CPU s':>12}")
        for label, seconds in rows:
            jw, jc = jobs[label]
            print(f"{label:<30}{seconds:>10.2f}{jw:>13.2f}{jc:>12.2f}")
        print("(jobs wall/CPU: sums over the variants of the time each took on its worker; CPU "
              "time is what contention\n from other processes does not inflate)")
        print("1-minute load average before each run: "
              + ", ".join(f"{x:.1f}" for x in loads) + f" (on {os.cpu_count()} cores)")
        t = dict(rows)
        print(f"\nspeed-up -j 2 vs -j 1:          {t['-j 1'] / t['-j 2']:.2f}x  (aim >= 1.8x)")
        print(f"dask-local vs -j 2 overhead:    "
              f"{(t['dask-local, 2 workers'] / t['-j 2'] - 1) * 100:+.1f} %  (aim <= 15 %)")
        print(f"cache hit / cold run:           {warm / cold * 100:.1f} %  (aim <= 5 %)")
        print(f"same bytes in every configuration ({len(reference)} files): {same}")
    cold, warm = _kernel_cache_effect()
    print(f"\none worker, a variant after clear_cache(): {cold:.2f} s; after a variant of "
          f"the same topology: {warm:.2f} s ({warm / cold * 100:.0f} %)")


if __name__ == "__main__":
    main()
