"""Benchmark: exact STEP export of subdivision surfaces (cgdsl.geometry.step_exact).

Cases: the mouse model (models/mouse.cg, when present), a 486-face box cage (a cube
with every side split 9 x 9: 8 extraordinary vertices) and a regular 25 x 20 torus cage
(500 faces), all at tol = 1e-3 of the cage's bounding-box diagonal. For each: total
export time, faces written, deviation reached, and, as the floor, OCCT's own STEP
writing of the same finished shape measured in the same run (ratio = ours / floor).

Run: .venv/bin/python bench/bench_step.py
"""

from __future__ import annotations

import pathlib
import tempfile
import time

import numpy as np

from cgdsl.geometry.step_exact import export_step, solid_to_brep, surface_to_brep
from cgdsl.geometry.step_faceted import write_step_shape
from cgdsl.kernel.subdivision.topology import topology_from_faces
from cgdsl.model import ControlMesh, Surface


def box_cage(n: int = 9, size: float = 60.0):
    """A cube whose sides are n x n quad grids; vertices shared along the edges."""
    pts: dict[tuple[int, int, int], int] = {}
    faces = []

    def vid(p):
        key = tuple(int(c) for c in p)
        if key not in pts:
            pts[key] = len(pts)
        return pts[key]

    for axis in range(3):
        for side in (0, n):
            for i in range(n):
                for j in range(n):
                    quad = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = [0, 0, 0]
                        p[axis] = side
                        p[(axis + 1) % 3] = i + di
                        p[(axis + 2) % 3] = j + dj
                        quad.append(vid(p))
                    faces.append(quad if side == n else quad[::-1])
    V = np.array(sorted(pts, key=pts.get), float) / n * size - size / 2
    return V, faces


def torus_cage(nu=25, nv=20, R=40.0, r=15.0):
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a, b = 2 * np.pi * i / nu, 2 * np.pi * j / nv
    P = np.stack(
        [(R + r * np.cos(b)) * np.cos(a), (R + r * np.cos(b)) * np.sin(a), r * np.sin(b)], -1
    ).reshape(-1, 3)
    faces = [
        [
            (i % nu) * nv + j % nv,
            ((i + 1) % nu) * nv + j % nv,
            ((i + 1) % nu) * nv + (j + 1) % nv,
            (i % nu) * nv + (j + 1) % nv,
        ]
        for i in range(nu)
        for j in range(nv)
    ]
    return P, faces


def surface_of(V, faces) -> Surface:
    cage = ControlMesh(vertices=V, topology=topology_from_faces(faces=faces))
    return Surface(cage=cage, scheme="catmull-clark", levels=0, options={}, mesh=cage)


def mouse_value():
    """The value models/mouse.cg exports as mouse.step (a Solid whose tree holds the
    Catmull-Clark shell), or None when the model is not in this checkout."""
    path = pathlib.Path(__file__).resolve().parents[1] / "models" / "mouse.cg"
    if not path.exists():
        return None
    from cgdsl import run

    result = run(path)
    for export in result.exports:
        if export.name.endswith(".step"):
            return export.value
    return None


def _cage_faces(solid) -> int:
    node = solid.node
    if node is not None and node.kind == "surface":
        return node.params["surface"].cage.topology.n_faces
    return sum(_cage_faces(c) for c in (node.children if node is not None else ()))


def bench(name: str, value, tmp: pathlib.Path) -> None:
    t0 = time.perf_counter()
    rep = export_step(value, tmp / f"{name}.step", {"rel_tol": 1e-3})
    ours = time.perf_counter() - t0
    if isinstance(value, Surface):
        shape = surface_to_brep(value, rel_tol=1e-3).shape
        cage_faces = value.cage.topology.n_faces
    else:
        shape = solid_to_brep(value, {"rel_tol": 1e-3}).shape
        cage_faces = _cage_faces(value)
    t0 = time.perf_counter()
    write_step_shape(shape, tmp / f"{name}_floor.step", name)
    floor = time.perf_counter() - t0
    print(
        f"{name:10s} {cage_faces:6d} {rep['faces']:6d} "
        f"{rep['faces_fitted']:6d} {rep['max_deviation']:10.3g} {rep['tol']:9.3g} "
        f"{rep['max_normal_gap_deg']:8.3f} {ours:8.3f} {floor:8.3f} {ours / floor:7.1f}"
    )


def main() -> None:
    print(
        f"{'case':10s} {'cage F':>6s} {'faces':>6s} {'fitted':>6s} {'deviation':>10s} "
        f"{'tol':>9s} {'G1 deg':>8s} {'ours s':>8s} {'OCCT s':>8s} {'ratio':>7s}"
    )
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        # Warm-up: importing OCP takes seconds; keep it out of the first case's time.
        export_step(surface_of(*torus_cage(8, 6)), tmp / "warm.step", {})
        mouse = mouse_value()
        if mouse is not None:
            bench("mouse", mouse, tmp)
        else:
            print("mouse      (models/mouse.cg not available in this checkout: skipped)")
        bench("box9x9", surface_of(*box_cage()), tmp)
        bench("torus500", surface_of(*torus_cage()), tmp)


if __name__ == "__main__":
    main()
