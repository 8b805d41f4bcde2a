"""Benchmark: corner cutting of a closed 1,000-vertex polygon to >= 1 M points.

Prints output points per second for cgdsl.kernel.curves.corner_cutting.corner_cut with constant
parameters (Chaikin), with a vectorized per-vertex callable schedule (k, i) -> array, and
with a scalar-only callable (the per-vertex fallback), and for two peers measured in the
same run on the same number of output points:

* a straightforward per-point Python loop of the same iteration (18.1.2);
* scipy.interpolate.BSpline evaluating the same limit curve (Chaikin = the periodic
  uniform quadratic B-spline) at as many parameters.

Each figure is the best of ``--repeat`` runs. Usage::

    .venv/bin/python bench/bench_curves.py [--vertices 1000] [--levels 10] [--repeat 3]
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable

import numpy as np
from scipy.interpolate import BSpline
from scipy.spatial import cKDTree
from timing import best_time

from cgdsl.errors import CgdslWarning
from cgdsl.kernel.curves.corner_cutting import corner_cut


def python_loop(points: np.ndarray, levels: int, lam: float, mu: float) -> list:
    """The iteration written plainly: one Python step per output point."""
    p = [tuple(map(float, q)) for q in points]
    for _ in range(levels):
        n = len(p)
        out = []
        for i in range(n):
            x, y = p[i]
            px, py = p[i - 1]
            nx, ny = p[(i + 1) % n]
            out.append((x + lam * (px - x), y + lam * (py - y)))
            out.append((x + mu * (nx - x), y + mu * (ny - y)))
        p = out
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=1000)
    ap.add_argument("--levels", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    # the scalar-only schedule warns that it falls back to per-vertex calls: expected here
    warnings.simplefilter("ignore", CgdslWarning)
    n, levels = args.vertices, args.levels
    out_points = n * 2**levels

    rng = np.random.default_rng(0)
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    poly = np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(0.8, 1.2, (n, 1))

    def vec_schedule(k: int, i: np.ndarray) -> np.ndarray:
        return 0.2 + 0.05 * (i % 2)  # per vertex, alternating

    def scalar_schedule(k: int, i: int) -> float:
        if isinstance(i, np.ndarray):
            raise TypeError("scalar only")  # forces the documented per-vertex fallback
        return 0.25 if i % 2 else 0.2

    ctrl = np.concatenate([poly, poly[:2]])
    spline = BSpline(np.arange(n + 5, dtype=float), ctrl, 2)
    ts = np.linspace(2.0, 2.0 + n, out_points, endpoint=False)
    methods: list[tuple[str, Callable[[], object]]] = [
        ("corner_cut, constant 1/4",
         lambda: corner_cut(poly, closed=True, lam=0.25, mu=0.25, levels=levels)),
        ("corner_cut, callable (k, i) per vertex",
         lambda: corner_cut(poly, closed=True, lam=vec_schedule, mu=0.25, levels=levels)),
        ("corner_cut, scalar-only callable (fallback)",
         lambda: corner_cut(poly, closed=True, lam=scalar_schedule, mu=0.25, levels=levels)),
        ("peer: per-point Python loop", lambda: python_loop(poly, levels, 0.25, 0.25)),
        ("peer: scipy BSpline evaluation", lambda: spline(ts)),
    ]
    # Rounds over all methods (best of each), so load changes on a shared machine hit
    # every method alike.
    best = {name: float("inf") for name, _ in methods}
    for _ in range(args.repeat):
        for name, fn in methods:
            best[name] = min(best[name], best_time(fn, 1))
    rows = [(name, best[name]) for name, _ in methods]
    t_loop = best["peer: per-point Python loop"]
    t_scipy = best["peer: scipy BSpline evaluation"]

    # sanity: the fast path and the loop agree
    a = corner_cut(poly[:20], closed=True, lam=0.25, mu=0.25, levels=4)
    b = np.array(python_loop(poly[:20], 4, 0.25, 0.25))
    assert np.abs(a - b).max() < 1e-12

    print(f"closed polygon of {n} vertices, {levels} levels -> {out_points:,} points")
    print(f"{'method':48s} {'seconds':>9s} {'M points/s':>11s}")
    for name, t in rows:
        print(f"{name:48s} {t:9.4f} {out_points / t / 1e6:11.2f}")
    t_const = rows[0][1]
    t_call = rows[1][1]
    print("ratios are peer time / corner_cut time (> 1: corner_cut is faster)")
    print(f"constant vs Python loop   : {t_loop / t_const:8.2f}")
    print(f"callable vs Python loop   : {t_loop / t_call:8.2f}")
    print(f"constant vs scipy BSpline : {t_scipy / t_const:8.2f}")
    print(f"callable vs scipy BSpline : {t_scipy / t_call:8.2f}")
    levels_table()


def sample_closed(p: np.ndarray, spacing: float) -> np.ndarray:
    """Points along a closed polyline, at most ``spacing`` apart."""
    a = p
    ab = np.roll(p, -1, axis=0) - p
    count = np.maximum(1, np.ceil(np.linalg.norm(ab, axis=1) / spacing)).astype(np.int64)
    edge = np.repeat(np.arange(len(p)), count)
    start = np.repeat(np.cumsum(count) - count, count)
    t = (np.arange(edge.size) - start) / count[edge]
    return a[edge] + t[:, None] * ab[edge]


def levels_table(seed: int = 1, tol: float = 1e-3) -> None:
    """Levels asked for by (18.2.12), by the measured rule, and actually needed (the
    smallest level whose distance to a polygon 7 levels finer is <= tol)."""
    from cgdsl.kernel.curves.corner_cutting import corner_cut_result

    rng = np.random.default_rng(seed)
    poly = rng.normal(size=(8, 2))
    poly /= np.ptp(poly, axis=0).max()  # about unit size
    print(f"\nlevels for tol = {tol:g} on a random closed 8-gon of unit size")
    print(f"{'lam, mu':>10s} {'(18.2.12)':>10s} {'measured':>9s} {'needed':>7s}")
    for lam, mu in ((0.25, 0.25), (0.1, 0.2), (0.2, 0.3), (0.3, 0.3)):
        bound = corner_cut_result(poly, closed=True, lam=lam, mu=mu, tol=tol)
        meas = corner_cut_result(poly, closed=True, lam=lam, mu=mu, tol=tol, stop="measured")
        needed = None
        for k in range(min(bound.levels, 14) + 1):
            q = corner_cut(poly, closed=True, lam=lam, mu=mu, levels=k)
            extra = max(2, min(8, 20 - k))  # keep the fine polygon <= ~8 M points
            fine = corner_cut(q, closed=True, lam=lam, mu=mu, levels=extra)
            # symmetric distance through KD-trees on both polylines sampled at spacing
            # tol / 10 (over-estimates by at most that)
            sq, sf = sample_closed(q, tol / 10), sample_closed(fine, tol / 10)
            there = cKDTree(sf).query(sq)[0].max()
            back = cKDTree(sq).query(sf)[0].max()
            if max(there, back) <= tol:
                needed = k
                break
        print(f"{lam:4.2f}, {mu:4.2f} {bound.levels:10d} {meas.levels:9d} {needed!s:>7s}")


if __name__ == "__main__":
    main()
