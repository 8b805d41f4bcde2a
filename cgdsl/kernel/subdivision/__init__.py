"""Mesh topology, refinement machinery and the subdivision schemes with their limits.

Seed chapter 18: rectangular-net cutting (18.3-18.4, :mod:`.nets`), affine-frame cutting
(18.5, :mod:`.affine_frame`), Catmull-Clark and Doo-Sabin (18.6, :mod:`.catmull_clark`,
:mod:`.doo_sabin`) with exact limit points (:mod:`.limit`) and proven distance bounds
(:mod:`.limit_bounds`), and the non-uniform knot-interval schemes with rational meshes
(18.7, :mod:`.nonuniform`, :mod:`.nonuniform_shapes`).

Topology is integer arrays (:mod:`.topology`); the splits (:mod:`.quad_split`,
:mod:`.dual_split`) and :func:`.refine.refine` return a fine topology and a sparse matrix.
The machinery never imports a scheme: each scheme module registers its weight rule with
:func:`.refine.register_rule` when imported, and this package imports them all, so that
any import of the package makes every scheme available.

Pure numerics; may import :mod:`cgdsl.errors`, nothing from eval, geometry, lark or OCP.
"""

from cgdsl.kernel.subdivision import catmull_clark, doo_sabin  # noqa: F401  (register rules)
