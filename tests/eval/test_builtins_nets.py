"""Language builtins of the nets / affine-frame area, evaluated from script source."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cgdsl.errors import CgdslError
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.kernel.subdivision.nets import RectNet, cut_net, make_net
from cgdsl.model import ControlMesh, Surface

ROOT = Path(__file__).resolve().parents[2]

GRID = "pts = [for (i = [0:3]) [for (j = [0:4]) [j, i, 0.3 * sin(40 * i + 30 * j)]]];\n"


def run(src: str):
    return evaluate_source(GRID + src)


def names(src: str) -> dict:
    return run(src).names


def grid_points() -> np.ndarray:
    i, j = np.meshgrid(np.arange(4.0), np.arange(5.0), indexing="ij")
    return np.stack([j, i, 0.3 * np.sin(np.radians(40 * i + 30 * j))], -1)


def test_net_value_and_members():
    n = names("n = net(pts); r = n.rows; c = n.columns; d = n.dim; m = n.mesh;")
    assert isinstance(n["n"], RectNet) and n["r"] == 4 and n["c"] == 5 and n["d"] == 3
    assert isinstance(n["m"], ControlMesh) and n["m"].topology.n_faces == 12
    np.testing.assert_allclose(n["n"].points, grid_points(), atol=1e-14)


@pytest.mark.parametrize("method", ["one-way", "cross", "parallel-line", "affine-frame"])
def test_cut_net_methods_match_the_kernel(method):
    r = run(f's = cut_net(pts, method="{method}", lam=0.2, mu=0.3, sigma=0.15, tau=0.25,'
            ' levels=2, check=false);')
    s = r.names["s"]
    assert isinstance(s, Surface) and s.scheme == method and s.levels == 2
    ref = cut_net(make_net(grid_points()), method, 0.2, 0.3, 0.15, 0.25, levels=2, check=False)
    np.testing.assert_allclose(np.asarray(s.mesh.vertices), ref.flat(), atol=1e-12)
    assert s.options["rows"] == ref.rows and s.options["columns"] == ref.columns
    assert s.mesh.topology.n_faces == (ref.rows - 1) * (ref.columns - 1)


def test_ratio_forms_per_level_grid_and_function():
    r = names(
        "a = refine_net(pts, lam=[0.2, 0.3], levels=2);"
        "g = [for (i = [0:3]) [for (j = [0:4]) 0.1 + 0.02 * i + 0.01 * j]];"
        "b = refine_net(pts, mu=g, levels=2);"
        "c = refine_net(pts, tau=(k, i, j) -> 0.1 + 0.05 * k + 0.001 * i * j, levels=2);"
    )
    P = make_net(grid_points())
    np.testing.assert_allclose(r["a"].points, cut_net(P, lam=[0.2, 0.3], levels=2).points)
    I, J = np.indices((4, 5))
    np.testing.assert_allclose(
        r["b"].points, cut_net(P, mu=0.1 + 0.02 * I + 0.01 * J, levels=2).points, atol=1e-14)
    np.testing.assert_allclose(
        r["c"].points,
        cut_net(P, tau=lambda k, i, j: 0.1 + 0.05 * k + 0.001 * i * j, levels=2).points,
        atol=1e-14)


def test_errors_are_reported_at_the_call():
    with pytest.raises(CgdslError, match=r"level 0.*mu = 0\.6") as e:
        run("s = cut_net(pts, lam=0.5, mu=0.6, levels=1);")
    assert e.value.span is not None and e.value.span.line == 2
    with pytest.raises(CgdslError, match="unknown method 'crosss'") as e:
        run('s = cut_net(pts, method="crosss");')
    assert e.value.hint == "did you mean `cross`?"
    with pytest.raises(CgdslError, match="equal rows"):
        run("n = net([[[0, 0, 0], [1, 0, 0]], [[0, 1, 0]]]);")
    with pytest.raises(CgdslError, match="budget"):
        run("s = cut_net(pts, levels=30);")
    with pytest.raises(CgdslError, match="must return a number"):
        run('s = cut_net(pts, lam=(k, i, j) -> "x", levels=1);')


def test_warnings_reach_the_script():
    r = run("s = cut_net(pts, method=\"parallel-line\", levels=1);"
            "t = cut_net(pts, lam=0.4, mu=0.4, levels=1);")
    msgs = [w.message for w in r.warnings]
    assert any("planar" in m for m in msgs)
    assert any("Omega_1" in m for m in msgs)


def test_limit_points_normals_and_planarity_builtins():
    r = names("p = net_limit_points(pts, 0.2, 0.3, 0.15, 0.25);"
              "q = net_limit_normals(pts);"
              "flat = planar_quad_net([[0,0,0],[1,0,0.2],[2,0,0.1]], [[0,0,0],[0,1,0.3],[0,2,0]],"
              " alpha=(i, j) -> 1 + 0.03 * i, beta=1.05);"
              "e = net_planarity(flat); e2 = net_planarity(pts);"
              "f = net_planarity(cut_net(flat, method=\"parallel-line\", levels=2));")
    P = grid_points()
    star = (0.25 * 0.2 * P[:-1, :-1] + 0.25 * 0.3 * P[:-1, 1:] + 0.15 * 0.2 * P[1:, :-1]
            + 0.15 * 0.3 * P[1:, 1:]) / (0.4 * 0.5)
    np.testing.assert_allclose(np.array(r["p"]), star, atol=1e-14)
    q = np.array(r["q"])
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1, atol=1e-14)
    assert r["e"] < 1e-13 and r["e2"] > 1e-3 and r["f"] < 1e-12


def test_affine_frame_builtin_and_scheme_registry():
    src = ("c = box_cage(size=[2, 2, 2], divisions=[1, 1, 1]);"
           "a = affine_frame(c, mu=0.2, levels=2);"
           "b = subdivide(c, \"affine-frame\", levels=2, mu=0.2);"
           "l = affine_frame_limits(c, mu=0.2);"
           "k = affine_frame(c, mu=[for (h = [0:23]) 0.2], levels=1);")
    r = evaluate_source(src)
    a, b = r.names["a"], r.names["b"]
    assert a.scheme == b.scheme == "affine-frame"
    np.testing.assert_allclose(np.asarray(a.mesh.vertices), np.asarray(b.mesh.vertices))
    assert a.mesh.topology.is_closed and a.mesh.topology.euler_characteristic() == 2
    lim = np.array(r.names["l"])
    cage = r.names["c"]
    V = np.asarray(cage.vertices)
    cent = np.array([V[f].mean(0) for f in cage.topology.faces()])
    np.testing.assert_allclose(lim, cent, atol=1e-14)
    k1 = evaluate_source(src + "k2 = affine_frame(c, mu=0.2, levels=1);").names
    np.testing.assert_allclose(np.asarray(k1["k"].mesh.vertices),
                               np.asarray(k1["k2"].mesh.vertices), atol=1e-15)
    w = evaluate_source("c = box_cage(size=[2, 2, 2], divisions=[1, 1, 1]);"
                        "a = affine_frame(c, mu=0.3, levels=1);").warnings
    assert any("Theorem 18.5.2" in x.message for x in w)
    with pytest.raises(CgdslError, match="unknown option"):
        evaluate_source("c = box_cage(size=[2, 2, 2]);"
                        "a = subdivide(c, \"affine-frame\", levels=1, sigma=0.2);")


def test_panel_model_checks_its_flat_cells():
    from cgdsl import run as run_file

    r = run_file(ROOT / "models" / "panel_parallel.cg")
    assert r.assertions and all(a.passed for a in r.assertions)
    assert [e.name for e in r.exports] == ["panel_parallel.stl", "panel_parallel.obj"]


def test_closed_net_surface_is_oriented_outwards():
    src = ("n = 8; m = 6;"
           "pts = [for (i = [0:n-1]) [for (j = [0:m-1]) [(20 + 6 * cos(360 * j / m)) *"
           " cos(360 * i / n), (20 + 6 * cos(360 * j / m)) * sin(360 * i / n),"
           " 6 * sin(360 * j / m)]]];"
           "a = cut_net(net(pts, closed_i=true, closed_j=true), method=\"cross\", levels=2);"
           "b = cut_net(net([for (r = pts) [for (k = [len(r)-1:-1:0]) r[k]]], closed_i=true,"
           " closed_j=true), method=\"cross\", levels=2);")
    r = evaluate_source(src)
    for name in ("a", "b"):  # both parametrisations give outward normals
        mesh = r.names[name].mesh
        V = np.asarray(mesh.vertices)
        vol = 0.0
        for f in mesh.topology.faces():  # independent: fan triangulation, divergence theorem
            for k in range(1, len(f) - 1):
                vol += np.dot(V[f[0]], np.cross(V[f[k]], V[f[k + 1]])) / 6
        assert vol > 0.5 * 2 * np.pi**2 * 20 * 36
        assert mesh.topology.is_closed and mesh.topology.euler_characteristic() == 0


def test_cut_net_to_a_tolerance():
    r = names("s = cut_net(pts, lam=0.2, mu=0.3, sigma=0.15, tau=0.25, tol=0.2);"
              "l = s.levels;")
    s = r["s"]
    assert s.options["error_bound"] <= 0.2 and s.options["tol"] == 0.2
    assert r["l"] == s.levels == int(np.log2(s.options["rows"] / 4)) and s.levels >= 2
    with pytest.raises(CgdslError, match="tol"):
        run('s = cut_net(pts, method="cross", tol=0.1);')


def test_net_bspline_builtin():
    r = names("b = net_bspline(pts); d = b.domain; p = b.evaluate(3, 4);"
              "q = net_limit_points(pts);")
    assert r["d"] == ((2.0, 6.0), (2.0, 7.0))
    # At the knots (i + 3, j + 3) (open net: one doubled point first) the surface passes
    # through the cell limit points (18.4.7).
    np.testing.assert_allclose(np.array(r["p"]).ravel(), np.array(r["q"])[0][1], atol=1e-12)


def test_cut_net_limit_vertices_lie_on_the_limit_surface():
    r = names("s = cut_net(pts, method=\"cross\", levels=2, limit=true);"
              "f = refine_net(pts, method=\"cross\", levels=2);"
              "b = net_bspline(pts);")
    s, f, b = r["s"], r["f"], r["b"]
    assert s.limit and s.options["rows"] == f.rows - 1 and s.options["columns"] == f.columns - 1
    V = np.asarray(s.mesh.vertices).reshape(f.rows - 1, f.columns - 1, 3)
    # Chaikin ratios: the surface is the biquadratic B-spline; fine cell (i, j) lies between
    # the doubled-end control points i + 1, i + 2 of the level-2 knots 1.5 + k / 4, so its
    # limit point is at the knot 1.5 + (i + 3) / 4.
    u = 1.5 + (np.arange(f.rows - 1) + 3) / 4
    v = 1.5 + (np.arange(f.columns - 1) + 3) / 4
    np.testing.assert_allclose(V, b.evaluate_grid(u, v), atol=1e-12)
    with pytest.raises(CgdslError, match="limit=true"):
        run('s = cut_net(pts, method="parallel-line", levels=1, limit=true);')
