"""STEP files through OCCT's XDE writer (STEPCAFControl): named products, colours, assemblies.

Every STEP file cgdsl writes goes through :func:`write_step_document`: one part (one
product, named, optionally coloured) or an assembly (a root product with one component
product per part, each with its own name and colour). The output is deterministic: a
fixed header (time stamp, author, organisation, system ``cgdsl``), and the two things OCCT
numbers per process or orders by memory address are canonicalised after writing: the
ids of NEXT_ASSEMBLY_USAGE_OCCURRENCE (a process-wide counter) and the order of the
presentation (colour) blocks, which OCCT emits in the order of a map keyed by shape
pointers; they are sorted by the representation item they style and renumbered.

Colours are sRGB (r, g, b, a) in 0..1 (:mod:`cgdsl.geometry.colors`); alpha < 1 is written
as SURFACE_STYLE_TRANSPARENT (transparency 1 - alpha).

Must not import cgdsl.grammar or cgdsl.eval.
"""

from __future__ import annotations

import pathlib
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from cgdsl.errors import ExportError
from cgdsl.geometry.files import atomic_temp_path, atomic_write_bytes
from cgdsl.geometry.step_wireframe import edge_based_wireframe

__all__ = [
    "StepPart", "write_step_document", "unique_names", "init_occt", "FIXED_TIME_STAMP",
]

FIXED_TIME_STAMP = "2000-01-01T00:00:00"


@dataclass(frozen=True)
class StepPart:
    """One product of a STEP file: an OCCT shape, its name and optional RGBA colour."""

    shape: Any
    name: str
    color: tuple[float, float, float, float] | None = None


def unique_names(names: Sequence[str]) -> list[str]:
    """Repeated names made distinct the way slicers show them: "part", "part 2", ..."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n} {seen[n]}")
    return out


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

    for printer in Message.DefaultMessenger_s().Printers():
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    STEPControl_Controller.Init_s()
    Interface_Static.SetCVal_s("write.step.schema", "AP214IS")
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    Interface_Static.SetIVal_s("write.surfacecurve.mode", 0)
    # Compounds are written as one product; assemblies are made explicitly (XDE).
    Interface_Static.SetIVal_s("write.step.assembly", 0)
    _initialised = True


def _set_statics(pcurves: bool) -> None:
    from OCP.Interface import Interface_Static

    init_occt()
    # p-curves (each edge's curve in its faces' parameter planes) are what CAD checks
    # (FreeCAD's check, BOPAlgo_ArgumentAnalyzer) look for on B-spline faces; a faceted
    # solid does not need them and they double its file.
    Interface_Static.SetIVal_s("write.surfacecurve.mode", 1 if pcurves else 0)


def _label_color(color_tool: Any, label: Any, rgba: tuple[float, ...]) -> None:
    from OCP.Quantity import Quantity_Color, Quantity_ColorRGBA, Quantity_TOC_sRGB
    from OCP.XCAFDoc import XCAFDoc_ColorType

    r, g, b, a = (float(x) for x in rgba)
    c = Quantity_ColorRGBA(Quantity_Color(r, g, b, Quantity_TOC_sRGB), a)
    color_tool.SetColor(label, c, XCAFDoc_ColorType.XCAFDoc_ColorSurf)


def _document(parts: Sequence[StepPart], assembly: str | None) -> Any:
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    colors = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    root = None
    if assembly is not None:
        root = shapes.NewShape()
        TDataStd_Name.Set_s(root, TCollection_ExtendedString(assembly))
    for part in parts:
        label = shapes.AddShape(part.shape, False)
        TDataStd_Name.Set_s(label, TCollection_ExtendedString(part.name))
        if part.color is not None:
            _label_color(colors, label, part.color)
        if root is not None:
            # The instance (NEXT_ASSEMBLY_USAGE_OCCURRENCE) carries the part's name too,
            # not OCCT's label path "=>[0:1:1:2]".
            component = shapes.AddComponent(root, label, TopLoc_Location())
            TDataStd_Name.Set_s(component, TCollection_ExtendedString(part.name))
    if root is not None:
        shapes.UpdateAssemblies()
    return doc


_ENTITY = re.compile(rb"^#(\d+) = ", re.MULTILINE)
_REF = re.compile(rb"#(\d+)")
_STYLE_ROOT = b"MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION"


def _canonical(text: bytes) -> bytes:
    """Renumber what OCCT makes process-dependent (see the module docstring)."""
    counter = iter(range(1, 1 << 30))
    text = re.sub(
        rb"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('[^']*'",
        lambda m: b"NEXT_ASSEMBLY_USAGE_OCCURRENCE('%d'" % next(counter),
        text,
    )
    start = text.find(b"\n#", text.find(b"DATA;"))
    end = text.rfind(b"ENDSEC;")
    if start < 0 or end < 0:
        return text
    data = text[start + 1 : end]
    starts = [m.start() for m in _ENTITY.finditer(data)]
    entities = [data[a:b] for a, b in zip(starts, starts[1:] + [len(data)])]
    first = next((k for k, e in enumerate(entities) if _STYLE_ROOT in e.split(b"(", 1)[0]), None)
    if first is None:
        return text
    section = entities[first:]
    blocks: list[list[bytes]] = []
    for e in section:
        if _STYLE_ROOT in e.split(b"(", 1)[0] or not blocks:
            blocks.append([])
        blocks[-1].append(e)
    ids = [int(_ENTITY.match(e).group(1)) for e in section]  # type: ignore[union-attr]
    inside = set(ids)

    def key(block: list[bytes]) -> tuple[int, ...]:
        # The styled representation items (outside the section: stable numbers).
        refs = []
        for e in block:
            if e.split(b"(", 1)[0].endswith(b"STYLED_ITEM"):
                refs += [int(r) for r in _REF.findall(e.split(b"=", 1)[1])
                         if int(r) not in inside]
        return tuple(refs)

    # Emit each block depth-first from its root: an entity shared by several blocks (one
    # colour used by two parts) lands where the first sorted block reaches it, whichever
    # block OCCT happened to write it in.
    by_id = {int(_ENTITY.match(e).group(1)): e for e in section}  # type: ignore[union-attr]
    ordered: list[bytes] = []
    seen: set[int] = set()
    for block in sorted(blocks, key=key):
        stack = [int(_ENTITY.match(block[0]).group(1))]  # type: ignore[union-attr]
        while stack:
            i = stack.pop()
            if i in seen:
                continue
            seen.add(i)
            ordered.append(by_id[i])
            refs = [int(r) for r in _REF.findall(by_id[i].split(b"=", 1)[1])]
            stack.extend(r for r in reversed(refs) if r in inside and r not in seen)
    # Anything not reachable from a root keeps its place after them.
    ordered += [e for e in section if int(_ENTITY.match(e).group(1)) not in seen]  # type: ignore[union-attr]
    new_id = {int(_ENTITY.match(e).group(1)): n  # type: ignore[union-attr]
              for e, n in zip(ordered, sorted(ids))}

    def renumber(e: bytes) -> bytes:
        return _REF.sub(lambda m: b"#%d" % new_id.get(int(m.group(1)), int(m.group(1))), e)

    body = b"".join(entities[:first]) + b"".join(renumber(e) for e in ordered)
    return text[: start + 1] + body + text[end:]


def write_step_document(
    parts: Sequence[StepPart],
    path: pathlib.Path,
    assembly: str | None = None,
    pcurves: bool = False,
) -> dict[str, Any]:
    """Write parts as a deterministic AP214 STEP file (mm) at ``path``, atomically.

    Args:
        parts: one or more parts; with ``assembly`` None there must be exactly one.
        assembly: the root product's name: the parts become its components.
        pcurves: write each edge's p-curves on its faces (exact B-spline solids).
    """
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_HAsciiString

    if assembly is None and len(parts) != 1:
        raise ExportError(f"a STEP part file holds one part, got {len(parts)} (use an assembly)")
    _set_statics(pcurves)
    doc = _document(parts, assembly)
    writer = STEPCAFControl_Writer()
    writer.SetNameMode(True)
    writer.SetColorMode(True)
    writer.SetLayerMode(False)
    if not writer.Transfer(doc, STEPControl_AsIs):
        raise ExportError("OCCT could not translate the shape to STEP")
    header = APIHeaderSection_MakeHeader(writer.ChangeWriter().Model())
    fixed = TCollection_HAsciiString("cgdsl")
    header.SetName(TCollection_HAsciiString(assembly if assembly is not None else parts[0].name))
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
    # curve-only parts: shared vertices instead of a bare curve set (step_wireframe)
    text = edge_based_wireframe(_canonical(text))
    atomic_write_bytes(path, text)
    return {"format": "step", "bytes": len(text)}
