"""Doo-Sabin (dual split) speed against Catmull-Clark, measured in the same run.

Mesh: the 16 x 8-quad torus of bench_subdivision.py at levels 5-7 (the same number of
output vertices for both schemes: 128 * 4**L). For each scheme and level:

* cold: empty caches, build every level's topology and S, then refine the positions
  (S applied level by level); best wall time of the repeats and the CPU time of one
  more run (CPU time is robust to the other processes of a shared machine);
* cold+faces: the same, then read the last level's face arrays (what an exporter needs;
  the last fine topology is otherwise never built);
* warm: the chain of matrices is cached (a re-run with moved vertices): ``S @ X`` per
  level;
* affine-frame cutting (same dual topology, 3 weights per row) cold, for reference;
* an open 32 x 32 quad grid at levels 4-5 (boundary rules), cold, both schemes;
* peak resident memory of a fresh process refining the level-7 torus cold.

The ratio columns are Doo-Sabin's output vertices per second over Catmull-Clark's
(higher is better for Doo-Sabin; 1.0 = as fast per output vertex). Prints a table; never
fails on a time. Run: .venv/bin/python bench/bench_doo_sabin.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from cgdsl.kernel.subdivision.refine import clear_cache, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_subdivision import torus  # noqa: E402
from timing import best_time, fresh_peak_memory_mb  # noqa: E402

SCHEMES = ("catmull-clark", "doo-sabin", "affine-frame")


def _ensure_affine_frame() -> None:
    import cgdsl.kernel.subdivision.affine_frame  # noqa: F401  (registers "affine-frame")


def grid(nx: int, ny: int) -> tuple[np.ndarray, list[list[int]]]:
    """An open nx x ny quad grid on a wavy height field."""
    faces = [
        [j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i]
        for j in range(ny)
        for i in range(nx)
    ]
    y, x = np.divmod(np.arange((nx + 1) * (ny + 1)), nx + 1)
    X = np.stack([x, y, np.sin(x / 3.0) * np.cos(y / 4.0)], axis=1).astype(np.float64)
    return X, faces


def case(t, X: np.ndarray, scheme: str, level: int, repeat: int) -> dict:
    def cold():
        clear_cache()
        steps = refine_levels(t, scheme, level)
        return steps, subdivide_points(steps, X)

    def cold_faces():
        steps, P = cold()
        top = steps[-1].topology
        return top.face_offsets, top.face_vertices

    cold_s = best_time(cold, repeat)
    c0 = time.process_time()
    cold()
    cold_cpu = time.process_time() - c0
    faces_s = best_time(cold_faces, repeat)
    steps, P = cold()
    warm_s = best_time(lambda: subdivide_points(steps, X), 5)
    return dict(n=len(P), cold=cold_s, cpu=cold_cpu, faces=faces_s, warm=warm_s)


def main() -> None:
    _ensure_affine_frame()
    X, faces = torus()
    t = topology_from_faces(faces=faces)
    head = (
        f"{'scheme':<14}{'lvl':>4}{'out verts':>11} | {'cold':>8}{'M/s':>7}{'cpu M/s':>8}"
        f"{'ratio':>7} | {'+faces':>8}{'M/s':>7}{'ratio':>7} | {'warm':>8}{'M/s':>7}{'ratio':>7}"
    )
    print("torus 16x8; ratio = this scheme's M/s / Catmull-Clark's M/s in the same run")
    print(head)
    for level in (5, 6, 7):
        repeat = 2 if level >= 7 else 3
        rows = {s: case(t, X, s, level, repeat) for s in SCHEMES}
        cc = rows["catmull-clark"]
        for s in SCHEMES:
            r = rows[s]
            n = r["n"]
            assert n == cc["n"]
            mv = lambda sec, n=n: n / sec / 1e6  # noqa: E731
            print(
                f"{s:<14}{level:>4}{n:>11,} | {r['cold']:>7.3f}s{mv(r['cold']):>7.2f}"
                f"{mv(r['cpu']):>8.2f}{cc['cold'] / r['cold']:>7.2f}"
                f" | {r['faces']:>7.3f}s{mv(r['faces']):>7.2f}{cc['faces'] / r['faces']:>7.2f}"
                f" | {r['warm']:>7.3f}s{mv(r['warm']):>7.1f}{cc['warm'] / r['warm']:>7.2f}",
                flush=True,
            )
    print(
        "cold/+faces/warm are wall times (best of repeats); 'cpu M/s' is this process's CPU"
        " time for one cold run."
    )
    # an open mesh: boundary rules, boundary V-faces, fewer E-faces
    Xg, gfaces = grid(32, 32)
    tg = topology_from_faces(faces=gfaces)
    print("\nopen 32x32 quad grid (boundary rules): cold, ratio against Catmull-Clark per vertex")
    for level in (4, 5):
        rows = {s: case(tg, Xg, s, level, 2) for s in ("catmull-clark", "doo-sabin")}
        cc = rows["catmull-clark"]
        for s, r in rows.items():
            rate = r["n"] / r["cold"] / 1e6
            ratio = rate / (cc["n"] / cc["cold"] / 1e6)
            print(f"{s:<14}{level:>4}{r['n']:>11,} | {r['cold']:>7.3f}s{rate:>7.2f}{ratio:>7.2f}")
    clear_cache()
    for s in ("catmull-clark", "doo-sabin"):
        print(f"peak RSS of a fresh process, {s} level 7 cold: {fresh_peak_memory_mb(s, 7):.0f} MB")


if __name__ == "__main__":
    main()
