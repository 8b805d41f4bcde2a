"""Affine-frame cutting on meshes of any topology (seed section 18.5).

Every corner i of a face (P_1 .. P_n) makes one new point in the affine frame of that
corner (18.5.1)::

    P_i' = P_i + lam_i (P_i-1 - P_i) + mu_i (P_i+1 - P_i)

with two ratios per corner (``lam`` towards the previous vertex of the face, ``mu``
towards the next); the two cuts of each face edge must not cross: mu_i + lam_i+1 < 1.
The new points are connected as in Doo-Sabin: a face per face (NFF), a quad per interior
edge (NEF) and a face per vertex (NVF). That topology is
:func:`cgdsl.kernel.subdivision.dual_split.dual_split` (one implementation for both schemes);
this module
only supplies the weight rule, registered as ``"affine-frame"`` with
:func:`cgdsl.kernel.subdivision.refine.register_rule`, so refinement returns a sparse matrix S
(H x V) and is cached per topology and parameters.

Parameters: ``mu`` (and ``lam``, default ``mu``) are numbers or per-corner arrays (H,)
of the coarse mesh. Later levels inherit: a fine corner takes the ratios of the coarse
corner its vertex came from (so the NFF of a face is cut with the same ratios at every
level, and the exact face limit of :func:`face_limit_points` applies).

Boundary rule for open meshes (a documented choice; the seed treats closed meshes
only). A corner whose outgoing edge v -> w lies on the boundary becomes
``v + mu (w - v)``; one whose incoming edge u -> v does, ``v + lam (u - v)``; one with
both edges on the boundary (a vertex of a single face, a "corner") stays at v. The fine
boundary polygon is then one step of the curve rule (18.1.1) on the coarse boundary
polygon with the same ratios (two points per boundary vertex), except that corner
vertices are kept: each boundary run is a corner-cutting curve of the boundary polygon
alone, independent of the interior, interpolating the corners. It is the rule the
Doo-Sabin module uses for Chaikin ratios.

Theory (single ratio mu = lam, constant):

* the NFF of an n-gon is refined by B = Cir_n(1 - 2 mu, mu, 0, .., 0, mu) (18.5.3),
  whose eigenvalues are 1 - 4 mu sin^2(i pi / n) (the printed 1 - 2 mu sin^2 is a
  typo, KERNEL.md): :func:`nff_eigenvalues`;
* Theorem 18.5.1: for mu in (0, 1/2) the centroid of each face lies on the limit
  surface. For per-corner ratios the face limit is the left fixed vector of the face's
  matrix applied to its points: :func:`face_limit_points` (centroids when lam = mu is
  one number);
* Theorem 18.5.2: quasi-G1 iff 0 < mu <= 1 / (4 sin^2(pi / n) + 1), n the least face
  degree and vertex valence; for quads the end point is excluded (mu < 1/3 strictly,
  KERNEL.md), and quads are always present after one step, so mu < 1/3 always applies:
  :func:`check_affine_frame_g1` warns outside.

Pure numpy/scipy: no lark, trimesh, manifold3d or OCP, no I/O.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from cgdsl.errors import CgdslWarning, GeometryError, ParameterError
from cgdsl.kernel.subdivision.dual_split import dual_split
from cgdsl.kernel.subdivision.nets import check_levels
from cgdsl.kernel.subdivision.refine import (
    DUAL_SIZE,
    RefineResult,
    Tags,
    check_budget,
    coo_to_csr,
    refine,
    register_rule,
)
from cgdsl.kernel.subdivision.topology import Topology

__all__ = [
    "affine_frame_step",
    "affine_frame",
    "affine_frame_g1_bound",
    "check_affine_frame_g1",
    "corner_ratios",
    "face_limit_points",
    "face_limit_normals",
    "nff_eigenvalues",
]

SCHEME = "affine-frame"


def nff_eigenvalues(n: int, mu: float) -> np.ndarray:
    """Eigenvalues 1 - 4 mu sin^2(i pi / n), i = 0..n-1, of B = Cir_n(1-2mu, mu, 0.., mu)."""
    i = np.arange(n)
    return 1.0 - 4.0 * mu * np.sin(i * np.pi / n) ** 2


def affine_frame_g1_bound(n: int) -> float:
    """The bound 1 / (4 sin^2(pi / n) + 1) of (18.5.5) (n = 3: 1/4, n = 4: 1/3)."""
    return 1.0 / (4.0 * np.sin(np.pi / n) ** 2 + 1.0)


def corner_ratios(topology: Topology, spec: Any, name: str, level: int = 0) -> np.ndarray:
    """A number or an (H,) array of per-corner ratios as a checked (H,) float array."""
    H = topology.n_corners
    try:
        arr = np.asarray(spec, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"`{name}` must be a number or one number per face corner") from None
    if arr.ndim == 0:
        arr = np.full(H, float(arr))
    elif arr.shape != (H,):
        raise ParameterError(
            f"`{name}` has {arr.size} values but the mesh at level {level} has {H} face corners"
        )
    bad = np.flatnonzero(~np.isfinite(arr) | (arr <= 0) | (arr >= 1))
    if len(bad):
        h = int(bad[0])
        f = int(topology.corner_face[h])
        raise ParameterError(
            f"affine-frame cutting, level {level}: `{name}` = {arr[h]!r} at corner {h} "
            f"(vertex {int(topology.face_vertices[h])} of face {f}) is outside (0, 1)"
        )
    return arr


def _check_edges(t: Topology, lam: np.ndarray, mu: np.ndarray, level: int) -> None:
    """mu_i + lam_i+1 < 1 on every face edge (the two cuts must not cross)."""
    s = mu + lam[t.corner_next]
    bad = np.flatnonzero(s >= 1)
    if len(bad):
        h = int(bad[0])
        v, w = int(t.face_vertices[h]), int(t.face_vertices[t.corner_next[h]])
        raise ParameterError(
            f"affine-frame cutting, level {level}: the cuts cross on edge ({v}, {w}) of face "
            f"{int(t.corner_face[h])}: mu = {mu[h]:.6g} + lam = {lam[t.corner_next[h]]:.6g} = "
            f"{s[h]:.6g} >= 1 (every face edge needs mu_i + lam_i+1 < 1)"
        )


def affine_frame_step(topology: Topology, tags: Tags, options: dict[str, Any]) -> RefineResult:
    """The registered weight rule: one step of (18.5.1) on :func:`dual_split`.

    Options: ``mu`` (number, default 1/4), ``lam`` (number, default ``mu``), ``level``
    (for messages). Per-corner ratios come in ``tags.extra["mu"]`` / ``["lam"]`` (H,)
    and override the options; the fine tags carry the inherited ratios.
    """
    opts = dict(options)
    level = int(opts.pop("level", 0))
    mu_o = opts.pop("mu", 0.25)
    lam_o = opts.pop("lam", None)
    if opts:
        raise ParameterError(f"affine-frame: unknown option(s) {', '.join(sorted(opts))}")
    for arr, what in ((tags.edge_sharpness, "crease"), (tags.vertex_sharpness, "corner")):
        if arr is not None and np.any(np.asarray(arr) != 0):
            raise ParameterError(
                f"affine-frame cutting has no {what} rule; tag {what}s on a Catmull-Clark cage"
            )
    t = topology
    mu = corner_ratios(t, tags.extra.get("mu", mu_o), "mu", level)
    lam = corner_ratios(t, tags.extra.get("lam", mu if lam_o is None else lam_o), "lam", level)
    _check_edges(t, lam, mu, level)
    V, H = t.n_vertices, t.n_corners
    fv = t.face_vertices
    nxt, prv = t.corner_next, t.corner_prev
    h = np.arange(H, dtype=np.int64)
    out_b = t.corner_twin < 0  # outgoing edge h -> next(h) on the boundary
    in_b = t.corner_twin[prv] < 0  # incoming edge prev(h) -> h on the boundary
    # Boundary rule (module docstring): drop the ratio towards the interior neighbour.
    lam_eff = np.where(out_b, 0.0, lam)
    mu_eff = np.where(in_b, 0.0, mu)
    rows = np.concatenate([h, h, h])
    cols = np.concatenate([fv, fv[prv], fv[nxt]])
    vals = np.concatenate([1.0 - lam_eff - mu_eff, lam_eff, mu_eff])
    keep = vals != 0
    S = coo_to_csr(rows[keep], cols[keep], vals[keep], (H, V))
    fine, maps = dual_split(t)
    # Fine vertex g is coarse corner g: every fine corner inherits its vertex's ratios.
    extra = {}
    if "mu" in tags.extra or "lam" in tags.extra:
        extra = {"mu": mu[fine.face_vertices], "lam": lam[fine.face_vertices]}
    return RefineResult(topology=fine, matrix=S, tags=Tags(extra=extra), maps=maps)


register_rule(SCHEME, affine_frame_step, DUAL_SIZE)


def _level_value(spec: Any, level: int, name: str) -> Any:
    if isinstance(spec, (list, tuple)):
        if level >= len(spec):
            raise ParameterError(
                f"`{name}` gives {len(spec)} per-level values but level {level} needs one"
            )
        return spec[level]
    return spec


def check_affine_frame_g1(topology: Topology, mu: Any, lam: Any = None,
                          level: int | None = None) -> bool:
    """Warn (CgdslWarning) when the ratios leave the quasi-G1 region of Theorem 18.5.2.

    The theorem assumes one constant ratio; per-corner or unequal ratios are checked with
    their largest value (and the warning says so). The region is
    0 < mu <= 1 / (4 sin^2(pi / n) + 1) with n the least face degree and interior vertex
    valence of the mesh, and mu < 1/3 for the quads that every refined mesh contains.

    Returns:
        True when inside (no warning).
    """
    mu_a = np.atleast_1d(np.asarray(mu, dtype=np.float64))
    lam_a = mu_a if lam is None else np.atleast_1d(np.asarray(lam, dtype=np.float64))
    worst = float(max(mu_a.max(), lam_a.max()))
    t = topology
    degrees = [int(t.face_sizes.min())]
    interior_v = ~t.vertex_is_boundary
    if interior_v.any():
        degrees.append(int(t.vertex_valence[interior_v].min()))
    n = max(3, min(degrees))
    bound = affine_frame_g1_bound(n)
    eps = 1e-12  # so that ratios typed as 1/4 or 1/3 count as lying on the bound
    inside = worst <= bound + eps and worst < 1.0 / 3.0 - eps
    if inside:
        return True
    at = "" if level is None else f" at level {level}"
    several = mu_a.size > 1 or lam_a.size > 1 or (lam is not None and not np.allclose(lam_a, mu_a))
    how = " (largest of the per-corner ratios; the theorem assumes one ratio)" if several else ""
    if n == 4 or bound >= 1.0 / 3.0:
        region = "mu < 1/3 (quads: the end point 1/3 is not quasi-G1)"
    else:
        region = f"mu <= 1/(4 sin^2(pi/{n}) + 1) = {bound:.6g}"
    warnings.warn(
        f"affine-frame cutting{at}: mu = {worst:.6g}{how} is outside the quasi-G1 region of "
        f"Theorem 18.5.2 (least face degree / vertex valence n = {n}): {region}; the "
        "surface may have creases at face centres",
        CgdslWarning,
        stacklevel=2,
    )
    return False


def affine_frame(
    topology: Topology,
    points: np.ndarray,
    mu: Any = 0.25,
    lam: Any = None,
    levels: int = 1,
    check: bool = True,
) -> tuple[Topology, np.ndarray, list[Any]]:
    """Refine a mesh ``levels`` times by affine-frame cutting.

    Args:
        topology: the coarse mesh topology (any face degrees; open or closed).
        points: (V, d) vertex positions (d = 3, or 4 for homogeneous points).
        mu, lam: ratios: numbers, per-corner (H,) arrays of the coarse mesh (inherited by
            later levels), or one such value per level (a list). ``lam`` defaults to ``mu``.
        levels: number of steps (budget-checked before allocating).
        check: warn outside Theorem 18.5.2's region and where lam + mu >= 1 at a corner
            (the new point leaves the corner's triangle).

    Returns:
        (fine topology, fine points, the per-level matrices S).

    Raises:
        ParameterError: ratios outside (0, 1), crossing cuts (naming level, face, edge and
            values), bad levels. GeometryError: non-finite points. BudgetError: too many
            levels for the memory budget.
    """
    levels = check_levels(levels)
    X = np.asarray(points, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] != topology.n_vertices:
        raise GeometryError(
            f"{X.shape[0] if X.ndim else 0} points given for a mesh of {topology.n_vertices} "
            "vertices"
        )
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if len(bad):
        raise GeometryError(f"vertex {int(bad[0])} is not finite: {X[bad[0]].tolist()}")
    check_budget(topology, SCHEME, levels)
    mats = []
    t = topology
    inherited: Tags | None = None
    for lv in range(levels):
        mu_l = _level_value(mu, lv, "mu")
        lam_l = _level_value(lam, lv, "lam")
        scalar = np.ndim(mu_l) == 0 and (lam_l is None or np.ndim(lam_l) == 0)
        per_level_list = isinstance(mu, (list, tuple)) or isinstance(lam, (list, tuple))
        if scalar:
            tags, opts = Tags(), {"mu": float(mu_l)}
            if lam_l is not None:
                opts["lam"] = float(lam_l)
        elif lv == 0 or per_level_list:
            m = corner_ratios(t, mu_l, "mu", lv)
            lm = m if lam_l is None else corner_ratios(t, lam_l, "lam", lv)
            tags, opts = Tags(extra={"mu": m, "lam": lm}), {}
        else:
            assert inherited is not None
            tags, opts = inherited, {}
        if lv == 0:
            # Validate before warning, so bad ratios are an error, not a warning first.
            m0 = tags.extra.get("mu", opts.get("mu"))
            l0 = tags.extra.get("lam", opts.get("lam", m0))
            m_arr = corner_ratios(t, m0, "mu", 0)
            l_arr = corner_ratios(t, l0, "lam", 0)
            _check_edges(t, l_arr, m_arr, 0)
            if check:
                if np.any(l_arr + m_arr >= 1):
                    warnings.warn(
                        "affine-frame cutting: lam + mu >= 1 at some corner: the new point "
                        "leaves the corner's triangle (Theorem 18.5.1 needs mu < 1/2)",
                        CgdslWarning,
                        stacklevel=2,
                    )
                check_affine_frame_g1(t, m0, l0, level=0)
        step = refine(t, SCHEME, tags, level=lv, **opts)
        mats.append(step.matrix)
        X = step.matrix @ X
        t = step.topology
        inherited = step.tags
    return t, X, mats


def _face_generators(t: Topology, faces: np.ndarray, lam: np.ndarray, mu: np.ndarray,
                     n: int) -> np.ndarray:
    """(k, n, n) B_f - I for the NFF matrices B_f of the given faces of degree n (rows:
    new corner points), built from the ratios themselves: forming B_f and subtracting I
    loses ratios below the float spacing of 1 (mu = 1e-45 gave a zero diagonal and a
    singular system)."""
    base = t.face_offsets[faces][:, None] + np.arange(n)[None, :]  # (k, n) corner ids
    k = len(faces)
    D = np.zeros((k, n, n))
    idx = np.arange(n)
    lm, mm = lam[base], mu[base]
    D[:, idx, idx] = -(lm + mm)
    D[:, idx, (idx - 1) % n] += lm
    D[:, idx, (idx + 1) % n] += mm
    return D


def _fixed_vectors(D: np.ndarray) -> np.ndarray:
    """(k, n) left fixed vectors w (w B = w, sum 1) of face matrices given as D = B - I.

    The GTH elimination (Grassmann, Taksar and Heyman) of the chain around each face:
    it reads only the off-diagonal ratios and never subtracts, so every weight keeps its
    relative accuracy however small or unequal the ratios are (a plain solve of
    (B^T - I) w = 0 lost 5e-4 of the answer with ratios from 1e-30 to 0.4). Each face
    is scaled to unit size first, so ratios near the float minimum stay normal numbers.
    """
    k, n, _ = D.shape
    A = D.copy()
    idx = np.arange(n)
    A[:, idx, idx] = 0.0
    with np.errstate(all="ignore"):
        A /= A.max(axis=(1, 2))[:, None, None]
        for m in range(n - 1, 0, -1):
            total = A[:, m, :m].sum(axis=1)
            A[:, :m, m] /= total[:, None]
            A[:, :m, :m] += A[:, :m, m, None] * A[:, m, None, :m]
        w = np.zeros((k, n))
        w[:, 0] = 1.0
        for m in range(1, n):
            w[:, m] = np.einsum("ki,ki->k", w[:, :m], A[:, :m, m])
        return w / w.sum(axis=1, keepdims=True)


def face_limit_points(topology: Topology, points: np.ndarray, mu: Any = 0.25,
                      lam: Any = None) -> np.ndarray:
    """Exact limit point of every face (Theorem 18.5.1 and its per-corner extension).

    The NFF of face f is refined at every level by the same n x n matrix B_f (the
    ratios are inherited), so it shrinks to w_f . P_f, w_f the left eigenvector of B_f
    for the eigenvalue 1 normalised to sum 1. For one ratio mu = lam, B_f is the
    circulant (18.5.3), w_f = (1/n, .., 1/n), and the limit is the face centroid
    (Theorem 18.5.1, mu in (0, 1/2)). Faces with a boundary edge follow the boundary
    rule and are not covered (NaN rows).

    Returns:
        (F, d) limit points.
    """
    t = topology
    X = np.asarray(points, dtype=np.float64)
    mu_a = corner_ratios(t, mu, "mu")
    lam_a = mu_a if lam is None else corner_ratios(t, lam, "lam")
    _check_edges(t, lam_a, mu_a, 0)
    if np.any(lam_a + mu_a >= 1):
        raise ParameterError(
            "face limit points need lam + mu < 1 at every corner (Theorem 18.5.1: mu < 1/2)"
        )
    out = np.full((t.n_faces, X.shape[1]), np.nan)
    touches = np.zeros(t.n_faces, dtype=bool)
    touches[t.corner_face[t.corner_twin < 0]] = True
    sizes = t.face_sizes
    for n in np.unique(sizes):  # one batch per face degree, not per face
        faces = np.flatnonzero((sizes == n) & ~touches)
        if not len(faces):
            continue
        n = int(n)
        w = _fixed_vectors(_face_generators(t, faces, lam_a, mu_a, n))
        if not (np.isfinite(w).all() and (w >= 0).all()):
            raise GeometryError(
                f"face limit points: the fixed vectors of the face matrices of degree {n} "
                "are not representable in floating point for these ratios (they differ "
                "by too many orders of magnitude around a face); use ratios closer to "
                "each other"
            )
        base = t.face_offsets[faces][:, None] + np.arange(n)[None, :]
        out[faces] = np.einsum("kn,knd->kd", w, X[t.face_vertices[base]])
    return out


def face_limit_normals(topology: Topology, points: np.ndarray, mu: float = 0.25) -> np.ndarray:
    """Unit normal of the limit surface at each face centroid, for one ratio mu.

    The NFF points approach the centroid as lam_1^k (a cos(2 pi j/n) + b sin(2 pi j/n))
    with lam_1 = 1 - 4 mu sin^2(pi/n) the subdominant eigenvalue of (18.5.3), so the
    shrinking faces (and, inside the G1 region, their neighbours) tend to the plane of
    a = sum_j cos(2 pi j/n) P_j and b = sum_j sin(2 pi j/n) P_j; the normal is
    a x b / |a x b| (for a quad it is the normal of Theorem 18.4.4 with all ratios mu).
    For non-quads the theorem asks for planar faces. Faces with a boundary edge: NaN.

    Returns:
        (F, 3) unit normals.
    """
    t = topology
    X = np.asarray(points, dtype=np.float64)
    if X.shape[1] != 3:
        raise GeometryError("limit normals need 3D points")
    mu_v = float(mu)
    if not 0 < mu_v < 0.5:
        raise ParameterError(f"face limit normals need mu in (0, 1/2), got {mu_v}")
    check_affine_frame_g1(t, mu_v)
    X = X / (float(np.abs(X).max()) or 1.0)  # directions only: unit size avoids overflow
    out = np.full((t.n_faces, 3), np.nan)
    touches = np.zeros(t.n_faces, dtype=bool)
    touches[t.corner_face[t.corner_twin < 0]] = True
    sizes = t.face_sizes
    for n in np.unique(sizes):
        faces = np.flatnonzero((sizes == n) & ~touches)
        if not len(faces):
            continue
        n = int(n)
        base = t.face_offsets[faces][:, None] + np.arange(n)[None, :]
        P = X[t.face_vertices[base]]  # (k, n, 3)
        ang = 2.0 * np.pi * np.arange(n) / n
        a = np.einsum("n,knd->kd", np.cos(ang), P)
        b = np.einsum("n,knd->kd", np.sin(ang), P)
        nrm = np.cross(a, b)
        ln = np.linalg.norm(nrm, axis=1)
        bad = np.flatnonzero(ln <= 1e-300)
        if len(bad):
            raise GeometryError(f"face {int(faces[bad[0]])} is degenerate: no limit tangent plane")
        out[faces] = nrm / ln[:, None]
    return out
