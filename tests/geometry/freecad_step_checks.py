"""FreeCAD's own checks on STEP files: run by ``freecadcmd`` (FreeCAD's Python), not pytest.

Usage: ``CGDSL_FC_JOB=job.json freecadcmd freecad_step_checks.py``; job.json is
``{"files": [{"path": ..., "volume": ... or null}], "out": result.json}``. For each file
it reads the STEP with FreeCAD (Part.read, FreeCAD's own STEP import through OCCT) and
runs what a CAD user runs, each check separately, recording pass/fail and FreeCAD's
message:

* ``check``: ``Shape.check(True)``, the "Check geometry" command with its BOP check;
* ``cut``: a boolean cut with a box over one octant of the bounding box: valid, and
  vol(cut) + vol(common) = vol(shape) within 1e-4 relative (FreeCAD integrates with a
  fixed order: 1e-5 differences on B-spline faces are its own);
* ``offset_out`` / ``offset_in``: ``makeOffsetShape(+-0.5 mm)``: valid, and the volume
  moves the right way by about area x 0.5 (within 50 %: corners and joins add to it);
* ``fillet``: ``makeFillet`` of one sharp (non-tangent) edge, radius 0.2 mm: valid, one
  volume changed, by at most 10 r^2 x edge length (passes, saying so, when the
  part has no sharp edge);
* ``volume``: FreeCAD's Volume against the writer's within 1e-4 relative.

One process checks every file (FreeCAD starts slowly). Prints nothing of its own; the
result JSON is ``{path: {check: [ok, message]}}``.
"""

import json
import os
import traceback

import FreeCAD  # noqa: F401  (initialises FreeCAD's modules)
import Part


def _box_octant(shape):
    bb = shape.BoundBox
    c = bb.Center
    return Part.makeBox(bb.XMax - c.x + 1, bb.YMax - c.y + 1, bb.ZMax - c.z + 1, c)


def _sharp_edge(shape):
    """An edge whose two faces meet at an angle (not tangent) at its middle."""
    for edge in shape.Edges:
        faces = shape.ancestorsOfType(edge, Part.Face)
        if len(faces) != 2 or edge.Length < 1.0 or edge.isSeam(faces[0]):
            continue
        p = edge.valueAt(0.5 * (edge.FirstParameter + edge.LastParameter))
        normals = []
        for f in faces:
            u, v = f.Surface.parameter(p)
            normals.append(f.normalAt(u, v))
        if abs(normals[0].dot(normals[1])) < 0.98:
            return edge
    return None


def _run(name, fn):
    try:
        ok, msg = fn()
    except Exception as exc:  # FreeCAD raises Part.OCCError, ValueError, RuntimeError...
        ok, msg = False, f"{type(exc).__name__}: {exc}".strip()[:600]
    return [bool(ok), msg]


def check_file(path, volume):
    shape = Part.read(path)
    res = {}

    def check():
        shape.check(True)
        return shape.isValid(), "valid" if shape.isValid() else "isValid() is false"

    def cut():
        box = _box_octant(shape)
        c, k = shape.cut(box), shape.common(box)
        if not (c.isValid() and k.isValid()):
            return False, "result invalid"
        err = abs(c.Volume + k.Volume - shape.Volume) / shape.Volume
        return err < 1e-4, (
            f"cut {c.Volume:.9g} + common {k.Volume:.9g} vs {shape.Volume:.9g} (rel {err:.2g})"
        )

    def offset(d):
        def run():
            o = shape.makeOffsetShape(d, 1e-4, join=0, fill=False)
            if o.isNull() or not o.isValid() or not o.Solids:
                return False, "offset result null/invalid"
            dv = o.Volume - shape.Volume
            want = shape.Area * d
            ok = dv * d > 0 and abs(dv - want) < 0.5 * abs(want)
            return ok, f"dV {dv:.6g} vs area*d {want:.6g}"
        return run

    def fillet():
        edge = _sharp_edge(shape)
        if edge is None:
            return True, "no sharp edge (skipped)"
        r = 0.2
        f = shape.makeFillet(r, [edge])
        # a fillet removes (convex edge) or adds (concave edge) a thin strip along the
        # edge: r^2 x length for a right angle, more on acute ones; a broken result is
        # off by orders of magnitude
        change = abs(f.Volume - shape.Volume)
        bound = max(10 * r * r * edge.Length, 1e-4 * shape.Volume)
        ok = f.isValid() and 0 < change <= bound
        return ok, f"valid {f.isValid()}, faces {len(shape.Faces)} -> {len(f.Faces)}, " \
                   f"volume change {change:.3g} <= {bound:.3g}"

    def vol():
        if volume is None:
            return True, "no reference volume"
        err = abs(shape.Volume - volume) / abs(volume)
        return err < 1e-4, f"FreeCAD {shape.Volume:.8g} vs cgdsl {volume:.8g} (rel {err:.2g})"

    res["check"] = _run("check", check)
    res["cut"] = _run("cut", cut)
    res["offset_out"] = _run("offset_out", offset(0.5))
    res["offset_in"] = _run("offset_in", offset(-0.5))
    res["fillet"] = _run("fillet", fillet)
    res["volume"] = _run("volume", vol)
    return res


def main():
    with open(os.environ["CGDSL_FC_JOB"]) as f:
        job = json.load(f)
    out = {}
    for item in job["files"]:
        try:
            out[item["path"]] = check_file(item["path"], item.get("volume"))
        except Exception:
            out[item["path"]] = {"read": [False, traceback.format_exc()[-600:]]}
    with open(job["out"], "w") as f:
        json.dump(out, f, indent=1, sort_keys=True)


main()
