"""Benchmark: a 1 M-triangle sphere minus 50 cylinders, and 3MF writers.

Prints three tables (a benchmark, never a test; no figure here fails anything):

1. The full chain (a .cg script -> cgdsl.run -> evaluation, primitives, manifold3d boolean,
   binary STL written) against calling manifold3d directly on the same meshes (Mesh64 in,
   batch difference, mesh out), and the ratio.
2. The tessellation effect: manifold3d on the same sphere minus 50 cylinders whose sides
   are plain slivers (split_sides=False) or split into strips (at most 8 chords long).
3. 3MF writers on the ~1 M-triangle result: cgdsl's own zip writer, lib3mf, trimesh
   (trimesh needs networkx and lxml; reported as unavailable when they are missing).

Run: .venv/bin/python bench/bench_boolean.py [--quick] [--repeat N] [--chain-only]
(--quick: a 250 k sphere; --repeat: best of N, default 3; --chain-only: table 1 only)
"""

from __future__ import annotations

import pathlib
import sys
import tempfile
import time

import manifold3d
import numpy as np

import cgdsl
from cgdsl.geometry import primitives as P
from cgdsl.geometry import transforms as T
from cgdsl.geometry.export import threemf_bytes

QUICK = "--quick" in sys.argv
REPEAT = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 3
SPHERE_FN = 500 if QUICK else 1000  # 1000 segments x 500 bands = 998,000 triangles
N_CYL = 50

SCRIPT = f"""
ball = sphere(r = 10, fn = {SPHERE_FN});
// 50 rods through the ball in a spread of directions (a deterministic 'random').
rods = [for (i = [0 : {N_CYL - 1}])
        rotate([(i * 137.5) % 360, (i * 61.8) % 180, (i * 23.0) % 360])
        cylinder(h = 30, r = 0.8, center = true, fn = 32)];
part = difference(ball, rods);
export(part, "part.stl");
"""


def _rods(split: bool) -> list:
    out = []
    for i in range(N_CYL):
        angles = [(i * 137.5) % 360, (i * 61.8) % 180, (i * 23.0) % 360]
        c = P.cylinder(h=30, r=0.8, center=True, fn=32, split_sides=split)
        out.append(T.rotate(angles, c))
    return out


def _manifold(s) -> manifold3d.Manifold:
    mesh = manifold3d.Mesh64(
        vert_properties=np.array(s.vertices, dtype=np.float64),
        tri_verts=np.array(s.triangles, dtype=np.uint64),
    )
    return manifold3d.Manifold(mesh)


class Clock:
    """Wall and CPU seconds of a block: on a machine shared with other jobs the wall time
    is inflated, the process CPU time much less (manifold3d may use several threads, so
    its CPU time can exceed the wall time on an idle machine)."""

    def __enter__(self) -> Clock:
        self.wall0, self.cpu0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self.wall0
        self.cpu = time.process_time() - self.cpu0


def _direct(ball, rods) -> tuple[Clock, int]:
    """manifold3d alone: meshes in, batch difference, mesh out."""
    with Clock() as clock:
        ms = [_manifold(ball)] + [_manifold(r) for r in rods]
        result = manifold3d.Manifold.batch_boolean(ms, manifold3d.OpType.Subtract)
        mesh = result.to_mesh64()
        n = len(mesh.tri_verts)
    return clock, n


def bench_chain(repeat: int = REPEAT) -> object:
    """The chain's first run in this process (it pays cgdsl's lazy imports: evaluator,
    builtins, parser tables) and the best of ``repeat`` runs after it, against the best
    of ``repeat`` direct runs (manifold3d is imported before either)."""
    with tempfile.TemporaryDirectory() as tmp:
        script = pathlib.Path(tmp) / "bench.cg"
        script.write_text(SCRIPT)
        runs = []
        for k in range(1 + max(1, repeat)):
            with Clock() as chain:
                result = cgdsl.run(script, out_dir=pathlib.Path(tmp) / f"out{k}")
            runs.append(chain)
    first, warm = runs[0], min(runs[1:], key=lambda c: c.cpu)
    part = result.names["part"]
    ball = result.names["ball"]
    rods = list(result.names["rods"])
    directs = [_direct(ball, rods) for _ in range(max(1, repeat))]
    direct, n_tri = min(directs, key=lambda d: d[0].cpu)
    print(f"## Full chain vs manifold3d (sphere {len(ball.triangles):,} triangles - {N_CYL} rods)")
    print(f"CPU best of {max(1, repeat)} (the machine is shared: wall times are inflated)\n")
    print("| run | wall s | CPU s | triangles out |")
    print("| --- | ---: | ---: | ---: |")
    print(f"| cgdsl.run, first in process (script -> STL file) | {first.wall:.2f} | "
          f"{first.cpu:.2f} | {len(part.triangles):,} |")
    print(f"| cgdsl.run, warm (script -> STL file) | {warm.wall:.2f} | {warm.cpu:.2f} | "
          f"{len(part.triangles):,} |")
    print(f"| manifold3d direct, same meshes | {direct.wall:.2f} | {direct.cpu:.2f} | {n_tri:,} |")
    print(f"ratio chain / direct, CPU: first {first.cpu / direct.cpu:.2f}, "
          f"warm {warm.cpu / direct.cpu:.2f}\n")
    return part


def bench_tessellation() -> None:
    ball = P.sphere(10, fn=SPHERE_FN)
    print("## Rod tessellation (manifold3d direct, same sphere)")
    print("| rod sides | triangles per rod | wall s | CPU s |")
    print("| --- | ---: | ---: | ---: |")
    clocks = {}
    for split in (False, True):
        rods = _rods(split)
        clock, _ = _direct(ball, rods)
        clocks[split] = clock
        label = "split into strips" if split else "plain slivers"
        print(f"| {label} | {len(rods[0].triangles):,} | {clock.wall:.2f} | {clock.cpu:.2f} |")
    print(f"ratio plain / split: wall {clocks[False].wall / clocks[True].wall:.2f}, "
          f"CPU {clocks[False].cpu / clocks[True].cpu:.2f}\n")


def bench_3mf(part) -> None:
    v, t = np.asarray(part.vertices), np.asarray(part.triangles)
    rows = []
    with Clock() as clock:
        ours = threemf_bytes([(v, t, "part")])
    rows.append(("cgdsl zip writer", clock, len(ours)))

    import lib3mf

    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "lib3mf.3mf"
        with Clock() as clock:
            wrapper = lib3mf.get_wrapper()
            model = wrapper.CreateModel()
            obj = model.AddMeshObject()
            positions = [lib3mf.Position((x, y, z)) for x, y, z in v.tolist()]
            triangles = [lib3mf.Triangle((a, b, c)) for a, b, c in t.tolist()]
            obj.SetGeometry(positions, triangles)
            model.AddBuildItem(obj, wrapper.GetIdentityTransform())
            model.QueryWriter("3mf").WriteToFile(str(path))
        rows.append(("lib3mf", clock, path.stat().st_size))

        try:
            import trimesh

            mesh = trimesh.Trimesh(v, t, process=False)
            with Clock() as clock:
                data = trimesh.exchange.threemf.export_3MF(mesh)
            rows.append(("trimesh", clock, len(data)))
        except ImportError as exc:
            rows.append((f"trimesh (unavailable: {exc.name} missing)", None, 0))

    print(f"## 3MF writers ({len(t):,} triangles)")
    print("| writer | wall s | CPU s | bytes |")
    print("| --- | ---: | ---: | ---: |")
    for name, clock, size in rows:
        if clock is None:
            print(f"| {name} | - | - | - |")
        else:
            print(f"| {name} | {clock.wall:.2f} | {clock.cpu:.2f} | {size:,} |")
    base = rows[0][1]
    for name, clock, _ in rows[1:]:
        if clock is not None:
            print(f"ratio {name} / cgdsl: wall {clock.wall / base.wall:.2f}, "
                  f"CPU {clock.cpu / base.cpu:.2f}")


if __name__ == "__main__":
    part = bench_chain()
    if "--chain-only" not in sys.argv:
        bench_tessellation()
        bench_3mf(part)
