"""Every export format is byte-identical across processes and PYTHONHASHSEED values.

DXF was not: ezdxf writes a CLASS entry per entity type in use in set order, so LAYOUT and
ACDBPLACEHOLDER swapped places with the hash seed (cgdsl.geometry.export sorts the table).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = """\
ctrl = [[18, 0], [16, 13], [2, 24], [-15, 22], [-27, 8], [-28, -12], [-13, -29]];
outline = bspline_subdivide(ctrl, degree = 3, knots = [1, 1, 1.2, 1.2, 1, 0.8, 1], tol = 0.05);
square = polygon([[0, 0], [10, 0], [10, 5], [0, 5]]);
wire = polygon([[0, 0, 0], [1, 2, 3], [4, 5, 6]]);
part = linear_extrude(outline, height = 4) - translate([0, 0, -1]) cylinder(r = 3, h = 6);
export(outline, "spline.dxf");
export([square, polygon([[20, 0], [30, 0], [30, 5]])], "polys.dxf");
export(wire, "wire.dxf");
export(square, "square.svg");
export(part, "part.stl");
export(part, "part.3mf");
export(part, "part.obj");
export(part, "part.glb");
export(part, "part.off");
export(outline.points, "points.json");
"""

# Seeds 1 and 10 gave different DXF files before the fix (found by trying 0..12).
SEEDS = ("1", "10", "12345")


def _build(script: Path, out: Path, seed: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONHASHSEED=seed)
    env.pop("CGDSL_DEBUG", None)
    proc = subprocess.run([sys.executable, "-m", "cgdsl", "build", str(script), "-o", str(out),
                           "-q"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.iterdir())}


def test_every_format_is_the_same_under_different_hash_seeds(tmp_path: Path):
    script = tmp_path / "all.cg"
    script.write_text(SCRIPT)
    digests = [_build(script, tmp_path / f"out{seed}", seed) for seed in SEEDS]
    assert len(digests[0]) == 10
    for other in digests[1:]:
        assert other == digests[0]


def test_dxf_files_read_back_with_their_classes(tmp_path: Path):
    ezdxf = pytest.importorskip("ezdxf")
    script = tmp_path / "all.cg"
    script.write_text(SCRIPT)
    _build(script, tmp_path / "out", "1")
    doc = ezdxf.readfile(tmp_path / "out" / "spline.dxf")
    assert [e.dxftype() for e in doc.modelspace()] == ["SPLINE"]
    names = [c.dxf.name for c in doc.classes]
    assert {"LAYOUT", "ACDBPLACEHOLDER"} <= set(names) and names == sorted(names)
