"""Intersection of B-spline curves and surfaces.

Seed chapter 11: curve/curve by subdivision (11.6, :mod:`.curve_curve`, which also holds
the result types of every intersection), surface/surface by subdivision (11.7) and
surface/plane sections (11.8) (:mod:`.surface_surface`, with the shared patch stacks and
leaf segments in :mod:`.patch_pairs`), the difference-matrix tracer (11.10,
:mod:`.difference`) and the moving-affine-frame marcher with loop detection (11.11-11.12,
:mod:`.marching`). :func:`.surfaces.intersect_surfaces` chooses among the three methods.

Pure numerics; may import :mod:`cgdsl.errors` and :mod:`cgdsl.kernel.bspline`.
"""
