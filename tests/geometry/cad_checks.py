"""What CAD checks on our STEP files, shared by test_step_cad_checks.py (not a test module).

* :func:`build_demo_steps` evaluates every ``models/*.cg`` and writes only its ``.step``
  exports (the other formats are test_models.py's business);
* :func:`freecad_checks` runs ``freecad_step_checks.py`` in ONE ``freecadcmd`` process for
  all files (FreeCAD's Shape.check(True), a boolean cut, offsets, a fillet, its volume);
* :func:`occt_checks` runs OCCT's own analyzers in-process on a file read back by
  STEPControl_Reader: BRepCheck_Analyzer, BOPAlgo_ArgumentAnalyzer with every test on,
  p-curves on every face edge, the largest vertex and edge tolerance.

``python -m tests.geometry.cad_checks OUT_DIR`` prints the table (file x check).
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
FREECAD_SCRIPT = pathlib.Path(__file__).with_name("freecad_step_checks.py")
FREECAD_CHECKS = ("check", "cut", "offset_out", "offset_in", "fillet", "volume")
OCCT_CHECKS = ("brepcheck", "bop_analyzer", "pcurves")


def build_demo_steps(out_dir: pathlib.Path) -> dict[str, dict[str, Any]]:
    """Write every demo model's STEP exports into ``out_dir``: {file name: report}."""
    import cgdsl
    from cgdsl.geometry.export import write_export

    out_dir.mkdir(parents=True, exist_ok=True)
    reports = {}
    for script in sorted(MODELS.glob("*.cg")):
        result = cgdsl.run(script)
        for exp in result.exports:
            if pathlib.PurePosixPath(exp.name).suffix.lower() not in (".step", ".stp"):
                continue
            reports[exp.name] = write_export(exp.value, out_dir / exp.name, dict(exp.options))
    return reports


def freecad_available() -> bool:
    return shutil.which("freecadcmd") is not None


def freecad_checks(
    files: dict[pathlib.Path, float | None], work: pathlib.Path
) -> dict[str, dict[str, tuple[bool, str]]]:
    """{file name: {check: (ok, message)}} from one freecadcmd run over all files."""
    job = work / "freecad_job.json"
    result = work / "freecad_result.json"
    job.write_text(json.dumps({
        "files": [{"path": str(p), "volume": v} for p, v in files.items()],
        "out": str(result),
    }))
    subprocess.run(
        ["freecadcmd", str(FREECAD_SCRIPT)],
        env=dict(os.environ, CGDSL_FC_JOB=str(job)),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=1800, check=False,
    )
    data = json.loads(result.read_text())
    return {pathlib.Path(p).name: {k: (bool(v[0]), v[1]) for k, v in d.items()}
            for p, d in data.items()}


def _read(path: pathlib.Path) -> Any:
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    return reader.OneShape()


def _explore(shape: Any, kind: Any) -> list[Any]:
    from OCP.TopExp import TopExp_Explorer

    out = []
    ex = TopExp_Explorer(shape, kind)
    while ex.More():
        out.append(ex.Current())
        ex.Next()
    return out


def occt_checks(path: pathlib.Path) -> dict[str, Any]:
    """OCCT's analyzers on a STEP file as a reader sees it.

    Returns {"brepcheck": (ok, msg), "bop_analyzer": (ok, msg), "pcurves": (ok, msg),
    "max_vertex_tol": float, "max_edge_tol": float}.
    """
    from OCP.BOPAlgo import BOPAlgo_ArgumentAnalyzer
    from OCP.BRep import BRep_Tool
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_VERTEX
    from OCP.TopoDS import TopoDS

    shape = _read(path)
    out: dict[str, Any] = {}
    out["brepcheck"] = (bool(BRepCheck_Analyzer(shape).IsValid()), "")
    ana = BOPAlgo_ArgumentAnalyzer()
    ana.SetShape1(shape)
    for mode in _BOP_MODES:  # every test on (properties in OCP)
        setattr(ana, mode, True)
    try:
        ana.Perform()
        ana_ok = not ana.HasFaulty()
        msg = "" if ana_ok else _faults(ana)
    except Exception as exc:  # OCCT failures
        ana_ok, msg = False, f"{type(exc).__name__}: {exc}"
    out["bop_analyzer"] = (ana_ok, msg)
    out["pcurves"] = pcurves_in_file(path)
    out["max_vertex_tol"] = max(
        (BRep_Tool.Tolerance_s(TopoDS.Vertex_s(v)) for v in _explore(shape, TopAbs_VERTEX)),
        default=0.0,
    )
    out["max_edge_tol"] = max(
        (BRep_Tool.Tolerance_s(TopoDS.Edge_s(e)) for e in _explore(shape, TopAbs_EDGE)),
        default=0.0,
    )
    return out


def pcurves_in_file(path: pathlib.Path) -> tuple[bool, str]:
    """Whether every EDGE_CURVE of a face (used by an ORIENTED_EDGE of an edge loop)
    carries its p-curves (its geometry is a SURFACE_CURVE or SEAM_CURVE with a PCURVE
    per face), read from the STEP text: a reader computes missing p-curves itself, so
    the read-back shape cannot tell. Wireframe edges have no face to carry one on."""
    import re

    text = path.read_text(errors="replace")
    kinds = dict(re.findall(r"#(\d+) = ([A-Z_0-9]+)\(", text))
    on_faces = set(re.findall(r"ORIENTED_EDGE\('[^']*',\*,\*,#(\d+),", text))
    edges = [g for e, g in re.findall(r"#(\d+) = EDGE_CURVE\('[^']*',#\d+,#\d+,#(\d+),", text)
             if e in on_faces]
    bare = [e for e in edges if kinds.get(e) not in ("SURFACE_CURVE", "SEAM_CURVE")]
    return not bare, f"{len(bare)} of {len(edges)} edges without p-curves"


_BOP_MODES = ("ArgumentTypeMode", "SelfInterMode", "SmallEdgeMode", "RebuildFaceMode",
              "TangentMode", "MergeVertexMode", "MergeEdgeMode", "ContinuityMode",
              "CurveOnSurfaceMode")


def _faults(ana: Any) -> str:
    """Fault kinds with counts, e.g. "BOPAlgo_GeomAbs_C0 x3, BOPAlgo_SelfIntersect x1"."""
    counts: dict[str, int] = {}
    for r in ana.GetCheckResult():
        name = r.GetCheckStatus().name
        counts[name] = counts.get(name, 0) + 1
    return ", ".join(f"{k} x{v}" for k, v in sorted(counts.items()))


def table(out_dir: pathlib.Path, work: pathlib.Path | None = None) -> str:
    """Build the demo STEP files into ``out_dir`` and tabulate every check."""
    reports = build_demo_steps(out_dir)
    files = {out_dir / n: r.get("volume") for n, r in reports.items()}
    fc = freecad_checks(files, work or out_dir) if freecad_available() else {}
    cols = (*OCCT_CHECKS, *FREECAD_CHECKS)
    lines = ["| file | " + " | ".join(cols) + " | max vertex tol | max edge tol |",
             "| --- |" + " --- |" * (len(cols) + 2)]
    notes = []
    for path in sorted(files):
        oc = occt_checks(path)
        row = []
        for c in cols:
            ok, msg = oc[c] if c in oc else fc.get(path.name, {}).get(c, (False, "not run"))
            row.append("ok" if ok else "FAIL")
            if not ok:
                notes.append(f"{path.name} {c}: {msg[:300]}")
        lines.append(f"| {path.name} | " + " | ".join(row)
                     + f" | {oc['max_vertex_tol']:.2g} | {oc['max_edge_tol']:.2g} |")
    return "\n".join(lines + [""] + notes)


if __name__ == "__main__":
    target = pathlib.Path(sys.argv[1])
    print(table(target))
