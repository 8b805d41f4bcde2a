"""Exact B-spline patches of subdivision limit surfaces: extraction, packing, fitting.

Regular Catmull-Clark faces are bicubic B-spline patches and regular Doo-Sabin vertices
biquadratic ones (seed 18.6); they are found and packed into large faces in
:mod:`.exact` (:mod:`.knots` holds the knot-vector tools). Irregular regions are fitted
to refinement samples within a tolerance: Catmull-Clark and Doo-Sabin in :mod:`.fitting`
and :mod:`.doo_sabin` (samples relabelled near high-valence vertices by
:mod:`.corner_maps`), non-uniform Catmull-Clark in :mod:`.nonuniform`; :mod:`.projection`
puts mesh vertices on the patches (meshes on the limit). The exact STEP
writer (cgdsl.geometry.step_exact) turns these patches into faces.

Pure numerics; may import :mod:`cgdsl.errors` and :mod:`cgdsl.kernel.subdivision`.
"""
