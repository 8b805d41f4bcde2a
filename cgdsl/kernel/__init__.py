"""cgdsl.kernel: pure numerics on numpy arrays, in five packages that follow the seeds.

- :mod:`cgdsl.kernel.curves`: corner-cutting curves and knot-interval curve subdivision
  (seed 18.1-18.2, 18.6.1, 18.7.1).
- :mod:`cgdsl.kernel.bspline`: B-spline and Bezier curves and surfaces, flatness and
  subdivision depths (seed 11.1-11.5, 11.9).
- :mod:`cgdsl.kernel.intersection`: curve/curve, surface/surface (subdivision, difference
  matrices, marching with loop detection) and surface/plane intersection (seed 11.6-11.12).
- :mod:`cgdsl.kernel.subdivision`: mesh topology, refinement machinery, every subdivision
  scheme and its limits (seed 18.3-18.7).
- :mod:`cgdsl.kernel.patches`: exact and fitted B-spline patches of limit surfaces.

docs/internals.md has the map, one line per module. The kernel must not import lark,
trimesh, manifold3d, OCP, build123d, nor any other layer of cgdsl (eval, geometry, grammar),
and does no file I/O. It may import :mod:`cgdsl.errors`. The public names are re-exported
here.
"""

from cgdsl.kernel.bspline.splines import BSplineCurve, BSplineSurface, bezier_curve, bezier_surface
from cgdsl.kernel.curves.corner_cutting import CutResult, chaikin, corner_cut, corner_cut_result
from cgdsl.kernel.curves.corner_cutting import limit_points as curve_limit_points
from cgdsl.kernel.curves.knot_curves import KnotCurve, knot_curve, subdivide_knot_curve
from cgdsl.kernel.curves.knot_curves import to_bspline as knot_curve_to_bspline
from cgdsl.kernel.intersection.curve_curve import (
    CurveIntersection,
    IntersectionCurve,
    SurfaceIntersection,
    intersect_curves,
)
from cgdsl.kernel.intersection.surface_plane import intersect_surface_plane
from cgdsl.kernel.intersection.surfaces import intersect_surfaces
from cgdsl.kernel.patches.doo_sabin import doo_sabin_patches
from cgdsl.kernel.patches.exact import BSplinePatch, PatchLayout, catmull_clark_patches
from cgdsl.kernel.patches.fitting import LimitPatches, catmull_clark_limit_patches
from cgdsl.kernel.subdivision.affine_frame import affine_frame, face_limit_points
from cgdsl.kernel.subdivision.catmull_clark import catmull_clark_step
from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_limit_points, doo_sabin_step
from cgdsl.kernel.subdivision.dual_split import dual_split
from cgdsl.kernel.subdivision.limit import limit_frames, limit_positions
from cgdsl.kernel.subdivision.limit_bounds import vertex_limit_bound
from cgdsl.kernel.subdivision.nets import RectNet, cut_net, make_net, planar_quad_net
from cgdsl.kernel.subdivision.nets_theory import net_limit_normals, net_limit_points
from cgdsl.kernel.subdivision.nonuniform import (
    NUStep,
    nu_catmull_clark_step,
    nu_refine,
    nu_subdivide,
    rational_subdivide,
)
from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage, nurbs_torus_cage
from cgdsl.kernel.subdivision.nu_doo_sabin import nu_doo_sabin_step
from cgdsl.kernel.subdivision.quad_split import quad_split
from cgdsl.kernel.subdivision.refine import Tags, refine_levels, stencil_table, subdivide_points

__all__ = [
    "RectNet",
    "make_net",
    "cut_net",
    "net_limit_points",
    "net_limit_normals",
    "planar_quad_net",
    "affine_frame",
    "face_limit_points",
    "CutResult",
    "chaikin",
    "corner_cut",
    "corner_cut_result",
    "curve_limit_points",
    "KnotCurve",
    "knot_curve",
    "subdivide_knot_curve",
    "knot_curve_to_bspline",
    "BSplineCurve",
    "BSplineSurface",
    "bezier_curve",
    "bezier_surface",
    "CurveIntersection",
    "IntersectionCurve",
    "SurfaceIntersection",
    "intersect_curves",
    "intersect_surfaces",
    "intersect_surface_plane",
    "Tags",
    "quad_split",
    "dual_split",
    "refine_levels",
    "stencil_table",
    "subdivide_points",
    "catmull_clark_step",
    "doo_sabin_step",
    "doo_sabin_limit_points",
    "vertex_limit_bound",
    "limit_frames",
    "limit_positions",
    "NUStep",
    "nu_catmull_clark_step",
    "nu_doo_sabin_step",
    "nu_refine",
    "nu_subdivide",
    "rational_subdivide",
    "nurbs_torus_cage",
    "nurbs_sphere_cage",
    "BSplinePatch",
    "LimitPatches",
    "PatchLayout",
    "catmull_clark_patches",
    "catmull_clark_limit_patches",
    "doo_sabin_patches",
]
