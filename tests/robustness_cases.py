"""Bad-input cases for every builtin and member, and the worker process that runs them.

Used by ``tests/test_robustness.py``. The cases are generated from the registry
(``cgdsl.eval.registry.BUILTINS`` and the members of the prelude's values), so a builtin
added later is covered without editing this file: each parameter of each builtin is
replaced, one at a time, by every value of :data:`BAD_VALUES` (wrong types, negative,
huge and infinite numbers, empty, ragged and wrong-shaped lists, degenerate and
non-finite points, functions that return nonsense or fail) while the other parameters
keep a valid value (:data:`BASE_ARGS`, or one derived from the annotation).

Run as a script, this module is the worker: ``python -m tests.robustness_cases SHARD
NSHARDS DIR`` evaluates every NSHARDS-th case in-process and prints one JSON line per
case with its outcome. Each case is a two-line script (``param`` lines that receive the
prelude's values, then the call) so errors carry real spans in a real source text.
Outcomes:

- ``ok``: evaluated; geometry in the result has finite coordinates, numbers are not NaN;
- ``error``: a :class:`~cgdsl.errors.CgdslError` whose span lies on the call line and
  whose rendering starts with ``FILE:LINE:COL: error:`` followed by the source line and
  a caret line;
- anything else is a failure: ``internal`` (a Python exception escaped a builtin, shown
  to the user as "internal error"), ``crash`` (an exception escaped the evaluator),
  ``nospan``, ``render``, ``nonfinite`` (NaN or infinite geometry returned silently),
  ``memory`` (refused only when an allocation failed), ``partial`` (files left behind by
  a failed build, or missing after a successful one), ``timeout`` (a hang: no answer
  within :data:`CASE_TIMEOUT` seconds).

The worker runs with its address space limited by the parent (4 GB): exhausting memory
kills it, and the parent reports the case that was running (written to stderr first).
"""

from __future__ import annotations

import inspect
import json
import math
import signal
import sys
import time
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# A case gets this long before it counts as a hang (generous: the machine is shared).
CASE_TIMEOUT = 30.0

# Script values every case can use; evaluated once per worker.
PRELUDE = """\
PTS2 = [[0, 0], [2, 0], [2, 1], [0, 1]];
PTS3 = [[0, 0, 0], [2, 0, 0], [2, 1, 1], [0, 1, 0]];
SQ = polygon(PTS2);
OPENP = polygon(PTS3, closed = false);
RING = polygon([[1, 0], [2, 0], [2, 1], [1, 1]]);
CAGE = box_cage();
TRI = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
           [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);
ROWS = [for (i = [0 : 3]) [for (j = [0 : 3]) [i, j, (i - 1.5) * (j - 1.5) / 4]]];
GRID = grid_cage(ROWS);
SURF = catmull_clark(CAGE, levels = 1);
SOLID = cube(1);
SOLID2 = translate([0.5, 0.5, 0.5]) cube(1);
FAR = translate([3, 0, 0]) cube(1);
NET = net(ROWS);
CURVE = bspline([[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0]]);
CURVE2 = bspline([[0, 1, 0], [1, -1, 0], [2, 1, 0], [3, -1, 0]]);
BSURF = bspline_surface(ROWS);
PL = plane();
F1 = x -> x;
"""

# Names defined by the prelude (passed to each case as `param NAME = undef;`).
PRELUDE_NAMES = [line.split("=", 1)[0].strip() for line in PRELUDE.splitlines()
                 if "=" in line and line[:1].isupper()]

IDENTITY4 = "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]"
TETRA_POINTS = "[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]"
TETRA_FACES = "[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]"

# A valid call of each builtin: named arguments (name -> expression), or for builtins
# with ``*args`` a list of positional expressions. Builtins missing here get arguments
# derived from their annotations (see `derived_args`), which may or may not be valid:
# either way every outcome must be a clean error or a success.
BASE_ARGS: dict[str, dict[str, str] | list[str]] = {
    "abs": {"x": "1"}, "acos": {"x": "0.5"}, "asin": {"x": "0.5"}, "atan": {"x": "1"},
    "atan2": {"y": "1", "x": "1"}, "ceil": {"x": "1.5"}, "floor": {"x": "1.5"},
    "round": {"x": "1.5"}, "sign": {"x": "-2"}, "sqrt": {"x": "4"}, "exp": {"x": "1"},
    "ln": {"x": "2"}, "log": {"x": "100"}, "pow": {"base": "2", "exponent": "3"},
    "sin": {"degrees": "30"}, "cos": {"degrees": "30"}, "tan": {"degrees": "30"},
    "rad": {"degrees": "30"}, "deg": {"radians": "1"},
    "clamp": {"x": "1", "lo": "0", "hi": "2"},
    "all": {"values": "[true]"}, "any": {"values": "[true]"},
    "assert": {"condition": "true"}, "error": {"message": '"stop"'},
    "concat": ["[1]", "[2]"], "zip": ["[1, 2]", "[3, 4]"], "max": ["1", "2"],
    "min": ["1", "2"], "str": ['"a"', "1"], "echo": ['"a"'],
    "cross": {"a": "[1, 0, 0]", "b": "[0, 1, 0]"}, "dot": {"a": "[1, 2]", "b": "[3, 4]"},
    "norm": {"v": "[3, 4]"}, "unit": {"v": "[3, 4]"},
    "lerp": {"a": "[0, 0]", "b": "[1, 2]", "t": "0.5"},
    "enumerate": {"values": "[1, 2]"}, "flatten": {"values": "[[1], [2]]"},
    "reverse": {"values": "[1, 2]"}, "sort": {"values": "[2, 1]"}, "sum": {"values": "[1, 2]"},
    "slice": {"values": "[1, 2, 3]", "start": "1"},
    "len": {"value": "[1]"}, "type": {"value": "1"},
    "map": {"fn": "F1", "values": "[1, 2]"}, "filter": {"fn": "x -> x > 1", "values": "[1, 2]"},
    "reduce": {"fn": "(a, b) -> a + b", "values": "[1, 2]", "initial": "0"},
    "export": ["SOLID", '"part.stl"'],  # value and file are positional-only
    # curves
    "chaikin": {"poly": "SQ", "levels": "2"}, "cut": {"poly": "SQ", "levels": "2"},
    "bspline_subdivide": {"poly": "SQ", "levels": "2"},
    "knot_subdivide": {"poly": "SQ", "levels": "2"},
    "cut_bound": {"poly": "SQ"}, "cut_limit_points": {"poly": "SQ"},
    # geometry
    "box": {"size": "1"}, "cube": {"size": "[1, 2, 3]"}, "cone": {"h": "1", "r1": "1"},
    "cylinder": {"h": "1", "r": "1"}, "sphere": {"r": "1"}, "torus": {"R": "2", "r": "0.5"},
    "union": ["SOLID", "SOLID2"], "difference": ["SOLID", "SOLID2"],
    "intersection": ["SOLID", "SOLID2"], "hull": ["SOLID", "SOLID2"],
    "rotate": ["[0, 0, 90]", "SOLID"],
    "import_mesh": {"path": '"cage.obj"'},
    "linear_extrude": {"profile": "SQ", "height": "1"},
    "rotate_extrude": {"profile": "RING"},
    "mirror": {"v": "[1, 0, 0]", "obj": "SOLID"}, "multmatrix": {"m": IDENTITY4, "obj": "SOLID"},
    "scale": {"v": "2", "obj": "SOLID"}, "translate": {"v": "[1, 0, 0]", "obj": "SOLID"},
    "polygon": {"points": "PTS2"}, "polyhedron": {"points": TETRA_POINTS, "faces": TETRA_FACES},
    "solid": {"value": "SURF"}, "offset": {"profile": "SQ", "r": "0.1"},
    # intersection
    "bezier": {"points": "[[0, 0, 0], [1, 1, 0], [2, 0, 0]]"},
    "bspline": {"points": "PTS3"}, "bspline_surface": {"points": "ROWS"},
    "interferes": {"a": "SOLID", "b": "SOLID2"}, "intersect": {"a": "CURVE", "b": "CURVE2"},
    "min_distance": {"a": "SOLID", "b": "FAR"}, "plane": {"normal": "[0, 0, 1]"},
    "section": {"surface": "BSURF", "plane": "PL"}, "tangent_points": {"a": "BSURF", "b": "PL"},
    # nets
    "affine_frame": {"cage": "CAGE", "levels": "1"}, "affine_frame_limits": {"cage": "CAGE"},
    "cut_net": {"net": "NET", "levels": "1"}, "refine_net": {"net": "NET"},
    "net": {"points": "ROWS"}, "net_bspline": {"net": "NET"}, "net_mesh": {"net": "NET"},
    "net_limit_normals": {"net": "NET"}, "net_limit_points": {"net": "NET"},
    "net_planarity": {"net": "NET"},
    "planar_quad_net": {"first_row": "[[0, 0, 0], [1, 0, 0], [2, 0, 0]]",
                        "first_column": "[[0, 0, 0], [0, 1, 0], [0, 2, 0.5]]"},
    # non-uniform
    "edge_loop": {"cage": "CAGE", "start": "[0, 1]"},
    "edges_across": {"cage": "CAGE", "vertices": "[0]"},
    "knots": {"cage": "CAGE", "interval": "2", "edges": "[[0, 1]]"},
    "knots_at": {"cage": "CAGE", "pairs": "[[0, 1]]", "interval": "2"},
    "nu_catmull_clark": {"cage": "CAGE", "levels": "1"},
    "nu_doo_sabin": {"cage": "CAGE", "levels": "1"},
    "nurbs_sphere": {"R": "1"}, "nurbs_torus": {"R": "2", "r": "0.5"},
    "with_weights": {"cage": "CAGE", "w": "[1, 2, 1, 1, 1, 1, 1, 1]"},
    # surfaces
    "boundary_edges": {"cage": "GRID"}, "box_cage": {"size": "[1, 2, 3]"},
    "cage": {"points": TETRA_POINTS, "faces": TETRA_FACES},
    "catmull_clark": {"cage": "CAGE", "levels": "1"}, "doo_sabin": {"cage": "CAGE", "levels": "1"},
    "corner": {"cage": "CAGE", "vertices": "[0]"}, "crease": {"cage": "CAGE", "edges": "[[0, 1]]"},
    "grid_cage": {"points": "ROWS"}, "map_vertices": {"cage": "CAGE", "fn": "F1"},
    "select_edges": {"cage": "CAGE", "where": "(a, b) -> true"},
    "select_vertices": {"cage": "CAGE", "where": "p -> true"},
    "subdivide": {"cage": "CAGE", "levels": "1"},
}

# Replacements for one argument at a time.
BAD_VALUES: list[str] = [
    # numbers: zero, negative, fractional, huge, infinite
    "0", "-1", "0.5", "-0.5", "2.5", "1e9", "-1e9", "1e300", "INF", "-INF",
    # other types
    "undef", "true", '"bad"', '""', "F1", "SOLID", "CAGE", "TRI", "SQ", "SURF", "NET", "CURVE",
    "PL",
    # lists: empty, too short or long, ragged, nested, non-numeric, non-finite, degenerate
    "[]", "[0]", "[1, 2]", "[1, 2, 3]", "[1, 2, 3, 4, 5]", "[0, 0, 0]", "[-1, -2, -3]",
    "[1e9, 1e9, 1e9]", "[[0, 0], [1]]", "[[[0]]]", '["a"]', "[undef]", "[[0, 1]]",
    "[[0, 0, 0], [INF, 0, 0], [0, 1, 0]]", "[[0, 0, 0], [0, 0, 0], [0, 0, 0]]",
    "[[0, 0, 0], [1e300, 0, 0], [0, 1e300, 0]]", "[[0, 99], [99, 0]]", "[[-1, 0, 1]]",
    "[[0, 1, 2, 3], [4, 5, 6]]", "[SQ]", "[SOLID, 1]",
    # index lists: infinite, beyond int64, fractional, negative
    "[INF]", "[0, INF]", "[1e300]", "[0.5, 1]", "[-1]", "[[0, 1e300]]", "[[0.5, 1]]",
    # functions of the wrong arity, returning nonsense, failing
    "x -> undef", "(a, b) -> [0, 0, 0]", "(k, i) -> -1", "(k, i) -> 1e9", '(k, i) -> "x"',
    'x -> error("boom")', "() -> 1",
]

# Hand-written scripts for what single-argument replacement does not reach: budgets,
# the language's own limits, arithmetic that could make NaN or infinity.
EXTRA_CASES: list[str] = [
    "r = chaikin(polygon([for (i = [0 : 99999]) [cos(i), sin(i)]]), levels = 40);",
    "r = cut(SQ, levels = 60);",
    "r = cut(SQ, tol = 1e-300);",
    "r = chaikin(SQ, tol = 1e-300);",
    "r = chaikin(SQ, tol = 1e-300, stop = \"measured\");",
    "r = bspline_subdivide(SQ, tol = 1e-300);",
    "r = catmull_clark(CAGE, levels = 40);",
    "r = doo_sabin(CAGE, levels = 40);",
    "r = affine_frame(CAGE, levels = 40);",
    "r = nu_catmull_clark(CAGE, levels = 40);",
    "r = nu_doo_sabin(CAGE, levels = 40);",
    "r = cut_net(NET, levels = 40);",
    "r = catmull_clark(CAGE, levels = 2, tol = 1e-300);",
    "r = box_cage(divisions = [100000, 100000, 100000]);",
    "r = sphere(r = 1, fn = 1e9);",
    "r = cylinder(r = 1, h = 1, fn = 1e8);",
    "r = torus(fn = 1e5, fn_minor = 1e5);",
    "r = sphere(r = 1, fs = 1e-300, fa = 1e-300);",
    "r = linear_extrude(SQ, height = 1, slices = 1e9);",
    "r = linear_extrude(SQ, height = 1, twist = 1e9);",
    "r = rotate_extrude(RING, fn = 1e9);",
    "r = polygon([for (i = [0 : 1999999]) [i, 0]]);",
    "r = [for (i = [0 : 1e9]) i];",
    "r = [0 : 1e-300 : 1];",
    "r = INF - INF;",
    "r = 0 / 0;",
    "r = INF * 0;",
    "r = 1e308 * 10;",
    "r = (-8) ^ (1 / 3);",
    "r = sqrt(-1);",
    "r = ln(0);",
    "r = acos(2);",
    "r = [1, 2] * [1, 2, 3];",
    "function f(x) = f(x + 1); r = f(0);",
    "function g(n) = n <= 0 ? [] : concat(g(n - 1), g(n - 1)); r = g(40);",
    "r = str([for (i = [0 : 1999999]) i]);",
    "function s(t, n) = n <= 0 ? t : s(str(t, t), n - 1); r = s(\"ab\", 40);",
    "r = intersect(BSURF, translate([0, 0, 0.1]) BSURF);",
    "r = intersect(BSURF, PL, tol = 1e-300);",
    "r = section(BSURF, plane(normal = [0, 0, 0]));",
    "r = plane(normal = [0, 0, 0]);",
    "r = crease(CAGE, [[0, 7]]);",
    "r = crease(CAGE, [[0, 0]]);",
    "r = corner(CAGE, [99]);",
    "r = knots(CAGE, interval = -1);",
    "r = knots(CAGE, edges = [[0, 7]], interval = 2);",
    "r = knots_at(CAGE, [[0, 7]], 2);",
    "r = with_weights(CAGE, [0, 1, 1, 1, 1, 1, 1, 1]);",
    "r = with_weights(CAGE, (i, p) -> -1);",
    "r = nu_catmull_clark(knots(CAGE, interval = 0), levels = 2);",
    "r = nu_doo_sabin(knots_at(CAGE, [[0, 1]], 0), levels = 2);",
    "r = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1, 2], [0, 1, 2]]);",
    "r = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 1]]);",
    "r = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 5]]);",
    "r = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, -1]]);",
    "r = cage([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2.5]]);",
    "r = catmull_clark(cage([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], "
    "[[0, 1, 2], [0, 1, 3], [0, 1, 4]]), levels = 1);",
    "r = polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]) - SOLID;",
    "r = SOLID - polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]);",
    "r = hull(polygon([[0, 0, 0], [1, 0, 0], [2, 0, 0]]));",
    "r = solid(GRID);",
    "r = solid(catmull_clark(GRID, levels = 1));",
    "r = scale(0, SOLID);",
    "r = scale([1, 0, 1], SOLID);",
    "r = multmatrix([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]], SOLID);",
    "r = rotate(1e300, SOLID);",
    "r = mirror([0, 0, 0], SOLID);",
    "r = translate([1e308, 1e308, 1e308]) scale(1e308) SOLID;",
    "r = map_vertices(CAGE, p -> [p[0], p[1]]);",
    "r = map_vertices(CAGE, p -> 1e308 * p);",
    "r = linear_extrude(polygon([[0, 0], [1, 0], [2, 0]]), height = 1);",
    "r = linear_extrude(polygon([[0, 0], [1, 1], [1, 0], [0, 1]]), height = 1);",
    "r = rotate_extrude(polygon([[-1, 0], [1, 0], [1, 1]]));",
    "r = cut(SQ, lam = 0.6, mu = 0.6, levels = 2);",
    "r = cut(SQ, lam = (k, i) -> 0.6, levels = 2);",
    "r = cut(SQ, lam = [0.25, 0.25], levels = 5);",
    "r = cut(polygon([[0, 0]]), levels = 2);",
    "r = cut(polygon([[0, 0], [0, 0], [0, 0]]), levels = 3);",
    "r = cut(polygon([[0, 0], [1, 0]], closed = false), tol = 1e-6);",
    "r = chaikin(polygon([[0, 0], [0, 0], [0, 0]]), tol = 1e-3);",
    "r = bspline_subdivide(SQ, degree = 2, knots = [0, 0, 0, 0], levels = 2);",
    "r = bspline_subdivide(SQ, degree = 3, knots = [-1, 1, 1, 1], levels = 2);",
    "r = bspline_subdivide(SQ, weights = [0, 1, 1, 1], levels = 2);",
    "r = bspline_subdivide(SQ, weights = [-1, 1, 1, 1], levels = 2);",
    "r = bspline_subdivide(SQ, degree = 7, levels = 2);",
    "r = bspline(PTS3, degree = 9);",
    "r = bspline(PTS3, knots = [0, 0, 0, 0, 1, 1, 1, 0]);",
    "r = bspline(PTS3, weights = [1, 0, 1, 1]);",
    "r = bspline_surface(ROWS, degree = [3, 9]);",
    "r = bspline_surface(ROWS, weights = [[1, 1], [1, 1]]);",
    "r = bezier([[[0, 0, 0], [1, 0, 0]], [[0, 1, 0]]]);",
    "r = net([[[0, 0, 0], [1, 0, 0]], [[0, 1, 0]]]);",
    "r = cut_net(NET, method = \"parallel-line\", levels = 2);",
    "r = cut_net(NET, tol = 1e-300);",
    "r = cut_net(NET, lam = 0.6, mu = 0.6, levels = 1);",
    "r = refine_net(NET, lam = [[0.25]], levels = 1);",
    "r = affine_frame(CAGE, mu = 0.6, levels = 1);",
    "r = affine_frame(CAGE, mu = (i) -> 0.2, levels = 1);",
    "r = planar_quad_net([[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [0, 1, 0]], alpha = 1e300);",
    "r = subdivide(CAGE, \"no-such-scheme\");",
    "r = subdivide(CAGE, \"catmull-clark\", levels = 1, bogus = 1);",
    "r = subdivide(CAGE, \"affine-frame\", levels = 1, mu = -1);",
    "r = edge_loop(CAGE, [0, 7]);",
    "r = SQ.exact.evaluate(2);",
    "r = CURVE.evaluate(-1);",
    "r = CURVE.evaluate(INF);",
    "r = BSURF.evaluate(5, 5);",
    "r = export(SOLID, \"/etc/passwd.stl\");",
    "r = export(SOLID, \"../x.stl\");",
    "r = export(SOLID, \"part.nope\");",
    "r = import_mesh(\"missing.obj\");",
    "r = import_mesh(\"../outside.obj\");",
    "r = import_mesh(\"/etc/passwd\");",
    "r = import_mesh(\"broken.obj\");",
    "r = import_mesh(\"nan.obj\");",
    "r = import_mesh(\"garbage.stl\");",
    "r = import_mesh(\"empty.off\");",
]

# Files the worker writes into its folder for import_mesh cases.
FILES: dict[str, str] = {
    "cage.obj": "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
    "broken.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
    "nan.obj": "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    "garbage.stl": "solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0\n",
    "empty.off": "",
}


@dataclass(frozen=True)
class Case:
    """One script to evaluate: ``label`` names it in reports."""

    label: str
    call: str  # the line after the param lines


def _annotation_sample(tp: Any, default: Any) -> str | None:
    """A plausible valid argument for a parameter annotated ``tp`` (None: leave it out)."""
    if default is not inspect.Parameter.empty:
        return None
    names = {float: "1", int: "2", bool: "true", str: '"x"', list: "[1, 2, 3]",
             tuple: "[1, 2, 3]"}
    if tp in names:
        return names[tp]
    by_class = {"ControlMesh": "CAGE", "Polygon": "SQ", "Solid": "SOLID", "Surface": "SURF",
                "Function": "F1", "RectNet": "NET", "Plane": "PL"}
    name = getattr(tp, "__name__", "")
    if name in by_class:
        return by_class[name]
    if typing.get_origin(tp) is typing.Literal:
        return json.dumps(typing.get_args(tp)[0])
    return "SQ"


def derived_args(fn: Any) -> dict[str, str] | list[str]:
    """Arguments for a builtin missing from :data:`BASE_ARGS`, from its annotations."""
    if fn.var_positional is not None:
        return ["SOLID", "SOLID2"] if fn.positional else ["1", "2"]
    args: dict[str, str] = {}
    for p in fn.positional + fn.keyword_only:
        sample = _annotation_sample(p.annotation, p.default)
        if sample is not None:
            args[p.name] = sample
    return args


def _call_text(name: str, args: dict[str, str] | list[str]) -> str:
    if isinstance(args, list):
        return f"{name}({', '.join(args)})"
    return f"{name}({', '.join(f'{k} = {v}' for k, v in args.items())})"


def _accepts(fn: Any, param: str, value: Any) -> bool:
    """Whether the registry's annotation check lets ``value`` through to ``param``."""
    from cgdsl.eval.registry import ArgumentMismatch, convert

    spec = next(p for p in fn.positional + fn.keyword_only if p.name == param)
    try:
        convert(spec.annotation, value)
    except ArgumentMismatch:
        return False
    return True


def builtin_cases(values: dict[str, Any] | None = None) -> Iterator[Case]:
    """Every builtin, every parameter replaced by bad values (plus the valid call).

    With ``values`` (bad value text -> evaluated value), a parameter whose annotation
    rejects a value gets only the first two such values: the registry's type check is
    one code path, exercised once per parameter; every value the annotation lets
    through reaches the builtin's own checks and is tried.
    """
    import cgdsl.eval.builtins
    from cgdsl.eval.registry import BUILTINS

    cgdsl.eval.builtins.load_all()  # every domain registers its builtins

    for name in sorted(BUILTINS):
        fn = BUILTINS[name]
        base = BASE_ARGS.get(name)
        if base is None:
            base = derived_args(fn)
        yield Case(f"{name}: valid call", f"r = {_call_text(name, base)};")
        if isinstance(base, list):
            for i in range(len(base)):
                for bad in BAD_VALUES:
                    args = list(base)
                    args[i] = bad
                    yield Case(f"{name}: positional {i} = {bad}", f"r = {_call_text(name, args)};")
            continue
        params = [p.name for p in fn.positional + fn.keyword_only]
        for param in params:
            rejected = 0
            for bad in BAD_VALUES:
                if values is not None and bad in values and not _accepts(fn, param, values[bad]):
                    rejected += 1
                    if rejected > 2:
                        continue
                args = dict(base)
                args[param] = bad
                yield Case(f"{name}: {param} = {bad}", f"r = {_call_text(name, args)};")
        if fn.var_keyword is not None:
            for bad in ("1", "undef", '"x"'):
                args = dict(base)
                args["no_such_option"] = bad
                yield Case(f"{name}: option no_such_option = {bad}",
                           f"r = {_call_text(name, args)};")


MEMBER_OWNERS = ["SQ", "OPENP", "CAGE", "TRI", "GRID", "SURF", "SOLID", "NET", "CURVE", "BSURF",
                 "PL"]
MEMBER_BAD = ["-1", "1e9", "INF", '"x"', "undef", "[]", "[[0, 99]]", "F1", "SOLID"]


def member_cases(prelude: dict[str, Any]) -> Iterator[Case]:
    """Every member of the prelude's values: read it; call methods with bad arguments."""
    from cgdsl.eval.registry import BuiltinFunction, member_names
    from cgdsl.eval.values import Function

    for owner in MEMBER_OWNERS:
        value = prelude[owner]
        for name in member_names(value):
            yield Case(f"{owner}.{name}", f"r = {owner}.{name};")
            try:
                attr = _read_member(value, name)
            except Exception:  # noqa: BLE001  (reading it is the case above)
                continue
            if isinstance(attr, (Function, BuiltinFunction)):
                for bad in MEMBER_BAD:
                    yield Case(f"{owner}.{name}({bad})", f"r = {owner}.{name}({bad});")
                    yield Case(f"{owner}.{name}({bad}, {bad})",
                               f"r = {owner}.{name}({bad}, {bad});")


def _read_member(value: Any, name: str) -> Any:
    from cgdsl.errors import Span
    from cgdsl.eval.evaluator import Interpreter
    from cgdsl.eval.registry import lookup_member

    return lookup_member(Interpreter(), value, name, Span("<member>", 1, 1, 1, 2))


def extra_cases() -> Iterator[Case]:
    for i, text in enumerate(EXTRA_CASES):
        yield Case(f"extra {i}: {text}", text)


def bad_values(prelude: dict[str, Any], root: Path) -> dict[str, Any]:
    """Each bad value text evaluated once (texts that fail to evaluate are left out)."""
    from cgdsl.errors import CgdslError
    from cgdsl.eval.evaluator import Interpreter

    out: dict[str, Any] = {}
    for text in BAD_VALUES:
        used = [n for n in PRELUDE_NAMES if n in text]
        header = " ".join(f"param {n} = undef;" for n in used)
        interp = Interpreter({n: prelude[n] for n in used}, root=root, strict_params=False)
        try:
            out[text] = interp.run_source(f"{header}\nv = {text};\n", "value.cg").names["v"]
        except CgdslError:
            continue
    return out


# Values to export in every format (most formats refuse most of them: cleanly).
EXPORT_VALUES = ["SOLID", "polyhedron([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])", "SURF",
                 "CAGE", "GRID", "TRI", "SQ", "OPENP", "NET", "CURVE", "BSURF", "PL", "1", '"x"',
                 "undef", "[]", "[SOLID, SOLID2]", "[SQ, RING]", "[SOLID, 1]", "F1"]
EXPORT_FORMATS = ["stl", "3mf", "obj", "off", "glb", "step", "svg", "dxf", "json", "png"]
EXPORT_OPTIONS = ["name = 1", 'name = ""', "stroke = -1", "tol = -1", "tol = 0", "bogus = 1",
                  "exact = true", 'faceted = "x"', "name = [1, 2]"]


def export_cases() -> Iterator[Case]:
    """Every value in every format, and odd options: written by the worker (``build``)."""
    for ext in EXPORT_FORMATS:
        for value in EXPORT_VALUES:
            yield Case(f"export .{ext}: {value}", f'export({value}, "out.{ext}");')
        for option in EXPORT_OPTIONS:
            for value in ("SOLID", "SQ"):
                yield Case(f"export .{ext}: {value}, {option}",
                           f'export({value}, "out.{ext}", {option});')


# Odd but constructible cages (a construction that fails must fail cleanly too).
ODD_CAGES = {
    "pillow": "cage([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2, 3], [3, 2, 1, 0]])",
    "bowtie": "cage([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], "
              "[[0, 1, 2], [0, 3, 4]])",
    "single_triangle": "cage([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])",
    "fan40": "cage(concat([[0, 0, 0]], [for (k = [0 : 39]) [cos(9 * k), sin(9 * k), 0]]), "
             "[for (k = [0 : 39]) [0, 1 + k, 1 + (k + 1) % 40]])",
    "coincident": "cage([[0, 0, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2, 3]])",
    "collinear": "cage([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], [[0, 1, 2, 3]])",
    "unused_vertex": "cage([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], [[0, 1, 2]])",
    "ngon": "cage([for (k = [0 : 99]) [cos(3.6 * k), sin(3.6 * k), 0]], [[for (k = [0 : 99]) k]])",
    "mixed": "cage([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]], "
             "[[0, 1, 2, 3], [1, 4, 2]])",
    "weighted": "with_weights(CAGE, [1, 2, 1, 0.001, 1, 1000, 1, 1])",
    "creased": "corner(crease(CAGE, [[0, 1], [1, 3]], sharpness = 2.5), [0], sharpness = 0.5)",
    "zero_knots": "knots(CAGE, interval = 0)",
    "huge": "map_vertices(CAGE, p -> 1e300 * p)",
    "tiny": "map_vertices(CAGE, p -> 1e-300 * p)",
    "small": "map_vertices(CAGE, p -> 1e-4 * p)",
    "large": "map_vertices(CAGE, p -> 1e4 * p)",
    "tetra": "TRI",
    "open_grid": "GRID",
}
SCHEME_CALLS = [
    'subdivide(X, "catmull-clark", levels = 2)', 'subdivide(X, "doo-sabin", levels = 2)',
    'subdivide(X, "affine-frame", levels = 2)', 'subdivide(X, "nu-catmull-clark", levels = 2)',
    'subdivide(X, "nu-doo-sabin", levels = 2)', "catmull_clark(X, levels = 0)",
    "catmull_clark(X, levels = 1, limit = true)",
    'catmull_clark(X, levels = 1, boundary = "edge-and-corner")',
    "catmull_clark(X, levels = 1, tol = 1e-3)", "doo_sabin(X, levels = 1)",
    "affine_frame(X, mu = 0.3, levels = 1)", "affine_frame_limits(X)",
    "nu_catmull_clark(X, levels = 1)", "nu_doo_sabin(X, levels = 1)", "boundary_edges(X)",
    "solid(X)", "solid(catmull_clark(X, levels = 1))", "X.euler", "X.closed",
    'edge_loop(X, [0, 1])', "select_edges(X, (a, b) -> true)",
]
# None left out of the STEP sweep: high-valence cages (fan40, ngon) used to need more than
# the sweep's 4 GB while fitting; cgdsl.kernel.patches.exact now refuses them up front.
STEP_TOO_HEAVY: set[str] = set()
# Exact STEP (patch extraction, fitting, sewing) of the odd cages' surfaces.
STEP_CALLS = [
    'export(catmull_clark(X, levels = 1), "out.step")',
    'export(doo_sabin(X, levels = 1), "out.step")',
    'export(nu_catmull_clark(X, levels = 1), "out.step")',
    'export(solid(catmull_clark(X, levels = 1)) - translate([0.2, 0.2, -2]) cylinder(r = 0.1, '
    'h = 4), "out.step")',
]


def cage_cases() -> Iterator[Case]:
    """Every scheme and cage query on every odd cage."""
    for name, text in ODD_CAGES.items():
        for call in SCHEME_CALLS:
            yield Case(f"cage {name}: {call}", f"X = {text}; r = {call};")
        if name in STEP_TOO_HEAVY:
            continue
        for call in STEP_CALLS:
            yield Case(f"cage {name}: {call}", f"X = {text}; {call};")


PAIRS_PER_BUILTIN = 12


def pair_cases(values: dict[str, Any]) -> Iterator[Case]:
    """Two parameters replaced at once (a fixed random sample of values each accepts)."""
    import random

    from cgdsl.eval.registry import BUILTINS

    for name in sorted(BUILTINS):
        fn = BUILTINS[name]
        base = BASE_ARGS.get(name)
        if base is None:
            base = derived_args(fn)
        params = [p.name for p in fn.positional + fn.keyword_only]
        if isinstance(base, list) or len(params) < 2:
            continue
        accepted = {p: [b for b in BAD_VALUES if b in values and _accepts(fn, p, values[b])]
                    for p in params}
        usable = [p for p in params if accepted[p]]
        if len(usable) < 2:
            continue
        rng = random.Random(name)  # the same sample every run
        for _ in range(PAIRS_PER_BUILTIN):
            first, second = rng.sample(usable, 2)
            args = dict(base)
            args[first] = rng.choice(accepted[first])
            args[second] = rng.choice(accepted[second])
            yield Case(f"{name}: {first} = {args[first]}, {second} = {args[second]}",
                       f"r = {_call_text(name, args)};")


def all_cases(prelude: dict[str, Any], root: Path) -> list[Case]:
    values = bad_values(prelude, root)
    return [*builtin_cases(values), *pair_cases(values), *member_cases(prelude),
            *extra_cases(), *export_cases(), *cage_cases()]


# ---------------------------------------------------------------------------------------
# The worker


class _Hang(BaseException):
    """Raised by the alarm: a BaseException, so no `except Exception` swallows it."""


def _on_alarm(signum: int, frame: Any) -> None:
    raise _Hang()


def _nonfinite(value: Any, depth: int = 0, inf_given: bool = True) -> str | None:
    """Where ``value`` (a result) holds NaN, infinite geometry, or (when the script
    never wrote INF: ``inf_given`` False) an infinite number from overflow; else None."""
    if depth > 6:
        return None
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        return "INF from finite input (overflow)" if math.isinf(value) and not inf_given else None
    if isinstance(value, tuple):
        for item in value[:10_000]:
            where = _nonfinite(item, depth + 1, inf_given)
            if where:
                return where
        return None
    for attr in ("points", "vertices", "weights", "mesh", "poles", "control_points", "origin",
                 "normal", "knots"):
        sub = getattr(value, attr, None) if not isinstance(value, (str, bytes)) else None
        if sub is None or callable(sub):
            continue
        if isinstance(sub, np.ndarray) and sub.dtype.kind == "f":
            if not np.isfinite(sub).all():
                return f"non-finite {type(value).__name__}.{attr}"
        elif attr == "mesh":
            where = _nonfinite(sub, depth + 1)
            if where:
                return where
    return None


def run_case(case: Case, prelude: dict[str, Any], root: Path, label: str) -> dict[str, Any]:
    """Evaluate one case; returns its outcome record."""
    from cgdsl.errors import CgdslError
    from cgdsl.eval.diagnostics import render_error
    from cgdsl.eval.evaluator import Interpreter
    from cgdsl.eval.registry import InternalError

    used = [n for n in PRELUDE_NAMES if n in case.call]
    header = " ".join(f"param {n} = undef;" for n in used)
    text = f"{header}\n{case.call}\n"
    interp = Interpreter({n: prelude[n] for n in used}, root=root, strict_params=False)
    record: dict[str, Any] = {"label": case.label, "script": text}
    started = time.perf_counter()
    signal.setitimer(signal.ITIMER_REAL, CASE_TIMEOUT)
    try:
        result = interp.run_source(text, label)
    except _Hang:
        record.update(outcome="timeout", detail=f"no answer within {CASE_TIMEOUT:g} s")
        return record
    except CgdslError as exc:
        signal.setitimer(signal.ITIMER_REAL, 0)
        rendered = render_error(exc, interp.sources)
        record["detail"] = rendered
        lines = rendered.split("\n")
        span = exc.span
        if isinstance(exc, InternalError):
            record["outcome"] = "internal"
        elif "out of memory" in exc.message:
            # a MemoryError under the worker's 4 GB limit: no budget refused it beforehand,
            # so without the limit it would take the machine's memory
            record["outcome"] = "memory"
        elif span is None or span.file != label:
            record["outcome"] = "nospan"
        elif not (lines[0].startswith(f"{label}:{span.line}:{span.column}: error: ")
                  and len(lines) >= 3 and "|" in lines[1] and "^" in lines[2]):
            record["outcome"] = "render"
        else:
            record["outcome"] = "error"
        return record
    except Exception as exc:  # noqa: BLE001  (what this test is looking for)
        signal.setitimer(signal.ITIMER_REAL, 0)
        record.update(outcome="crash", detail=f"{type(exc).__name__}: {exc}")
        return record
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        record["seconds"] = round(time.perf_counter() - started, 3)
    where = _nonfinite(result.names.get("r"), inf_given="INF" in case.call)
    if where:
        record.update(outcome="nonfinite", detail=where)
        return record
    record["outcome"] = "ok"
    if result.exports:
        _write(record, result, root / "out", label)
    return record


def _write(record: dict[str, Any], result: Any, out: Path, label: str) -> None:
    """The build step: all files written and non-empty, or a clean error and none."""
    import shutil

    from cgdsl.errors import CgdslError
    from cgdsl.eval.build import write_exports
    from cgdsl.eval.diagnostics import render_error

    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    started = time.perf_counter()
    signal.setitimer(signal.ITIMER_REAL, CASE_TIMEOUT)
    try:
        write_exports(result, out)
    except _Hang:
        record.update(outcome="timeout", detail=f"writing: no answer within {CASE_TIMEOUT:g} s")
        return
    except CgdslError as exc:
        signal.setitimer(signal.ITIMER_REAL, 0)
        left = sorted(p.name for p in out.rglob("*"))
        rendered = render_error(exc, result.sources)
        record["detail"] = rendered
        if left:
            record.update(outcome="partial", detail=f"left behind: {left}; {rendered}")
        elif "out of memory" in exc.message:
            record["outcome"] = "memory"
        elif exc.span is None or exc.span.file != label:
            record["outcome"] = "nospan"
        elif not rendered.startswith(f"{label}:{exc.span.line}:{exc.span.column}: error: "):
            record["outcome"] = "render"
        else:
            record["outcome"] = "error"
        return
    except Exception as exc:  # noqa: BLE001  (what this test is looking for)
        record.update(outcome="crash", detail=f"writing: {type(exc).__name__}: {exc}")
        return
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        record["seconds"] = round(record.get("seconds", 0) + time.perf_counter() - started, 3)
    written = [out / e.name for e in result.exports]
    missing = [p.name for p in written if not p.is_file() or p.stat().st_size == 0]
    if missing:
        record.update(outcome="partial", detail=f"missing or empty after success: {missing}")


def load_prelude(root: Path) -> dict[str, Any]:
    from cgdsl.eval.evaluator import Interpreter

    return dict(Interpreter(root=root).run_source(PRELUDE, "prelude.cg").names)


def main(argv: list[str]) -> int:
    shard, n_shards, folder = int(argv[0]), int(argv[1]), Path(argv[2])
    only = argv[3] if len(argv) > 3 else None
    folder.mkdir(parents=True, exist_ok=True)
    for name, content in FILES.items():
        (folder / name).write_text(content)
    signal.signal(signal.SIGALRM, _on_alarm)
    prelude = load_prelude(folder)
    cases = all_cases(prelude, folder)
    from cgdsl.eval.registry import BUILTINS

    # what this process registered (the test process may hold test-only builtins)
    print(json.dumps({"builtins": sorted(BUILTINS)}), flush=True)
    for i, case in enumerate(cases):
        if i % n_shards != shard or (only and only not in case.label):
            continue
        # the parent reads this if the process dies (memory limit, segfault)
        print(json.dumps({"begin": case.label, "script": case.call}), file=sys.stderr,
              flush=True)
        record = run_case(case, prelude, folder, "case.cg")
        print(json.dumps(record), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
