"""cgdsl.geometry: thin adapters between kernel arrays and the outside world.

trimesh, manifold3d and build123d/OCP live here: primitives' tessellation,
booleans, mesh import, and the exporters (STL, 3MF, OBJ, GLB, STEP, SVG, DXF).
Adapters never modify their inputs. Must not import cgdsl.grammar or cgdsl.eval.
"""
