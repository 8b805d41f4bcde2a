"""Catmull-Clark against OpenSubdiv 3.5 (Far::TopologyRefiner + PrimvarRefinerReal<double>).

The C++ harness tests/kernel/osd/osd_refine.cpp is compiled with g++ into a temporary
directory and linked with -losdCPU (Debian's libosd-dev). Meshes cover n-gons, triangles,
extraordinary vertices, boundaries, infinitely sharp and semi-sharp creases (fractional
too) and corners, for both boundary options. Faces are compared as sets of corner points
(OpenSubdiv rotates each child quad so that its i-th vertex comes from the parent's i-th
corner; cgdsl always starts a child quad at its vertex point).
"""

from __future__ import annotations

import shutil
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest
from subd_meshes import MESHES, grid_faces

from cgdsl.kernel.subdivision.limit import limit_frames
from cgdsl.kernel.subdivision.refine import Tags, refine_levels, subdivide_points
from cgdsl.kernel.subdivision.topology import topology_from_faces

HARNESS = Path(__file__).parent / "osd" / "osd_refine.cpp"


@pytest.fixture(scope="module")
def osd_binary(tmp_path_factory) -> Path:
    if shutil.which("g++") is None:
        pytest.skip("g++ is not installed: cannot build the OpenSubdiv harness")
    if not Path("/usr/include/opensubdiv/far/topologyRefiner.h").exists():
        pytest.skip("OpenSubdiv headers absent (apt-get install libosd-dev)")
    exe = tmp_path_factory.mktemp("osd") / "osd_refine"
    r = subprocess.run(
        ["g++", "-O1", "-o", str(exe), str(HARNESS), "-losdCPU"], capture_output=True, text=True
    )
    if r.returncode != 0:
        pytest.skip(f"could not build the OpenSubdiv harness (libosd missing?): {r.stderr[-300:]}")
    return exe


def run_osd(exe, X, faces, creases, corners, boundary, levels, limit=False):
    lines = [f"{len(X)} {len(faces)}"] + [" ".join(repr(float(c)) for c in p) for p in X]
    lines += [" ".join(map(str, [len(f), *f])) for f in faces]
    lines += [str(len(creases))] + [f"{i} {j} {s}" for i, j, s in creases]
    lines += [str(len(corners))] + [f"{i} {s}" for i, s in corners]
    lines += [f"{1 if boundary == 'edge-only' else 2} {levels} {int(limit)}"]
    out = subprocess.run(
        [str(exe)], input="\n".join(lines), capture_output=True, text=True, check=True
    ).stdout.split("\n")
    nv, nf = map(int, out[0].split())
    P = np.array([[float(x) for x in line.split()] for line in out[1 : 1 + nv]])
    F = [list(map(int, line.split()))[1:] for line in out[1 + nv : 1 + nv + nf]]
    L = None
    if limit:
        L = np.array(
            [[float(x) for x in line.split()] for line in out[1 + nv + nf : 1 + 2 * nv + nf]]
        )
    return P, F, L


def tags_for(t, creases, corners):
    es = np.zeros(t.n_edges)
    vs = np.zeros(t.n_vertices)
    if creases:
        idx = t.edge_index(np.array([[i, j] for i, j, _ in creases]))
        assert (idx >= 0).all()
        es[idx] = [s for *_, s in creases]
    for i, s in corners:
        vs[i] = s
    return Tags(es, vs)


def canonical_faces(P, F):
    """Faces as sorted corner-point rows, faces sorted: independent of both orders."""
    A = P[np.array(F)]
    R = np.round(A, 8)
    A = np.array([a[np.lexsort(r.T[::-1])] for a, r in zip(A, R)]).reshape(len(A), -1)
    return A[np.lexsort(np.round(A, 8).T[::-1])]


CASES = []
for _name in sorted(MESHES):
    CASES.append((_name, "none"))
    CASES.append((_name, "creases"))
    CASES.append((_name, "creases+corners"))
CASES.append(("grid5", "creases+corners"))


def case_tags(t, what):
    """Creases: infinitely sharp, semi-sharp, fractional, decaying over levels; corners."""
    ids = [0, 1, 2, 5, 6] if t.n_edges > 6 else [0, 1, 2, 4, 5]
    sharpness = [10.0, 1.5, 0.5, 2.25, 0.75]
    creases = [(int(t.edges[e, 0]), int(t.edges[e, 1]), s) for e, s in zip(ids, sharpness)]
    corners = [(t.n_vertices - 1, 1.5), (t.n_vertices - 2, 10.0), (t.n_vertices // 2, 0.25)]
    if what == "none":
        return [], []
    if what == "creases":
        return creases, []
    return creases, corners


@pytest.mark.parametrize("boundary", ["edge-only", "edge-and-corner"])
@pytest.mark.parametrize("name,what", CASES)
def test_matches_opensubdiv_points(osd_binary, name, what, boundary):
    faces = grid_faces(5, 4) if name == "grid5" else MESHES[name]
    t = topology_from_faces(faces=faces)
    X = np.random.default_rng(zlib.crc32(f"{name}/{what}".encode())).normal(size=(t.n_vertices, 3))
    creases, corners = case_tags(t, what)
    levels = 3
    P1, F1, _ = run_osd(osd_binary, X, faces, creases, corners, boundary, levels)
    steps = refine_levels(
        t, "catmull-clark", levels, tags_for(t, creases, corners), boundary=boundary
    )
    P2 = subdivide_points(steps, X)
    F2 = steps[-1].topology.faces()
    assert len(P1) == len(P2) and len(F1) == len(F2)
    err = np.abs(canonical_faces(P1, F1) - canonical_faces(P2, F2)).max()
    assert err < 1e-12


@pytest.mark.parametrize("boundary", ["edge-only", "edge-and-corner"])
@pytest.mark.parametrize("name,what", CASES)
def test_limit_matches_opensubdiv(osd_binary, name, what, boundary):
    """Limit positions everywhere; normals at smooth vertices and on the boundary.

    Interior crease and corner vertices have two sides; which one OpenSubdiv's tangents
    describe depends on its internal edge order, so their normals are not compared.
    """
    faces = grid_faces(5, 4) if name == "grid5" else MESHES[name]
    t = topology_from_faces(faces=faces)
    X = np.random.default_rng(zlib.crc32(f"L{name}/{what}".encode())).normal(size=(t.n_vertices, 3))
    creases, corners = case_tags(t, what)
    P1, _, L1 = run_osd(osd_binary, X, faces, creases, corners, boundary, 2, limit=True)
    steps = refine_levels(t, "catmull-clark", 2, tags_for(t, creases, corners), boundary=boundary)
    P2 = subdivide_points(steps, X)
    frames = limit_frames(steps[-1].topology, P2, steps[-1].tags, boundary)
    o1 = np.lexsort(np.round(P1, 8).T[::-1])
    o2 = np.lexsort(np.round(P2, 8).T[::-1])
    assert np.abs(P1[o1] - P2[o2]).max() < 1e-12
    assert np.abs(L1[o1, :3] - frames.positions[o2]).max() < 1e-12
    n1 = np.cross(L1[o1, 3:6], L1[o1, 6:9])
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    fine = steps[-1].topology
    check = (frames.rule[o2] == 0) | fine.vertex_is_boundary[o2]
    assert check.sum() > 0.5 * len(check)
    assert np.abs(n1[check] - frames.normals[o2][check]).max() < 1e-9
