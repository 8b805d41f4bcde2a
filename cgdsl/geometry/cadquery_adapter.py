"""Hand a built part to CadQuery: ``to_cadquery(solid) -> cq.Workplane``.

CadQuery is an optional extra (``pip install cgdsl[cadquery]``) and is imported only when
this function is called. The part goes over as an OCCT solid: the exact B-rep from
``cgdsl.geometry.step_exact`` when the part has exact faces (surfaces in its tree, or
``exact=True``) and that back end can build it, else the faceted solid of its triangles
(coplanar triangles merged), which CadQuery can combine with its own solids, measure
and export.
"""

from __future__ import annotations

from typing import Any

from cgdsl.errors import ExportError, GeometryError
from cgdsl.model import Solid

__all__ = ["to_cadquery", "to_occ_shape"]


def to_occ_shape(solid: Solid, exact: bool | None = None) -> Any:
    """The OCCT ``TopoDS_Shape`` of a closed Solid.

    Args:
        exact: True to require the exact back end, False for the faceted solid, None to
            use the exact one when the tree holds surfaces.
    """
    if not isinstance(solid, Solid):
        raise GeometryError(f"to_cadquery expects a Solid, got {type(solid).__name__}")
    if not solid.closed:
        raise GeometryError(f"solid '{solid.name}' is an open mesh; CadQuery needs a closed solid")
    use_exact = exact
    if use_exact is None:
        try:
            from cgdsl.geometry import step_exact

            use_exact = step_exact.tree_has_exact_parts(solid)
        except ImportError:
            use_exact = False
    if use_exact:
        try:
            from cgdsl.geometry.step_exact import solid_to_brep
        except ImportError:
            raise ExportError("the exact back end (cgdsl.geometry.step_exact) is missing") from None
        return solid_to_brep(solid).shape
    from cgdsl.geometry.step_faceted import mesh_to_occ_solid

    return mesh_to_occ_solid(solid.vertices, solid.triangles)


def to_cadquery(solid: Solid, exact: bool | None = None) -> Any:
    """A ``cadquery.Workplane`` holding ``solid`` as one ``cq.Solid``.

    Raises:
        MissingExtra: (an ExportError and an ImportError) CadQuery is not installed; the
            message names the extra: ``pip install "cgdsl[cadquery]"``.
        GeometryError: the solid is open.
    """
    from cgdsl.geometry.optional_deps import require_extra

    require_extra("cadquery")
    import cadquery as cq
    shape = cq.Shape.cast(to_occ_shape(solid, exact))
    return cq.Workplane("XY").newObject([shape])
