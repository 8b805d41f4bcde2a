"""Geometry builtins of the language: polygons, polyhedra, primitives, transforms,
extrusions, mesh import and booleans.

Thin wrappers over :mod:`cgdsl.geometry`: they convert script values (tuples of floats)
into arrays, call the adapter and let its typed errors reach the script position of the
call. Transforms are functions with the geometry last, ``translate([1, 2, 3], part)``,
which the language's chain rule also lets one write ``translate([1, 2, 3]) part``.
Resolution options follow OpenSCAD's ``$fn/$fa/$fs`` under the names ``fn``, ``fa``,
``fs``. Angles are in degrees.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cgdsl.errors import GeometryError, TopologyError
from cgdsl.eval.registry import Ctx, builtin, member
from cgdsl.eval.values import is_number
from cgdsl.geometry import booleans, extrude, primitives, transforms
from cgdsl.geometry.meshes import (
    make_solid,
    polygon_faces_to_triangles,
    signed_volume,
    surface_area,
    to_solid,
)
from cgdsl.kernel.subdivision.topology import check_face_areas, topology_from_faces
from cgdsl.model import ControlMesh, Node, Polygon, Solid, Surface, frozen_array

FA = primitives.DEFAULT_FA
FS = primitives.DEFAULT_FS


def _is_geometry(x: Any) -> bool:
    return isinstance(x, (Solid, Polygon, ControlMesh, Surface)) or (
        isinstance(x, tuple) and len(x) > 0 and all(_is_geometry(i) for i in x)
    )


def _geometry_arg(ctx: Ctx, obj: Any, name: str = "obj") -> Any:
    if not _is_geometry(obj):
        raise ctx.error(
            f"`{name}` must be a solid, polygon, mesh or surface, got {type(obj).__name__}",
            hint=f"write it as `{ctx.name}(..., part)` or `{ctx.name}(...) part`",
            arg=name,
        )
    return obj


# ----------------------------------------------------------------------------------------
# 2D / polyhedra


@builtin("polygon")
def polygon(ctx: Ctx, points: Any, closed: bool = True) -> Polygon:
    """A 2D or 3D control polygon from a list of points; ``closed=false`` for an open one."""
    pts = ctx.points(points, "points")
    if len(pts) < 2:
        raise ctx.error(f"a polygon needs at least 2 points, got {len(pts)}", arg="points")
    return Polygon(points=frozen_array(pts), closed=bool(closed))


def solid_from_faces(points: np.ndarray, faces: list[list[int]], node: Node) -> Solid:
    """A Solid from n-gon faces, validated by the topology builder (indices, degenerate
    faces, orientation, manifold edges and vertices); faces listed clockwise (OpenSCAD's
    convention) are reversed with a warning."""
    topo = topology_from_faces(faces=faces, n_vertices=len(points))
    check_face_areas(points, topo)
    tris = polygon_faces_to_triangles(topo.face_offsets, topo.face_vertices, points)
    if topo.is_closed and signed_volume(points, tris) < 0:
        import warnings

        from cgdsl.errors import CgdslWarning

        warnings.warn(
            "faces are listed clockwise seen from outside; reversed to counter-clockwise",
            CgdslWarning,
            stacklevel=2,
        )
        tris = tris[:, ::-1]
    return make_solid(points, tris, node, closed=topo.is_closed)


@builtin("polyhedron")
def polyhedron(ctx: Ctx, points: Any, faces: list) -> Solid:
    """A solid from vertices and faces (lists of 0-based indices, any degree,
    counter-clockwise seen from outside). Open polyhedra are allowed but booleans refuse
    them."""
    pts = ctx.points(points, "points", dims=3)
    face_list: list[list[int]] = []
    for k, f in enumerate(faces):
        if not isinstance(f, tuple) or not all(is_number(i) for i in f):
            raise ctx.error(f"face {k} must be a list of vertex indices", arg="faces")
        # finite and in int64 range before int(): INF or 1e300 overflowed in int()/numpy
        bad = [i for i in f if not (abs(i) < 2**62 and float(i).is_integer())]
        if bad:
            raise ctx.error(
                f"face {k} has an index that is not an integer in range: {bad[0]}", arg="faces"
            )
        face_list.append([int(i) for i in f])
    if not face_list:
        raise ctx.error("a polyhedron needs at least one face", arg="faces")
    try:
        return solid_from_faces(pts, face_list, Node("mesh", {}, span=ctx.span))
    except TopologyError as exc:
        raise ctx.error(f"invalid polyhedron: {exc.message}", arg="faces") from None
    except GeometryError as exc:
        span = ctx.arg_spans.get("faces", ctx.span)
        raise GeometryError(f"polyhedron(): invalid polyhedron: {exc.message}", span) from None


@builtin("solid")
def solid(ctx: Ctx, value: Any) -> Solid:
    """A Solid from a closed surface (its refined mesh; exact STEP replays the surface) or
    a closed control mesh (its faces, triangulated)."""
    if isinstance(value, Solid):
        return value
    return to_solid(value, ctx.span)


# ----------------------------------------------------------------------------------------
# Primitives


def _with_span(s: Solid, ctx: Ctx) -> Solid:
    """The same solid with the call's span on its node (error messages of the exact STEP
    back end point at the primitive's call)."""
    import dataclasses

    if s.node is None:
        return s
    return dataclasses.replace(s, node=dataclasses.replace(s.node, span=ctx.span))


def _radius(ctx: Ctx, r: float | None, d: float | None, name: str, default: float) -> float:
    if r is not None and d is not None:
        raise ctx.error(f"give either r{name} or d{name}, not both")
    if d is not None:
        return d / 2.0
    return default if r is None else r


@builtin("cube", aliases=("box",))
def cube(ctx: Ctx, size: float | list = 1.0, center: bool = False) -> Solid:
    """A box: ``size`` is a number (cube) or [x, y, z]; corner at the origin unless
    ``center``."""
    if isinstance(size, tuple):
        if len(size) != 3 or not all(is_number(s) for s in size):
            raise ctx.error(
                f"size must be a number or [x, y, z], got {len(size)} values", arg="size"
            )
        size_v: Any = tuple(float(s) for s in size)
    else:
        size_v = float(size)
    return _with_span(primitives.box(size_v, center=center), ctx)


@builtin("sphere")
def sphere(
    ctx: Ctx,
    r: float | None = None,
    d: float | None = None,
    fn: float = 0,
    fa: float = FA,
    fs: float = FS,
) -> Solid:
    """A sphere of radius ``r`` (or diameter ``d``) centred on the origin."""
    return _with_span(primitives.sphere(_radius(ctx, r, d, "", 1.0), fn=fn, fa=fa, fs=fs), ctx)


@builtin("cylinder")
def cylinder(
    ctx: Ctx,
    h: float = 1.0,
    r: float | None = None,
    r1: float | None = None,
    r2: float | None = None,
    d: float | None = None,
    d1: float | None = None,
    d2: float | None = None,
    center: bool = False,
    fn: float = 0,
    fa: float = FA,
    fs: float = FS,
) -> Solid:
    """A cylinder along +z of height ``h``; ``r``/``d`` or ``r1``/``r2`` (``d1``/``d2``)
    for a frustum; ``center`` centres it on z = 0."""
    base = _radius(ctx, r, d, "", 1.0)
    bottom = _radius(ctx, r1, d1, "1", base)
    top = _radius(ctx, r2, d2, "2", base)
    return _with_span(
        primitives.cylinder(h=h, r1=bottom, r2=top, center=center, fn=fn, fa=fa, fs=fs), ctx
    )


@builtin("cone")
def cone(
    ctx: Ctx,
    h: float = 1.0,
    r1: float = 1.0,
    r2: float = 0.0,
    center: bool = False,
    fn: float = 0,
    fa: float = FA,
    fs: float = FS,
) -> Solid:
    """A cone (``r2 = 0``) or frustum along +z."""
    return _with_span(primitives.cone(h=h, r1=r1, r2=r2, center=center, fn=fn, fa=fa, fs=fs), ctx)


@builtin("torus")
def torus(
    ctx: Ctx,
    R: float = 2.0,
    r: float = 0.5,
    fn: float = 0,
    fa: float = FA,
    fs: float = FS,
    fn_minor: float = 0,
) -> Solid:
    """A ring torus about z: tube centre radius ``R``, tube radius ``r``."""
    return _with_span(primitives.torus(R, r, fn=fn, fa=fa, fs=fs, fn_minor=fn_minor), ctx)


# ----------------------------------------------------------------------------------------
# Transforms


def _vector(ctx: Ctx, v: Any, name: str, sizes: tuple[int, ...] = (2, 3)) -> np.ndarray:
    if not isinstance(v, tuple) or len(v) not in sizes or not all(is_number(x) for x in v):
        want = " or ".join(f"{n}" for n in sizes)
        raise ctx.error(f"`{name}` must be a vector of {want} numbers", arg=name)
    a = np.array(v, dtype=float)
    if not np.isfinite(a).all():
        raise ctx.error(f"`{name}` must be finite, got {list(v)}", arg=name)
    return a


@builtin("translate")
def translate(ctx: Ctx, v: list, obj: Any) -> Any:
    """Move ``obj`` by the vector ``v`` ([x, y] or [x, y, z])."""
    return transforms.translate(_vector(ctx, v, "v"), _geometry_arg(ctx, obj))


@builtin("rotate")
def rotate(ctx: Ctx, *args: Any, a: float | list | None = None, v: list | None = None) -> Any:
    """Rotate ``obj``: ``rotate([ax, ay, az], obj)`` turns about x, then y, then z;
    ``rotate(angle, obj)`` about z; ``rotate(angle, axis, obj)`` or
    ``rotate(angle, obj, v=axis)`` about an axis; ``a=`` may be given by name
    (``rotate(a=45, v=[1, 0, 0]) part``). Degrees, right-handed."""
    rest = list(args)
    if a is None:
        if not rest:
            raise ctx.error("missing the angle(s) `a`")
        a = rest.pop(0)
    axis: Any = v
    if len(rest) == 1:
        obj = rest[0]
    elif len(rest) == 2 and v is None:
        axis, obj = rest
    else:
        raise ctx.error(f"rotate takes (angle(s), [axis,] object), got {len(args)} positional")
    if not (is_number(a) or isinstance(a, tuple)):
        raise ctx.error(
            f"the angle(s) `a` must be a number or [ax, ay, az], got {type(a).__name__}"
        )
    if axis is not None:
        if not is_number(a):
            raise ctx.error("rotation about an axis takes one angle", arg="a")
        axis = _vector(ctx, axis, "v", (3,))
    elif isinstance(a, tuple):
        a = tuple(_vector(ctx, a, "a", (3,)).tolist())
    return transforms.rotate(a, _geometry_arg(ctx, obj), axis=axis)


@builtin("scale")
def scale(ctx: Ctx, v: float | list, obj: Any) -> Any:
    """Scale ``obj`` by a factor or per axis ([sx, sy, sz])."""
    factors = np.full(3, float(v)) if is_number(v) else _vector(ctx, v, "v")
    if len(factors) == 2:
        factors = np.append(factors, 1.0)
    return transforms.scale(factors, _geometry_arg(ctx, obj))


@builtin("mirror")
def mirror(ctx: Ctx, v: list, obj: Any) -> Any:
    """Reflect ``obj`` in the plane through the origin with normal ``v``."""
    return transforms.mirror(_vector(ctx, v, "v"), _geometry_arg(ctx, obj))


@builtin("multmatrix")
def multmatrix(ctx: Ctx, m: list, obj: Any) -> Any:
    """Apply a 4x4 (or 3x4) affine matrix to ``obj``."""
    rows = [r for r in m if isinstance(r, tuple)]
    if len(rows) != len(m) or len(m) not in (3, 4) or any(len(r) != 4 for r in rows):
        raise ctx.error("`m` must be a 4x4 or 3x4 matrix (a list of rows of 4 numbers)", arg="m")
    return transforms.multmatrix(np.array(m, dtype=float), _geometry_arg(ctx, obj))


# ----------------------------------------------------------------------------------------
# Extrusions


def _profile(ctx: Ctx, profile: Any) -> Any:
    if isinstance(profile, Polygon):
        return profile
    if isinstance(profile, tuple) and profile and all(isinstance(p, Polygon) for p in profile):
        return profile
    raise ctx.error(
        f"the profile must be a closed 2D polygon (or a list of them for holes), "
        f"got {type(profile).__name__}",
        arg="profile",
    )


@builtin("linear_extrude")
def linear_extrude(
    ctx: Ctx,
    profile: Any,
    height: Any = None,
    center: bool = False,
    twist: float = 0.0,
    scale: float | list = 1.0,
    slices: int = 0,
) -> Solid:
    """Extrude a closed 2D profile along +z by ``height`` (``twist`` in degrees, ``scale``
    of the top, ``slices`` intermediate layers). ``linear_extrude(height=5) profile`` and
    ``linear_extrude(5) profile`` both work."""
    if is_number(profile) and height is not None and not is_number(height):
        profile, height = height, profile
    if height is None:
        raise ctx.error("missing `height`", arg="height")
    if not is_number(height):
        raise ctx.error(f"`height` must be a number, got {type(height).__name__}", arg="height")
    sc: Any = float(scale) if is_number(scale) else tuple(_vector(ctx, scale, "scale", (2,)))
    s = extrude.linear_extrude(
        _profile(ctx, profile), float(height), center=center, twist=twist, scale=sc, slices=slices
    )
    return _with_span(s, ctx)


@builtin("rotate_extrude")
def rotate_extrude(
    ctx: Ctx, profile: Any, angle: float = 360.0, fn: float = 0, fa: float = FA, fs: float = FS
) -> Solid:
    """Revolve a closed 2D profile (in x >= 0; x is the radius, y the height) about z."""
    s = extrude.rotate_extrude(_profile(ctx, profile), angle=angle, fn=fn, fa=fa, fs=fs)
    return _with_span(s, ctx)


@builtin("offset")
def offset(
    ctx: Ctx,
    profile: Any,
    r: float | None = None,
    delta: float | None = None,
    chamfer: bool = False,
    fn: float = 0,
    fa: float = FA,
    fs: float = FS,
) -> Any:
    """Grow (> 0) or shrink (< 0) a closed 2D profile: ``r`` with round corners,
    ``delta`` with sharp ones (``chamfer=true`` cuts them). One polygon in, one out when
    the result is one contour; otherwise a list (outlines and holes)."""
    out = extrude.offset(
        _profile(ctx, profile), r=r, delta=delta, chamfer=chamfer, fn=fn, fa=fa, fs=fs
    )
    if not out:
        raise ctx.error("the offset removed the whole profile (shrunk by more than its size)")
    return out[0] if len(out) == 1 else tuple(out)


# ----------------------------------------------------------------------------------------
# Files


@builtin("import_mesh")
def import_mesh(ctx: Ctx, path: str) -> ControlMesh:
    """Read a control cage from an OBJ (n-gons, ``v x y z w`` weights, OpenSubdiv
    ``t crease`` / ``t corner`` tags with 0-based indices), OFF or STL file, relative to
    the script's folder."""
    from cgdsl.geometry.mesh_io import read_mesh

    mesh = read_mesh(ctx.resolve(path))
    try:
        check_face_areas(mesh.vertices, mesh.topology)
    except GeometryError as exc:
        raise GeometryError(f"import_mesh(): {path}: {exc.message}", ctx.span) from None
    return mesh


# ----------------------------------------------------------------------------------------
# Booleans


def _operands(ctx: Ctx, a: Any, rest: tuple[Any, ...]) -> list[Solid]:
    flat: list[Any] = []

    def add(x: Any) -> None:
        if isinstance(x, tuple):
            for i in x:
                add(i)
        else:
            flat.append(x)

    add(a)
    for r in rest:
        add(r)
    out = []
    for k, x in enumerate(flat):
        if not isinstance(x, (Solid, Surface, ControlMesh)):
            raise ctx.error(f"operand {k + 1} is {type(x).__name__}, not a solid")
        out.append(to_solid(x, ctx.span))
    if not out:
        raise ctx.error("needs at least one solid, got none")
    return out


def _is_profile(x: Any) -> bool:
    return isinstance(x, Polygon) or (
        isinstance(x, tuple) and all(isinstance(p, Polygon) for p in x)
    )


def _boolean(ctx: Ctx, op: str, a: Any, rest: tuple[Any, ...]) -> Any:
    import dataclasses

    args = (a, *rest)
    if all(_is_profile(x) for x in args) and any(x != () for x in args):
        # 2D: each argument is one profile (a list of polygons is read even-odd, holes
        # included, as linear_extrude reads it)
        out = extrude.profile_boolean(op, list(args))
        return out[0] if len(out) == 1 else tuple(out)
    operands = _operands(ctx, a, rest)
    if len(operands) == 1:
        return operands[0]  # as OpenSCAD: union() of one child is that child
    result = booleans.boolean(op, operands)
    assert result.node is not None
    return booleans.with_node(result, dataclasses.replace(result.node, span=ctx.span))


@builtin("union")
def union(ctx: Ctx, a: Any, *more: Any) -> Solid:
    """Union of solids (``a + b``); lists of solids are flattened. Of closed 2D profiles,
    a 2D profile (each argument one profile, a list of polygons read even-odd)."""
    return _boolean(ctx, "union", a, more)


@builtin("difference")
def difference(ctx: Ctx, a: Any, *more: Any) -> Solid:
    """``a`` minus all the others (``a - b``), in one manifold3d batch operation (2D
    profiles as for union)."""
    return _boolean(ctx, "difference", a, more)


@builtin("intersection")
def intersection(ctx: Ctx, a: Any, *more: Any) -> Solid:
    """Intersection of solids (``a & b``), or of 2D profiles as for union."""
    return _boolean(ctx, "intersection", a, more)


@builtin("hull")
def hull(ctx: Ctx, a: Any, *more: Any) -> Solid:
    """Convex hull of solids and/or lists of 3D points (``hull(sphere(1), translate([5, 0,
    0]) sphere(1))`` is a capsule); faceted in STEP."""
    items: list[Any] = []
    for k, x in enumerate((a, *more)):
        if isinstance(x, (Solid, Surface, ControlMesh)):
            items.append(x)
        elif (
            isinstance(x, tuple)
            and x
            and all(isinstance(i, (Solid, Surface, ControlMesh)) for i in x)
        ):
            items.extend(x)
        else:
            items.append(ctx.points(x, f"operand {k + 1}", dims=3))
    result = booleans.hull(items)
    import dataclasses

    assert result.node is not None
    return booleans.with_node(result, dataclasses.replace(result.node, span=ctx.span))


# ----------------------------------------------------------------------------------------
# Members


@member(Solid, "area", property=True)
def _solid_area(ctx: Ctx, s: Solid) -> float:
    return surface_area(s.vertices, s.triangles)


@member(Polygon, "area", property=True)
def _polygon_area(ctx: Ctx, p: Polygon) -> float:
    if p.dim != 2 or not p.closed:
        raise ctx.error("area is defined for closed 2D polygons")
    return abs(extrude.signed_area(np.asarray(p.points)))
