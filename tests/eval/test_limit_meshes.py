"""Meshes on the limit surface for non-uniform Catmull-Clark (cgdsl.eval.limit_meshes),
checked against facts the code does not compute: the analytic NURBS sphere and torus
(|p| = R; distance r from the core circle; radial normals), files read back by trimesh,
the uniform scheme's exact limit masks, and a proven convex-hull bound from a much
deeper refinement."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from cgdsl.cli import main
from cgdsl.errors import CgdslError, ParameterError
from cgdsl.eval import surfaces
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage

R = 20.0


def run(text: str) -> dict:
    return evaluate_source(text, "t.cg").names


def test_rational_sphere_limit_mesh_is_on_the_sphere_with_radial_normals():
    s = run(f"s = nu_catmull_clark(nurbs_sphere({R}), levels = 4, limit = true);")["s"]
    v = np.asarray(s.mesh.vertices)
    r = np.linalg.norm(v, axis=1)
    assert s.limit and np.abs(r - R).max() <= 1e-9 * R
    assert np.abs(s.normals - v / r[:, None]).max() <= 1e-7
    assert s.options["limit_deviation"] == 0.0 and "deviation_estimated" not in s.options
    # without limit the same levels are the control net, outside the sphere
    c = run(f"s = nu_catmull_clark(nurbs_sphere({R}), levels = 4);")["s"]
    assert (np.linalg.norm(np.asarray(c.mesh.vertices), axis=1) - R).max() > 1e-3 * R


def test_stl_and_obj_of_the_limit_sphere_and_torus(tmp_path):
    src = tmp_path / "m.cg"
    src.write_text(
        f"b = solid(nu_catmull_clark(nurbs_sphere({R}), levels = 3, limit = true));\n"
        "export(b, \"ball.stl\");\n"
        f"s = nu_catmull_clark(nurbs_sphere({R}), levels = 3, limit = true);\n"
        "export(s, \"ball.obj\");\n"
        "export(nu_catmull_clark(nurbs_torus(30, 6), levels = 3, limit = true), \"ring.obj\");\n"
    )
    assert main(["build", str(src), "-o", str(tmp_path), "-q"]) == 0
    stl = trimesh.load(tmp_path / "ball.stl", process=False)
    # STL stores float32: each coordinate within half an ulp, so |p| within sqrt(3) R 2^-24
    err = np.abs(np.linalg.norm(stl.vertices.astype(float), axis=1) - R).max()
    assert err <= np.sqrt(3) * R * 2.0**-24
    obj = trimesh.load(tmp_path / "ball.obj", process=False)
    r = np.linalg.norm(obj.vertices, axis=1)
    assert np.abs(r - R).max() <= 1e-9 * R
    assert np.abs(obj.vertex_normals - obj.vertices / r[:, None]).max() <= 1e-7
    ring = trimesh.load(tmp_path / "ring.obj", process=False)
    v = ring.vertices
    rho = np.hypot(v[:, 0], v[:, 1])
    assert np.abs(np.hypot(rho - 30, v[:, 2]) - 6).max() <= 1e-9 * 30
    core = np.stack([v[:, 0] * (1 - 30 / rho), v[:, 1] * (1 - 30 / rho), v[:, 2]], axis=1)
    core /= np.linalg.norm(core, axis=1, keepdims=True)
    assert np.abs(ring.vertex_normals - core).max() <= 1e-7


def test_tol_picks_the_levels_that_bring_every_vertex_within_tol():
    tol = 0.01
    s = run(f"s = nu_catmull_clark(nurbs_sphere({R}), levels = 1, tol = {tol});")["s"]
    dist = np.abs(np.linalg.norm(np.asarray(s.mesh.vertices), axis=1) - R)
    assert not s.limit and dist.max() <= tol and s.options["deviation"] <= tol
    c = nurbs_sphere_cage(R)
    pts, topo, _, _ = nu.nu_subdivide(c.points, c.topology, nu.NU_CC, c.intervals,
                                      s.levels - 1, weights=c.weights)
    assert np.abs(np.linalg.norm(pts, axis=1) - R).max() > tol  # one level fewer: not yet


def test_constant_intervals_take_the_uniform_exact_limit():
    names = run("c = box_cage(size = [2, 3, 4]);"
                "a = nu_catmull_clark(c, levels = 2, limit = true);"
                "b = catmull_clark(c, levels = 2, limit = true);")
    a, b = names["a"], names["b"]
    np.testing.assert_allclose(a.mesh.vertices, b.mesh.vertices, atol=1e-12)
    np.testing.assert_allclose(a.normals, b.normals, atol=1e-12)


def test_non_tensor_cage_limit_points_against_a_much_deeper_refinement():
    """Extraordinary vertices and unequal intervals: fitted patches (estimated
    deviation). The NU rules are convex combinations (intervals >= 0), so every limit
    point lies in the convex hull of a 2-ring of the level-7 net, within 4 of its edge
    lengths of one of its vertices: a proven bound."""
    tol = 0.01
    names = run("c = knots(box_cage(size = [2, 2, 2]), 2, edges = [[0, 1]]);"
                f"s = nu_catmull_clark(c, levels = 2, limit = true, tol = {tol});")
    s, c = names["s"], names["c"]
    assert s.options["deviation_estimated"] and s.options["limit_deviation"] <= tol
    P, T, _, _ = nu.nu_subdivide(np.asarray(c.vertices), c.topology, nu.NU_CC,
                                 c.knot_intervals["edge"], 7)
    e = np.linalg.norm(P[T.edges[:, 0]] - P[T.edges[:, 1]], axis=1).max()
    d = cKDTree(P).query(np.asarray(s.mesh.vertices))[0]
    assert d.max() <= tol + 4 * e
    # and the level-2 control net itself was not that close: the limit moved the vertices
    ctl = run("c = knots(box_cage(size = [2, 2, 2]), 2, edges = [[0, 1]]);"
              "s = nu_catmull_clark(c, levels = 2);")["s"]
    assert cKDTree(P).query(np.asarray(ctl.mesh.vertices))[0].max() > 4 * d.max()


def test_nu_doo_sabin_still_refuses_limit_and_tol_with_the_reason():
    c = nurbs_sphere_cage(R, nu.NU_DS)
    from cgdsl.model import ControlMesh

    cage = ControlMesh(vertices=c.points, topology=c.topology, weights=c.weights,
                       knot_intervals={"slot": c.intervals})
    with pytest.raises(ParameterError, match="nu-catmull-clark, whose `limit`"):
        surfaces.subdivide(cage, nu.NU_DS, 1, limit=True)
    with pytest.raises(ParameterError, match="cannot be bounded"):
        surfaces.subdivide(cage, nu.NU_DS, 1, tol=0.1)
    with pytest.raises(CgdslError, match="tol must be"):
        run(f"s = nu_catmull_clark(nurbs_sphere({R}), levels = 1, tol = -1);")


def test_cli_subdivide_nu_limit_writes_vertex_normals(tmp_path):
    cage = tmp_path / "sq.obj"
    # an open 3x3 grid of quads, unit intervals (the uniform scheme's exact masks)
    pts = [(x, y, 0.1 * x * y) for y in range(4) for x in range(4)]
    faces = [(4 * j + i + 1, 4 * j + i + 2, 4 * j + i + 6, 4 * j + i + 5)
             for j in range(3) for i in range(3)]
    cage.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in pts)
                    + "".join("f {} {} {} {}\n".format(*f) for f in faces))
    out = tmp_path / "o.obj"
    rc = main(["subdivide", str(cage), "--scheme", nu.NU_CC, "--levels", "2", "--limit",
               "-o", str(out)])
    assert rc == 0
    text = out.read_text()
    assert text.count("\nvn ") == text.count("\nv ")
