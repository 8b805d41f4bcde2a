"""Exact STEP of Doo-Sabin surfaces with extraordinary points (cgdsl.geometry.step_exact).

The files are read back with OCCT and compared with facts computed here independently of
the fitter: Doo-Sabin face centroids after several levels of refinement
(cgdsl.kernel.subdivision.refine
directly; every face centroid of a closed Doo-Sabin mesh is a limit point), and the volume
of the polyhedron through those limit points (the dual of the fine mesh).
"""

from __future__ import annotations

import numpy as np
import pytest
from step_readback import (
    CUBE_F,
    CUBE_V,
    PRISM_F,
    PRISM_V,
    distances,
    mesh_volume_area,
    read_faces,
    torus_cage,
    volume,
)

from cgdsl.geometry.step_exact import export_step
from cgdsl.kernel.subdivision.refine import refine_levels
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Surface

pytest.importorskip("OCP")



def box_cage_2x2():
    """A box cage with each side split into 2x2 quads (8 valence-3 corners, the other
    vertices valence 4, as box_cage with divisions): the topology of one Catmull-Clark
    step of the cube, its points pushed back onto the box."""
    (st,) = refine_levels(topology_from_faces(faces=CUBE_F), "catmull-clark", 1)
    X = st.matrix @ (CUBE_V / 10)
    X = X / np.abs(X).max(axis=1, keepdims=True)
    return X * np.array([12.0, 9.0, 7.0]), st.topology.faces()


def ds_surface(P, faces):
    cage = ControlMesh(vertices=np.asarray(P, float), topology=topology_from_faces(faces=faces))
    return Surface(cage=cage, scheme="doo-sabin", levels=0, options={}, mesh=cage)


def refined(P, faces, levels):
    """(fine points, fine faces) after ``levels`` Doo-Sabin steps."""
    steps = refine_levels(topology_from_faces(faces=faces), "doo-sabin", levels)
    X = np.asarray(P, float)
    for s in steps:
        X = s.matrix @ X
    return X, steps[-1].topology.faces()


def centroids(X, faces):
    return np.array([X[f].mean(axis=0) for f in faces])


def dual_polyhedron(X, faces):
    """Limit points (face centroids) and the dual faces (ring of faces round each
    vertex, counter-clockwise), found here from the half-edges with plain dicts."""
    cent = centroids(X, faces)
    face_of = {}  # half-edge (a, b) -> face holding it
    for fi, f in enumerate(faces):
        for k in range(len(f)):
            face_of[(f[k], f[(k + 1) % len(f)])] = fi
    prev_of = {}  # (face, vertex) -> the vertex before it in that face
    for fi, f in enumerate(faces):
        for k in range(len(f)):
            prev_of[(fi, f[k])] = f[k - 1]
    rings = {}
    for (a, _), fi in face_of.items():
        if a in rings:
            continue
        ring, cur = [], fi
        while True:
            ring.append(cur)
            u = prev_of[(cur, a)]  # edge u -> a in cur; its twin a -> u is in the next face
            cur = face_of[(a, u)]
            if cur == fi:
                break
        rings[a] = ring
    return cent, list(rings.values())


@pytest.mark.parametrize(
    "name,P,faces,n_fitted",
    [("cube", CUBE_V, CUBE_F, 24), ("prism", PRISM_V, PRISM_F, 30), ("box", None, None, 24)],
)
def test_extraordinary_doo_sabin_cages_give_valid_solids_within_tol(
    tmp_path, name, P, faces, n_fitted
):
    if P is None:
        P, faces = box_cage_2x2()
    path = tmp_path / f"{name}.step"
    rep = export_step(ds_surface(P, faces), path, {})
    tol = rep["tol"]
    assert rep["closed"] and rep["valid"] and 0 < rep["max_deviation"] <= tol
    assert rep["faces_fitted"] == n_fitted
    assert (rep["faces_exact"] > 0) == (name == "box")  # the box has regular regions
    assert any("Doo-Sabin" in n for n in rep["notes"])
    shape, solids, surfaces, kinds = read_faces(path)
    assert solids == 1 and all(kinds) and len(surfaces) == rep["faces"]
    # Independent limit points: face centroids five levels down (a random sample, the
    # n-gon centroids of the first level, which are the extraordinary points, and the
    # limit points nearest to them, where a fit is hardest).
    X5, fine5 = refined(P, faces, 5)
    c5 = centroids(X5, fine5)
    X1, fine1 = refined(P, faces, 1)
    ngons = np.array([c for c, f in zip(centroids(X1, fine1), fine1) if len(f) != 4])
    near = np.concatenate([c5[np.argsort(np.linalg.norm(c5 - c, axis=1))[:4]] for c in ngons])
    rng = np.random.default_rng(0)
    pts = np.concatenate([c5[rng.choice(len(c5), 120, replace=False)], ngons, near])
    d = distances(surfaces, pts)
    assert d.max() <= tol, (d.max(), tol)
    # Volume against the polyhedron through the limit points of a fine refinement.
    L, dual = dual_polyhedron(X5, fine5)
    vol, area = mesh_volume_area(L, dual)
    assert abs(volume(shape) - vol) <= tol * area
    assert abs(rep["volume"] - vol) <= tol * area
    # Sharper: the inscribed polyhedra's volume error falls like h^2; extrapolated from
    # levels 5 and 6 it matches the STEP solid's to a small fraction of tol x area
    # (measured: 6e-3 on the cube, 8e-3 on the prism, against tol x area ~ 50 and 25).
    X6, fine6 = refined(P, faces, 6)
    vol6, _ = mesh_volume_area(*dual_polyhedron(X6, fine6))
    assert abs(volume(shape) - (vol6 + (vol6 - vol) / 3)) <= 1e-3 * tol * area


def test_regular_doo_sabin_torus_is_still_exact_and_unfitted(tmp_path):
    from cgdsl.kernel.patches.doo_sabin import doo_sabin_patches

    P, faces = torus_cage(12, 8)
    P = P + np.random.default_rng(4).normal(scale=0.05, size=P.shape)
    rep = export_step(ds_surface(P, faces), tmp_path / "t.step", {})
    lay = doo_sabin_patches(topology_from_faces(faces=faces), P)
    assert rep["faces"] == rep["faces_exact"] == len(lay.patches) == 4
    assert rep["faces_fitted"] == 0 and rep["max_deviation"] == 0.0
    _, solids, surfaces, kinds = read_faces(tmp_path / "t.step")
    assert solids == 1 and all(kinds)
    assert sorted(s.NbUPoles() * s.NbVPoles() for s in surfaces) == sorted(
        p.poles.shape[0] * p.poles.shape[1] for p in lay.patches
    )
    X, fine = refined(P, faces, 3)
    assert distances(surfaces, centroids(X, fine)[::9]).max() < 1e-9
