"""Reading control cages from OBJ, OFF and STL, and writing meshes back out.

OBJ
    ``v x y z`` or ``v x y z w`` (w is the rational weight of the vertex, w = 0 is an
    error; a 6-value ``v x y z r g b`` carries colours, which are ignored), faces of any
    degree ``f i j k ...`` (1-based, negative = relative; ``i/t/n`` forms accepted),
    and OpenSubdiv's shape-file tags with **0-based** vertex indices:

    - ``t crease 2/1/0 i j s``: edge (i, j) with sharpness s; a chain
      ``t crease k/1/0 v0 ... v(k-1) s`` (one sharpness for all k-1 edges) or
      ``t crease k/(k-1)/0 ...`` (one per edge) is accepted as well;
    - ``t corner 1/1/0 i s``: vertex i with sharpness s (``k/1/0`` or ``k/k/0`` lists);
    - sharpness >= 10 means infinitely sharp (OpenSubdiv's ``SHARPNESS_INFINITE``) and is
      stored as ``inf``; other tags are ignored with a warning.
OFF
    ``OFF`` header (also ``COFF``/``NOFF``...), counts, vertices, faces ``n i0 ... i(n-1)``.
STL
    binary or ASCII; identical vertex positions are merged into one vertex.

Errors name the file and the line (:class:`ImportFailed` for unreadable or malformed
files, :class:`TopologyError` for meshes that are not valid cages). Vertices no face uses
are dropped with a warning (tag indices are remapped accordingly).
"""

from __future__ import annotations

import math
import pathlib
import re
import struct
import warnings
from typing import Any

import numpy as np

from cgdsl.errors import CgdslWarning, ExportError, ImportFailed, TopologyError
from cgdsl.geometry.files import atomic_writer
from cgdsl.geometry.meshes import as_triangles, polygon_faces_to_triangles
from cgdsl.inputs import read_regular_bytes
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Solid, Surface, frozen_array

__all__ = ["read_mesh", "write_mesh", "read_obj", "read_off", "read_stl", "SHARPNESS_INFINITE"]

SHARPNESS_INFINITE = 10.0


class _Faces:
    """Faces being read: CSR arrays plus the source line of every face."""

    def __init__(self) -> None:
        self.sizes: list[int] = []
        self.indices: list[int] = []
        self.lines: list[int] = []


def _fail(path: pathlib.Path, line: int | None, msg: str) -> ImportFailed:
    where = f"{path}:{line}" if line else f"{path}"
    return ImportFailed(f"{where}: {msg}")


# Text meshes take ~10x their size in Python objects while parsing: 1 GB is the limit.
MAX_FILE_BYTES = 1 << 30


def _read_bytes(path: pathlib.Path) -> bytes:
    # regular files only (a FIFO blocks, /dev/zero never ends), at most MAX_FILE_BYTES
    return read_regular_bytes(path, MAX_FILE_BYTES, "mesh file")


def _read_text(path: pathlib.Path) -> str:
    data = _read_bytes(path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _build(
    path: pathlib.Path,
    vertices: np.ndarray,
    faces: _Faces,
    weights: np.ndarray | None,
    creases: list[tuple[int, int, float, int]],
    corners: list[tuple[int, float, int]],
) -> ControlMesh:
    """Validate and assemble a ControlMesh; errors carry the offending line."""
    if len(faces.sizes) == 0:
        raise _fail(path, None, "the file has no faces")
    bad = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
    if len(bad):
        raise _fail(path, None, f"vertex {int(bad[0])} has a non-finite coordinate")
    sizes = np.asarray(faces.sizes, dtype=np.int64)
    fv = np.asarray(faces.indices, dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    nv = len(vertices)
    out = np.flatnonzero((fv < 0) | (fv >= nv))
    if len(out):
        f = int(np.searchsorted(offsets, out[0], side="right") - 1)
        raise TopologyError(
            f"{path}:{faces.lines[f]}: face {f} uses vertex {int(fv[out[0]])}, "
            f"out of range (the file has {nv} vertices)"
        )
    # Validate with the file's own vertex numbering (messages match the file); vertices
    # no face uses are dropped afterwards (rare: then the topology is built again).
    try:
        topo = topology_from_faces(offsets, fv, n_vertices=nv, allow_isolated=True)
    except TopologyError as exc:
        line, more = _face_lines(exc.message, faces.lines)
        raise TopologyError(f"{path}{line}: {exc.message}{more}") from None
    used = np.zeros(nv, dtype=bool)
    used[fv] = True
    remap = np.cumsum(used) - 1
    if not used.all():
        warnings.warn(
            f"{path}: {int((~used).sum())} vertices are used by no face and were dropped "
            f"(first: vertex {int(np.flatnonzero(~used)[0])}); later vertices are renumbered",
            CgdslWarning,
            stacklevel=3,
        )
        fv = remap[fv]
        vertices = vertices[used]
        weights = None if weights is None else weights[used]
        topo = topology_from_faces(offsets, fv, n_vertices=len(vertices))

    def vid(i: int, line: int) -> int:
        if not (0 <= i < nv) or not used[i]:
            raise TopologyError(f"{path}:{line}: tag names vertex {i}, which is not in any face")
        return int(remap[i])

    crease_pairs = np.zeros((0, 2), np.int64)
    crease_sharp = np.zeros(0)
    if creases:
        crease_pairs = np.array([[vid(a, ln), vid(b, ln)] for a, b, _, ln in creases], np.int64)
        crease_sharp = np.array([s for _, _, s, _ in creases])
        eid = topo.edge_index(crease_pairs)
        missing = np.flatnonzero(eid < 0)
        if len(missing):
            a, b, _, ln = creases[int(missing[0])]
            raise TopologyError(f"{path}:{ln}: crease ({a}, {b}) is not an edge of the mesh")
    corner_ids = np.array([vid(i, ln) for i, _, ln in corners], np.int64)
    corner_sharp = np.array([s for _, s, _ in corners], np.float64)
    return ControlMesh(
        vertices=frozen_array(vertices),
        topology=topo,
        weights=None if weights is None else frozen_array(weights),
        crease_edges=frozen_array(crease_pairs, np.int64),
        crease_sharpness=frozen_array(crease_sharp),
        corner_vertices=frozen_array(corner_ids, np.int64),
        corner_sharpness=frozen_array(corner_sharp),
    )


def _face_lines(message: str, lines: list[int]) -> tuple[str, str]:
    """(':LINE' of the first face a topology message names, ' [lines ...]' of all of
    them when it names several)."""
    m = re.search(r"faces? \(?((?:\d+(?:, | and )?)+)", message)
    ids = [int(x) for x in re.findall(r"\d+", m.group(1))] if m else []
    ids = [i for i in ids if i < len(lines)]
    if not ids:
        return "", ""
    more = f" [lines {', '.join(str(lines[i]) for i in ids)}]" if len(ids) > 1 else ""
    return f":{lines[ids[0]]}", more


def _sharpness(path: pathlib.Path, line: int, s: float) -> float:
    if not math.isfinite(s) and s != math.inf or s < 0:
        raise _fail(path, line, f"sharpness must be >= 0, got {s}")
    return math.inf if s >= SHARPNESS_INFINITE else s


def _parse_tag(
    path: pathlib.Path,
    line: int,
    toks: list[str],
    creases: list[tuple[int, int, float, int]],
    corners: list[tuple[int, float, int]],
) -> None:
    if len(toks) < 3:
        raise _fail(path, line, "tag needs a name and counts, e.g. 't crease 2/1/0 i j s'")
    name = toks[1]
    try:
        counts = [int(c) for c in toks[2].split("/")]
        if len(counts) != 3 or min(counts) < 0:
            raise ValueError
    except ValueError:
        raise _fail(
            path, line, f"tag counts must be 'ints/floats/strings', got '{toks[2]}'"
        ) from None
    ni, nf, ns = counts
    args = toks[3:]
    if len(args) != ni + nf + ns:
        raise _fail(path, line, f"tag '{name}' announces {ni + nf + ns} arguments, has {len(args)}")
    try:
        ints = [int(a) for a in args[:ni]]
        floats = [float(a) for a in args[ni : ni + nf]]
    except ValueError as exc:
        raise _fail(path, line, f"tag '{name}': bad number ({exc})") from None
    if name == "crease":
        if ni < 2 or nf not in (1, ni - 1):
            raise _fail(
                path, line, f"crease needs >= 2 vertices and 1 or {max(ni - 1, 1)} sharpness values"
            )
        for k in range(ni - 1):
            s = _sharpness(path, line, floats[0 if nf == 1 else k])
            creases.append((ints[k], ints[k + 1], s, line))
    elif name == "corner":
        if ni < 1 or nf not in (1, ni):
            raise _fail(path, line, f"corner needs >= 1 vertex and 1 or {ni} sharpness values")
        for k in range(ni):
            corners.append((ints[k], _sharpness(path, line, floats[0 if nf == 1 else k]), line))
    else:
        warnings.warn(
            f"{path}:{line}: tag '{name}' is not supported and was ignored",
            CgdslWarning,
            stacklevel=4,
        )


# A line the vectorized reader does not understand: anything but these statements.
_OBJ_UNUSUAL = re.compile(r"^(?!(?:v|f|t|vt|vn|vp|g|o|s|usemtl|mtllib|l) |#|$)", re.MULTILINE)


class _LazyLines:
    """Line numbers of the 'f ' lines, computed only when an error message needs one."""

    def __init__(self, text: str, count: int) -> None:
        self._text = text
        self._count = count
        self._lines: list[int] | None = None

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, i: int) -> int:
        if self._lines is None:
            self._lines = [
                n for n, line in enumerate(self._text.splitlines(), start=1)
                if line.startswith("f ")
            ]
        return self._lines[i]


def read_obj(path: pathlib.Path) -> ControlMesh:
    """Read an OBJ cage (see the module docstring for what is understood).

    Plain files (uniform vertex lines, positive face indices, no trailing comments) take a
    vectorized path (numpy parses all numbers at once); anything else, and every file
    with an error, goes through the line-by-line reader, which names the line.
    """
    path = pathlib.Path(path)
    text = _read_text(path).replace("\\\r\n", " ").replace("\\\n", " ")
    fast = read_obj_fast(path, text)
    return fast if fast is not None else read_obj_lines(path, text)


def read_obj_fast(path: pathlib.Path, text: str) -> ControlMesh | None:
    """The vectorized OBJ reader, or None when the file needs the line-by-line one."""
    import io

    if _OBJ_UNUSUAL.search(text):
        return None  # unusual statements or indentation: let the careful reader warn
    v_lines = re.findall(r"^v (.*)$", text, flags=re.MULTILINE)
    f_text = re.findall(r"^f (.*)$", text, flags=re.MULTILINE)
    if not v_lines or not f_text:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            values = np.loadtxt(io.StringIO("\n".join(v_lines)), dtype=np.float64, ndmin=2)
    except ValueError:
        return None
    if values.shape[1] not in (3, 4, 6) or not np.isfinite(values).all():
        return None
    weights = None
    if values.shape[1] == 4:
        weights = values[:, 3].copy()
        if not (weights > 0).all():
            return None
    if any("#" in row for row in f_text):
        return None
    sizes = np.fromiter((len(row.split()) for row in f_text), dtype=np.int64, count=len(f_text))
    joined = " ".join(f_text)
    if "/" in joined:
        joined = re.sub(r"/\S*", "", joined)
    try:
        idx = np.array(joined.split(), dtype=np.int64)
    except (ValueError, OverflowError):  # beyond int64: the careful reader names the line
        return None
    if len(idx) != int(sizes.sum()) or (sizes < 3).any() or (idx <= 0).any():
        return None
    faces = _Faces()
    faces.sizes = sizes  # type: ignore[assignment]
    faces.indices = idx - 1  # type: ignore[assignment]
    faces.lines = _LazyLines(text, len(f_text))  # type: ignore[assignment]
    creases: list[tuple[int, int, float, int]] = []
    corners: list[tuple[int, float, int]] = []
    if re.search(r"^t ", text, flags=re.MULTILINE):
        for n, line in enumerate(text.splitlines(), start=1):
            if line.startswith("t "):
                _parse_tag(path, n, line.split("#", 1)[0].split(), creases, corners)
    return _build(path, np.ascontiguousarray(values[:, :3]), faces, weights, creases, corners)


def read_obj_lines(path: pathlib.Path, text: str) -> ControlMesh:
    """The line-by-line OBJ reader: every statement form, errors with the line."""
    coords: list[float] = []
    weights: list[float] = []
    has_w = False
    faces = _Faces()
    creases: list[tuple[int, int, float, int]] = []
    corners: list[tuple[int, float, int]] = []
    ignored = {"vt", "vn", "vp", "g", "o", "s", "usemtl", "mtllib", "l", "p", "cstype", "deg"}
    for ln, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        toks = line.split()
        kw = toks[0]
        if kw == "v":
            n = len(toks) - 1
            try:
                vals = [float(t) for t in toks[1:]]
            except ValueError:
                raise _fail(path, ln, f"bad vertex coordinates '{line}'") from None
            if n == 3 or n == 6:
                coords.extend(vals[:3])
                weights.append(1.0)
            elif n == 4:
                if not (vals[3] > 0 and math.isfinite(vals[3])):
                    raise _fail(
                        path, ln, f"vertex weight must be finite and positive, got {toks[4]}"
                    )
                coords.extend(vals[:3])
                weights.append(vals[3])
                has_w = True
            else:
                raise _fail(path, ln, f"a vertex needs 3 coordinates (or x y z w), got {n} values")
            if not all(math.isfinite(c) for c in vals[:3]):
                raise _fail(path, ln, f"vertex coordinates must be finite, got '{line}'")
        elif kw == "f":
            nv = len(weights)
            if len(toks) < 4:
                raise _fail(path, ln, f"a face needs at least 3 vertices, got {len(toks) - 1}")
            try:
                idx = [int(t.split("/", 1)[0]) for t in toks[1:]]
            except ValueError:
                raise _fail(path, ln, f"bad face indices '{line}'") from None
            if 0 in idx:
                raise _fail(path, ln, "OBJ face indices start at 1 (found 0)")
            huge = [i for i in idx if abs(i) >= 2**62]
            if huge:
                raise _fail(path, ln, f"face index {huge[0]} is out of range")
            faces.sizes.append(len(idx))
            faces.indices.extend(i - 1 if i > 0 else nv + i for i in idx)
            faces.lines.append(ln)
        elif kw == "t":
            _parse_tag(path, ln, toks, creases, corners)
        elif kw not in ignored:
            warnings.warn(f"{path}:{ln}: OBJ statement '{kw}' ignored", CgdslWarning, stacklevel=2)
    vertices = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    w = np.asarray(weights) if has_w else None
    return _build(path, vertices, faces, w, creases, corners)


def read_off(path: pathlib.Path) -> ControlMesh:
    """Read an OFF mesh (0-based face indices)."""
    path = pathlib.Path(path)
    lines = [
        (ln, raw.split("#", 1)[0].split())
        for ln, raw in enumerate(_read_text(path).splitlines(), start=1)
    ]
    lines = [(ln, t) for ln, t in lines if t]
    if not lines or not lines[0][1][0].endswith("OFF"):
        raise _fail(path, 1, "not an OFF file (the first line must be 'OFF')")
    pos = 0
    header = lines[0][1][1:]
    if not header:
        pos = 1
        if len(lines) < 2:
            raise _fail(path, None, "missing the vertex/face counts line")
        header = lines[1][1]
    try:
        nv, nf = int(header[0]), int(header[1])
    except (ValueError, IndexError):
        raise _fail(path, lines[pos][0], "expected 'n_vertices n_faces n_edges'") from None
    body = lines[pos + 1 :]
    if len(body) < nv + nf:
        raise _fail(
            path,
            None,
            f"the file announces {nv} vertices and {nf} faces but has {len(body)} data lines",
        )
    short = next((ln for ln, t in body[:nv] if len(t) < 3), None)
    if short is not None:
        raise _fail(path, short, "a vertex needs 3 coordinates")
    try:
        vertices = np.array([t[:3] for _, t in body[:nv]], dtype=np.float64)
    except ValueError:
        # name the first line that does not parse (the fast path above parses all at once)
        for ln, t in body[:nv]:
            try:
                [float(x) for x in t[:3]]
            except ValueError:
                raise _fail(path, ln, f"bad vertex coordinates '{' '.join(t)}'") from None
        raise _fail(path, None, "bad vertex coordinates") from None  # pragma: no cover
    faces = _Faces()
    for ln, t in body[nv : nv + nf]:
        try:
            k = int(t[0])
            idx = [int(x) for x in t[1 : 1 + k]]
        except ValueError:
            raise _fail(path, ln, "bad face line") from None
        if k < 3 or len(idx) != k:
            raise _fail(path, ln, f"a face needs at least 3 vertex indices (got {len(idx)} of {k})")
        huge = [i for i in idx if abs(i) >= 2**62]
        if huge:
            raise _fail(path, ln, f"face index {huge[0]} is out of range")
        faces.sizes.append(k)
        faces.indices.extend(idx)
        faces.lines.append(ln)
    return _build(path, vertices.reshape(-1, 3), faces, None, [], [])


def _stl_triangles(path: pathlib.Path) -> np.ndarray:
    """(T, 3, 3) corner positions of an STL file, binary or ASCII."""
    data = _read_bytes(path)
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * n:
            rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
            return np.frombuffer(data, dtype=rec, count=n, offset=84)["v"].astype(np.float64)
    text = data.decode("latin-1")
    if not text.lstrip().lower().startswith("solid"):
        raise _fail(path, None, "not an STL file (neither binary nor ASCII 'solid')")
    verts = re.findall(
        r"^\s*vertex\s+(\S+)\s+(\S+)\s+(\S+)", text, flags=re.MULTILINE | re.IGNORECASE
    )
    if len(verts) % 3:
        raise _fail(path, None, f"{len(verts)} vertex lines is not a multiple of 3")
    try:
        return np.array(verts, dtype=np.float64).reshape(-1, 3, 3)
    except ValueError:
        raise _fail(path, None, "bad vertex coordinates") from None


def _merge_identical_rows(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unique rows, index of each input row's unique row), by one lexsort: much faster
    than ``np.unique(axis=0)``, which sorts rows as opaque byte strings."""
    order = np.lexsort(points.T[::-1])
    sorted_pts = points[order]
    new = np.ones(len(points), dtype=bool)
    new[1:] = (sorted_pts[1:] != sorted_pts[:-1]).any(axis=1)
    group = np.cumsum(new) - 1
    inverse = np.empty(len(points), dtype=np.int64)
    inverse[order] = group
    return sorted_pts[new], inverse


def read_stl(path: pathlib.Path) -> ControlMesh:
    """Read an STL file, merging bit-identical vertex positions."""
    path = pathlib.Path(path)
    tri = _stl_triangles(path)
    if len(tri) == 0:
        raise _fail(path, None, "the file has no triangles")
    if not np.isfinite(tri).all():
        bad = int(np.flatnonzero(~np.isfinite(tri).all(axis=(1, 2)))[0])
        raise _fail(path, None, f"facet {bad} has a non-finite coordinate")
    vertices, inverse = _merge_identical_rows(tri.reshape(-1, 3))
    faces = inverse.reshape(-1, 3)
    degenerate = np.flatnonzero(
        (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    )
    if len(degenerate):
        raise TopologyError(
            f"{path}: facet {int(degenerate[0])} is degenerate (two corners coincide)"
        )
    try:
        topo = topology_from_faces(
            np.arange(0, 3 * len(faces) + 1, 3), faces.ravel(), n_vertices=len(vertices)
        )
    except TopologyError as exc:
        raise TopologyError(f"{path}: {exc.message.replace('face', 'facet')}") from None
    return ControlMesh(vertices=frozen_array(vertices), topology=topo)


_READERS = {".obj": read_obj, ".off": read_off, ".stl": read_stl}


def read_mesh(path: pathlib.Path | str) -> ControlMesh:
    """Read a control mesh from ``.obj``, ``.off`` or ``.stl`` (by extension).

    Raises:
        ImportFailed: missing/unreadable file, unknown extension, malformed content (with
            the file and line).
        TopologyError: the faces do not form a valid cage (with the file and line).
    """
    path = pathlib.Path(path)
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise ImportFailed(f"{path}: unknown mesh format '{path.suffix}' (use .obj, .off or .stl)")
    return reader(path)


# --------------------------------------------------------------------------- writing


def _faces_of(value: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, ControlMesh | None]:
    """(vertices, face_offsets, face_vertices, control mesh or None)."""
    if isinstance(value, Surface):
        value = value.mesh
    if isinstance(value, ControlMesh):
        t = value.topology
        return value.vertices, t.face_offsets, t.face_vertices, value
    if isinstance(value, Solid):
        n = len(value.triangles)
        return value.vertices, np.arange(0, 3 * n + 1, 3), value.triangles.ravel(), None
    raise ExportError(f"cannot write a {type(value).__name__} as a mesh")


def _format_faces(
    prefix: str, offsets: np.ndarray, fv: np.ndarray, base: int, with_count: bool,
    with_normals: bool = False,
) -> str:
    """Face lines, vectorized per run of equal-degree faces (face order preserved);
    ``with_normals`` writes OBJ's ``v//vn`` with the normal index equal to the vertex's."""
    sizes = np.diff(offsets)
    if len(sizes) == 0:
        return ""
    change = np.flatnonzero(np.diff(sizes)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(sizes)]])
    vals = (np.asarray(fv, dtype=np.int64) + base).tolist()
    out = []
    for s, e in zip(starts.tolist(), ends.tolist()):
        k = int(sizes[s])
        head = f"{prefix}{k} " if with_count else prefix
        run = vals[int(offsets[s]) : int(offsets[e])]
        if with_normals:
            fmt = (head + " ".join(["%d//%d"] * k) + "\n") * (e - s)
            out.append(fmt % tuple(x for x in run for _ in (0, 1)))
            continue
        fmt = (head + " ".join(["%d"] * k) + "\n") * (e - s)
        out.append(fmt % tuple(run))
    return "".join(out)


def _obj_text(value: Any, material: tuple[str, str] | None = None) -> str:
    v, offsets, fv, cm = _faces_of(value)
    parts = ["# written by cgdsl\n"]
    if material is not None:  # (MTL file name, material name)
        parts.append(f"mtllib {material[0]}\nusemtl {material[1]}\n")
    if cm is not None and cm.weights is not None:
        flat = np.column_stack([v, cm.weights]).ravel().tolist()
        parts.append(("v %r %r %r %r\n" * len(v)) % tuple(flat))
    else:
        parts.append(("v %r %r %r\n" * len(v)) % tuple(np.asarray(v, dtype=float).ravel().tolist()))
    normals = value.normals if isinstance(value, Surface) else None
    if normals is not None and len(normals) == len(v):
        # limit normals, one per vertex, referenced as `f a//a b//b ...`
        parts.append(("vn %r %r %r\n" * len(v))
                     % tuple(np.asarray(normals, dtype=float).ravel().tolist()))
        parts.append(_format_faces("f ", offsets, fv, 1, False, with_normals=True))
    else:
        parts.append(_format_faces("f ", offsets, fv, 1, False))
    if cm is not None:
        for (a, b), s in zip(cm.crease_edges.tolist(), cm.crease_sharpness.tolist()):
            parts.append(f"t crease 2/1/0 {a} {b} {SHARPNESS_INFINITE if math.isinf(s) else s!r}\n")
        for i, s in zip(cm.corner_vertices.tolist(), cm.corner_sharpness.tolist()):
            parts.append(f"t corner 1/1/0 {i} {SHARPNESS_INFINITE if math.isinf(s) else s!r}\n")
    return "".join(parts)


def _off_text(value: Any) -> str:
    v, offsets, fv, _ = _faces_of(value)
    head = f"OFF\n{len(v)} {len(offsets) - 1} 0\n"
    verts = ("%r %r %r\n" * len(v)) % tuple(np.asarray(v, dtype=float).ravel().tolist())
    return head + verts + _format_faces("", offsets, fv, 0, True)


def as_float32(coords: np.ndarray, fmt: str) -> np.ndarray:
    """The coordinates as float32 (what STL and glTF store), refusing any that overflow
    it: written as they are, they would be INF in the file."""
    with np.errstate(over="ignore"):
        c32 = np.asarray(coords, dtype=np.float64).astype(np.float32)
    if not np.isfinite(c32).all():
        raise ExportError(
            f"{fmt} stores float32 coordinates (at most {float(np.finfo(np.float32).max):.3g});"
            f" this part reaches {float(np.abs(np.asarray(coords)).max()):.3g}: scale it down"
        )
    return c32


def stl_bytes(vertices: np.ndarray, triangles: np.ndarray, name: str = "part") -> bytes:
    """Binary STL: a fixed 80-byte header (no time stamp) so the bytes are deterministic.

    Facet normals are computed from the float32 coordinates the file stores, so a reader
    that recomputes them (ADMesh does) finds them consistent even on thin triangles, where
    rounding the corners to float32 turns the normal by more than 1e-3.
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    # Rounded per vertex, then gathered: the same float32 corners as rounding each
    # triangle's copy, for a third of the conversions (1 M-triangle booleans).
    with np.errstate(over="ignore"):
        p32 = v.astype(np.float32)[t]
    if not np.isfinite(p32).all():
        as_float32(v[t], "STL")  # raises, naming the largest coordinate
    p = p32.astype(np.float64)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    rec = np.empty(len(p), dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    rec["n"] = n
    rec["v"] = p32
    rec["a"] = 0
    header = f"cgdsl binary STL: {name}".encode("ascii", "replace")[:80].ljust(80, b" ")
    return b"".join((header, struct.pack("<I", len(p)), memoryview(rec).cast("B")))


def write_mesh(
    value: ControlMesh | Surface | Solid,
    path: pathlib.Path | str,
    material: tuple[str, str] | None = None,
) -> dict[str, Any]:
    """Write a control mesh, a surface's refined mesh or a solid as OBJ, OFF or STL.

    OBJ keeps n-gon faces, weights (``v x y z w``) and crease/corner tags; STL is binary
    (faces fan-triangulated). Returns a small report (vertices, faces written).
    ``material`` (OBJ only): (MTL file name, material name) for ``mtllib``/``usemtl``.

    Raises:
        ExportError: unknown extension, a value that is not a mesh, or a failed write.
    """
    path = pathlib.Path(path)
    ext = path.suffix.lower()
    if ext == ".obj":
        data = _obj_text(value, material).encode("ascii")
    elif ext == ".off":
        data = _off_text(value).encode("ascii")
    elif ext == ".stl":
        if isinstance(value, Solid):
            v, t, name = as_triangles(value)
        else:
            v, offsets, fv, _ = _faces_of(value)
            t, name = polygon_faces_to_triangles(offsets, fv, v), "mesh"
        data = stl_bytes(v, t, name)
    else:
        raise ExportError(f"{path}: unknown mesh format '{path.suffix}' (use .obj, .off or .stl)")
    with atomic_writer(path) as f:
        f.write(data)
    v, offsets, _, _ = _faces_of(value)
    return {"format": ext[1:], "vertices": int(len(v)), "faces": int(len(offsets) - 1)}
