"""Exact STEP of rational Catmull-Clark cages with extraordinary vertices.

Rational Catmull-Clark is Catmull-Clark on the homogeneous points (w x, w y, w z, w),
projected. The references here are computed independently of the fitter: the
homogeneous cage refined a few levels, pushed to the limit with the limit stencil in 4D
and projected; distances by OCCT point projection on the STEP file read back.
"""

from __future__ import annotations

import numpy as np
import pytest
from step_readback import distances, mesh_volume_area, read_faces, torus_cage, volume
from test_step_exact import measured_edge_normal_jumps

from cgdsl.geometry.step_exact import export_step
from cgdsl.kernel.patches.fitting import catmull_clark_limit_patches, limit_positions_cc
from cgdsl.kernel.subdivision.refine import refine_levels
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Surface

pytest.importorskip("OCP")

CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 10
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
CUBE_W = np.random.default_rng(7).uniform(0.5, 2.0, 8)
PYR_V = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 1.5]], float) * 10
PYR_F = [[0, 3, 2, 1], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
PYR_W = np.random.default_rng(5).uniform(0.5, 2.0, 5)


def rational_surface(P, faces, w):
    cage = ControlMesh(
        vertices=np.asarray(P, float),
        topology=topology_from_faces(faces=faces),
        weights=None if w is None else np.asarray(w, float),
    )
    return Surface(cage=cage, scheme="catmull-clark", levels=0, options={}, mesh=cage)


def rational_limit(P, faces, w, levels):
    """Limit points of the rational cage at the vertices of a ``levels`` refinement:
    refine (w P, w), apply the limit stencil to the 4D points, project."""
    steps = refine_levels(topology_from_faces(faces=faces), "catmull-clark", levels)
    H = np.concatenate([np.asarray(P, float) * w[:, None], w[:, None]], axis=1)
    for s in steps:
        H = s.matrix @ H
    L = limit_positions_cc(steps[-1].topology, H)
    assert (L[:, 3] > 0).all()
    return L[:, :3] / L[:, 3:4], steps[-1].topology.faces()


def rational_faces(surfaces) -> int:
    return sum(bool(s.IsURational() or s.IsVRational()) for s in surfaces)


def flip_edge(faces, f0, f1):
    """Rotate the edge shared by quads f0 = [a, b, c, d] and f1 = [b, a, e, f] inside
    their hexagon: a and b become valence 3, c and e valence 5."""
    F = [list(f) for f in faces]
    q = F[f0]
    for r in range(4):
        a, b, c, d = q[r:] + q[:r]
        g = F[f1]
        if a in g and b in g and (g.index(a) - g.index(b)) % 4 == 1:
            k = g.index(a)
            e, f = g[(k + 1) % 4], g[(k + 2) % 4]
            F[f0], F[f1] = [c, d, a, e], [e, f, b, c]
            return F
    raise AssertionError("faces do not share an edge")


@pytest.mark.parametrize(
    "name,P,faces,w,n_fitted,n_edges",
    [("cube", CUBE_V, CUBE_F, CUBE_W, 6, 12), ("pyramid", PYR_V, PYR_F, PYR_W, 16, 32)],
)
def test_rational_cage_is_a_closed_solid_on_the_independent_limit(
    tmp_path, name, P, faces, w, n_fitted, n_edges
):
    # Measured: cube deviation 0.0131 (tol 0.0346), independent points within 1.1e-4,
    # normal jump 0.039 deg (reported 0.33); pyramid 0.0098 (tol 0.032), 3.0e-4.
    path = tmp_path / f"{name}.step"
    rep = export_step(rational_surface(P, faces, w), path, {})
    tol = rep["tol"]
    assert rep["closed"] and rep["valid"]
    assert rep["faces_exact"] == 0 and rep["faces_fitted"] == n_fitted
    assert 0 < rep["max_deviation"] <= tol
    shape, solids, surfaces, kinds = read_faces(path)
    assert solids == 1 and all(kinds) and rational_faces(surfaces) == n_fitted
    X, _ = rational_limit(P, faces, w, 3)
    d = distances(surfaces, X)
    assert d.max() <= tol, (d.max(), tol)
    # The weights matter: the polynomial cage's limit is far from these faces.
    X1, _ = rational_limit(P, faces, np.ones(len(P)), 3)
    assert distances(surfaces, X1).max() > 10 * tol
    # Volume against the polyhedron of the limit points of a fine refinement.
    Xf, finef = rational_limit(P, faces, w, 5)
    vol, area = mesh_volume_area(Xf, finef)
    assert abs(volume(shape) - vol) <= tol * area
    # The normal gap is measured in 3D: it bounds OCCT's jump across the face edges.
    jump, edges = measured_edge_normal_jumps(shape)
    assert edges == n_edges and 0 < jump <= rep["max_normal_gap_deg"] + 1e-6


def test_unit_weights_give_the_polynomial_fit():
    t = topology_from_faces(faces=CUBE_F)
    poly = catmull_clark_limit_patches(t, CUBE_V)
    rat = catmull_clark_limit_patches(t, CUBE_V, weights=np.ones(8))
    assert len(rat.fitted) == len(poly.fitted) == 6 and len(rat.exact) == len(poly.exact)
    assert (rat.segments, rat.sample_levels) == (poly.segments, poly.sample_levels)
    # the deviation uses foot-point steps, which round differently in 4D
    assert abs(rat.max_deviation - poly.max_deviation) <= 1e-9
    assert abs(rat.max_normal_gap_deg - poly.max_normal_gap_deg) <= 1e-6
    uv = np.random.default_rng(0).uniform(0, 1, (50, 2))
    for a, b in zip(rat.fitted, poly.fitted):
        assert np.abs(a.weights - 1).max() <= 1e-9
        assert np.abs(a.poles - b.poles).max() <= 1e-9
        assert np.abs(a.evaluate(*uv.T) - b.evaluate(*uv.T)).max() <= 1e-9


def test_rational_torus_with_extraordinary_vertices_sews_exact_and_fitted(tmp_path):
    P, faces = torus_cage(nu=12, nv=6)
    faces = flip_edge(faces, 0, 1)
    t = topology_from_faces(faces=faces)
    assert sorted(set(t.vertex_valence.tolist())) == [3, 4, 5]
    w = np.random.default_rng(3).uniform(0.5, 2.0, len(P))
    path = tmp_path / "torus.step"
    rep = export_step(rational_surface(P, faces, w), path, {})
    tol = rep["tol"]
    assert rep["closed"] and rep["valid"] and rep["max_deviation"] <= tol
    assert rep["faces_exact"] > 0 and rep["faces_fitted"] > 0
    shape, solids, surfaces, kinds = read_faces(path)
    assert solids == 1 and all(kinds) and rational_faces(surfaces) == len(surfaces)
    X, _ = rational_limit(P, faces, w, 2)
    d = distances(surfaces, X[::3])
    assert d.max() <= tol, (d.max(), tol)
    Xf, finef = rational_limit(P, faces, w, 4)
    vol, area = mesh_volume_area(Xf, finef)
    assert abs(volume(shape) - vol) <= tol * area


def test_section_of_a_rational_cube(tmp_path):
    # intersect/section go through the same fitter (the cage's weights passed on).
    # True limit: the exact rational bicubic patches of a level-5 refinement of the
    # homogeneous cage, whose irregular faces lie at the corners, far from z = 1.
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    from cgdsl.eval.evaluator import evaluate_source
    from cgdsl.geometry.step_exact import patch_to_occ
    from cgdsl.kernel.patches.exact import catmull_clark_patches

    lines = [f"v {x} {y} {z} {w}" for (x, y, z), w in zip(CUBE_V, CUBE_W)]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in CUBE_F]
    (tmp_path / "cube.obj").write_text("\n".join(lines) + "\n")
    res = evaluate_source(
        'cage = import_mesh("cube.obj"); s = catmull_clark(cage, levels=2);'
        "cut = section(s, plane(normal=[0,0,1], offset=1), tol=1e-3);",
        root=tmp_path,
    )
    (cut,) = res.names["cut"]
    assert cut.closed and np.allclose(cut.points[:, 2], 1.0, atol=1e-3)
    steps = refine_levels(topology_from_faces(faces=CUBE_F), "catmull-clark", 5)
    H = np.concatenate([CUBE_V * CUBE_W[:, None], CUBE_W[:, None]], axis=1)
    for s in steps:
        H = s.matrix @ H
    ref = catmull_clark_patches(steps[-1].topology, H[:, :3] / H[:, 3:4], weights=H[:, 3])
    refs = [patch_to_occ(p) for p in ref.patches]
    d = max(
        min(GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, q)), r).LowerDistance() for r in refs)
        for q in cut.points[::4]
    )
    assert d <= cut.error_bound, (d, cut.error_bound)


def test_fit_with_a_non_positive_weight_is_refused_even_best_effort():
    # Weights spread over 11 decades: two knot spans cannot keep the fitted w positive
    # (with the default budget 8 spans do, weights 1.6e-06 .. 9e4 included).
    from cgdsl.errors import GeometryError

    t = topology_from_faces(faces=CUBE_F)
    w = np.exp(np.random.default_rng(0).uniform(np.log(1e-6), np.log(1e6), 8))
    with pytest.raises(GeometryError, match="non-positive pole weight"):
        catmull_clark_limit_patches(t, CUBE_V, weights=w, max_segments=2, best_effort=True)
    lp = catmull_clark_limit_patches(t, CUBE_V, weights=w)
    assert lp.max_deviation <= 1e-3 * np.sqrt(3) * 20
    assert all((p.weights > 0).all() for p in lp.fitted)
