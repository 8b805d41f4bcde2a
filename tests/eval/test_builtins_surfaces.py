"""Language builtins of the subdivision area (cgdsl/eval/builtins/surfaces.py) and the
scheme registry (cgdsl/eval/surfaces.py)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cgdsl.errors import BudgetError, CgdslError, GeometryError, ParameterError
from cgdsl.eval import surfaces
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.model import ControlMesh, Surface


def run(text: str) -> dict:
    return evaluate_source(text, "t.cg").names


def signed_volume(P: np.ndarray, faces_offsets: np.ndarray, fv: np.ndarray) -> float:
    vol = 0.0
    for f in range(len(faces_offsets) - 1):
        idx = fv[faces_offsets[f] : faces_offsets[f + 1]]
        for k in range(1, len(idx) - 1):
            a, b, c = P[idx[0]], P[idx[k]], P[idx[k + 1]]
            vol += np.dot(a, np.cross(b, c)) / 6
    return vol


@pytest.mark.parametrize("div", [(1, 1, 1), (4, 3, 2), (2, 5, 3)])
def test_box_cage_is_closed_outward_with_the_right_counts(div):
    a, b, c = div
    n = run(f"c = box_cage(size=[3, 2, 1], divisions=[{a}, {b}, {c}]);")
    cage = n["c"]
    assert isinstance(cage, ControlMesh)
    t = cage.topology
    assert t.is_closed and t.euler_characteristic() == 2
    assert t.n_faces == 2 * (a * b + b * c + a * c)
    assert (
        abs(signed_volume(np.asarray(cage.vertices), t.face_offsets, t.face_vertices) - 6) < 1e-12
    )


def test_catmull_clark_of_a_creased_box_and_the_members():
    n = run(
        """
        c = box_cage(size=[4, 4, 2], divisions=[2, 2, 1]);
        rim = select_edges(c, (p, q) -> p[2] < 0 && q[2] < 0 && (abs(p[0]) == 2 || abs(p[1]) == 2)
                                         && (abs(q[0]) == 2 || abs(q[1]) == 2));
        s = catmull_clark(c.crease(rim), levels=2);
        nf = s.mesh.n_faces;
        lv = s.levels;
        """
    )
    s = n["s"]
    assert isinstance(s, Surface) and s.scheme == "catmull-clark"
    assert len(n["rim"]) == 8  # the bottom rim of a 2 x 2 x 1 box
    assert n["nf"] == 16 * 16 and n["lv"] == 2
    # the infinitely sharp rim stays in the plane z = -1 (a planar crease polygon)
    mesh = s.mesh
    rim_v = np.unique(np.asarray(mesh.crease_edges))
    assert np.abs(np.asarray(mesh.vertices)[rim_v, 2] + 1).max() < 1e-12


def test_limit_and_tol_options():
    n = run(
        """
        c = box_cage(size=[2, 2, 2]);
        a = catmull_clark(c, levels=2, limit=true);
        b = catmull_clark(c, levels=1, tol=0.001);
        """
    )
    assert n["a"].limit
    assert n["b"].levels >= 2 and n["b"].options["deviation"] <= 0.001


def fine_vertex_normals(cage: ControlMesh, levels: int, extra: int, weights=None):
    """Normals of the surface refined ``extra`` more levels, at the descendants of the
    level-``levels`` vertices: the sum of the (projected) face normals around each
    descendant (symmetric one-rings: the error falls ~4-fold per level)."""
    from cgdsl.kernel.subdivision.refine import refine_levels

    t = cage.topology
    steps = refine_levels(t, "catmull-clark", levels + extra)
    X = np.asarray(cage.vertices, dtype=float)
    if weights is not None:
        X = np.hstack([X * weights[:, None], weights[:, None]])
    ids = np.arange(t.n_vertices)
    for k, st in enumerate(steps):
        prev = t if k == 0 else steps[k - 1].topology
        X = st.matrix @ X
        ids = prev.n_faces + prev.n_edges + ids  # quad_split keeps vertex points last
        if k == levels - 1:
            ids = np.arange(st.topology.n_vertices)
    if weights is not None:
        X = X[:, :3] / X[:, 3:]
    fine = steps[-1].topology
    q = X[fine.face_vertices.reshape(-1, 4)]
    fn = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
    acc = np.zeros_like(X)
    np.add.at(acc, fine.face_vertices, np.repeat(fn, 4, axis=0))
    n = acc[ids]
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("rational", [False, True])
def test_limit_normals_member_matches_the_refined_surface(rational):
    """``s.limit_normals`` (catmull_clark with limit = true): one unit normal per vertex,
    equal to the normal of the surface refined 6 more levels (valence-3 and regular
    vertices of a bumpy box cage; weights for the rational case)."""
    n = run(
        """
        c = map_vertices(box_cage(size=[2, 1.5, 1], divisions=[2, 2, 1]),
                         (p) -> [p[0], p[1] + 0.2 * sin(90 * p[0]), p[2] * (1 + 0.3 * p[0])]);
        s = catmull_clark(c, levels=2, limit=true);
        k = len(s.limit_normals);
        """
    )
    s = n["s"]
    cage = s.cage
    weights = None
    if rational:
        import dataclasses

        weights = np.random.default_rng(5).uniform(0.5, 2.0, cage.topology.n_vertices)
        cage = dataclasses.replace(cage, weights=weights)
        s = surfaces.subdivide(cage, "catmull-clark", 2, limit=True)
    N = np.asarray(s.normals)
    assert n["k"] == len(np.asarray(n["s"].mesh.vertices)) == len(N)
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0, atol=1e-12)
    errs = [np.linalg.norm(fine_vertex_normals(cage, 2, e, weights) - N, axis=1).max()
            for e in (4, 6)]
    assert errs[1] < 1e-4 and errs[1] < 0.3 * errs[0], errs
    # outward on this closed, counter-clockwise cage: the normal points away from the
    # centre of the box for the vertices far from it
    X = np.asarray(s.mesh.vertices)
    assert (np.einsum("ij,ij->i", N, X - X.mean(axis=0)) > 0).mean() > 0.95


def test_limit_normals_are_refused_without_limit():
    with pytest.raises(CgdslError, match="limit = true"):
        run("s = catmull_clark(box_cage(size=[1, 1, 1]), levels=1); n = s.limit_normals;")
    with pytest.raises(CgdslError, match="limit = true"):
        run("s = doo_sabin(box_cage(size=[1, 1, 1]), levels=1); n = s.limit_normals;")


def test_doo_sabin_and_subdivide_by_name():
    n = run(
        """
        c = box_cage(size=[2, 2, 2]);
        d = doo_sabin(c, levels=2);
        e = subdivide(c, "doo-sabin", levels=2);
        """
    )
    assert n["d"].mesh.topology.n_faces == n["e"].mesh.topology.n_faces
    assert n["d"].mesh.topology.is_closed


def test_grid_cage_and_cage():
    n = run(
        """
        g = grid_cage([[[0,0,0],[1,0,0],[2,0,0]], [[0,1,0],[1,1,1],[2,1,0]]]);
        t = cage([[0,0,0],[1,0,0],[0,1,0],[0,0,1]], [[0,2,1],[0,1,3],[1,2,3],[2,0,3]]);
        s = catmull_clark(t, levels=1);
        b = boundary_edges(g);
        """
    )
    assert n["g"].topology.n_faces == 2 and len(n["b"]) == 6
    assert n["s"].mesh.topology.n_faces == 12


@pytest.mark.parametrize(
    "src, kind, text",
    [
        ("c = box_cage(); s = c.crease([[0, 7]]);", CgdslError, "no edge between vertices 0 and 7"),
        ("c = box_cage(); s = c.corner([99]);", CgdslError, "no such vertex"),
        ("c = box_cage(); s = crease(c, [[0, 1]], -1);", CgdslError, "must be >= 0"),
        ('c = box_cage(); s = subdivide(c, "dooo-sabin");', CgdslError, "did you mean"),
        ("c = box_cage(); s = catmull_clark(c, levels=40);", BudgetError, "budget"),
        ('c = box_cage(); s = catmull_clark(c, boundary="none");', CgdslError, "boundary"),
        ("c = box_cage(size=[1, -1, 1]);", CgdslError, "positive"),
        ("c = box_cage(divisions=[1, 0.5, 1]);", CgdslError, "whole numbers"),
        ("c = box_cage(); d = doo_sabin(c.crease([[0, 1]]));", CgdslError, "no crease"),
    ],
)
def test_errors_are_clear_and_located(src, kind, text):
    with pytest.raises(kind) as info:
        evaluate_source(src, "t.cg")
    err = info.value
    assert text in (err.message + (err.hint or ""))
    assert err.span is not None and err.span.line == 1


def test_registry_nan_vertices_and_unknown_options():
    cage = run("c = box_cage();")["c"]
    bad = ControlMesh(vertices=np.full((8, 3), np.nan), topology=cage.topology)
    with pytest.raises(GeometryError, match="not finite"):
        surfaces.subdivide(bad, "catmull-clark", 1)
    with pytest.raises(ParameterError, match="unknown option"):
        surfaces.subdivide(cage, "doo-sabin", 1, mu=0.2)
    # the CLI passes boundary="edge-only" to every scheme: dropped where meaningless
    assert surfaces.subdivide(cage, "doo-sabin", 1, boundary="edge-only").levels == 1
    with pytest.raises(ParameterError, match="levels"):
        surfaces.subdivide(cage, "catmull-clark", -1)
    assert {"catmull-clark", "doo-sabin"} <= set(surfaces.SCHEMES)


def test_rational_weights_refine_homogeneously():
    cage = run("c = box_cage();")["c"]
    w = np.linspace(1, 2, 8)
    rc = ControlMesh(vertices=cage.vertices, topology=cage.topology, weights=w)
    s = surfaces.subdivide(rc, "catmull-clark", 1)
    plain = surfaces.subdivide(cage, "catmull-clark", 1)
    assert not np.allclose(s.mesh.vertices, plain.mesh.vertices)
    # equal weights give the polynomial result
    eq = ControlMesh(vertices=cage.vertices, topology=cage.topology, weights=np.full(8, 3.0))
    assert np.allclose(
        surfaces.subdivide(eq, "catmull-clark", 2).mesh.vertices,
        surfaces.subdivide(cage, "catmull-clark", 2).mesh.vertices,
        atol=1e-14,
    )


def test_map_vertices_and_cage_validation():
    n = run("c = map_vertices(box_cage(), (p) -> [2 * p[0], p[1], p[2] + 1]);")
    v = np.asarray(n["c"].vertices)
    assert np.isclose(v[:, 0].max(), 1.0) and np.isclose(v[:, 2].min(), 0.5)
    with pytest.raises(CgdslError, match="3D point"):
        run("c = map_vertices(box_cage(), (p) -> [p[0], p[1]]);")
    # a non-manifold edge (three faces on edge 0-1) is a topology error at the call
    with pytest.raises(CgdslError, match="non-manifold edge") as info:
        run("c = cage([[0,0,0],[1,0,0],[0,1,0],[0,0,1],[1,1,1]], [[0,1,2],[1,0,3],[0,1,4]]);")
    assert info.value.span is not None


def test_cli_subdivide_reads_opensubdiv_tags(tmp_path):
    from cgdsl.cli import main

    obj = tmp_path / "cube.obj"
    obj.write_text(
        "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
        "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
        "t crease 2/1/0 0 1 10\n"
    )
    out = tmp_path / "out.obj"
    assert (
        main(["subdivide", str(obj), "--scheme", "catmull-clark", "--levels", "2", "-o", str(out)])
        == 0
    )
    verts = np.array(
        [
            [float(x) for x in line.split()[1:4]]
            for line in out.read_text().splitlines()
            if line.startswith("v ")
        ]
    )
    from cgdsl.geometry.mesh_io import read_mesh

    cage = read_mesh(obj)
    assert len(cage.crease_edges) == 1
    tagged = surfaces.subdivide(cage, "catmull-clark", 2).mesh.vertices
    plain = surfaces.subdivide(
        ControlMesh(vertices=cage.vertices, topology=cage.topology), "catmull-clark", 2
    ).mesh.vertices
    assert np.abs(verts - tagged).max() < 1e-9  # the file holds the tagged result
    assert np.abs(verts - plain).max() > 1e-3
    assert (
        main(
            [
                "subdivide",
                str(obj),
                "--scheme",
                "doo-sabin",
                "--levels",
                "1",
                "-o",
                str(tmp_path / "d.obj"),
            ]
        )
        != 0
    )  # creases are refused by Doo-Sabin


# ------------------------------------------------------------ tol for the dual schemes

BUMPY = """
c = map_vertices(box_cage(size=[2, 1.5, 1], divisions=[2, 2, 1]),
                 (p) -> [p[0], p[1] + 0.2 * sin(90 * p[0]), p[2] * (1 + 0.3 * p[0])]);
g = grid_cage([for (i = [0 : 4]) [for (j = [0 : 3]) [i, j, 0.4 * sin(70 * i * j)]]]);
"""


def _finer(cage, scheme, levels, weights=None, **kw):
    """The cage refined ``levels`` times, straight from the kernel (projected)."""
    from cgdsl.kernel.subdivision.affine_frame import affine_frame
    from cgdsl.kernel.subdivision.refine import Tags, refine_levels, subdivide_points

    X = np.asarray(cage.vertices, dtype=float)
    if weights is not None:
        X = np.hstack([X * weights[:, None], weights[:, None]])
    if scheme == "doo-sabin":
        Y = subdivide_points(refine_levels(cage.topology, "doo-sabin", levels, Tags()), X)
    else:
        Y = affine_frame(cage.topology, X, levels=levels, check=False, **kw)[1]
    return Y if weights is None else Y[:, :3] / Y[:, 3:]


@pytest.mark.parametrize(
    "name,scheme,kw",
    [
        ("c", "doo-sabin", {}),
        ("g", "doo-sabin", {}),  # open: boundary faces have no known limit point
        ("c", "affine-frame", {"mu": 0.2}),
        ("g", "affine-frame", {"mu": 0.25}),
        ("c", "affine-frame", {"mu": 0.24, "lam": 0.15}),
        ("c", "doo-sabin-rational", {}),
    ],
)
def test_dual_tol_bounds_the_distance_to_a_much_finer_level(name, scheme, kw):
    """tol for Doo-Sabin and affine-frame cutting: every output vertex is within tol of
    the points of the same surface refined 3 more levels; one level less would not have
    met the bound (the depth is the least one)."""
    import dataclasses

    from cgdsl.kernel.subdivision.affine_frame import face_limit_points
    from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_limit_points
    from cgdsl.kernel.subdivision.limit_bounds import vertex_limit_bound

    cage = run(BUMPY)[name]
    weights = None
    if scheme == "doo-sabin-rational":
        scheme = "doo-sabin"
        weights = np.random.default_rng(2).uniform(0.5, 2.0, cage.topology.n_vertices)
        cage = dataclasses.replace(cage, weights=weights)
    tol = 0.15 if name == "g" else 0.05
    s = surfaces.subdivide(cage, scheme, 1, tol=tol, **kw)
    assert s.levels <= 6
    assert s.options["tol"] == tol and s.options["deviation"] <= tol
    out = np.asarray(s.mesh.vertices)
    fine = _finer(cage, scheme, s.levels + 3, weights, **kw)
    dist = cKDTree(fine).query(out)[0]
    assert dist.max() <= tol
    assert s.mesh.topology.n_vertices == len(_finer(cage, scheme, s.levels, weights, **kw))
    # the level before: the same bound (recomputed here from the kernel's face limits)
    # was above tol
    prev = surfaces.subdivide(cage, scheme, s.levels - 1, **kw)
    t, X = prev.mesh.topology, np.asarray(prev.mesh.vertices)
    if weights is None:
        if scheme == "doo-sabin":
            ids, lim = doo_sabin_limit_points(t, X)
        else:
            L = face_limit_points(t, X, kw["mu"], kw.get("lam"))
            ids = np.flatnonzero(np.isfinite(L).all(axis=1))
            lim = L[ids]
        assert vertex_limit_bound(t, X, ids, lim).max() > tol


def test_affine_frame_tol_with_per_corner_ratios_is_the_kernels_refinement():
    """Per-corner ratios are carried to the fine corners as the kernel does: the tol
    output equals affine_frame at the same depth."""
    from cgdsl.kernel.subdivision.affine_frame import affine_frame

    cage = run(BUMPY)["c"]
    mu = np.random.default_rng(4).uniform(0.15, 0.3, cage.topology.n_corners)
    s = run(BUMPY + f"s = affine_frame(c, mu = {mu.tolist()}, levels = 1, tol = 0.03);")["s"]
    ref = affine_frame(cage.topology, np.asarray(cage.vertices), mu=mu, levels=s.levels,
                       check=False)[1]
    np.testing.assert_allclose(np.asarray(s.mesh.vertices), ref, atol=1e-12)
    assert s.levels >= 3 and s.options["deviation"] <= 0.03
    fine = affine_frame(cage.topology, np.asarray(cage.vertices), mu=mu,
                        levels=s.levels + 3, check=False)[1]
    assert cKDTree(fine).query(ref)[0].max() <= 0.03


def test_dual_tol_errors_and_budget():
    with pytest.raises(CgdslError, match="tol must be"):
        run("s = doo_sabin(box_cage(size=[1, 1, 1]), tol = -1);")
    # nu_catmull_clark takes tol (tests/eval/test_limit_meshes.py); nu_doo_sabin refuses
    with pytest.raises(CgdslError, match="not available for non-uniform Doo-Sabin"):
        run("s = nu_doo_sabin(box_cage(size=[1, 1, 1]), tol = 0.1);")
    # an annulus of quads: every face touches the boundary, no vertex has a single face
    # and unequal ratios cut the boundary edges asymmetrically: no limit point is known
    ring = ("s = affine_frame(cage([for (r = [1, 2]) for (i = [0 : 7]) "
            "[r * cos(45 * i), r * sin(45 * i), 0]], "
            "[for (i = [0 : 7]) [i, (i + 1) % 8, 8 + (i + 1) % 8, 8 + i]]), mu = 0.3, "
            "lam = 0.15, tol = 0.1);")
    with pytest.raises(CgdslError, match="known limit points"):
        run(ring)
    # unreachable: it stops early and says how far it got
    res = evaluate_source("s = doo_sabin(box_cage(size=[1, 1, 1]), levels = 1, tol = 1e-5);",
                          "t.cg")
    s = res.names["s"]
    [w] = res.warnings
    assert re.search(rf"not reached after {s.levels} levels \(bound on the distance to the "
                     rf"limit {s.options['deviation']:.3g}\)", w.message)
    assert s.options["deviation"] > 1e-5 and s.levels <= 10


def test_solids_become_cages_with_their_quads_back():
    """cage(solid): a primitive's or polyhedron's triangles as a control mesh, coplanar
    convex pairs merged back into quads; Catmull-Clark of cage(cube(2)) is Catmull-Clark
    of the hand-written 6-quad cube."""
    ns = run(
        """
        c = cage(cube(2));
        hand = cage([[0,0,0],[2,0,0],[2,2,0],[0,2,0],[0,0,2],[2,0,2],[2,2,2],[0,2,2]],
                    [[0,3,2,1],[4,5,6,7],[0,1,5,4],[1,2,6,5],[2,3,7,6],[3,0,4,7]]);
        a = catmull_clark(c, levels = 2);
        b = catmull_clark(hand, levels = 2);
        pyr = cage(polyhedron([[0,0,0],[2,0,0],[2,2,0],[0,2,0],[1,1,1.5]],
                              [[0,3,2,1],[0,1,4],[1,2,4],[2,3,4],[3,0,4]]));
        """
    )
    c = ns["c"]
    assert c.topology.n_faces == 6 and (c.topology.face_sizes == 4).all()
    assert c.topology.euler_characteristic() == 2
    pa = np.asarray(ns["a"].mesh.vertices)
    pb = np.asarray(ns["b"].mesh.vertices)
    assert len(pa) == len(pb) == 98
    assert cKDTree(pb).query(pa)[0].max() < 1e-12
    # the pyramid's planar square base comes back as one quad, its sides stay triangles
    assert sorted(ns["pyr"].topology.face_sizes.tolist()) == [3, 3, 3, 3, 4]


def test_cage_of_a_solid_takes_no_faces():
    with pytest.raises(CgdslError, match="faces"):
        run("c = cage(cube(2), [[0, 1, 2]]);")
    with pytest.raises(CgdslError, match="faces"):
        run("c = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0]]);")
