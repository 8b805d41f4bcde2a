"""cgdsl.kernel.patches.limit_mesh and `limit = true` of nu_catmull_clark: mesh vertices
ON the limit surface, checked against the analytic sphere and torus the rational cages
reproduce (independent facts), and read back from STL (float32) and OBJ (full precision);
a closed, outward, watertight mesh (trimesh); refusals where no exact patch exists."""

from __future__ import annotations

import numpy as np
import pytest

import cgdsl
from cgdsl.errors import CgdslError
from cgdsl.kernel.patches.exact import catmull_clark_patches
from cgdsl.kernel.patches.limit_mesh import patch_grid, patches_limit_mesh
from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage


def _run(tmp_path, text, **kw):
    p = tmp_path / "s.cg"
    p.write_text(text)
    return cgdsl.run(p, **kw)


def test_patch_grids_lie_on_the_sphere():
    R = 12.5
    c = nurbs_sphere_cage(R, "nu-catmull-clark")
    topo, pts, w = c.topology, np.asarray(c.points), np.asarray(c.weights)
    lay = catmull_clark_patches(topo, pts, weights=w, edge_intervals=np.asarray(c.intervals))
    assert len(lay.irregular_faces) == 0
    for patch in lay.patches:
        g = patch_grid(patch, 8)
        assert np.abs(np.linalg.norm(g, axis=-1) - R).max() < 1e-12 * R
    v, faces = patches_limit_mesh(lay.patches, 8)
    assert np.abs(np.linalg.norm(v, axis=1) - R).max() < 1e-12 * R
    # closed 2-manifold: every edge in exactly two faces, Euler characteristic 2
    edges = {}
    for f in faces:
        for a, b in zip(f, f[1:] + f[:1]):
            edges[(min(a, b), max(a, b))] = edges.get((min(a, b), max(a, b)), 0) + 1
    assert set(edges.values()) == {2}
    assert len(v) - len(edges) + len(faces) == 2


def test_nu_limit_true_in_scripts_and_files(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    R, Rt, rt = 20.0, 30.0, 6.0
    res = _run(
        tmp_path,
        f"""
        ball = nu_catmull_clark(nurbs_sphere({R}), levels = 4, limit = true);
        ring = nu_catmull_clark(nurbs_torus({Rt}, {rt}), levels = 3, limit = true, tol = 1e-3);
        net = nu_catmull_clark(nurbs_sphere({R}), levels = 4);
        export(ball, "ball.stl");
        export(ball, "ball.obj");
        export(ring, "ring.stl");
        """,
        out_dir=tmp_path / "o",
    )
    ball = res.exports[0].value
    assert ball.limit
    v = np.asarray(ball.mesh.vertices)
    assert np.abs(np.linalg.norm(v, axis=1) - R).max() <= 1e-9 * R
    # the refined net (what limit = false gives) is off the sphere by far more
    net = np.asarray(res.names["net"].mesh.vertices)
    assert np.abs(np.linalg.norm(net, axis=1) - R).max() > 1e-4 * R
    obj = np.array([[float(x) for x in line.split()[1:4]]
                    for line in (tmp_path / "o" / "ball.obj").read_text().splitlines()
                    if line.startswith("v ")])
    assert np.abs(np.linalg.norm(obj, axis=1) - R).max() <= 1e-9 * R
    stl = trimesh.load(tmp_path / "o" / "ball.stl")
    assert stl.is_watertight and stl.volume > 0
    # STL stores float32: the vertices are on the sphere to float32 rounding
    eps32 = float(np.finfo(np.float32).eps)
    assert np.abs(np.linalg.norm(stl.vertices, axis=1) - R).max() <= 2 * eps32 * R
    # an inscribed polyhedron: its volume is below the sphere's, by the chords' sagitta
    assert 0.99 * 4 / 3 * np.pi * R**3 < stl.volume < 4 / 3 * np.pi * R**3
    ring = trimesh.load(tmp_path / "o" / "ring.stl")
    x, y, z = ring.vertices.T
    assert np.abs(np.hypot(np.hypot(x, y) - Rt, z) - rt).max() <= 4 * eps32 * Rt
    assert ring.is_watertight


@pytest.mark.parametrize(
    "call, words",
    [
        ("nu_catmull_clark(knots(box_cage(size = [1, 1, 1]), interval = 1), limit = true)",
         "tensor-product region"),
        ("nu_doo_sabin(box_cage(size = [1, 1, 1]), limit = true)", "no parameter `limit`"),
        ("nu_catmull_clark(nurbs_sphere(1), tol = 0.1)", "needs limit = true"),
    ],
)
def test_refusals(tmp_path, call, words):
    with pytest.raises(CgdslError, match=words):
        _run(tmp_path, f"s = {call};\n")
