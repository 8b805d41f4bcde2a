"""Measurement for issue 15: would a compiled kernel pay for the Catmull-Clark matrix?

The numpy writer of the all-quad refinement matrix (catmull_clark._quad_matrix: ~20
fancy-index gathers over arrays the size of the mesh) is the largest part of a cold
refinement. This script writes the same CSR matrix with one numba loop per row block, for
the common deep-level case (closed, all quads, no sharpness: every weight is smooth), and
prints, per torus level: numpy time, numba time (JIT compile excluded, cached on disk),
their ratio, and that the two matrices are identical (same indptr, indices and data, bit
for bit). It also prints numba's one-off costs: its import and a compile (or cache load),
which a fresh process would pay before the first refinement. Not used by cgdsl itself:
a measurement to decide on; numba is not a cgdsl dependency.

Run: .venv/bin/python bench/bench_cc_numba.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_subdivision import torus  # noqa: E402

from cgdsl.kernel.subdivision import catmull_clark as cc  # noqa: E402
from cgdsl.kernel.subdivision.quad_split import vertex_rings  # noqa: E402
from cgdsl.kernel.subdivision.refine import Tags, refine_levels  # noqa: E402
from cgdsl.kernel.subdivision.topology import topology_from_faces  # noqa: E402

t0 = time.perf_counter()
try:
    import numba
except ImportError:  # not a cgdsl dependency: nothing to measure without it
    print("numba is not installed: no measurement (pip install numba)")
    sys.exit(0)

NUMBA_IMPORT = time.perf_counter() - t0


@numba.njit(cache=True)
def _fill(fv, nxt, prv, ec, off, ring, indices, data, indptr):  # pragma: no cover
    """The smooth closed all-quad S (same layout as catmull_clark._quad_matrix)."""
    F = fv.shape[0] // 4
    E = ec.shape[0]
    V = off.shape[0] - 1
    for f in range(F):
        indptr[f] = 4 * f
        for c in range(4):
            indices[4 * f + c] = fv[4 * f + c]
            data[4 * f + c] = 0.25
    base = 4 * F
    for e in range(E):
        a = ec[e, 0]
        b = ec[e, 1]
        na = nxt[a]
        nb = nxt[b]
        p = base + 6 * e
        indptr[F + e] = p
        indices[p] = fv[a]
        indices[p + 1] = fv[na]
        indices[p + 2] = fv[nxt[na]]
        indices[p + 3] = fv[prv[a]]
        indices[p + 4] = fv[nxt[nb]]
        indices[p + 5] = fv[prv[b]]
        data[p] = 0.375
        data[p + 1] = 0.375
        for q in range(2, 6):
            data[p + q] = 1.0 / 16.0
    base += 6 * E
    p = base
    for v in range(V):
        k = off[v + 1] - off[v]
        kf = max(k, 1) * 1.0
        indptr[F + E + v] = p
        indices[p] = v
        data[p] = (kf - 1.75) / kf
        ws = 1.0 / (kf * kf)
        p += 1
        for h in range(off[v], off[v + 1]):
            nr = nxt[ring[h]]
            indices[p] = fv[nr]
            data[p] = 1.5 * ws
            indices[p + 1] = fv[nxt[nr]]
            data[p + 1] = 0.25 * ws
            p += 2
    indptr[F + E + V] = p


def numba_matrix(t):
    import scipy.sparse as sp

    off, ring = vertex_rings(t)
    F, E, V, H = t.n_faces, t.n_edges, t.n_vertices, t.n_corners
    nnz = 4 * F + 6 * E + V + 2 * H
    indices = np.empty(nnz, dtype=np.int32)
    data = np.empty(nnz)
    indptr = np.empty(F + E + V + 1, dtype=np.int32)
    _fill(t.face_vertices, t.corner_next, t.corner_prev, t.edge_corners, off, ring,
          indices, data, indptr)
    return sp.csr_matrix((data, indices, indptr), shape=(F + E + V, V))


def best(fn, repeat: int = 5) -> float:
    out = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t0)
    return out


def main() -> None:
    X, faces = torus()
    t0 = time.perf_counter()
    top = topology_from_faces(faces=faces)
    _fill_first = numba_matrix(top)  # compiles, or loads the on-disk cache
    first = time.perf_counter() - t0
    print(f"numba {numba.__version__}: import {NUMBA_IMPORT:.3f} s, first call (compile or "
          f"cache load) {first:.3f} s; the machine may be shared")
    compiled = cc.cc_kernels  # the C loops of cc_kernels.c (None when not built)
    print(f"{'torus level':>12s} {'rows':>10s} {'numpy s':>9s} {'numba s':>9s} {'ratio':>7s} "
          f"{'identical':>10s} {'C s':>9s} {'numpy/C':>8s}")
    steps = refine_levels(top, "catmull-clark", 6)
    tops = [top] + [s.topology for s in steps]
    for level, t in enumerate(tops):
        if level < 3:
            continue
        se, sv = cc.effective_sharpness(t, Tags())
        vertex_rings(t)  # both writers use the cached rings
        cc.cc_kernels = None  # the numpy writer
        try:
            a = cc._quad_matrix(t, se, sv)
            t_np = best(lambda t=t, se=se, sv=sv: cc._quad_matrix(t, se, sv))
        finally:
            cc.cc_kernels = compiled
        b = numba_matrix(t)
        same = (np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
                and np.array_equal(a.data, b.data))
        t_nb = best(lambda t=t: numba_matrix(t))
        line = (f"{level:>12d} {a.shape[0]:>10,} {t_np:9.4f} {t_nb:9.4f} {t_np / t_nb:7.1f} "
                f"{str(same):>10s}")
        if compiled is not None:
            c = cc._quad_matrix(t, se, sv)
            assert c.indices.tobytes() == a.indices.tobytes()
            assert c.data.tobytes() == a.data.tobytes()
            t_c = best(lambda t=t, se=se, sv=sv: cc._quad_matrix(t, se, sv))
            line += f" {t_c:9.4f} {t_np / t_c:8.1f}"
        print(line)
    print("ratio = numpy / numba (higher: numba faster); numpy/C likewise for the compiled "
          "loops cgdsl uses when built (cc_kernels); rows = fine vertices of that step")


if __name__ == "__main__":
    main()
