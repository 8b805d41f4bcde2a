"""cgdsl.kernel: pure numerics on numpy arrays.

Corner cutting, B-splines and Bezier pieces, mesh topology, subdivision schemes,
limit evaluation, intersection. Must not import lark, trimesh, manifold3d, OCP or
build123d, nor do any file I/O. It may import :mod:`cgdsl.errors`.
Public names are re-exported here as the modules land.
"""

__all__: list[str] = []

# Rectangular nets (18.3, 18.4) and affine-frame cutting (18.5).
from cgdsl.kernel.subdivision.affine_frame import affine_frame, face_limit_points  # noqa: E402
from cgdsl.kernel.subdivision.nets import (  # noqa: E402
    RectNet,
    cut_net,
    make_net,
    net_limit_normals,
    net_limit_points,
    planar_quad_net,
)

__all__ += [
    "RectNet",
    "make_net",
    "cut_net",
    "net_limit_points",
    "net_limit_normals",
    "planar_quad_net",
    "affine_frame",
    "face_limit_points",
]

# Corner-cutting curves (18.1, 18.2) and knot-interval B-spline curve subdivision
# (18.6.1, 18.7.1).
from cgdsl.kernel.curves.corner_cutting import (  # noqa: E402
    CutResult,
    chaikin,
    corner_cut,
    corner_cut_result,
)
from cgdsl.kernel.curves.corner_cutting import limit_points as curve_limit_points  # noqa: E402
from cgdsl.kernel.curves.knot_curves import (  # noqa: E402
    KnotCurve,
    knot_curve,
    subdivide_knot_curve,
)
from cgdsl.kernel.curves.knot_curves import to_bspline as knot_curve_to_bspline  # noqa: E402

__all__ += [
    "CutResult",
    "chaikin",
    "corner_cut",
    "corner_cut_result",
    "curve_limit_points",
    "KnotCurve",
    "knot_curve",
    "subdivide_knot_curve",
    "knot_curve_to_bspline",
]

# B-spline / Bezier curves and surfaces (11.1, 11.2), flatness (11.3-11.5, 11.9) and
# intersection (11.6-11.8, 11.10-11.12).
from cgdsl.kernel.bspline.splines import (  # noqa: E402
    BSplineCurve,
    BSplineSurface,
    bezier_curve,
    bezier_surface,
)
from cgdsl.kernel.intersection.curve_curve import (  # noqa: E402
    CurveIntersection,
    IntersectionCurve,
    SurfaceIntersection,
    intersect_curves,
)
from cgdsl.kernel.intersection.surface_plane import intersect_surface_plane
from cgdsl.kernel.intersection.surfaces import intersect_surfaces

__all__ += [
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
]

# Subdivision machinery, Catmull-Clark, Doo-Sabin and their limits (18.6). The function
# refine() is not re-exported here: the name would shadow the module cgdsl.kernel.subdivision.refine.
from cgdsl.kernel.subdivision.catmull_clark import catmull_clark_step  # noqa: E402
from cgdsl.kernel.subdivision.doo_sabin import doo_sabin_limit_points, doo_sabin_step  # noqa: E402
from cgdsl.kernel.subdivision.dual_split import dual_split
from cgdsl.kernel.subdivision.limit import limit_frames, limit_positions  # noqa: E402
from cgdsl.kernel.subdivision.limit_bounds import vertex_limit_bound  # noqa: E402
from cgdsl.kernel.subdivision.quad_split import quad_split
from cgdsl.kernel.subdivision.refine import Tags, refine_levels, stencil_table, subdivide_points

__all__ += [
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
]

# Non-uniform Catmull-Clark / Doo-Sabin with knot intervals, rational meshes (18.7).
from cgdsl.kernel.subdivision.nonuniform import (  # noqa: E402
    NUStep,
    nu_catmull_clark_step,
    nu_doo_sabin_step,
    nu_refine,
    nu_subdivide,
    rational_subdivide,
)
from cgdsl.kernel.subdivision.nonuniform_shapes import nurbs_sphere_cage, nurbs_torus_cage  # noqa: E402

__all__ += [
    "NUStep",
    "nu_catmull_clark_step",
    "nu_doo_sabin_step",
    "nu_refine",
    "nu_subdivide",
    "rational_subdivide",
    "nurbs_torus_cage",
    "nurbs_sphere_cage",
]

# Exact B-spline patches of limit surfaces (issue 7: exact STEP).
from cgdsl.kernel.patches.exact import (  # noqa: E402
    BSplinePatch,
    LimitPatches,
    PatchLayout,
    catmull_clark_limit_patches,
    catmull_clark_patches,
    doo_sabin_patches,
)

__all__ += [
    "BSplinePatch",
    "LimitPatches",
    "PatchLayout",
    "catmull_clark_patches",
    "catmull_clark_limit_patches",
    "doo_sabin_patches",
]
