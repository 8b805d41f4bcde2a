"""Shared by the exact-STEP tests (not a test module): test cages, and reading STEP files
back with OCCT.

The facts test_step_exact.py and test_step_doo_sabin.py check (validity, solids, face
kinds, distances of independent limit points, volumes) come from OCCT's own reader and
projections, never from cgdsl's writer.
"""

from __future__ import annotations

import numpy as np

# Cages with extraordinary vertices (closed, outward), 20 units across.
CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 10
CUBE_F = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
PYR_V = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 1.5]], float) * 10
PYR_F = [[0, 3, 2, 1], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
_a = 2 * np.pi * np.arange(5) / 5
PRISM_V = (
    np.concatenate(
        [
            np.stack([np.cos(_a), np.sin(_a), -0.7 * np.ones(5)], 1),
            np.stack([np.cos(_a), np.sin(_a), 0.7 * np.ones(5)], 1),
        ]
    )
    * 10
)
PRISM_F = [[4, 3, 2, 1, 0], [5, 6, 7, 8, 9]] + [
    [i, (i + 1) % 5, (i + 1) % 5 + 5, i + 5] for i in range(5)
]


def read_faces(path):
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.GeomAbs import GeomAbs_BSplineSurface
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_FACE, TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    shape = reader.OneShape()
    assert BRepCheck_Analyzer(shape).IsValid()
    solids = 0
    ex = TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        solids += 1
        ex.Next()
    surfaces, kinds = [], []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        face = TopoDS.Face_s(ex.Current())
        kinds.append(BRepAdaptor_Surface(face).GetType() == GeomAbs_BSplineSurface)
        surfaces.append(BRep_Tool.Surface_s(face))
        ex.Next()
    return shape, solids, surfaces, kinds


def distances(surfaces, points):
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    out = []
    for p in points:
        best = np.inf
        for s in surfaces:
            proj = GeomAPI_ProjectPointOnSurf(gp_Pnt(*map(float, p)), s)
            if proj.NbPoints():
                best = min(best, proj.LowerDistance())
        out.append(best)
    return np.array(out)


def volume(shape):
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    g = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, g, 1e-9)  # adaptive: the default is ~0.1 % off
    return g.Mass()


def mesh_volume_area(X, faces):
    """Volume (divergence theorem) and area of a closed polyhedron, faces fanned."""
    vol, area = 0.0, 0.0
    for n in {len(f) for f in faces}:
        F = np.array([f for f in faces if len(f) == n])
        for k in range(1, n - 1):
            a, b, c = X[F[:, 0]], X[F[:, k]], X[F[:, k + 1]]
            vol += np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6
            area += np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() / 2
    return vol, area


def torus_cage(nu=16, nv=8, R=3.0, r=1.0):
    """A regular nu x nv quad cage on the torus (R, r): points and faces."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a, b = 2 * np.pi * i / nu, 2 * np.pi * j / nv
    P = np.stack(
        [(R + r * np.cos(b)) * np.cos(a), (R + r * np.cos(b)) * np.sin(a), r * np.sin(b)], -1
    ).reshape(-1, 3)

    def idx(i, j):
        return (i % nu) * nv + (j % nv)

    faces = [
        [idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)]
        for i in range(nu)
        for j in range(nv)
    ]
    return P, faces
