"""The compiled Catmull-Clark loops (cc_kernels) give the same bytes as the numpy code.

Each case refines a mesh three levels with the compiled module and again with it switched
off (the numpy reference), and compares every CSR array of every level's matrix and the
refined points bit for bit. Cases: closed meshes, boundaries (both boundary options),
infinitely sharp, semi-sharp and fractional creases, sharp corners, n-gons (their first
level uses the COO path, the deeper ones the all-quad path). The compiled (n, 3) product
is compared with scipy's. Exactness against OpenSubdiv is test_catmull_clark_osd.py's job.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from subd_meshes import CUBE, MESHES, grid_faces, torus_cage

from cgdsl.kernel.subdivision import catmull_clark, refine
from cgdsl.kernel.subdivision.refine import Tags, clear_cache, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces

cc = catmull_clark.cc_kernels
pytestmark = pytest.mark.skipif(
    cc is None, reason="cc_kernels not built (pip install -e . / make builds it)"
)


def _cases():
    rng = np.random.default_rng(7)
    P, torus = torus_cage(6, 4)
    yield "torus", torus, P, Tags(), {}
    t = topology_from_faces(faces=CUBE)
    se = np.zeros(t.n_edges)
    se[[0, 3, 5]] = [np.inf, 2.5, 0.4]
    sv = np.zeros(t.n_vertices)
    sv[2] = 1.7
    yield "cube creases", CUBE, rng.normal(size=(8, 3)), Tags(se, sv), {}
    g = grid_faces(4, 3)
    yield "grid", g, rng.normal(size=(20, 3)), Tags(), {}
    yield "grid corners", g, rng.normal(size=(20, 3)), Tags(), {"boundary": "edge-and-corner"}
    tg = topology_from_faces(faces=g)
    se = np.zeros(tg.n_edges)
    se[[1, 6, 7, 12]] = [1.0, 0.3, 3.2, np.inf]
    yield "grid creases", g, rng.normal(size=(20, 3)), Tags(se), {}
    m = MESHES["mixed"]
    n = 1 + max(max(f) for f in m)
    yield "mixed", m, rng.normal(size=(n, 3)), Tags(), {"boundary": "edge-and-corner"}


def _refine(faces, P, tags, opts):
    clear_cache()
    t = topology_from_faces(faces=faces)
    steps = refine_levels(t, "catmull-clark", 3, tags, **opts)
    return steps, subdivide_points(steps, P)


@pytest.mark.parametrize("case", list(_cases()), ids=lambda c: c[0])
def test_compiled_equals_numpy(case, monkeypatch):
    _, faces, P, tags, opts = case
    fast_steps, fast_P = _refine(faces, P, tags, opts)
    monkeypatch.setattr(catmull_clark, "cc_kernels", None)
    monkeypatch.setattr(refine, "cc_kernels", None, raising=False)
    ref_steps, ref_P = _refine(faces, P, tags, opts)
    clear_cache()
    for a, b in zip(fast_steps, ref_steps, strict=True):
        A, B = a.matrix, b.matrix
        assert A.shape == B.shape
        for name in ("indptr", "indices", "data"):
            x, y = getattr(A, name), getattr(B, name)
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name
    assert fast_P.tobytes() == ref_P.tobytes()
    # rows sum to one (the matrices are affine combinations)
    for s in fast_steps:
        np.testing.assert_allclose(np.asarray(s.matrix.sum(axis=1)).ravel(), 1.0, atol=1e-14)


@pytest.mark.parametrize("index", [np.int32, np.int64])
def test_matmul3_equals_scipy(index):
    rng = np.random.default_rng(3)
    S = sp.random(300, 120, density=0.05, format="csr", random_state=rng)
    S.indices = S.indices.astype(index)
    S.indptr = S.indptr.astype(index)
    x = rng.normal(size=(120, 3))
    out = np.empty((300, 3))
    cc.csr_matmul3(S.indptr, S.indices, S.data, x, out, np.dtype(index).itemsize)
    assert out.tobytes() == (S @ x).tobytes()


def test_matmul3_refuses_bad_index():
    S = sp.csr_matrix((np.ones(2), np.array([0, 9], np.int32), np.array([0, 1, 2], np.int32)),
                      shape=(2, 10))
    with pytest.raises(ValueError, match="out of range"):
        cc.csr_matmul3(S.indptr, S.indices, S.data, np.zeros((5, 3)), np.empty((2, 3)), 4)


@pytest.mark.parametrize("faces", [CUBE, torus_cage(5, 3)[1]], ids=["cube", "torus"])
def test_compiled_quad_split_equals_numpy_and_validated(faces, monkeypatch):
    from subd_meshes import TOPOLOGY_FIELDS, assert_same_topology, revalidated

    from cgdsl.kernel.subdivision import quad_split as qs

    t = topology_from_faces(faces=faces)
    fast = [qs.quad_split(t)[0]]
    for _ in range(2):
        fast.append(qs.quad_split(fast[-1])[0])
    monkeypatch.setattr(qs, "cc_kernels", None)
    ref = [qs.quad_split(t)[0]]
    for _ in range(2):
        ref.append(qs.quad_split(ref[-1])[0])
    for a, b in zip(fast, ref, strict=True):
        for name in TOPOLOGY_FIELDS:
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
        assert_same_topology(a, revalidated(a))  # and both equal the validating build
