"""Benchmark: surface/surface intersection, cgdsl strategies against OCCT GeomAPI_IntSS.

Pairs of 16 x 16-pole bicubic B-spline surfaces (wavy height fields, one tilted so they
cross), and two Catmull-Clark limit surfaces (their exact bicubic patches from
cgdsl.kernel.patches). For every pair the same surfaces go to cgdsl's subdivision
(11.7.1) and affine-frame marching (11.11 + 11.12) strategies and to OCCT's
GeomAPI_IntSS in the same run; the table gives the times, the ratios to OCCT, the curves
found, and the largest distance of our points to both surfaces (measured by OCCT).

Run: .venv/bin/python bench/bench_intersect.py [--pairs 3] [--tol 1e-6]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "kernel"))
from isect_shapes import (  # noqa: E402  (test helpers: shapes and OCCT converters)
    height_field,
    occ_distance_to_surface,
    occ_surface,
)

from cgdsl.kernel.bspline import BSplineSurface  # noqa: E402
from cgdsl.kernel.intersect_surfaces import intersect_surfaces  # noqa: E402


def occ_time(a: BSplineSurface, b: BSplineSurface, tol: float) -> tuple[float, int]:
    from OCP.GeomAPI import GeomAPI_IntSS

    sa, sb = occ_surface(a), occ_surface(b)  # conversion not timed
    t = time.perf_counter()
    inter = GeomAPI_IntSS(sa, sb, tol)
    n = inter.NbLines() if inter.IsDone() else -1
    return time.perf_counter() - t, n


def ours(a, b, tol, method):
    t = time.perf_counter()
    res = intersect_surfaces(a, b, tol, method=method)
    dt = time.perf_counter() - t
    pts = np.vstack([c.points for c in res.curves]) if res.curves else np.zeros((0, 3))
    sample = pts[:: max(1, len(pts) // 60)]
    err = 0.0
    if len(sample):
        err = max(
            occ_distance_to_surface(a, sample).max(), occ_distance_to_surface(b, sample).max()
        )
    return dt, len(res.curves), err


def cc_pair() -> list[tuple[BSplineSurface, BSplineSurface]]:
    """Exact bicubic patches of two Catmull-Clark surfaces: a wavy sheet and a tilted one."""
    from cgdsl.kernel import patches
    from cgdsl.kernel.topology import topology_from_faces

    def sheet(n, z_of):
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        verts = np.stack([i / (n - 1), j / (n - 1), z_of(i / (n - 1), j / (n - 1))], -1)
        idx = np.arange(n * n).reshape(n, n)
        faces = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1)
        topo = topology_from_faces(faces=faces.reshape(-1, 4))
        layout = patches.catmull_clark_patches(topo, verts.reshape(-1, 3))
        return [
            BSplineSurface(*p.degree, p.knots_u, p.knots_v, p.poles, p.weights)
            for p in layout.patches
        ]

    a = sheet(12, lambda u, v: 0.1 * np.sin(6 * u) * np.cos(5 * v))
    b = sheet(12, lambda u, v: 0.4 * u - 0.2 + 0.05 * np.cos(7 * v))
    return [(pa, pb) for pa in a for pb in b]  # every exact patch of one against the other


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--tol", type=float, default=1e-6)
    args = ap.parse_args()
    rng = np.random.default_rng(2026)
    cases = []
    for k in range(args.pairs):
        a = height_field(rng, 16, 0.08)
        b = height_field(rng, 16, 0.08, tilt=(0.4, -0.25), offset=-0.05)
        cases.append((f"bicubic 16x16 #{k}", [(a, b)]))
    cc = cc_pair()
    cases.append((f"CC sheets ({len(cc)} patch pairs)", cc))
    print(f"tol = {args.tol:g}; times in seconds; ratio = ours / OCCT (lower is better)")
    head = (
        f"{'pair':24} {'OCCT':>8} {'lines':>5} | {'method':12} {'time':>8} {'ratio':>7} "
        f"{'curves':>6} {'max dist':>9}"
    )
    print(head)
    print("-" * len(head))
    for name, a, b in cases:
        t_occ, n_occ = occ_time(a, b, args.tol)
        for method in ("subdivision", "affine-frame", "difference"):
            dt, nc, err = ours(a, b, args.tol, method)
            print(
                f"{name:24} {t_occ:8.3f} {n_occ:5d} | {method:12} {dt:8.3f} "
                f"{dt / max(t_occ, 1e-9):7.1f} {nc:6d} {err:9.1e}"
            )


if __name__ == "__main__":
    main()
