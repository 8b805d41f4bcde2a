"""Fitted Catmull-Clark patches (cgdsl.kernel.patches.fitting) on a closed pentagonal
prism (no tags): the tolerance is reached, checked against exact limit points that the
fitter does not produce (the limit masks of cgdsl.kernel.subdivision.limit at the
vertices of a deeper refinement, projected onto the patches), and the failure hint
names only what the cage has."""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.errors import GeometryError
from cgdsl.kernel.patches.fitting import catmull_clark_limit_patches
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


def test_pentagonal_prism_reaches_1e_4_against_exact_limit_points():
    t, V = pentagonal_prism()
    tol = 1e-4
    lp = catmull_clark_limit_patches(t, V, tol=tol)
    assert lp.max_deviation <= tol and len(lp.fitted) == 30
    # exact limit points at the vertices of 4 levels (limit masks), projected onto
    # the patches: each within tol of them (measured: 1.3e-7; the fitter's own measure,
    # point against point at equal parameters, includes the tangential drift)
    steps = refine_levels(t, "catmull-clark", 4, Tags())
    X = subdivide_points(steps, V)
    lim = limit_frames(steps[-1].topology, X).positions
    pr = project_to_patches(lim, list(lp.exact) + list(lp.fitted), samples=2)
    assert pr.distance.max() <= tol
    print(f"pentagonal prism: fitter {lp.max_deviation:.3g}, "
          f"independent {pr.distance.max():.3g} at tol {tol}")


def test_failure_hint_names_only_what_the_cage_has():
    t, V = pentagonal_prism()
    with pytest.raises(GeometryError) as err:
        catmull_clark_limit_patches(t, V, tol=1e-7, sample_levels=3, max_segments=4)
    msg = str(err.value)
    assert "12 extraordinary vertices (valence 3: 10, valence 5: 2)" in msg
    assert "corners tagged" not in msg and "semi-sharp" not in msg
