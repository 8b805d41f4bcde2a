"""Benchmark: exact STEP export of subdivision surfaces (cgdsl.geometry.step_exact).

Cases: the mouse, rational sphere and cam models (models/*.cg, when present), a
486-face box cage (a cube with every side split 9 x 9: 8 extraordinary vertices) and a
regular 25 x 20 torus cage (500 faces), all at tol = 1e-3 of the cage's bounding-box
diagonal. For each: total export time (building the exact shape, CAD finishing, XDE
writing with p-curves, the report's volume), faces written, deviation reached, and, as
the floor, OCCT's plain STEPControl_Writer alone writing the same finished shape in the
same run (ratio = ours / floor).

Times are CPU seconds (``time.process_time``: the machine is shared), best of
``--repeat`` runs (default 3), both sides. The phases of our export are printed too:
``patches`` (the kernel's exact and fitted B-spline patches), ``occt`` (faces, sewing,
booleans, CAD finishing), ``write`` (XDE writer and the byte-identity pass) and
``volume`` (the report's cross-checked volume); ``ratio-k`` is the ratio without the
kernel's ``patches`` phase (the export adapter's own cost against the floor).

Run: .venv/bin/python bench/bench_step.py [--repeat N] [CASE ...]
"""

from __future__ import annotations

import argparse
import contextlib
import pathlib
import tempfile
import time
from collections.abc import Callable, Iterator

import numpy as np

from cgdsl.geometry import step_exact, step_faceted
from cgdsl.geometry.step_exact import export_step, solid_to_brep, surface_to_brep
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


def model_value(model: str, export_name: str | None = None):
    """The value models/<model>.cg exports as a STEP file (the first, or
    ``export_name``), or None when the model is not in this checkout."""
    path = pathlib.Path(__file__).resolve().parents[1] / "models" / f"{model}.cg"
    if not path.exists():
        return None
    from cgdsl import run

    result = run(path)
    for export in result.exports:
        if export.name.endswith(".step") and export_name in (None, export.name):
            return export.value
    return None


def occt_write(shape, path: pathlib.Path) -> None:
    """OCCT's plain STEP writer, nothing else: the floor."""
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    writer = STEPControl_Writer()
    writer.Transfer(shape, STEPControl_AsIs)
    writer.Write(str(path))


def _cage_faces(solid) -> int:
    node = solid.node
    if node is not None and node.kind == "surface":
        return node.params["surface"].cage.topology.n_faces
    return sum(_cage_faces(c) for c in (node.children if node is not None else ()))


_PHASES = ("patches", "occt", "write", "volume")


@contextlib.contextmanager
def _phase_timers(acc: dict[str, float]) -> Iterator[None]:
    """Wrap the export's stages so that their CPU times add up in ``acc``."""

    def timed(module, attr: str, key: str, minus: tuple[str, ...] = ()) -> Callable:
        fn = getattr(module, attr)

        def wrapper(*a, **k):
            before = {m: acc[m] for m in minus}
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent = time.process_time() - t0
                acc[key] += spent - sum(acc[m] - before[m] for m in minus)

        return fn, wrapper

    plan = [
        (step_exact, "surface_patches", "patches", ()),
        (step_exact, "build_exact", "occt", ("patches",)),
        (step_faceted, "write_step_shape", "write", ()),
        (step_exact, "exact_report", "volume", ()),
    ]
    saved = []
    for module, attr, key, minus in plan:
        fn, wrapper = timed(module, attr, key, minus)
        saved.append((module, attr, fn))
        setattr(module, attr, wrapper)
    try:
        yield
    finally:
        for module, attr, fn in saved:
            setattr(module, attr, fn)


def _best_cpu(fn: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def bench(name: str, value, tmp: pathlib.Path, repeat: int = 3) -> None:
    ours = float("inf")
    phases: dict[str, float] = {}
    rep: dict = {}
    for _ in range(max(1, repeat)):
        acc = dict.fromkeys(_PHASES, 0.0)
        with _phase_timers(acc):
            t0 = time.process_time()
            rep = export_step(value, tmp / f"{name}.step", {"rel_tol": 1e-3})
            spent = time.process_time() - t0
        if spent < ours:
            ours, phases = spent, acc
    if isinstance(value, Surface):
        shape = surface_to_brep(value, rel_tol=1e-3).shape
        cage_faces = value.cage.topology.n_faces
    else:
        shape = solid_to_brep(value, {"rel_tol": 1e-3}).shape
        cage_faces = _cage_faces(value)
    floor = _best_cpu(lambda: occt_write(shape, tmp / f"{name}_floor.step"), repeat)
    print(
        f"{name:9s} {cage_faces:6d} {rep['faces']:5d} "
        f"{rep['faces_fitted']:6d} {rep['max_deviation']:9.3g} {rep['tol']:8.3g} "
        + " ".join(f"{phases[k]:7.3f}" for k in _PHASES)
        + f" {ours:7.3f} {floor:7.3f} {ours / floor:7.1f} "
        f"{(ours - phases['patches']) / floor:7.1f}"
    )


CASES = ("mouse", "sphere", "cam", "box9x9", "torus500")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="best of N (default 3)")
    ap.add_argument("cases", nargs="*", choices=[[], *CASES], default=[], metavar="CASE",
                    help=f"cases to run (default all: {' '.join(CASES)})")
    args = ap.parse_args()
    cases = args.cases or list(CASES)
    print(f"CPU seconds, best of {args.repeat}; floor = OCCT's STEPControl_Writer alone")
    print(
        f"{'case':9s} {'cageF':>6s} {'faces':>5s} {'fitted':>6s} {'deviation':>9s} "
        f"{'tol':>8s} " + " ".join(f"{k:>7s}" for k in _PHASES)
        + f" {'ours':>7s} {'OCCT':>7s} {'ratio':>7s} {'ratio-k':>7s}"
    )
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        # Warm-up: importing OCP takes seconds; keep it out of the first case's time.
        export_step(surface_of(*torus_cage(8, 6)), tmp / "warm.step", {})
        models = {
            "mouse": ("mouse", None),
            "sphere": ("rational_sphere", "rational_sphere.step"),
            "cam": ("cam_corner", "cam_corner.step"),
        }
        for name in cases:
            if name in models:
                model, export = models[name]
                value = model_value(model, export)
                if value is None:
                    print(f"{name:9s} (models/{model}.cg not available in this checkout)")
                    continue
            elif name == "box9x9":
                value = surface_of(*box_cage())
            else:
                value = surface_of(*torus_cage())
            bench(name, value, tmp, args.repeat)


if __name__ == "__main__":
    main()
