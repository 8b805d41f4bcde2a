"""Every exporter, behind one entry point: ``write_export(value, path, options) -> dict``.

The format is picked by the file extension:

==========  =====================================================================
``.stl``    binary STL of a Solid, a list of solids (all shells in one file), or a
            surface's / cage's faces (fan-triangulated); reports whether it is watertight.
``.3mf``    3MF written by our own small writer (XML text formatted in one C-level
            ``%`` call, zip with fixed time stamps); chosen over trimesh's writer (needs
            networkx + lxml) and lib3mf after measuring all three on a 1 M-triangle
            mesh: see bench/bench_boolean.py.
``.obj``    OBJ (n-gons, weights, crease tags kept for cages and surfaces).
``.off``    OFF.
``.glb``    binary glTF through ``cgdsl.render.glb`` (metres, +Y up, normals, a node and
            material per part).
``.step``   STEP AP214 in mm: exact faces through ``cgdsl.geometry.step_exact`` for
            surfaces, solids built from surfaces, solids whose whole construction tree
            is exact (primitives, straight extrusions, revolutions, booleans), curves
            with an exact B-spline and any
            solid exported with ``exact=true`` (primitives as analytic faces, booleans
            redone by OCCT); otherwise a faceted solid through OCP (``faceted=true``
            forces it); polylines as wires.
``.svg``    2D polygons / polylines as SVG paths (y up, units mm).
``.dxf``    2D/3D polygons / polylines through ezdxf (exact B-spline curves as SPLINE).
``.json``   query results: points, polylines, numbers, nested lists.
``.png``    a picture through ``cgdsl.render`` (options ``view``, ``size``, ``show``,
            ``antialias``).
==========  =====================================================================

Every file is written atomically (temporary file + rename) and deterministically: the
same value and options give the same bytes (no time stamps, fixed zip dates, fixed
STEP/DXF header fields).
"""

from __future__ import annotations

import io
import json
import math
import pathlib
import zipfile
from collections.abc import Callable
from typing import Any

import numpy as np

from cgdsl.errors import CgdslError, ExportError
from cgdsl.geometry.files import atomic_temp_path, atomic_write_bytes
from cgdsl.geometry.mesh_io import stl_bytes, write_mesh
from cgdsl.geometry.meshes import as_triangles, is_closed_oriented, signed_volume
from cgdsl.model import ControlMesh, Node, Polygon, Solid, Surface

__all__ = ["write_export", "FORMATS", "threemf_bytes", "polylines_of"]

# Options every format accepts: ``tol`` is the tolerance of exact/refined output (used by
# STEP of surfaces; recorded elsewhere), ``name`` the part name written into the file.
_COMMON = {"tol", "name"}


def _mesh_value(value: Any, fmt: str) -> tuple[np.ndarray, np.ndarray, str]:
    if isinstance(value, (Solid, Surface, ControlMesh)):
        return as_triangles(value)
    raise ExportError(
        f"cannot write {type(value).__name__} as {fmt}: expected a solid, surface or mesh"
    )


def _mesh_report(v: np.ndarray, t: np.ndarray, fmt: str) -> dict[str, Any]:
    watertight = is_closed_oriented(t, len(v))
    report: dict[str, Any] = {
        "format": fmt,
        "vertices": int(len(v)),
        "triangles": int(len(t)),
        "watertight": watertight,
    }
    if watertight:
        report["volume"] = signed_volume(v, t)
    return report


def _concatenated(value: Any, fmt: str) -> tuple[np.ndarray, np.ndarray, str]:
    """One triangle soup of a solid or of a list of solids (no boolean: STL has no
    objects, and slicers treat overlapping shells as a union)."""
    if not isinstance(value, (list, tuple)):
        return _mesh_value(value, fmt)
    parts = _solids_of(value, fmt)
    offsets = np.cumsum([0] + [len(v) for v, _, _ in parts[:-1]])
    v = np.concatenate([p[0] for p in parts])
    t = np.concatenate([p[1] + o for p, o in zip(parts, offsets)])
    return v, t, parts[0][2]


def _write_stl(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    v, t, name = _concatenated(value, "STL")
    name = str(options.get("name", name))
    report = _mesh_report(v, t, "stl")
    if isinstance(value, Solid) and value.closed and len(t) and not report["watertight"]:
        raise ExportError(f"solid '{name}' claims to be closed but its STL is not watertight")
    atomic_write_bytes(path, stl_bytes(v, t, name))
    return report


# ----------------------------------------------------------------------------- 3MF

_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'  # noqa: E501
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'  # noqa: E501
    "</Types>\n"
)
_RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
    'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
    "</Relationships>\n"
)
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _xml_attr(text: str) -> str:
    return (
        text.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;").replace(">", "&gt;")
    )


def threemf_model_xml(
    parts: list[tuple[np.ndarray, np.ndarray, str]],
    colors: list[tuple[float, float, float, float] | None] | None = None,
) -> bytes:
    """The 3D/3dmodel.model document for one or more (vertices, triangles, name) parts.

    ``colors`` (one RGBA or None per part) become one ``basematerials`` group (resource
    id 1, one ``base`` per distinct colour, in order of first use) that each coloured
    object references with ``pid``/``pindex``: the core specification's materials.
    """
    from cgdsl.geometry.colors import color_hex, color_key

    out = [
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<model unit="millimeter" xml:lang="en-US" '
        'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">\n'
        "<resources>\n"
    ]
    colors = list(colors) if colors is not None else [None] * len(parts)
    distinct = list(dict.fromkeys(c for c in colors if c is not None))
    first_id = 1
    if distinct:
        out.append('<basematerials id="1">\n')
        out.extend(
            f'<base name="{color_key(c)}" displaycolor="{color_hex(c)}"/>\n' for c in distinct
        )
        out.append("</basematerials>\n")
        first_id = 2
    for k, ((v, t, name), color) in enumerate(zip(parts, colors), start=first_id):
        material = "" if color is None else f' pid="1" pindex="{distinct.index(color)}"'
        out.append(
            f'<object id="{k}" type="model" name="{_xml_attr(name)}"{material}>\n'
            "<mesh>\n<vertices>\n"
        )
        # One %-format over the whole array: C speed, and %.9g round-trips float32,
        # the precision every 3MF consumer uses.
        out.append(
            ('<vertex x="%.9g" y="%.9g" z="%.9g"/>\n' * len(v))
            % tuple(np.asarray(v, dtype=float).ravel().tolist())
        )
        out.append("</vertices>\n<triangles>\n")
        out.append(
            ('<triangle v1="%d" v2="%d" v3="%d"/>\n' * len(t))
            % tuple(np.asarray(t, dtype=np.int64).ravel().tolist())
        )
        out.append("</triangles>\n</mesh>\n</object>\n")
    out.append("</resources>\n<build>\n")
    out.extend(f'<item objectid="{k}"/>\n' for k in range(first_id, len(parts) + first_id))
    out.append("</build>\n</model>\n")
    return "".join(out).encode("utf-8")


def threemf_bytes(
    parts: list[tuple[np.ndarray, np.ndarray, str]],
    compresslevel: int = 1,
    colors: list[tuple[float, float, float, float] | None] | None = None,
) -> bytes:
    """A complete 3MF package (zip) with fixed member dates: deterministic bytes.

    Deflate level 1 by default: on a 1 M-triangle mesh it takes 1.06 s of CPU against
    1.53 s at level 6, for a file 19 % larger (12.1 MB against 10.2 MB).
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for member, data in (
            ("[Content_Types].xml", _CONTENT_TYPES.encode()),
            ("_rels/.rels", _RELS.encode()),
            ("3D/3dmodel.model", threemf_model_xml(parts, colors)),
        ):
            info = zipfile.ZipInfo(member, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 0
            z.writestr(info, data, compresslevel=compresslevel)
    return buf.getvalue()


def _solids_of(value: Any, fmt: str) -> list[tuple[np.ndarray, np.ndarray, str]]:
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    if not items:
        raise ExportError(f"nothing to write as {fmt} (empty list)")
    return [_mesh_value(x, fmt) for x in items]


def _write_3mf(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    parts = _solids_of(value, "3MF")
    if "name" in options and len(parts) == 1:
        parts = [(parts[0][0], parts[0][1], str(options["name"]))]
    # Slicers list objects by name: make repeated names distinct ("part", "part 2", ...).
    seen: dict[str, int] = {}
    named = []
    for v, t, name in parts:
        seen[name] = seen.get(name, 0) + 1
        named.append((v, t, name if seen[name] == 1 else f"{name} {seen[name]}"))
    parts = named
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    colors = [getattr(x, "color", None) for x in items]
    atomic_write_bytes(path, threemf_bytes(parts, colors=colors))
    reports = [_mesh_report(v, t, "3mf") for v, t, _ in parts]
    report = dict(reports[0])
    if len(parts) > 1:
        report = {
            "format": "3mf",
            "objects": len(parts),
            "vertices": sum(r["vertices"] for r in reports),
            "triangles": sum(r["triangles"] for r in reports),
            "watertight": all(r["watertight"] for r in reports),
        }
        if report["watertight"]:
            report["volume"] = sum(r["volume"] for r in reports)
    return report


# ----------------------------------------------------------------------------- OBJ / GLB


def _write_meshfile(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(value, (Solid, Surface, ControlMesh)):
        raise ExportError(f"cannot write {type(value).__name__} as {path.suffix}")
    color = getattr(value, "color", None)
    if color is None or path.suffix.lower() != ".obj":
        try:
            return write_mesh(value, path)
        except CgdslError as exc:
            raise ExportError(exc.message) from None
    # A coloured OBJ: its material in an MTL file beside it (same stem), which the
    # report lists under extra_files so the build moves it with the OBJ.
    from cgdsl.geometry.colors import color_key

    mtl = path.with_suffix(".mtl")
    key = color_key(color)
    r, g, b, a = color
    atomic_write_bytes(
        mtl,
        (f"# written by cgdsl\nnewmtl {key}\nKa 0 0 0\nKd {r!r} {g!r} {b!r}\n"
         f"Ks 0 0 0\nd {a!r}\nillum 1\n").encode("ascii"),
    )
    try:
        report = write_mesh(value, path, material=(mtl.name, key))
    except CgdslError as exc:
        mtl.unlink(missing_ok=True)
        raise ExportError(exc.message) from None
    report["extra_files"] = [mtl.name]
    return report


def _write_glb(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    from cgdsl.render.export_glb import write_glb

    return write_glb(value, path, options)


# ----------------------------------------------------------------------------- STEP


def _tree_has_surface(node: Node | None) -> bool:
    if node is None:
        return False
    if node.kind == "surface":
        return True
    return any(_tree_has_surface(c.node) for c in node.children)


def _tree_is_exact(node: Node | None) -> bool:
    """True when every step of a construction tree has an exact BRep form: primitives,
    straight extrusions, revolutions, surfaces, transforms and booleans (no plain meshes,
    no twisted or scaled extrusions)."""
    if node is None or node.kind == "mesh":
        return False
    if node.kind == "extrude" and (
        float(node.params.get("twist", 0.0)) != 0.0
        or tuple(node.params.get("scale", (1.0, 1.0))) != (1.0, 1.0)
    ):
        return False
    if node.kind not in (
        "primitive", "surface", "extrude", "revolve", "transform",
        "union", "difference", "intersection",
    ):
        return False
    return all(_tree_is_exact(c.node) for c in node.children)


def _step_exact() -> Any:
    try:
        from cgdsl.geometry import step_exact
    except ImportError:
        return None
    return step_exact if hasattr(step_exact, "export_step") else None


def _wants_exact(value: Any) -> bool:
    return (
        isinstance(value, Surface)
        or (isinstance(value, Solid) and _tree_has_surface(value.node))
        # A CAD user expects analytic faces where the whole tree has them (like CadQuery).
        or (isinstance(value, Solid) and len(value.triangles) > 0 and _tree_is_exact(value.node))
        or (isinstance(value, Polygon) and value.exact is not None)
    )


def _write_step(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    """Exact STEP (cgdsl.geometry.step_exact) for surfaces, solids built from surfaces,
    curves with an exact B-spline, and any solid when ``exact=true``; faceted otherwise
    (or always with ``faceted=true``). A list of solids/surfaces is an assembly."""
    from cgdsl.geometry.optional_deps import require_extra

    require_extra("step")
    from cgdsl.geometry import step_faceted

    faceted_only = bool(options.pop("faceted", False))
    force_exact = bool(options.pop("exact", False))
    if faceted_only and force_exact:
        raise ExportError("STEP export: give only one of faceted=true and exact=true")
    if isinstance(value, (list, tuple)) and value and all(
        isinstance(x, (Solid, Surface)) for x in value
    ):
        return _write_step_assembly(list(value), path, options, faceted_only, force_exact)
    if "names" in options:
        raise ExportError("STEP export: `names` is for a list of parts (an assembly)")
    wants_exact = force_exact or _wants_exact(value)
    exact = _step_exact()
    if wants_exact and not faceted_only:
        if exact is None:
            if force_exact:
                raise ExportError("exact STEP is not available (cgdsl.geometry.step_exact)")
        else:
            return dict(exact.export_step(value, path, dict(options)))
    if isinstance(value, Solid):
        if "name" in options:
            import dataclasses

            value = dataclasses.replace(value, name=str(options["name"]))
        _check_faceted_solid(value)
        return step_faceted.solid_to_step(value, path)
    if isinstance(value, (Surface, ControlMesh)):
        shape, name = _faceted_surface(value, faceted_only)
        report = step_faceted.write_step_shape(
            shape, path, str(options.get("name", name)), getattr(value, "color", None)
        )
        report.update({"kind": "faceted", "volume": step_faceted.shape_volume(shape)})
        return report
    lines = polylines_of(value, "STEP")
    shape = step_faceted.polylines_to_occ(lines)
    report = step_faceted.write_step_shape(shape, path, str(options.get("name", "curves")))
    report.update({"kind": "wires", "polylines": len(lines)})
    return report


def _check_faceted_solid(value: Solid) -> None:
    if len(value.triangles) == 0:
        raise ExportError(f"solid '{value.name}' is empty (nothing to write as STEP)")
    if not value.closed:
        raise ExportError(
            f"STEP needs a closed solid; '{value.name}' is an open mesh (export STL/OBJ)"
        )


def _faceted_surface(value: Surface | ControlMesh, faceted_only: bool) -> tuple[Any, str]:
    from cgdsl.geometry import step_faceted

    v, t, name = as_triangles(value)
    if not is_closed_oriented(t, len(v)):
        why = "forced faceted" if faceted_only else "the exact back end is not available"
        raise ExportError(f"a faceted STEP needs a closed surface ({why}); this one is open")
    return step_faceted.mesh_to_occ_solid(v, t), name


def _assembly_names(items: list[Any], options: dict[str, Any]) -> list[str]:
    names = options.get("names")
    if names is None:
        own = [x.name if isinstance(x, Solid) else "surface" for x in items]
    else:
        if not isinstance(names, (list, tuple)) or not all(
            isinstance(n, str) and n.strip() for n in names
        ):
            raise ExportError("STEP export: `names` must be a list of non-empty strings")
        if len(names) != len(items):
            raise ExportError(
                f"STEP export: `names` has {len(names)} names for {len(items)} parts"
            )
        own = [str(n) for n in names]
    from cgdsl.geometry.step_xde import unique_names

    return unique_names(own)


def _write_step_assembly(
    items: list[Any], path: pathlib.Path, options: dict[str, Any],
    faceted_only: bool, force_exact: bool,
) -> dict[str, Any]:
    """One product per part (exact where it can be, else faceted) under a root product
    named ``name`` (default: the file stem); names from ``names`` or each part's own."""
    from cgdsl.geometry import step_faceted
    from cgdsl.geometry.step_xde import StepPart, write_step_document

    exact = _step_exact()
    names = _assembly_names(items, options)
    part_options = {k: v for k, v in options.items() if k not in ("name", "names")}
    parts: list[StepPart] = []
    reports: list[dict[str, Any]] = []
    for k, (item, name) in enumerate(zip(items, names)):
        if not faceted_only and exact is not None and (force_exact or _wants_exact(item)):
            try:
                shape, stats = exact.build_exact(item, dict(part_options))
            except ExportError as err:
                raise ExportError(f"part {k} ('{name}'): {err.message}", hint=err.hint) from None
            info = exact.exact_report(shape, stats)
        elif isinstance(item, Solid):
            _check_faceted_solid(item)
            shape = step_faceted.mesh_to_occ_solid(item.vertices, item.triangles)
            if not step_faceted.shape_is_valid(shape):
                raise ExportError(f"OCCT reports the faceted solid {k} ('{name}') as invalid")
            info = {"kind": "faceted", "volume": step_faceted.shape_volume(shape)}
        else:
            shape, _ = _faceted_surface(item, faceted_only)
            info = {"kind": "faceted", "volume": step_faceted.shape_volume(shape)}
        parts.append(StepPart(shape, name, item.color))
        reports.append({"name": name, **info})
    exact_any = any(r["kind"] == "exact" for r in reports)
    report = write_step_document(
        parts, path, assembly=str(options.get("name", path.stem)), pcurves=exact_any
    )
    volumes = [r.get("volume") for r in reports]
    report.update({"kind": "assembly", "parts": reports})
    if all(v is not None for v in volumes):
        report["volume"] = float(sum(volumes))
    return report


# ----------------------------------------------------------------------------- 2D / JSON


def polylines_of(value: Any, fmt: str) -> list[tuple[np.ndarray, bool]]:
    """Flatten a Polygon, a list of Polygons, an (N, d) array or a list of point lists
    into (points, closed) pairs."""
    out: list[tuple[np.ndarray, bool]] = []

    def visit(x: Any) -> None:
        if isinstance(x, Polygon):
            out.append((np.asarray(x.points, dtype=float), bool(x.closed)))
            return
        if isinstance(x, np.ndarray) and x.ndim == 2 and x.shape[1] in (2, 3):
            out.append((x.astype(float), False))
            return
        pts = getattr(x, "points", None)
        if isinstance(pts, np.ndarray) and pts.ndim == 2:
            out.append((pts.astype(float), bool(getattr(x, "closed", False))))
            return
        if isinstance(x, (list, tuple)) and x:
            if all(
                isinstance(p, (list, tuple))
                and p
                and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)
                for p in x
            ):
                arr = np.asarray(x, dtype=float)
                if arr.ndim == 2 and arr.shape[1] in (2, 3):
                    out.append((arr, False))
                    return
            for item in x:
                visit(item)
            return
        raise ExportError(f"cannot write {type(x).__name__} as {fmt}: expected polygons/polylines")

    visit(value)
    if not out:
        raise ExportError(f"nothing to write as {fmt}")
    for pts, _ in out:
        if not np.isfinite(pts).all():
            raise ExportError(f"{fmt}: a polyline has non-finite points")
    return out


def _fmt_num(x: float) -> str:
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _write_svg(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    lines = polylines_of(value, "SVG")
    # Planar sections (3D curves at one height, e.g. a z = 10 contour) are drawn in x, y.
    flat = []
    for p, closed in lines:
        if p.shape[1] == 3:
            if np.ptp(p[:, 2]) > 1e-9 * max(float(np.ptp(p, axis=0).max()), 1.0):
                raise ExportError(
                    "SVG export needs 2D polygons or curves in a plane z = const "
                    "(project 3D curves first)"
                )
            p = p[:, :2]
        flat.append((p, closed))
    lines = flat
    stroke = float(options.get("stroke", 0.2))
    allp = np.concatenate([p for p, _ in lines])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    margin = max(float((hi - lo).max()) * 0.02, stroke)
    width, height = hi - lo + 2 * margin
    paths = []
    for p, closed in lines:
        # SVG's y axis points down: flip so the drawing looks as it does in the script.
        x = p[:, 0] - lo[0] + margin
        y = hi[1] - p[:, 1] + margin
        coords = " L ".join(f"{_fmt_num(a)} {_fmt_num(b)}" for a, b in zip(x.tolist(), y.tolist()))
        paths.append(f'<path d="M {coords}{" Z" if closed else ""}"/>')
    svg = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{_fmt_num(width)}mm" '
        f'height="{_fmt_num(height)}mm" viewBox="0 0 {_fmt_num(width)} {_fmt_num(height)}">\n'
        f'<g fill="none" stroke="black" stroke-width="{_fmt_num(stroke)}">\n'
        + "\n".join(paths)
        + "\n</g>\n</svg>\n"
    )
    atomic_write_bytes(path, svg.encode("utf-8"))
    return {"format": "svg", "polylines": len(lines), "points": int(len(allp))}


def _exact_spline(poly: Any) -> tuple[int, np.ndarray, np.ndarray, np.ndarray | None] | None:
    """(degree, knots, control points, weights) of a polygon's exact B-spline, if any."""
    exact = getattr(poly, "exact", None)
    if exact is None:
        return None
    degree = getattr(exact, "degree", None)
    knots = getattr(exact, "knots", None)
    ctrl = getattr(exact, "control_points", getattr(exact, "points", None))
    if degree is None or knots is None or ctrl is None:
        return None
    ctrl = np.asarray(ctrl, dtype=float)
    weights = getattr(exact, "weights", None)
    if ctrl.ndim == 2 and ctrl.shape[1] == 4 and weights is None:
        weights, ctrl = ctrl[:, 3], ctrl[:, :3] / ctrl[:, 3:4]
    return int(degree), np.asarray(knots, dtype=float), ctrl, weights


def _write_dxf(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    import ezdxf

    # Polygons (alone or in a flat list) may carry an exact B-spline: keep them aligned
    # with their polylines so the writer can emit a SPLINE instead.
    items: list | None = None
    if isinstance(value, Polygon):
        items = [value]
    elif isinstance(value, (list, tuple)) and value and all(isinstance(v, Polygon) for v in value):
        items = list(value)
    lines = polylines_of(value, "DXF")
    # ezdxf stamps creation/save times and random GUIDs unless its fixed-metadata option
    # is on (both at new() and at save).
    previous = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        return _dxf_document(ezdxf, items, lines, path)
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = previous


def _dxf_document(
    ezdxf: Any, items: list | None, lines: list, path: pathlib.Path
) -> dict[str, Any]:
    doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = 4  # millimetres
    msp = doc.modelspace()
    splines = 0
    polys = items if items is not None else [None] * len(lines)
    for (p, closed), poly in zip(lines, polys):
        spline = _exact_spline(poly) if poly is not None else None
        if spline is not None:
            degree, knots, ctrl, weights = spline
            if ctrl.shape[1] == 2:
                ctrl = np.column_stack([ctrl, np.zeros(len(ctrl))])
            e = msp.add_open_spline(ctrl.tolist(), degree=degree, knots=knots.tolist())
            if weights is not None:
                e.weights = list(np.asarray(weights, dtype=float))
            splines += 1
        elif p.shape[1] == 2:
            msp.add_lwpolyline(p.tolist(), close=closed)
        else:
            msp.add_polyline3d(p.tolist(), close=closed)
    _fix_class_order(doc)
    with atomic_temp_path(path) as tmp:
        doc.saveas(tmp)
    return {"format": "dxf", "polylines": len(lines) - splines, "splines": splines}


def _fix_class_order(doc: Any) -> None:
    """Sort the DXF CLASSES table by class name.

    At save, ezdxf adds a CLASS entry for each entity type in use, iterating a set of type
    names, so the order of those entries (LAYOUT, ACDBPLACEHOLDER, ...) followed
    PYTHONHASHSEED. Registering them here first (adding them again at save changes nothing)
    and sorting the table makes the file the same in every process.
    """
    doc.classes.add_required_classes(doc.dxfversion)
    table = doc.classes.classes
    ordered = sorted(table.items(), key=lambda item: tuple(str(k) for k in item[0]))
    table.clear()
    table.update(ordered)


def _jsonable(x: Any) -> Any:
    if isinstance(x, Polygon):
        out = {"points": _jsonable(x.points), "closed": bool(x.closed)}
        if x.params is not None:  # intersection curves: (u, v) on both surfaces
            out["params"] = {k: _jsonable(v) for k, v in x.params.items() if v is not None}
        return out
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (list, tuple)):
        return [_jsonable(i) for i in x]
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if hasattr(x, "items") and callable(x.items):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (bool, str)) or x is None:
        return x
    if isinstance(x, (int, float, np.integer, np.floating)):
        f = float(x)
        if not math.isfinite(f):
            raise ExportError(f"JSON export: non-finite number {f}")
        return int(x) if isinstance(x, (int, np.integer)) else f
    pts = getattr(x, "points", None)
    if pts is not None:
        return {"points": _jsonable(np.asarray(pts)), "closed": bool(getattr(x, "closed", False))}
    raise ExportError(f"cannot write {type(x).__name__} as JSON")


def _write_json(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    if isinstance(value, (Solid, Surface, ControlMesh)):
        raise ExportError("JSON export is for query results (points, polylines, numbers)")
    data = json.dumps(_jsonable(value), indent=1, sort_keys=True, allow_nan=False)
    atomic_write_bytes(path, (data + "\n").encode("utf-8"))
    return {"format": "json", "bytes": len(data) + 1}


# faceted/exact choose the back end; rel_tol and faceted_fallback go to step_exact;
# names names the parts of an assembly (a list export).
_STEP_OPTIONS = {"faceted", "exact", "rel_tol", "faceted_fallback", "names"}

Writer = Callable[[Any, pathlib.Path, dict[str, Any]], dict[str, Any]]

FORMATS: dict[str, tuple[Writer, set[str]]] = {
    ".stl": (_write_stl, set()),
    ".3mf": (_write_3mf, set()),
    ".obj": (_write_meshfile, set()),
    ".off": (_write_meshfile, set()),
    ".glb": (_write_glb, set()),
    ".step": (_write_step, _STEP_OPTIONS),
    ".stp": (_write_step, _STEP_OPTIONS),
    ".svg": (_write_svg, {"stroke"}),
    ".dxf": (_write_dxf, set()),
    ".json": (_write_json, set()),
    ".png": (lambda v, p, o: _png_writer()(v, p, o), {"view", "size", "show", "antialias"}),
}


def _png_writer() -> Writer:
    from cgdsl.render.export_png import write_png

    return write_png


# Option types: a wrong one was silently coerced (faceted = "x" meant true) or written
# into the file (stroke = -1 gave an invalid SVG).
_POSITIVE_OPTIONS = {"tol", "rel_tol"}
_BOOL_OPTIONS = {"faceted", "exact", "faceted_fallback"}


def _check_option_values(ext: str, options: dict[str, Any]) -> None:
    for key, value in options.items():
        is_num = isinstance(value, (int, float)) and not isinstance(value, bool)
        if key in _POSITIVE_OPTIONS and not (is_num and math.isfinite(value) and value > 0):
            raise ExportError(f"export to {ext}: `{key}` must be a number > 0, got {value!r}")
        if key == "stroke" and not (is_num and math.isfinite(value) and value >= 0):
            raise ExportError(f"export to {ext}: `stroke` must be a number >= 0, got {value!r}")
        if key in _BOOL_OPTIONS and not isinstance(value, bool):
            raise ExportError(f"export to {ext}: `{key}` must be true or false, got {value!r}")
        if key == "name" and not (isinstance(value, str) and value.strip()):
            raise ExportError(f"export to {ext}: `name` must be a non-empty string")


def write_export(value: Any, path: pathlib.Path, options: dict[str, Any]) -> dict[str, Any]:
    """Write ``value`` to ``path`` in the format its extension names; return report data.

    Raises:
        ExportError: unknown extension or option, a value the format cannot hold, or a
            failed write (nothing is left at ``path`` then).
    """
    path = pathlib.Path(path)
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise ExportError(
            f"unknown export format '{path.suffix}' (use {', '.join(sorted(FORMATS))})"
        )
    writer, allowed = FORMATS[ext]
    unknown = sorted(set(options) - allowed - _COMMON)
    if unknown:
        raise ExportError(
            f"export to {ext}: unknown option '{unknown[0]}' "
            f"(accepted: {', '.join(sorted(allowed | _COMMON))})"
        )
    _check_option_values(ext, options)
    try:
        report = writer(value, path, dict(options))
    except ExportError:
        raise
    except CgdslError as exc:
        raise ExportError(exc.message, hint=exc.hint) from None
    if "tol" in options:
        report.setdefault("tol", options["tol"])
    return report
