"""Language builtins of the non-uniform area (cgdsl/eval/builtins/nonuniform.py), the
scheme handlers and the --knots JSON reader (cgdsl/eval/nonuniform_io.py), and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cgdsl.errors import CgdslError, ImportFailed, ParameterError
from cgdsl.eval import nonuniform_io as nio
from cgdsl.eval import surfaces
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Surface

CUBE = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]


def run(text: str) -> dict:
    return evaluate_source(text, "t.cg").names


def test_schemes_are_registered():
    assert {nu.NU_CC, nu.NU_DS} <= set(surfaces.SCHEMES)


def test_knots_on_selected_edges_drive_the_kernel():
    n = run(
        """
        c = box_cage(size=[2, 2, 2], divisions=[2, 2, 2]);
        vert = select_edges(c, (p, q) -> p[2] != q[2]);
        k = c.knots(edges=vert, interval=0.25, default=2);
        s = nu_catmull_clark(k, levels=2);
        t = subdivide(k, "nu-catmull-clark", levels=2);
        """
    )
    k, s = n["k"], n["s"]
    d = np.asarray(k.knot_intervals["edge"])
    x = np.asarray(k.vertices)
    vert = x[k.topology.edges[:, 0], 2] != x[k.topology.edges[:, 1], 2]
    assert np.all(d[vert] == 0.25) and np.all(d[~vert] == 2.0)
    assert isinstance(s, Surface) and s.scheme == nu.NU_CC and s.levels == 2
    X, topo, _, _ = nu.nu_subdivide(x, k.topology, nu.NU_CC, d, 2)
    np.testing.assert_array_equal(np.asarray(s.mesh.vertices), X)
    np.testing.assert_array_equal(np.asarray(n["t"].mesh.vertices), X)


def test_edge_loop_and_edges_across_make_a_crease_ring():
    n = run(
        """
        c = box_cage(size=[2, 2, 2], divisions=[4, 4, 4]);
        ring = [for (p = select_edges(c, (p, q) -> p[2] == 0 && q[2] == 0)) p];
        loop = edge_loop(c, ring[0]);
        across = edges_across(c, loop);
        // a strip of x-edges (x from -1 to -0.5, all round the box) gets interval 2.5:
        // constant across the strip, as in a tensor-product net
        strip = select_edges(c, (p, q) -> p[1] == q[1] && p[2] == q[2] && p[0] + q[0] == -1.5);
        k = c.knots(edges=across, interval=0).knots(edges=strip, interval=2.5);
        s = nu_catmull_clark(k, levels=3, weld=false);
        w = nu_catmull_clark(k, levels=3);
        """
    )
    loop, across = n["loop"], n["across"]
    assert len(loop) == 16  # the equator of a 4 x 4 x 4 box cage
    assert len(across) == 32  # one edge up and one down at each loop vertex
    # Zero intervals on both sides of the loop make it a triple knot: a crease whose
    # curve is the closed NU cubic B-spline of the loop polygon alone. Independent fact:
    # the loop's own refinement by the curve rule (18.7.2), on a perturbed cage (so no
    # symmetry helps) with unequal intervals along the loop (two loop edges cross the
    # strip). (A lone loop edge with its own interval, unlike the parallel edges of its
    # faces, is not a tensor-product configuration: then the crease is off the loop's
    # curve by 0.017, measured.)
    from dataclasses import replace

    from scipy.spatial import cKDTree

    from cgdsl.kernel.curves.knot_curves import cubic_step, uniform_cubic_step

    k = n["k"]
    rng = np.random.default_rng(7)
    V = np.asarray(k.vertices) + rng.normal(scale=0.15, size=np.shape(k.vertices))
    kp = replace(k, vertices=V)
    X = np.asarray(surfaces.subdivide(kp, nu.NU_CC, 3, weld=False).mesh.vertices)
    loop = np.array(loop, dtype=int)
    ids = kp.topology.edge_index(np.stack([loop, np.roll(loop, -1)], axis=1))
    d = np.asarray(k.knot_intervals["edge"])[ids]
    assert sorted(set(d.tolist())) == [1.0, 2.5]
    curve, uni = V[loop], V[loop]
    for _ in range(3):
        curve, d = cubic_step(curve, d, closed=True)
        uni = uniform_cubic_step(uni, closed=True)
    assert len(curve) == 16 * 8
    dist, _ = cKDTree(X).query(curve)
    assert dist.max() < 1e-12
    # teeth: the uniform rule's curve is not in the mesh
    assert cKDTree(X).query(uni)[0].max() > 1e-3
    # welded (the default): the rows folded onto the crease are merged; no two vertices
    # coincide and the mesh is still closed
    W = n["w"].mesh
    assert W.topology.is_closed and W.topology.euler_characteristic() == 2
    assert len(cKDTree(np.asarray(W.vertices)).query_pairs(1e-9)) == 0
    assert W.knot_intervals is None and n["s"].mesh.knot_intervals is not None


def test_zero_intervals_at_an_extraordinary_vertex_warn():
    res = evaluate_source(
        """
        c = box_cage(size=[2, 2, 2], divisions=[2, 2, 2]);
        ring = [for (p = select_edges(c, (p, q) -> p[2] == 0 && q[2] == 0)) p];
        k = c.knots(edges=edges_across(c, edge_loop(c, ring[0])), interval=0);
        s = nu_catmull_clark(k, levels=1);
        """,
        "t.cg",
    )
    assert any("extraordinary vertex" in w.message for w in res.warnings)


def test_nurbs_torus_and_sphere_builtins_are_rational():
    n = run(
        """
        t = nurbs_torus(3, 1);
        s = nu_catmull_clark(t, levels=2);
        d = nu_doo_sabin(nurbs_torus(3, 1, scheme="nu-doo-sabin"), levels=2);
        b = nu_catmull_clark(nurbs_sphere(2), levels=2);
        """
    )
    for key in ("s", "d", "b"):
        mesh = n[key].mesh
        assert mesh.weights is not None and len(mesh.weights) == len(mesh.vertices)
    Xs = np.asarray(n["s"].mesh.vertices)
    dist = np.abs(np.hypot(np.hypot(Xs[:, 0], Xs[:, 1]) - 3, Xs[:, 2]) - 1)
    assert dist.max() < 0.2  # control points near the exact torus after two levels
    Xb = np.asarray(n["b"].mesh.vertices)
    assert np.abs(np.linalg.norm(Xb, axis=1) - 2).max() < 0.2


def test_with_weights_and_knots_at():
    n = run(
        """
        c = box_cage();
        w = c.with_weights((i, p) -> 1 + i / 10);
        k = c.knots_at([[0, 1]], 0.5);
        """
    )
    np.testing.assert_allclose(n["w"].weights, 1 + np.arange(8) / 10)
    k = n["k"]
    t = k.topology
    e = t.edge_index(np.array([[0, 1]]))[0]
    slot = np.asarray(k.knot_intervals["slot"])
    assert slot[e, 0 if t.edges[e, 0] == 0 else 1] == 0.5
    assert slot[e, 1 if t.edges[e, 0] == 0 else 0] == 1.0


@pytest.mark.parametrize(
    "src, text",
    [
        ("c = box_cage(); k = c.knots(interval=-1);", "must be a finite number >= 0"),
        ("c = box_cage(); k = c.knots(edges=[[0, 6]], interval=0);", "no edge between"),
        ("c = box_cage(); k = c.knots(edges=[99], interval=0);", "edge index 99"),
        ("c = box_cage(); w = c.with_weights(0);", "weight of vertex 0 is 0.0"),
        ("c = box_cage(); w = c.with_weights((i, p) -> i - 3);", "weight of vertex 0"),
        ("t = nurbs_torus(1, 2);", "0 < r < R"),
        ('t = nurbs_sphere(1, scheme="loop");', "scheme"),
        ("s = nu_catmull_clark(box_cage().crease([[0, 1]]));", "zero knot"),
        ('s = nu_catmull_clark(box_cage(), boundary="x");', "boundary"),
    ],
)
def test_errors_are_clear_and_located(src, text):
    with pytest.raises(CgdslError) as info:
        evaluate_source(src, "t.cg")
    err = info.value
    assert text in err.message
    assert err.span is not None and err.span.line == 1


# ---------------------------------------------------------------- --knots JSON


@pytest.fixture()
def cube():
    return topology_from_faces(faces=CUBE)


def test_read_knots_json_catmull_clark(tmp_path, cube):
    p = tmp_path / "k.json"
    p.write_text(json.dumps({"0,1": 0.5, "5, 1": 0, "3,0": 2.5}))
    d = nio.read_knots_json(p, cube, nu.NU_CC)
    assert d.shape == (cube.n_edges,)
    for (i, j), v in (((0, 1), 0.5), ((1, 5), 0.0), ((0, 3), 2.5)):
        assert d[cube.edge_index(np.array([[i, j]]))[0]] == v
    assert np.count_nonzero(d != 1) == 3


def test_read_knots_json_doo_sabin_is_directional(tmp_path, cube):
    p = tmp_path / "k.json"
    p.write_text(json.dumps({"1,0": 0.25}))
    s = nio.read_knots_json(p, cube, nu.NU_DS)
    e = cube.edge_index(np.array([[0, 1]]))[0]
    assert s.shape == (cube.n_edges, 2)
    assert s[e, 1] == 0.25 and s[e, 0] == 1.0  # at vertex 1 (edges[e] = (0, 1))


@pytest.mark.parametrize(
    "content, kind, text",
    [
        ('{"0,6": 1}', ParameterError, "names no edge"),
        ('{"0,1": NaN}', ParameterError, "finite"),
        ('{"0,1": -2}', ParameterError, ">= 0"),
        ('{"0-1": 1}', ParameterError, "must be \"i,j\""),
        ('{"0,1": "x"}', ParameterError, "must be a number"),
        ('{"0,1": 1, "1,0": 2}', ParameterError, "given twice"),
        ("[1, 2]", ParameterError, "JSON object"),
        ("{not json", ImportFailed, "not valid JSON"),
    ],
)
def test_read_knots_json_errors(tmp_path, cube, content, kind, text):
    p = tmp_path / "k.json"
    p.write_text(content)
    with pytest.raises(kind, match=text):
        nio.read_knots_json(p, cube, nu.NU_CC)


def test_read_knots_json_missing_file(tmp_path, cube):
    with pytest.raises(ImportFailed, match="cannot read"):
        nio.read_knots_json(tmp_path / "none.json", cube, nu.NU_CC)


def test_cli_subdivide_with_knots_and_weights(tmp_path):
    from cgdsl.cli import main

    obj = tmp_path / "cube.obj"
    verts = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    # vertex order of CUBE: 0..3 bottom ring, 4..7 top ring
    ring = [(0, 0), (1, 0), (1, 1), (0, 1)]
    verts = [(x, y, z) for z in (0.0, 1.0) for (x, y) in ring]
    lines = [f"v {x} {y} {z} {2.0 if i == 6 else 1.0}" for i, (x, y, z) in enumerate(verts)]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in CUBE]
    obj.write_text("\n".join(lines) + "\n")
    knots = tmp_path / "k.json"
    knots.write_text(json.dumps({"0,1": 0.0, "4,5": 0.0}))
    out = tmp_path / "out.obj"
    rc = main(["subdivide", str(obj), "--scheme", nu.NU_CC, "--levels", "2",
               "--knots", str(knots), "-o", str(out)])
    assert rc == 0
    text = out.read_text()
    vlines = [ln.split() for ln in text.splitlines() if ln.startswith("v ")]
    assert len(vlines) == 98 and all(len(v) == 5 for v in vlines)  # x y z w
    # same as the kernel run
    from cgdsl.geometry.mesh_io import read_mesh

    cage = read_mesh(obj)
    d = nio.read_knots_json(knots, cage.topology, nu.NU_CC)
    X, _, _, W = nu.nu_subdivide(np.asarray(cage.vertices), cage.topology, nu.NU_CC, d, 2,
                                 weights=cage.weights)
    got = np.array([[float(c) for c in v[1:]] for v in vlines])
    np.testing.assert_allclose(got[:, :3], X, atol=1e-9)
    np.testing.assert_allclose(got[:, 3], W, atol=1e-9)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"0,6": 1}))
    rc = main(["subdivide", str(obj), "--scheme", nu.NU_CC, "--levels", "1",
               "--knots", str(bad), "-o", str(out)])
    assert rc != 0


def test_handler_options(cube):
    cage = ControlMesh(vertices=np.random.default_rng(0).normal(size=(8, 3)), topology=cube)
    with pytest.raises(ParameterError, match="limit"):
        surfaces.subdivide(cage, nu.NU_DS, 1, limit=True)
    # NU Catmull-Clark takes limit (unit intervals: the uniform exact masks)
    assert surfaces.subdivide(cage, nu.NU_CC, 1, limit=True).limit
    s = surfaces.subdivide(cage, nu.NU_DS, 1, boundary="edge-only", knots={"0,1": 0.5})
    assert s.mesh.topology.n_vertices == cube.n_corners


def test_cli_subdivide_nu_doo_sabin_with_directional_knots(tmp_path):
    from cgdsl.cli import main
    from cgdsl.geometry.mesh_io import read_mesh

    ring = [(0, 0), (1, 0), (1, 1), (0, 1)]
    verts = [(x, y, z) for z in (0.0, 1.0) for (x, y) in ring]
    obj = tmp_path / "cube.obj"
    obj.write_text("\n".join([f"v {x} {y} {z}" for x, y, z in verts]
                             + ["f " + " ".join(str(i + 1) for i in f) for f in CUBE]) + "\n")
    knots = tmp_path / "k.json"
    knots.write_text(json.dumps({"0,1": 0.2, "1,0": 3.0, "5,4": 0.5}))
    out = tmp_path / "out.obj"
    assert main(["subdivide", str(obj), "--scheme", nu.NU_DS, "--levels", "1",
                 "--knots", str(knots), "-o", str(out)]) == 0
    cage = read_mesh(obj)
    s = nio.read_knots_json(knots, cage.topology, nu.NU_DS)
    X, _, _, _ = nu.nu_subdivide(np.asarray(cage.vertices), cage.topology, nu.NU_DS, s, 1)
    got = np.array([[float(c) for c in ln.split()[1:4]] for ln in out.read_text().splitlines()
                    if ln.startswith("v ")])
    np.testing.assert_allclose(got, X, atol=1e-9)
    # the slot intervals really are per direction
    e = cage.topology.edge_index(np.array([[0, 1]]))[0]
    assert sorted(s[e].tolist()) == [0.2, 3.0]


def test_rational_torus_exports_as_exact_step(tmp_path):
    """The NU rational Catmull-Clark torus goes to STEP as rational B-spline faces (the
    exact-STEP area's NU patches): points on every face lie on the analytic torus."""
    pytest.importorskip("OCP")
    from OCP.BRep import BRep_Tool
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from cgdsl.geometry.export import write_export

    s = run("s = nu_catmull_clark(nurbs_torus(30, 6), levels=1);")["s"]
    path = tmp_path / "torus.step"
    write_export(s, path, {})
    reader = STEPControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    ex = TopExp_Explorer(reader.OneShape(), TopAbs_FACE)
    worst, faces = 0.0, 0
    while ex.More():
        surf = BRep_Tool.Surface_s(TopoDS.Face_s(ex.Current()))
        u0, u1, v0, v1 = surf.Bounds()
        for u in np.linspace(u0, u1, 6):
            for v in np.linspace(v0, v1, 6):
                p = surf.Value(u, v)
                worst = max(worst, abs(np.hypot(np.hypot(p.X(), p.Y()) - 30, p.Z()) - 6))
        faces += 1
        ex.Next()
    assert faces >= 1 and worst < 1e-9


@pytest.mark.parametrize("levels", [0, 1])
def test_rational_sphere_exports_as_two_exact_step_faces(tmp_path, levels):
    """README: `nurbs_sphere` goes to STEP as 2 exact rational patches, each cut at its C0
    triple knots into 4 faces (step_cad). Independent fact: sampled points of every face
    (interior and bounds) are at distance R from the centre."""
    pytest.importorskip("OCP")
    from OCP.BRep import BRep_Tool
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from cgdsl.geometry.export import write_export

    R = 12.5
    s = run(f"s = nu_catmull_clark(nurbs_sphere({R}), levels={levels});")["s"]
    # the control points are off the sphere, so the check below has teeth
    assert np.abs(np.linalg.norm(s.cage.vertices, axis=1) - R).max() > 1e-2 * R
    path = tmp_path / "sphere.step"
    write_export(s, path, {})
    reader = STEPControl_Reader()
    reader.ReadFile(str(path))
    reader.TransferRoots()
    ex = TopExp_Explorer(reader.OneShape(), TopAbs_FACE)
    worst, faces, pts = 0.0, 0, []
    while ex.More():
        surf = BRep_Tool.Surface_s(TopoDS.Face_s(ex.Current()))
        u0, u1, v0, v1 = surf.Bounds()
        for u in np.linspace(u0, u1, 9):
            for v in np.linspace(v0, v1, 9):
                p = surf.Value(u, v)
                pts.append((p.X(), p.Y(), p.Z()))
        faces += 1
        ex.Next()
    d = np.linalg.norm(np.array(pts), axis=1)
    worst = float(np.abs(d - R).max())
    assert faces == 8 and worst < 1e-9
    # the faces reach both poles
    z = np.array(pts)[:, 2]
    assert z.max() == pytest.approx(R, abs=1e-9) and z.min() == pytest.approx(-R, abs=1e-9)
