"""linear_extrude and rotate_extrude of closed 2D profiles, through manifold3d.

Profiles are validated first (2D, closed, at least 3 finite points, non-zero area, simple:
no two non-adjacent edges touch), so a self-crossing cut curve is reported with the two
edges that cross instead of a silently repaired solid. A list of polygons is a profile
with holes (even-odd fill: every polygon inside another is a hole).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import manifold3d
import numpy as np

from cgdsl.errors import BudgetError, GeometryError
from cgdsl.geometry.boolean_cost import check_cost
from cgdsl.geometry.booleans import from_manifold
from cgdsl.geometry.manifold_compat import MANIFOLD_ERRORS, error_name, even_odd_section, revolve
from cgdsl.geometry.meshes import check_triangle_budget
from cgdsl.geometry.primitives import DEFAULT_FA, DEFAULT_FS, fragments
from cgdsl.model import Node, Polygon, frozen_array

__all__ = [
    "check_profile",
    "linear_extrude",
    "offset",
    "profile_boolean",
    "rotate_extrude",
    "signed_area",
]

# When edges crowd into so few grid cells that the exact simplicity test would need more
# than _MAX_GRID_PAIRS candidate pairs, profiles of up to _PAIRWISE_LIMIT edges are tested
# pair by pair in chunks, larger ones by comparing areas.
_PAIRWISE_LIMIT = 20_000
# Most profile points linear_extrude gives manifold3d (see linear_extrude).
MAX_EXTRUDE_POINTS = 40_000
_MAX_GRID_PAIRS = 20_000_000


def signed_area(points: np.ndarray) -> float:
    """Shoelace area: positive for counter-clockwise polygons."""
    x, y = points[:, 0], points[:, 1]
    with np.errstate(over="ignore", invalid="ignore"):  # callers check the result is finite
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


class _Crowded(Exception):
    """The exact simplicity test would need too many edge pairs."""


def _orient(p1: np.ndarray, p2: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Sign of the turn p1 -> p2 -> q (+1 left, -1 right, 0 collinear), row-wise."""
    return np.sign(
        (p2[..., 0] - p1[..., 0]) * (q[..., 1] - p1[..., 1])
        - (p2[..., 1] - p1[..., 1]) * (q[..., 0] - p1[..., 0])
    )


def _on_segment(s0: np.ndarray, s1: np.ndarray, q: np.ndarray) -> np.ndarray:
    return (
        (_orient(s0, s1, q) == 0)
        & (np.minimum(s0, s1) <= q).all(-1)
        & (q <= np.maximum(s0, s1)).all(-1)
    )


def _segments_touch(a: np.ndarray, b: np.ndarray, ii: np.ndarray, jj: np.ndarray) -> np.ndarray:
    """Mask of the pairs (ii[k], jj[k]) of segments a[i]-b[i] that cross or touch."""
    a1, b1, a2, b2 = a[ii], b[ii], a[jj], b[jj]
    d1, d2 = _orient(a2, b2, a1), _orient(a2, b2, b1)
    d3, d4 = _orient(a1, b1, a2), _orient(a1, b1, b2)
    hit = (d1 * d2 < 0) & (d3 * d4 < 0)
    # Touching or collinear overlap: an end point lies on the other segment.
    t = np.flatnonzero((d1 == 0) | (d2 == 0) | (d3 == 0) | (d4 == 0))
    if len(t):
        hit[t] |= (
            _on_segment(a2[t], b2[t], a1[t])
            | _on_segment(a2[t], b2[t], b1[t])
            | _on_segment(a1[t], b1[t], a2[t])
            | _on_segment(a1[t], b1[t], b2[t])
        )
    return hit


def _non_adjacent(ii: np.ndarray, jj: np.ndarray, n: int) -> np.ndarray:
    """Pairs i < j of edges that share no vertex (j > i + 1, not the closing pair)."""
    return (jj > ii + 1) & ~((ii == 0) & (jj == n - 1))


def first_crossing_bruteforce(p: np.ndarray) -> tuple[int, int] | None:
    """All pairs, in row chunks: the reference for :func:`first_crossing`."""
    n = len(p)
    a, b = p, np.roll(p, -1, axis=0)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    chunk = max(1, 4_000_000 // n)
    for start in range(0, n, chunk):
        i = np.arange(start, min(start + chunk, n))[:, None]
        j = np.arange(n)[None, :]
        box = (
            (lo[i, 0] <= hi[j, 0])
            & (lo[j, 0] <= hi[i, 0])
            & (lo[i, 1] <= hi[j, 1])
            & (lo[j, 1] <= hi[i, 1])
        )
        ii, jj = np.nonzero(_non_adjacent(i, j, n) & box)
        ii = ii + start
        hit = np.flatnonzero(_segments_touch(a, b, ii, jj))
        if len(hit):
            return int(ii[hit[0]]), int(jj[hit[0]])
    return None


def first_crossing(p: np.ndarray) -> tuple[int, int] | None:
    """The first pair (lexicographically) of non-adjacent edges (i, j), i < j, of the
    closed polygon ``p`` that cross or touch, or None.

    Candidates come from a uniform grid (cell = the median edge extent): each edge is
    listed in the cells its bounding box covers, and only edges sharing a cell are
    tested, so the cost is ~linear for curves of evenly spaced points instead of N^2.
    """
    n = len(p)
    a, b = p, np.roll(p, -1, axis=0)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    extent = (hi - lo).max(axis=1)
    cell = float(np.median(extent))
    span = float((hi.max(axis=0) - lo.min(axis=0)).max())
    if not cell > 0:
        cell = span / max(n, 1) or 1.0
    # at most a million cells per axis: cell indices of a profile spanning 1e20 with mm
    # edges overflowed int64 (negative repeats: an internal error)
    cell = max(cell, span / 1e6)
    for _ in range(60):
        c0 = np.floor((lo - lo.min(axis=0)) / cell).astype(np.int64)
        c1 = np.floor((hi - lo.min(axis=0)) / cell).astype(np.int64)
        per_edge = (c1[:, 0] - c0[:, 0] + 1) * (c1[:, 1] - c0[:, 1] + 1)
        if int(per_edge.sum()) <= 16 * n:
            break
        cell *= 2.0  # a few long edges cover too many cells: coarsen the grid
    # (edge, cell) incidences, vectorized: edge e covers per_edge[e] cells row by row.
    edge = np.repeat(np.arange(n), per_edge)
    local = np.arange(int(per_edge.sum())) - np.repeat(np.cumsum(per_edge) - per_edge, per_edge)
    width = (c1[:, 0] - c0[:, 0] + 1)[edge]
    cx = c0[edge, 0] + local % width
    cy = c0[edge, 1] + local // width
    ny = int(c1[:, 1].max()) + 1
    key = cx * ny + cy
    order = np.lexsort((edge, key))
    key, edge = key[order], edge[order]
    starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    sizes = np.diff(np.concatenate([starts, [len(key)]]))
    # Every pair inside each cell: element at position q pairs with q+1 .. end of its cell.
    group_end = np.repeat(starts + sizes, sizes)
    pos = np.arange(len(key))
    partners = group_end - pos - 1
    if int(partners.sum()) > _MAX_GRID_PAIRS:
        # Edges crowd into a few cells (a star of long spikes...): all pairs, in chunks,
        # while that is affordable.
        if n <= _PAIRWISE_LIMIT:
            return first_crossing_bruteforce(p)
        raise _Crowded
    first = np.repeat(pos, partners)
    second = (
        first
        + 1
        + (np.arange(int(partners.sum())) - np.repeat(np.cumsum(partners) - partners, partners))
    )
    ii, jj = edge[first], edge[second]
    ii, jj = np.minimum(ii, jj), np.maximum(ii, jj)
    pair = np.unique(ii * n + jj)
    ii, jj = pair // n, pair % n
    keep = _non_adjacent(ii, jj, n)
    ii, jj = ii[keep], jj[keep]
    box = (
        (lo[ii, 0] <= hi[jj, 0])
        & (lo[jj, 0] <= hi[ii, 0])
        & (lo[ii, 1] <= hi[jj, 1])
        & (lo[jj, 1] <= hi[ii, 1])
    )
    ii, jj = ii[box], jj[box]
    hit = np.flatnonzero(_segments_touch(a, b, ii, jj))
    if len(hit) == 0:
        return None
    # Pairs are sorted by i * n + j already: the first hit is the lexicographic minimum.
    return int(ii[hit[0]]), int(jj[hit[0]])


def check_profile(poly: object, what: str) -> np.ndarray:
    """Validated (N, 2) points of a closed simple 2D polygon, counter-clockwise.

    Raises:
        GeometryError: naming what is wrong (open, 3D, too few points, non-finite vertex,
            zero area, the two edges that cross).
    """
    if not isinstance(poly, Polygon):
        raise GeometryError(f"{what}: the profile must be a polygon, got {type(poly).__name__}")
    p = np.asarray(poly.points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise GeometryError(
            f"{what}: the profile must be 2D, got points of dimension {p.shape[-1]}"
        )
    if not poly.closed:
        raise GeometryError(f"{what}: the profile must be a closed polygon (it is open)")
    bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
    if len(bad):
        raise GeometryError(
            f"{what}: profile vertex {int(bad[0])} is not finite: {p[bad[0]].tolist()}"
        )
    # A repeated closing point (last == first) is a common way of writing a closed polygon.
    if len(p) > 1 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    if len(p) < 3:
        raise GeometryError(f"{what}: the profile needs at least 3 points, got {len(p)}")
    same = np.flatnonzero((p == np.roll(p, -1, axis=0)).all(axis=1))
    if len(same):
        raise GeometryError(
            f"{what}: profile vertices {int(same[0])} and {int((same[0] + 1) % len(p))} coincide"
        )
    area = signed_area(p)
    if not math.isfinite(area):
        raise GeometryError(
            f"{what}: the profile's coordinates are too large (up to "
            f"{float(np.abs(p).max()):g}): its area overflows")
    try:
        crossing = first_crossing(p)
        if crossing is not None:
            i, j = crossing
            raise GeometryError(
                f"{what}: the profile is not simple: edge {i} ({i}-{(i + 1) % len(p)}) "
                f"touches edge {j} ({j}-{(j + 1) % len(p)})"
            )
    except _Crowded:
        # Area test: manifold3d's positive-fill union equals the shoelace area only for a
        # simple polygon (a figure-eight or a loop changes one and not the other).
        cs = manifold3d.CrossSection([p if area > 0 else p[::-1]])
        # (clipper rounds coordinates to ~1e-8 of the size: allow 1e-6 relative)
        if not math.isclose(cs.area(), abs(area), rel_tol=1e-6):
            raise GeometryError(f"{what}: the profile is not simple (it crosses itself)") from None
    scale = float(np.ptp(p, axis=0).max())
    if abs(area) <= 1e-12 * scale * scale:
        raise GeometryError(f"{what}: the profile has zero area")
    return p if area > 0 else p[::-1].copy()


def _point_count(profile: object) -> int:
    polys = profile if isinstance(profile, (list, tuple)) else [profile]
    return sum(len(getattr(q, "points", ())) for q in polys)


def _max_x(profile: object) -> float:
    polys = profile if isinstance(profile, (list, tuple)) else [profile]
    xs = [float(np.max(q.points[:, 0])) for q in polys if isinstance(q, Polygon) and len(q.points)]
    return max([x for x in xs if math.isfinite(x)] or [0.0])


def _profile_set(profile: Polygon | Sequence[Polygon], what: str) -> tuple[list[np.ndarray], tuple]:
    polys = list(profile) if isinstance(profile, (list, tuple)) else [profile]
    if not polys:
        raise GeometryError(f"{what}: no profile given")
    return [check_profile(q, what) for q in polys], tuple(polys)


def linear_extrude(
    profile: Polygon | Sequence[Polygon],
    height: float,
    center: bool = False,
    twist: float = 0.0,
    scale: float | Sequence[float] = 1.0,
    slices: int = 0,
) -> object:
    """Extrude a closed 2D profile along +z (z in [0, height], or centred).

    ``twist`` (degrees) turns the top clockwise seen from above (+z), as OpenSCAD does,
    ``scale`` scales the top,
    ``slices`` inserts intermediate copies (default: one per 5 degrees of twist).
    """
    h = float(height)
    if not math.isfinite(h) or h <= 0:
        raise GeometryError(f"linear_extrude: height must be a finite number > 0, got {height}")
    sc = np.broadcast_to(np.asarray(scale, dtype=np.float64), (2,))
    if not np.isfinite(sc).all() or (sc < 0).any():
        raise GeometryError(f"linear_extrude: scale must be >= 0, got {sc.tolist()}")
    if not math.isfinite(twist):
        raise GeometryError(f"linear_extrude: twist must be finite, got {twist}")
    if slices < 0 or slices > 100_000:
        raise GeometryError(f"linear_extrude: slices must be in 0..100000, got {slices}")
    if slices == 0 and twist:
        slices = max(1, math.ceil(abs(twist) / 5.0))
    # The budget first: validating a huge profile is itself O(N^2).
    check_triangle_budget(2 * _point_count(profile) * (int(slices) + 2), "this linear_extrude")
    # manifold3d builds it: its memory, like a boolean's, is checked before the call
    check_cost("linear_extrude", [2 * _point_count(profile) * (int(slices) + 2)])
    if _point_count(profile) > MAX_EXTRUDE_POINTS:
        # manifold3d triangulates the caps in time that grows ~n^2.7 on dense outlines
        # (20,000 points 1.2 s, 40,000 7.6 s, 114,685 over 2 min, holding the GIL)
        raise BudgetError(
            f"linear_extrude: the profile has {_point_count(profile):,} points, more than "
            f"the {MAX_EXTRUDE_POINTS:,} an extrusion takes; use a larger tol or fewer levels")
    pts, polys = _profile_set(profile, "linear_extrude")
    cs = even_odd_section(pts)
    try:
        # manifold3d turns counter-clockwise for a positive angle, OpenSCAD clockwise
        m = manifold3d.Manifold.extrude(
            cs, h, int(slices), -float(twist), (float(sc[0]), float(sc[1]))
        )
    except MANIFOLD_ERRORS as exc:
        raise GeometryError(f"linear_extrude failed in manifold3d: {error_name(exc)}") from None
    if center:
        m = m.translate((0.0, 0.0, -h / 2.0))
    node = Node(
        "extrude",
        {
            "profile": polys[0] if len(polys) == 1 else polys,
            "height": h,
            "center": bool(center),
            "twist": float(twist),
            "scale": (float(sc[0]), float(sc[1])),
        },
    )
    return from_manifold(m, node)


def rotate_extrude(
    profile: Polygon | Sequence[Polygon],
    angle: float = 360.0,
    fn: float = 0,
    fa: float = DEFAULT_FA,
    fs: float = DEFAULT_FS,
) -> object:
    """Revolve a closed 2D profile in the half-plane x >= 0 about the z axis: the profile's
    x becomes the radius and its y the height (OpenSCAD's convention).

    Segments as OpenSCAD 2021 (measured on its output): a full turn has
    ``n = fragments(max x)`` segments, its vertices at 180 + 360 k / n degrees; a partial
    turn of ``angle`` degrees starts at 0 and has max(floor(n |angle| / 360), 1)
    segments; a negative angle turns clockwise.
    """
    a = float(angle)
    if not math.isfinite(a) or a == 0 or abs(a) > 360:
        raise GeometryError(
            f"rotate_extrude: angle must be in [-360, 0) or (0, 360] degrees, got {angle}")
    n_guess = fragments(_max_x(profile), fn, fa, fs)
    check_triangle_budget(2 * _point_count(profile) * n_guess, "this rotate_extrude")
    check_cost("rotate_extrude", [2 * _point_count(profile) * n_guess])  # manifold3d's memory
    pts, polys = _profile_set(profile, "rotate_extrude")
    for k, p in enumerate(pts):
        neg = np.flatnonzero(p[:, 0] < 0)
        if len(neg):
            which = "" if len(pts) == 1 else f" {k}"
            raise GeometryError(
                f"rotate_extrude: profile{which} crosses the axis: a vertex has x = "
                f"{p[neg[0], 0]} < 0 (the profile must lie in x >= 0)"
            )
    rmax = max(float(p[:, 0].max()) for p in pts)
    n = fragments(rmax, fn, fa, fs)
    sweep = abs(a)
    cs = even_odd_section(pts)
    try:
        if sweep >= 360:
            m = revolve(cs, max(3, int(n)), 360.0)
            if n % 2:
                m = m.rotate((0.0, 0.0, 180.0))  # OpenSCAD's first vertex is at 180 degrees
        else:
            # the arc gets its share of the full circle's n (OpenSCAD's rule)
            segments = max(int(math.floor(n * sweep / 360.0 + 1e-9)), 1)
            if segments >= 3:
                m = revolve(cs, segments, sweep)
            else:
                m = _revolve_few(cs, segments, sweep)
    except MANIFOLD_ERRORS as exc:
        raise GeometryError(f"rotate_extrude failed in manifold3d: {error_name(exc)}") from None
    node = Node(
        "revolve",
        {"profile": polys[0] if len(polys) == 1 else polys, "angle": sweep, "segments": n},
    )
    solid = from_manifold(m, node)
    if a < 0:
        # clockwise: the counter-clockwise revolution reflected in the xz plane (the exact
        # STEP replays both)
        from cgdsl.geometry.transforms import mirror

        return mirror(np.array([0.0, 1.0, 0.0]), solid)
    return solid


def _revolve_few(cs: manifold3d.CrossSection, segments: int, sweep: float
                 ) -> manifold3d.Manifold:
    """A revolution in 1 or 2 segments (manifold3d needs 3): the profile extruded in
    ``segments`` slices along z, each point (x, y, t) bent to (x cos, x sin, y) of the
    angle sweep * (1 - t) (counting t down keeps the faces outward)."""
    prism = cs.extrude(1.0, segments - 1)

    def bend(p: np.ndarray) -> np.ndarray:
        theta = np.radians(sweep) * (1.0 - p[:, 2])
        return np.column_stack([p[:, 0] * np.cos(theta), p[:, 0] * np.sin(theta), p[:, 1]])

    return prism.warp_batch(bend)


def offset(
    profile: Polygon | Sequence[Polygon],
    r: float | None = None,
    delta: float | None = None,
    chamfer: bool = False,
    fn: float = 0,
    fa: float = DEFAULT_FA,
    fs: float = DEFAULT_FS,
) -> list[Polygon]:
    """Grow (positive) or shrink (negative) a closed 2D profile, as OpenSCAD's offset:
    ``r`` rounds the corners (arcs of radius |r|), ``delta`` keeps them sharp (mitred,
    or cut off with ``chamfer``). Holes (a list of polygons, even-odd) shrink as the
    outline grows. Returns the resulting contours, counter-clockwise outlines and
    clockwise holes (possibly none when a shrink removes everything).
    """
    if (r is None) == (delta is None):
        raise GeometryError("offset: give exactly one of r (round corners) and delta (sharp)")
    amount = float(r if r is not None else delta)  # type: ignore[arg-type]
    if not math.isfinite(amount):
        raise GeometryError(f"offset: the distance must be finite, got {amount}")
    pts, _ = _profile_set(profile, "offset")
    size = max(float(np.ptp(p, axis=0).max()) for p in pts)
    if abs(amount) > 1e6 * size:
        # Clipper works on integer coordinates scaled to the extent: beyond this it overflows.
        raise GeometryError(
            f"offset: |distance| = {abs(amount):.3g} is more than 1e6 times the profile size"
        )
    cs = even_odd_section(pts)
    if r is not None:
        join = manifold3d.JoinType.Round
        segments = fragments(abs(amount), fn, fa, fs)
    else:
        join = manifold3d.JoinType.Square if chamfer else manifold3d.JoinType.Miter
        segments = 0
    # A miter limit of 1 / cos(45 deg) ~ 1.42 < 2 is not allowed; 2 keeps right angles sharp.
    grown = cs.offset(amount, join, 2.0, int(segments))
    return [
        Polygon(points=frozen_array(np.asarray(c, dtype=np.float64)), closed=True)
        for c in grown.to_polygons()
    ]


_OPS_2D = {
    "union": manifold3d.OpType.Add,
    "difference": manifold3d.OpType.Subtract,
    "intersection": manifold3d.OpType.Intersect,
}


def profile_boolean(
    op: str, operands: Sequence[Polygon | Sequence[Polygon]]
) -> list[Polygon]:
    """Union, difference (the first minus all others) or intersection of closed 2D
    profiles through manifold3d's CrossSection (Clipper2).

    Each operand is one profile: a closed 2D polygon, or a list of them read even-odd
    (outlines and holes), as :func:`linear_extrude` reads it; an empty list is the
    empty region. Every polygon is validated
    as an extrusion profile is (closed, 2D, simple, non-zero area), so an open or 3D
    polygon is refused with the operand named. Returns the contours of the result,
    counter-clockwise outlines and clockwise holes (empty when nothing is left), a
    profile that the extrusions, ``offset`` and the 2D exporters take as it is.

    Raises:
        GeometryError: an operand is not a valid profile (named by position), or an
            unknown operation.
    """
    if op not in _OPS_2D:
        raise GeometryError(f"unknown 2D boolean {op!r}")
    if not operands:
        raise GeometryError(f"2D {op}: no profile given")
    sections = []
    for k, prof in enumerate(operands):
        if isinstance(prof, (list, tuple)) and not prof:
            # an empty list is the empty region (what a boolean that removed everything
            # returns): it drops out of a union or a subtrahend and empties the rest
            if op == "intersection" or (op == "difference" and k == 0):
                return []
            continue
        pts, _ = _profile_set(prof, f"2D {op}, operand {k + 1}")
        sections.append(even_odd_section(pts))
    if not sections:
        return []
    result = manifold3d.CrossSection.batch_boolean(sections, _OPS_2D[op])
    return [
        Polygon(points=frozen_array(np.asarray(c, dtype=np.float64)), closed=True)
        for c in result.to_polygons()
    ]
