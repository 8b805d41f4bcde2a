"""Language builtins of the non-uniform area: knot intervals, weights, NU schemes.

Script functions::

    knots(cage, interval, edges=undef, default=undef) -> cage with knot intervals
        edges: [i, j] pairs or edge indices; undef = every edge. ``default`` first sets
        every edge. The interval is stored per edge (NU Catmull-Clark) and at both ends
        of the edge (NU Doo-Sabin).
    knots_at(cage, pairs, interval)     -> NU Doo-Sabin only: the interval at vertex i
        along edge (i, j) for each [i, j]
    edge_loop(cage, [i, j])             -> the vertices of the edge loop through i -> j
        (straight on through vertices with four edges; stops where it closes or cannot go on)
    edges_across(cage, vertices)        -> the edges with exactly one end in ``vertices``:
        zero intervals on them make a crease along that vertex loop
    with_weights(cage, w)               -> rational cage; w a list (one per vertex) or a
        function (i, p) -> weight; weights must be > 0
    nurbs_torus(R, r, scheme="nu-catmull-clark"), nurbs_sphere(R, scheme=...)
                                        -> exact rational cages (weights and intervals)
    nu_catmull_clark(cage, levels=3, boundary="edge-only", knots=undef, weld=true,
                     tol=undef, limit=false)
        limit: vertices on the limit surface with its normals (exact on tensor regions);
        tol: without limit, levels until every vertex is within tol of the limit
    nu_doo_sabin(cage, levels=3, boundary="chaikin", knots=undef, weld=true)
        weld merges the coincident points that zero intervals make (faces without area)

Members: ``cage.knots(interval=..., edges=...)``, ``cage.knots_at(pairs, interval)``,
``cage.with_weights(w)``. ``subdivide(cage, "nu-catmull-clark", levels=...)`` works too.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from cgdsl.eval import nonuniform_io  # noqa: F401
from cgdsl.eval import surfaces as registry_surfaces
from cgdsl.eval.registry import Ctx, Function, builtin, member
from cgdsl.eval.values import is_number, is_whole, show
from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage, nurbs_torus_cage
from cgdsl.model import ControlMesh, Surface, frozen_array

#: Longest edge loop followed (loops on cages are short; this bounds a runaway walk).
MAX_LOOP = 100_000


def _interval(ctx: Ctx, v: float, name: str) -> float:
    if not math.isfinite(v) or v < 0:
        raise ctx.error(f"`{name}` must be a finite number >= 0, got {v}", arg=name)
    return float(v)


def _edge_ids(ctx: Ctx, cage: ControlMesh, edges: Any, name: str = "edges") -> np.ndarray:
    t = cage.topology
    if edges is None:
        return np.arange(t.n_edges)
    if not isinstance(edges, tuple):
        raise ctx.error(f"`{name}` must be a list of [i, j] pairs or edge indices", arg=name)
    if len(edges) == 2 and t.n_edges > 0 and all(
            is_number(v) and abs(v) < 2**62 for v in edges):
        # [i, j] is one pair when it names an edge; otherwise two edge indices
        e = t.edge_index(np.array([[int(edges[0]), int(edges[1])]]))[0]
        if e >= 0 and all(float(v) == int(v) for v in edges):
            return np.array([e])
    ids = []
    for k, item in enumerate(edges):
        if is_number(item):
            if not is_whole(item) or not 0 <= int(item) < t.n_edges:
                raise ctx.error(
                    f"`{name}`: item {k}: edge index {item} does not exist (the cage has "
                    f"{t.n_edges} edges)",
                    arg=name,
                )
            ids.append(int(item))
        elif isinstance(item, tuple) and len(item) == 2 and all(is_whole(v) for v in item):
            i, j = int(item[0]), int(item[1])
            e = int(t.edge_index(np.array([[i, j]]))[0])
            if e < 0 or float(item[0]) != i or float(item[1]) != j:
                raise ctx.error(
                    f"`{name}`: item {k}: there is no edge between vertices {item[0]} and "
                    f"{item[1]}",
                    arg=name,
                )
            ids.append(e)
        else:
            raise ctx.error(f"`{name}`: item {k} must be [i, j] or an edge index", arg=name)
    return np.asarray(ids, dtype=np.int64)


def _current(cage: ControlMesh) -> tuple[np.ndarray, np.ndarray]:
    t = cage.topology
    ki = cage.knot_intervals or {}
    edge = np.array(ki["edge"], dtype=np.float64) if "edge" in ki else np.ones(t.n_edges)
    if "slot" in ki:
        slot = np.array(ki["slot"], dtype=np.float64)
    elif "corner" in ki:
        slot = nu.corner_slot_intervals(t, ki["corner"])
    else:
        slot = np.stack([edge, edge], axis=1)
    return edge, slot


@builtin("knots")
def knots(
    ctx: Ctx,
    cage: ControlMesh,
    interval: float = 1.0,
    edges: Any = None,
    default: float | None = None,
) -> ControlMesh:
    """Set knot intervals on edges (all of them when ``edges`` is undef)."""
    iv = _interval(ctx, interval, "interval")
    ids = _edge_ids(ctx, cage, edges)
    edge, slot = _current(cage)
    if default is not None:
        dv = _interval(ctx, default, "default")
        edge[:] = dv
        slot[:] = dv
    edge[ids] = iv
    slot[ids] = iv
    return dataclasses.replace(
        cage, knot_intervals={"edge": frozen_array(edge), "slot": frozen_array(slot)}
    )


member(ControlMesh, "knots")(knots)


@builtin("knots_at")
def knots_at(ctx: Ctx, cage: ControlMesh, pairs: list, interval: float) -> ControlMesh:
    """NU Doo-Sabin intervals: at vertex i along edge (i, j), for each [i, j] of ``pairs``."""
    iv = _interval(ctx, interval, "interval")
    t = cage.topology
    edge, slot = _current(cage)
    if len(pairs) == 2 and all(is_number(v) for v in pairs):
        pairs = (pairs,)
    for k, p in enumerate(pairs):
        if not (isinstance(p, tuple) and len(p) == 2 and all(is_whole(v) for v in p)):
            raise ctx.error(f"`pairs`: item {k} must be a pair [i, j] of vertex indices",
                            arg="pairs")
        i, j = int(p[0]), int(p[1])
        e = int(t.edge_index(np.array([[i, j]]))[0])
        if e < 0:
            raise ctx.error(
                f"`pairs`: item {k}: there is no edge between vertices {i} and {j}", arg="pairs"
            )
        slot[e, 0 if t.edges[e, 0] == i else 1] = iv
    return dataclasses.replace(
        cage, knot_intervals={"edge": frozen_array(edge), "slot": frozen_array(slot)}
    )


member(ControlMesh, "knots_at")(knots_at)


@builtin("edge_loop")
def edge_loop(ctx: Ctx, cage: ControlMesh, start: list) -> tuple:
    """Vertices of the edge loop starting along edge [i, j]."""
    t = cage.topology
    if not (isinstance(start, tuple) and len(start) == 2 and all(is_whole(v) for v in start)):
        raise ctx.error("`start` must be a pair [i, j] of joined vertices", arg="start")
    i, j = int(start[0]), int(start[1])
    if t.edge_index(np.array([[i, j]]))[0] < 0:
        raise ctx.error(f"`start`: there is no edge between vertices {i} and {j}", arg="start")
    # Neighbours in rotation order, from the half-edges (cages are small: not a hot path).
    nbrs: dict[int, list[int]] = {}
    rings_off, ring = _rings(t)
    fv, nxt = t.face_vertices, t.corner_next
    loop = [i, j]
    prev, cur = i, j
    for _ in range(MAX_LOOP):
        if t.vertex_is_boundary[cur] or t.vertex_valence[cur] != 4:
            break
        if cur not in nbrs:
            cs = ring[rings_off[cur] : rings_off[cur + 1]]
            nbrs[cur] = [int(fv[nxt[c]]) for c in cs]
        ns = nbrs[cur]
        nxt_v = ns[(ns.index(prev) + 2) % 4]
        if nxt_v == loop[0]:
            break
        loop.append(nxt_v)
        prev, cur = cur, nxt_v
    return tuple(float(v) for v in loop)


def _rings(t: Any) -> tuple[np.ndarray, np.ndarray]:
    from cgdsl.kernel.subdivision.quad_split import vertex_rings

    return vertex_rings(t)


@builtin("edges_across")
def edges_across(ctx: Ctx, cage: ControlMesh, vertices: list) -> tuple:
    """Edges with exactly one end among ``vertices`` (as [i, j] pairs)."""
    t = cage.topology
    inside = np.zeros(t.n_vertices, dtype=bool)
    for k, v in enumerate(vertices):
        if not is_whole(v) or not 0 <= int(v) < t.n_vertices:
            raise ctx.error(f"`vertices`: item {k}: no vertex {show(v, 60)}", arg="vertices")
        inside[int(v)] = True
    e = t.edges
    sel = inside[e[:, 0]] != inside[e[:, 1]]
    return tuple((float(a), float(b)) for a, b in e[sel].tolist())


@builtin("with_weights")
def with_weights(ctx: Ctx, cage: ControlMesh, w: Any) -> ControlMesh:
    """A rational cage: weights from a list (one per vertex) or a function (i, p) -> w."""
    n = cage.topology.n_vertices
    if isinstance(w, Function):
        x = np.asarray(cage.vertices)
        vals = []
        for i in range(n):  # a script callback per cage vertex; cages are small
            r = ctx.call(w, float(i), tuple(x[i].tolist()))
            if not is_number(r):
                raise ctx.error(f"`w` must return a number, got {show(r, 60)} for vertex {i}",
                                arg="w")
            vals.append(float(r))
        arr = np.asarray(vals)
    elif isinstance(w, tuple) and all(is_number(v) for v in w):
        arr = np.asarray(w, dtype=np.float64)
    elif is_number(w):
        arr = np.full(n, float(w))
    else:
        raise ctx.error("`w` must be a number, a list of numbers or a function (i, p)", arg="w")
    return dataclasses.replace(cage, weights=frozen_array(nu.check_weights(arr, n)))


member(ControlMesh, "with_weights")(with_weights)


def _scheme(ctx: Ctx, scheme: str) -> str:
    if scheme not in (nu.NU_CC, nu.NU_DS):
        raise ctx.error(f"`scheme` must be {nu.NU_CC!r} or {nu.NU_DS!r}, got {scheme!r}",
                        arg="scheme")
    return scheme


def _cage_of(rc: Any) -> ControlMesh:
    key = "edge" if rc.scheme == nu.NU_CC else "slot"
    return ControlMesh(
        vertices=frozen_array(rc.points),
        topology=rc.topology,
        weights=frozen_array(rc.weights),
        knot_intervals={key: frozen_array(rc.intervals)},
    )


@builtin("nurbs_torus")
def nurbs_torus(ctx: Ctx, R: float, r: float, scheme: str = nu.NU_CC) -> ControlMesh:
    """An exact rational torus cage about z (major radius R, tube radius r)."""
    return _cage_of(nurbs_torus_cage(R, r, _scheme(ctx, scheme)))


@builtin("nurbs_sphere")
def nurbs_sphere(ctx: Ctx, R: float, scheme: str = nu.NU_CC) -> ControlMesh:
    """An exact rational sphere cage of radius R (poles: rows of coincident vertices)."""
    return _cage_of(nurbs_sphere_cage(R, _scheme(ctx, scheme)))


@builtin("nu_catmull_clark")
def nu_catmull_clark(
    ctx: Ctx,
    cage: ControlMesh,
    levels: int = 3,
    boundary: str = "edge-only",
    knots: Any = None,
    weld: bool = True,
    tol: float | None = None,
    limit: bool = False,
) -> Surface:
    """Non-uniform (rational) Catmull-Clark with the cage's knot intervals (18.7);
    ``limit`` puts the vertices on the limit surface (cgdsl.eval.limit_meshes)."""
    return registry_surfaces.subdivide(
        cage, nu.NU_CC, levels, boundary=boundary, knots=knots, weld=weld, tol=tol,
        limit=limit,
    )


@builtin("nu_doo_sabin")
def nu_doo_sabin(
    ctx: Ctx,
    cage: ControlMesh,
    levels: int = 3,
    boundary: str = "chaikin",
    knots: Any = None,
    weld: bool = True,
    tol: float | None = None,
) -> Surface:
    """Non-uniform (rational) Doo-Sabin with the cage's knot intervals (18.7.9)."""
    return registry_surfaces.subdivide(
        cage, nu.NU_DS, levels, boundary=boundary, knots=knots, weld=weld, tol=tol
    )
