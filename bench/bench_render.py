"""Benchmark: render time vs triangle count at 1024 x 768, cgdsl's numpy rasterizer
against the candidates it was chosen over (a benchmark, never a test).

Rows: a UV sphere of ~T triangles (cgdsl ``sphere(fn=...)``, closed), drawn from the iso
view.

* ``cgdsl full``   scene + z-buffer + smooth shading + feature edges + PNG bytes
  (what ``cgdsl render`` does after evaluation); ``2-sided`` the same with the part
  treated as an open surface (no back-face culling: twice the triangles rasterized);
  ``cgdsl raster`` the z-buffer alone.
* ``vtk offscreen`` VTK 9 (EGL/OSMesa software rendering on this GPU-less machine):
  polydata with normals, one render, pixels read back (when vtk is importable).
* ``matplotlib``   Poly3DCollection into an Agg canvas (small sizes only: it sorts
  polygons, no z-buffer; skipped past 100 k triangles).

Single core: the environment pins BLAS/OpenMP threads to 1 before numpy loads; VTK's
software renderer is told the same (LP_NUM_THREADS=1).

Run: .venv/bin/python bench/bench_render.py [--quick]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "LP_NUM_THREADS",
             "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402

import numpy as np  # noqa: E402
from timing import best_time  # noqa: E402

from cgdsl.geometry import primitives as P  # noqa: E402
from cgdsl.render.api import RenderOptions, render_png  # noqa: E402
from cgdsl.render.camera import named_view  # noqa: E402
from cgdsl.render.raster import rasterize_triangles  # noqa: E402

QUICK = "--quick" in sys.argv
W, H = 1024, 768
SIZES = [(64, 32), (230, 115), (450, 225), (1000, 500)]  # fn: ~4 k ... ~1 M triangles
if QUICK:
    SIZES = SIZES[:3]


def sphere(fn: int):
    return P.sphere(10.0, fn=fn)


def cgdsl_full(s) -> float:
    opts = RenderOptions(W, H, "iso")
    return best_time(lambda: render_png([s], opts), repeat=2)


def cgdsl_two_sided(s) -> float:
    """The same sphere treated as an open surface: no back-face culling."""
    from cgdsl.render.image import render_scene
    from cgdsl.render.png import png_bytes
    from cgdsl.render.scene import MeshLayer, Scene

    scene = Scene(meshes=[MeshLayer("open", np.asarray(s.vertices), np.asarray(s.triangles),
                                    (0.62, 0.70, 0.80), closed=False)])
    opts = RenderOptions(W, H, "iso")
    return best_time(lambda: png_bytes(render_scene(scene, opts)), repeat=2)


def cgdsl_raster(s) -> float:
    v = np.asarray(s.vertices)
    t = np.asarray(s.triangles)
    cam = named_view("iso", np.stack([v.min(0), v.max(0)]), W, H)
    xy, z = cam.project(v)
    return best_time(lambda: rasterize_triangles(xy, z, t, W, H, cull_back=True), repeat=3)


def vtk_offscreen(s) -> float | None:
    try:
        import vtk
        from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    except ImportError:
        return None
    v = np.asarray(s.vertices, dtype=np.float64)
    t = np.asarray(s.triangles, dtype=np.int64)

    def run() -> None:
        pts = vtk.vtkPoints()
        pts.SetData(numpy_to_vtk(v, deep=True))
        cells = vtk.vtkCellArray()
        conn = np.hstack([np.full((len(t), 1), 3, np.int64), t]).ravel()
        cells.ImportLegacyFormat(numpy_to_vtkIdTypeArray(conn, deep=True))
        poly = vtk.vtkPolyData()
        poly.SetPoints(pts)
        poly.SetPolys(cells)
        normals = vtk.vtkPolyDataNormals()
        normals.SetInputData(poly)
        normals.SetFeatureAngle(45)
        mapper = vtk.vtkPolyDataMapper()
        mapper.SetInputConnection(normals.GetOutputPort())
        actor = vtk.vtkActor()
        actor.SetMapper(mapper)
        ren = vtk.vtkRenderer()
        ren.AddActor(actor)
        ren.GetActiveCamera().SetPosition(1, -1, 0.8)
        ren.GetActiveCamera().SetViewUp(0, 0, 1)
        ren.GetActiveCamera().ParallelProjectionOn()
        ren.ResetCamera()
        win = vtk.vtkRenderWindow()
        win.SetOffScreenRendering(1)
        win.SetSize(W, H)
        win.AddRenderer(ren)
        win.Render()
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(win)
        grab.Update()
        win.Finalize()

    try:
        return best_time(run, repeat=2)
    except Exception:  # noqa: BLE001  (no usable OpenGL here: reported, not fatal)
        return None


def matplotlib_agg(s) -> float | None:
    if len(s.triangles) > 100_000:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    v = np.asarray(s.vertices)
    t = np.asarray(s.triangles)

    def run() -> None:
        fig = plt.figure(figsize=(W / 100, H / 100), dpi=100)
        ax = fig.add_subplot(projection="3d")
        ax.add_collection3d(Poly3DCollection(v[t], facecolors=(0.6, 0.7, 0.8),
                                             shade=True,
                                             lightsource=matplotlib.colors.LightSource()))
        ax.set_xlim(-10, 10)
        ax.set_ylim(-10, 10)
        ax.set_zlim(-10, 10)
        fig.canvas.draw()
        np.asarray(fig.canvas.buffer_rgba())
        plt.close(fig)

    return best_time(run, repeat=1)


def fmt(x: float | None) -> str:
    return "     n/a" if x is None else f"{x:8.3f}"


def main() -> None:
    print(f"render time (s, best of 2-3) at {W}x{H}, one core; sphere from the iso view")
    print(f"{'triangles':>10} {'cgdsl full':>10} {'2-sided':>8} {'cgdsl raster':>12} "
          f"{'vtk offscreen':>13} {'matplotlib':>10} {'vtk/full':>9}")
    for fn, _ in SIZES:
        s = sphere(fn)
        full = cgdsl_full(s)
        two = cgdsl_two_sided(s)
        ras = cgdsl_raster(s)
        vt = vtk_offscreen(s)
        mp = matplotlib_agg(s)
        ratio = f"{vt / full:9.2f}" if vt else "      n/a"
        print(f"{len(s.triangles):>10,} {fmt(full):>10} {fmt(two):>8} {fmt(ras):>12} {fmt(vt):>13} "
              f"{fmt(mp):>10} {ratio}", flush=True)


if __name__ == "__main__":
    main()
