"""OpenSCAD's vocabulary as .cg builtins, with OpenSCAD's argument names and defaults.

2D shapes (``circle``, ``square``), ``import`` of meshes and drawings, ``projection``,
``minkowski``, ``resize``, ``surface`` height maps, ``render`` (a no-op), ``children``
(inside module bodies, see :mod:`cgdsl.eval.scad_lang`), and the functions ``lookup``,
``rands``, ``search``, ``chr``, ``ord``, ``version``, ``version_num``. ``text`` lives in
:mod:`cgdsl.eval.builtins.text`. Thin wrappers over :mod:`cgdsl.geometry.planar` and
:mod:`cgdsl.geometry.importers`; geometry is the last positional parameter so that
OpenSCAD's chains read the same (``resize([10, 0, 0]) part``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cgdsl.eval.registry import Ctx, builtin
from cgdsl.eval.values import is_number, show, type_name
from cgdsl.geometry import planar, transforms
from cgdsl.geometry.primitives import DEFAULT_FA, DEFAULT_FS
from cgdsl.model import ControlMesh, Polygon, Solid, Surface

FA = DEFAULT_FA
FS = DEFAULT_FS

#: What ``version()`` reports: the OpenSCAD release whose vocabulary this follows.
OPENSCAD_VERSION = (2021.0, 1.0, 0.0)


def _radius(ctx: Ctx, r: float | None, d: float | None, default: float = 1.0) -> float:
    if r is not None and d is not None:
        raise ctx.error("give either r or d, not both")
    if d is not None:
        return float(d) / 2.0
    return default if r is None else float(r)


@builtin("circle")
def circle(ctx: Ctx, r: float | None = None, d: float | None = None, fn: float = 0,
           fa: float = FA, fs: float = FS) -> Polygon:
    """A circle of radius `r` (or diameter `d`) about the origin: a closed polygon with
    OpenSCAD's vertices (fn/fa/fs fragments, the first on +x)."""
    return planar.circle(_radius(ctx, r, d), fn, fa, fs)


@builtin("square")
def square(ctx: Ctx, size: float | list = 1.0, center: bool = False) -> Polygon:
    """A square or rectangle (`size` a number or [x, y]), corner at the origin unless
    `center`."""
    if isinstance(size, tuple):
        if len(size) != 2 or not all(is_number(s) for s in size):
            raise ctx.error(f"size must be a number or [x, y], got {show(size, 40)}",
                            arg="size")
        xy = (float(size[0]), float(size[1]))
    else:
        xy = (float(size), float(size))
    return planar.square(xy, center)


@builtin("render")
def render(ctx: Ctx, obj: Any, convexity: float = 1) -> Any:
    """OpenSCAD's render(): a preview hint; returns `obj` unchanged (cgdsl always
    evaluates booleans)."""
    return obj


@builtin("children")
def children(ctx: Ctx, index: Any = None) -> Any:
    """Inside a module body: all children unioned (`children()`), the i-th
    (`children(i)`) or the union of several (`children([0, 2])`, `children([1 : 2])`);
    undef when there are none."""
    return ctx.interp.children_of(index, ctx.span)  # type: ignore[attr-defined]


def _is_part(x: Any) -> bool:
    return isinstance(x, (Solid, Surface, ControlMesh)) or planar.is_profile(x)


def _part(ctx: Ctx, obj: Any, name: str = "obj") -> Any:
    if not _is_part(obj):
        raise ctx.error(f"`{name}` must be a solid or a closed 2D profile, got "
                        f"{type_name(obj)}", arg=name,
                        hint=f"write it as `{ctx.name}(..., part)` or `{ctx.name}(...) part`")
    return obj


@builtin("projection")
def projection(ctx: Ctx, obj: Any, cut: bool = False) -> Any:
    """The 2D shadow of a solid on the xy plane, or with `cut=true` its section by the
    plane z = 0: a polygon, or a list (outlines and holes)."""
    if not isinstance(obj, (Solid, Surface, ControlMesh)):
        raise ctx.error(f"`obj` must be a solid, got {type_name(obj)}", arg="obj")
    return planar.projection(obj, cut)


@builtin("minkowski")
def minkowski(ctx: Ctx, a: Any, *more: Any, convexity: float = 1) -> Any:
    """Minkowski sum of solids (`minkowski(cube(10), sphere(1))` rounds the cube) or of
    2D profiles; several operands are summed left to right."""
    items: list[Any] = []
    for x in (a, *more):
        if isinstance(x, tuple) and x and all(isinstance(i, (Solid, Surface, ControlMesh))
                                              for i in x):
            items.extend(x)
        else:
            items.append(_part(ctx, x, "a"))
    out = items[0]
    for x in items[1:]:
        out = planar.minkowski(out, x)
    return out


@builtin("resize")
def resize(ctx: Ctx, newsize: list, obj: Any, auto: bool | list = False,
           convexity: float = 1) -> Any:
    """Scale `obj` so that its bounding box has the size `newsize` ([x, y] or [x, y, z]);
    a 0 keeps that axis, or with `auto` (true or per axis) scales it like the largest
    given factor."""
    _part(ctx, obj)
    sizes = [float(s) for s in newsize if is_number(s)]
    if len(sizes) != len(newsize) or len(sizes) not in (2, 3):
        raise ctx.error(f"`newsize` must be [x, y] or [x, y, z], got {show(newsize, 40)}",
                        arg="newsize")
    lo, hi = planar.bounds_of(obj)
    dim = len(lo)
    autos = [bool(auto)] * dim if isinstance(auto, bool) else [bool(x) for x in auto]
    f = planar.resize_factors(hi - lo, sizes, autos)
    factors = np.ones(3)
    factors[:dim] = f[:dim]
    return transforms.scale(factors, obj)


@builtin("surface")
def surface(ctx: Ctx, file: str, center: bool = False, invert: bool = False,
            convexity: float = 1) -> Solid:
    """A solid from a height map: a DAT file (rows of heights; x = column, y = row) or a
    PNG image (heights 0..100 from the luminance, `invert` negates them); four triangles
    per cell around its mean; floor at z = min(0, lowest height - 1), as OpenSCAD."""
    return planar.surface(ctx.resolve(file), center=center, invert=invert)


@builtin("import")
def import_(ctx: Ctx, file: str, layer: str | None = None, convexity: float = 1,
            origin: list | None = None, scale: float = 1.0, dpi: float = 72.0,
            center: bool = False, fn: float = 0, fa: float = FA, fs: float = FS) -> Any:
    """Read a mesh (`.stl`, `.off`, `.obj`, `.3mf`) as a solid or a drawing (`.dxf`,
    `.svg` at `dpi`) as a 2D profile, relative to the script; `layer` picks a DXF layer,
    `origin` and `scale` move and scale a drawing, `center` centres the result."""
    from cgdsl.geometry.importers import import_file

    if file.lower().endswith(".scad"):
        raise ctx.error(f"cannot import the OpenSCAD script {file!r} as geometry", arg="file",
                        hint="translate it with `cgdsl from-scad`, then "
                        "`import \"file.cg\" as name;` and call its modules")
    shift = (0.0, 0.0)
    if origin is not None:
        if len(origin) != 2 or not all(is_number(v) for v in origin):
            raise ctx.error("`origin` must be [x, y]", arg="origin")
        shift = (float(origin[0]), float(origin[1]))
    out = import_file(ctx.resolve(file), layer=layer, fn=fn, fa=fa, fs=fs, dpi=dpi,
                      origin=shift, scale=scale)
    if center:
        lo, hi = planar.bounds_of(out)
        out = transforms.translate(-(lo + hi) / 2.0, out)
    return out


# ----------------------------------------------------------------------------------------
# Functions


@builtin("lookup")
def lookup(ctx: Ctx, key: float, table: list) -> Any:
    """Linear interpolation in a table of [key, value] rows, clamped at the lowest and
    highest keys (OpenSCAD's rule; rows in any order). Vector values are interpolated
    too (OpenSCAD 2021 gives undef for them)."""
    rows = []
    for k, row in enumerate(table):
        if not (isinstance(row, tuple) and len(row) == 2 and is_number(row[0])):
            raise ctx.error(f"row {k} of the table must be [key, value], got {show(row, 40)}",
                            arg="table")
        rows.append((float(row[0]), row[1]))
    if not rows:
        raise ctx.error("the table is empty", arg="table")
    # the nearest keys at or below and at or above `key` (the first row of equal keys),
    # clamped at the lowest and highest keys (checked against OpenSCAD's results)
    below = [r for r in rows if r[0] <= key]
    above = [r for r in rows if r[0] >= key]
    if not below:
        return min(rows, key=lambda r: r[0])[1]
    if not above:
        return max(rows, key=lambda r: r[0])[1]
    low = max(below, key=lambda r: r[0])  # max/min keep the first of equal keys
    high = min(above, key=lambda r: r[0])
    if high[0] == low[0]:
        return low[1]
    return _lerp(ctx, low[1], high[1], (key - low[0]) / (high[0] - low[0]))


def _lerp(ctx: Ctx, a: Any, b: Any, t: float) -> Any:
    if is_number(a) and is_number(b):
        return float(a) + t * (float(b) - float(a))
    if isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b):
        return tuple(_lerp(ctx, x, y, t) for x, y in zip(a, b))
    raise ctx.error(f"cannot interpolate between {show(a, 30)} and {show(b, 30)}")


def _rng_draws(seed: int, count: int) -> np.ndarray:
    """``count`` doubles in [0, 1) as std::uniform_real_distribution over std::mt19937
    seeded with ``seed`` (two 32-bit draws per double, as libstdc++): OpenSCAD's
    numbers."""
    rs = np.random.RandomState(seed % 2**32)
    words = rs.randint(0, 2**32, size=2 * count, dtype=np.uint64).astype(np.float64)
    return (words[0::2] + words[1::2] * 2.0**32) / 2.0**64


@builtin("rands")
def rands(ctx: Ctx, min_value: float, max_value: float, value_count: int,
          seed_value: float | None = None) -> tuple:
    """`value_count` random numbers in [min_value, max_value]. With `seed_value` the
    same numbers as OpenSCAD's; without, a sequence seeded once per run (so the same
    script gives the same numbers every run)."""
    if not (math.isfinite(min_value) and math.isfinite(max_value)):
        raise ctx.error(f"min_value and max_value must be finite, got {show(min_value)} and "
                        f"{show(max_value)}")
    if value_count < 0 or value_count > 1_000_000:
        raise ctx.error(f"value_count must be in 0..1000000, got {value_count}",
                        arg="value_count")
    if seed_value is None:
        interp = ctx.interp
        counter = getattr(interp, "rands_calls", 0)
        interp.rands_calls = counter + 1  # type: ignore[attr-defined]
        seed = 0x5EED + counter
    else:
        if not math.isfinite(seed_value):
            raise ctx.error("seed_value must be finite", arg="seed_value")
        seed = int(seed_value) % 2**32
    u = _rng_draws(seed, int(value_count))
    return tuple((min_value + u * (max_value - min_value)).tolist())


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return _matches(a, b)


def _matches(a: Any, b: Any) -> bool:
    if is_number(a) and is_number(b):
        return float(a) == float(b)
    return type(a) is type(b) and a == b


@builtin("search")
def search(ctx: Ctx, match_value: Any, string_or_vector: Any, num_returns_per_match: int = 1,
           index_col_num: int = 0) -> tuple:
    """OpenSCAD's search(): the indices where `match_value` (a number, a string's
    characters, or a list of values) occurs in `string_or_vector` (compared with column
    `index_col_num` of its rows); `num_returns_per_match` = 0 returns all matches."""
    hay = string_or_vector
    if isinstance(hay, str):
        items: list[Any] = list(hay)
    elif isinstance(hay, tuple):
        items = list(hay)
    else:
        raise ctx.error(f"`string_or_vector` must be a string or a list, got "
                        f"{type_name(hay)}", arg="string_or_vector")
    col = int(index_col_num)

    def key(item: Any) -> Any:
        if isinstance(item, tuple):
            return item[col] if 0 <= col < len(item) else None
        if isinstance(item, str) and len(item) > 1:
            return item[col] if 0 <= col < len(item) else None
        return item if col == 0 else None

    if isinstance(match_value, str) and isinstance(hay, tuple) and any(
            isinstance(item, str) for item in items):
        # OpenSCAD: searching characters in a list needs rows ([key, ...]); a string entry
        # is invalid and the search gives [] with a warning
        bad = next(item for item in items if isinstance(item, str))
        ctx.warn(f"invalid entry {show(bad, 30)} in the search vector: searching a string "
                 "needs a string or a list of rows")
        return ()

    def find(value: Any) -> tuple:
        if isinstance(value, tuple):  # a list item matches whole rows equal to it
            hits = [float(i) for i, item in enumerate(items)
                    if isinstance(item, tuple) and _same(item, value)]
        else:
            hits = [float(i) for i, item in enumerate(items) if _matches(key(item), value)]
        if num_returns_per_match > 0:
            hits = hits[: int(num_returns_per_match)]
        return tuple(hits)

    if is_number(match_value):
        return find(match_value)
    if isinstance(match_value, (str, tuple)):
        values = list(match_value)
        out = []
        for v in values:
            hits = find(v)
            if num_returns_per_match == 1:
                if hits:
                    out.append(hits[0])
                elif isinstance(match_value, tuple):
                    out.append(())
            else:
                out.append(hits)
        return tuple(out)
    raise ctx.error(f"`match_value` must be a number, a string or a list, got "
                    f"{type_name(match_value)}", arg="match_value")


@builtin("chr")
def chr_(ctx: Ctx, *codes: Any) -> str:
    """The characters of Unicode code points: chr(65) = "A", chr([72, 105]) = "Hi"."""
    out: list[str] = []

    def add(v: Any) -> None:
        if isinstance(v, tuple):
            for x in v:
                add(x)
        elif is_number(v) and float(v).is_integer() and 0 < v < 0x110000 and not (
                0xD800 <= v <= 0xDFFF):
            out.append(chr(int(v)))
        else:
            raise ctx.error(f"not a Unicode code point: {show(v, 30)}")

    for c in codes:
        add(c)
    return "".join(out)


@builtin("ord")
def ord_(ctx: Ctx, s: str) -> float:
    """The Unicode code point of a one-character string: ord("A") = 65."""
    if len(s) != 1:
        raise ctx.error(f"ord() takes a string of one character, got {show(s, 30)}", arg="s")
    return float(ord(s))


@builtin("version")
def version(ctx: Ctx) -> tuple:
    """[2021, 1, 0]: the OpenSCAD release whose vocabulary this language follows."""
    return OPENSCAD_VERSION


@builtin("version_num")
def version_num(ctx: Ctx) -> float:
    """20210100: version() as one number (year * 10000 + month * 100 + day)."""
    y, m, d = OPENSCAD_VERSION
    return y * 10000 + m * 100 + d


@builtin("dxf_dim")
def dxf_dim(ctx: Ctx, file: str, name: str, layer: str | None = None,
            origin: list | None = None, scale: float = 1.0) -> float:
    """The value of the dimension named `name` in a DXF drawing (a length, or an angle in
    degrees), times `scale`."""
    from cgdsl.geometry.importers import dxf_dim as read_dim

    return read_dim(ctx.resolve(file), name, layer) * scale


@builtin("dxf_cross")
def dxf_cross(ctx: Ctx, file: str, layer: str | None = None, origin: list | None = None,
              scale: float = 1.0) -> tuple:
    """The point where the first two lines of a DXF drawing (on `layer`) cross: [x, y]
    (minus `origin`, times `scale`)."""
    from cgdsl.geometry.importers import dxf_cross as read_cross

    x, y = read_cross(ctx.resolve(file), layer)
    ox, oy = (0.0, 0.0) if origin is None else (float(origin[0]), float(origin[1]))
    return ((x - ox) * scale, (y - oy) * scale)
