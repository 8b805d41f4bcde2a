"""Rational Doo-Sabin limit patches (cgdsl.kernel.patches.doo_sabin with weights).

Independent facts: rational Doo-Sabin is Doo-Sabin on the homogeneous cage (w P, w),
projected; the refinement engine (cgdsl.kernel.subdivision.refine, not the fitter's
sampling) refines the homogeneous cage six levels, and the projected centroids of the
fine faces are exact limit points (a face centroid of a Doo-Sabin mesh is the limit point
at its centre: biquadratic B-splines at knot corners, the n-gon centroids at the
extraordinary points). OCCT (GeomAPI_ProjectPointOnSurf on rational Geom_BSplineSurface)
gives their distances to the fitted and exact faces; OCCT normals give the G1 gap.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_boundary_gaps import _occ_surface, _side_samples, occ_g1_gaps

from cgdsl.errors import ParameterError
from cgdsl.kernel.patches.doo_sabin import doo_sabin_limit_patches
from cgdsl.kernel.subdivision.refine import refine_levels
from cgdsl.kernel.subdivision.topology import topology_from_faces
from tests.geometry.step_readback import distances

pytest.importorskip("OCP")

CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 10
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def _rational_limit_points(t, P, w, levels):
    """Projected centroids of the fine faces of the refined homogeneous cage."""
    X = np.c_[P * w[:, None], w]
    steps = refine_levels(t, "doo-sabin", levels)
    for st in steps:
        X = st.matrix @ X
    ft = steps[-1].topology
    c = np.add.reduceat(X[ft.face_vertices], ft.face_offsets[:-1], axis=0)
    c /= ft.face_sizes[:, None]
    return c[:, :3] / c[:, 3:4]


def _occ_distances(patches, points):
    return distances([_occ_surface(p) for p in patches], points)


def _box_2x2():
    """A cube cage with each face split 2 x 2: exact rational patches at the valence-4
    vertices of the face centres, fitted ones round the eight corners."""
    (st,) = refine_levels(topology_from_faces(faces=CUBE_F), "catmull-clark", 1)
    X = st.matrix @ CUBE_V
    return st.topology, 10 * X / np.abs(X).max(axis=1, keepdims=True)


@pytest.mark.parametrize("case", ["cube", "box_2x2"])
def test_rational_cage_is_fitted_to_tol_against_exact_rational_limit_points(case):
    t, P = (topology_from_faces(faces=CUBE_F), CUBE_V) if case == "cube" else _box_2x2()
    w = np.random.default_rng(3).uniform(0.5, 2.0, len(P))
    tol = 0.02
    lp = doo_sabin_limit_patches(t, P, tol=tol, weights=w)
    assert 0 < lp.max_deviation <= tol and len(lp.fitted) == 24
    assert all(p.weights is not None and (p.weights > 0).all() for p in lp.fitted)
    if case == "box_2x2":
        assert lp.exact and all(p.weights is not None for p in lp.exact)
    X = _rational_limit_points(t, P, w, 6)
    rng = np.random.default_rng(0)
    # level 1's centroids (the triangles' are the extraordinary points) and a random
    # sample of level 6's
    X1 = _rational_limit_points(t, P, w, 1)
    pick = np.concatenate([X1, X[rng.choice(len(X), 120, replace=False)]])
    d = _occ_distances(list(lp.exact) + list(lp.fitted), pick)
    print(f"rational Doo-Sabin {case}: fitter {lp.max_deviation:.3g}, independent "
          f"{d.max():.3g} at tol {tol}; G1 {lp.max_normal_gap_deg:.3f} deg, "
          f"{lp.segments} spans")
    assert d.max() <= tol
    # the weights matter: the polynomial cage's limit is far from these faces
    Xp = _rational_limit_points(t, P, np.ones(len(P)), 4)
    assert _occ_distances(list(lp.fitted), Xp[rng.choice(len(Xp), 60, replace=False)]).max() \
        > 10 * tol
    g = occ_g1_gaps(lp.fitted, lp.exact, _side_samples())
    assert g.max() <= 0.5 and g.max() <= lp.max_normal_gap_deg + 1e-6


def test_unit_weights_give_the_polynomial_fit():
    t = topology_from_faces(faces=CUBE_F)
    poly = doo_sabin_limit_patches(t, CUBE_V, tol=0.05)
    rat = doo_sabin_limit_patches(t, CUBE_V, tol=0.05, weights=np.ones(8))
    assert (rat.segments, rat.sample_levels) == (poly.segments, poly.sample_levels)
    uv = np.random.default_rng(0).uniform(0, 1, (40, 2))
    for a, b in zip(rat.fitted, poly.fitted, strict=True):
        assert np.abs(a.evaluate(uv[:, 0], uv[:, 1]) - b.evaluate(uv[:, 0], uv[:, 1])).max() \
            < 1e-9


def test_bad_weights_are_refused():
    t = topology_from_faces(faces=CUBE_F)
    with pytest.raises(ParameterError, match="weights"):
        doo_sabin_limit_patches(t, CUBE_V, weights=np.r_[np.ones(7), -1.0])
    with pytest.raises(ParameterError, match="weights"):
        doo_sabin_limit_patches(t, CUBE_V, weights=np.ones(3))
