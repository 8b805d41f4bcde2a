"""Benchmark: ``cgdsl check`` of a trivial script, process start to exit, against OpenSCAD.

Both evaluate the same two-line script (``x = 1; echo(x);``) in a fresh process:
``cgdsl check`` (this checkout, or the tree PYTHONPATH names; the interpreter running this
script) and ``openscad -o
X.echo`` (OpenSCAD's evaluate-and-echo export, no geometry). Figures are the best of
``--repeat`` runs: wall time, and CPU time (user + system of the child, less disturbed by
the other processes of a shared machine). ratio = cgdsl / OpenSCAD. Python runs as it does
from an installed package: with bytecode cached (PYTHONDONTWRITEBYTECODE is dropped for the
child, one warming run writes __pycache__). A second table runs
the same with ``-X importtime`` to say where cgdsl's start-up goes (top modules by
cumulative import time, one run). A benchmark, never a test: nothing here fails on a time.

Run: .venv/bin/python bench/bench_startup.py [--repeat 15]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall, cpu) seconds of one run of ``cmd``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def best(cmd: list[str], env: dict[str, str], repeat: int) -> tuple[float, float]:
    runs = [timed(cmd, env) for _ in range(repeat)]
    return min(r[0] for r in runs), min(r[1] for r in runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    # this checkout, unless PYTHONPATH names another tree (to compare two of them)
    env = dict(os.environ, PYTHONPATH=os.environ.get("PYTHONPATH") or str(ROOT))
    # as installed: bytecode cached (the first, warming run writes __pycache__)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryDirectory() as tmp:
        cg = Path(tmp, "trivial.cg")
        cg.write_text("x = 1;\necho(x);\n")
        scad = Path(tmp, "trivial.scad")
        scad.write_text("x = 1;\necho(x);\n")
        ours = [sys.executable, "-m", "cgdsl", "check", str(cg)]
        rows = [("python -c pass (floor)", [sys.executable, "-c", "pass"]),
                ("cgdsl check trivial.cg", ours)]
        timed(ours, env)  # warm: write the bytecode of this checkout
        openscad = shutil.which("openscad")
        peer = None
        if openscad:
            peer = best([openscad, "-o", str(Path(tmp, "out.echo")), str(scad)], env,
                        args.repeat)
        print(f"best of {args.repeat}, fresh processes; the machine may be shared")
        print(f"{'case':28s} {'wall ms':>9s} {'cpu ms':>9s} {'ratio wall':>11s} {'ratio cpu':>10s}")
        if peer:
            print(f"{'openscad -o x.echo (peer)':28s} {1e3 * peer[0]:9.1f} {1e3 * peer[1]:9.1f}"
                  f" {1.0:11.2f} {1.0:10.2f}")
        else:
            print("openscad not found: no peer figures (apt-get install openscad)")
        for label, cmd in rows:
            wall, cpu = best(cmd, env, args.repeat)
            ratio = (f" {wall / peer[0]:11.2f} {cpu / max(peer[1], 1e-4):10.2f}"
                     if peer else "")
            print(f"{label:28s} {1e3 * wall:9.1f} {1e3 * cpu:9.1f}{ratio}")
        out = subprocess.run([sys.executable, "-X", "importtime", *ours[1:]], env=env,
                             capture_output=True, text=True, check=True).stderr
        rows_t = []
        for line in out.splitlines():
            m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \| (\s*)(\S+)", line)
            if m and len(m.group(3)) <= 2:
                rows_t.append((int(m.group(2)), m.group(4)))
        print("\nlargest imports of cgdsl check (cumulative, one run, -X importtime):")
        for us, name in sorted(rows_t, reverse=True)[:8]:
            print(f"  {name:40s} {us / 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
