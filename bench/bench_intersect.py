"""Benchmark: surface/surface intersection, cgdsl strategies against OCCT GeomAPI_IntSS.

Pairs of 16 x 16-pole bicubic B-spline surfaces (wavy height fields, one tilted so they
cross), and two Catmull-Clark limit surfaces (their exact bicubic patches from
cgdsl.kernel.patches.exact). For every pair the same surfaces go to cgdsl's subdivision
(11.7.1) and affine-frame marching (11.11 + 11.12) strategies and to OCCT's
GeomAPI_IntSS in the same run; the table gives the times, the ratios to OCCT, the curves
found, and the largest distance of our points to both surfaces (measured by OCCT).

Times are the best of --repeat runs in CPU seconds of this process (time.process_time:
single-threaded on both sides, and less disturbed than wall time when the machine is
shared); the wall-clock best is printed beside it.

Run: .venv/bin/python bench/bench_intersect.py [--pairs 3] [--tol 1e-6] [--repeat 5]
     [--methods subdivision,affine-frame,difference]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "kernel"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "kernel" / "intersection"))
from isect_shapes import (  # noqa: E402  (test helpers: shapes and OCCT converters)
    height_field,
    occ_distance_to_surface,
    occ_surface,
)
from test_surface_surface import densify  # noqa: E402

from cgdsl.kernel.bspline.splines import BSplineSurface  # noqa: E402
from cgdsl.kernel.intersection.surfaces import intersect_surfaces


def best_cpu(fn, repeat: int):
    """(best CPU seconds, best wall seconds, last result) of ``repeat`` calls of fn."""
    cpu = wall = float("inf")
    out = None
    for _ in range(max(1, repeat)):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - w0)
    return cpu, wall, out


def occ_run(pairs, tol: float, repeat: int = 1):
    """OCCT GeomAPI_IntSS over all patch pairs: CPU and wall time, lines, sampled points."""
    from OCP.GeomAPI import GeomAPI_IntSS

    conv = [(occ_surface(a), occ_surface(b)) for a, b in pairs]  # conversion not timed
    dt, wall, inters = best_cpu(lambda: [GeomAPI_IntSS(sa, sb, tol) for sa, sb in conv], repeat)
    lines = []
    for inter in inters:
        for k in range(1, inter.NbLines() + 1):
            c = inter.Line(k)
            ts = np.linspace(c.FirstParameter(), c.LastParameter(), 400)
            pts = [c.Value(float(x)) for x in ts]
            lines.append(np.array([[p.X(), p.Y(), p.Z()] for p in pts]))
    return dt, wall, len(lines), lines


def _dist_to_polylines(x: np.ndarray, lines: list[np.ndarray]) -> np.ndarray:
    best = np.full(len(x), np.inf)
    for poly in lines:
        a, b = poly[:-1], poly[1:]
        ab = b - a
        den = np.maximum(np.einsum("sd,sd->s", ab, ab), 1e-300)
        t = np.clip(np.einsum("ksd,sd->ks", x[:, None] - a[None], ab) / den, 0, 1)
        d = np.linalg.norm(x[:, None] - a[None] - t[..., None] * ab[None], axis=2).min(1)
        best = np.minimum(best, d)
    return best


def ours(pairs, tol, method, occ_lines, repeat: int = 1):
    dt, wall, results = best_cpu(
        lambda: [intersect_surfaces(a, b, tol, method=method) for a, b in pairs], repeat)
    curves = [(c, a, b) for r, (a, b) in zip(results, pairs) for c in r.curves]
    err = 0.0
    for c, a, b in curves:
        sample = c.points[:: max(1, len(c.points) // 20)]
        err = max(
            err,
            occ_distance_to_surface(a, sample).max(),
            occ_distance_to_surface(b, sample).max(),
        )
    # curves of ours that OCCT has not (farther than 1e-3 from every OCCT line), and back
    extra = sum(
        1
        for c, _, _ in curves
        if not occ_lines or _dist_to_polylines(c.points, occ_lines).max() > 1e-3
    )
    # compare with true curve points between our vertices (refined midpoints), not chords
    dense = [(densify(a, b, c), c.closed) for c, a, b in curves]
    ours_lines = [np.vstack([p, p[:1]]) if closed else p for p, closed in dense]
    missed = sum(
        1 for L in occ_lines if not ours_lines or _dist_to_polylines(L, ours_lines).max() > 1e-3
    )
    delegated = sum(r.stats.get("delegated_to_subdivision", 0) for r in results)
    return dt, wall, len(curves), err, extra, missed, delegated


def cc_pair() -> list[tuple[BSplineSurface, BSplineSurface]]:
    """Exact bicubic patches of two Catmull-Clark surfaces: a wavy sheet and a tilted one."""
    from cgdsl.kernel.patches import exact as exact_patches
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    def sheet(n, z_of):
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        verts = np.stack([i / (n - 1), j / (n - 1), z_of(i / (n - 1), j / (n - 1))], -1)
        idx = np.arange(n * n).reshape(n, n)
        faces = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1)
        topo = topology_from_faces(faces=faces.reshape(-1, 4))
        layout = exact_patches.catmull_clark_patches(topo, verts.reshape(-1, 3))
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
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--methods", default="subdivision,affine-frame,difference")
    args = ap.parse_args()
    rng = np.random.default_rng(2026)
    cases = []
    for k in range(args.pairs):
        a = height_field(rng, 16, 0.08)
        b = height_field(rng, 16, 0.08, tilt=(0.4, -0.25), offset=-0.05)
        cases.append((f"bicubic 16x16 #{k}", [(a, b)]))
    cc = cc_pair()
    cases.append((f"CC sheets ({len(cc)} patch pairs)", cc))
    print(f"tol = {args.tol:g}; CPU seconds, best of {args.repeat} (wall best in brackets); "
          "ratio = ours / OCCT by CPU (lower is better)")
    head = (
        f"{'pair':26} {'OCCT':>7} {'(wall)':>8} {'lines':>5} | {'method':12} {'time':>7} "
        f"{'(wall)':>8} {'ratio':>6} {'curves':>6} {'max dist':>8} {'not in OCCT':>11} "
        f"{'OCCT not ours':>13}"
    )
    print(head)
    print("-" * len(head))
    for name, pairs in cases:
        t_occ, w_occ, n_occ, occ_lines = occ_run(pairs, args.tol, args.repeat)
        for method in args.methods.split(","):
            dt, wall, nc, err, extra, missed, deleg = ours(
                pairs, args.tol, method, occ_lines, args.repeat)
            print(
                f"{name:26} {t_occ:7.3f} ({w_occ:6.3f}) {n_occ:5d} | {method:12} {dt:7.3f} "
                f"({wall:6.3f}) {dt / max(t_occ, 1e-9):6.2f} {nc:6d} {err:8.1e} {extra:11d} "
                f"{missed:13d}"
                + (f"  ({deleg} pair(s) handed to subdivision)" if deleg else "")
            )
    print("max dist: largest OCCT-measured distance of our points to either surface;")
    print("not in OCCT / OCCT not ours: curves farther than 1e-3 from every curve of the other.")
    print("handed to subdivision: the tracer's loop detection left too many patch pairs")
    print("undecided (near-parallel normals) and it ran the subdivision method instead.")


if __name__ == "__main__":
    main()
