"""Volumes of exact OCCT solids (cgdsl.geometry.step_volume) against closed forms.

Every expected value is a textbook formula (sphere, torus, box minus a cylinder, a
sphere with a cylindrical hole); the shapes are OCCT's own primitives and booleans or
the exact rational NURBS cages, so the faces take every path of the quadrature:
whole-rectangle B-spline faces (tensor Gauss rules), trimmed planes (Green's theorem),
trimmed B-spline faces (triangulation with boundary slivers) and surfaces evaluated
through OCCT (a toroidal surface).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("OCP")

from cgdsl.geometry.step_exact import build_exact  # noqa: E402
from cgdsl.geometry.step_volume import exact_volume, quadrature_volume  # noqa: E402
from cgdsl.kernel.subdivision.nonuniform_shapes import (  # noqa: E402
    nurbs_sphere_cage,
    nurbs_torus_cage,
)
from cgdsl.model import ControlMesh, Surface  # noqa: E402


def nu_surface(c) -> Surface:
    cage = ControlMesh(vertices=c.points, topology=c.topology, weights=c.weights,
                       knot_intervals={"edge": c.intervals})
    return Surface(cage=cage, scheme="nu-catmull-clark", levels=0, options={}, mesh=cage)


def _cut(a, b):
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut

    op = BRepAlgoAPI_Cut(a, b)
    assert op.IsDone()
    return op.Shape()


def _nurbs(shape):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    return BRepBuilderAPI_NurbsConvert(shape, True).Shape()


def test_exact_rational_sphere_and_torus_to_rounding():
    R = 20.0
    sphere, _ = build_exact(nu_surface(nurbs_sphere_cage(R)))
    true = 4 / 3 * np.pi * R**3
    assert abs(quadrature_volume(sphere) - true) < 1e-12 * true
    assert abs(exact_volume(sphere) - true) < 1e-9 * true
    R, r = 30.0, 10.0
    torus, _ = build_exact(nu_surface(nurbs_torus_cage(R, r)))
    true = 2 * np.pi**2 * R * r * r
    assert abs(quadrature_volume(torus) - true) < 1e-12 * true
    assert abs(exact_volume(torus) - true) < 1e-9 * true


def test_box_minus_cylinder_needs_no_triangulation():
    """Trimmed planes (Green's theorem) and cylinder halves (tensor rules): the value is
    the closed form to rounding and does not depend on the tessellation deflection."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    box = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 30.0, 20.0, 4.0).Shape()
    hole = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(12, 9, -1), gp_Dir(0, 0, 1)), 4.0, 6.0)
    shape = _cut(box, hole.Shape())
    true = 30 * 20 * 4 - np.pi * 4 * 4 * 4
    coarse, fine = quadrature_volume(shape, 1e-2), quadrature_volume(shape, 1e-4)
    assert abs(coarse - true) < 1e-12 * true
    assert coarse == fine
    assert abs(exact_volume(shape) - true) < 1e-9 * true


@pytest.mark.parametrize("nurbs", [False, True])
def test_sphere_with_a_hole(nurbs):
    """A sphere minus a cylinder through its centre keeps (4 pi / 3) (R^2 - a^2)^(3/2)
    whatever R is; as NURBS (rational B-spline faces trimmed by the boolean) the faces
    go through the triangulation rule with its boundary slivers."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    R, a = 10.0, 6.0
    ball = BRepPrimAPI_MakeSphere(R).Shape()
    rod = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, -20), gp_Dir(0, 0, 1)), a, 40.0).Shape()
    if nurbs:
        ball, rod = _nurbs(ball), _nurbs(rod)
    shape = _cut(ball, rod)
    true = 4 * np.pi / 3 * (R * R - a * a) ** 1.5
    if not nurbs:
        assert abs(quadrature_volume(shape, 1e-3) - true) < 1e-7 * true
        assert abs(exact_volume(shape) - true) < 1e-7 * true
        return
    # The boolean of the NURBS operands approximates its intersection curves: the faces
    # meet only within the edge tolerance, so the volume is defined to about tolerance x
    # area. (Measured: 1.2e-5 of the volume off; the triangle rule is also only first
    # order where triangles straddle the C0 knot lines of NurbsConvert's periodic
    # surfaces, which have no numpy form: they go through OCCT's D1.)
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    from cgdsl.geometry.step_cad import max_tolerances

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props)
    bound = 2 * max(max_tolerances(shape)) * props.Mass()
    assert abs(exact_volume(shape) - true) < bound


def test_surfaces_without_a_numpy_form_go_through_occt():
    """OCCT's toroidal surface: evaluated point by point with D1 on a triangulation."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeTorus

    R, r = 25.0, 7.0
    shape = BRepPrimAPI_MakeTorus(R, r).Shape()
    true = 2 * np.pi**2 * R * r * r
    assert abs(quadrature_volume(shape, 1e-3) - true) < 1e-7 * true
    assert abs(exact_volume(shape) - true) < 1e-9 * true


def test_translated_solid_keeps_its_volume():
    """Face locations are applied (the integrand is taken about the box centre)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Trsf, gp_Vec

    R = 5.0
    sphere, _ = build_exact(nu_surface(nurbs_sphere_cage(R)))
    trsf = gp_Trsf()
    trsf.SetTranslation(gp_Vec(1e3, -2e3, 3e3))
    moved = BRepBuilderAPI_Transform(sphere, trsf, False).Shape()
    true = 4 / 3 * np.pi * R**3
    assert abs(quadrature_volume(moved) - true) < 1e-11 * true


def test_truncated_cone_by_its_exact_rules():
    """A frustum: conical side (tensor rules converging on its trigonometric u) and
    two discs (trimmed planes); pi h (R^2 + R r + r^2) / 3."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCone
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    R, r, h = 5.0, 2.0, 7.0
    shape = BRepPrimAPI_MakeCone(gp_Ax2(gp_Pnt(3, -1, 2), gp_Dir(1, 1, 1)), R, r, h).Shape()
    true = np.pi * h * (R * R + R * r + r * r) / 3
    coarse, fine = quadrature_volume(shape, 1e-2), quadrature_volume(shape, 1e-4)
    assert abs(coarse - true) < 1e-12 * true
    assert coarse == fine  # no triangulation involved
    assert abs(exact_volume(shape) - true) < 1e-12 * true
