"""G1 gaps along the boundaries of fitted patches: the angle between the normals of the
two faces that meet on a side.

The fitters (:mod:`.fitting`, :mod:`.doo_sabin`) fit one patch per quad domain of a base
mesh, with one boundary curve per domain edge shared by the two domains on it
(:func:`domain_sides` says which edge each side uses and in which direction). Where both
domains on an edge are fitted, :func:`normal_gap` evaluates the two patches at the same
points of their shared curve and measures the angle between their normals directly,
densely near the ends (the angle peaks within a few percent of an extraordinary corner).
Where the neighbour is an exact patch, i.e. the true limit, the angle is the one between
the fitted normal and the exact limit normal (sampled on the regular cells along that side).

Pure numpy; imports only :mod:`.projection` (patch evaluation). Must not import
:mod:`.fitting` (which imports this module).
"""

from __future__ import annotations

import numpy as np

from cgdsl.kernel.patches.projection import patch_frames

__all__ = ["domain_sides", "side_parameters", "normal_gap"]

#: Side s of a quad domain runs between these corners (corner at s = 0, corner at s = 1):
#: v = 0, u = 1, v = 1, u = 0.
SIDE_CORNERS = ((0, 1), (1, 2), (3, 2), (0, 3))


def domain_sides(base_t, irr: np.ndarray, edge_alias=None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per side 0..3: (edge id (k,), reversed (k,)) of the domains ``irr`` (quads of
    ``base_t``). ``reversed`` is true where the side's own parameter runs from
    ``edges[e, 1]`` to ``edges[e, 0]``. ``edge_alias`` = (root (E,), flip (E,)) maps
    edges that share one curve onto one id (see ``fitting.fit_domains``)."""
    fv, off = base_t.face_vertices, base_t.face_offsets
    sides = []
    for c0, c1 in SIDE_CORNERS:
        a = fv[off[irr] + c0]
        b = fv[off[irr] + c1]
        e = base_t.edge_index(np.stack([a, b], 1))
        rv = a != base_t.edges[e, 0]
        if edge_alias is not None:
            e, rv = edge_alias[0][e], rv ^ edge_alias[1][e]
        sides.append((e, rv))
    return sides


def side_parameters(side: int, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) of the points at the side's own parameter ``s``."""
    s = np.asarray(s, dtype=float)
    zero, one = np.zeros_like(s), np.ones_like(s)
    return [(s, zero), (one, s), (s, one), (zero, s)][side]


def _edge_samples() -> np.ndarray:
    """Edge parameters: 64 even steps plus points geometrically close to both ends."""
    near = 2.0 ** -np.arange(7, 15)
    t = np.concatenate([np.linspace(0.0, 1.0, 65), near, 1.0 - near])
    return np.unique(t)


def _unit_normals(patch, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    _, su, sv = patch_frames(patch, u, v)
    n = np.cross(su, sv)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ln > 0, n / ln, np.nan)


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.clip(np.abs(np.einsum("kd,kd->k", a, b)), 0.0, 1.0)
    ang = np.degrees(np.arccos(c))
    return ang[np.isfinite(ang)]


def normal_gap(fitted, sides, truth, creases=None) -> float:
    """Largest normal angle in degrees between neighbouring faces along the sides of the
    fitted patches ``fitted`` (domain [0, 1]^2, ``sides`` from :func:`domain_sides`).

    Sides shared by two fitted patches: both patches' normals at the same points of the
    shared curve. Other sides (the neighbour is exact, or there is none): the fitted
    normal against ``truth`` = (domain, U, V, exact unit normal) on that side, None
    when there are no such samples. Degenerate normals (a collapsed patch corner) are
    skipped, and so are the edges in ``creases`` (ids as in ``sides``: infinitely sharp
    creases, where the surface has a real corner)."""
    k = len(fitted)
    if k == 0:
        return 0.0
    skip = set() if creases is None else {int(e) for e in np.asarray(creases).ravel()}
    owners: dict[int, list[tuple[int, int, bool]]] = {}
    for side, (e, rv) in enumerate(sides):
        for d in range(k):
            owners.setdefault(int(e[d]), []).append((d, side, bool(rv[d])))
    t = _edge_samples()
    worst = 0.0
    paired = np.zeros((k, 4), dtype=bool)
    for edge, users in owners.items():
        if len(users) != 2 or edge in skip:
            continue
        normals = []
        for d, side, rv in users:
            paired[d, side] = True
            u, v = side_parameters(side, 1.0 - t if rv else t)
            normals.append(_unit_normals(fitted[d], u, v))
        ang = _angles_deg(normals[0], normals[1])
        if len(ang):
            worst = max(worst, float(ang.max()))
    if truth is None:
        return worst
    dom, U, V, nrm = truth
    on = np.stack([V == 0.0, U == 1.0, V == 1.0, U == 0.0], axis=1)
    # a sample on a side that is checked pairwise is not compared with the truth
    keep = ~(on & paired[dom]).any(axis=1) & on.any(axis=1)
    for d in np.unique(dom[keep]):
        m = keep & (dom == d)
        ang = _angles_deg(_unit_normals(fitted[int(d)], U[m], V[m]), nrm[m])
        if len(ang):
            worst = max(worst, float(ang.max()))
    return worst
