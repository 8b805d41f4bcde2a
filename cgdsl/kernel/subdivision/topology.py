"""Mesh topology as integer arrays (no coordinates), after OpenSubdiv's Vtr::Level.

A mesh of F faces of any degree is stored in CSR form: ``face_offsets`` (F+1,) and
``face_vertices`` (H,), H the number of face corners. Corner ``h`` of face ``f`` is
also the half-edge that leaves ``face_vertices[h]`` towards the next corner of ``f``
(faces are listed counter-clockwise seen from outside). Everything else is derived
once, vectorized, and stored as read-only arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from cgdsl.errors import GeometryError, TopologyError
from cgdsl.kernel.arrays import read_only

__all__ = [
    "LazyTopology",
    "Topology",
    "check_face_areas",
    "face_fan_areas",
    "topology_from_faces",
]


@dataclass(frozen=True, eq=False)
class Topology:
    """Pure topology of a polygon mesh.

    Attributes:
        n_vertices: number of vertices V (every one used by some face).
        face_offsets: (F+1,) int64; face f owns corners face_offsets[f]:face_offsets[f+1].
        face_vertices: (H,) int64; vertex at each corner.
        corner_face: (H,) int64; face of each corner.
        corner_next: (H,) int64; next corner of the same face (CCW).
        corner_prev: (H,) int64; previous corner of the same face.
        corner_twin: (H,) int64; the opposite half-edge, -1 on a boundary.
        corner_edge: (H,) int64; undirected edge of half-edge h (from corner h to next).
        edges: (E, 2) int64; edge end points, edges[:, 0] < edges[:, 1].
        edge_corners: (E, 2) int64; the one or two half-edges of each edge, -1 if none.
            edge_corners[e, 0] is the half-edge that runs edges[e,0] -> edges[e,1] if it
            exists, else the other one.
    """

    n_vertices: int
    face_offsets: np.ndarray
    face_vertices: np.ndarray
    corner_face: np.ndarray
    corner_next: np.ndarray
    corner_prev: np.ndarray
    corner_twin: np.ndarray
    corner_edge: np.ndarray
    edges: np.ndarray
    edge_corners: np.ndarray

    @property
    def n_faces(self) -> int:
        return len(self.face_offsets) - 1

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def n_corners(self) -> int:
        return len(self.face_vertices)

    @cached_property
    def face_sizes(self) -> np.ndarray:
        """(F,) degree of each face."""
        return read_only(np.diff(self.face_offsets))

    @cached_property
    def edge_is_boundary(self) -> np.ndarray:
        """(E,) bool; True where the edge has a single face."""
        return read_only(self.edge_corners[:, 1] < 0)

    @cached_property
    def vertex_valence(self) -> np.ndarray:
        """(V,) number of edges at each vertex."""
        return read_only(np.bincount(self.edges.ravel(), minlength=self.n_vertices))

    @cached_property
    def vertex_face_count(self) -> np.ndarray:
        """(V,) number of faces at each vertex."""
        return read_only(np.bincount(self.face_vertices, minlength=self.n_vertices))

    @cached_property
    def vertex_is_boundary(self) -> np.ndarray:
        """(V,) bool; True where a boundary edge meets the vertex."""
        b = np.zeros(self.n_vertices, dtype=bool)
        if self.is_closed:  # (a lazily built fine level then need not build its edges)
            return read_only(b)
        b[self.edges[self.edge_is_boundary].ravel()] = True
        return read_only(b)

    @property
    def is_closed(self) -> bool:
        return not bool(self.edge_is_boundary.any())

    def euler_characteristic(self) -> int:
        return self.n_vertices - self.n_edges + self.n_faces

    def faces(self) -> list[list[int]]:
        """Faces as Python lists (for I/O and tests, not hot paths)."""
        o = self.face_offsets
        fv = self.face_vertices.tolist()
        return [fv[o[f] : o[f + 1]] for f in range(self.n_faces)]

    def edge_index(self, pairs: np.ndarray) -> np.ndarray:
        """Edge ids of vertex pairs (k, 2), either order; -1 where no such edge."""
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        lo = np.minimum(pairs[:, 0], pairs[:, 1])
        hi = np.maximum(pairs[:, 0], pairs[:, 1])
        key = lo * self.n_vertices + hi
        ekey = self.edges[:, 0] * self.n_vertices + self.edges[:, 1]
        pos = np.searchsorted(ekey, key)  # edges are sorted by key
        pos = np.minimum(pos, len(ekey) - 1)
        ok = (ekey[pos] == key) & (pairs.min(axis=1) >= 0) & (pairs.max(axis=1) < self.n_vertices)
        return np.where(ok, pos, -1)


def lazy_field(name: str) -> property:
    """A Topology field built on first read by its group in ``type(self)._groups``."""

    def get(self: Topology) -> np.ndarray:
        store = self.__dict__
        if name not in store:
            groups = type(self)._groups  # type: ignore[attr-defined]
            store.update(groups[name](store["_source"]))
            if all(n in store for n in groups):
                del store["_source"]  # every array built: let the coarse level go
        return store[name]

    return property(get, doc=f"See :class:`Topology` ({name}); computed on first use.")


class LazyTopology(Topology):
    """A :class:`Topology` whose arrays are built group by group on first read.

    The base of the split topologies (:mod:`.quad_split`, :mod:`.dual_split`): a
    subclass sets ``_groups`` (field name -> function of ``source`` returning a dict of
    fields, the one asked for among them) and passes the counts, known without building
    anything, to ``__init__``. ``source`` is dropped once every field is built.
    """

    _groups: dict[str, Callable[[Any], dict[str, np.ndarray]]]

    def __init__(  # noqa: D107 - frozen base: write the dict
        self, source: Any, n_vertices: int, counts: tuple[int, int, int], closed: bool
    ):
        d = self.__dict__
        d["n_vertices"] = n_vertices
        d["_source"] = source
        d["_counts"] = counts  # (n_edges, n_faces, n_corners)
        d["_closed"] = closed

    @property
    def n_edges(self) -> int:
        return self.__dict__["_counts"][0]

    @property
    def n_faces(self) -> int:
        return self.__dict__["_counts"][1]

    @property
    def n_corners(self) -> int:
        return self.__dict__["_counts"][2]

    @property
    def is_closed(self) -> bool:
        return self.__dict__["_closed"]

    face_offsets = lazy_field("face_offsets")  # type: ignore[assignment]
    face_vertices = lazy_field("face_vertices")  # type: ignore[assignment]
    corner_face = lazy_field("corner_face")  # type: ignore[assignment]
    corner_next = lazy_field("corner_next")  # type: ignore[assignment]
    corner_prev = lazy_field("corner_prev")  # type: ignore[assignment]
    corner_twin = lazy_field("corner_twin")  # type: ignore[assignment]
    corner_edge = lazy_field("corner_edge")  # type: ignore[assignment]
    edges = lazy_field("edges")  # type: ignore[assignment]
    edge_corners = lazy_field("edge_corners")  # type: ignore[assignment]


def topology_from_faces(
    face_offsets: np.ndarray | None = None,
    face_vertices: np.ndarray | None = None,
    *,
    faces: list[list[int]] | None = None,
    n_vertices: int | None = None,
    allow_isolated: bool = False,
) -> Topology:
    """Build and validate a :class:`Topology`.

    Give either ``faces`` (a list of index lists) or the CSR pair. ``n_vertices``
    defaults to ``max index + 1``.

    Raises:
        TopologyError: naming the first broken invariant and where: index out of range,
            face with fewer than 3 corners or a repeated vertex, non-manifold edge (more
            than two faces), inconsistent orientation (an edge used twice in the same
            direction), non-manifold vertex (faces around it form several fans),
            isolated vertex (unless ``allow_isolated``).
    """
    if faces is not None:
        sizes = np.fromiter((len(f) for f in faces), dtype=np.int64, count=len(faces))
        face_offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        try:
            # read as floats first: int() truncated 0.5 silently and overflowed on INF
            flat = (
                np.fromiter((i for f in faces for i in f), dtype=np.float64)
                if len(faces)
                else np.zeros(0)
            )
        except (TypeError, ValueError) as exc:
            raise TopologyError(f"face indices must be integers ({exc})") from None
        whole = np.isfinite(flat) & (flat == np.round(flat)) & (np.abs(flat) < 2.0**62)
        if not whole.all():
            k = int(np.flatnonzero(~whole)[0])
            face = int(np.searchsorted(face_offsets, k, side="right")) - 1
            raise TopologyError(
                f"face {face} has the index {flat[k]:g}; face indices must be whole numbers"
            )
        face_vertices = flat.astype(np.int64)
    assert face_offsets is not None and face_vertices is not None
    face_offsets = np.asarray(face_offsets, dtype=np.int64)
    face_vertices = np.asarray(face_vertices, dtype=np.int64)
    F = len(face_offsets) - 1
    if F < 1:
        raise TopologyError("a mesh needs at least one face")
    sizes = np.diff(face_offsets)
    bad = np.flatnonzero(sizes < 3)
    if len(bad):
        raise TopologyError(f"face {bad[0]} has {sizes[bad[0]]} vertices; a face needs at least 3")
    H = len(face_vertices)
    if n_vertices is None:
        n_vertices = int(face_vertices.max()) + 1 if H else 0
    bad = np.flatnonzero((face_vertices < 0) | (face_vertices >= n_vertices))
    if len(bad):
        f = int(np.searchsorted(face_offsets, bad[0], side="right") - 1)
        raise TopologyError(
            f"face {f} uses vertex index {face_vertices[bad[0]]}, out of range 0..{n_vertices - 1}"
        )
    corner_face = np.repeat(np.arange(F, dtype=np.int64), sizes)
    idx = np.arange(H, dtype=np.int64)
    start = face_offsets[corner_face]
    corner_next = np.where(idx + 1 == face_offsets[corner_face + 1], start, idx + 1)
    corner_prev = np.empty_like(corner_next)
    corner_prev[corner_next] = idx
    v0 = face_vertices
    v1 = face_vertices[corner_next]

    # Repeated vertex inside a face: sort (face, vertex) pairs and look for equal neighbours.
    fkey = corner_face * n_vertices + v0
    fs = np.sort(fkey)
    dup = np.flatnonzero(fs[1:] == fs[:-1])
    if len(dup):
        f = int(fs[dup[0]] // n_vertices)
        v = int(fs[dup[0]] % n_vertices)
        raise TopologyError(f"face {f} is degenerate: vertex {v} repeats")

    # Undirected half-edge keys, sorted once: a group of more than two half-edges is a
    # non-manifold edge; a group of two running the same direction is two faces with
    # opposite orientation.
    lo = np.minimum(v0, v1)
    hi = np.maximum(v0, v1)
    ukey = lo * n_vertices + hi
    uorder = np.argsort(ukey, kind="stable")
    us = ukey[uorder]
    new = np.concatenate([[True], us[1:] != us[:-1]])
    group_start = np.flatnonzero(new)
    counts = np.diff(np.concatenate([group_start, [H]]))
    if (counts > 2).any():
        g = int(np.flatnonzero(counts > 2)[0])
        hs = uorder[group_start[g] : group_start[g] + counts[g]]
        a, b = int(lo[hs[0]]), int(hi[hs[0]])
        raise TopologyError(
            f"non-manifold edge ({a}, {b}): shared by {counts[g]} faces "
            f"({', '.join(str(int(corner_face[h])) for h in hs)})"
        )
    first = uorder[group_start]
    second = np.where(counts == 2, uorder[np.minimum(group_start + 1, H - 1)], -1)
    same_way = np.flatnonzero((second >= 0) & (v0[first] == v0[np.maximum(second, 0)]))
    if len(same_way):
        # report the smallest directed edge (v0, v1), as a sort of directed keys would
        g = same_way[np.argmin(v0[first[same_way]] * n_vertices + v1[first[same_way]])]
        h1, h2 = min(first[g], second[g]), max(first[g], second[g])
        raise TopologyError(
            f"inconsistent orientation: faces {int(corner_face[h1])} and {int(corner_face[h2])} "
            f"both run edge {int(v0[h1])} -> {int(v1[h1])} in the same direction"
        )
    E = len(group_start)
    corner_edge = np.empty(H, dtype=np.int64)
    corner_edge[uorder] = np.repeat(np.arange(E, dtype=np.int64), counts)
    edges = np.stack([lo[first], hi[first]], axis=1)
    # Put the half-edge running edges[e,0] -> edges[e,1] first where it exists.
    swap = (second >= 0) & (v0[first] != edges[:, 0])
    edge_corners = np.stack([np.where(swap, second, first), np.where(swap, first, second)], axis=1)
    corner_twin = np.full(H, -1, dtype=np.int64)
    both = second >= 0
    corner_twin[first[both]] = second[both]
    corner_twin[second[both]] = first[both]

    used = np.zeros(n_vertices, dtype=bool)
    used[v0] = True
    if not allow_isolated and not used.all():
        raise TopologyError(f"vertex {int(np.flatnonzero(~used)[0])} is isolated (in no face)")

    # Non-manifold vertex: the corners around a vertex must form one fan. Corner h at v
    # and corner twin(prev(h)) (the next face around v) belong to the same fan; count
    # connected components of that relation per vertex.
    t = corner_twin[corner_prev]
    link = t >= 0
    g = sp.coo_matrix((np.ones(int(link.sum())), (idx[link], t[link])), shape=(H, H))
    n_comp, comp = connected_components(g, directed=False)
    # links join corners of one vertex only, so each fan (component) has a single vertex:
    # counting components per vertex needs no sort
    comp_vertex = np.empty(n_comp, dtype=np.int64)
    comp_vertex[comp] = v0
    fans = np.bincount(comp_vertex, minlength=n_vertices)
    badv = np.flatnonzero(fans > 1)
    if len(badv):
        raise TopologyError(
            f"non-manifold vertex {int(badv[0])}: its faces form {int(fans[badv[0]])} "
            "separate fans"
        )
    return Topology(
        n_vertices=int(n_vertices),
        face_offsets=read_only(face_offsets.copy()),
        face_vertices=read_only(face_vertices.copy()),
        corner_face=read_only(corner_face),
        corner_next=read_only(corner_next),
        corner_prev=read_only(corner_prev),
        corner_twin=read_only(corner_twin),
        corner_edge=read_only(corner_edge),
        edges=read_only(edges),
        edge_corners=read_only(edge_corners),
    )


def face_fan_areas(positions: np.ndarray, topology: Topology) -> np.ndarray:
    """(F,) area of each face's triangle fan about its vertex centroid.

    For a planar convex face this is its area. Unlike the vector area it is never zero
    for a non-planar or self-overlapping face that has some extent: it vanishes exactly
    when every vertex of the face lies on one line (or they all coincide), which is the
    degenerate case. ``positions`` is (V, 3) (or (V, 4) homogeneous: the first three
    columns are used, which keeps the test scale-free in w).
    """
    p = np.asarray(positions, dtype=np.float64)[:, :3]
    f = topology.corner_face
    sizes = np.diff(topology.face_offsets)
    pc = p[topology.face_vertices]
    centroid = np.add.reduceat(pc, topology.face_offsets[:-1], axis=0) / sizes[:, None]
    a = pc - centroid[f]
    b = pc[topology.corner_next] - centroid[f]
    tri = 0.5 * np.linalg.norm(np.cross(a, b), axis=1)
    return np.bincount(f, weights=tri, minlength=topology.n_faces)


def check_face_areas(positions: np.ndarray, topology: Topology, rel: float = 1e-12) -> None:
    """Refuse faces of (numerically) zero area.

    A face is degenerate when its fan area (:func:`face_fan_areas`) is at most
    ``rel * d**2``, d the diagonal of the bounding box of ``positions``: the criterion is
    relative to the part's size, so it does not depend on units, and 1e-12 lies four
    orders above the rounding of the cross products (~1e-16 d**2) while a real face
    smaller than that would be a millionth of the part across in both directions.
    Planar n-gons (a subdivision cage's flat faces) pass; only collinear ones fail.

    Raises:
        GeometryError: naming the first degenerate face, its area and the bound.
    """
    p = np.asarray(positions, dtype=np.float64)[:, :3]
    if len(p) == 0:
        return
    diag2 = float(np.sum((p.max(axis=0) - p.min(axis=0)) ** 2))
    area = face_fan_areas(p, topology)
    bad = np.flatnonzero(~(area > rel * diag2))
    if len(bad):
        f = int(bad[0])
        o = topology.face_offsets
        verts = ", ".join(str(int(v)) for v in topology.face_vertices[o[f] : o[f + 1]])
        raise GeometryError(
            f"face {f} has zero area ({area[f]:.3g}): its vertices {verts} are collinear "
            f"or coincide; a face needs an area > {rel:g} * (bounding-box diagonal)^2"
        )
