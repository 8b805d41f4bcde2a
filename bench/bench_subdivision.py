"""Catmull-Clark speed: cgdsl against OpenSubdiv and pymeshlab, measured in the same run.

Meshes: a 16 x 8-quad torus at levels 5-7, a cube at level 8 and a pentagonal prism at
level 7 (two extraordinary pentagons). For each:

* cold: empty caches (not timed), build every level's topology and S, then refine the
  positions (S applied level by level) -> output vertices per second;
* warm: the chain of matrices is cached (a script re-run with moved vertices): apply
  the per-level matrices in sequence, and a composed stencil table S_L ... S_1 (whose
  one-off composition time is printed too);
* OpenSubdiv (Debian's libosd-dev, the version is printed; bench/osd_bench.cpp built with
  g++ -O3 -losdCPU when available): TopologyRefiner + PrimvarRefinerReal<double> (cold) and
  a Far::StencilTableReal<double> (warm; compared with cgdsl's composed table, the same
  thing: one sparse product from the cage to the last level);
* pymeshlab's Catmull-Clark (bench-only dependency, bench/requirements.txt) on the same
  torus, cold only (note: it implements a non-standard vertex rule; speed peer only);
* peak resident memory of a fresh process doing the cold level-7 torus, against
  OpenSubdiv's (topology + positions, its own fresh process).

Prints a table; never fails on a time. Run: .venv/bin/python bench/bench_subdivision.py
(before/after: ``cd /tmp && PYTHONPATH=TREE python TREE/bench/bench_subdivision.py``; the
fresh children run ``python -c``, whose working directory comes first on sys.path).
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

try:  # the library's product (compiled when built); older trees: scipy's (before/after runs)
    from cgdsl.kernel.subdivision.refine import apply_matrix
except ImportError:  # pragma: no cover

    def apply_matrix(m, x):
        return m @ x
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


def prism(n: int = 5):
    """An n-gonal prism: bottom ring 0..n-1, top ring n..2n-1 (as osd_bench.cpp)."""
    a = 2 * np.pi * np.arange(n) / n
    X = np.concatenate([np.stack([np.cos(a), np.sin(a), np.full(n, z)], 1) for z in (0.0, 1.0)])
    faces = [list(range(n - 1, -1, -1)), list(range(n, 2 * n))]
    faces += [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    return X, faces


def osd_version() -> str:
    head = Path("/usr/include/opensubdiv/version.h")
    if not head.exists():
        return "unknown"
    for line in head.read_text().splitlines():
        if "define OPENSUBDIV_VERSION " in line:
            return line.split()[-1].replace("_", ".").lstrip("v")
    return "unknown"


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
        steps = refine_levels(t, "catmull-clark", level)
        return subdivide_points(steps, X)

    # Emptying the caches frees the previous run's matrices (0.1 s at level 7): done
    # before the clock starts, as OpenSubdiv's figures do not include freeing either.
    cold_s = cold_cpu = float("inf")
    for _ in range(repeat):
        clear_cache()
        t0, c0 = time.perf_counter(), time.process_time()
        cold()
        cold_s = min(cold_s, time.perf_counter() - t0)
        cold_cpu = min(cold_cpu, time.process_time() - c0)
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
    stencil_s = best(lambda: apply_matrix(table, X), 5)
    assert np.abs(apply_matrix(table, X) - P).max() < 1e-12
    return dict(
        n=n_out, cold=cold_s, cold_cpu=cold_cpu, seq=seq_s, compose=compose_s, stencil=stencil_s
    )


FRESH_CODE = """
import resource, sys, time
t_imp = time.perf_counter()
sys.path.insert(0, %r)
import bench_subdivision as b
from cgdsl.kernel.subdivision.refine import refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces
t_imp = time.perf_counter() - t_imp
X, faces = getattr(b, %r)()
c0, w0 = time.process_time(), time.perf_counter()
t = topology_from_faces(faces=faces)
P = subdivide_points(refine_levels(t, "catmull-clark", %d), X)
print(len(P), time.perf_counter() - w0, time.process_time() - c0, t_imp)
"""


def fresh_cold(mesh: str, level: int, repeat: int) -> dict:
    """Cold Catmull-Clark in fresh processes (best of ``repeat``): cage topology, every
    level's topology and S, positions; after the imports (printed apart, as OpenSubdiv's
    timed region starts after its process is up)."""
    rows = []
    for _ in range(repeat):
        out = subprocess.run(
            [sys.executable, "-c", FRESH_CODE % (str(HERE), mesh, level)],
            capture_output=True, text=True, check=True, cwd=HERE,  # (cwd: no cgdsl there)
        ).stdout.split()
        rows.append([float(x) for x in out])
    a = np.array(rows)
    return dict(n=int(a[0, 0]), wall=a[:, 1].min(), cpu=a[:, 2].min(), imports=a[:, 3].min())


def osd_cpu(exe: Path, args: list[str], repeat: int) -> float:
    """Best CPU time (user + sys) of the OpenSubdiv child doing topology + positions only,
    less that of a level-0 run (process start, mesh setup): a CPU figure for a loaded
    machine, where wall times mostly measure the other processes."""
    import os
    import resource

    env = dict(os.environ, OSD_COLD_ONLY="1")

    def run(a: list[str]) -> float:
        best_c = float("inf")
        for _ in range(repeat):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([str(exe), *a], capture_output=True, check=True, env=env)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            best_c = min(best_c, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        return best_c

    zero = [*args[:-1], "0"]
    return max(run(args) - run(zero), 1e-6)


def osd_binary() -> Path | None:
    if shutil.which("g++") is None or not Path("/usr/include/opensubdiv").exists():
        return None
    exe = Path(tempfile.mkdtemp()) / "osd_bench"
    r = subprocess.run(
        ["g++", "-O3", "-o", str(exe), str(HERE / "osd_bench.cpp"), "-losdCPU"],
        capture_output=True,
        text=True,
    )
    return exe if r.returncode == 0 else None


def osd_case(exe: Path, args: list[str], repeat: int, env: dict | None = None) -> dict:
    rows = []
    for _ in range(repeat):
        out = subprocess.run([str(exe), *args], capture_output=True, text=True, check=True,
                             env=env).stdout
        rows.append([float(x) for x in out.split()])
    a = np.array(rows)
    n = int(a[0, 0])
    return dict(
        n=n,
        cold=(a[:, 1] + a[:, 2]).min() / 1e3,
        stencil_build=a[:, 3].min() / 1e3,
        stencil=a[:, 4].min() / 1e3,
        peak_mb=a[:, 6].min() / 1024.0,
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


def fresh_rows(exe: Path | None, cases: list) -> None:
    """Cold in fresh processes, wall and CPU, against OpenSubdiv's wall and CPU."""
    print("cold in a fresh process (best of 5; cgdsl: after its imports, whose time is shown)")
    print(f"{'mesh':<12}{'lvl':>4} | {'cgdsl wall':>10}{'cpu':>8}{'imports':>9}"
          f" | {'OSD wall':>9}{'cpu':>8} | {'wall ratio':>10}{'cpu ratio':>10}")
    fn = {"torus 16x8": "torus", "cube": "cube", "prism 5": "prism"}
    for name, _mesh, L, osd_args in cases:
        r = fresh_cold(fn[name], L, 5)
        line = f"{name:<12}{L:>4} | {r['wall']:>9.3f}s{r['cpu']:>7.3f}s{r['imports']:>8.3f}s"
        if exe is not None:
            import os

            o = osd_case(exe, osd_args, 5, dict(os.environ, OSD_COLD_ONLY="1"))
            assert o["n"] == r["n"]
            oc = osd_cpu(exe, osd_args, 5)
            line += (f" | {o['cold']:>8.3f}s{oc:>7.3f}s | {r['wall'] / o['cold']:>10.2f}"
                     f"{r['cpu'] / oc:>10.2f}")
        print(line, flush=True)


def main() -> None:
    exe = osd_binary()
    cases = [("torus 16x8", torus(), L, ["torus", "16", "8", str(L)]) for L in (5, 6, 7)]
    cases.append(("cube", cube(), 8, ["cube", "8"]))
    cases.append(("prism 5", prism(5), 7, ["prism", "5", "7"]))
    import cgdsl

    print(f"OpenSubdiv {osd_version()} (Debian libosd-dev), g++ -O3, single thread; "
          "the machine may be shared")
    print(f"cgdsl measured: {Path(cgdsl.__file__).parent} (PYTHONPATH selects the tree)")
    print(
        f"{'mesh':<12}{'lvl':>4}{'out verts':>11} | {'cgdsl cold':>11}{'M/s':>7}{'cpu M/s':>8}"
        f" | {'warm seq':>9}{'M/s':>7} | {'stencil':>8}{'M/s':>7}{'(compose)':>10}"
        f" | {'OSD cold':>9}{'M/s':>7}{'ratio':>6} | {'OSD stnc':>9}{'M/s':>7}{'ratio':>6}"
        f" | {'pymeshlab':>9}{'ratio':>7}"
    )
    for name, (X, faces), L, osd_args in cases:
        repeat = 3 if L >= 7 or name == "cube" else 5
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
                f"{r['stencil'] / o['stencil']:>6.2f}"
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
    fresh_rows(exe, cases)
    print(
        "ratios: OSD columns = cgdsl time / OSD time (lower is better; cold = topology +"
        " positions; stencil = cgdsl's composed table vs OSD's double stencil table, both"
        " applied once to the cage); pymeshlab = its time / cgdsl cold."
        " 'cpu M/s' uses this process's CPU time (robust to a loaded machine); all other"
        " columns are wall times (best of repeats)."
    )
    peak = fresh_peak_memory_mb("catmull-clark", 7)
    line = f"peak RSS of a fresh process refining the level-7 torus cold: cgdsl {peak:.0f} MB"
    if exe is not None:
        import os

        o = osd_case(exe, ["torus", "16", "8", "7"], 1, dict(os.environ, OSD_COLD_ONLY="1"))
        line += f", OpenSubdiv {o['peak_mb']:.0f} MB, ratio {peak / o['peak_mb']:.2f}"
    print(line)


if __name__ == "__main__":
    main()
