"""Knot intervals for the non-uniform schemes: JSON files, cage data, scheme handlers.

``cgdsl subdivide --scheme nu-catmull-clark | nu-doo-sabin --knots KNOTS.json``: the JSON
object maps ``"i,j"`` (0-based vertex indices) to an interval. For NU Catmull-Clark it
is the interval of edge (i, j), given in either order (giving both orders with different
values is an error); for NU Doo-Sabin it is the interval at vertex i along edge (i, j).
Edges not named get 1. Errors name the key: an edge that does not exist, a malformed key,
a value that is not a finite number >= 0.

Cages carry intervals in ``ControlMesh.knot_intervals``: ``{"edge": (E,)}`` for NU
Catmull-Clark; ``{"slot": (E, 2)}`` (at vertex ``edges[e, k]`` along edge e) or
``{"corner": (H,)}`` (at each corner's vertex along its outgoing edge) for NU Doo-Sabin.
Rational weights come from ``ControlMesh.weights`` (OBJ ``v x y z w``) and the refined
mesh carries its weights and fine intervals, so rational output is written the same way.
By default the output merges the vertices joined by zero-length edges (coincident points
from zero intervals; sphere poles), so it has no faces without area; ``weld=false`` keeps
the refined control mesh and its fine intervals.

This module registers the schemes "nu-catmull-clark" and "nu-doo-sabin" in
:data:`cgdsl.eval.surfaces.SCHEMES` when imported (the non-uniform builtins import it).
"""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from cgdsl.errors import CgdslError, CgdslWarning, GeometryError, ImportFailed, ParameterError
from cgdsl.inputs import read_regular_bytes
from cgdsl.kernel.subdivision import nonuniform as nu
from cgdsl.kernel.subdivision.nonuniform_shapes import weld_zero_edges
from cgdsl.kernel.subdivision.topology import Topology
from cgdsl.model import ControlMesh, Surface, frozen_array

__all__ = [
    "read_knots_json",
    "knots_from_mapping",
    "cage_intervals",
    "nu_surface",
]

_KEY = re.compile(r"^\s*(-?\d+)\s*,\s*(-?\d+)\s*$")


def read_knots_json(path: str | Path, topology: Topology, scheme: str) -> np.ndarray:
    """Read a ``--knots`` file into the intervals of ``scheme`` on ``topology``.

    Returns:
        (E,) edge intervals (NU Catmull-Clark) or (E, 2) slot intervals (NU Doo-Sabin).

    Raises:
        ImportFailed: the file is missing, unreadable or not JSON.
        ParameterError: a bad key or value, or an edge that does not exist.
    """
    p = Path(path)
    try:
        text = read_regular_bytes(p, what="knots file").decode("utf-8")
    except CgdslError as exc:  # missing, a FIFO or /dev/zero, too large
        raise ImportFailed(f"--knots: cannot read {exc.message}") from None
    except UnicodeDecodeError as exc:
        raise ImportFailed(f"--knots: {p} is not UTF-8 text ({exc.reason})") from None
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise ImportFailed(f"--knots: {p} is not valid JSON ({exc})") from None
    return knots_from_mapping(data, topology, scheme, source=str(p))


def knots_from_mapping(
    data: Any, topology: Topology, scheme: str, source: str = "knots"
) -> np.ndarray:
    """Intervals from a mapping ``{"i,j": interval}`` (see the module docstring)."""
    if scheme not in (nu.NU_CC, nu.NU_DS):
        raise ParameterError(f"{source}: knot intervals are for {nu.NU_CC} or {nu.NU_DS}")
    if not isinstance(data, dict):
        raise ParameterError(
            f'{source}: expected a JSON object mapping "i,j" to an interval, got '
            f"{type(data).__name__}"
        )
    t = topology
    cc = scheme == nu.NU_CC
    out = np.ones(t.n_edges) if cc else np.ones((t.n_edges, 2))
    seen: dict[int, tuple[str, float]] = {}
    for key, value in data.items():
        m = _KEY.match(str(key))
        if m is None:
            raise ParameterError(f'{source}: key {key!r} must be "i,j" (two vertex indices)')
        i, j = int(m.group(1)), int(m.group(2))
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(f"{source}: interval of {key!r} must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v) or v < 0:
            raise ParameterError(
                f"{source}: interval of {key!r} is {v}; intervals must be finite and >= 0"
            )
        e = int(t.edge_index(np.array([[i, j]]))[0]) if i != j else -1
        if e < 0:
            raise ParameterError(
                f"{source}: {key!r} names no edge: vertices {i} and {j} are not joined "
                f"(the mesh has {t.n_vertices} vertices)"
            )
        if cc:
            if e in seen and seen[e][1] != v:
                raise ParameterError(
                    f"{source}: edge ({i}, {j}) is given twice with different intervals "
                    f"({seen[e][0]!r}: {seen[e][1]}, {key!r}: {v})"
                )
            seen[e] = (str(key), v)
            out[e] = v
        else:
            out[e, 0 if t.edges[e, 0] == i else 1] = v
    return out


def cage_intervals(cage: ControlMesh, scheme: str) -> np.ndarray | None:
    """The intervals a cage carries for ``scheme`` (None: all 1), validated."""
    ki = cage.knot_intervals or {}
    t = cage.topology
    if scheme == nu.NU_CC:
        d = ki.get("edge")
        return None if d is None else nu.check_edge_intervals(t, d)
    if "slot" in ki:
        return nu.check_slot_intervals(t, ki["slot"])
    if "corner" in ki:
        return nu.check_slot_intervals(t, nu.corner_slot_intervals(t, ki["corner"]))
    if "edge" in ki:  # per-edge intervals used at both ends
        d = nu.check_edge_intervals(t, ki["edge"])
        return np.stack([d, d], axis=1)
    return None


def _intervals_for(cage: ControlMesh, scheme: str, knots: Any) -> np.ndarray | None:
    if knots is None:
        return cage_intervals(cage, scheme)
    if isinstance(knots, str | Path):
        return read_knots_json(knots, cage.topology, scheme)
    if isinstance(knots, dict):
        return knots_from_mapping(knots, cage.topology, scheme)
    try:
        arr = np.asarray(knots, dtype=np.float64)
    except (TypeError, ValueError):
        from cgdsl.eval.values import type_name

        what = "one per edge" if scheme == nu.NU_CC else "one per face corner"
        raise ParameterError(
            f"knots must be a list of intervals ({what}), a mapping or a .json file name; "
            f"got {type_name(knots)}") from None
    if scheme == nu.NU_CC:
        return nu.check_edge_intervals(cage.topology, arr)
    return nu.check_slot_intervals(cage.topology, arr)


def nu_surface(
    cage: ControlMesh,
    scheme: str,
    levels: int,
    boundary: str | None = None,
    knots: Any = None,
    limit: bool = False,
    weld: bool = True,
    tol: float | None = None,
) -> Surface:
    """Subdivide ``cage`` with a non-uniform scheme (rationally if it has weights).

    With ``limit`` (NU Catmull-Clark, every face in an exact tensor-product region) the
    mesh is the exact limit patches sampled at 2^levels points per knot span: its
    vertices lie ON the limit surface (``tol``, accepted only then, is met at any level).

    Args:
        boundary: NU CC "edge-only" (default) / "edge-and-corner"; NU DS "chaikin"
            (default; "edge-only" and "edge-and-corner" mean the same) / "none".
        knots: a ``{"i,j": d}`` mapping, a JSON path or an interval array; None uses the
            cage's ``knot_intervals`` (or all 1).
        weld: merge the vertices joined by zero-length edges in the output (see
            :func:`cgdsl.kernel.subdivision.nonuniform_shapes.weld_zero_edges`); False keeps the
            refined control mesh with its fine intervals (to subdivide it further).
        limit: NU Catmull-Clark only: vertices moved onto the limit surface, with its
            normals (:mod:`cgdsl.eval.limit_meshes`: exact on tensor-product regions).
        tol: NU Catmull-Clark only: with ``limit``, the fitted patches' tolerance
            (where the cage is no tensor product); without it, levels grow until every
            vertex is within ``tol`` of the limit (:func:`~cgdsl.eval.limit_meshes.tol_levels`).
    """
    if (limit or tol is not None) and scheme == nu.NU_DS:
        raise ParameterError(f"{scheme}: {NU_DS_REFUSED['limit' if limit else 'tol']}")
    if tol is not None and (isinstance(tol, bool) or not isinstance(tol, int | float)
                            or not (tol > 0 and math.isfinite(tol))):
        raise ParameterError(f"{scheme}: tol must be a number > 0, got {tol!r}")
    x = np.asarray(cage.vertices, dtype=np.float64)
    t = cage.topology
    if x.ndim != 2 or x.shape != (t.n_vertices, 3):
        raise GeometryError(f"{scheme}: cage vertices must be ({t.n_vertices}, 3), got {x.shape}")
    if len(np.asarray(cage.crease_edges).reshape(-1, 2)):
        raise ParameterError(
            f"{scheme}: crease tags are not part of the non-uniform schemes; set zero knot "
            "intervals on the edges across the crease instead (or use catmull-clark)"
        )
    corners = np.asarray(cage.corner_vertices, dtype=np.int64).reshape(-1)
    if scheme == nu.NU_DS:
        if len(corners):
            raise ParameterError(f"{scheme}: corner tags are not part of Doo-Sabin")
        # The CLI's two boundary choices both mean the Chaikin rule here (it keeps the
        # vertices of a single face, like the uniform scheme); "none" is the knot-insertion
        # rule on the domain.
        boundary = "chaikin" if boundary in (None, "edge-only", "edge-and-corner") else boundary
        corners_arg = None
    else:
        boundary = boundary or "edge-only"
        if len(corners) and not t.vertex_is_boundary[corners[(corners >= 0)
                                                             & (corners < t.n_vertices)]].all():
            raise ParameterError(
                f"{scheme}: corner tags are honoured on boundary vertices only (an interior "
                "point is made sharp by zero knot intervals on its edges)"
            )
        corners_arg = corners if len(corners) else None
    d = _intervals_for(cage, scheme, knots)

    def refine(lv: int) -> tuple[np.ndarray, Topology, np.ndarray | None, np.ndarray | None]:
        pts, topo, fine_d, fine_w = nu.nu_subdivide(
            x, t, scheme, d, lv, weights=cage.weights, boundary=boundary, corners=corners_arg
        )
        if weld:
            # Coincident points from zero intervals and the collapsed poles of
            # nurbs_sphere make faces without area; merged, a sphere makes a solid. The
            # welded mesh is no longer the refined control mesh: no intervals.
            pts, topo, fine_w, welded = weld_zero_edges(pts, topo, fine_w)
            if welded:
                return pts, topo, None, fine_w
        return pts, topo, fine_d, fine_w

    options: dict[str, Any] = {"boundary": boundary, "weld": bool(weld)}
    normals = None
    if limit or tol is not None:
        from cgdsl.eval import limit_meshes

        uniform = (not len(corners) and (d is None or (len(d) and (d == d[0]).all()
                                                      and d[0] > 0)))
        if uniform and limit and int(levels) >= 1:
            lim = limit_meshes.LimitSurface((), 0.0, False, True)
        else:
            lim = limit_meshes.nu_cc_limit_surface(cage, d, boundary,
                                                   None if tol is None else float(tol))
        if tol is not None and not limit:
            (pts, topo, fine_d, fine_w), levels, err, _ = limit_meshes.tol_levels(
                int(levels), float(tol), refine, lim)
            if err > tol:
                warnings.warn(f"{scheme}: tolerance {tol} not reached after {levels} levels "
                              f"(distance to the limit {err:.3g})", CgdslWarning, stacklevel=3)
            options.update(tol=float(tol), deviation=err)
        elif uniform and int(levels) >= 1:
            # constant intervals: uniform Catmull-Clark, whose limit masks are exact
            pts, topo, fine_d, fine_w = refine(int(levels))
            pts, nrm = limit_meshes.uniform_limit(topo, pts, fine_w, boundary)
            fine_d, fine_w, normals = None, None, frozen_array(nrm)
            options.update(limit_deviation=0.0)
        else:
            pts, topo, fine_d, fine_w = refine(int(levels))
            proj = limit_meshes.project_mesh(topo, pts, lim)
            # on the surface: no longer control points (no weights, no intervals)
            pts, fine_d, fine_w = proj.positions, None, None
            normals = frozen_array(proj.normals)
            options.update(limit_deviation=lim.deviation)
            if tol is not None:
                options["tol"] = float(tol)
        if lim.estimated:
            options["deviation_estimated"] = True
    else:
        pts, topo, fine_d, fine_w = refine(int(levels))
    key = "edge" if scheme == nu.NU_CC else "slot"
    mesh = ControlMesh(
        vertices=frozen_array(pts),
        topology=topo,
        weights=None if fine_w is None else frozen_array(fine_w),
        knot_intervals=None if fine_d is None else {key: frozen_array(fine_d)},
    )
    return Surface(
        cage=cage,
        scheme=scheme,
        levels=int(levels),
        options=options,
        mesh=mesh,
        limit=bool(limit),
        normals=normals,
    )


#: Options NU Doo-Sabin knows but cannot honour, and why (the error message).
NU_DS_REFUSED = {
    "limit": "exact limit positions are not available for non-uniform Doo-Sabin (no "
    "limit masks for knot intervals, and no exact patches of its limit are implemented); "
    "raise `levels` instead, or use nu-catmull-clark, whose `limit` is exact on tensor "
    "regions",
    "tol": "`tol` is not available for non-uniform Doo-Sabin: the distance to its limit "
    "surface cannot be bounded (no exact limit points or patches are implemented); give "
    "`levels` instead (or use nu-catmull-clark / doo-sabin, whose `tol` is such a bound)",
}


def run_nu_catmull_clark(cage: ControlMesh, levels: int, boundary: str = "edge-only",
                         knots: Any = None, limit: bool = False,
                         weld: bool = True, tol: float | None = None) -> Surface:
    return nu_surface(cage, nu.NU_CC, levels, boundary=boundary, knots=knots, limit=limit,
                      weld=weld, tol=tol)


def run_nu_doo_sabin(cage: ControlMesh, levels: int, boundary: str = "chaikin",
                     knots: Any = None, limit: bool = False, weld: bool = True) -> Surface:
    return nu_surface(cage, nu.NU_DS, levels, boundary=boundary, knots=knots, limit=limit,
                      weld=weld)
