"""Fitted Catmull-Clark patches (cgdsl.kernel.patches.fitting) on a closed pentagonal
prism (no tags): the tolerance is reached, checked against exact limit points that the
fitter does not produce (the limit masks of cgdsl.kernel.subdivision.limit at the
vertices of a deeper refinement, projected onto the patches), and the failure hint
names only what the cage has."""

from __future__ import annotations

import numpy as np

from cgdsl.kernel.patches.fitting import catmull_clark_limit_patches, fit_hint
from cgdsl.kernel.patches.projection import project_to_patches
from cgdsl.kernel.subdivision.limit import limit_frames
from cgdsl.kernel.subdivision.refine import Tags, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces


def pentagonal_prism():
    a = 2 * np.pi * np.arange(5) / 5
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    V = np.concatenate([np.c_[ring, np.zeros(5)], np.c_[ring, np.ones(5)]])
    F = [[4, 3, 2, 1, 0], [5, 6, 7, 8, 9]] + [
        [k, (k + 1) % 5, (k + 1) % 5 + 5, k + 5] for k in range(5)]
    return topology_from_faces(faces=F), V


def _limit_points(t, V, levels: int) -> np.ndarray:
    """Exact limit points (the limit masks) at the vertices of a refinement."""
    steps = refine_levels(t, "catmull-clark", levels, Tags())
    X = subdivide_points(steps, V)
    return limit_frames(steps[-1].topology, X).positions


def test_pentagonal_prism_reaches_1e_4_against_exact_limit_points():
    t, V = pentagonal_prism()
    tol = 1e-4
    lp = catmull_clark_limit_patches(t, V, tol=tol)
    assert lp.max_deviation <= tol and len(lp.fitted) == 30
    assert lp.max_normal_gap_deg <= 0.5  # G1 across the fitted boundaries, measured
    # exact limit points at the vertices of 4 levels, projected onto the patches
    lim = _limit_points(t, V, 4)
    pr = project_to_patches(lim, list(lp.exact) + list(lp.fitted), samples=2)
    assert pr.distance.max() <= tol
    print(f"pentagonal prism: fitter {lp.max_deviation:.3g}, "
          f"independent {pr.distance.max():.3g} at tol {tol}")


def test_pentagonal_prism_reaches_1e_5_of_its_diagonal_by_occt():
    """OCCT's own point projection onto the fitted B-spline surfaces."""
    from tests.kernel.patches.test_exact import occ_distance, occ_surface

    t, V = pentagonal_prism()
    tol = 1e-5 * float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    lp = catmull_clark_limit_patches(t, V, tol=tol)
    assert lp.max_deviation <= tol
    lim = _limit_points(t, V, 4)
    pick = np.random.default_rng(0).choice(len(lim), 150, replace=False)
    d = occ_distance([occ_surface(p) for p in lp.fitted], lim[pick])
    assert d.max() <= tol


def test_failure_hint_names_only_what_the_cage_has():
    t, V = pentagonal_prism()
    (step,) = refine_levels(t, "catmull-clark", 1, Tags())  # the fitter's base mesh
    hint = fit_hint(step.topology, None, None, None, None)
    assert "12 extraordinary vertices (valence 3: 10, valence 5: 2)" in hint
    assert "corners tagged" not in hint and "semi-sharp" not in hint
    # a corner tagged on smooth edges is named when the cage has one
    tagged = fit_hint(step.topology, None, None, np.array([0]), np.array([np.inf]))
    assert "1 sharp corners tagged on smooth edges" in tagged
