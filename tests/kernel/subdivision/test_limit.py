"""Catmull-Clark limits (cgdsl.kernel.subdivision.limit) against refinement and geometry."""

from __future__ import annotations

import numpy as np
import pytest
from subd_meshes import CUBE
from test_catmull_clark import local_matrix, star_mesh

from cgdsl.kernel.subdivision.limit import limit_frames
from cgdsl.kernel.subdivision.quad_split import vertex_rings
from cgdsl.kernel.subdivision.refine import refine, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7])
def test_limit_position_equals_many_levels_of_refinement(n):
    """(18.6.12) against 60 applications of the local matrix (well past 12 levels)."""
    t, X = star_mesh(n)
    off, ring = vertex_rings(t)
    C = ring[off[0] : off[1]]
    fv, nxt = t.face_vertices, t.corner_next
    local = np.concatenate([[0], fv[nxt[C]], fv[nxt[nxt[C]]]])
    V = X[local]
    M = np.linalg.matrix_power(local_matrix(n), 60)
    frames = limit_frames(t, X)
    assert np.abs(M @ V - frames.positions[0]).max() < 1e-12


@pytest.mark.parametrize("n", [3, 5, 6, 7])
def test_normal_is_spanned_by_the_subdominant_left_eigenvectors(n):
    """c2 x c3 of (18.6.13)-(18.6.15) against numpy's eigen-decomposition (Theorem 18.6.1)."""
    t, X = star_mesh(n)
    frames = limit_frames(t, X)
    off, ring = vertex_rings(t)
    C = ring[off[0] : off[1]]
    fv, nxt = t.face_vertices, t.corner_next
    V = X[np.concatenate([[0], fv[nxt[C]], fv[nxt[nxt[C]]]])]
    w, vl = np.linalg.eig(local_matrix(n).T)  # left eigenvectors of S
    order = np.argsort(-np.abs(w))
    L = np.real_if_close(vl[:, order[1:3]].T)  # the subdominant pair
    c = (L @ V).real
    nrm = np.cross(c[0], c[1])
    nrm /= np.linalg.norm(nrm)
    assert 1 - abs(nrm @ frames.normals[0]) < 1e-12
    # and the limit point is the dominant left eigenvector (normalized) applied to V
    l1 = vl[:, order[0]].real
    assert np.abs(l1 @ V / l1.sum() - frames.positions[0]).max() < 1e-12


def test_cube_normals_point_outward_and_are_symmetric():
    X = (
        np.array(
            [
                [0, 0, 0],
                [1, 0, 0],
                [1, 1, 0],
                [0, 1, 0],
                [0, 0, 1],
                [1, 0, 1],
                [1, 1, 1],
                [0, 1, 1],
            ],
            float,
        )
        - 0.5
    )
    t = topology_from_faces(faces=CUBE)
    steps = refine_levels(t, "catmull-clark", 2)
    P = subdivide_points(steps, X)
    fr = limit_frames(steps[-1].topology, P)
    radial = fr.positions / np.linalg.norm(fr.positions, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", fr.normals, radial) > 0.5).all()
    # at the 8 cube-corner vertices (valence 3) the normal is the diagonal direction
    corner_pts = [int(steps[1].maps.vertex_point[steps[0].maps.vertex_point[v]]) for v in range(8)]
    assert np.abs(fr.normals[corner_pts] - radial[corner_pts]).max() < 1e-12


def test_limit_of_a_level_matches_the_limit_of_the_next_level():
    t = topology_from_faces(faces=CUBE)
    X = np.random.default_rng(9).normal(size=(8, 3))
    r1 = refine(t, "catmull-clark")
    r2 = refine(r1.topology, "catmull-clark")
    P1 = r1.matrix @ X
    P2 = r2.matrix @ P1
    L1 = limit_frames(r1.topology, P1).positions
    L2 = limit_frames(r2.topology, P2).positions
    vp = r2.maps.vertex_point  # vertex points of level 1's vertices
    assert np.abs(L2[vp] - L1).max() < 1e-12


# ----------------------------------------------------------------- creases and corners
#
# Independent fact: the normal of the finely refined surface on one side of a crease (or
# in the sector of a corner): the area-weighted normals of the level-L faces at the vertex,
# side by side, for L up to 8; their error falls as 2^-L on a side of two faces, so one
# Richardson step (2 n_L - n_L-1) shows the limit to ~1e-6.


def _sharp_tags(t, pairs, corners=()):
    from cgdsl.kernel.subdivision.refine import Tags

    es = np.zeros(t.n_edges)
    if pairs:
        es[t.edge_index(np.array(pairs))] = np.inf
    vs = None
    if corners:
        vs = np.zeros(t.n_vertices)
        vs[list(corners)] = np.inf
    return Tags(edge_sharpness=es, vertex_sharpness=vs)


def _sides(t, X, v, sharp):
    """(unit normal, face count, mean face-centre offset) of each fan sector of v, the fan
    split at the sharp edges, in ring order from the first sharp edge."""
    off, ring = vertex_rings(t)
    C = ring[off[v] : off[v + 1]]
    fv, nxt = t.face_vertices, t.corner_next
    q = [X[fv[c]] for c in (C, nxt[C], nxt[nxt[C]], nxt[nxt[nxt[C]]])]
    fn = np.cross(q[2] - q[0], q[3] - q[1])  # quad normal: cross of the diagonals
    centre = (q[0] + q[1] + q[2] + q[3]) / 4 - X[v]
    sh = sharp[t.corner_edge[C]]  # ring edge i is the outgoing edge of corner i
    n, s0 = len(C), int(np.argmax(sh))
    sides, cur = [], []
    for k in range(n):
        i = (s0 + k) % n
        if sh[i] and cur:
            sides.append(cur)
            cur = []
        cur.append(i)
    sides.append(cur)
    out = []
    for idx in sides:
        m = fn[idx].sum(axis=0)
        out.append((m / np.linalg.norm(m), len(idx), centre[idx].mean(axis=0)))
    return out


def _fold_fan(n, rng):
    """n quads round vertex 0 (spokes 1..n, rims n+1..2n), folded along the x axis."""
    faces = [[0, 1 + i, n + 1 + i, 1 + (i + 1) % n] for i in range(n)]
    a = 2 * np.pi * np.arange(n) / n
    P = np.concatenate([[[0.0, 0, 0]], np.stack([np.cos(a), np.sin(a), 0 * a], 1),
                        np.stack([1.6 * np.cos(a + np.pi / n), 1.6 * np.sin(a + np.pi / n),
                                  0 * a], 1)])
    P[:, 2] = 0.8 * np.abs(P[:, 1])
    return faces, P + rng.normal(scale=0.05, size=P.shape)


def _crease_cases():
    rng = np.random.default_rng(20261219)
    g = [[j * 5 + i, j * 5 + i + 1, (j + 1) * 5 + i + 1, (j + 1) * 5 + i]
         for j in range(4) for i in range(4)]
    P = np.array([[i, j, 0.7 * abs(i - 2)] for j in range(5) for i in range(5)], float)
    cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                     [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    cases = {
        # a regular crease: the fold of a grid along i = 2, interior vertex (2, 2)
        "fold": (g, P + rng.normal(scale=0.08, size=P.shape),
                 [(j * 5 + 2, (j + 1) * 5 + 2) for j in range(4)], (), 12),
        # a valence-3 crease vertex: the cube with its top ring creased (1 | 2 faces)
        "cube-ring": (CUBE, cube + rng.normal(scale=0.05, size=cube.shape),
                      [(4, 5), (5, 6), (6, 7), (7, 4)], (), 4),
    }
    for n, cut in ((5, 2), (4, 1)):  # valence 5 (2 | 3 faces), valence 4 (1 | 3 faces)
        f, X = _fold_fan(n, rng)
        cases[f"fan{n}-{cut}"] = (f, X, [(0, 1), (0, 1 + cut)], (), 0)
    # corners: the cube corner of three sharp edges, and a grid corner (one face) made a
    # corner by edge-and-corner boundary interpolation
    cases["cube-corner"] = (CUBE, cube + rng.normal(scale=0.05, size=cube.shape),
                            [(6, 5), (6, 7), (6, 2)], (), 6)
    Pg = np.array([[i, j, 0.3 * np.sin(i + 2 * j)] for j in range(5) for i in range(5)], float)
    cases["grid-corner"] = (g, Pg + rng.normal(scale=0.05, size=Pg.shape), [], (24,), 24)
    return cases


CREASE_CASES = _crease_cases()


@pytest.mark.parametrize("name", sorted(CREASE_CASES))
def test_crease_and_corner_normals_are_the_one_sided_normals_of_the_refined_surface(name):
    """At a crease the kernel's normal is the one-sided normal of the side that follows
    the first sharp edge of the vertex's ring counter-clockwise; at a corner of sharp
    edges, that of the sector between its first two ring edges. Checked against the
    normal of the refined surface on each side, up to 6 more levels."""
    faces, X, creases, corners, v0 = CREASE_CASES[name]
    t = topology_from_faces(faces=faces)
    boundary = "edge-and-corner" if name == "grid-corner" else "edge-only"
    base, top = 2, 8
    steps = refine_levels(t, "catmull-clark", top, _sharp_tags(t, creases, corners),
                          boundary=boundary)
    pts, topos, ids = [X], [t], [v0]
    for st in steps:  # quad_split: the vertex point of v is fine vertex F + E + v
        ids.append(topos[-1].n_faces + topos[-1].n_edges + ids[-1])
        pts.append(st.matrix @ pts[-1])
        topos.append(st.topology)
    frames = limit_frames(topos[base], pts[base], steps[base - 1].tags, boundary)
    v = ids[base]
    nk = frames.normals[v]
    assert frames.rule[v] == (3 if "corner" in name else 2)

    def sharp_at(level):
        tb = topos[level]
        es = steps[level - 1].tags.edge_sharpness
        s = np.zeros(tb.n_edges, bool) if es is None else np.asarray(es) > 0
        return s | tb.edge_is_boundary

    # the kernel's side at the base level: from the first sharp ring edge on
    sides0 = _sides(topos[base], pts[base], v, sharp_at(base))
    _, span, direction = sides0[0]
    seq = []
    for lv in range(base, top + 1):
        sides = _sides(topos[lv], pts[lv], ids[lv], sharp_at(lv))
        assert len(sides) == len(sides0)
        # the same side, found geometrically: its faces lie in the same direction
        k = int(np.argmax([np.dot(d, direction) / np.linalg.norm(d) for _, _, d in sides]))
        assert k == int(np.argmax([np.dot(nrm, nk) for nrm, _, _ in sides]))
        seq.append(np.array([s[0] for s in sides]))
        others = [s[0] for i, s in enumerate(sides) if i != k]
        # every other side has another normal (the crease is a real one)
        assert all(np.linalg.norm(o - nk) > 0.3 for o in others)
        seq[-1] = seq[-1][k]
    seq = np.array(seq)
    err = np.linalg.norm(seq - nk, axis=1)
    assert np.all(np.diff(err) < 0)  # the refined surface's side normal approaches it
    if span == 2 or "corner" in name:
        rich = 2 * seq[1:] - seq[:-1]
        rich /= np.linalg.norm(rich, axis=1, keepdims=True)
        r_err = np.linalg.norm(rich - nk, axis=1)
        assert r_err[-1] < 1e-5 and r_err[-1] < 0.3 * r_err[-2]
    else:
        # a side of 1 or 3 faces: the standard crease rule makes the refined surface
        # approach its tangent plane slowly (error ratio ~0.8 per level, measured), so
        # only the approach is checked
        assert err[-1] < 0.06 and err[-1] < 0.9 * err[-3]
