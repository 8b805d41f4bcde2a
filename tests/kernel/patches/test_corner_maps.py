"""Corner parameter maps (cgdsl.kernel.patches.corner_maps): the properties the fitter
relies on, checked directly."""

from __future__ import annotations

import numpy as np

from cgdsl.kernel.patches.corner_maps import corner_exponents, face_map, side_map
from cgdsl.kernel.subdivision.limit import subdominant_eigenvalue


def test_side_map_is_monotone_and_reversal_symmetric():
    s = np.linspace(0, 1, 1001)
    for a, b in [(0.86, 1.0), (0.86, 0.7), (1.0, 0.75)]:
        g, dg = side_map(s, a, b)
        assert g[0] == 0.0 and g[-1] == 1.0 and (np.diff(g) > 0).all()
        assert (dg[1:-1] > 0).all()
        g2, _ = side_map(1 - s, b, a)
        np.testing.assert_allclose(g2, 1 - g, atol=1e-15)
        # s^a at the start: the singular speed taken out
        np.testing.assert_allclose(g[1:5], s[1:5] ** a, rtol=1e-3)
        # the derivative is the derivative
        mid = slice(10, -10)
        np.testing.assert_allclose(dg[mid], np.gradient(g, s)[mid], rtol=1e-3)


def test_face_map_keeps_every_side_on_itself():
    a4 = np.array([0.86, 1.0, 0.75, 1.0])
    s = np.linspace(0, 1, 33)
    z, o = np.zeros_like(s), np.ones_like(s)
    for U, V, fixed, which in [(s, z, 1, 0.0), (o, s, 0, 1.0), (s, o, 1, 1.0), (z, s, 0, 0.0)]:
        Up, Vp, _ = face_map(a4, U, V)
        assert ((Vp if fixed else Up) == which).all()
    # the corner map of the v = 0 side is side_map of its two corners
    Up, _, _ = face_map(a4, s, z)
    np.testing.assert_allclose(Up, side_map(s, 0.86, 1.0)[0], atol=1e-15)


def test_exponents_only_for_infinite_speed():
    val = np.array([3, 4, 5, 6, 5])
    smooth = np.array([True, True, True, True, False])
    a = corner_exponents(val, smooth, subdominant_eigenvalue)
    assert a[0] == 1.0 and a[1] == 1.0 and a[4] == 1.0
    lam5 = subdominant_eigenvalue(5)
    np.testing.assert_allclose(a[2], np.log2(1 / lam5))
    assert a[3] < a[2] < 1.0
