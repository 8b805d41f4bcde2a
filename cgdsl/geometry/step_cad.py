"""What CAD systems check on an exact solid, made to hold before it is written.

OCCT's BOPAlgo_ArgumentAnalyzer (FreeCAD's "Check geometry" with its BOP check) and the
operations users run next (booleans, offsets, fillets, FreeCAD's volume) refuse or
miscompute shapes that BRepCheck_Analyzer accepts:

* faces whose B-spline is only C0 inside (an interior knot of multiplicity >= degree):
  :func:`c0_free_pieces` cuts such surfaces along those knot lines before sewing;
* closed periodic faces that meet themselves along a seam (cylinders, revolutions):
  FreeCAD 0.20 integrates their volume wrongly (0.35 % on the cam demo's bore), so
  :func:`finish_for_cad` splits them in two (ShapeUpgrade_ShapeDivideClosed);
* faces left split by booleans where coplanar operands met: merged on solids of planes
  and cylinders (ShapeUpgrade_UnifySameDomain, FreeCAD's "Refine"), or offsets fail;
* edge tolerances smaller than the real distance between an edge's 3D curve and its
  faces (sewn fitted faces, boolean intersection curves): InvalidCurveOnSurface.
  :func:`finish_for_cad` sets each tolerance to the measured distance
  (BOPTools_AlgoTools.CorrectCurveOnSurface, capped at the export tolerance) and
  reports the largest vertex and edge tolerance.

Must not import cgdsl.grammar or cgdsl.eval.
"""

from __future__ import annotations

from typing import Any

__all__ = ["c0_breaks", "c0_free_pieces", "finish_for_cad", "max_tolerances"]


def c0_breaks(surface: Any) -> tuple[list[float], list[float]]:
    """Interior knots of a Geom_BSplineSurface where it is only C0 (multiplicity >= degree),
    in u and in v: the parameter lines along which the face must be split."""
    bu = [surface.UKnot(i) for i in range(2, surface.NbUKnots())
          if surface.UMultiplicity(i) >= surface.UDegree()]
    bv = [surface.VKnot(i) for i in range(2, surface.NbVKnots())
          if surface.VMultiplicity(i) >= surface.VDegree()]
    return bu, bv


def c0_free_pieces(surface: Any) -> list[Any]:
    """The surface cut at its C0 knot lines into pieces that are C1 (at least) inside.

    A face whose B-spline has an interior knot of multiplicity >= degree carries a C0
    seam inside: BOPAlgo_ArgumentAnalyzer (FreeCAD's "Check geometry") reports it as
    GeomAbs_C0, offsets and fillets refuse it and FreeCAD's volume integration drifts.
    Where the seam is a real crease it must be an edge anyway; where it is only the
    parametrisation (the triple knots of an exact rational sphere) the pieces join G1.
    """

    bu, bv = c0_breaks(surface)
    if not bu and not bv:
        return [_spans_along_v(_unit_knots(surface))]
    u0, u1, v0, v1 = surface.Bounds()
    us = [u0, *bu, u1]
    vs = [v0, *bv, v1]
    out = []
    for a, b in zip(us, us[1:]):
        for c, d in zip(vs, vs[1:]):
            piece = surface.Copy()  # OCP returns the derived type
            piece.Segment(a, b, c, d)
            out.append(_spans_along_v(_unit_knots(piece)))
    return out


def _spans_along_v(surface: Any) -> Any:
    """The surface with u and v exchanged when it has more knot spans in u than in v.

    OCCT's fixed-order volume integration (BRepGProp::VolumeProperties without an
    accuracy, what FreeCAD's Shape.Volume calls) takes too few points across the u
    spans of a trimmed face: on the mouse's packed side face (7 x 1 spans) it was
    61 mm^3 off (3.4e-4 of the part) while its mirror image (1 x 7 spans) was exact.
    The geometry is the same; u is reversed too, so the normal keeps its direction
    (exchanging u and v alone flips it: an open shell's side would depend on it).
    """
    if surface.NbUKnots() > surface.NbVKnots():
        surface.ExchangeUV()
        surface.UReverse()
    return surface


def _unit_knots(surface: Any) -> Any:
    """The surface with its knots mapped affinely onto [0, 1] x [0, 1] (same geometry).

    BOPAlgo_ArgumentAnalyzer's self-interference test reported an octant of the exact
    rational sphere (knots [2, 3] x [3, 4]) as self-intersecting; the same surface on
    [0, 1] x [0, 1], reversed, or moved by 1e-3 passes: its answer depends on the
    parameter values, and unit knot ranges are what CAD systems write themselves.
    """
    from OCP.TColStd import TColStd_Array1OfReal

    for n, knot, setter in (
        (surface.NbUKnots(), surface.UKnot, surface.SetUKnots),
        (surface.NbVKnots(), surface.VKnot, surface.SetVKnots),
    ):
        k0, k1 = knot(1), knot(n)
        if (k0, k1) == (0.0, 1.0):
            continue
        arr = TColStd_Array1OfReal(1, n)
        for i in range(1, n + 1):
            arr.SetValue(i, (knot(i) - k0) / (k1 - k0))
        setter(arr)
    return surface


def max_tolerances(shape: Any) -> tuple[float, float]:
    """(largest vertex tolerance, largest edge tolerance) of a shape."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = []
    for kind, cast in ((TopAbs_VERTEX, TopoDS.Vertex_s), (TopAbs_EDGE, TopoDS.Edge_s)):
        worst = 0.0
        ex = TopExp_Explorer(shape, kind)
        while ex.More():
            worst = max(worst, BRep_Tool.Tolerance_s(cast(ex.Current())))
            ex.Next()
        out.append(worst)
    return out[0], out[1]


def _only_planes_and_cylinders(shape: Any) -> bool:
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Cylinder, GeomAbs_Plane
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        kind = BRepAdaptor_Surface(TopoDS.Face_s(ex.Current())).GetType()
        if kind not in (GeomAbs_Plane, GeomAbs_Cylinder):
            return False
        ex.Next()
    return True


def _size(shape: Any) -> float:
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)
    x0, y0, z0, x1, y1, z1 = box.Get()
    return max(x1 - x0, y1 - y0, z1 - z0, 1e-300)


def finish_for_cad(shape: Any, tol_max: float) -> Any:
    """The shape with closed periodic faces split in two and tolerances that cover the
    real curve-on-surface distances (at most ``tol_max``); the input is not changed.

    Raises nothing: when a step fails, its input is kept (the caller checks validity).
    """
    from OCP.BOPTools import BOPTools_AlgoTools
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Copy
    from OCP.ShapeUpgrade import ShapeUpgrade_ShapeDivideClosed, ShapeUpgrade_UnifySameDomain
    from OCP.TopTools import TopTools_IndexedMapOfShape

    from cgdsl.geometry.step_edges import refit_off_surface_edges
    from cgdsl.geometry.step_faceted import shape_is_valid

    # Booleans leave coplanar / co-cylindrical faces split where the operands met (the
    # bracket: 21 faces, 15 after merging); OCCT's offset of the split solid fails where
    # the merged one works (FreeCAD's "Refine" does the same merge).
    # Only on planes and cylinders: on B-spline faces it merged neighbours of the mouse
    # shell, and on the cones of a revolved polyline it left tolerances of 2.9 mm.
    if _only_planes_and_cylinders(shape):
        unifier = ShapeUpgrade_UnifySameDomain(shape, True, True, False)
        unifier.Build()
        merged = unifier.Shape()
        if shape_is_valid(merged) and max(max_tolerances(merged)) <= max(
            max_tolerances(shape)
        ):
            shape = merged
    divider = ShapeUpgrade_ShapeDivideClosed(shape)
    divider.SetNbSplitPoints(1)
    if divider.Perform() and shape_is_valid(divider.Result()):
        shape = divider.Result()
    else:
        shape = BRepBuilderAPI_Copy(shape).Shape()  # tolerances are changed in place below
    # Boolean intersection edges as far as 3.6e-3 from a face: re-computed onto both
    # faces (step_edges), as a reader resets every edge tolerance to 1e-7.
    refit_off_surface_edges(shape, _size(shape))
    none = TopTools_IndexedMapOfShape()
    BOPTools_AlgoTools.CorrectCurveOnSurface_s(shape, none, tol_max, False)
    BOPTools_AlgoTools.CorrectPointOnCurve_s(shape, none, tol_max, False)
    return shape
