"""Benchmark: curve/curve, surface/plane and large-net surface/surface intersection vs OCCT.

Rows of issue 15's table that bench_intersect.py (16 x 16 pairs) does not cover, each
measured against OCCT (through OCP) in the same run on the same curves and surfaces:

* curve/curve 2D: two wiggly cubic B-splines of 16 and of 64 poles crossing many times,
  cgdsl.kernel.intersection.curve_curve.intersect_curves against
  Geom2dAPI_InterCurveCurve; intersections found by each;
* surface/plane: sections of a 16 x 16 and a 64 x 64 bicubic height field by a
  horizontal plane, intersect_surface_plane against GeomAPI_IntSS(surface, Geom_Plane);
* surface/surface nets 48 x 48 up to 128 x 128 (height fields, the second tilted), the
  default subdivision method against GeomAPI_IntSS (OCCT raises on some of them: its
  columns then show nan and -1).

Times: CPU seconds of this process (time.process_time), best of --repeat (the nets:
best of --net-repeat); conversion to OCCT objects not timed; ratio = cgdsl / OCCT
(lower is better). Single thread both sides. A benchmark, never a test.

Run: .venv/bin/python bench/bench_queries.py [--repeat 3] [--net-repeat 1] [--quick]
    [--curves] [--cpu] [--inner N] [--numpy]
(--quick: only the 48 x 48 net; --curves: the curve/curve rows only; --cpu: the curve rows'
figures the best of --repeat runs of --inner calls, per call, in CPU time (the other rows
are always CPU time); --numpy: the curve rows without the compiled cc_curves loops)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "kernel"))
from isect_shapes import height_field, occ_surface  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import timing  # noqa: E402

from cgdsl.kernel.bspline.splines import BSplineCurve  # noqa: E402
from cgdsl.kernel.intersection.curve_curve import intersect_curves  # noqa: E402
from cgdsl.kernel.intersection.surface_plane import intersect_surface_plane  # noqa: E402
from cgdsl.kernel.intersection.surfaces import intersect_surfaces  # noqa: E402


def best_time_and_result(fn, repeat: int = 3, clock=time.process_time):
    """The shortest time (``clock``: CPU seconds of this process unless told) of
    ``repeat`` calls of ``fn`` and the result of the last call."""
    return timing.best_time_and_result(fn, repeat, clock)


def wiggly(rng: np.random.Generator, n: int, offset: float) -> BSplineCurve:
    x = np.linspace(0.0, 1.0, n)
    y = offset + 0.3 * rng.uniform(-1, 1, n)
    knots = np.r_[[0.0] * 4, np.linspace(0, 1, n - 2)[1:-1], [1.0] * 4]
    return BSplineCurve(3, knots, np.stack([x, y], 1))


def occ_curve2d(c: BSplineCurve):
    from OCP.Geom2d import Geom2d_BSplineCurve
    from OCP.gp import gp_Pnt2d
    from OCP.TColgp import TColgp_Array1OfPnt2d
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    poles = TColgp_Array1OfPnt2d(1, len(c.points))
    for i, p in enumerate(c.points):
        poles.SetValue(i + 1, gp_Pnt2d(float(p[0]), float(p[1])))
    vals, mult = np.unique(np.asarray(c.knots), return_counts=True)
    kv, km = TColStd_Array1OfReal(1, len(vals)), TColStd_Array1OfInteger(1, len(vals))
    for i, (v, m) in enumerate(zip(vals, mult)):
        kv.SetValue(i + 1, float(v))
        km.SetValue(i + 1, int(m))
    return Geom2d_BSplineCurve(poles, kv, km, c.degree)


def row(name: str, t_occ: float, n_occ: int, t_ours: float, n_ours: int, what: str) -> None:
    print(f"{name:34s} {t_occ:9.6f} {n_occ:6d} | {t_ours:9.6f} {n_ours:6d} "
          f"{t_ours / max(t_occ, 1e-9):8.2f}   {what}", flush=True)


def curve_case(
    c1: BSplineCurve, c2: BSplineCurve, tol: float, rep: int, cpu: bool = False, inner: int = 1
) -> tuple:
    from OCP.Geom2dAPI import Geom2dAPI_InterCurveCurve

    o1, o2 = occ_curve2d(c1), occ_curve2d(c2)
    clock = time.process_time if cpu else time.perf_counter

    def timed(fn):  # best of rep, each the mean of `inner` calls (above the clock's tick)
        t, out = best_time_and_result(lambda: [fn() for _ in range(inner)][-1], rep, clock)
        return t / inner, out

    t_occ, inter = timed(lambda: Geom2dAPI_InterCurveCurve(o1, o2, tol))
    t_ours, res = timed(lambda: intersect_curves(c1, c2, tol))
    return t_occ, inter.NbPoints(), t_ours, len(res.points)


def plane_case(s, z: float, tol: float, rep: int) -> tuple:
    from OCP.Geom import Geom_Plane
    from OCP.GeomAPI import GeomAPI_IntSS
    from OCP.gp import gp_Dir, gp_Pln, gp_Pnt

    occ_s = occ_surface(s)
    plane = Geom_Plane(gp_Pln(gp_Pnt(0, 0, z), gp_Dir(0, 0, 1)))
    t_occ, inter = best_time_and_result(lambda: GeomAPI_IntSS(occ_s, plane, tol), rep)
    t_ours, res = best_time_and_result(
        lambda: intersect_surface_plane(s, [0, 0, z], [0, 0, 1], tol), rep)
    return t_occ, inter.NbLines(), t_ours, len(res.curves)


def net_case(a, b, tol: float, rep: int = 1) -> tuple:
    from OCP.GeomAPI import GeomAPI_IntSS

    oa, ob = occ_surface(a), occ_surface(b)
    try:
        t_occ, inter = best_time_and_result(lambda: GeomAPI_IntSS(oa, ob, tol), rep)
        n_occ = inter.NbLines()
    except Exception as exc:  # OCCT fails on some large nets (knot spacing of its lines)
        print(f"  (OCCT failed: {type(exc).__name__}: {exc}; its columns show nan, -1)")
        t_occ, n_occ = float("nan"), -1
    t_ours, res = best_time_and_result(lambda: intersect_surfaces(a, b, tol), rep)
    return t_occ, n_occ, t_ours, len(res.curves)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--net-repeat", type=int, default=1)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--curves", action="store_true", help="the curve/curve rows only")
    ap.add_argument("--cpu", action="store_true", help="curve rows: CPU time, not wall time")
    ap.add_argument("--inner", type=int, default=1, help="curve rows: calls per timing")
    ap.add_argument("--numpy", action="store_true",
                    help="curve rows: the numpy kernels even when cc_curves is built")
    args = ap.parse_args()
    if args.numpy:
        import cgdsl.kernel.intersection.curve_kernels as ck

        ck.cc_curves = None
    tol, rep = args.tol, args.repeat
    clock = "CPU" if args.cpu else "wall"
    print(f"tol = {tol:g}; CPU seconds, best of {rep} (nets: {args.net_repeat}; curve rows: "
          f"{clock} time, {args.inner} calls each); ratio = cgdsl / OCCT; the machine may be "
          "shared")
    print(f"{'case':34s} {'OCCT s':>9s} {'found':>6s} | {'cgdsl s':>9s} {'found':>6s} "
          f"{'ratio':>8s}")
    rng = np.random.default_rng(15)
    for n in (16, 64):
        c1, c2 = wiggly(rng, n, 0.0), wiggly(rng, n, 0.02)
        row(f"curve/curve 2D, {n} poles", *curve_case(c1, c2, tol, rep, args.cpu, args.inner),
            "intersection points")
    if args.curves:
        return
    for n in (16, 64):
        s = height_field(np.random.default_rng(n), n, 0.1)
        z = float(np.median(np.asarray(s.points)[..., 2]))
        row(f"surface/plane, {n}x{n} height field", *plane_case(s, z, tol, rep),
            "section curves")
    for n in (48,) if args.quick else (48, 64, 96, 128):
        rng_n = np.random.default_rng(2026)
        a = height_field(rng_n, n, 0.08)
        b = height_field(rng_n, n, 0.08, tilt=(0.4, -0.25), offset=-0.05)
        try:
            row(f"surface/surface net {n}x{n}", *net_case(a, b, tol, args.net_repeat), "curves")
        except Exception as exc:  # the budget refusal this row exists to show
            print(f"{f'surface/surface net {n}x{n}':34s} {type(exc).__name__}: {exc}")


if __name__ == "__main__":
    main()
