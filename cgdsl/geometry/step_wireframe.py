"""Curve-only STEP files with topology: an edge-based wireframe instead of a curve set.

OCCT's writer puts a wire or an edge into a GEOMETRICALLY_BOUNDED_WIREFRAME_SHAPE_-
REPRESENTATION whose GEOMETRIC_CURVE_SET lists TRIMMED_CURVEs: geometry without
topology. A reader then gives every curve its own end vertices, so the C1 pieces of a
closed outline (split at its corners: step_exact.curve_edges) come back as edges whose
ends coincide without being shared, and CAD's check (BOPAlgo_ArgumentAnalyzer, FreeCAD's
"Check geometry") reports each coincident pair as a self-intersecting vertex.

:func:`edge_based_wireframe` rewrites such a representation after writing as an
EDGE_BASED_WIREFRAME_SHAPE_REPRESENTATION: each TRIMMED_CURVE becomes an EDGE_CURVE (same
entity number) on its basis curve between VERTEX_POINTs at its trim points, trim points
that coincide sharing one vertex, and the curve set becomes an EDGE_BASED_WIREFRAME_MODEL
of one CONNECTED_EDGE_SET. OCCT's reader (StepToTopoDS_Builder) builds a wire or edges
with shared vertices from it. Representations of another form are left as they are.
Pure text in, text out: deterministic.

Must not import cgdsl.grammar or cgdsl.eval (nor OCP: it works on the file's text).
"""

from __future__ import annotations

import math
import re

__all__ = ["edge_based_wireframe"]

_ENTITY = re.compile(rb"^#(\d+) = ", re.MULTILINE)
_REF = re.compile(rb"#(\d+)")
_NUMBER = re.compile(rb"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_TRIM = re.compile(
    rb"TRIMMED_CURVE\('',#(\d+),\(#(\d+),PARAMETER_VALUE\([^()]*\)\),"
    rb"\(#(\d+),PARAMETER_VALUE\([^()]*\)\),\.([TF])\.,\.PARAMETER\.\)"
)
_REP = b"GEOMETRICALLY_BOUNDED_WIREFRAME_SHAPE_REPRESENTATION"


def _squash(body: bytes) -> bytes:
    """An entity's text without line breaks and indentation (OCCT wraps at 72 columns)."""
    return re.sub(rb"\s*\n\s*", b"", body)


def edge_based_wireframe(text: bytes) -> bytes:
    """The STEP text with every curve-set wireframe representation made edge-based
    (see the module docstring); unchanged when there is none or its curves are not
    all point-trimmed curves."""
    if _REP not in text:
        return text
    start = text.find(b"\n#", text.find(b"DATA;"))
    end = text.rfind(b"ENDSEC;")
    if start < 0 or end < 0:
        return text
    data = text[start + 1 : end]
    marks = [(m.start(), int(m.group(1))) for m in _ENTITY.finditer(data)]
    spans = {i: (a, b) for (a, i), (b, _) in zip(marks, marks[1:] + [(len(data), 0)])}
    body = {i: data[a:b] for i, (a, b) in spans.items()}
    next_id = max(body) + 1
    replace: dict[int, bytes] = {}
    added: list[bytes] = []
    for rep_id, rep in body.items():
        if not rep.split(b"(", 1)[0].endswith(_REP):
            continue
        plan = _plan(rep_id, body)
        if plan is None:
            continue
        sets, edges, points = plan
        vertex_of: dict[int, int] = {}
        clusters: list[tuple[tuple[float, ...], int]] = []
        for p, xyz in points.items():
            for q, vid in clusters:
                if math.dist(q, xyz) <= 1e-9 * max(1.0, max(abs(c) for c in xyz)):
                    vertex_of[p] = vid
                    break
            else:
                vid = next_id
                next_id += 1
                clusters.append((xyz, vid))
                added.append(b"#%d = VERTEX_POINT('',#%d);\n" % (vid, p))
                vertex_of[p] = vid
        for t, (basis, p1, p2, sense) in edges.items():
            replace[t] = b"#%d = EDGE_CURVE('',#%d,#%d,#%d,.%s.);\n" % (
                t, vertex_of[p1], vertex_of[p2], basis, sense)
        for gcs, members in sets.items():
            ces = next_id
            next_id += 1
            added.append(b"#%d = CONNECTED_EDGE_SET('',(%s));\n" % (
                ces, b",".join(b"#%d" % m for m in members)))
            replace[gcs] = b"#%d = EDGE_BASED_WIREFRAME_MODEL('',(#%d));\n" % (gcs, ces)
        replace[rep_id] = rep.replace(_REP, b"EDGE_BASED_WIREFRAME_SHAPE_REPRESENTATION", 1)
    if not replace:
        return text
    out = b"".join(replace.get(i, body[i]) for _, i in marks) + b"".join(added)
    return text[: start + 1] + out + text[end:]


def _plan(
    rep_id: int, body: dict[int, bytes]
) -> tuple[dict[int, list[int]], dict[int, tuple[int, int, int, bytes]],
           dict[int, tuple[float, ...]]] | None:
    """(curve sets -> members, trimmed curve -> (basis, point 1, point 2, sense),
    trim point -> coordinates) of a curve-set representation; None if it has another form."""
    rep = _squash(body[rep_id])
    items = rep.split(b"(", 2)[2].split(b")", 1)[0]  # ('name',(items),context)
    sets: dict[int, list[int]] = {}
    edges: dict[int, tuple[int, int, int, bytes]] = {}
    points: dict[int, tuple[float, ...]] = {}
    for ref in _REF.findall(items):
        i = int(ref)
        e = _squash(body.get(i, b""))
        if b"= GEOMETRIC_CURVE_SET(" not in e:
            continue
        members = [int(r) for r in _REF.findall(e.split(b"=", 1)[1])]
        for m in members:
            trim = _TRIM.search(_squash(body.get(m, b"")))
            if trim is None:
                return None
            basis, p1, p2 = (int(g) for g in trim.groups()[:3])
            for p in (p1, p2):
                pt = _squash(body.get(p, b""))
                if b"= CARTESIAN_POINT(" not in pt:
                    return None
                coords = pt.split(b"(", 2)[2].split(b")", 1)[0]
                points[p] = tuple(float(x) for x in _NUMBER.findall(coords))
            edges[m] = (basis, p1, p2, trim.group(4))
        sets[i] = members
    return (sets, edges, points) if sets else None
