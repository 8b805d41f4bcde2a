"""linear_extrude / rotate_extrude: volumes by prism, frustum and Pappus formulas; profile
validation errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from cgdsl.errors import GeometryError
from cgdsl.geometry.extrude import check_profile, linear_extrude, rotate_extrude, signed_area
from cgdsl.model import Polygon, frozen_array


def poly(pts, closed=True):
    return Polygon(frozen_array(pts), closed)


L_SHAPE = [[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]]  # area 6, centroid x = 1.5


def _vol(s):
    m = trimesh.Trimesh(s.vertices, s.triangles, process=False)
    assert m.is_watertight and m.is_winding_consistent
    return m.volume


def test_linear_extrude_volume_is_area_times_height():
    assert _vol(linear_extrude(poly(L_SHAPE), 2.5)) == pytest.approx(15.0, rel=1e-12)
    # Clockwise input is accepted (reversed).
    assert _vol(linear_extrude(poly(L_SHAPE[::-1]), 1)) == pytest.approx(6.0, rel=1e-12)


def test_twist_keeps_volume_and_scale_gives_frustum():
    sq = poly([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    # Every horizontal section of a twisted extrusion is the turned square, so its volume
    # is A h; the triangulated side faces cut each twisted layer along a diagonal, an error
    # of first order in the slice angle: it must shrink ten-fold with ten times the slices.
    err90 = _vol(linear_extrude(sq, 3, twist=90, slices=90)) - 12.0
    err900 = _vol(linear_extrude(sq, 3, twist=90, slices=900)) - 12.0
    assert abs(err900) < 0.01
    assert abs(err900) == pytest.approx(abs(err90) / 10, rel=0.05)
    # Top scaled by s: frustum of similar sections, V = h/3 (A1 + A2 + sqrt(A1 A2)).
    s, h, a1 = 0.5, 2.0, 4.0
    a2 = a1 * s * s
    assert _vol(linear_extrude(sq, h, scale=s)) == pytest.approx(
        h / 3 * (a1 + a2 + math.sqrt(a1 * a2)), rel=1e-12)


def test_center_and_holes():
    outer = poly([[0, 0], [10, 0], [10, 10], [0, 10]])
    hole = poly([[3, 3], [7, 3], [7, 7], [3, 7]])
    s = linear_extrude([outer, hole], 2, center=True)
    assert _vol(s) == pytest.approx((100 - 16) * 2, rel=1e-12)
    assert s.vertices[:, 2].min() == pytest.approx(-1)


def test_rotate_extrude_volume_is_pappus():
    # Pappus: V = 2 pi x_c A for the revolved polygon; the n-gon revolution gives
    # n/2 sin(2 pi/n) / pi of that (every radius is scaled by the same chord factor).
    n = 360
    factor = n / 2 * math.sin(2 * math.pi / n) / math.pi
    moved = (np.array(L_SHAPE) + [2, 0]).tolist()
    v = _vol(rotate_extrude(poly(moved), fn=n))
    assert v == pytest.approx(2 * math.pi * 3.5 * 6 * factor, rel=1e-9)
    quarter = _vol(rotate_extrude(poly(moved), angle=90, fn=n))
    assert quarter == pytest.approx(v / 4, rel=1e-3)


def test_profile_touching_the_axis_is_fine():
    tri = poly([[0, 0], [2, 0], [0, 3]])  # a cone of radius 2, height 3
    assert _vol(rotate_extrude(tri, fn=400)) == pytest.approx(math.pi * 4 * 3 / 3, rel=1e-3)


@pytest.mark.parametrize(
    "profile, message",
    [
        (poly(L_SHAPE, closed=False), "closed"),
        (poly([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), "2D"),
        (poly([[0, 0], [1, 0]]), "at least 3"),
        (poly([[0, 0], [2, 0], [2, 2], [0, 2], [3, 1]]), "not simple"),
        (poly([[0, 0], [1, 1], [1, 0], [0, 1]]), "not simple: edge 0 .* edge 2"),
        (poly([[0, 0], [1, 0], [2, 0]]), "not simple|zero area"),
        (poly([[0, 0], [1, 0], [1, 0], [0, 1]]), "coincide"),
        (poly([[0, 0], [float("nan"), 0], [0, 1]]), "not finite"),
    ],
)
def test_bad_profiles(profile, message):
    with pytest.raises(GeometryError, match=message):
        check_profile(profile, "linear_extrude")


def test_rotate_extrude_refuses_crossing_the_axis_and_bad_angles():
    with pytest.raises(GeometryError, match="x = -1"):
        rotate_extrude(poly([[-1, 0], [2, 0], [2, 1]]))
    with pytest.raises(GeometryError, match="angle"):
        rotate_extrude(poly(L_SHAPE), angle=400)
    with pytest.raises(GeometryError, match="height"):
        linear_extrude(poly(L_SHAPE), -1)


def test_signed_area_orientation():
    assert signed_area(np.array(L_SHAPE, float)) == pytest.approx(6)
    assert signed_area(np.array(L_SHAPE[::-1], float)) == pytest.approx(-6)


def test_absurd_resolutions_are_refused():
    from cgdsl.errors import BudgetError

    t = np.linspace(0, 2 * np.pi, 20001)[:-1]
    circle = poly(np.column_stack([np.cos(t) + 2, np.sin(t)]))
    with pytest.raises(BudgetError, match="budget"):
        linear_extrude(circle, 1, twist=10, slices=100_000)
    with pytest.raises(BudgetError, match="budget"):
        rotate_extrude(circle, fn=100_000)


def test_offset_areas():
    from cgdsl.geometry.extrude import offset

    sq = poly([[0, 0], [4, 0], [4, 4], [0, 4]])

    def area(kw):
        (p,) = offset(sq, **kw)
        return signed_area(np.asarray(p.points))

    assert area({"delta": 1}) == pytest.approx(36, rel=1e-12)  # sharp corners
    assert area({"delta": -1}) == pytest.approx(4, rel=1e-12)
    # Round corners: the square, four 4 x 1 strips and a circle of radius 1 (inscribed
    # polygon of 360 sides at most 1e-4 below).
    assert area({"r": 1, "fn": 360}) == pytest.approx(32 + math.pi, rel=1e-5)
    # Chamfer: each corner cut at distance 1 from the corner along the bisector removes a
    # right triangle with legs 2 - sqrt(2).
    assert area({"delta": 1, "chamfer": True}) == pytest.approx(
        36 - 4 * (2 - math.sqrt(2)) ** 2 / 2, rel=1e-9)
    assert offset(sq, delta=-3) == []
    with pytest.raises(GeometryError, match="exactly one"):
        offset(sq, r=1, delta=1)
    # A frame: the outline grows, the hole shrinks.
    frame = [poly([[0, 0], [10, 0], [10, 10], [0, 10]]), poly([[3, 3], [7, 3], [7, 7], [3, 7]])]
    out = offset(frame, delta=1)
    areas = sorted(signed_area(np.asarray(p.points)) for p in out)
    assert areas == pytest.approx([-4, 144])


def test_grid_crossing_search_agrees_with_all_pairs():
    from cgdsl.geometry.extrude import first_crossing, first_crossing_bruteforce

    rng = np.random.default_rng(7)
    found = 0
    for trial in range(200):
        n = int(rng.integers(4, 40))
        if trial % 2:
            t = np.sort(rng.uniform(0, 2 * np.pi, n))
            r = rng.uniform(0.3, 1.5, n)
            p = np.column_stack([r * np.cos(t), r * np.sin(t)])  # star-shaped: simple
        else:
            p = rng.uniform(0, 1, (n, 2))  # random: usually crossing
        if trial % 5 == 0:
            p = np.round(p * 4) / 4  # touching and collinear cases
        p = p[np.any(p != np.roll(p, -1, axis=0), axis=1)]
        if len(p) < 4:
            continue
        expected = first_crossing_bruteforce(p)
        assert first_crossing(p) == expected
        found += expected is not None
    assert 50 < found < 190  # both outcomes exercised


def test_large_simple_profile_is_checked_exactly():
    t = np.linspace(0, 2 * np.pi, 100_001)[:-1]
    r = 1 + 0.2 * np.sin(7 * t)
    p = np.column_stack([r * np.cos(t), r * np.sin(t)])
    assert check_profile(poly(p), "x").shape == (100_000, 2)
    bad = p.copy()
    bad[[50_000, 50_001]] = bad[[50_001, 50_000]]  # swap two neighbours: a tiny bow tie
    with pytest.raises(GeometryError, match="edge 49999 .* touches edge 50001"):
        check_profile(poly(bad), "x")


def test_crowded_large_profiles_fall_back_to_the_area_test(monkeypatch):
    # Long spikes all crowd the grid cells near the centre; with the limits lowered the
    # small star takes the path a huge one would: too many candidate pairs and too many
    # edges for the all-pairs test, so the area comparison decides.
    from cgdsl.geometry import extrude

    monkeypatch.setattr(extrude, "_MAX_GRID_PAIRS", 100)
    monkeypatch.setattr(extrude, "_PAIRWISE_LIMIT", 50)
    n = 400
    t = 2 * np.pi * np.arange(n) / n
    r = np.where(np.arange(n) % 2 == 0, 1.0, 0.05)
    star = np.column_stack([r * np.cos(t), r * np.sin(t)])
    with pytest.raises(extrude._Crowded):
        extrude.first_crossing(star)
    assert len(check_profile(poly(star), "x")) == n
    crossed = star.copy()
    crossed[[0, n // 2]] = crossed[[n // 2, 0]]  # two far spikes swapped: edges cross
    with pytest.raises(GeometryError, match="crosses itself"):
        check_profile(poly(crossed), "x")


def test_twist_turns_clockwise_as_openscad_does(tmp_path):
    """An off-centre square twisted by 90 degrees ends where OpenSCAD's own export puts it
    (clockwise seen from +z: the top's centre at (0, -1.5)); analytic without OpenSCAD."""
    import shutil
    import subprocess

    sq = Polygon(points=frozen_array([[1.0, -0.5], [2.0, -0.5], [2.0, 0.5], [1.0, 0.5]]),
                 closed=True)
    s = linear_extrude(sq, 1.0, twist=90, slices=10)
    top = s.vertices[np.isclose(s.vertices[:, 2], 1.0)]
    assert np.allclose(top.mean(axis=0), [0.0, -1.5, 1.0], atol=1e-9)
    if shutil.which("openscad") is None:
        return  # the analytic fact above is the test; OpenSCAD's agreement is checked where present
    scad = tmp_path / "tw.scad"
    scad.write_text("linear_extrude(height=1, twist=90, slices=10) "
                    "translate([1.5,0]) square(1, center=true);\n")
    subprocess.run(["openscad", "-o", str(tmp_path / "tw.stl"), str(scad)], check=True,
                   capture_output=True, timeout=120)
    ref = trimesh.load(tmp_path / "tw.stl").vertices
    ref_top = ref[np.isclose(ref[:, 2], 1.0)]
    assert np.allclose(np.sort(top[:, :2], axis=0), np.sort(ref_top[:, :2], axis=0), atol=1e-5)
