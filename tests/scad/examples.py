"""Translate one OpenSCAD example, build it with cgdsl, measure it (used by the tests).

``run_example(name, work)`` copies the examples folder into ``work`` (the translation
reads data files and libraries beside the example), runs ``cgdsl from-scad`` and
``cgdsl build`` as a user would, and measures the written file with trimesh / ezdxf.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from tests.scad.measure import EXAMPLES, bbox_gap, measure_dxf, measure_mesh, relative_gap

TEXT_EXAMPLES = {"Advanced/GEB", "Advanced/children", "Advanced/children_indexed",
                 "Basics/LetterBlock", "Basics/logo_and_text", "Basics/rotate_extrude",
                 "Basics/text_on_cube", "Functions/polygon_areas", "Functions/recursion",
                 "Parametric/sign"}


def _cgdsl(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", "cgdsl", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=900)


def copy_examples(work: Path) -> Path:
    dest = work / "examples"
    if not dest.exists():
        shutil.copytree(EXAMPLES, dest)
    return dest


def run_example(name: str, work: Path, ref: dict[str, Any]) -> dict[str, Any]:
    """{"status": "matched"|"refused"|"mismatched"|"failed", ...details}."""
    root = copy_examples(work)
    scad = root / f"{name}.scad"
    cg = scad.with_suffix(".cg")
    proc = _cgdsl("from-scad", str(scad), "-o", str(cg), cwd=scad.parent)
    if proc.returncode != 0:
        first = proc.stderr.strip().splitlines()[0] if proc.stderr.strip() else ""
        return {"status": "refused", "message": first, "stderr": proc.stderr}
    out = work / "out" / name
    proc = _cgdsl("build", str(cg), "-o", str(out), "-q", cwd=scad.parent)
    if proc.returncode != 0:
        return {"status": "failed", "stderr": proc.stderr[-3000:]}
    files = sorted(out.glob("*")) if out.exists() else []
    if ref.get("dim") == 0:
        ok = not files
        return {"status": "matched" if ok else "mismatched", "empty": True}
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
