"""STEP output through OCP (OpenCascade): faceted solids, polylines, deterministic files.

A closed triangle mesh becomes an OCCT solid with one planar face per triangle and edges
shared by construction (``BRepBuilderAPI_MakeShapeOnMesh``), so no sewing is needed and
BRepCheck_Analyzer accepts it; for small meshes coplanar triangles are merged into larger
planar faces (``ShapeUpgrade_UnifySameDomain``: a box becomes 6 faces, not 12).

Files are AP214, millimetres, without p-curves (a faceted solid does not need them and
they double the file), with a fixed header (time stamp, author, organisation, system)
and the part's own product name, so the same input gives the same bytes.

:func:`write_step_shape` is the one place that writes STEP files; the exact back end
(``cgdsl.geometry.step_exact``) can hand its shapes to it as well.
"""

from __future__ import annotations

import pathlib
import re
from typing import Any

import numpy as np

from cgdsl.errors import ExportError
from cgdsl.geometry.files import atomic_temp_path, atomic_write_bytes
from cgdsl.model import Solid

__all__ = [
    "MAX_FACETED_TRIANGLES",
    "mesh_to_occ_solid",
    "polylines_to_occ",
    "write_step_shape",
    "read_step",
    "shape_is_valid",
    "shape_volume",
    "solid_to_step",
    "solids_to_step",
]

# ~1 kB of STEP text and ~0.1 ms per triangle: 250 k triangles is a 250 MB file.
MAX_FACETED_TRIANGLES = 250_000
# UnifySameDomain is quadratic-ish in practice; only worth it on small meshes.
_UNIFY_LIMIT = 20_000
FIXED_TIME_STAMP = "2000-01-01T00:00:00"

_initialised = False


def init_occt() -> None:
    """Silence OCCT's console output and set the writer statics once per process.

    The statics exist only after the STEP controller is initialised; setting them before
    that silently does nothing.
    """
    global _initialised
    if _initialised:
        return
    from OCP.Interface import Interface_Static
    from OCP.Message import Message, Message_Gravity
    from OCP.STEPControl import STEPControl_Controller

    printers = Message.DefaultMessenger_s().Printers()
    for printer in printers:
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    STEPControl_Controller.Init_s()
    Interface_Static.SetCVal_s("write.step.schema", "AP214IS")
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    Interface_Static.SetIVal_s("write.surfacecurve.mode", 0)
    # No assembly structure for compounds: its sub-products carry per-process counters.
    Interface_Static.SetIVal_s("write.step.assembly", 0)
    _initialised = True


def mesh_to_occ_solid(vertices: np.ndarray, triangles: np.ndarray, unify: bool = True) -> Any:
    """An OCCT ``TopoDS_Solid`` bounded by the (closed, outward) triangles.

    Raises:
        ExportError: the mesh is too large for a faceted STEP, or OCCT cannot build it.
    """
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeShapeOnMesh
    from OCP.gp import gp_Pnt
    from OCP.Poly import Poly_Triangle, Poly_Triangulation
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS_Shell, TopoDS_Solid

    init_occt()
    n_tri = len(triangles)
    if n_tri > MAX_FACETED_TRIANGLES:
        raise ExportError(
            f"a faceted STEP of {n_tri:,} triangles would be ~{n_tri // 1000} MB; the limit is "
            f"{MAX_FACETED_TRIANGLES:,} (export STL/3MF for fine meshes, or lower fn)"
        )
    vertices, triangles = weld_coincident(vertices, triangles)
    n_tri = len(triangles)
    tri = Poly_Triangulation(len(vertices), n_tri, False)
    # OCP has no array interface for Poly_Triangulation: one call per node and triangle.
    for i, (x, y, z) in enumerate(np.asarray(vertices, dtype=float).tolist(), start=1):
        tri.SetNode(i, gp_Pnt(x, y, z))
    for i, (a, b, c) in enumerate((np.asarray(triangles, dtype=np.int64) + 1).tolist(), start=1):
        tri.SetTriangle(i, Poly_Triangle(a, b, c))
    maker = BRepBuilderAPI_MakeShapeOnMesh(tri)
    try:
        maker.Build()
        ok = maker.IsDone()
    except Exception:  # OCCT signals failures as Standard_Failure subclasses
        ok = False
    if not ok:
        raise ExportError("OCCT could not build planar faces from the mesh (degenerate triangles?)")
    builder = BRep_Builder()
    shell = TopoDS_Shell()
    builder.MakeShell(shell)
    explorer = TopExp_Explorer(maker.Shape(), TopAbs_FACE)
    while explorer.More():
        builder.Add(shell, explorer.Current())
        explorer.Next()
    shell.Closed(True)
    solid = TopoDS_Solid()
    builder.MakeSolid(solid)
    builder.Add(solid, shell)
    if unify and n_tri <= _UNIFY_LIMIT:
        from OCP.ShapeUpgrade import ShapeUpgrade_UnifySameDomain

        unifier = ShapeUpgrade_UnifySameDomain(solid, True, True, False)
        unifier.Build()
        merged = unifier.Shape()
        if shape_is_valid(merged):
            solid = merged
    return solid


def weld_coincident(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than 1e-9 of the mesh size and drop the triangles that collapse.

    Subdivision of rational cages (poles of a NURBS sphere) yields rings of coincident
    vertices; their zero-length edges make OCCT's face builder fail. Merging them keeps the
    mesh closed: each collapsed triangle's two remaining edges are glued together.

    Raises:
        ExportError: the welded mesh is not closed and consistently oriented.
    """
    from cgdsl.geometry.meshes import is_closed_oriented

    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    size = float(np.ptp(v, axis=0).max()) if len(v) else 0.0
    key = np.round(v / max(size * 1e-9, 1e-300)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    if len(first) == len(v):
        return v, t
    t = inverse.reshape(-1)[t]
    keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    t = t[keep]
    if not is_closed_oriented(t, len(first)):
        raise ExportError("the mesh has coincident vertices whose merging leaves it open")
    return v[first], t


def polylines_to_occ(polylines: list[tuple[np.ndarray, bool]]) -> Any:
    """A compound of OCCT wires, one per (points (N, 2|3), closed) polyline."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakePolygon
    from OCP.gp import gp_Pnt
    from OCP.TopoDS import TopoDS_Compound

    init_occt()
    builder = BRep_Builder()
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    for pts, closed in polylines:
        p = np.asarray(pts, dtype=float)
        if p.shape[1] == 2:
            p = np.column_stack([p, np.zeros(len(p))])
        poly = BRepBuilderAPI_MakePolygon()
        for x, y, z in p.tolist():
            poly.Add(gp_Pnt(x, y, z))
        if closed:
            poly.Close()
        if not poly.IsDone():
            raise ExportError("OCCT could not build a wire from a polyline (repeated points?)")
        builder.Add(compound, poly.Wire())
    return compound


def write_step_shape(shape: Any, path: pathlib.Path, name: str = "part") -> dict[str, Any]:
    """Write an OCCT shape as deterministic AP214 STEP (mm) to ``path`` atomically."""
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
    from OCP.TCollection import TCollection_HAsciiString

    init_occt()
    writer = STEPControl_Writer()
    if writer.Transfer(shape, STEPControl_AsIs) != IFSelect_RetDone:
        raise ExportError("OCCT could not translate the shape to STEP")
    header = APIHeaderSection_MakeHeader(writer.Model())
    fixed = TCollection_HAsciiString("cgdsl")
    header.SetName(TCollection_HAsciiString(name))
    header.SetTimeStamp(TCollection_HAsciiString(FIXED_TIME_STAMP))
    header.SetAuthorValue(1, fixed)
    header.SetOrganizationValue(1, fixed)
    header.SetOriginatingSystem(fixed)
    header.SetPreprocessorVersion(fixed)
    header.SetAuthorisation(fixed)
    path = pathlib.Path(path)
    with atomic_temp_path(path) as tmp:
        if writer.Write(str(tmp)) != IFSelect_RetDone:
            raise ExportError(f"OCCT failed to write {path}")
        text = tmp.read_bytes()
    # OCCT numbers products per process ('part 1', 'part 2', ...): use the plain name so
    # that the bytes do not depend on how many files were written before.
    safe = name.replace("'", "''").encode("utf-8", "replace")
    text = re.sub(
        rb"PRODUCT\('[^']*',\s*'[^']*'", b"PRODUCT('" + safe + b"','" + safe + b"'", text, count=1
    )
    atomic_write_bytes(path, text)
    return {"format": "step", "bytes": len(text)}


def read_step(path: pathlib.Path) -> Any:
    """Read a STEP file back into one OCCT shape (for checks and tests)."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader

    init_occt()
    reader = STEPControl_Reader()
    if reader.ReadFile(str(path)) != IFSelect_RetDone:
        raise ExportError(f"OCCT cannot read {path}")
    reader.TransferRoots()
    return reader.OneShape()


def shape_is_valid(shape: Any) -> bool:
    from OCP.BRepCheck import BRepCheck_Analyzer

    return bool(BRepCheck_Analyzer(shape).IsValid())


def shape_volume(shape: Any) -> float:
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return float(props.Mass())


def solid_to_step(solid: Solid, path: pathlib.Path) -> dict[str, Any]:
    """Faceted STEP of a closed Solid; report: faces written, validity, volumes."""
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer

    shape = mesh_to_occ_solid(solid.vertices, solid.triangles)
    if not shape_is_valid(shape):
        raise ExportError(f"OCCT reports the faceted solid '{solid.name}' as invalid")
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    faces = 0
    while explorer.More():
        faces += 1
        explorer.Next()
    report = write_step_shape(shape, path, solid.name)
    report.update(
        {
            "kind": "faceted",
            "faces": faces,
            "triangles": int(len(solid.triangles)),
            "volume": shape_volume(shape),
        }
    )
    return report


def solids_to_step(solids: list[Solid], path: pathlib.Path, name: str = "parts") -> dict[str, Any]:
    """Several closed Solids as one STEP file (a compound of faceted solids)."""
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    builder = BRep_Builder()
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    total = 0.0
    for k, solid in enumerate(solids):
        if not solid.closed or len(solid.triangles) == 0:
            raise ExportError(f"STEP needs closed solids; part {k} ('{solid.name}') is not")
        shape = mesh_to_occ_solid(solid.vertices, solid.triangles)
        if not shape_is_valid(shape):
            raise ExportError(f"OCCT reports the faceted solid {k} ('{solid.name}') as invalid")
        total += shape_volume(shape)
        builder.Add(compound, shape)
    report = write_step_shape(compound, path, name)
    report.update({"kind": "faceted", "solids": len(solids), "volume": total})
    return report
