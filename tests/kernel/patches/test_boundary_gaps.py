"""G1 gaps of fitted limit patches (cgdsl.kernel.patches.boundary_gaps and the fitters).

Independent facts: an analytic dihedral angle between two planar patches, and OCCT's own
surface normals (GeomLProp_SLProps) on the fitted faces turned into Geom_BSplineSurface,
the neighbour of each boundary point found by OCCT's point projection onto every other
face (fitted or exact): the angle between the two normals there is the G1 gap a CAD
system sees. The cages: the knob of models/knob_doo_sabin.cg (Doo-Sabin, eight
extraordinary points, 0.78-1.09 degrees before) and a pentagonal prism (Catmull-Clark,
valence 3 and 5 vertices).
"""

from __future__ import annotations

import numpy as np
import pytest

from cgdsl.kernel.patches.boundary_gaps import domain_sides, normal_gap
from cgdsl.kernel.patches.exact import BSplinePatch
from cgdsl.kernel.subdivision.topology import topology_from_faces


def _occ_surface(patch: BSplinePatch):
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_Array2OfPnt
    from OCP.TColStd import TColStd_Array1OfInteger, TColStd_Array1OfReal, TColStd_Array2OfReal

    nu, nv, _ = patch.poles.shape
    arr = TColgp_Array2OfPnt(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            arr.SetValue(i + 1, j + 1, gp_Pnt(*map(float, patch.poles[i, j])))

    def km(T):
        u, m = np.unique(T, return_counts=True)
        a, b = TColStd_Array1OfReal(1, len(u)), TColStd_Array1OfInteger(1, len(u))
        for i, (x, y) in enumerate(zip(u, m, strict=True)):
            a.SetValue(i + 1, float(x))
            b.SetValue(i + 1, int(y))
        return a, b

    ku, mu = km(patch.knots_u)
    kv, mv = km(patch.knots_v)
    if patch.weights is None:
        return Geom_BSplineSurface(arr, ku, kv, mu, mv, *patch.degree)
    w = TColStd_Array2OfReal(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            w.SetValue(i + 1, j + 1, float(patch.weights[i, j]))
    return Geom_BSplineSurface(arr, w, ku, kv, mu, mv, *patch.degree)


def _occ_normal(surface, u: float, v: float):
    from OCP.GeomLProp import GeomLProp_SLProps

    props = GeomLProp_SLProps(surface, u, v, 1, 1e-12)
    if not props.IsNormalDefined():
        return None
    n = props.Normal()
    return np.array([n.X(), n.Y(), n.Z()])


def occ_g1_gaps(fitted, exact, s: np.ndarray, on: float = 1e-7) -> np.ndarray:
    """Per boundary point of every fitted face (side parameters ``s``): the angle in
    degrees between OCCT's normal there and OCCT's normal of the other face that holds
    the point (projection distance below ``on``; the smallest angle if several do)."""
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf

    faces = [_occ_surface(p) for p in fitted] + [_occ_surface(p) for p in exact]
    patches = list(fitted) + list(exact)
    lo = [p.poles.reshape(-1, 3).min(axis=0) - 1e-6 for p in patches]
    hi = [p.poles.reshape(-1, 3).max(axis=0) + 1e-6 for p in patches]
    out = []
    for i in range(len(fitted)):
        S = faces[i]
        u0, u1, v0, v1 = S.Bounds()
        uv = ([(u0 + (u1 - u0) * x, v0) for x in s] + [(u1, v0 + (v1 - v0) * x) for x in s]
              + [(u0 + (u1 - u0) * x, v1) for x in s] + [(u0, v0 + (v1 - v0) * x) for x in s])
        for u, v in uv:
            pnt = S.Value(u, v)
            xyz = np.array([pnt.X(), pnt.Y(), pnt.Z()])
            na = _occ_normal(S, u, v)
            best = None
            for j, T in enumerate(faces):
                # convex hull of the poles: a face whose pole box misses the point cannot
                # hold it
                if j == i or (xyz < lo[j]).any() or (xyz > hi[j]).any():
                    continue
                proj = GeomAPI_ProjectPointOnSurf(pnt, T)
                if proj.NbPoints() and proj.LowerDistance() < on:
                    a, b = proj.LowerDistanceParameters()
                    nb = _occ_normal(T, a, b)
                    if na is None or nb is None:
                        continue
                    ang = float(np.degrees(np.arccos(np.clip(abs(na @ nb), 0.0, 1.0))))
                    best = ang if best is None else min(best, ang)
            if best is not None:
                out.append(best)
    return np.array(out)


def _side_samples() -> np.ndarray:
    """Even steps plus points close to the corners (where the gap peaks)."""
    near = 2.0 ** -np.arange(3, 11)
    return np.unique(np.r_[np.linspace(0.0, 1.0, 9), near, 1.0 - near])


def _planar_patch(corners: np.ndarray) -> BSplinePatch:
    """A clamped bicubic patch (2 spans) that is the bilinear map of four corners."""
    T = np.array([0, 0, 0, 0, 0.5, 1, 1, 1, 1.0])
    g = np.array([0.0, 1 / 6, 1 / 2, 5 / 6, 1.0])  # Greville abscissae: linear precision
    a, b, c, d = corners
    P = ((1 - g)[:, None, None] * (1 - g)[None, :, None] * a
         + g[:, None, None] * (1 - g)[None, :, None] * b
         + g[:, None, None] * g[None, :, None] * c
         + (1 - g)[:, None, None] * g[None, :, None] * d)
    return BSplinePatch(degree=(3, 3), knots_u=T, knots_v=T, poles=P, weights=None, exact=False)


@pytest.mark.parametrize("theta", [0.0, 0.3, 12.0, 45.0])
def test_two_planar_patches_meet_at_their_dihedral_angle(theta):
    """Two quads sharing the edge x = 0 (y from 0 to 1), the second turned by theta about
    it: the measured gap is theta (flat when theta = 0)."""
    t = topology_from_faces(faces=[[0, 1, 2, 3], [1, 4, 5, 2]])
    th = np.radians(theta)
    V = np.array([[-1, 0, 0], [0, 0, 0], [0, 1, 0], [-1, 1, 0],
                  [np.cos(th), 0, np.sin(th)], [np.cos(th), 1, np.sin(th)]], dtype=float)
    faces = np.array([[0, 1, 2, 3], [1, 4, 5, 2]])
    fitted = [_planar_patch(V[f]) for f in faces]
    sides = domain_sides(t, np.arange(2))
    assert normal_gap(fitted, sides, None) == pytest.approx(theta, abs=1e-9)
    # OCCT agrees on the shared edge
    s = _side_samples()
    assert occ_g1_gaps(fitted, [], s).max() == pytest.approx(theta, abs=1e-7)


def _knob_cage():
    """models/knob_doo_sabin.cg's cage: a 4 x 4 x 3 box cage bent onto a cylinder."""
    from cgdsl.eval.builtins.surfaces import box_cage_mesh

    m = box_cage_mesh((2.0, 2.0, 18.0), (4, 4, 3))
    V = np.asarray(m.vertices, dtype=float)
    r = np.abs(V[:, :2]).max(axis=1)
    a = np.arctan2(V[:, 1], V[:, 0])
    return m.topology, np.c_[16 * r * np.cos(a), 16 * r * np.sin(a), V[:, 2] + 9]


def test_knob_doo_sabin_fit_is_g1_within_half_a_degree_by_occt():
    from cgdsl.kernel.patches.doo_sabin import doo_sabin_limit_patches

    t, P = _knob_cage()
    tol = 1e-3 * float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))  # the STEP default
    lp = doo_sabin_limit_patches(t, P, tol=tol)
    assert len(lp.fitted) == 24 and lp.max_deviation <= tol
    g = occ_g1_gaps(lp.fitted, lp.exact, _side_samples())
    assert len(g) >= 24 * 4 * 9  # every boundary point found its neighbour
    print(f"knob_doo_sabin: G1 gap by OCCT {g.max():.4f} deg, fitter "
          f"{lp.max_normal_gap_deg:.4f} deg, {lp.segments} spans, deviation "
          f"{lp.max_deviation:.3g} at tol {tol:.3g}")
    assert g.max() <= 0.5
    # the fitter's own figure is a measurement of the same thing, not an underestimate
    assert lp.max_normal_gap_deg <= 0.5 and g.max() <= lp.max_normal_gap_deg + 1e-6


def test_pentagonal_prism_fit_is_g1_within_half_a_degree_by_occt():
    from cgdsl.kernel.patches.fitting import catmull_clark_limit_patches

    a = 2 * np.pi * np.arange(5) / 5
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    V = np.concatenate([np.c_[ring, np.zeros(5)], np.c_[ring, np.ones(5)]])
    F = [[4, 3, 2, 1, 0], [5, 6, 7, 8, 9]] + [
        [k, (k + 1) % 5, (k + 1) % 5 + 5, k + 5] for k in range(5)]
    lp = catmull_clark_limit_patches(topology_from_faces(faces=F), V, tol=1e-4)
    g = occ_g1_gaps(lp.fitted, lp.exact, _side_samples())
    assert len(g) >= 30 * 4 * 9
    print(f"pentagonal prism: G1 gap by OCCT {g.max():.4f} deg, fitter "
          f"{lp.max_normal_gap_deg:.4f} deg, {lp.segments} spans")
    assert g.max() <= 0.5
    assert lp.max_normal_gap_deg <= 0.5 and g.max() <= lp.max_normal_gap_deg + 1e-6


def test_sharp_creases_are_not_counted_as_g1_gaps():
    """A cube cage whose top face's four edges are infinitely sharp: the limit has a real
    90-degree edge there (measured by OCCT on the fitted faces across it), which is not a
    G1 defect of the fit; the gap reported (and refined for) is that of the smooth edges."""
    from cgdsl.kernel.patches.fitting import catmull_clark_limit_patches

    V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 10
    F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    top = F[1]
    ce = np.array([[top[i], top[(i + 1) % 4]] for i in range(4)])
    lp = catmull_clark_limit_patches(topology_from_faces(faces=F), V, crease_edges=ce,
                                     crease_sharpness=np.full(4, np.inf), max_angle_deg=5.0)
    assert len(lp.fitted) == 6 and lp.max_normal_gap_deg <= 5.0
    g = occ_g1_gaps(lp.fitted, lp.exact, np.array([0.5]))  # the midpoint of each side
    assert len(g) == 24
    # the crease: the top patch's four sides and its four neighbours' top sides meet at
    # a right angle
    crease = g > 45
    assert crease.sum() == 8 and np.abs(g[crease] - 90).max() < 0.5
    # the smooth sides: within the reported gap
    assert g[~crease].max() <= lp.max_normal_gap_deg + 1e-6
