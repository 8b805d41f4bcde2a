"""The subdivision scheme registry shared by the language and ``cgdsl subdivide``.

``SCHEMES`` maps a scheme name to a :class:`SchemeHandler`; :func:`subdivide` looks the
scheme up, checks the options it accepts and runs it on a :class:`ControlMesh`, returning
a :class:`Surface`. Areas add their schemes with :func:`register_scheme` (additively)::

    def run(cage: ControlMesh, levels: int, **options) -> Surface: ...
    register_scheme("affine-frame", run, "mu: cutting parameter in (0, 1/2)",
                    options=("mu", "limit"))

Options: ``limit`` (push the output vertices onto the limit surface; Catmull-Clark
only, where a closed-form vertex limit is known) and ``tol`` (refine until a bound on the
distance of the output vertices to the limit surface is <= tol). A scheme lists the
options it accepts in ``options``, and in ``refused`` the ones it knows but cannot
honour, each with the reason, which is the error message (so ``cgdsl subdivide`` and
the language say why, and what to use instead). ``boundary="edge-only"`` (the CLI
default) is dropped for schemes without boundary options; other values are an error for
them.

This module also converts a cage's tags (crease edges as vertex pairs, corner vertices)
into the kernel's per-edge / per-vertex :class:`cgdsl.kernel.subdivision.refine.Tags`, naming the
pair that is not an edge of the cage.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cgdsl.errors import BudgetError, CgdslWarning, GeometryError, ParameterError
from cgdsl.eval import nonuniform_io
from cgdsl.eval.guards import finite_extent
from cgdsl.kernel.subdivision.catmull_clark import BOUNDARY_OPTIONS
from cgdsl.kernel.subdivision.knot_intervals import NU_CC, NU_DS
from cgdsl.kernel.subdivision.limit import limit_frames
from cgdsl.kernel.subdivision.refine import MAX_OUTPUT_VERTICES as MAX_VERTICES
from cgdsl.kernel.subdivision.refine import (
    Tags,
    check_budget,
    predict_size,
    refine_levels,
    subdivide_points,
)
from cgdsl.model import ControlMesh, Surface, frozen_array

__all__ = [
    "SCHEMES",
    "SchemeHandler",
    "register_scheme",
    "subdivide",
    "cage_tags",
    "mesh_from_refined",
]


@dataclass(frozen=True)
class SchemeHandler:
    """A registered scheme.

    Attributes:
        name: script/CLI name ("catmull-clark").
        run: ``run(cage, levels, **options) -> Surface``.
        options_doc: one-line description of the options (shown by ``cgdsl subdivide -h``).
        options: names of the options ``run`` accepts; None = any.
        refused: (option, reason) pairs: options the scheme cannot honour; the reason
            says why and what to use instead.
    """

    name: str
    run: Callable[..., Surface]
    options_doc: str
    options: tuple[str, ...] | None = None
    refused: tuple[tuple[str, str], ...] = ()

    def refusal(self, option: str) -> str | None:
        """The reason ``option`` is refused, or None."""
        return dict(self.refused).get(option)


SCHEMES: dict[str, SchemeHandler] = {}


def register_scheme(
    name: str,
    handler: Callable[..., Surface],
    options_doc: str = "",
    options: tuple[str, ...] | None = None,
    refused: dict[str, str] | None = None,
) -> None:
    """Register (or replace) the scheme ``name``; see the module docstring."""
    SCHEMES[name] = SchemeHandler(
        name, handler, options_doc, options, tuple((refused or {}).items())
    )


def subdivide(cage: ControlMesh, scheme: str, levels: int, **options: Any) -> Surface:
    """Subdivide ``cage`` ``levels`` times with ``scheme``.

    Raises:
        ParameterError: unknown scheme or option, bad levels.
        BudgetError: the output would exceed the memory budget (before allocating).
    """
    if scheme not in SCHEMES:
        import difflib

        close = difflib.get_close_matches(scheme, list(SCHEMES), n=1)
        raise ParameterError(
            f"unknown subdivision scheme {scheme!r} (known: {', '.join(sorted(SCHEMES))})",
            hint=f"did you mean `{close[0]}`?" if close else None,
        )
    if isinstance(levels, bool) or int(levels) != levels:
        raise ParameterError(f"levels must be a whole number, got {levels!r}")
    levels = int(levels)
    if levels < 0:
        raise ParameterError(f"levels must be >= 0, got {levels}")
    # Every scheme measures lengths and areas of the cage (and limit meshes build k-d
    # trees of it): coordinates whose squares overflow are refused here for all of them.
    # (NaN and infinite vertices get the schemes' own "not finite" error.)
    vertices = np.asarray(cage.vertices, dtype=float)
    if np.isfinite(vertices).all():
        finite_extent(vertices, None, "the cage")
    handler = SCHEMES[scheme]
    opts = {k: v for k, v in options.items() if v is not None}
    if opts.get("limit") is False and handler.refusal("limit") is not None:
        opts.pop("limit")  # limit=false is what every scheme does
    if handler.options is not None and "boundary" not in handler.options:
        if opts.get("boundary") == "edge-only":
            opts.pop("boundary")
    for k in sorted(opts):
        reason = handler.refusal(k)
        if reason is not None:
            raise ParameterError(f"{scheme}: {reason}")
    if handler.options is not None:
        if opts.get("boundary") == "edge-only" and "boundary" not in handler.options:
            opts.pop("boundary")
        unknown = sorted(set(opts) - set(handler.options))
        if unknown:
            raise ParameterError(
                f"{scheme}: unknown option(s) {', '.join(unknown)} "
                f"(accepted: {', '.join(handler.options) or 'none'})"
            )
    return handler.run(cage, levels, **opts)


# --------------------------------------------------------------------------------------
# Cage tags and output meshes
# --------------------------------------------------------------------------------------


def cage_tags(cage: ControlMesh) -> Tags:
    """Per-edge and per-vertex sharpness of a cage (inf for sharp)."""
    t = cage.topology
    es = None
    vs = None
    ce = np.asarray(cage.crease_edges, dtype=np.int64).reshape(-1, 2)
    if len(ce):
        cs = np.asarray(cage.crease_sharpness, dtype=np.float64)
        if cs.shape != (len(ce),):
            raise ParameterError(f"{len(ce)} crease edges but {cs.shape} sharpness values")
        ids = t.edge_index(ce)
        bad = np.flatnonzero(ids < 0)
        if len(bad):
            i, j = (int(v) for v in ce[bad[0]])
            raise ParameterError(
                f"crease ({i}, {j}): vertices {i} and {j} are not joined by an edge"
            )
        badv = np.flatnonzero(np.isnan(cs) | (cs < 0))
        if len(badv):
            raise ParameterError(f"crease {tuple(ce[badv[0]].tolist())}: sharpness must be >= 0")
        es = np.zeros(t.n_edges)
        np.maximum.at(es, ids, cs)
    cv = np.asarray(cage.corner_vertices, dtype=np.int64).reshape(-1)
    if len(cv):
        cs = np.asarray(cage.corner_sharpness, dtype=np.float64)
        bad = np.flatnonzero((cv < 0) | (cv >= t.n_vertices))
        if len(bad):
            raise ParameterError(
                f"corner vertex {int(cv[bad[0]])} does not exist (the cage has {t.n_vertices})"
            )
        badv = np.flatnonzero(np.isnan(cs) | (cs < 0))
        if len(badv):
            raise ParameterError(f"corner {int(cv[badv[0]])}: sharpness must be >= 0")
        vs = np.zeros(t.n_vertices)
        np.maximum.at(vs, cv, cs)
    return Tags(edge_sharpness=es, vertex_sharpness=vs)


def _check_cage(cage: ControlMesh, scheme: str) -> np.ndarray:
    x = np.asarray(cage.vertices, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] != cage.topology.n_vertices:
        raise GeometryError(
            f"{scheme}: cage vertices must be ({cage.topology.n_vertices}, 3), got {x.shape}"
        )
    bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
    if len(bad):
        raise GeometryError(f"{scheme}: cage vertex {int(bad[0])} is not finite ({x[bad[0]]})")
    return x


def _homogeneous(cage: ControlMesh, x: np.ndarray) -> np.ndarray:
    if cage.weights is None:
        return x
    w = np.asarray(cage.weights, dtype=np.float64)
    if w.shape != (len(x),) or not np.isfinite(w).all() or (w <= 0).any():
        raise GeometryError("rational weights must be one finite positive value per vertex")
    return np.concatenate([x * w[:, None], w[:, None]], axis=1)


def _project(xh: np.ndarray, rational: bool) -> np.ndarray:
    return xh[:, :3] / xh[:, 3:4] if rational else xh


def mesh_from_refined(topology: Any, points: np.ndarray, tags: Tags | None) -> ControlMesh:
    """A ControlMesh of a refined level, carrying its remaining crease/corner tags."""
    kw: dict[str, Any] = {}
    if tags is not None and tags.edge_sharpness is not None:
        m = tags.edge_sharpness > 0
        if m.any():
            kw["crease_edges"] = frozen_array(topology.edges[m], np.int64)
            kw["crease_sharpness"] = frozen_array(tags.edge_sharpness[m])
    if tags is not None and tags.vertex_sharpness is not None:
        m = tags.vertex_sharpness > 0
        if m.any():
            kw["corner_vertices"] = frozen_array(np.flatnonzero(m), np.int64)
            kw["corner_sharpness"] = frozen_array(tags.vertex_sharpness[m])
    return ControlMesh(vertices=frozen_array(points), topology=topology, **kw)


# --------------------------------------------------------------------------------------
# Catmull-Clark and Doo-Sabin handlers
# --------------------------------------------------------------------------------------

DS_LIMIT_REFUSAL = (
    "limit positions are known only at face centroids, not at the output vertices, so "
    "there is no `limit` (--limit) for Doo-Sabin; raise `levels` instead"
)
AF_LIMIT_REFUSAL = (
    "limit positions are known only at face centres (Theorem 18.5.1), not at the output "
    "vertices, so there is no `limit` (--limit) for affine-frame cutting; raise `levels` "
    "instead"
)
DS_BOUNDARY_REFUSAL = (
    "there are no boundary options for Doo-Sabin: its boundary rule is fixed (the boundary "
    "becomes the Chaikin curve of the boundary polygon, corners kept; docs/subdivision.md)"
)
AF_BOUNDARY_REFUSAL = (
    "there are no boundary options for affine-frame cutting: its boundary rule is fixed "
    "(the boundary becomes the corner-cutting curve of the boundary polygon, corners kept; "
    "docs/subdivision.md)"
)

#: Levels tried at most when a tolerance chooses the depth.
MAX_TOL_LEVELS = 10


def _cc_run(
    cage: ControlMesh,
    levels: int,
    boundary: str = "edge-only",
    limit: bool = False,
    tol: float | None = None,
) -> Surface:
    if boundary not in BOUNDARY_OPTIONS:
        raise ParameterError(
            f"catmull-clark: boundary must be one of {', '.join(BOUNDARY_OPTIONS)}, "
            f"got {boundary!r}"
        )
    x = _check_cage(cage, "catmull-clark")
    tags = cage_tags(cage)
    rational = cage.weights is not None
    xh = _homogeneous(cage, x)
    options: dict[str, Any] = {"boundary": boundary}
    topo, cur_tags, pts = cage.topology, tags, xh
    if tol is not None:
        if not (tol > 0 and np.isfinite(tol)):
            raise ParameterError(f"catmull-clark: tol must be > 0, got {tol}")
        # Measured stopping rule: refine until every control vertex is within tol of its
        # own limit point (the limit masks), starting at the requested level count.
        cap = max(levels, MAX_TOL_LEVELS)
        steps = refine_levels(topo, "catmull-clark", max(levels, 1), tags, boundary=boundary)
        pts = subdivide_points(steps, xh)
        topo, cur_tags, done = steps[-1].topology, steps[-1].tags, len(steps)
        previous = math.inf
        ratios: list[float] = []  # distance ratios of successive levels (no semi-sharp tags)
        while True:
            lim = limit_frames(topo, pts, cur_tags, boundary).positions
            err = float(np.abs(_project(lim, rational) - _project(pts, rational)).max())
            if err <= tol or done >= cap:
                break
            if 0 < err < previous < math.inf:
                # stop now if even an 8-fold fall per level (the distance falls about
                # 4-fold) cannot reach tol by the cap: refining on only fills the budget
                rate = min(err / previous, 0.125)
                if done + math.log(tol / err) / math.log(rate) > cap:
                    break
            if 0 < previous < math.inf and not _semi_sharp(cur_tags):
                ratios.append(err / previous)
            _cc_tol_budget(topo, done, cap, err, tol, ratios)
            previous = err
            try:
                step = refine_levels(topo, "catmull-clark", 1, cur_tags, boundary=boundary)[0]
            except BudgetError:
                # the refiner counts levels from the current mesh ("level 1"): say what
                # the tolerance reached instead
                raise BudgetError(
                    f"catmull-clark: tol = {tol:g} is not reached within the vertex budget: "
                    f"after {done} levels ({topo.n_vertices:,} vertices) the largest distance "
                    f"to the limit is {err:.3g}", hint="use a larger tol, or give levels"
                ) from None
            pts = step.matrix @ pts
            topo, cur_tags, done = step.topology, step.tags, done + 1
        if err > tol:
            warnings.warn(
                f"catmull-clark: tolerance {tol} not reached after {done} levels "
                f"(max distance to the limit {err:.3g})",
                CgdslWarning,
                stacklevel=2,
            )
        levels = done
        options.update(tol=float(tol), deviation=err)
    elif levels:
        steps = refine_levels(topo, "catmull-clark", levels, tags, boundary=boundary)
        pts = subdivide_points(steps, xh)
        topo, cur_tags = steps[-1].topology, steps[-1].tags
    normals = None
    if limit:
        frames = limit_frames(topo, pts, cur_tags, boundary)
        pts = frames.positions
        normals = frozen_array(
            _limit_normals(frames, rational) if rational else frames.normals
        )
    mesh = mesh_from_refined(topo, _project(pts, rational), cur_tags)
    return Surface(
        cage=cage, scheme="catmull-clark", levels=levels, options=options, mesh=mesh,
        limit=limit, normals=normals,
    )


def _semi_sharp(tags: Any) -> bool:
    """True while a crease or corner has a finite sharpness left (it decays by one per
    level: the convergence rate then still changes)."""
    for sharp in (tags.edge_sharpness, tags.vertex_sharpness):
        if sharp is not None and (np.isfinite(sharp) & (sharp > 0)).any():
            return True
    return False


def _cc_tol_budget(topo: Any, done: int, cap: int, err: float, tol: float,
                   ratios: list[float]) -> None:
    """Refuse, before the next Catmull-Clark step, a ``tol`` the vertex budget cannot
    reach. The levels still needed are counted at the fastest fall per level measured
    over at least two levels (``ratios``: successive distances' ratios), else at an
    optimistic 8-fold fall, up to the cap of levels; the refusal names the first level
    over the budget. The measured fall is that of the slowest region (near an
    extraordinary vertex of valence n it tends to the subdominant eigenvalue: 0.65 for
    n = 40) and later levels do not fall faster, so a refused tol would have run into
    the budget after all that work."""
    measured = len(ratios) >= 2
    rate = min(ratios) if measured else 0.125
    if not 0 < rate < 1:
        return
    need = done + max(1, math.ceil(math.log(tol / err) / math.log(rate) - 1e-9))
    if need > cap and not measured:
        return  # the cap rule stops after the next level (with a warning): no budget issue
    sizes = predict_size(topo, "catmull-clark", min(need, cap) - done)
    over = next((k for k, n in enumerate(sizes) if n > MAX_VERTICES), None)
    if over is None:
        return
    how = (f"falls about {1 / rate:.3g}-fold per level (measured), so about {need} levels "
           "are needed" if measured else
           f"even at an 8-fold fall per level {need} levels are needed")
    raise BudgetError(
        f"catmull-clark: tol = {tol:g} is not reached within the vertex budget: after "
        f"{done} levels ({topo.n_vertices:,} vertices) the largest distance to the limit "
        f"is {err:.3g} and {how}; level {done + over + 1} would have {sizes[over]:,} "
        f"vertices (budget {MAX_VERTICES:,})",
        hint="use a larger tol, or give levels")


def _limit_normals(frames: Any, rational: bool) -> np.ndarray:
    """Unit normals of the projected surface from homogeneous frames (quotient rule:
    d(X/w) = (dX - (X/w) dw) / w; the positive factor 1/w does not change the normal)."""
    p = frames.positions
    x = p[:, :3] / p[:, 3:4]
    tu = frames.tangent_u[:, :3] - x * frames.tangent_u[:, 3:4]
    tv = frames.tangent_v[:, :3] - x * frames.tangent_v[:, 3:4]
    n = np.cross(tu, tv)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)


def _check_tol(scheme: str, tol: Any) -> float:
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (
            tol > 0 and math.isfinite(tol)):
        raise ParameterError(f"{scheme}: tol must be a number > 0, got {tol!r}")
    return float(tol)


def _dual_to_tolerance(
    scheme: str,
    topo: Any,
    pts: np.ndarray,
    done: int,
    tol: float,
    rational: bool,
    step: Callable[[Any, np.ndarray, int], tuple[Any, np.ndarray]],
    limits: Callable[[Any, np.ndarray], tuple[np.ndarray, np.ndarray]],
    midpoints: bool,
) -> tuple[Any, np.ndarray, int, float]:
    """Refine a dual scheme level by level until the distance bound of every vertex to
    the limit surface (:func:`cgdsl.kernel.subdivision.limit_bounds.vertex_limit_bound`, from the
    exact face limit points) is <= tol, within MAX_TOL_LEVELS and the vertex budget.

    ``step(topo, pts, level) -> (topo, pts)`` does one level; ``limits(topo, pts) ->
    (face ids, homogeneous limit points)``; ``midpoints``: the boundary rule cuts every
    boundary edge symmetrically (see :func:`_boundary_limit_points`). Returns (topo,
    pts, levels, bound reached).
    """
    from cgdsl.kernel.subdivision.limit_bounds import vertex_limit_bound

    cap = max(done, MAX_TOL_LEVELS)
    previous = math.inf
    while True:
        ids, lim = limits(topo, pts)
        err = float(vertex_limit_bound(topo, _project(pts, rational), ids,
                                       _project(lim, rational),
                                       _project(_boundary_limit_points(topo, pts, midpoints),
                                                rational)).max())
        if not math.isfinite(err):
            raise ParameterError(
                f"{scheme}: tol needs known limit points (faces without a boundary edge, "
                "corners, symmetric boundary cuts), and this mesh has none; give levels "
                "instead"
            )
        if err <= tol or done >= cap:
            break
        if 0 < err < previous < math.inf:
            # stop now if even a 4-fold fall per level (the bound falls about 2-fold)
            # cannot reach tol by the cap: refining on only fills the budget
            rate = min(err / previous, 0.25)
            if done + math.log(tol / err) / math.log(rate) > cap:
                break
        previous = err
        try:
            topo, pts = step(topo, pts, done)
        except BudgetError:
            raise BudgetError(
                f"{scheme}: tol = {tol:g} is not reached within the vertex budget: after "
                f"{done} levels ({topo.n_vertices:,} vertices) the bound on the distance to "
                f"the limit is {err:.3g}", hint="use a larger tol, or give levels"
            ) from None
        done += 1
    if err > tol:
        warnings.warn(
            f"{scheme}: tolerance {tol} not reached after {done} levels (bound on the "
            f"distance to the limit {err:.3g})",
            CgdslWarning,
            stacklevel=3,
        )
    return topo, pts, done, err


def _tol_precheck(scheme: str, topo: Any, pts: np.ndarray, levels: int, tol: float,
                  rational: bool, limits: Callable[[Any, np.ndarray], Any], midpoints: bool,
                  budget_scheme: str) -> None:
    """Refuse, before any refinement, a ``levels`` + ``tol`` request whose work cannot
    fit the vertex budget: ``levels`` levels first, and one more whenever the bound on
    the cage itself is above tol (the refinement loop then takes at least one step)."""
    from cgdsl.kernel.subdivision.limit_bounds import vertex_limit_bound

    check_budget(topo, budget_scheme, levels)  # the right numbers for the levels asked
    ids, lim = limits(topo, pts)
    if len(ids) == 0:
        return
    with np.errstate(all="ignore"):
        err = float(vertex_limit_bound(topo, _project(pts, rational), ids,
                                       _project(lim, rational),
                                       _project(_boundary_limit_points(topo, pts, midpoints),
                                                rational)).max())
    if not (math.isfinite(err) and err > tol and levels < MAX_TOL_LEVELS):
        return
    # the bound falls about 2-fold per level; 4-fold is optimistic: the fewest levels
    need = max(levels + 1, math.ceil(math.log(tol / err) / math.log(0.25)))
    sizes = predict_size(topo, budget_scheme, min(need, max(levels, MAX_TOL_LEVELS)))
    fits = sum(1 for n in sizes if n <= MAX_VERTICES)
    if fits < min(len(sizes), levels + 1):
        raise BudgetError(
            f"{scheme}: tol = {tol:g} is not reached within the vertex budget: the bound on "
            f"the cage is {err:.3g}, so at least {min(need, levels + 1)} levels are needed, "
            f"and level {fits + 1} would have {sizes[fits]:,} vertices (budget "
            f"{MAX_VERTICES:,})", hint="use a larger tol, or fewer levels")


def _boundary_limit_points(topo: Any, pts: np.ndarray, midpoints: bool) -> np.ndarray:
    """Points of the limit surface on the boundary of an open mesh (dual schemes).

    Both boundary rules keep the corners (vertices of a single face) fixed, so they lie
    on the surface. When every boundary edge is cut symmetrically (Doo-Sabin's 1/4, 3/4;
    affine-frame with one ratio), the midpoint of a boundary edge with no corner end is
    the midpoint of one fine boundary edge at every later level, so it is a point of the
    limit boundary curve too.
    """
    corner = topo.vertex_is_boundary & (topo.vertex_face_count == 1)
    out = [pts[corner]]
    if midpoints:
        be = topo.edges[topo.edge_is_boundary]
        keep = ~(corner[be[:, 0]] | corner[be[:, 1]])
        out.append(0.5 * (pts[be[keep, 0]] + pts[be[keep, 1]]))
    return np.concatenate(out)


def _ds_run(cage: ControlMesh, levels: int, tol: float | None = None) -> Surface:
    from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_limit_points

    x = _check_cage(cage, "doo-sabin")
    tags = cage_tags(cage)
    if tags.edge_sharpness is not None or tags.vertex_sharpness is not None:
        raise ParameterError(
            "doo-sabin has no crease or corner rules; remove the tags or use catmull-clark"
        )
    if tol is not None:
        tol = _check_tol("doo-sabin", tol)
    rational = cage.weights is not None
    xh = _homogeneous(cage, x)
    topo, pts = cage.topology, xh
    if tol is not None:
        from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_limit_points as _ds_limits

        _tol_precheck("doo-sabin", topo, xh, levels, tol, rational, _ds_limits, True,
                      "doo-sabin")
    if levels:
        steps = refine_levels(topo, "doo-sabin", levels, Tags())
        pts = subdivide_points(steps, xh)
        topo = steps[-1].topology
    options: dict[str, Any] = {}
    if tol is not None:
        def step(t: Any, p: np.ndarray, level: int) -> tuple[Any, np.ndarray]:
            st = refine_levels(t, "doo-sabin", 1, Tags())[0]
            return st.topology, st.matrix @ p

        # face centroids (homogeneous for rational cages) are limit points
        topo, pts, levels, err = _dual_to_tolerance(
            "doo-sabin", topo, pts, levels, tol, rational, step, doo_sabin_limit_points,
            midpoints=True)
        options.update(tol=tol, deviation=err)
    mesh = mesh_from_refined(topo, _project(pts, rational), None)
    return Surface(cage=cage, scheme="doo-sabin", levels=levels, options=options, mesh=mesh)


register_scheme(
    "catmull-clark",
    _cc_run,
    "boundary=edge-only|edge-and-corner, limit, tol (levels until vertices are within tol "
    "of the limit); creases/corners from the cage tags (OpenSubdiv semantics)",
    options=("boundary", "limit", "tol"),
)
register_scheme(
    "doo-sabin",
    _ds_run,
    "Doo-Sabin (18.6.17); tol (levels until a bound on every vertex's distance to the "
    "limit, from the face centroids, is <= tol); boundaries follow the Chaikin curve of "
    "the boundary polygon",
    options=("tol",),
    refused={"limit": DS_LIMIT_REFUSAL, "boundary": DS_BOUNDARY_REFUSAL},
)


# --------------------------------------------------------------------------------------
# Affine-frame cutting (section 18.5; kernel: cgdsl.kernel.subdivision.affine_frame, nets area)
# --------------------------------------------------------------------------------------


def _af_run(cage: ControlMesh, levels: int, mu: float | None = None,
            lam: float | None = None, tol: float | None = None) -> Surface:
    from cgdsl.kernel.subdivision.affine_frame import affine_frame

    x = _check_cage(cage, "affine-frame")
    tags = cage_tags(cage)
    if tags.edge_sharpness is not None or tags.vertex_sharpness is not None:
        raise ParameterError(
            "affine-frame cutting has no crease or corner rules; remove the tags or use "
            "catmull-clark"
        )
    # Per-corner ratios attached to the cage (face_params) win over the option.
    fp = cage.face_params or {}
    mu_v: Any = fp.get("mu", 0.25 if mu is None else mu)
    lam_v: Any = fp.get("lam", lam)
    rational = cage.weights is not None
    xh = _homogeneous(cage, x)
    if tol is not None:
        tol = _check_tol("affine-frame", tol)
        if isinstance(mu_v, (list, tuple)) or isinstance(lam_v, (list, tuple)):
            raise ParameterError(
                "affine-frame: tol needs the same ratios at every level (its bound uses "
                "the exact face limits, Theorem 18.5.1); per-level ratios need levels"
            )
    opts: dict[str, Any] = {"mu": float(mu) if mu is not None else 0.25}
    if lam is not None:
        opts["lam"] = float(lam)
    if tol is None:
        topo, pts, _ = affine_frame(cage.topology, xh, mu=mu_v, lam=lam_v, levels=levels)
    else:
        topo, pts, levels, err = _af_to_tolerance(cage, xh, levels, mu_v, lam_v, tol,
                                                  rational)
        opts.update(tol=tol, deviation=err)
    mesh = mesh_from_refined(topo, _project(pts, rational), None)
    return Surface(cage=cage, scheme="affine-frame", levels=levels, options=opts, mesh=mesh)


def _af_to_tolerance(cage: ControlMesh, pts: np.ndarray, levels: int, mu: Any, lam: Any,
                     tol: float, rational: bool) -> tuple[Any, np.ndarray, int, float]:
    """Affine-frame cutting of ``cage`` (homogeneous ``pts``) to ``tol``, at least
    ``levels`` levels (see :func:`_dual_to_tolerance`); the face limits are Theorem
    18.5.1's (per-corner ratios: the fixed vector of each face's matrix)."""
    from cgdsl.kernel.subdivision.affine_frame import affine_frame, corner_ratios, face_limit_points

    scalar = np.ndim(mu) == 0 and (lam is None or np.ndim(lam) == 0)
    if scalar:
        ratios: dict[str, Any] = {"mu": mu, "lam": lam}
    else:
        m = corner_ratios(cage.topology, mu, "mu")
        ratios = {"mu": m, "lam": m if lam is None else corner_ratios(cage.topology, lam, "lam")}

    def step(t: Any, p: np.ndarray, level: int) -> tuple[Any, np.ndarray]:
        fine, q, _ = affine_frame(t, p, mu=ratios["mu"], lam=ratios["lam"], levels=1,
                                  check=level == 0)
        if not scalar:
            # a fine corner takes the ratios of the coarse corner its vertex came from
            # (fine vertex h is the new point of coarse corner h), as the kernel does
            ratios["mu"] = ratios["mu"][fine.face_vertices]
            ratios["lam"] = ratios["lam"][fine.face_vertices]
        return fine, q

    def limits(t: Any, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lim = face_limit_points(t, p, ratios["mu"], ratios["lam"])
        ids = np.flatnonzero(np.isfinite(lim).all(axis=1))
        return ids, lim[ids]

    topo = cage.topology
    # one ratio on both sides of every boundary edge: its boundary cuts are symmetric
    symmetric = scalar and (lam is None or lam == mu)
    _tol_precheck("affine-frame", topo, pts, levels, tol, rational, limits, symmetric,
                  "affine-frame")
    for lv in range(levels):
        topo, pts = step(topo, pts, lv)
    return _dual_to_tolerance("affine-frame", topo, pts, levels, tol, rational, step, limits,
                              midpoints=symmetric)


register_scheme(
    "affine-frame",
    _af_run,
    "mu (cutting ratio, default 1/4; quasi-G1 for mu < 1/3, <= 1/4 with triangles or "
    "valence 3), lam (ratio towards the previous corner, default mu); boundaries follow "
    "the corner-cutting curve of the boundary polygon; tol (levels until a bound on every "
    "vertex's distance to the limit, from the face limits of Theorem 18.5.1, is <= tol)",
    options=("mu", "lam", "tol"),
    refused={"limit": AF_LIMIT_REFUSAL, "boundary": AF_BOUNDARY_REFUSAL},
)

# The non-uniform schemes (18.7): their cage handling lives in cgdsl.eval.nonuniform_io.
register_scheme(
    NU_CC,
    nonuniform_io.run_nu_catmull_clark,
    "knots (KNOTS.json: \"i,j\" -> interval of edge (i, j)), boundary=edge-only|"
    "edge-and-corner, weld (merge coincident points, default true); zero intervals make "
    "creases; OBJ weights make it rational (18.7); limit (vertices onto the limit patches, "
    "exact on tensor regions), tol (with limit: the fitted patches' tol; else levels until "
    "every vertex is within tol of the limit)",
    options=("boundary", "knots", "weld", "limit", "tol"),
)
register_scheme(
    NU_DS,
    nonuniform_io.run_nu_doo_sabin,
    "knots (KNOTS.json: \"i,j\" -> interval at vertex i along edge (i, j)), "
    "boundary=chaikin|none, weld (default true); OBJ weights make it rational (18.7)",
    options=("boundary", "knots", "weld"),
    refused=nonuniform_io.NU_DS_REFUSED,
)
