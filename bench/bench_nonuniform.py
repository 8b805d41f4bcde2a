"""Benchmark: non-uniform Catmull-Clark / Doo-Sabin against the uniform schemes.

The same 16 x 8 torus cage (closed, all quads), levels 5-7, random knot intervals in
[0.5, 2], compared with the uniform scheme (cgdsl.kernel.subdivision.catmull_clark /
doo_sabin via cgdsl.kernel.subdivision.refine) measured in the same run. Each figure is the
best of a few cold runs
(caches cleared): building the refinement matrices of all levels and applying them to the
points. A second table times the cached case (matrices reused, only S @ X), and a third
the rational NU Catmull-Clark (homogeneous 4D points).

Run: .venv/bin/python bench/bench_nonuniform.py [--quick]   (--quick: levels 5-6, 1 run)
A benchmark, never a test: no figure here fails anything.
"""

from __future__ import annotations

import sys

import numpy as np
from timing import best_time_and_result

from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.refine import Tags, clear_cache, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces

QUICK = "--quick" in sys.argv
LEVELS = (5, 6) if QUICK else (5, 6, 7)
REPEAT = 1 if QUICK else 3


def torus(m: int = 16, n: int = 8, R: float = 3.0, r: float = 1.0):
    a = 2 * np.pi * np.arange(m) / m
    b = 2 * np.pi * np.arange(n) / n
    A, B = np.meshgrid(a, b, indexing="ij")
    P = np.stack([(R + r * np.cos(B)) * np.cos(A), (R + r * np.cos(B)) * np.sin(A),
                  r * np.sin(B)], axis=-1).reshape(-1, 3)
    faces = [[i * n + j, ((i + 1) % m) * n + j, ((i + 1) % m) * n + (j + 1) % n,
              i * n + (j + 1) % n] for i in range(m) for j in range(n)]
    return P, topology_from_faces(faces=faces)


def best(fn, repeat: int = REPEAT) -> tuple[float, object]:
    return best_time_and_result(fn, repeat)


def main() -> None:
    P, topo = torus()
    rng = np.random.default_rng(2026)
    d_edge = rng.uniform(0.5, 2.0, topo.n_edges)
    d_slot = rng.uniform(0.5, 2.0, (topo.n_edges, 2))
    w = rng.uniform(0.5, 2.0, topo.n_vertices)

    def uniform(scheme: str, L: int):
        def run():
            clear_cache()
            steps = refine_levels(topo, scheme, L, Tags())
            return subdivide_points(steps, P)
        return run

    def nonuniform(scheme: str, d, L: int, weights=None):
        def run():
            nu.clear_nu_cache()
            steps = nu.nu_refine(topo, scheme, d, L)
            return nu.rational_subdivide(steps, P, weights)[0]
        return run

    print(f"torus cage 16 x 8 ({topo.n_vertices} vertices, {topo.n_faces} quads), random "
          f"intervals in [0.5, 2]; best of {REPEAT} cold runs (matrices built + applied)\n")
    print(f"{'scheme':<18}{'level':>6}{'vertices':>11}{'uniform s':>12}{'NU s':>10}"
          f"{'NU/uniform':>12}")
    for uni, nus, d in (("catmull-clark", nu.NU_CC, d_edge), ("doo-sabin", nu.NU_DS, d_slot)):
        for L in LEVELS:
            tu, Xu = best(uniform(uni, L))
            tn, Xn = best(nonuniform(nus, d, L))
            print(f"{nus:<18}{L:>6}{len(Xn):>11,}{tu:>12.3f}{tn:>10.3f}{tn / tu:>12.2f}")

    print("\ncached matrices (second run: only S @ X per level)")
    print(f"{'scheme':<18}{'level':>6}{'uniform s':>12}{'NU s':>10}{'NU/uniform':>12}")
    L = LEVELS[-1]
    steps_u = refine_levels(topo, "catmull-clark", L, Tags())
    steps_n = nu.nu_refine(topo, nu.NU_CC, d_edge, L)
    tu, _ = best(lambda: refine_levels(topo, "catmull-clark", L, Tags()) and
                 subdivide_points(steps_u, P))
    tn, _ = best(lambda: nu.rational_subdivide(nu.nu_refine(topo, nu.NU_CC, d_edge, L), P)[0])
    print(f"{nu.NU_CC:<18}{L:>6}{tu:>12.3f}{tn:>10.3f}{tn / tu:>12.2f}")

    print("\nrational NU Catmull-Clark (weights in [0.5, 2]) vs polynomial NU, cold")
    for L in LEVELS:
        tp, _ = best(nonuniform(nu.NU_CC, d_edge, L))
        tr, _ = best(nonuniform(nu.NU_CC, d_edge, L, w))
        print(f"  level {L}: polynomial {tp:.3f} s, rational {tr:.3f} s, ratio {tr / tp:.2f}")
    del steps_n


if __name__ == "__main__":
    main()
