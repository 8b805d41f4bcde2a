"""Primitive solids (box, sphere, cylinder, cone, torus) as closed, outward-oriented
triangle meshes, each carrying ``Node("primitive", {...})`` so the exact STEP back end can
rebuild it as an analytic solid.

Resolution follows OpenSCAD's ``$fn/$fa/$fs`` rule (:func:`fragments`): ``fn`` segments
around when given, else ``ceil(max(min(360 / fa, 2 pi r / fs), 5))``.

Tessellation is chosen so that booleans stay fast: manifold3d's cost grows with how many
triangles each triangle's bounding box overlaps, so long thin triangles (the side of a
plain cylinder is n slivers of the full height) are expensive when they pierce a fine
mesh. Cylinder and cone sides are therefore split along their length into strips whose
triangles are at most SIDE_ASPECT chords long (``split_sides=True``). Splitting further
costs more than it saves, because the strips' own triangle count grows: on a 998 k-triangle
sphere minus 50 rods (32 segments, 30 mm long, r 0.8) manifold3d took 25.4 s of CPU with
plain sides (aspect 191), 2.1 s at aspect 8, 1.8-2.3 s for aspects 5-16, 6.2 s with
near-equilateral triangles (aspect 0.9); see bench/bench_boolean.py.

All construction is vectorized: surfaces of revolution are one profile (r, z) swept around
the z axis, built as index grids with numpy.
"""

from __future__ import annotations

import math

import numpy as np

from cgdsl.errors import GeometryError
from cgdsl.geometry.meshes import check_triangle_budget, make_solid
from cgdsl.model import Node, Solid

__all__ = ["fragments", "box", "sphere", "cylinder", "cone", "torus", "revolve_profile"]

DEFAULT_FA = 12.0  # degrees, OpenSCAD's $fa default
DEFAULT_FS = 2.0  # mm, OpenSCAD's $fs default
# Longest side triangle of a split cylinder/cone, in chords (module docstring: measured).
SIDE_ASPECT = 8.0
MAX_SEGMENTS = 100_000
# Most side triangles a split cylinder/cone gets (a very long, thin one keeps long sides).
SIDE_MAX_TRIANGLES = 200_000


def _positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        need = ">= 0" if allow_zero else "> 0"
        raise GeometryError(f"{name} must be a finite number {need}, got {value}")
    return v


def fragments(r: float, fn: float = 0, fa: float = DEFAULT_FA, fs: float = DEFAULT_FS) -> int:
    """Number of segments around a circle of radius ``r`` (OpenSCAD's rule).

    Raises:
        GeometryError: fn/fa/fs out of range (fn must be 0 or >= 3, fa and fs > 0).
    """
    if not math.isfinite(fn) or fn < 0 or (0 < fn < 3) or fn != int(fn):
        raise GeometryError(f"fn must be 0 (automatic) or an integer >= 3, got {fn}")
    if fn > MAX_SEGMENTS:
        raise GeometryError(f"fn = {int(fn)} exceeds the limit of {MAX_SEGMENTS} segments")
    if fn >= 3:
        return int(fn)
    _positive("fa", fa)
    _positive("fs", fs)
    if r < 1e-12:
        return 3
    n = math.ceil(max(min(360.0 / fa, 2.0 * math.pi * r / fs), 5.0))
    return int(min(n, MAX_SEGMENTS))


def revolve_profile(r: np.ndarray, z: np.ndarray, segments: int, node: Node) -> Solid:
    """Sweep a profile polyline around the z axis into a closed mesh.

    The profile (r_i, z_i) runs from a point on the axis (r = 0, the top pole) down the
    outside of the shape to another point on the axis (the bottom pole), i.e. clockwise in
    the (r, z) half-plane; interior points must have r > 0. Poles become single vertices
    with triangle fans, every other profile point a ring of ``segments`` vertices.
    """
    r = np.asarray(r, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    if r[0] != 0 or r[-1] != 0 or (r[1:-1] <= 0).any():
        raise GeometryError("profile must start and end on the axis and stay off it between")
    n = int(segments)
    rings = len(r) - 2
    check_triangle_budget(2 * n * max(rings, 1), "this primitive")
    phi = 2.0 * np.pi * np.arange(n) / n
    ring_xyz = np.empty((rings, n, 3))
    ring_xyz[:, :, 0] = r[1:-1, None] * np.cos(phi)[None, :]
    ring_xyz[:, :, 1] = r[1:-1, None] * np.sin(phi)[None, :]
    ring_xyz[:, :, 2] = z[1:-1, None]
    vertices = np.concatenate([[[0.0, 0.0, z[0]]], ring_xyz.reshape(-1, 3), [[0.0, 0.0, z[-1]]]])
    top, bottom = 0, len(vertices) - 1
    ids = 1 + np.arange(rings * n).reshape(rings, n)
    parts = [np.stack([np.full(n, top), ids[0], np.roll(ids[0], -1)], 1)]
    if rings > 1:
        up, lo = ids[:-1], ids[1:]
        a, b = up, np.roll(up, -1, axis=1)
        d, c = lo, np.roll(lo, -1, axis=1)
        parts.append(np.stack([a, d, c], -1).reshape(-1, 3))
        parts.append(np.stack([a, c, b], -1).reshape(-1, 3))
    parts.append(np.stack([np.full(n, bottom), np.roll(ids[-1], -1), ids[-1]], 1))
    return make_solid(vertices, np.concatenate(parts), node, closed=True)


def box(size: float | tuple[float, float, float] = 1.0, center: bool = False) -> Solid:
    """An axis-aligned box [0, size] (or centred on the origin): 8 vertices, 12 triangles."""
    s = np.broadcast_to(np.asarray(size, dtype=np.float64), (3,)).copy()
    for name, v in zip("xyz", s):
        _positive(f"box size {name}", v)
    corners = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        dtype=np.float64,
    )
    v = corners * s - (s / 2 if center else 0.0)
    # Quads CCW from outside: bottom, top, front (y=0), right (x=1), back (y=1), left (x=0).
    quads = np.array(
        [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    )
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    node = Node("primitive", {"shape": "box", "size": tuple(s.tolist()), "center": bool(center)})
    return make_solid(v, tris, node, closed=True)


def sphere(r: float = 1.0, fn: float = 0, fa: float = DEFAULT_FA, fs: float = DEFAULT_FS) -> Solid:
    """A UV sphere centred on the origin: ``n`` segments around, ``ceil(n/2)`` latitude
    bands (OpenSCAD's count), one vertex at each pole."""
    r = _positive("sphere radius r", r)
    n = fragments(r, fn, fa, fs)
    bands = max(2, (n + 1) // 2)
    theta = np.pi * np.arange(bands + 1) / bands
    prof_r = r * np.sin(theta)
    prof_r[0] = prof_r[-1] = 0.0
    prof_z = r * np.cos(theta)
    node = Node("primitive", {"shape": "sphere", "r": r, "segments": n})
    return revolve_profile(prof_r, prof_z, n, node)


def cylinder(
    h: float = 1.0,
    r: float | None = None,
    r1: float | None = None,
    r2: float | None = None,
    center: bool = False,
    fn: float = 0,
    fa: float = DEFAULT_FA,
    fs: float = DEFAULT_FS,
    split_sides: bool = True,
) -> Solid:
    """A cylinder or truncated cone along +z (z in [0, h], or centred), radii r1 at the
    bottom and r2 at the top (``r`` sets both); r1 or r2 may be 0 (a cone).

    With ``split_sides`` the side is cut into ``stacks`` rings so that no side triangle is
    longer than SIDE_ASPECT chords (stacks = ceil(slant / (SIDE_ASPECT * chord))).
    """
    h = _positive("cylinder height h", h)
    base = 1.0 if r is None else float(r)
    r1 = _positive("radius r1", base if r1 is None else r1, allow_zero=True)
    r2 = _positive("radius r2", base if r2 is None else r2, allow_zero=True)
    if r1 == 0 and r2 == 0:
        raise GeometryError("cylinder needs a radius > 0 (r1 and r2 are both 0)")
    rmax = max(r1, r2)
    n = fragments(rmax, fn, fa, fs)
    stacks = 1
    if split_sides:
        chord = 2.0 * rmax * math.sin(math.pi / n)
        slant = math.hypot(r1 - r2, h)
        ratio = slant / (SIDE_ASPECT * chord) if chord > 0 else math.inf
        if not math.isfinite(ratio):
            # r = 5e-324: the chord underflows to 0 (or h / r overflows)
            raise GeometryError(f"radius {rmax!r} is too small for height {h!r}: "
                                "the side cannot be tessellated")
        # capped: a 1e9 mm rod split at 8 chords made 6.4 M side triangles (the split only
        # speeds up booleans; beyond SIDE_MAX_TRIANGLES it costs more than it saves)
        stacks = min(MAX_SEGMENTS, max(1, math.ceil(ratio - 1e-9)),
                     max(1, SIDE_MAX_TRIANGLES // (2 * n)))
    t = np.arange(stacks + 1) / stacks  # 0 at the top, 1 at the bottom
    side_r = r2 + (r1 - r2) * t
    side_z = h * (1.0 - t)
    # Drop rings of radius 0 at the ends (they are the apex pole of a cone).
    keep = side_r > 0
    prof_r = np.concatenate([[0.0], side_r[keep], [0.0]])
    prof_z = np.concatenate([[h], side_z[keep], [0.0]])
    if center:
        prof_z = prof_z - h / 2.0
    node = Node(
        "primitive",
        {
            "shape": "cylinder" if r1 == r2 else "cone",
            "h": h,
            "r1": r1,
            "r2": r2,
            "center": bool(center),
            "segments": n,
        },
    )
    return revolve_profile(prof_r, prof_z, n, node)


def cone(
    h: float = 1.0,
    r1: float = 1.0,
    r2: float = 0.0,
    center: bool = False,
    fn: float = 0,
    fa: float = DEFAULT_FA,
    fs: float = DEFAULT_FS,
    split_sides: bool = True,
) -> Solid:
    """A cone (r2 = 0) or frustum: :func:`cylinder` with two radii."""
    return cylinder(h=h, r1=r1, r2=r2, center=center, fn=fn, fa=fa, fs=fs, split_sides=split_sides)


def torus(
    R: float = 2.0,
    r: float = 0.5,
    fn: float = 0,
    fa: float = DEFAULT_FA,
    fs: float = DEFAULT_FS,
    fn_minor: float = 0,
) -> Solid:
    """A ring torus about the z axis: major radius R (centre of the tube), minor radius r
    (tube), R > r > 0. ``fn`` sets the segments around z; the tube gets ``fn_minor``
    segments, else ``fn * r / R`` (same segment length) when ``fn`` is given, else what
    the ``fa``/``fs`` rule gives a circle of radius r."""
    R = _positive("torus major radius R", R)
    r = _positive("torus minor radius r", r)
    if r >= R:
        raise GeometryError(f"torus needs r < R (a ring torus), got R = {R}, r = {r}")
    n_major = fragments(R + r, fn, fa, fs)
    n_minor = fragments(r, fn_minor, fa, fs) if fn_minor else fragments(r, 0, fa, fs)
    if fn and not fn_minor:
        n_minor = max(3, int(round(n_major * r / R)))
    check_triangle_budget(2 * n_major * n_minor, "this torus")
    phi = 2.0 * np.pi * np.arange(n_major) / n_major
    psi = 2.0 * np.pi * np.arange(n_minor) / n_minor
    rad = R + r * np.cos(psi)
    v = np.empty((n_major, n_minor, 3))
    v[:, :, 0] = np.cos(phi)[:, None] * rad[None, :]
    v[:, :, 1] = np.sin(phi)[:, None] * rad[None, :]
    v[:, :, 2] = np.broadcast_to(r * np.sin(psi), (n_major, n_minor))
    ids = np.arange(n_major * n_minor).reshape(n_major, n_minor)
    a = ids
    b = np.roll(ids, -1, axis=0)  # next around z
    c = np.roll(b, -1, axis=1)
    d = np.roll(ids, -1, axis=1)  # next around the tube
    tris = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    node = Node(
        "primitive",
        {"shape": "torus", "R": R, "r": r, "segments": n_major, "segments_minor": n_minor},
    )
    return make_solid(v.reshape(-1, 3), tris, node, closed=True)
