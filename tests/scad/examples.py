"""Translate one OpenSCAD example, build it with cgdsl, measure it (used by the tests).

``run_example(name, work)`` copies the examples folder into ``work`` (the translation
reads data files and libraries beside the example), translates it, builds the .cg and
measures the written file with trimesh / ezdxf.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from tests.scad.measure import EXAMPLES, bbox_gap, measure_dxf, measure_mesh, relative_gap

TEXT_EXAMPLES = {"Advanced/GEB", "Advanced/children", "Advanced/children_indexed",
                 "Basics/LetterBlock", "Basics/logo_and_text", "Basics/rotate_extrude",
                 "Basics/text_on_cube", "Functions/polygon_areas", "Functions/recursion",
                 "Parametric/sign"}


def copy_examples(work: Path) -> Path:
    dest = work / "examples"
    if not dest.exists():
        shutil.copytree(EXAMPLES, dest)
    return dest


def run_example(name: str, work: Path, ref: dict[str, Any]) -> dict[str, Any]:
    """{"status": "matched"|"refused"|"mismatched"|"failed", ...details}.

    Translation and build run in this process (the command line is tested on its own in
    test_command.py); the written file is measured by trimesh / ezdxf.
    """
    import cgdsl
    from cgdsl.errors import CgdslError
    from cgdsl.scad import TranslateError, translate_file

    root = copy_examples(work)
    scad = root / f"{name}.scad"
    cg = scad.with_suffix(".cg")
    try:
        cg.write_text(translate_file(scad, cg).text, encoding="utf-8")
    except TranslateError as exc:
        span = exc.span
        where = f"{Path(span.file).name}:{span.line}:{span.column}" if span else "?"
        return {"status": "refused", "message": f"{where}: {exc.message}"}
    out = work / "out" / name
    try:
        cgdsl.run(cg, out_dir=out)
    except CgdslError as exc:
        return {"status": "failed", "message": exc.message,
                "at": (exc.span.line, exc.span.column) if exc.span else None}
    files = sorted(out.glob("*")) if out.exists() else []
    if ref.get("dim") == 0:
        return {"status": "matched" if not files else "mismatched", "empty": True}
    if len(files) != 1:
        return {"status": "mismatched", "files": [f.name for f in files]}
    got = measure_dxf(files[0]) if files[0].suffix == ".dxf" else measure_mesh(files[0])
    tol = 0.02 if name in TEXT_EXAMPLES else 1e-3
    key = "volume" if ref["dim"] == 3 else "area"
    if got["dim"] != ref["dim"]:
        return {"status": "mismatched", "got": got, "ref": ref}
    gap = relative_gap(got[key], ref[key])
    bgap = bbox_gap(got["bbox"], ref["bbox"])
    status = "matched" if gap <= tol and bgap <= tol else "mismatched"
    return {"status": status, key: [got[key], ref[key]], "gap": gap, "bbox_gap": bgap,
            "bbox": [got["bbox"], ref["bbox"]]}
