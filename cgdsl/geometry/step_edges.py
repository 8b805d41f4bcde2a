"""Edges that lie on their faces: boolean intersection curves re-computed before writing.

OCCT's booleans approximate each face/face intersection curve (3D curve and two
p-curves) within a tolerance of their own, and record that tolerance on the edge (up
to 3.6e-3 mm on the Doo-Sabin knob, a B-spline face cut by a cylinder). STEP carries no
per-edge tolerance: readers give every edge the file's uncertainty (1e-7) and CAD's
checks (BOPAlgo_ArgumentAnalyzer, FreeCAD's "Check geometry") then report
InvalidCurveOnSurface. :func:`refit_off_surface_edges` re-computes such edges: points of
the true intersection of the two faces' surfaces (a Newton correction onto both
surfaces from the boolean's own curve), then a 3D curve and two p-curves fitted through
the same points at the same parameters, kept only where the result is measured to lie
on both faces within the target (else the edge is left as it was).

Must not import cgdsl.grammar or cgdsl.eval.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "FaceSurface",
    "curve_on_surface_distance",
    "edge_faces",
    "intersection_point",
    "refit_off_surface_edges",
]


def edge_faces(shape: Any) -> list[tuple[Any, list[Any]]]:
    """[(edge, [faces])] in the shape's (deterministic) map order."""
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    m = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, m)
    out = []
    for i in range(1, m.Extent() + 1):
        faces: list[Any] = []
        for f in m.FindFromIndex(i):
            f = TopoDS.Face_s(f)
            if not any(f.IsSame(g) for g in faces):
                faces.append(f)
        out.append((TopoDS.Edge_s(m.FindKey(i)), faces))
    return out


def curve_on_surface_distance(edge: Any, face: Any, n: int = 64) -> float:
    """Largest distance between the edge's 3D curve and its p-curve on ``face`` lifted
    onto the face's surface, at equal parameters (what BRepCheck and the STEP reader's
    checks measure), over ``n + 1`` samples."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Curve2d, BRepAdaptor_Surface

    c3 = BRepAdaptor_Curve(edge)
    c2 = BRepAdaptor_Curve2d(edge, face)
    s = BRepAdaptor_Surface(face, False)
    a, b = c3.FirstParameter(), c3.LastParameter()
    worst = 0.0
    for k in range(n + 1):
        t = a + (b - a) * k / n
        uv = c2.Value(t)
        worst = max(worst, c3.Value(t).Distance(s.Value(uv.X(), uv.Y())))
    return worst


class FaceSurface:
    """A face's surface (location applied) with foot points near a guess."""

    def __init__(self, face: Any) -> None:
        from OCP.BRep import BRep_Tool

        self.s = BRep_Tool.Surface_s(face)
        u0, u1, v0, v1 = self.s.Bounds()
        self.box = (
            (-math.inf, math.inf) if self.s.IsUPeriodic() else (u0, u1),
            (-math.inf, math.inf) if self.s.IsVPeriodic() else (v0, v1),
        )

    def d1(self, u: float, v: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from OCP.gp import gp_Pnt, gp_Vec

        p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        self.s.D1(u, v, p, du, dv)
        return np.array(p.Coord()), np.array(du.Coord()), np.array(dv.Coord())

    def foot(self, x: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(uv, point, unit normal) of the closest point near ``uv`` (Gauss-Newton; plain
        floats: numpy's per-call overhead on 2- and 3-vectors was most of the time)."""
        from OCP.gp import gp_Pnt, gp_Vec

        (ua, ub), (va, vb) = self.box
        x0, x1, x2 = (float(c) for c in x)
        u, v = float(uv[0]), float(uv[1])
        P, DU, DV = gp_Pnt(), gp_Vec(), gp_Vec()
        for _ in range(8):
            self.s.D1(u, v, P, DU, DV)
            px, py, pz = P.Coord()
            ax, ay, az = DU.Coord()
            bx, by, bz = DV.Coord()
            rx, ry, rz = x0 - px, x1 - py, x2 - pz
            guu = ax * ax + ay * ay + az * az
            guv = ax * bx + ay * by + az * bz
            gvv = bx * bx + by * by + bz * bz
            ru = ax * rx + ay * ry + az * rz
            rv = bx * rx + by * ry + bz * rz
            det = guu * gvv - guv * guv
            if det <= 0.0:
                break
            su = (ru * gvv - rv * guv) / det
            sv = (rv * guu - ru * guv) / det
            u = min(max(u + su, ua), ub)
            v = min(max(v + sv, va), vb)
            if abs(su) * math.sqrt(guu) + abs(sv) * math.sqrt(gvv) < 1e-15:
                break
        self.s.D1(u, v, P, DU, DV)
        ax, ay, az = DU.Coord()
        bx, by, bz = DV.Coord()
        n = (ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx)
        length = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        return np.array((u, v)), np.array(P.Coord()), np.array(n) / length


def intersection_point(
    x: np.ndarray, s1: FaceSurface, uv1: np.ndarray, s2: FaceSurface, uv2: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A point on both surfaces near ``x`` (Newton: move along both normals onto both
    tangent planes), with its parameters on each; None where they meet tangentially."""
    for _ in range(30):
        uv1, q1, n1 = s1.foot(x, uv1)
        uv2, q2, n2 = s2.foot(x, uv2)
        c = float(n1 @ n2)
        det = 1.0 - c * c
        if det < 1e-2:
            # faces meeting (nearly) tangentially, at under 6 degrees (sewn fitted faces
            # a gap of 1e-7 apart, a flat top on a rounded rim): Newton would slide along
            # the faces; the point halfway between the two surfaces instead
            mid = 0.5 * (q1 + q2)
            if float(np.linalg.norm(mid - x)) <= 1e-14 * scale:
                return x, uv1, uv2
            x = mid
            continue
        r1, r2 = float(n1 @ (q1 - x)), float(n2 @ (q2 - x))
        a = (r1 - c * r2) / det
        b = (r2 - c * r1) / det
        move = a * n1 + b * n2
        x = x + move
        if float(np.linalg.norm(move)) <= 1e-14 * scale:
            uv1, q1, _ = s1.foot(x, uv1)
            uv2, q2, _ = s2.foot(x, uv2)
            if max(np.linalg.norm(q1 - x), np.linalg.norm(q2 - x)) > 1e-11 * scale:
                return None
            return x, uv1, uv2
    return None


def _knot_crossings_of(c2: Any, face: Any, a: float, b: float, n: int) -> list[float]:
    """Parameters where the edge's p-curve on a B-spline face crosses one of the
    surface's interior knot lines (where the intersection curve's curvature may jump)."""
    from OCP.BRep import BRep_Tool

    surf = BRep_Tool.Surface_s(face)
    if not hasattr(surf, "NbUKnots"):
        return []
    lines = [(0, surf.UKnot(i)) for i in range(2, surf.NbUKnots())]
    lines += [(1, surf.VKnot(i)) for i in range(2, surf.NbVKnots())]
    ts = [a + (b - a) * k / n for k in range(n + 1)]
    uv = [c2.Value(t).Coord() for t in ts]
    out = []
    for axis, knot in lines:
        for k in range(n):
            f0, f1 = uv[k][axis] - knot, uv[k + 1][axis] - knot
            if f0 == 0.0 or f0 * f1 >= 0.0:
                continue
            lo, hi = ts[k], ts[k + 1]
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if (c2.Value(mid).Coord()[axis] - knot) * f0 > 0:
                    lo = mid
                else:
                    hi = mid
            out.append(0.5 * (lo + hi))
    return out


def _hermite_knots(ts: list[float]) -> tuple[Any, Any]:
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal

    knots = TColStd_Array1OfReal(1, len(ts))
    mults = TColStd_Array1OfInteger(1, len(ts))
    for i, t in enumerate(ts, start=1):
        knots.SetValue(i, t)
        mults.SetValue(i, 4 if i in (1, len(ts)) else 2)
    return knots, mults


def _hermite_poles(ts: list[float], x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Poles of the C1 cubic spline with knots ``ts`` (inner ones double) through the
    points ``x`` with derivatives ``dx``."""
    out = [x[0]]  # the points at the double knots lie between their two poles
    for i in range(len(ts) - 1):
        h = ts[i + 1] - ts[i]
        out += [x[i] + h / 3 * dx[i], x[i + 1] - h / 3 * dx[i + 1]]
    return np.array([*out, x[-1]])


class _EdgeFit:
    """Points of the true intersection of an edge's two face surfaces at the edge's own
    parameters (cached), and C1 cubic Hermite splines through them: a 3D curve and one
    p-curve per face with the same knots, whose derivatives are the intersection's
    tangent, so they agree at equal parameters to O(h^4) between the points."""

    def __init__(self, edge: Any, faces: list[Any], scale: float) -> None:
        from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Curve2d

        self.c3 = BRepAdaptor_Curve(edge)
        self.c2 = [BRepAdaptor_Curve2d(edge, f) for f in faces]
        self.s = [FaceSurface(f) for f in faces]
        self.faces = faces
        self.scale = scale
        self.a, self.b = self.c3.FirstParameter(), self.c3.LastParameter()
        self.cache: dict[float, tuple[np.ndarray, ...] | None] = {}

    def sample(self, t: float) -> tuple[np.ndarray, ...] | None:
        """(point, derivative, uv1, duv1, uv2, duv2) at ``t``; None at tangent faces."""
        if t in self.cache:
            return self.cache[t]
        from OCP.gp import gp_Pnt, gp_Vec

        s = self.s
        guess = [np.array(c.Value(t).Coord()) for c in self.c2]
        p, d = gp_Pnt(), gp_Vec()
        self.c3.D1(t, p, d)
        x, old_d = np.array(p.Coord()), np.array(d.Coord())
        out: tuple[np.ndarray, ...] | None = None
        hit = intersection_point(x, s[0], guess[0], s[1], guess[1], self.scale)
        if hit is None and t in (self.a, self.b):
            # an end on a face's boundary, its intersection just outside the surface's
            # range: the old end (the vertex's tolerance covers it)
            hit = (x, s[0].foot(x, guess[0])[0], s[1].foot(x, guess[1])[0])
        uv = [] if hit is None else list(hit[1:])
        if hit is not None:
            x = hit[0]
        if uv:
            frames = [s[i].d1(*uv[i]) for i in range(2)]
            normals = [np.cross(fr[1], fr[2]) for fr in frames]
            normals = [nv / np.linalg.norm(nv) for nv in normals]
            tangent = np.cross(*normals)
            norm = float(np.linalg.norm(tangent))
            if norm < 0.1:  # tangent faces: the old direction in their mean tangent plane
                mean = normals[0] + math.copysign(1.0, float(normals[0] @ normals[1])) * normals[1]
                tangent = old_d - (old_d @ mean) / (mean @ mean) * mean
                norm = float(np.linalg.norm(tangent))
            if norm > 0.0:
                tangent *= math.copysign(float(np.linalg.norm(old_d)) / norm,
                                         float(tangent @ old_d))
                duv = [np.linalg.lstsq(np.stack([fr[1], fr[2]], axis=1), tangent,
                                       rcond=None)[0] for fr in frames]
                out = (x, tangent, uv[0], duv[0], uv[1], duv[1])
        self.cache[t] = out
        return out

    def build(self, ts: list[float]) -> tuple[Any, list[Any]] | None:
        from OCP.Geom import Geom_BSplineCurve
        from OCP.Geom2d import Geom2d_BSplineCurve
        from OCP.gp import gp_Pnt, gp_Pnt2d
        from OCP.TColgp import TColgp_Array1OfPnt, TColgp_Array1OfPnt2d

        samples = [self.sample(t) for t in ts]
        if any(x is None for x in samples):
            return None
        knots, mults = _hermite_knots(ts)
        P = _hermite_poles(ts, np.array([x[0] for x in samples]),
                           np.array([x[1] for x in samples]))
        arr = TColgp_Array1OfPnt(1, len(P))
        for i, q in enumerate(P.tolist(), start=1):
            arr.SetValue(i, gp_Pnt(*q))
        pcurves = []
        for k in (2, 4):
            Q = _hermite_poles(ts, np.array([x[k] for x in samples]),
                               np.array([x[k + 1] for x in samples]))
            arr2 = TColgp_Array1OfPnt2d(1, len(Q))
            for j, q in enumerate(Q.tolist(), start=1):
                arr2.SetValue(j, gp_Pnt2d(*q))
            pcurves.append(Geom2d_BSplineCurve(arr2, knots, mults, 3))
        return Geom_BSplineCurve(arr, knots, mults, 3), pcurves

    def fit(
        self, target: float, floor: float = 0.0, n: int = 32, rounds: int = 10
    ) -> tuple[Any, list[Any], float] | None:
        """Curves within ``target`` of both surfaces at every interval's quarter points,
        the parameters refined where they are not; else the best fit within ``floor``;
        None when neither is reached."""
        a, b = self.a, self.b
        ts = {a + (b - a) * k / n for k in range(n + 1)}
        for f in self.faces:
            ts.update(_knot_crossings_of(self.c2[self.faces.index(f)], f, a, b, 4 * n))
        ts = sorted(ts)
        ts = [t for i, t in enumerate(ts) if i == 0 or t - ts[i - 1] > 1e-9 * (b - a)]
        best = None
        for _ in range(rounds):
            built = self.build(ts)
            if built is None:
                return best
            errs = _interval_errors(built[0], built[1], [s.s for s in self.s], ts)
            worst = max(errs)
            if worst <= target:
                return built[0], built[1], worst
            if worst <= floor and (best is None or worst < best[2]):
                best = built[0], built[1], worst
            # where the faces are a gap apart, the error cannot go below half of it
            gap = [max(self._gap(t0), self._gap(t1)) for t0, t1 in zip(ts, ts[1:])]
            split = [i for i, e in enumerate(errs) if e > max(target, 1.05 * gap[i])]
            if not split:
                return best
            ts = sorted(ts + [0.5 * (ts[i] + ts[i + 1]) for i in split])
        return best

    def _gap(self, t: float) -> float:
        """Distance of the sample at ``t`` from the farther surface (0 on an intersection)."""
        x = self.sample(t)
        if x is None:
            return 0.0
        pairs = zip(self.s, (x[2], x[4]))
        return max(float(np.linalg.norm(s.d1(*uv)[0] - x[0])) for s, uv in pairs)


def _interval_errors(
    curve: Any, pcurves: list[Any], surfs: list[Any], ts: list[float]
) -> list[float]:
    """Per interval of ``ts``: the largest curve-to-lifted-p-curve distance at its
    quarter points."""
    out = []
    for t0, t1 in zip(ts, ts[1:]):
        worst = 0.0
        for f in (0.25, 0.5, 0.75):
            t = t0 + f * (t1 - t0)
            p = curve.Value(t)
            for s, c in zip(surfs, pcurves):
                uv = c.Value(t)
                worst = max(worst, p.Distance(s.Value(uv.X(), uv.Y())))
        out.append(worst)
    return out


#: Target distance (mm) of an edge from its faces: half the 1e-7 a STEP reader gives
#: every edge (the file's uncertainty).
TARGET = 5e-8


def _candidate_distance(curve: Any, pcurves: list[Any], faces: list[Any], a: float,
                        b: float, n: int) -> float:
    """Largest distance of a fitted 3D curve from its fitted p-curves lifted on the
    faces' surfaces, at ``n + 1`` equal parameters."""
    from OCP.BRep import BRep_Tool

    surfs = [BRep_Tool.Surface_s(f) for f in faces]
    worst = 0.0
    for k in range(n + 1):
        t = a + (b - a) * k / n
        p = curve.Value(t)
        for s, c in zip(surfs, pcurves):
            uv = c.Value(t)
            worst = max(worst, p.Distance(s.Value(uv.X(), uv.Y())))
    return worst


def refit_off_surface_edges(shape: Any, scale: float, target: float = TARGET) -> int:
    """Re-compute, IN PLACE, the edges between two faces whose curves are further than
    ``target`` from a face (``scale``: the part's size, for the Newton stop); returns how
    many were replaced. An edge is replaced only when the new curves are measured (at
    1,025 parameters) within the target of both faces and closer than the old ones."""
    from OCP.BRep import BRep_Builder, BRep_Tool
    from OCP.BRepLib import BRepLib
    from OCP.ShapeFix import ShapeFix_ShapeTolerance
    from OCP.TopAbs import TopAbs_EDGE

    builder = BRep_Builder()
    done = 0
    for edge, faces in edge_faces(shape):
        if len(faces) != 2 or any(BRep_Tool.IsClosed_s(edge, f) for f in faces):
            continue
        if BRep_Tool.Degenerated_s(edge) or not BRep_Tool.SameParameter_s(edge):
            continue
        old = max(curve_on_surface_distance(edge, f) for f in faces)
        if old <= target:
            continue
        a, b = BRep_Tool.Range_s(edge)
        fit = _EdgeFit(edge, faces, scale).fit(0.5 * target, floor=0.6 * old)
        if fit is None:
            continue
        curve, pcurves, _ = fit
        new = _candidate_distance(curve, pcurves, faces, a, b, 1024)
        # tangent faces a gap apart: halfway is the best an edge can do
        if new <= target or (new < 0.6 * old and new <= 0.9e-7):
            tol = max(new, 1e-7)
            builder.UpdateEdge(edge, curve, tol)
            for f, c in zip(faces, pcurves):
                builder.UpdateEdge(edge, c, f, tol)
            builder.Range(edge, a, b)
            BRepLib.SameParameter_s(edge, tol)
            ShapeFix_ShapeTolerance().SetTolerance(edge, tol, TopAbs_EDGE)
            done += 1
    return done
