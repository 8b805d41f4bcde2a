"""cgdsl.geometry: thin adapters between kernel arrays and the outside world.

trimesh, manifold3d and build123d/OCP live here: primitives' tessellation,
booleans, mesh import, and the exporters (STL, 3MF, OBJ, GLB, STEP, SVG, DXF).
Adapters never modify their inputs. Must not import cgdsl.grammar or cgdsl.eval.

Modules: ``primitives`` (box, sphere, cylinder, cone, torus), ``transforms``,
``booleans`` (manifold3d), ``extrude`` (linear/rotate extrude), ``meshes`` (triangle
helpers, ``to_solid``), ``mesh_io`` (OBJ/OFF/STL cages), ``export`` (``write_export``,
every format), ``step_faceted`` (OCP solids and the deterministic STEP writer),
``step_exact`` (exact B-spline STEP), ``queries`` (section queries), ``cadquery_adapter``
(``to_cadquery``), ``files``
(atomic writes). See docs/geometry.md.
"""
