"""The fast Doo-Sabin path (cgdsl.kernel.subdivision.dual_split, ...subdivision.doo_sabin).

dual_split writes its fine topology combinatorially (no sort of the fine edges) and the
Doo-Sabin matrix straight into CSR arrays. Both are checked here against independent
constructions: ``topology_from_faces`` of the same face arrays (which sorts and
validates), the walked vertex rings of that validated mesh, and a dense S assembled
face by face from the printed weights (18.6.18) and the documented boundary rule.
"""

from __future__ import annotations

import numpy as np
import pytest
from subd_meshes import MESHES, assert_same_topology, grid_faces, revalidated, torus_faces

from cgdsl.errors import BudgetError, TopologyError
from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_step, doo_sabin_weights
from cgdsl.kernel.subdivision.dual_split import dual_split
from cgdsl.kernel.subdivision.quad_split import vertex_rings
from cgdsl.kernel.subdivision.refine import Tags, refine
from cgdsl.kernel.subdivision.topology import topology_from_faces

# a pentagonal prism: two pentagons and five quads, closed, all vertices of valence 3
PRISM = [[0, 4, 3, 2, 1], [5, 6, 7, 8, 9]] + [
    [i, (i + 1) % 5, 5 + (i + 1) % 5, 5 + i] for i in range(5)
]
# an open fan: boundary vertex 0 with four faces (a boundary V-face with a closing edge),
# a triangle, a quad, a hexagon; boundary vertices with one and two faces
FAN = [[0, 1, 2], [0, 2, 3, 4], [0, 4, 5], [0, 5, 6, 7, 8, 9]]
# the cube with one edge split by vertex 8: an interior vertex with only two faces
SPLIT_CUBE = [
    [0, 3, 2, 1],
    [4, 5, 6, 7],
    [0, 1, 8, 5, 4],
    [1, 2, 6, 5, 8],
    [2, 3, 7, 6],
    [3, 0, 4, 7],
]
# a grid with a hole (face 5 removed: boundary vertices with three faces) and a hexagon
# hung on its outer boundary edge 0 -- 1
ANNULUS = [f for k, f in enumerate(grid_faces(4, 4)) if k != 5] + [[1, 0, 25, 26, 27, 28]]

CASES = dict(MESHES)
CASES.update(
    prism=PRISM,
    fan=FAN,
    split_cube=SPLIT_CUBE,
    annulus=ANNULUS,
    torus53=torus_faces(5, 3),
    hex_prism=[[0, 5, 4, 3, 2, 1], [6, 7, 8, 9, 10, 11]]
    + [[i, (i + 1) % 6, 6 + (i + 1) % 6, 6 + i] for i in range(6)],  # closed, n > 5
    heptagon=[[0, 1, 2, 3, 4, 5, 6]],  # no interior edge, no V-face
    two_triangles=[[0, 1, 2], [2, 1, 3]],
)


def test_split_cube_is_a_valid_cage_with_a_two_face_vertex():
    t = topology_from_faces(faces=SPLIT_CUBE)
    assert t.is_closed and t.vertex_face_count[8] == 2
    assert t.euler_characteristic() == 2


@pytest.mark.parametrize("name", sorted(CASES))
def test_fine_topology_equals_topology_from_faces(name):
    t = topology_from_faces(faces=CASES[name])
    for _level in range(3):
        fine, _maps = dual_split(t)
        # counts and closedness are known before any array is built: read them first
        counts = (fine.n_faces, fine.n_edges, fine.n_corners, fine.is_closed)
        ref = revalidated(fine)
        assert counts == (ref.n_faces, ref.n_edges, ref.n_corners, ref.is_closed)
        assert_same_topology(fine, ref)
        assert fine.euler_characteristic() == t.euler_characteristic()
        t = fine


@pytest.mark.parametrize("name", sorted(CASES))
def test_fine_topology_fields_in_any_read_order(name):
    t = topology_from_faces(faces=CASES[name])
    ref = revalidated(dual_split(t)[0])
    for first in ("edges", "corner_twin", "face_vertices", "corner_edge"):
        fine, _maps = dual_split(t)
        getattr(fine, first)
        assert_same_topology(fine, ref)
    # corner edges asked for last, after the shared per-vertex slots were released
    fine, _maps = dual_split(t)
    fine.edges, fine.corner_twin, vertex_rings(fine)
    assert np.array_equal(fine.corner_edge, ref.corner_edge)


@pytest.mark.parametrize("name", sorted(CASES))
def test_derived_rings_equal_walked_rings(name):
    t = topology_from_faces(faces=CASES[name])
    for _level in range(2):
        fine, _maps = dual_split(t)
        off_d, ring_d = vertex_rings(fine)
        ref = revalidated(fine)
        off_w, ring_w = vertex_rings(ref)
        assert np.array_equal(off_d, off_w)
        for v in range(ref.n_vertices):
            rd, rw = ring_d[off_d[v] : off_d[v + 1]], ring_w[off_w[v] : off_w[v + 1]]
            if ref.vertex_is_boundary[v]:
                assert np.array_equal(rd, rw), v  # boundary rings start at the boundary
            else:
                assert sorted(rd) == sorted(rw)
                k = int(np.flatnonzero(rw == rd[0])[0])
                assert np.array_equal(np.roll(rw, -k), rd), v  # same rotation
        t = fine


@pytest.mark.parametrize("name", sorted(CASES))
def test_maps_describe_the_fine_faces(name):
    t = topology_from_faces(faces=CASES[name])
    fine, maps = dual_split(t)
    F, H = t.n_faces, t.n_corners
    interior = np.flatnonzero(~t.edge_is_boundary)
    vsel = np.flatnonzero(t.vertex_face_count >= 3)
    assert np.array_equal(maps.edge_face_edge, interior)
    assert np.array_equal(maps.vertex_face_vertex, vsel)
    assert (maps.n_face_faces, maps.n_edge_faces, maps.n_vertex_faces) == (
        F,
        len(interior),
        len(vsel),
    )
    assert np.array_equal(maps.corner_vertex, t.face_vertices)
    assert np.array_equal(maps.corner_face, t.corner_face)
    kind, parent = maps.fine_face_kind, maps.fine_face_parent
    assert len(kind) == fine.n_faces == len(parent)
    faces = fine.faces()
    for f, (k, p) in enumerate(zip(kind.tolist(), parent.tolist(), strict=True)):
        cv = maps.corner_vertex[faces[f]]
        if k == 0:  # F-face: the corners of coarse face p, in order
            assert faces[f] == list(range(t.face_offsets[p], t.face_offsets[p + 1]))
        elif k == 1:  # E-face: two corners at each end of coarse edge p
            assert sorted(cv.tolist()) == sorted(t.edges[p].tolist() * 2)
        else:  # V-face: one corner in every face around coarse vertex p
            assert (cv == p).all() and len(cv) == t.vertex_face_count[p]
    assert H == fine.n_vertices


def dense_doo_sabin(t) -> np.ndarray:
    """S face by face from the printed weights and the documented boundary rule."""
    S = np.zeros((t.n_corners, t.n_vertices))
    fv = t.face_vertices
    for f, face in enumerate(t.faces()):
        n = len(face)
        w = doo_sabin_weights(n)
        for i in range(n):
            h = t.face_offsets[f] + i
            out_b = t.corner_twin[h] < 0
            in_b = t.corner_twin[t.corner_prev[h]] < 0
            if out_b and in_b:
                S[h, fv[h]] = 1.0
            elif out_b:
                S[h, fv[h]] += 0.75
                S[h, fv[t.corner_next[h]]] += 0.25
            elif in_b:
                S[h, fv[h]] += 0.75
                S[h, fv[t.corner_prev[h]]] += 0.25
            else:
                for j in range(n):
                    S[h, face[j]] += w[i, j]
    return S


@pytest.mark.parametrize("name", sorted(CASES))
def test_matrix_equals_dense_face_by_face_assembly(name):
    t = topology_from_faces(faces=CASES[name])
    for _level in range(2):
        step = doo_sabin_step(t, Tags(), {})
        S = step.matrix
        assert S.has_canonical_format
        # canonical claims are true: columns strictly increasing inside every row
        for r in range(S.shape[0]):
            cols = S.indices[S.indptr[r] : S.indptr[r + 1]]
            assert (np.diff(cols) > 0).all()
        assert np.abs(S.toarray() - dense_doo_sabin(t)).max() < 1e-15
        t = step.topology


def _directed_edges(face: list[int]) -> list[tuple[int, int]]:
    return [(face[i], face[(i + 1) % len(face)]) for i in range(len(face))]


@pytest.mark.parametrize("flip", [0, 3, 7, 14])
def test_orientation_error_names_the_smallest_doubled_directed_edge(flip):
    # topology_from_faces finds orientation errors from its one sort of undirected keys;
    # the message must still name two faces that really run the same directed edge, the
    # smallest such edge (u * V + v), counted here with a plain dictionary.
    faces = torus_faces(5, 3)
    faces[flip] = faces[flip][::-1]
    n = 15
    runs: dict[tuple[int, int], list[int]] = {}
    for f, face in enumerate(faces):
        for e in _directed_edges(face):
            runs.setdefault(e, []).append(f)
    doubled = sorted((u * n + v, u, v, fs) for (u, v), fs in runs.items() if len(fs) == 2)
    _, u, v, fs = doubled[0]
    with pytest.raises(TopologyError) as err:
        topology_from_faces(faces=faces)
    assert str(err.value) == (
        f"inconsistent orientation: faces {fs[0]} and {fs[1]} both run edge {u} -> {v} "
        "in the same direction"
    )


def test_orientation_error_prefers_directed_order_over_undirected_order():
    # edge 3 -> 2 has the smaller undirected key (2, 3), edge 2 -> 5 the smaller directed
    # key: the directed one is reported
    faces = [[3, 2, 0], [3, 2, 1], [2, 5, 6], [2, 5, 7]]
    with pytest.raises(TopologyError, match=r"faces 2 and 3 both run edge 2 -> 5"):
        topology_from_faces(faces=faces)


def test_huge_face_is_refused_before_its_matrix_is_allocated():
    # one 12 000-gon: only 12 000 fine vertices, but n**2 = 1.44e8 matrix entries
    n = 12_000
    t = topology_from_faces(faces=[list(range(n))])
    with pytest.raises(BudgetError, match=r"face 0 has 12,000 corners"):
        refine(t, "doo-sabin")
    # a 5 000-gon (2.5e7 entries) is within budget and its rows still sum to 1
    t = topology_from_faces(faces=[list(range(5_000))])
    _fine, S = refine(t, "doo-sabin")
    assert np.abs(np.asarray(S.sum(axis=1)).ravel() - 1).max() < 1e-12
