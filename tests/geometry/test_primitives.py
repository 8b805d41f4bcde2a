"""Primitives: closed, outward, Euler characteristic, exact polygonal volumes, OpenSCAD's
fragment rule, side strips of bounded aspect, and refusal of bad sizes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from cgdsl.errors import BudgetError, GeometryError
from cgdsl.geometry import primitives as P


def _tm(s):
    return trimesh.Trimesh(s.vertices, s.triangles, process=False)


def _euler(s) -> int:
    t = s.triangles
    e = np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1),
                  axis=0)
    return len(s.vertices) - len(e) + len(t)


@pytest.mark.parametrize(
    "solid, genus",
    [
        (P.box((1, 2, 3)), 0),
        (P.sphere(2, fn=24), 0),
        (P.cylinder(h=5, r=1, fn=20), 0),
        (P.cone(h=3, r1=1, r2=0, fn=20), 0),
        (P.cylinder(h=2, r1=0, r2=1, fn=16), 0),
        (P.torus(3, 1, fn=24), 1),
    ],
)
def test_closed_outward_and_euler(solid, genus):
    m = _tm(solid)
    assert solid.closed
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume > 0  # outward orientation
    assert _euler(solid) == 2 - 2 * genus
    assert solid.node is not None and solid.node.kind == "primitive"


def test_box_volume_and_centering():
    b = P.box((2, 3, 4), center=True)
    assert _tm(b).volume == pytest.approx(24.0, rel=1e-12)
    np.testing.assert_allclose(b.vertices.min(axis=0), [-1, -1.5, -2])
    np.testing.assert_allclose(P.box(2).vertices.min(axis=0), [0, 0, 0])


@pytest.mark.parametrize("n", [3, 7, 32])
def test_cylinder_volume_is_the_prism_volume(n):
    # An n-gon prism inscribed in radius r: area n/2 r^2 sin(2 pi/n), whatever the stacks.
    r, h = 1.5, 4.0
    for split in (True, False):
        c = P.cylinder(h=h, r=r, fn=n, split_sides=split)
        assert _tm(c).volume == pytest.approx(h * n / 2 * r * r * math.sin(2 * math.pi / n),
                                              rel=1e-12)


def test_cone_volume_is_the_pyramid_volume():
    n, r, h = 12, 2.0, 3.0
    c = P.cone(h=h, r1=r, r2=0, fn=n)
    assert _tm(c).volume == pytest.approx(h / 3 * n / 2 * r * r * math.sin(2 * math.pi / n),
                                          rel=1e-12)


def test_sphere_and_torus_converge_to_analytic_volume():
    assert _tm(P.sphere(1, fn=256)).volume == pytest.approx(4 / 3 * math.pi, rel=1e-3)
    assert _tm(P.torus(2, 0.5, fn=256, fn_minor=128)).volume == pytest.approx(
        2 * math.pi**2 * 2 * 0.25, rel=1e-3)
    # Every vertex on the analytic surface.
    s = P.sphere(3, fn=40)
    np.testing.assert_allclose(np.linalg.norm(s.vertices, axis=1), 3.0, rtol=1e-12)


def test_centered_cylinder_spans_minus_half_to_half():
    c = P.cylinder(h=4, r=1, center=True, fn=8)
    assert c.vertices[:, 2].min() == pytest.approx(-2)
    assert c.vertices[:, 2].max() == pytest.approx(2)


@pytest.mark.parametrize(
    "r, fn, fa, fs, expected",
    [
        (10, 0, 12, 2, 30),  # 360/12 = 30 < 2 pi 10 / 2 = 31.4
        (1, 0, 12, 2, 5),  # 2 pi / 2 = 3.14 -> at least 5
        (5, 0, 12, 2, 16),  # ceil(15.7)
        (5, 0, 6, 0.5, 60),
        (5, 17, 12, 2, 17),  # fn wins
        (0, 0, 12, 2, 3),
    ],
)
def test_fragments_follow_openscad(r, fn, fa, fs, expected):
    assert P.fragments(r, fn, fa, fs) == expected


def _aspect(s, mask):
    p = s.vertices[s.triangles[mask]]
    edges = np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2)
    return edges.max(axis=1) / edges.min(axis=1)


def test_split_sides_have_bounded_aspect():
    # The side triangles of a tall thin cylinder are slivers unless split along z: then
    # no side triangle is longer than SIDE_ASPECT chords (its longest edge is the
    # diagonal: sqrt(aspect^2 + 1) chords at most).
    split = P.cylinder(h=30, r=0.8, fn=32)
    plain = P.cylinder(h=30, r=0.8, fn=32, split_sides=False)
    longest = math.hypot(P.SIDE_ASPECT, 1.0)
    for s, bound in ((split, longest), (plain, None)):
        z = s.vertices[s.triangles][:, :, 2]
        side = np.ptp(z, axis=1) > 0
        worst = _aspect(s, side).max()
        if bound is None:
            assert worst > 100
        else:
            assert worst <= bound + 1e-9
    chord = 2 * 0.8 * math.sin(math.pi / 32)
    rings = len(np.unique(np.round(split.vertices[:, 2], 9)))
    assert rings == math.ceil(30 / (P.SIDE_ASPECT * chord)) + 1


@pytest.mark.parametrize(
    "make",
    [
        lambda: P.sphere(-1),
        lambda: P.sphere(float("nan")),
        lambda: P.cylinder(h=0, r=1),
        lambda: P.cylinder(h=1, r1=0, r2=0),
        lambda: P.torus(1, 2),
        lambda: P.box((1, 0, 1)),
        lambda: P.sphere(1, fn=2.5),
        lambda: P.sphere(1, fa=0),
    ],
)
def test_bad_sizes_are_geometry_errors(make):
    with pytest.raises(GeometryError):
        make()


def test_absurd_resolution_is_refused_before_allocating():
    with pytest.raises(BudgetError, match="budget"):
        P.sphere(1, fn=20000)
    with pytest.raises(GeometryError):
        P.sphere(1, fn=10**9)


def test_a_very_long_cylinder_keeps_a_bounded_side() -> None:
    # a 1e9 mm rod split every 8 chords had 6.4 M side triangles (issue 11): capped
    primitives = P

    n = 32
    rod = primitives.cylinder(h=1e9, r=1.0, fn=n)
    assert len(rod.triangles) <= primitives.SIDE_MAX_TRIANGLES + 4 * n
    prism = 0.5 * n * math.sin(2 * math.pi / n) * 1e9  # the inscribed n-gon times h
    v, t = rod.vertices, rod.triangles
    volume = np.einsum("ij,ij->i", v[t[:, 0]], np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6
    assert volume == pytest.approx(prism, rel=1e-9)
