"""Exact STEP of non-uniform Catmull-Clark cages outside tensor regions (patches_nu).

The fitted faces' deviation is an estimate (no closed-form NU limit points); these tests
check it against facts computed here independently: a much deeper NU refinement of the
whole cage (its vertices are close to the limit), distances from OCCT's projection onto
the faces read back from the file, polyhedral volumes.
"""

from __future__ import annotations

import numpy as np
import pytest
from step_readback import distances, mesh_volume_area, read_faces, volume

from cgdsl.geometry.step_exact import export_step
from cgdsl.kernel.subdivision.nonuniform import nu_refine
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Surface

pytest.importorskip("OCP")

CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 10
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
DEEP = 7  # 6 * 4^7 faces; their distance to the faces settles (checked below)


def nu_cube(intervals):
    t = topology_from_faces(faces=CUBE_F)
    cage = ControlMesh(vertices=CUBE_V, topology=t, knot_intervals={"edge": intervals})
    return Surface(cage=cage, scheme="nu-catmull-clark", levels=0, options={}, mesh=cage)


def deep_refinement(t, intervals, levels=DEEP):
    steps = nu_refine(t, "nu-catmull-clark", intervals, levels)
    X = CUBE_V
    for st in steps:
        X = st.matrix @ X
    return X, steps[-1].topology


@pytest.mark.parametrize("seed", [1, 7])
def test_random_interval_cube_is_a_valid_solid_near_the_deep_refinement(tmp_path, seed):
    t = topology_from_faces(faces=CUBE_F)
    d = np.random.default_rng(seed).uniform(0.5, 2.0, t.n_edges)
    rep = export_step(nu_cube(d), tmp_path / "c.step")
    tol = rep["tol"]
    assert rep["faces_fitted"] == 6 and rep["faces_exact"] == 0
    assert rep["deviation_estimated"] is True
    assert rep["max_normal_gap_deg"] is None  # not measured: said so, not 0
    assert 0 < rep["max_deviation"] <= tol
    shape, solids, surfaces, kinds = read_faces(tmp_path / "c.step")
    assert solids == 1 and all(kinds)
    X, ft = deep_refinement(t, d)
    X8, _ = deep_refinement(t, d, DEEP + 1)
    rng = np.random.default_rng(0)
    # Level 7 keeps the cage's vertices last (quad_split order): the 8 extraordinary
    # points are in the sample.
    pick = np.concatenate([np.arange(8) + len(X) - 8, rng.choice(len(X), 300, replace=False)])
    d7 = distances(surfaces, X[pick])
    # The same vertices one level deeper (their vertex points): they drift along the
    # surface (NU midpoint insertion), but their distance to it must have settled, or the
    # deep points would not be a check of the limit.
    d8 = distances(surfaces, X8[ft.n_faces + ft.n_edges + pick])
    assert np.abs(d8 - d7).max() < 0.25 * tol
    assert d8.max() <= tol, (d8.max(), tol)
    v_mesh, area = mesh_volume_area(X, ft.faces())
    assert abs(volume(shape) - v_mesh) <= tol * area


def test_constant_intervals_give_the_uniform_fit(tmp_path):
    t = topology_from_faces(faces=CUBE_F)
    rep_nu = export_step(nu_cube(np.ones(t.n_edges)), tmp_path / "nu.step")
    cage = ControlMesh(vertices=CUBE_V, topology=t)
    cc = Surface(cage=cage, scheme="catmull-clark", levels=0, options={}, mesh=cage)
    rep_cc = export_step(cc, tmp_path / "cc.step")
    # Constant intervals are the uniform scheme: its measured (not estimated) deviation.
    assert rep_nu["deviation_estimated"] is False
    assert rep_nu["max_deviation"] == rep_cc["max_deviation"]
    _, _, s_nu, _ = read_faces(tmp_path / "nu.step")
    _, _, s_cc, _ = read_faces(tmp_path / "cc.step")
    from OCP.gp import gp_Pnt

    pts = []
    for s in s_cc:
        u0, u1, v0, v1 = s.Bounds()
        for a in np.linspace(0, 1, 5):
            for b in np.linspace(0, 1, 5):
                p = gp_Pnt()
                s.D0(u0 + a * (u1 - u0), v0 + b * (v1 - v0), p)
                pts.append([p.X(), p.Y(), p.Z()])
    assert distances(s_nu, np.array(pts)).max() <= 1e-9


def face_measures(shape) -> tuple[np.ndarray, np.ndarray, float]:
    """Per face: isoperimetric ratio 4 pi A / P^2 and width 2 A / P (a thin strip's
    width, half a square's side); the bounding-box diagonal (OCCT's measures)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    ratios, widths = [], []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        ga, gp = GProp_GProps(), GProp_GProps()
        BRepGProp.SurfaceProperties_s(ex.Current(), ga)
        BRepGProp.LinearProperties_s(ex.Current(), gp)
        a, p = ga.Mass(), gp.Mass()
        ratios.append(4 * np.pi * a / p**2)
        widths.append(2 * a / p)
        ex.Next()
    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    return np.array(ratios), np.array(widths), float(np.linalg.norm([x1 - x0, y1 - y0, z1 - z0]))


def test_zero_interval_faces_without_area_get_no_patch(tmp_path):
    """models/crease_by_knots.cg's cage: the faces between the two zero edges of the
    crease fold onto it (no area, no face: the 16 tensor ones get no exact patch, the 16
    irregular ones are not fitted), both neighbours share the crease curve, and the rest
    is sewn into a solid without sliver faces."""
    from cgdsl.eval.evaluator import evaluate_file
    from cgdsl.kernel.patches.nonuniform import nu_catmull_clark_limit_patches

    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    shell = evaluate_file(root / "models" / "crease_by_knots.cg").names["shell"]
    cage = shell.cage
    t = cage.topology
    d = cage.knot_intervals["edge"]
    lp = nu_catmull_clark_limit_patches(t, np.asarray(cage.vertices), d)
    # Measured: 2 exact + 56 fitted faces; before the strips were folded, 72 fitted with
    # 16 slivers 0.005 wide (4 pi A / P^2 = 0.002).
    assert len(lp.degenerate_faces) == 16 and len(lp.fitted) == 56
    rep = export_step(shell, tmp_path / "k.step")
    assert rep["closed"] and rep["valid"] and rep["deviation_estimated"]
    assert rep["max_deviation"] <= rep["tol"]
    assert rep["faces_exact"] == 2 and rep["faces_fitted"] == 56
    shape, solids, surfaces, kinds = read_faces(tmp_path / "k.step")
    assert solids == 1 and all(kinds)
    ratios, widths, diag = face_measures(shape)
    # Measured: ratio at least 0.74, width at least 5 % of the diagonal.
    assert ratios.min() > 0.05 and widths.min() > 0.01 * diag, (ratios.min(), widths.min())
    steps = nu_refine(t, "nu-catmull-clark", d, 6)
    X = np.asarray(cage.vertices)
    for st in steps:
        X = st.matrix @ X
    rng = np.random.default_rng(0)
    pick = rng.choice(len(X), 200, replace=False)
    # The refined vertices at the crease (the folded rows: within 0.3 of the equator).
    crease = rng.choice(np.flatnonzero(np.abs(X[:, 2]) < 0.3), 200, replace=False)
    assert distances(surfaces, X[pick]).max() <= rep["tol"]
    assert distances(surfaces, X[crease]).max() <= rep["tol"]


def test_zero_ring_at_extraordinary_vertices_follows_the_refined_fin():
    """A 2 x 2 x 2 box cage with a zero ring: the scheme leaves a flat fin (~1.4 % of the
    size, documented and warned) at the extraordinary vertices; the fit follows the
    refined surface instead of failing. Checked on the patches (OCCT projection) against
    a 6-level NU refinement; the sewn export's volume report on these slivers is slow,
    so the file is not written here."""
    from cgdsl.errors import CgdslWarning
    from cgdsl.eval.evaluator import evaluate_source
    from cgdsl.geometry.step_exact import patch_to_occ
    from cgdsl.kernel.patches.nonuniform import nu_catmull_clark_limit_patches

    src = """
    base = box_cage(size = [20, 20, 14], divisions = [2, 2, 2]);
    st = select_edges(base, (p, q) -> p[2] == 0 && q[2] == 0)[0];
    sharp = base.knots(edges = edges_across(base, edge_loop(base, st)), interval = 0);
    shell = nu_catmull_clark(sharp, levels = 2);
    """
    shell = evaluate_source(src).names["shell"]
    cage = shell.cage
    t, d, P = cage.topology, cage.knot_intervals["edge"], np.asarray(cage.vertices)
    tol = 1e-3 * float(np.linalg.norm(P.max(0) - P.min(0)))
    with pytest.warns(CgdslWarning, match="extraordinary"):
        lp = nu_catmull_clark_limit_patches(t, P, d, tol=tol)
    assert lp.deviation_estimated and lp.max_deviation <= tol
    assert len(lp.fitted) == t.n_faces
    with pytest.warns(CgdslWarning, match="extraordinary"):
        steps = nu_refine(t, "nu-catmull-clark", d, 6)
    X = P
    for st in steps:
        X = st.matrix @ X
    pick = np.random.default_rng(0).choice(len(X), 200, replace=False)
    surfaces = [patch_to_occ(p) for p in lp.fitted]
    assert distances(surfaces, X[pick]).max() <= tol
