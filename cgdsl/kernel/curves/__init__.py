"""Corner-cutting curves and knot-interval B-spline curve subdivision.

Seed chapter 18, sections 18.1-18.2 (the corner-cutting iteration, limit points, error
bounds, G1 region: :mod:`.corner_cutting`) and 18.6.1 / 18.7.1 (uniform and non-uniform
B-spline curve subdivision by knot intervals: :mod:`.knot_curves`).

Pure numerics on numpy arrays; may import :mod:`cgdsl.errors` and :mod:`cgdsl.kernel.bspline`,
never eval, geometry, lark, trimesh or OCP.
"""
