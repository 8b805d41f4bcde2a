"""Helper functions, written in .cg, that translated scripts carry when they need them.

OpenSCAD's own tessellation where cgdsl's builtins place vertices differently (its sphere
has rings at (i + 1/2) * 180 / rings, no pole vertices), and OpenSCAD builtins cgdsl
does not have yet. Each helper is emitted only when the translation calls it. Pure text;
imports nothing of cgdsl.
"""

from __future__ import annotations

__all__ = ["HELPERS", "DEPENDS"]

_FRAGMENTS = """\
// OpenSCAD's number of fragments of a circle of radius r ($fn, $fa, $fs)
function scad_fragments(r, fn, fa, fs) =
    r < 0.00000095367431640625 ? 3
    : fn > 0 ? max(floor(fn), 3)
    : ceil(max(min(360 / fa, r * 2 * PI / fs), 5));"""

_CIRCLE = """\
// OpenSCAD's circle(): vertices at 360 * i / n degrees
function scad_circle(r = 1) =
    let (n = scad_fragments(r, $fn, $fa, $fs))
    polygon([for (i = [0 : n - 1]) [r * cos(360 * i / n), r * sin(360 * i / n)]]);"""

_SQUARE = """\
// OpenSCAD's square(): [x, y] or one size, at the origin or centred
function scad_square(size = 1, center = false) =
    let (s = is_list(size) ? size : [size, size],
         o = center ? [-s[0] / 2, -s[1] / 2] : [0, 0])
    polygon([o, o + [s[0], 0], o + s, o + [0, s[1]]]);"""

_SPHERE = """\
// OpenSCAD's sphere(): (n + 1) / 2 rings at (i + 1/2) * 180 / rings degrees, flat caps
function scad_sphere(r = 1) =
    let (n = scad_fragments(r, $fn, $fa, $fs), rings = floor((n + 1) / 2))
    polyhedron(
        [for (i = [0 : rings - 1], j = [0 : n - 1])
            let (phi = 180 * (i + 0.5) / rings)
            [r * sin(phi) * cos(360 * j / n), r * sin(phi) * sin(360 * j / n), r * cos(phi)]],
        concat(
            [[for (j = [0 : n - 1]) j]],
            [for (i = [0 : rings - 2], j = [0 : n - 1])
                [i * n + j, (i + 1) * n + j, (i + 1) * n + (j + 1) % n, i * n + (j + 1) % n]],
            [reverse([for (j = [0 : n - 1]) (rings - 1) * n + j])]));"""

_LOOKUP = """\
// OpenSCAD's lookup(): linear interpolation in a table of [key, value] sorted by key
function scad_lookup(key, table) =
    key <= table[0][0] ? table[0][1]
    : key >= table[len(table) - 1][0] ? table[len(table) - 1][1]
    : let (i = max([for (k = [0 : len(table) - 2]) if (table[k][0] <= key) k]))
      lerp(table[i][1], table[i + 1][1], (key - table[i][0]) / (table[i + 1][0] - table[i][0]));"""

_ROTATE = """\
// OpenSCAD's rotate(a, v): no rotation about the zero vector
function scad_rotate(a, v, obj) = norm(v) == 0 ? obj : rotate(a, v, obj);"""

_TWIST = """\
// OpenSCAD's slices of a twisted linear_extrude (fragments of the farthest vertex times
// twist / 360), as cgdsl's count of layers between bottom and top (slices - 1)
function scad_twist_divisions(profile, twist, fn, fa, fs) =
    let (polys = is_list(profile) ? profile : [profile],
         r = max([for (p = polys, q = p.points) norm(q)]))
    max(ceil(scad_fragments(r, fn, fa, fs) * abs(twist) / 360), 1) - 1;"""

_TWISTED = """\
// OpenSCAD's twisted linear_extrude: cgdsl's layers split the side quads as OpenSCAD does
// for a positive twist; a negative twist is the mirror image of a positive one
function scad_twisted(profile, height, twist, slices, scale = 1, center = false) =
    twist >= 0
    ? linear_extrude(profile, height = height, twist = twist, slices = slices, scale = scale,
                     center = center)
    : mirror([1, 0, 0]) linear_extrude(mirror([1, 0]) profile, height = height, twist = -twist,
                                       slices = slices, scale = scale, center = center);"""

_BOOL = """\
// OpenSCAD's truth of a value in a condition (0, "", [] and undef are false)
function scad_bool(x) =
    is_bool(x) ? x
    : is_num(x) ? x != 0
    : is_undef(x) ? false
    : is_string(x) || is_list(x) ? len(x) > 0
    : true;"""

_EACH = """\
// what OpenSCAD's for iterates over: a list or range, or one value
function scad_each(x) = is_list(x) ? x : is_undef(x) ? [] : [x];"""

#: name -> .cg text of the helper
HELPERS: dict[str, str] = {
    "scad_fragments": _FRAGMENTS,
    "scad_circle": _CIRCLE,
    "scad_square": _SQUARE,
    "scad_sphere": _SPHERE,
    "scad_lookup": _LOOKUP,
    "scad_rotate": _ROTATE,
    "scad_twist_divisions": _TWIST,
    "scad_twisted": _TWISTED,
    "scad_bool": _BOOL,
    "scad_each": _EACH,
}

#: helpers a helper calls
DEPENDS: dict[str, tuple[str, ...]] = {
    "scad_circle": ("scad_fragments",),
    "scad_sphere": ("scad_fragments",),
    "scad_twist_divisions": ("scad_fragments",),
}
