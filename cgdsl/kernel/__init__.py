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
here, each imported on first use.
"""

import importlib
from typing import Any

#: Public name -> (module, name there): imported on first use (PEP 562), so that
#: ``import cgdsl.kernel.subdivision`` does not load scipy.interpolate/optimize (patches)
#: or every other package: measured 85 -> 63 MB peak RSS for a fresh process.
_LAZY: dict[str, tuple[str, str]] = {
    "BSplineCurve": ("cgdsl.kernel.bspline.splines", "BSplineCurve"),
    "BSplineSurface": ("cgdsl.kernel.bspline.splines", "BSplineSurface"),
    "bezier_curve": ("cgdsl.kernel.bspline.splines", "bezier_curve"),
    "bezier_surface": ("cgdsl.kernel.bspline.splines", "bezier_surface"),
    "CutResult": ("cgdsl.kernel.curves.corner_cutting", "CutResult"),
    "chaikin": ("cgdsl.kernel.curves.corner_cutting", "chaikin"),
    "corner_cut": ("cgdsl.kernel.curves.corner_cutting", "corner_cut"),
    "corner_cut_result": ("cgdsl.kernel.curves.corner_cutting", "corner_cut_result"),
    "curve_limit_points": ("cgdsl.kernel.curves.corner_cutting", "limit_points"),
    "KnotCurve": ("cgdsl.kernel.curves.knot_curves", "KnotCurve"),
    "knot_curve": ("cgdsl.kernel.curves.knot_curves", "knot_curve"),
    "subdivide_knot_curve": ("cgdsl.kernel.curves.knot_curves", "subdivide_knot_curve"),
    "knot_curve_to_bspline": ("cgdsl.kernel.curves.knot_curves", "to_bspline"),
    "CurveIntersection": ("cgdsl.kernel.intersection.curve_curve", "CurveIntersection"),
    "IntersectionCurve": ("cgdsl.kernel.intersection.curve_curve", "IntersectionCurve"),
    "SurfaceIntersection": ("cgdsl.kernel.intersection.curve_curve", "SurfaceIntersection"),
    "intersect_curves": ("cgdsl.kernel.intersection.curve_curve", "intersect_curves"),
    "intersect_surface_plane": (
        "cgdsl.kernel.intersection.surface_plane",
        "intersect_surface_plane",
    ),
    "intersect_surfaces": ("cgdsl.kernel.intersection.surfaces", "intersect_surfaces"),
    "doo_sabin_patches": ("cgdsl.kernel.patches.doo_sabin", "doo_sabin_patches"),
    "BSplinePatch": ("cgdsl.kernel.patches.exact", "BSplinePatch"),
    "PatchLayout": ("cgdsl.kernel.patches.exact", "PatchLayout"),
    "catmull_clark_patches": ("cgdsl.kernel.patches.exact", "catmull_clark_patches"),
    "LimitPatches": ("cgdsl.kernel.patches.fitting", "LimitPatches"),
    "catmull_clark_limit_patches": ("cgdsl.kernel.patches.fitting", "catmull_clark_limit_patches"),
    "affine_frame": ("cgdsl.kernel.subdivision.affine_frame", "affine_frame"),
    "face_limit_points": ("cgdsl.kernel.subdivision.affine_frame", "face_limit_points"),
    "catmull_clark_step": ("cgdsl.kernel.subdivision.catmull_clark", "catmull_clark_step"),
    "doo_sabin_limit_points": ("cgdsl.kernel.subdivision.doo_sabin", "doo_sabin_limit_points"),
    "doo_sabin_step": ("cgdsl.kernel.subdivision.doo_sabin", "doo_sabin_step"),
    "dual_split": ("cgdsl.kernel.subdivision.dual_split", "dual_split"),
    "limit_frames": ("cgdsl.kernel.subdivision.limit", "limit_frames"),
    "limit_positions": ("cgdsl.kernel.subdivision.limit", "limit_positions"),
    "vertex_limit_bound": ("cgdsl.kernel.subdivision.limit_bounds", "vertex_limit_bound"),
    "RectNet": ("cgdsl.kernel.subdivision.nets", "RectNet"),
    "cut_net": ("cgdsl.kernel.subdivision.nets", "cut_net"),
    "make_net": ("cgdsl.kernel.subdivision.nets", "make_net"),
    "planar_quad_net": ("cgdsl.kernel.subdivision.nets", "planar_quad_net"),
    "net_limit_normals": ("cgdsl.kernel.subdivision.nets_theory", "net_limit_normals"),
    "net_limit_points": ("cgdsl.kernel.subdivision.nets_theory", "net_limit_points"),
    "NUStep": ("cgdsl.kernel.subdivision.nonuniform", "NUStep"),
    "nu_catmull_clark_step": ("cgdsl.kernel.subdivision.nonuniform", "nu_catmull_clark_step"),
    "nu_refine": ("cgdsl.kernel.subdivision.nonuniform", "nu_refine"),
    "nu_subdivide": ("cgdsl.kernel.subdivision.nonuniform", "nu_subdivide"),
    "rational_subdivide": ("cgdsl.kernel.subdivision.nonuniform", "rational_subdivide"),
    "nurbs_sphere_cage": ("cgdsl.kernel.subdivision.nonuniform_shapes", "nurbs_sphere_cage"),
    "nurbs_torus_cage": ("cgdsl.kernel.subdivision.nonuniform_shapes", "nurbs_torus_cage"),
    "nu_doo_sabin_step": ("cgdsl.kernel.subdivision.nu_doo_sabin", "nu_doo_sabin_step"),
    "quad_split": ("cgdsl.kernel.subdivision.quad_split", "quad_split"),
    "Tags": ("cgdsl.kernel.subdivision.refine", "Tags"),
    "refine_levels": ("cgdsl.kernel.subdivision.refine", "refine_levels"),
    "stencil_table": ("cgdsl.kernel.subdivision.refine", "stencil_table"),
    "subdivide_points": ("cgdsl.kernel.subdivision.refine", "subdivide_points"),
}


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


def __getattr__(name: str) -> Any:
    """A re-exported public name, imported from its module on first use."""
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'cgdsl.kernel' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
