"""Patch pairs (cgdsl/kernel/intersection/patch_pairs.py): the box sweep equals the brute
force, and the pair budget counts only overlapping pairs, so large nets intersect.

Independent facts: a brute-force n1 x n2 box test; for two height fields on the same
pole grid and knots (the same x(u), y(v)), the intersection curves are the zero set of
z1 - z2 over the shared (u, v) square, whose components number (sign regions - 1) on a
fine grid evaluated by scipy; OCCT measures the distance of our points to both surfaces.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from isect_shapes import height_field, occ_distance_to_surface, occ_surface  # noqa: E402

from cgdsl.errors import BudgetError  # noqa: E402
from cgdsl.kernel.bspline.splines import BSplineSurface  # noqa: E402
from cgdsl.kernel.intersection.patch_pairs import (  # noqa: E402
    boxes_overlap,
    overlapping_pairs,
)
from cgdsl.kernel.intersection.surfaces import intersect_surfaces  # noqa: E402


def _boxes(rng: np.random.Generator, n: int, flat_axis: int | None = None) -> np.ndarray:
    lo = rng.uniform(0, 10, (n, 3))
    size = rng.exponential(0.4, (n, 3))
    if flat_axis is not None:  # all in one plane (flat patches of one height field)
        lo[:, flat_axis] = 5.0
        size[:, flat_axis] = 0.0
    return np.stack([lo, lo + size], axis=1)


@pytest.mark.parametrize("seed, pad, flat", [(0, 0.0, None), (1, 0.05, None), (2, 0.3, 0),
                                             (3, 0.0, 2)])
def test_sweep_equals_brute_force(seed: int, pad: float, flat: int | None,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    from cgdsl.kernel.intersection import patch_pairs

    monkeypatch.setattr(patch_pairs, "SWEEP_CHUNK", 257)  # many chunks
    rng = np.random.default_rng(seed)
    b1, b2 = _boxes(rng, 700, flat), _boxes(rng, 500, flat)
    i, j = np.meshgrid(np.arange(700), np.arange(500), indexing="ij")
    i, j = i.ravel(), j.ravel()
    keep = boxes_overlap(b1[i], b2[j], pad)
    brute = np.stack([i[keep], j[keep]], axis=1)
    got = overlapping_pairs(b1, b2, pad)
    assert len(brute) > 100
    np.testing.assert_array_equal(got, brute)  # same pairs, same (i, j) order


def test_budget_counts_overlapping_pairs_only() -> None:
    rng = np.random.default_rng(4)
    b1, b2 = _boxes(rng, 300), _boxes(rng, 300)
    n = len(overlapping_pairs(b1, b2, 0.0))
    assert n < 300 * 300 // 10
    assert len(overlapping_pairs(b1, b2, 0.0, limit=n)) == n
    with pytest.raises(BudgetError):
        overlapping_pairs(b1, b2, 0.0, limit=n - 1)
    assert overlapping_pairs(b1[:0], b2, 0.0).shape == (0, 2)


def _zero_set_components(a: BSplineSurface, b: BSplineSurface, n: int = 1201) -> int:
    """Components of {z_a = z_b} over [0, 1]^2: sign regions - 1 (their adjacency is a
    tree on a square, one curve per edge), on an n x n grid evaluated by scipy."""
    from scipy import ndimage
    from scipy.interpolate import BSpline

    g = np.linspace(0.0, 1.0, n)

    def z(s: BSplineSurface) -> np.ndarray:
        bu = BSpline.design_matrix(g, np.asarray(s.knots_u), 3).toarray()
        bv = BSpline.design_matrix(g, np.asarray(s.knots_v), 3).toarray()
        return bu @ np.asarray(s.points)[..., 2] @ bv.T

    d = z(a) - z(b)
    return ndimage.label(d > 0)[1] + ndimage.label(d < 0)[1] - 1


@pytest.mark.parametrize("n", [48, 64])
def test_large_nets_intersect_with_the_right_curve_count(n: int) -> None:
    # 45 x 45 and 61 x 61 Bezier patches per surface: 4.1 M and 13.8 M pairs before any
    # culling, which the budget (2 M) used to refuse outright
    rng = np.random.default_rng(2026)
    a = height_field(rng, n, 0.02)
    b = height_field(rng, n, 0.02, tilt=(0.4, -0.25), offset=-0.05)
    tol = 1e-6
    res = intersect_surfaces(a, b, tol)
    expected = _zero_set_components(a, b)
    assert expected >= 2
    assert len(res.curves) == expected
    pts = np.concatenate([c.points[:: max(1, len(c.points) // 15)] for c in res.curves])
    assert occ_distance_to_surface(a, pts).max() < 10 * tol
    assert occ_distance_to_surface(b, pts).max() < 10 * tol


@pytest.mark.parametrize("n, grid", [(64, 1201), (128, 2401)])
def test_large_wavy_nets_are_not_refused(n: int, grid: int) -> None:
    # Amplitude 0.08 (bench/bench_queries.py's nets): leaves of ~1e-3 that were padded by
    # the flatness (~3e-3) paired every leaf with its neighbours' neighbours, > 2 M pairs
    # at level 4, a BudgetError. The grid resolves the 128 x 128 curves at 2401^2 (1201^2
    # merges two of them: 225 regions - 1 vs 224 at 2401^2 and 3601^2).
    rng = np.random.default_rng(2026)
    a = height_field(rng, n, 0.08)
    b = height_field(rng, n, 0.08, tilt=(0.4, -0.25), offset=-0.05)
    tol = 1e-6
    res = intersect_surfaces(a, b, tol)
    expected = _zero_set_components(a, b, grid)
    assert expected >= 50
    assert len(res.curves) == expected
    # On surfaces this wavy OCCT's projection (GeomAPI_ProjectPointOnSurf) misses the
    # nearest foot for a few points (0.06 reported for points 1e-17 off by both
    # evaluators), so the distance bound is taken from OCCT's own evaluation at our
    # parameters: |S(u, v) - p| >= the distance of p to S.
    for c in res.curves:
        k = slice(None, None, max(1, len(c.points) // 8))
        assert _occ_value_distance(a, c.params1[k], c.points[k]).max() < 10 * tol
        assert _occ_value_distance(b, c.params2[k], c.points[k]).max() < 10 * tol


def _occ_value_distance(s: BSplineSurface, uv: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """|S(u, v) - p| with S evaluated by OCCT (an upper bound of the distance to S)."""
    surf = occ_surface(s)
    out = []
    for (u, v), p in zip(uv, pts):
        q = surf.Value(float(u), float(v))
        out.append(np.linalg.norm(np.array([q.X(), q.Y(), q.Z()]) - p))
    return np.array(out)


def test_apart_mask_thins_from_the_last_kept_point() -> None:
    from cgdsl.kernel.intersection.patch_pairs import apart_mask

    pts = np.stack([np.arange(101) * 0.01, np.zeros(101), np.zeros(101)], axis=1)
    keep = apart_mask(pts, 0.035)  # points 0.01 apart: every 4th one stays
    np.testing.assert_array_equal(np.flatnonzero(keep), np.arange(0, 101, 4))
    assert apart_mask(pts, 0.005).all()


def _occ_lines(a: BSplineSurface, b: BSplineSurface) -> list[np.ndarray]:
    from isect_shapes import occ_surface
    from OCP.GeomAPI import GeomAPI_IntSS

    inter = GeomAPI_IntSS(occ_surface(a), occ_surface(b), 1e-7)
    lines = []
    for k in range(1, inter.NbLines() + 1):
        c = inter.Line(k)
        ts = np.linspace(c.FirstParameter(), c.LastParameter(), 2000)
        lines.append(np.array([[p.X(), p.Y(), p.Z()] for p in map(c.Value, ts)]))
    return lines


@pytest.mark.parametrize("method", ["subdivision", "affine-frame", "difference"])
def test_coarse_tol_keeps_loops_and_chords_on_the_curve(method: str) -> None:
    # At tol 1e-3 the curve nodes (spaced ~1e-3 on the leaf grid) were dropped as
    # "duplicates" of their predecessor all along each curve: two loops came back as single
    # points and a 2.45-long curve as 7 chords (total 1.47 of 3.13).
    rng = np.random.default_rng(0)
    a = height_field(rng, 16, 0.1)
    b = height_field(rng, 16, 0.1, tilt=(0.4, -0.25), offset=-0.05)
    tol = 1e-3
    res = intersect_surfaces(a, b, tol, method=method)
    occ = _occ_lines(a, b)
    assert len(res.curves) == len(occ) == _zero_set_components(a, b) == 4

    def length(p: np.ndarray, closed: bool) -> float:
        q = np.vstack([p, p[:1]]) if closed else p
        return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())

    ours = sum(length(c.points, c.closed) for c in res.curves)
    theirs = sum(length(L, False) for L in occ)
    assert abs(ours - theirs) <= 0.01 * theirs
    assert all(len(c.points) >= 8 for c in res.curves)
    mids = np.concatenate([0.5 * (c.points + np.roll(c.points, -1, axis=0))[: len(c.points)
                                                                            - (not c.closed)]
                           for c in res.curves])[::3]
    assert occ_distance_to_surface(a, mids).max() <= tol
    assert occ_distance_to_surface(b, mids).max() <= tol
