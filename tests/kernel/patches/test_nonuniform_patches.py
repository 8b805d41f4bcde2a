"""Rational and corner-tagged non-uniform Catmull-Clark cages outside tensor regions
(cgdsl.kernel.patches.nonuniform with weights / corners): fitted, no longer refused.

Independent facts: rational NU Catmull-Clark is the NU scheme on the homogeneous cage
(w P, w), projected. The subdivision engine's NU refinement (nu_refine, not the fitter's
trajectories) refines the whole homogeneous cage 7 and 8 levels; the same vertices on
both levels (their vertex points) must lie at settled distances from the faces (or the
deep points would be no check of the limit), and within tol. OCCT (GeomAPI_ProjectPointOnSurf
on rational Geom_BSplineSurface) gives the distances.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_boundary_gaps import _occ_surface

from cgdsl.kernel.patches.nonuniform import nu_catmull_clark_limit_patches
from cgdsl.kernel.subdivision.nonuniform import nu_refine
from cgdsl.kernel.subdivision.topology import topology_from_faces
from tests.geometry.step_readback import distances

pytest.importorskip("OCP")

CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 10
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def _occ_distances(patches, points):
    return distances([_occ_surface(p) for p in patches], points)


def _deep(t, d, w, levels):
    steps = nu_refine(t, "nu-catmull-clark", d, levels)
    X = np.c_[CUBE_V * w[:, None], w]
    for st in steps:
        X = st.matrix @ X
    return X[:, :3] / X[:, 3:], steps[-1].topology


@pytest.mark.parametrize("seed", [1, 7])
def test_rational_nu_cube_is_fitted_near_the_deep_homogeneous_refinement(seed):
    t = topology_from_faces(faces=CUBE_F)
    d = np.random.default_rng(seed).uniform(0.5, 2.0, t.n_edges)
    w = np.random.default_rng(seed + 2).uniform(0.5, 2.0, 8)
    tol = 1e-3 * float(np.linalg.norm(CUBE_V.max(axis=0) - CUBE_V.min(axis=0)))
    lp = nu_catmull_clark_limit_patches(t, CUBE_V, edge_intervals=d, weights=w, tol=tol)
    assert len(lp.fitted) == 6 and lp.deviation_estimated
    assert 0 < lp.max_deviation <= tol
    assert all(p.weights is not None and (p.weights > 0).all() for p in lp.fitted)
    X7, ft = _deep(t, d, w, 7)
    X8, _ = _deep(t, d, w, 8)
    rng = np.random.default_rng(0)
    # level 7 keeps the cage's vertices last (quad_split order): the 8 extraordinary
    # points are in the sample; on level 8 the same vertices follow their vertex points
    pick = np.concatenate([np.arange(8) + len(X7) - 8, rng.choice(len(X7), 120, replace=False)])
    d7 = _occ_distances(lp.fitted, X7[pick])
    d8 = _occ_distances(lp.fitted, X8[ft.n_faces + ft.n_edges + pick])
    print(f"rational NU cube seed {seed}: estimated {lp.max_deviation:.3g}, deep "
          f"refinement {d8.max():.3g} (level 7 -> 8 change {np.abs(d8 - d7).max():.2g}), "
          f"tol {tol:.3g}")
    assert np.abs(d8 - d7).max() < 0.25 * tol
    assert d8.max() <= tol
    # the weights matter: the polynomial cage's refinement is far from these faces
    Xp, _ = _deep(t, d, np.ones(8), 5)
    assert _occ_distances(lp.fitted, Xp[rng.choice(len(Xp), 40, replace=False)]).max() > 10 * tol


def _bumpy_grid(nx=5, ny=4, seed=1):
    """An open nx x ny quad grid cage with random heights and random (non-tensor) knot
    intervals, its four corners tagged."""
    ii, jj = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    rng = np.random.default_rng(seed)
    P = np.c_[ii.ravel() * 4.0, jj.ravel() * 4.0, rng.uniform(-1, 1, ii.size)]

    def idx(i, j):
        return i * (ny + 1) + j

    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)]
         for i in range(nx) for j in range(ny)]
    t = topology_from_faces(faces=F)
    d = rng.uniform(0.5, 2.0, t.n_edges)
    corners = np.array([idx(0, 0), idx(nx, 0), idx(nx, ny), idx(0, ny)])
    return t, P, d, corners


def test_corner_tagged_nu_grid_outside_tensor_regions_follows_the_corner_rule():
    """The tagged corners are fixed by the scheme, so they are limit points: the fitted
    faces pass through them (the fit without the corner rule misses them by about 1);
    every other check point is a vertex of the engine's 7- and 8-level NU refinement
    with the same corners."""
    from cgdsl.kernel.subdivision.nonuniform import nu_refine

    t, P, d, corners = _bumpy_grid()
    tol = 1e-3 * float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    lp = nu_catmull_clark_limit_patches(t, P, edge_intervals=d, tol=tol, corners=corners)
    assert len(lp.fitted) == 20 and 0 < lp.max_deviation <= tol
    patches = list(lp.exact) + list(lp.fitted)
    assert _occ_distances(patches, P[corners]).max() <= 1e-9
    plain = nu_catmull_clark_limit_patches(t, P, edge_intervals=d, tol=tol)
    assert _occ_distances(list(plain.exact) + list(plain.fitted), P[corners]).min() > 0.3

    def deep(levels):
        steps = nu_refine(t, "nu-catmull-clark", d, levels, boundary="edge-only",
                          corners=corners)
        X = P
        for st in steps:
            X = st.matrix @ X
        return X, steps[-1].topology

    X7, ft = deep(7)
    X8, _ = deep(8)
    rng = np.random.default_rng(0)
    pick = np.concatenate([np.arange(len(P)) + len(X7) - len(P),
                           rng.choice(len(X7), 120, replace=False)])
    d7 = _occ_distances(patches, X7[pick])
    d8 = _occ_distances(patches, X8[ft.n_faces + ft.n_edges + pick])
    print(f"corner-tagged NU grid: estimated {lp.max_deviation:.3g}, deep refinement "
          f"{d8.max():.3g} (level 7 -> 8 change {np.abs(d8 - d7).max():.2g}), tol {tol:.3g}")
    assert np.abs(d8 - d7).max() < 0.25 * tol
    assert d8.max() <= tol
