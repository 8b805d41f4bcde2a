"""Exact STEP: subdivision limit surfaces as B-spline faces, sewn solids, BRep booleans.

The kernel (:mod:`cgdsl.kernel.patches.exact`) gives clamped B-spline patches: exact ones for
the regular regions (packed into few large faces) and fitted ones, within ``tol`` of the
true limit, for the faces next to extraordinary vertices. This adapter turns them into
``Geom_BSplineSurface`` faces, sews them into one shell (a closed cage gives a closed,
outward-oriented solid, checked with ``BRepCheck_Analyzer``), replays a Solid's
construction tree (:class:`cgdsl.model.Node`) with OCCT booleans on those exact faces and
analytic primitives, and writes deterministic AP214 files (mm, fixed header, the part's
name) through :func:`cgdsl.geometry.step_faceted.write_step_shape`.

Entry point for the exporter: :func:`export_step` (``value``: a Surface, a Solid whose
tree holds surfaces/primitives, a Polygon with an exact curve, or a list of those).

Must not import cgdsl.grammar or cgdsl.eval.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cgdsl.errors import ExportError, KernelError
from cgdsl.geometry.step_cad import c0_free_pieces, finish_for_cad, max_tolerances
from cgdsl.geometry.step_volume import exact_volume, quadrature_volume, tessellated_volume
from cgdsl.kernel.patches.doo_sabin import doo_sabin_limit_patches
from cgdsl.kernel.patches.exact import BSplinePatch
from cgdsl.kernel.patches.fitting import LimitPatches, catmull_clark_limit_patches
from cgdsl.model import ControlMesh, Polygon, Solid, Surface

__all__ = [
    "ExactShape",
    "patch_to_occ",
    "sew_patches",
    "surface_to_brep",
    "solid_to_brep",
    "curve_to_occ",
    "curve_edges",
    "export_step",
    "build_exact",
    "exact_report",
    "exact_volume",
    "tessellated_volume",
    "quadrature_volume",
    "finish_for_cad",
    "DEFAULT_REL_TOL",
]

#: Default export tolerance as a fraction of the bounding-box diagonal of the cage.
DEFAULT_REL_TOL = 1e-3

CC_SCHEMES = ("catmull-clark", "catmull_clark", "cc")
DS_SCHEMES = ("doo-sabin", "doo_sabin", "ds")
NU_CC_SCHEMES = ("nu-catmull-clark", "nurss-catmull-clark", "nu_catmull_clark")


@dataclass
class ExactShape:
    """An OCCT shape with what the build report needs.

    Attributes:
        shape: the TopoDS_Shape (solid, shell or compound).
        faces_exact: B-spline faces that are exactly the limit surface.
        faces_fitted: fitted faces (within ``max_deviation`` of the limit).
        max_deviation: measured maximum distance to the true limit (0 if all exact).
        max_normal_gap_deg: measured G1 gap along fitted faces' boundaries.
        tol: the tolerance that was asked for.
        closed: True when the shape is a closed solid.
        deviation_estimated: True when ``max_deviation`` is an estimate (non-uniform
            fitted faces: no closed-form limit points to measure against).
        normal_gap_measured: False when some fitted faces' G1 gap was not measured.
        notes: human-readable remarks (fallbacks, approximations).
    """

    shape: Any
    faces_exact: int = 0
    faces_fitted: int = 0
    max_deviation: float = 0.0
    max_normal_gap_deg: float = 0.0
    tol: float = 0.0
    closed: bool = False
    deviation_estimated: bool = False
    normal_gap_measured: bool = True
    notes: list[str] = field(default_factory=list)

    def merge_stats(self, other: ExactShape) -> None:
        self.faces_exact += other.faces_exact
        self.faces_fitted += other.faces_fitted
        self.max_deviation = max(self.max_deviation, other.max_deviation)
        self.max_normal_gap_deg = max(self.max_normal_gap_deg, other.max_normal_gap_deg)
        self.tol = max(self.tol, other.tol)
        self.deviation_estimated |= other.deviation_estimated
        self.normal_gap_measured &= other.normal_gap_measured
        self.notes.extend(other.notes)


# --------------------------------------------------------------------------------------
# Patches -> OCCT


def _knots_mults(T: np.ndarray):
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    values, counts = np.unique(np.asarray(T, dtype=float), return_counts=True)
    knots = TColStd_Array1OfReal(1, len(values))
    mults = TColStd_Array1OfInteger(1, len(values))
    for i, (x, m) in enumerate(zip(values.tolist(), counts.tolist()), start=1):
        knots.SetValue(i, x)
        mults.SetValue(i, int(m))
    return knots, mults


def _collapsed_rows_snapped(poles: np.ndarray) -> np.ndarray:
    """Boundary pole rows that collapse to a point (the poles of a rational sphere) made
    exactly one point.

    The cage's cos(90 deg) = 6e-17 leaves such a row spread over 1e-15: a degenerate
    edge whose poles differ by rounding, which BOPAlgo_ArgumentAnalyzer then reports as
    a self-intersecting face (measured on the NURBS sphere's octants).
    """
    P = np.array(poles, dtype=float)
    size = float(np.ptp(P.reshape(-1, 3), axis=0).max()) or 1.0
    for index in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        row = P[index]
        if float(np.ptp(row, axis=0).max()) <= 1e-12 * size:
            # the mean, with the rounding residues (|x| < 1e-12 size) set to 0
            c = row.mean(axis=0)
            c[np.abs(c) <= 1e-12 * size] = 0.0
            P[index] = c
    return P


def patch_to_occ(patch: BSplinePatch) -> Any:
    """A ``Geom_BSplineSurface`` with the patch's poles, knots, weights and degrees."""
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt
    from OCP.TColStd import TColStd_Array2OfReal

    nu, nv, _ = patch.poles.shape
    poles = TColgp_Array2OfPnt(1, nu, 1, nv)
    # OCP has no array interface for TColgp arrays: one call per pole.
    for i, row in enumerate(_collapsed_rows_snapped(patch.poles).tolist(), start=1):
        for j, (x, y, z) in enumerate(row, start=1):
            poles.SetValue(i, j, gp_Pnt(x, y, z))
    ku, mu = _knots_mults(patch.knots_u)
    kv, mv = _knots_mults(patch.knots_v)
    p, q = patch.degree
    if patch.weights is None:
        return Geom_BSplineSurface(poles, ku, kv, mu, mv, p, q)
    w = TColStd_Array2OfReal(1, nu, 1, nv)
    for i, row in enumerate(patch.weights.tolist(), start=1):
        for j, x in enumerate(row, start=1):
            w.SetValue(i, j, x)
    return Geom_BSplineSurface(poles, w, ku, kv, mu, mv, p, q)


def _face(surface: Any, tol: float) -> Any:
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace

    maker = BRepBuilderAPI_MakeFace(surface, tol)
    if not maker.IsDone():
        raise ExportError("OCCT could not make a face from a B-spline patch")
    return maker.Face()


def sew_patches(patches: list[BSplinePatch], sew_tol: float, want_solid: bool) -> tuple[Any, bool]:
    """Sew B-spline patches into one shell; make an outward solid if it closes.

    Returns (shape, closed). The shell is closed when sewing left no free edge; then
    the solid is oriented so that its volume is positive and checked for validity.
    ``want_solid`` (a closed cage) makes a missing closure an error.

    Raises:
        ExportError: OCCT failed, or a closed solid was expected and did not result.
    """
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeSolid, BRepBuilderAPI_Sewing
    from OCP.BRepLib import BRepLib
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from cgdsl.geometry.step_faceted import init_occt, shape_is_valid

    init_occt()
    sewing = BRepBuilderAPI_Sewing(sew_tol)
    for p in patches:
        for piece in c0_free_pieces(patch_to_occ(p)):
            sewing.Add(_face(piece, sew_tol * 1e-2))
    sewing.Perform()
    sewed = sewing.SewedShape()
    free = sewing.NbFreeEdges()
    shells = []
    explorer = TopExp_Explorer(sewed, TopAbs_SHELL)
    while explorer.More():
        shells.append(TopoDS.Shell_s(explorer.Current()))
        explorer.Next()
    if not want_solid:
        # An open cage can still close up (a sphere whose poles are boundary loops of
        # coincident vertices): make a solid whenever sewing left no free edge.
        if free or len(shells) != 1:
            return sewed, False
    if free or len(shells) != 1:
        raise ExportError(
            f"sewing the {len(patches)} B-spline faces left {free} free edges and "
            f"{len(shells)} shells; the cage is closed, so this is a bug or a degenerate cage"
        )
    maker = BRepBuilderAPI_MakeSolid(shells[0])
    if not maker.IsDone():
        raise ExportError("OCCT could not make a solid from the sewn shell")
    solid = maker.Solid()
    # Outward orientation (classification of a point at infinity; cheaper than a volume).
    if not BRepLib.OrientClosedSolid_s(solid):
        raise ExportError("OCCT could not orient the sewn B-spline solid")
    if not shape_is_valid(solid):
        from OCP.ShapeFix import ShapeFix_Solid

        fixer = ShapeFix_Solid(solid)
        fixer.Perform()
        solid = fixer.Solid()
        if not shape_is_valid(solid):
            raise ExportError("OCCT reports the sewn B-spline solid as invalid (BRepCheck)")
    return solid, True


# --------------------------------------------------------------------------------------
# Surfaces


def _cage_size(cage: ControlMesh) -> float:
    v = np.asarray(cage.vertices, dtype=float)
    # hypot scales: a plain norm gave INF near 1e300 and 0 near 1e-300 (so the default
    # tolerance was refused as "not positive")
    return float(np.hypot.reduce(v.max(axis=0) - v.min(axis=0)))


def surface_patches(surface: Surface, tol: float | None = None) -> LimitPatches:
    """Exact and fitted patches of a Surface value's limit (Catmull-Clark, Doo-Sabin)."""
    scheme = surface.scheme.lower()
    cage = surface.cage
    if scheme in NU_CC_SCHEMES:
        return _nu_patches(surface, tol)
    if scheme in DS_SCHEMES:
        return _ds_patches(surface, tol)
    if scheme not in CC_SCHEMES:
        raise ExportError(
            f"exact STEP supports Catmull-Clark surfaces; {surface.scheme!r} is not "
            "supported yet (export it with faceted_fallback=true, or as STL/3MF)"
        )
    boundary = surface.options.get("boundary", "edge-only") if surface.options else "edge-only"
    return catmull_clark_limit_patches(
        cage.topology,
        cage.vertices,
        crease_edges=cage.crease_edges,
        crease_sharpness=cage.crease_sharpness,
        corner_vertices=cage.corner_vertices,
        corner_sharpness=cage.corner_sharpness,
        weights=cage.weights,
        boundary=str(boundary),
        tol=tol,
    )


def _nu_patches(surface: Surface, tol: float | None) -> LimitPatches:
    """Non-uniform (possibly rational) Catmull-Clark: exact NU bicubic patches on the
    tensor-product regions, fitted ones elsewhere with an *estimated* deviation (no
    closed-form NU limit points; see :mod:`cgdsl.kernel.patches.nonuniform`)."""
    from cgdsl.kernel.patches.nonuniform import nu_catmull_clark_limit_patches

    cage = surface.cage
    intervals = (cage.knot_intervals or {}).get("edge")
    boundary = (surface.options or {}).get("boundary", "edge-only")
    if len(cage.crease_edges):
        return _nu_tensor_only(surface, intervals, str(boundary))
    return nu_catmull_clark_limit_patches(
        cage.topology,
        cage.vertices,
        edge_intervals=intervals,
        weights=cage.weights,
        boundary=str(boundary),
        tol=tol,
        corners=cage.corner_vertices if len(cage.corner_vertices) else None,
    )


def _nu_tensor_only(surface: Surface, intervals, boundary: str) -> LimitPatches:
    """NU cages with crease tags (not part of the NU scheme): exact tensor regions only,
    else refused."""
    from cgdsl.kernel.patches.exact import catmull_clark_patches

    cage = surface.cage
    if intervals is None:
        intervals = np.ones(cage.topology.n_edges)
    layout = catmull_clark_patches(
        cage.topology,
        cage.vertices,
        crease_edges=cage.crease_edges,
        crease_sharpness=cage.crease_sharpness,
        corner_vertices=cage.corner_vertices,
        corner_sharpness=cage.corner_sharpness,
        weights=cage.weights,
        boundary=boundary,
        edge_intervals=intervals,
    )
    if len(layout.irregular_faces):
        f = int(layout.irregular_faces[0])
        raise ExportError(
            f"exact STEP of {surface.scheme}: the cage has corner or crease tags and "
            f"{len(layout.irregular_faces)} faces (first: face {f}) outside closed "
            "tensor-product regions; tagged non-uniform cages are written exactly only "
            "when every face is in such a region (export with faceted=true, or STL/3MF)"
        )
    return LimitPatches(layout.patches, (), np.zeros(0, np.int64), 0, 0, 0, 0.0, 0.0, 0)


def _ds_patches(surface: Surface, tol: float | None) -> LimitPatches:
    """Doo-Sabin: exact biquadratic patches at regular vertices, fitted bicubic ones
    around the extraordinary points (closed cages; see doo_sabin_limit_patches)."""
    cage = surface.cage
    return doo_sabin_limit_patches(cage.topology, cage.vertices, tol=tol, weights=cage.weights)


def surface_to_brep(
    surface: Surface, tol: float | None = None, rel_tol: float | None = None
) -> ExactShape:
    """Sewn B-spline faces of a Surface: a solid when the cage is closed, else a shell.

    Args:
        surface: a Catmull-Clark Surface value.
        tol: absolute tolerance for the fitted faces; default ``rel_tol`` times the
            cage's bounding-box diagonal (``rel_tol`` default :data:`DEFAULT_REL_TOL`).
    """
    size = _cage_size(surface.cage)
    if tol is None:
        tol = (DEFAULT_REL_TOL if rel_tol is None else float(rel_tol)) * size
    lp = surface_patches(surface, tol)
    patches = list(lp.exact) + list(lp.fitted)
    closed_cage = bool(surface.cage.topology.is_closed)
    # Exact faces meet to rounding; fitted ones share their boundary curves exactly.
    sew_tol = max(1e-7 * size, min(tol, 1e-4 * size) * 0.1)
    shape, closed = sew_patches(patches, sew_tol, want_solid=closed_cage)
    estimated = bool(getattr(lp, "deviation_estimated", False)) and bool(lp.fitted)
    gap_known = not np.isnan(lp.max_normal_gap_deg)
    out = ExactShape(
        shape=shape,
        faces_exact=len(lp.exact),
        faces_fitted=len(lp.fitted),
        max_deviation=lp.max_deviation,
        max_normal_gap_deg=lp.max_normal_gap_deg if gap_known else 0.0,
        tol=float(tol),
        closed=closed,
        deviation_estimated=estimated,
        normal_gap_measured=gap_known,
    )
    if lp.fitted and estimated:
        out.notes.append(
            f"{len(lp.fitted)} non-uniform faces outside tensor-product regions fitted with "
            f"{lp.segments}x{lp.segments} bicubic spans to extrapolated samples of "
            f"{lp.sample_levels} NU levels: ESTIMATED max deviation {lp.max_deviation:.3g} "
            f"<= tol {tol:.3g} (distance to the samples plus each sample's estimated "
            "distance to the limit: no closed-form NU limit points exist to measure "
            "against); G1 gap not measured"
        )
    elif lp.fitted:
        why = (
            "Doo-Sabin patches next to extraordinary points"
            if surface.scheme.lower() in DS_SCHEMES
            else "faces without an exact patch (extraordinary vertices, darts, "
            "semi-sharp creases, edge-only corners)"
        )
        out.notes.append(
            f"{len(lp.fitted)} {why} fitted with "
            f"{lp.segments}x{lp.segments} bicubic spans (max deviation {lp.max_deviation:.3g} "
            f"<= tol {tol:.3g}, G1 gap {lp.max_normal_gap_deg:.3g} deg)"
        )
    return out


# --------------------------------------------------------------------------------------
# Construction trees (BRep booleans)


def _primitive_brep(params: dict[str, Any]) -> Any:
    """Analytic OCCT solid of a primitive Node, in the conventions of geometry.primitives."""
    from OCP.BRepPrimAPI import (
        BRepPrimAPI_MakeBox,
        BRepPrimAPI_MakeCone,
        BRepPrimAPI_MakeCylinder,
        BRepPrimAPI_MakeSphere,
        BRepPrimAPI_MakeTorus,
    )
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    shape = params.get("shape")
    if shape == "box":
        sx, sy, sz = (float(s) for s in params["size"])
        o = (-sx / 2, -sy / 2, -sz / 2) if params.get("center") else (0.0, 0.0, 0.0)
        return BRepPrimAPI_MakeBox(gp_Pnt(*o), sx, sy, sz).Shape()
    if shape == "sphere":
        return BRepPrimAPI_MakeSphere(float(params["r"])).Shape()
    if shape in ("cylinder", "cone"):
        h = float(params["h"])
        z0 = -h / 2 if params.get("center") else 0.0
        ax = gp_Ax2(gp_Pnt(0, 0, z0), gp_Dir(0, 0, 1))
        r1, r2 = float(params["r1"]), float(params["r2"])
        if r1 == r2:
            return BRepPrimAPI_MakeCylinder(ax, r1, h).Shape()
        return BRepPrimAPI_MakeCone(ax, r1, r2, h).Shape()
    if shape == "torus":
        return BRepPrimAPI_MakeTorus(float(params["R"]), float(params["r"])).Shape()
    raise ExportError(f"exact STEP: unknown primitive shape {shape!r}")


def _profile_face(profile: Any) -> Any:
    """Planar OCCT face (in z = 0) of a closed 2D profile, or of several (even-odd).

    Each contour becomes one wire: the exact B-spline of a cut curve where the Polygon
    carries one (so the STEP holds the limit curve, not its refined polygon), else the
    polyline. A contour inside an odd number of others is a hole.
    """
    from OCP.BRepBuilderAPI import (
        BRepBuilderAPI_MakeFace,
        BRepBuilderAPI_MakePolygon,
        BRepBuilderAPI_MakeWire,
    )
    from OCP.gp import gp_Pnt
    from OCP.TopoDS import TopoDS

    polys = list(profile) if isinstance(profile, (list, tuple)) else [profile]

    def signed_area(p: np.ndarray) -> float:
        x, y = p[:, 0], p[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))

    def inside(pt: np.ndarray, poly: np.ndarray) -> bool:
        x, y = poly[:, 0], poly[:, 1]
        x2, y2 = np.roll(x, -1), np.roll(y, -1)
        cross = (y > pt[1]) != (y2 > pt[1])
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = x + (pt[1] - y) * (x2 - x) / (y2 - y)
        return bool(np.count_nonzero(cross & (pt[0] < xs)) % 2)

    wires = []
    for poly in polys:
        pts = np.asarray(poly.points, dtype=float)[:, :2]
        if poly.exact is not None:
            w = BRepBuilderAPI_MakeWire()
            for edge in curve_edges(poly.exact):
                w.Add(edge)
            if not w.IsDone():
                raise ExportError("exact STEP: the profile's B-spline is not a closed wire")
            wire = w.Wire()
        else:
            mp = BRepBuilderAPI_MakePolygon()
            for x, y in pts.tolist():
                mp.Add(gp_Pnt(x, y, 0.0))
            mp.Close()
            if not mp.IsDone():
                raise ExportError("exact STEP: OCCT could not make a wire of the profile")
            wire = mp.Wire()
        depth = sum(inside(pts[0], np.asarray(q.points)[:, :2]) for q in polys if q is not poly)
        hole = depth % 2 == 1
        ccw = signed_area(pts) > 0
        if ccw == hole:  # outlines run counter-clockwise, holes clockwise
            wire = TopoDS.Wire_s(wire.Reversed())
        wires.append((hole, wire))
    outlines = [w for h, w in wires if not h]
    if len(outlines) != 1:
        raise ExportError(
            f"exact STEP: an extruded profile needs exactly one outline, got {len(outlines)}"
        )
    mk = BRepBuilderAPI_MakeFace(outlines[0], True)
    for h, w in wires:
        if h:
            mk.Add(w)
    if not mk.IsDone():
        raise ExportError("exact STEP: OCCT could not make a face of the profile")
    return mk.Face()


def _extrude_brep(params: dict[str, Any]) -> Any:
    """Exact prism of a linear_extrude Node (straight: no twist, no scale)."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakePrism
    from OCP.gp import gp_Vec

    if float(params.get("twist", 0.0)) != 0.0 or tuple(params.get("scale", (1.0, 1.0))) != (
        1.0,
        1.0,
    ):
        raise ExportError("exact STEP: twisted or scaled extrusions have no exact form yet")
    h = float(params["height"])
    face = _profile_face(params["profile"])
    shape = BRepPrimAPI_MakePrism(face, gp_Vec(0.0, 0.0, h)).Shape()
    if params.get("center"):
        m = np.eye(4)
        m[2, 3] = -h / 2.0
        shape = _transform(shape, m)
    return shape


def _revolve_brep(params: dict[str, Any]) -> Any:
    """Exact solid of revolution of a rotate_extrude Node: the profile's (x, y) become
    (radius, z), revolved about +z by ``angle`` degrees (OpenSCAD's convention)."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeRevol
    from OCP.gp import gp_Ax1, gp_Dir, gp_Pnt

    face = _profile_face(params["profile"])
    # Rotating +90 degrees about x maps (x, y, 0) to (x, 0, y): the profile's plane.
    to_xz = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
    face = _transform(face, to_xz)
    angle = math.radians(float(params.get("angle", 360.0)))
    return BRepPrimAPI_MakeRevol(face, gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), angle).Shape()


def _transform(shape: Any, matrix: np.ndarray) -> Any:
    from OCP.BRepBuilderAPI import BRepBuilderAPI_GTransform, BRepBuilderAPI_Transform
    from OCP.gp import gp_GTrsf, gp_Mat, gp_Trsf, gp_XYZ

    M = np.asarray(matrix, dtype=float)
    A, t = M[:3, :3], M[:3, 3]
    if not np.allclose(M[3], [0, 0, 0, 1]):
        raise ExportError("exact STEP: projective transforms are not supported")
    # A similarity (rotation times uniform scale) keeps analytic surfaces analytic.
    s = abs(np.linalg.det(A)) ** (1 / 3)
    if s > 0 and np.allclose(A.T @ A, s * s * np.eye(3), atol=1e-12 * max(1.0, s * s)):
        trsf = gp_Trsf()
        R = A / s
        trsf.SetValues(*R[0], t[0], *R[1], t[1], *R[2], t[2])
        if not math.isclose(s, 1.0):
            scale = gp_Trsf()
            scale.SetScaleFactor(s)
            trsf.Multiply(scale)
        return BRepBuilderAPI_Transform(shape, trsf, True).Shape()
    g = gp_GTrsf(gp_Mat(*A.ravel()), gp_XYZ(*t))
    return BRepBuilderAPI_GTransform(shape, g, True).Shape()


def _boolean(kind: str, a: Any, b: Any) -> Any:
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Common, BRepAlgoAPI_Cut, BRepAlgoAPI_Fuse

    op = {
        "union": BRepAlgoAPI_Fuse,
        "difference": BRepAlgoAPI_Cut,
        "intersection": BRepAlgoAPI_Common,
    }[kind]
    algo = op(a, b)
    if not algo.IsDone():
        raise ExportError(
            f"exact STEP: OCCT {kind} failed (IsDone is false); "
            "pass faceted_fallback=true to export it as triangles"
        )
    return algo.Shape()


def _replay(solid: Solid, options: dict[str, Any], out: ExactShape) -> Any:
    """OCCT shape of a Solid's construction tree (recursive over Nodes)."""
    from cgdsl.geometry.step_faceted import mesh_to_occ_solid, shape_is_valid

    node = solid.node
    fallback = bool(options.get("faceted_fallback", False))

    def faceted(reason: str) -> Any:
        if not fallback:
            raise ExportError(
                f"exact STEP: {reason}; pass faceted_fallback=true to export that part as triangles"
            ).at(node.span if node is not None else None)
        out.notes.append(f"faceted fallback: {reason}")
        return mesh_to_occ_solid(solid.vertices, solid.triangles)

    if node is None:
        return faceted(f"solid '{solid.name}' has no construction tree")
    try:
        if node.kind == "primitive":
            return _primitive_brep(node.params)
        if node.kind == "surface":
            ex = surface_to_brep(node.params["surface"], options.get("tol"), options.get("rel_tol"))
            if not ex.closed:
                return faceted("the subdivision surface is open (not a solid)")
            out.merge_stats(ex)
            return ex.shape
        if node.kind == "transform":
            (child,) = node.children
            return _transform(_replay(child, options, out), node.params["matrix"])
        if node.kind in ("union", "difference", "intersection"):
            shapes = [_replay(c, options, out) for c in node.children]
            acc = shapes[0]
            for s in shapes[1:]:
                acc = _boolean(node.kind, acc, s)
            if not shape_is_valid(acc):
                raise ExportError(f"OCCT {node.kind} gave an invalid solid")
            return acc
        if node.kind == "extrude":
            return _extrude_brep(node.params)
        if node.kind == "revolve":
            return _revolve_brep(node.params)
        if node.kind == "mesh":
            return faceted("the solid is a plain mesh")
        return faceted(f"construction step {node.kind!r} has no exact form yet")
    except ExportError as err:
        if err.span is None and node.span is not None:
            err.at(node.span)
        if fallback and "faceted fallback" not in err.message and node.kind != "mesh":
            out.notes.append(f"faceted fallback after: {err.message}")
            return mesh_to_occ_solid(solid.vertices, solid.triangles)
        raise
    except KernelError as err:
        raise ExportError(f"exact STEP: {err.message}").at(node.span) from err
    except Exception as err:
        # OCCT signals failures as Standard_Failure and friends: report them at the step.
        if not type(err).__module__.startswith("OCP"):
            raise
        if fallback and node.kind != "mesh":
            out.notes.append(f"faceted fallback after OCCT {type(err).__name__}: {err}")
            return mesh_to_occ_solid(solid.vertices, solid.triangles)
        raise ExportError(
            f"exact STEP: OCCT failed on this {node.kind} ({type(err).__name__}: {err}); "
            "pass faceted_fallback=true to export it as triangles"
        ).at(node.span) from None


def solid_to_brep(solid: Solid, options: dict[str, Any] | None = None) -> ExactShape:
    """Replay a Solid's construction tree with exact faces and OCCT booleans."""
    from cgdsl.geometry.step_faceted import shape_is_valid

    options = dict(options or {})
    out = ExactShape(shape=None)
    out.shape = _replay(solid, options, out)
    out.closed = True
    if not shape_is_valid(out.shape):
        raise ExportError("OCCT reports the exact solid as invalid (BRepCheck)").at(
            solid.node.span if solid.node is not None else None
        )
    return out


def tree_has_exact_parts(solid: Solid) -> bool:
    """True when a Solid's tree holds a subdivision surface (worth an exact STEP)."""
    node = solid.node
    if node is None:
        return False
    if node.kind == "surface":
        return True
    return any(tree_has_exact_parts(c) for c in node.children)


# --------------------------------------------------------------------------------------
# Curves


def curve_to_occ(curve: Any) -> Any:
    """An OCCT edge of a kernel B-spline curve (see :func:`_occ_curve`), or a wire of
    its C1 pieces when it has corners (:func:`curve_edges`)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeWire

    edges = curve_edges(curve)
    if len(edges) == 1:
        return edges[0]
    w = BRepBuilderAPI_MakeWire()
    for e in edges:
        w.Add(e)
    return w.Wire()


def _occ_curve(curve: Any) -> Any:
    """A Geom_BSplineCurve of a kernel B-spline curve (attributes ``degree``, ``knots``,
    ``points``, optional ``weights``), clamped first: OCCT evaluates a non-periodic
    B-spline over its whole knot range, so an unclamped (e.g. Chaikin, uniform) curve
    must be converted to its clamped form on [knots[p], knots[n]]."""
    from OCP.Geom import Geom_BSplineCurve
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array1OfPnt
    from OCP.TColStd import TColStd_Array1OfReal

    from cgdsl.kernel.patches.knots import clamp_knots

    pts = np.asarray(_attr(curve, ("points", "control_points", "poles")), dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise ExportError(f"exact STEP: curve control points must be (n, 2|3), got {pts.shape}")
    if pts.shape[1] == 2:
        pts = np.concatenate([pts, np.zeros((len(pts), 1))], axis=1)
    knots = np.asarray(_attr(curve, ("knots", "knot_vector")), dtype=float)
    degree = int(_attr(curve, ("degree",)))
    weights = getattr(curve, "weights", None)
    w = np.ones(len(pts)) if weights is None else np.asarray(weights, dtype=float)
    T, hom = clamp_knots(knots, np.concatenate([pts * w[:, None], w[:, None]], 1), degree)
    w = hom[:, 3]
    pts = hom[:, :3] / w[:, None]
    arr = TColgp_Array1OfPnt(1, len(pts))
    for i, (x, y, z) in enumerate(pts.tolist(), start=1):
        arr.SetValue(i, gp_Pnt(x, y, z))
    k, m = _knots_mults(T)
    if weights is None:
        c = Geom_BSplineCurve(arr, k, m, degree)
    else:
        wa = TColStd_Array1OfReal(1, len(pts))
        for i, x in enumerate(w.tolist(), start=1):
            wa.SetValue(i, x)
        c = Geom_BSplineCurve(arr, wa, k, m, degree)
    return c


def curve_edges(curve: Any) -> list[Any]:
    """OCCT edges of a kernel B-spline curve, one per C1 piece: the curve is cut at its
    interior knots of multiplicity >= degree (a corner from zero knot intervals), where
    BOPAlgo_ArgumentAnalyzer reports a C0 edge and offsets refuse it; a prism of the
    pieces then has one smooth side face per piece and a real edge at the corner."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeVertex

    c = _occ_curve(curve)
    p = c.Degree()
    breaks = [c.Knot(i) for i in range(2, c.NbKnots()) if c.Multiplicity(i) >= p]
    if not breaks:
        return [BRepBuilderAPI_MakeEdge(c).Edge()]
    ts = [c.FirstParameter(), *breaks, c.LastParameter()]
    # Shared vertices, so the pieces form one connected (and, if the curve is, closed) wire.
    closed = c.StartPoint().Distance(c.EndPoint()) <= 1e-9 * max(1.0, _extent(c))
    vertices = [BRepBuilderAPI_MakeVertex(c.Value(t)).Vertex() for t in ts]
    if closed:
        vertices[-1] = vertices[0]
    edges = []
    for k, (a, b) in enumerate(zip(ts, ts[1:])):
        piece = c.Copy()
        piece.Segment(a, b)
        edges.append(BRepBuilderAPI_MakeEdge(piece, vertices[k], vertices[k + 1]).Edge())
    return edges


def _extent(c: Any) -> float:
    pts = np.array([c.Pole(i).Coord() for i in range(1, c.NbPoles() + 1)])
    return float(np.ptp(pts, axis=0).max())


def _attr(obj: Any, names: tuple[str, ...]) -> Any:
    for n in names:
        if hasattr(obj, n):
            return getattr(obj, n)
    raise ExportError(f"exact STEP: curve object {type(obj).__name__} has none of {names}")


# --------------------------------------------------------------------------------------
# Export


def _to_exact(value: Any, options: dict[str, Any], out: ExactShape) -> Any:
    if isinstance(value, Surface):
        try:
            ex = surface_to_brep(value, options.get("tol"), options.get("rel_tol"))
        except (ExportError, KernelError) as err:
            if not options.get("faceted_fallback"):
                raise
            # The user allowed triangles where no exact form can be made: the refined mesh.
            from cgdsl.geometry.meshes import as_triangles
            from cgdsl.geometry.step_faceted import mesh_to_occ_solid

            v, t, _ = as_triangles(value)
            out.notes.append(f"faceted fallback: {err.message}")
            out.closed = True
            return mesh_to_occ_solid(v, t)
        out.merge_stats(ex)
        out.closed = ex.closed
        return ex.shape
    if isinstance(value, Solid):
        ex = solid_to_brep(value, options)
        out.merge_stats(ex)
        out.closed = True
        return ex.shape
    if isinstance(value, Polygon):
        if value.exact is None:
            from cgdsl.geometry.step_faceted import polylines_to_occ

            return polylines_to_occ([(value.points, value.closed)])
        return curve_to_occ(value.exact)

    if isinstance(value, (list, tuple)):
        from OCP.BRep import BRep_Builder
        from OCP.TopoDS import TopoDS_Compound

        builder = BRep_Builder()
        comp = TopoDS_Compound()
        builder.MakeCompound(comp)
        for v in value:
            builder.Add(comp, _to_exact(v, options, out))
        return comp
    raise ExportError(f"exact STEP cannot write a {type(value).__name__}")


def _count_faces(shape: Any) -> int:
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    n = 0
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        n += 1
        explorer.Next()
    return n


def build_exact(value: Any, options: dict[str, Any] | None = None) -> tuple[Any, ExactShape]:
    """The exact OCCT shape of ``value`` (checked valid) and its statistics.

    Raises:
        ExportError: no exact form (and no ``faceted_fallback``), or OCCT reports the
            shape as invalid.
    """
    from cgdsl.geometry.step_faceted import shape_is_valid

    options = dict(options or {})
    out = ExactShape(shape=None)
    # Kernel errors (GeometryError, ParameterError...) pass through: write_export turns
    # them into an ExportError at the export call.
    shape = _to_exact(value, options, out)
    if not shape_is_valid(shape):
        raise ExportError("OCCT reports the exact shape as invalid (BRepCheck)")
    if out.closed:
        # What CAD checks next (step_cad): closed faces split, honest edge tolerances,
        # capped at the export tolerance (fitted faces may be that far from each other).
        finished = finish_for_cad(shape, max(out.tol, 1e-5 * _shape_size(shape)))
        if shape_is_valid(finished):
            shape = finished
    out.shape = shape
    return shape, out


def _shape_size(shape: Any) -> float:
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    return float(np.hypot.reduce([x1 - x0, y1 - y0, z1 - z0]))


def exact_report(shape: Any, out: ExactShape) -> dict[str, Any]:
    """The build-report entries of an exact shape (faces, deviation, volume...)."""
    vertex_tol, edge_tol = max_tolerances(shape)
    report: dict[str, Any] = {
        "kind": "exact",
        "faces": _count_faces(shape),
        "faces_exact": out.faces_exact,
        "faces_fitted": out.faces_fitted,
        "max_deviation": out.max_deviation,
        "max_normal_gap_deg": out.max_normal_gap_deg if out.normal_gap_measured else None,
        "deviation_estimated": out.deviation_estimated,
        "tol": out.tol,
        "valid": True,
        "closed": out.closed,
        "max_vertex_tolerance": vertex_tol,
        "max_edge_tolerance": edge_tol,
        "notes": list(out.notes),
    }
    if out.closed:
        report["volume"] = exact_volume(shape)
    return report


def export_step(value: Any, path: pathlib.Path, options: dict[str, Any] | None = None) -> dict:
    """Write ``value`` as an exact STEP file; returns report data for the build report.

    Options: ``tol`` (absolute) or ``rel_tol`` (fraction of the cage size, default
    1e-3) for the faces fitted near extraordinary vertices; ``faceted_fallback``
    (default false) allows triangles where OCCT cannot do a construction step;
    ``name`` the product name (default: the Solid's name, else the file stem). The
    value's ``color`` (Solid, Surface) becomes the product's XDE colour.

    Report keys: format, kind ("exact"), faces, faces_exact, faces_fitted,
    max_deviation, deviation_estimated (true: max_deviation is an estimate, non-uniform
    fitted faces), max_normal_gap_deg (None when not measured), tol, valid, closed,
    volume (solids), bytes, notes.
    """
    from cgdsl.geometry.step_faceted import write_step_shape

    options = dict(options or {})
    path = pathlib.Path(path)
    name = options.get("name") or (value.name if isinstance(value, Solid) else path.stem)
    shape, out = build_exact(value, options)
    report = write_step_shape(
        shape, path, str(name), color=getattr(value, "color", None), pcurves=True
    )
    report.update(exact_report(shape, out))
    return report
