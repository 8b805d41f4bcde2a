"""Catmull-Clark speed: cgdsl against OpenSubdiv and pymeshlab, measured in the same run.

Meshes: a 16 x 8-quad torus at levels 5-7 and a cube at level 8. For each:

* cold: empty caches, build every level's topology and S, then refine the positions
  (S applied level by level) -> output vertices per second;
* warm: the chain of matrices is cached (a script re-run with moved vertices): apply
  the per-level matrices in sequence, and a composed stencil table S_L ... S_1 (whose
  one-off composition time is printed too);
* OpenSubdiv 3.5 (bench/osd_bench.cpp, built with g++ -O2 -losdCPU when available):
  TopologyRefiner + PrimvarRefinerReal<double> (cold) and a Far::StencilTable (warm);
* pymeshlab's Catmull-Clark (bench-only dependency, bench/requirements.txt) on the same
  torus, cold only (note: it implements a non-standard vertex rule; speed peer only);
* peak resident memory of a fresh process doing the cold level-7 torus.

Prints a table; never fails on a time. Run: .venv/bin/python bench/bench_subdivision.py
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import fresh_peak_memory_mb

from cgdsl.kernel.subdivision.refine import clear_cache, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces

HERE = Path(__file__).resolve().parent


def torus(nu: int = 16, nv: int = 8):
    faces = [
        [
            i * nv + j,
            ((i + 1) % nu) * nv + j,
            ((i + 1) % nu) * nv + (j + 1) % nv,
            i * nv + (j + 1) % nv,
        ]
        for i in range(nu)
        for j in range(nv)
    ]
    i, j = np.divmod(np.arange(nu * nv), nv)
    u, v = 2 * np.pi * i / nu, 2 * np.pi * j / nv
    X = np.stack([(2 + np.cos(v)) * np.cos(u), (2 + np.cos(v)) * np.sin(u), np.sin(v)], 1)
    return X, faces


def cube():
    X = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        float,
    )
    faces = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    return X, faces


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def cgdsl_case(X, faces, level: int, repeat: int) -> dict:
    t = topology_from_faces(faces=faces)

    def cold():
        clear_cache()
        steps = refine_levels(t, "catmull-clark", level)
        return subdivide_points(steps, X)

    cold_s = best(cold, repeat)
    c0 = time.process_time()
    cold()
    cold_cpu = time.process_time() - c0
    steps = refine_levels(t, "catmull-clark", level)
    P = subdivide_points(steps, X)
    n_out = len(P)
    seq_s = best(lambda: subdivide_points(steps, X), 5)
    t0 = time.perf_counter()
    table = steps[0].matrix
    for s in steps[1:]:
        table = s.matrix @ table
    table = table.tocsr()
    compose_s = time.perf_counter() - t0
    stencil_s = best(lambda: table @ X, 5)
    assert np.abs(table @ X - P).max() < 1e-12
    return dict(
        n=n_out, cold=cold_s, cold_cpu=cold_cpu, seq=seq_s, compose=compose_s, stencil=stencil_s
    )


def osd_binary() -> Path | None:
    if shutil.which("g++") is None or not Path("/usr/include/opensubdiv").exists():
        return None
    exe = Path(tempfile.mkdtemp()) / "osd_bench"
    r = subprocess.run(
        ["g++", "-O2", "-o", str(exe), str(HERE / "osd_bench.cpp"), "-losdCPU"],
        capture_output=True,
        text=True,
    )
    return exe if r.returncode == 0 else None


def osd_case(exe: Path, args: list[str], repeat: int) -> dict:
    rows = []
    for _ in range(repeat):
        out = subprocess.run([str(exe), *args], capture_output=True, text=True, check=True).stdout
        rows.append([float(x) for x in out.split()])
    a = np.array(rows)
    n = int(a[0, 0])
    return dict(
        n=n,
        cold=(a[:, 1] + a[:, 2]).min() / 1e3,
        stencil_build=a[:, 3].min() / 1e3,
        stencil=a[:, 4].min() / 1e3,
    )


PYMESHLAB_CODE = """
import resource, sys, time
resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))  # shared machine: cap it
sys.path.insert(0, %r)
from bench_subdivision import torus
import pymeshlab
X, faces = torus()
ms = pymeshlab.MeshSet()
ms.add_mesh(pymeshlab.Mesh(vertex_matrix=X, face_list_of_indices=[list(f) for f in faces]))
t0 = time.perf_counter()
ms.meshing_surface_subdivision_catmull_clark(iterations=%d)
dt = time.perf_counter() - t0
print(ms.current_mesh().vertex_number(), dt)
"""


def pymeshlab_case(level: int) -> tuple[int, float] | None:
    """pymeshlab's Catmull-Clark on the torus, in a child process with a memory cap."""
    try:
        import pymeshlab  # noqa: F401
    except ImportError:
        return None
    r = subprocess.run(
        [sys.executable, "-c", PYMESHLAB_CODE % (str(HERE), level)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    if r.returncode != 0:
        return None
    n, dt = r.stdout.split()[-2:]
    return int(n), float(dt)


def main() -> None:
    exe = osd_binary()
    cases = [("torus 16x8", torus(), L, ["torus", "16", "8", str(L)]) for L in (5, 6, 7)]
    cases.append(("cube", cube(), 8, ["cube", "8"]))
    print(
        f"{'mesh':<12}{'lvl':>4}{'out verts':>11} | {'cgdsl cold':>11}{'M/s':>7}{'cpu M/s':>8}"
        f" | {'warm seq':>9}{'M/s':>7} | {'stencil':>8}{'M/s':>7}{'(compose)':>10}"
        f" | {'OSD cold':>9}{'M/s':>7}{'ratio':>6} | {'OSD stnc':>9}{'M/s':>7}{'ratio':>6}"
        f" | {'pymeshlab':>9}{'ratio':>7}"
    )
    for name, (X, faces), L, osd_args in cases:
        repeat = 2 if L >= 7 or name == "cube" else 3
        r = cgdsl_case(X, faces, L, repeat)
        n = r["n"]
        mv = lambda s, n=n: n / s / 1e6  # noqa: E731
        line = (
            f"{name:<12}{L:>4}{n:>11,} | {r['cold']:>10.3f}s{mv(r['cold']):>7.2f}"
            f"{mv(r['cold_cpu']):>8.2f}"
            f" | {r['seq']:>8.3f}s{mv(r['seq']):>7.1f} | {r['stencil']:>7.3f}s"
            f"{mv(r['stencil']):>7.1f}{r['compose']:>9.2f}s"
        )
        if exe is not None:
            o = osd_case(exe, osd_args, repeat)
            assert o["n"] == n
            line += (
                f" | {o['cold']:>8.3f}s{n / o['cold'] / 1e6:>7.2f}{r['cold'] / o['cold']:>6.1f}"
                f" | {o['stencil']:>8.3f}s{n / o['stencil'] / 1e6:>7.1f}"
                f"{r['seq'] / o['stencil']:>6.2f}"
            )
        else:
            line += " | OpenSubdiv not available"
        if name.startswith("torus"):
            pm = pymeshlab_case(L)
            if pm and pm[0] == n:
                line += f" | {pm[1]:>8.3f}s{pm[1] / r['cold']:>7.1f}"
            else:
                line += f" | (pymeshlab unavailable or gave {pm and pm[0]} vertices)"
        print(line, flush=True)
    print(
        "ratios: OSD columns = cgdsl time / OSD time (lower is better; warm uses cgdsl's"
        " sequential apply vs OSD's stencil table); pymeshlab = its time / cgdsl cold."
        " 'cpu M/s' uses this process's CPU time (robust to a loaded machine); all other"
        " columns are wall times (best of repeats)."
    )
    peak = fresh_peak_memory_mb("catmull-clark", 7)
    print(f"peak RSS of a fresh process refining the level-7 torus cold: {peak:.0f} MB")


if __name__ == "__main__":
    main()
