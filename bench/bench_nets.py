"""Benchmark: rectangular-net cutting (18.3) and affine-frame cutting (18.5).

Figures printed (single thread, this machine):

* net cutting of a 64 x 64 net to 4 levels (1,048,576 output points) for each method,
  output points per second. Peer in the same run: scipy's tensor-product B-spline
  evaluation (``BSpline.design_matrix``) of the biquadratic surface at as many points;
  cross cutting with Chaikin ratios produces exactly that surface's refined control net.
  ratio = our points/s / scipy's points/s.
* affine-frame cutting of a 16 x 8 quad torus to levels 5-7, cold (topology + matrices)
  and warm (cached matrices, ``S @ X`` only), output vertices per second. Peer in the same
  run: this project's Doo-Sabin on the same topology split (dual_split), same levels.

Run: .venv/bin/python bench/bench_nets.py
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import BSpline
from timing import best_time

from cgdsl.kernel.subdivision.affine_frame import affine_frame
from cgdsl.kernel.subdivision.nets import cut_net, make_net, net_topology, planar_quad_net
from cgdsl.kernel.subdivision.refine import clear_cache, refine_levels, subdivide_points


def bench_nets() -> None:
    N = M = 64
    levels = 4
    rng = np.random.default_rng(0)
    P = make_net(rng.normal(size=(N, M, 3)))
    flat = planar_quad_net(
        np.cumsum(rng.normal(scale=0.05, size=(M, 3)) + [1, 0, 0], axis=0),
        np.cumsum(rng.normal(scale=0.05, size=(N, 3)) + [0, 1, 0], axis=0),
        1.0 + 0.002 * rng.normal(size=(N - 1, M - 1)), 1.0,
    )
    n_out = N * M * 4**levels
    # Peer: evaluate the periodic biquadratic B-spline at n_out points via design matrices.
    side = int(np.sqrt(n_out))
    knots = np.arange(M + 5, dtype=float)
    u = np.linspace(2, M + 2, side, endpoint=False)
    ext = np.asarray(P.points)[np.arange(N + 2) % N][:, np.arange(M + 2) % M]

    def peer() -> None:
        Bu = BSpline.design_matrix(u, knots, 2)
        Bv = BSpline.design_matrix(u, knots, 2)
        tmp = (Bu @ ext.reshape(N + 2, -1)).reshape(side, M + 2, 3)
        np.einsum("vj,ujd->uvd", Bv.toarray(), tmp)

    t_peer = best_time(peer)
    rate_peer = side * side / t_peer
    print(f"{'net method (64x64, 4 levels)':32s} {'seconds':>9s} {'points/s':>12s} {'ratio':>7s}")
    print(f"{'scipy B-spline eval (peer)':32s} {t_peer:9.3f} {rate_peer:12.3e} {1.0:7.2f}")
    for method in ("one-way", "cross", "affine-frame", "parallel-line"):
        net = flat if method == "parallel-line" else P
        t = best_time(lambda net=net, method=method: cut_net(net, method, 0.25, 0.25, 0.25, 0.25,
                                                             levels=levels, check=False))
        rate = n_out / t
        print(f"{method:32s} {t:9.3f} {rate:12.3e} {rate / rate_peer:7.2f}")


def bench_affine_frame() -> None:
    t = net_topology((16, 8), True, True)
    u = 2 * np.pi * np.arange(16) / 16
    v = 2 * np.pi * np.arange(8) / 8
    U, V = np.meshgrid(u, v, indexing="ij")
    X = np.stack([(2 + np.cos(V)) * np.cos(U), (2 + np.cos(V)) * np.sin(U), np.sin(V)],
                 -1).reshape(-1, 3)
    print()
    print(f"{'torus 16x8':22s} {'level':>5s} {'verts':>10s} {'cold v/s':>11s} "
          f"{'warm v/s':>11s} {'DS cold v/s':>12s} {'ratio cold':>10s}")
    for levels in (5, 6, 7):
        clear_cache()
        t0 = time.perf_counter()
        ft, Y, mats = affine_frame(t, X, mu=0.2, levels=levels, check=False)
        cold = time.perf_counter() - t0
        S = mats[0]
        for m in mats[1:]:
            S = m @ S
        S = sp.csr_matrix(S)
        warm = best_time(lambda S=S: S @ X)
        clear_cache()
        t0 = time.perf_counter()
        steps = refine_levels(t, "doo-sabin", levels)
        subdivide_points(steps, X)
        ds = time.perf_counter() - t0
        n = ft.n_vertices
        print(f"{'affine-frame mu=0.2':22s} {levels:5d} {n:10,d} {n / cold:11.3e} "
              f"{n / warm:11.3e} {n / ds:12.3e} {ds / cold:10.2f}")
    clear_cache()


if __name__ == "__main__":
    bench_nets()
    bench_affine_frame()
