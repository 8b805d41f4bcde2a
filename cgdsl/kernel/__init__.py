"""cgdsl.kernel: pure numerics on numpy arrays.

Corner cutting, B-splines and Bezier pieces, mesh topology, subdivision schemes,
limit evaluation, intersection. Must not import lark, trimesh, manifold3d, OCP or
build123d, nor do any file I/O. It may import :mod:`cgdsl.errors`.
Public names are re-exported here as the modules land.
"""

__all__: list[str] = []
