"""OpenSCAD as the reference: run the installed `openscad` (2021.01) on a .scad source and
read its STL export or its echo output, independently of cgdsl (the STL is parsed and
measured here with numpy)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cgdsl.eval.evaluator import Interpreter

OPENSCAD = shutil.which("openscad")
requires_openscad = pytest.mark.skipif(OPENSCAD is None, reason="openscad is not installed")


def _read_stl(path: Path) -> np.ndarray:
    """Triangles (T, 3, 3) of an ASCII or binary STL."""
    data = path.read_bytes()
    if data[:5] == b"solid" and b"facet" in data[:1000]:
        rows = [line.split()[1:] for line in data.decode().splitlines()
                if line.strip().startswith("vertex")]
        return np.array(rows, dtype=np.float64).reshape(-1, 3, 3)
    n = int(np.frombuffer(data[80:84], dtype="<u4")[0])
    rec = np.frombuffer(data[84:84 + 50 * n], dtype=np.dtype(
        [("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    return rec["v"].astype(np.float64)


def mesh_volume(tris: np.ndarray) -> float:
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def openscad_stl(source: str, folder: Path, name: str = "ref") -> tuple[float, np.ndarray]:
    """(volume, [[min], [max]]) of OpenSCAD's STL export of ``source``."""
    scad = folder / f"{name}.scad"
    stl = folder / f"{name}.stl"
    scad.write_text(source, encoding="utf-8")
    proc = subprocess.run([OPENSCAD, "-o", str(stl), str(scad)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0 and stl.exists(), proc.stderr
    tris = _read_stl(stl)
    pts = tris.reshape(-1, 3)
    return mesh_volume(tris), np.array([pts.min(axis=0), pts.max(axis=0)])


def openscad_echo(source: str, folder: Path, name: str = "ref") -> list[str]:
    """The ECHO lines of running ``source`` (without the `ECHO: ` prefix)."""
    scad = folder / f"{name}.scad"
    out = folder / f"{name}.echo"
    scad.write_text(source, encoding="utf-8")
    proc = subprocess.run([OPENSCAD, "-o", str(out), str(scad)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return [line[len("ECHO: "):] for line in out.read_text(encoding="utf-8").splitlines()
            if line.startswith("ECHO: ")]


def cg_names(source: str, folder: Path, name: str = "model") -> dict:
    """The top-level names of a .cg script written into ``folder`` (files beside it)."""
    path = folder / f"{name}.cg"
    path.write_text(source, encoding="utf-8")
    return Interpreter().run_file(path).names


def cg_run(source: str, folder: Path, name: str = "model"):  # type: ignore[no-untyped-def]
    path = folder / f"{name}.cg"
    path.write_text(source, encoding="utf-8")
    return Interpreter().run_file(path)


def solid_bounds(solid) -> np.ndarray:  # type: ignore[no-untyped-def]
    v = np.asarray(solid.vertices)
    return np.array([v.min(axis=0), v.max(axis=0)])
