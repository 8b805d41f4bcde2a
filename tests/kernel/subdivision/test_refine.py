"""Refinement machinery (cgdsl.kernel.subdivision.refine): the two topology splits and the cache."""

import numpy as np
import pytest
from subd_meshes import MESHES, MIXED, assert_same_topology, grid_faces, revalidated  # noqa: E402

from cgdsl.kernel.subdivision.dual_split import dual_split
from cgdsl.kernel.subdivision.quad_split import quad_split, topology_unchecked, vertex_rings
from cgdsl.kernel.subdivision.refine import refine_levels, stencil_table, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces


@pytest.mark.parametrize("name", sorted(MESHES))
def test_quad_split_equals_validated_topology(name):
    t = topology_from_faces(faces=MESHES[name])
    fine, maps = quad_split(t)
    assert_same_topology(fine, revalidated(fine))
    assert fine.n_faces == t.n_corners
    assert (fine.face_sizes == 4).all()
    assert fine.euler_characteristic() == t.euler_characteristic()
    assert fine.is_closed == t.is_closed
    # edge halves come from the right coarse edges
    half = maps.fine_edge_parent >= 0
    assert np.array_equal(fine.edges[half, 0] - t.n_faces, maps.fine_edge_parent[half])


@pytest.mark.parametrize("name", sorted(MESHES))
def test_quad_split_twice(name):
    t = topology_from_faces(faces=MESHES[name])
    f1, _ = quad_split(t)
    f2, _ = quad_split(f1)
    assert_same_topology(f2, revalidated(f2))


@pytest.mark.parametrize("name", sorted(MESHES))
def test_dual_split_counts_and_euler(name):
    t = topology_from_faces(faces=MESHES[name])
    fine, maps = dual_split(t)
    assert fine.n_vertices == t.n_corners
    assert fine.euler_characteristic() == t.euler_characteristic()
    assert fine.is_closed == t.is_closed
    if t.is_closed:
        assert fine.n_faces == t.n_faces + t.n_edges + t.n_vertices
    # every F-face lists the corners of its parent face
    assert np.array_equal(fine.face_vertices[: t.n_corners], np.arange(t.n_corners))


def test_dual_split_boundary_runs_along_coarse_boundary():
    t = topology_from_faces(faces=grid_faces(3, 2))
    fine, maps = dual_split(t)
    # each fine boundary edge joins corners at coarse vertices that are equal or joined by
    # a coarse boundary edge
    be = fine.edges[fine.edge_is_boundary]
    va, vb = maps.corner_vertex[be[:, 0]], maps.corner_vertex[be[:, 1]]
    same = va == vb
    coarse_b = t.edge_index(np.stack([va[~same], vb[~same]], 1))
    assert (coarse_b >= 0).all()
    assert t.edge_is_boundary[coarse_b].all()


def test_vertex_rings_are_fans():
    t = topology_from_faces(faces=MIXED)
    off, ring = vertex_rings(t)
    fv = t.face_vertices
    assert np.array_equal(np.diff(off), t.vertex_face_count)
    for v in range(t.n_vertices):
        r = ring[off[v] : off[v + 1]]
        assert (fv[r] == v).all()
        # consecutive ring corners share an edge: outgoing neighbour of r[i+1] equals the
        # incoming neighbour (prev vertex) of r[i]
        for i in range(len(r) - 1):
            assert fv[t.corner_prev[r[i]]] == fv[t.corner_next[r[i + 1]]]


def _cyclic_equal(a, b) -> bool:
    return len(a) == len(b) and any(np.array_equal(np.roll(a, r), b) for r in range(len(a)))


@pytest.mark.parametrize("name", sorted(MESHES))
def test_propagated_rings_equal_walked_rings(name):
    t = topology_from_faces(faces=MESHES[name])
    vertex_rings(t)  # seeds the propagation
    f1, _ = quad_split(t)
    f2, _ = quad_split(f1)
    off_p, ring_p = vertex_rings(f2)
    fresh = revalidated(f2)
    off_w, ring_w = vertex_rings(fresh)
    assert np.array_equal(off_p, off_w)
    for v in range(f2.n_vertices):
        rp, rw = ring_p[off_p[v] : off_p[v + 1]], ring_w[off_w[v] : off_w[v + 1]]
        if f2.vertex_is_boundary[v]:
            assert np.array_equal(rp, rw)
        else:
            assert _cyclic_equal(rp, rw)


@pytest.mark.parametrize("scheme", ["catmull-clark", "doo-sabin"])
def test_stencil_table_equals_levels_in_sequence(scheme):
    t = topology_from_faces(faces=MIXED)
    X = np.random.default_rng(0).normal(size=(t.n_vertices, 3))
    steps = refine_levels(t, scheme, 3)
    table = stencil_table(t, scheme, 3)
    assert table is stencil_table(t, scheme, 3)  # cached
    assert np.abs(table @ X - subdivide_points(steps, X)).max() < 1e-13
    assert np.abs(np.asarray(table.sum(axis=1)).ravel() - 1).max() < 1e-12


def test_refine_unpacks_as_topology_and_matrix():
    from cgdsl.kernel.subdivision.refine import refine

    t = topology_from_faces(faces=MIXED)
    fine, S = refine(t, "catmull-clark")
    assert S.shape == (fine.n_vertices, t.n_vertices)


@pytest.mark.parametrize("name", sorted(MESHES))
def test_dual_split_topology_equals_validated_topology(name):
    t = topology_from_faces(faces=MESHES[name])
    for _ in range(2):
        t, _maps = dual_split(t)
        assert_same_topology(t, revalidated(t))


@pytest.mark.parametrize("name", sorted(MESHES))
def test_topology_unchecked_equals_topology_from_faces(name):
    ref = topology_from_faces(faces=MESHES[name])
    fast = topology_unchecked(ref.face_offsets, ref.face_vertices, ref.n_vertices)
    assert_same_topology(fast, ref)
