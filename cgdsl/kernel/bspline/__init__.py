"""B-spline and Bezier curves and surfaces, and their flatness and subdivision depths.

Seed chapter 11, sections 11.1-11.2 (knot insertion, Bezier pieces, evaluation:
:mod:`.splines`) and 11.3-11.5, 11.9 (heights, flatness tests, a-priori depths, rational
bounds: :mod:`.flatness`). These are the objects every intersection works on.

Pure numerics on numpy arrays; may import :mod:`cgdsl.errors`, nothing else of cgdsl.
"""
