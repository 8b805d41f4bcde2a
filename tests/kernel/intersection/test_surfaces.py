"""intersect_surfaces (cgdsl.kernel.intersection.surfaces): a surface against itself.

Two equal surfaces (same degrees, knots, poles and weights) coincide at every parameter:
the answer is one overlap covering both domains, found without subdividing (the
subdivision of a surface against itself cut it to the leaf depth everywhere: millions of
leaf pairs and gigabytes before the overlap cells came back one by one).
"""

from __future__ import annotations

import numpy as np
import pytest
from isect_shapes import bump, sphere  # sibling helper

from cgdsl.kernel.bspline.splines import BSplineSurface
from cgdsl.kernel.intersection.surfaces import METHODS, intersect_surfaces, same_surface


def _copy(s: BSplineSurface, points: np.ndarray | None = None) -> BSplineSurface:
    return BSplineSurface(s.degree_u, s.degree_v, s.knots_u.copy(), s.knots_v.copy(),
                          s.points.copy() if points is None else points,
                          None if s.weights is None else s.weights.copy())


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("make", [bump, sphere])  # polynomial and rational
def test_a_surface_against_itself_is_one_whole_overlap(make, method: str) -> None:
    s = make()
    for other in (s, _copy(s)):
        res = intersect_surfaces(s, other, tol=1e-9, method=method)
        assert res.curves == () and len(res.tangent_points) == 0
        (u0, u1), (v0, v1) = s.domain
        assert res.overlaps == (((u0, u1, v0, v1), (u0, u1, v0, v1)),)
        # the overlap is real: points of one domain are points of the other
        u = np.linspace(u0, u1, 7)
        v = np.linspace(v0, v1, 7)
        np.testing.assert_array_equal(s.evaluate(u, v), other.evaluate(u, v))


def test_different_surfaces_are_not_the_same() -> None:
    s = bump()
    moved = _copy(s, s.points + np.array([0.0, 0.0, 1e-12]))
    assert same_surface(s, s) and same_surface(s, _copy(s))
    assert not same_surface(s, moved)
    assert not same_surface(s, sphere())
    if s.weights is None:
        w = np.ones(s.points.shape[:2])
        assert not same_surface(s, BSplineSurface(s.degree_u, s.degree_v, s.knots_u,
                                                  s.knots_v, s.points, w))
    # a crossing pair still goes to the intersection methods: the bump against a plane
    # through its flank has a curve and no overlap
    flat = _copy(s, s.points * np.array([1.0, 1.0, 0.0]) + np.array([0.0, 0.0, 0.1]))
    res = intersect_surfaces(s, flat, tol=1e-7)
    assert res.overlaps == () and len(res.curves) >= 1
    for c in res.curves:
        p1 = s.evaluate(c.params1[:, 0], c.params1[:, 1])
        assert np.abs(p1[:, 2] - 0.1).max() <= 1e-7
