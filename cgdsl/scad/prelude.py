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
// OpenSCAD's slices of a twisted linear_extrude: the fragments of the farthest vertex
// times twist / 360 (at least 1)
function scad_twist_slices(profile, twist, fn, fa, fs) =
    let (polys = is_list(profile) ? profile : [profile],
         r = max([for (p = polys, q = p.points) norm(q)]))
    max(ceil(scad_fragments(r, fn, fa, fs) * abs(twist) / 360), 1);"""

_SCALE_SLICES = """\
// OpenSCAD's slices of a linear_extrude scaled unequally in x and y (no twist): $fn, or
// the longest vertex path over $fs
function scad_scale_slices(profile, scale, height, fn, fs) =
    let (polys = is_list(profile) ? profile : [profile],
         sv = is_list(scale) ? scale : [scale, scale],
         d = max([for (p = polys, q = p.points) norm([q[0] * (1 - sv[0]), q[1] * (1 - sv[1])])]))
    d < 0.00000095367431640625 ? 1
    : fn > 0 ? max(floor(fn), 1)
    : max(ceil(sqrt(d * d + height * height) / fs), 1);"""

_INSIDE = """\
// whether the 2D point p is inside the closed polygon q (even-odd rule)
function scad_inside(p, q) =
    len([for (i = [0 : len(q) - 1])
            let (a = q[i], b = q[(i + 1) % len(q)])
            if ((a[1] > p[1]) != (b[1] > p[1])
                && p[0] < a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])) 1]) % 2 == 1;"""

_EXTRUDE = """\
// OpenSCAD's linear_extrude mesh where its side quads are not planar (twist, unequal
// scale): its layers (turned by -twist, then scaled), its diagonals (as measured on
// OpenSCAD 2021's STL: by the turn's sign and the edge's sense about the axis; without a
// twist the shorter one), flat caps triangulated by cgdsl's own plain extrusion of the
// profile, one apex for scale 0
function scad_extrude(profile, height = 100, center = false, twist = 0, slices = 1,
                      scale = 1) =
    let (loops = [for (l = is_list(profile) ? profile : [profile]) l.points],
         // outlines counter-clockwise, holes (inside an odd number of others) clockwise
         rings = [for (k = [0 : len(loops) - 1])
                      let (q = loops[k],
                           a = sum([for (i = [0 : len(q) - 1])
                                       cross(q[i], q[(i + 1) % len(q)])]),
                           depth = len([for (j = [0 : len(loops) - 1])
                                           if (j != k && scad_inside(q[0], loops[j])) j]))
                      (a > 0) == (depth % 2 == 0) ? q : reverse(q)],
         pts = [for (q = rings, p = q) p],
         n = len(pts),
         starts = [for (k = [0 : len(rings) - 1])
                       sum([for (j = [0 : k]) len(rings[j])]) - len(rings[k])],
         sv = is_list(scale) ? scale : [scale, scale],
         apex = sv[0] == 0 && sv[1] == 0,
         h1 = center ? -height / 2 : 0,
         levels = [for (k = [0 : apex ? slices - 1 : slices])
                       let (t = k / slices, rot = -twist * t,
                            s = [1 - (1 - sv[0]) * t, 1 - (1 - sv[1]) * t])
                       [for (p = pts)
                           [s[0] * (p[0] * cos(rot) - p[1] * sin(rot)),
                            s[1] * (p[0] * sin(rot) + p[1] * cos(rot)), h1 + height * t]]],
         vertices = concat([for (l = levels, v = l) v], apex ? [[0, 0, h1 + height]] : []),
         top = slices * n,
         sides = [for (j = [0 : slices - 1], k = [0 : len(rings) - 1],
                       i = [0 : len(rings[k]) - 1])
                      for (f = let (a = starts[k] + i,
                                    b = starts[k] + (i + 1) % len(rings[k]),
                                    p1 = j * n + a, c1 = j * n + b,
                                    p2 = apex && j == slices - 1 ? top : (j + 1) * n + a,
                                    c2 = apex && j == slices - 1 ? top : (j + 1) * n + b,
                                    first = twist == 0
                                            ? norm(vertices[p2] - vertices[c1])
                                              <= norm(vertices[p1] - vertices[c2])
                                            : (cross(pts[a], pts[b]) >= 0) != (twist > 0))
                               p2 == c2 ? [[p1, c1, p2]]
                               : first ? [[p1, c1, p2], [c1, c2, p2]]
                               : [[p1, c1, c2], [p1, c2, p2]])
                          f],
         flat = linear_extrude(profile, height = 1),
         fv = flat.vertices,
         tol = 1e-9 * max([for (p = pts) norm(p)]),
         where = [for (v = fv) [for (i = [0 : n - 1])
                                    if (abs(pts[i][0] - v[0]) + abs(pts[i][1] - v[1]) <= tol)
                                        i][0]],
         caps = [for (t = flat.triangles)
                     if (fv[t[0]][2] == 0 && fv[t[1]][2] == 0 && fv[t[2]][2] == 0)
                         [where[t[0]], where[t[1]], where[t[2]]]
                     else if (!apex && fv[t[0]][2] == 1 && fv[t[1]][2] == 1 && fv[t[2]][2] == 1)
                         [top + where[t[0]], top + where[t[1]], top + where[t[2]]]])
    polyhedron(vertices, concat(sides, caps));"""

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
    "scad_twist_slices": _TWIST,
    "scad_inside": _INSIDE,
    "scad_extrude": _EXTRUDE,
    "scad_scale_slices": _SCALE_SLICES,
    "scad_bool": _BOOL,
    "scad_each": _EACH,
}

#: helpers a helper calls
DEPENDS: dict[str, tuple[str, ...]] = {
    "scad_circle": ("scad_fragments",),
    "scad_sphere": ("scad_fragments",),
    "scad_twist_slices": ("scad_fragments",),
    "scad_extrude": ("scad_inside",),
}
