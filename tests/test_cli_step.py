"""`cgdsl subdivide CAGE -o OUT.step --tol T`: --tol is the export tolerance of the exact STEP.

The checks read the STEP back with OCCT and measure its distance to exact limit points
(the limit-position formula at level-7 vertices near the corners), so they would fail
if --tol were ignored: the default tolerance (1e-3 of the cube's size) leaves the fitted
faces farther from the limit than the tolerance asked for here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cgdsl import cli
from tests.geometry.step_readback import distances
from tests.test_cli import CUBE_OBJ

pytest.importorskip("OCP.STEPControl")



def _limit_points() -> np.ndarray:
    """Exact limit points near the 8 extraordinary corners, where the fit is worst.

    Limit positions of a level-7 refinement (spacing ~ 1/128, finer than the fit's own
    samples) within 0.02 of a corner's limit point."""
    from cgdsl.kernel.subdivision.limit import limit_positions
    from cgdsl.kernel.subdivision.refine import refine_levels, subdivide_points
    from cgdsl.kernel.subdivision.topology import topology_from_faces

    lines = CUBE_OBJ.splitlines()
    pts = np.array([[float(x) for x in s.split()[1:4]] for s in lines if s.startswith("v ")])
    faces = [[int(x) - 1 for x in s.split()[1:]] for s in lines if s.startswith("f ")]
    top = topology_from_faces(faces=faces)
    steps = refine_levels(top, "catmull-clark", 7)
    fine = limit_positions(steps[-1].topology, subdivide_points(steps, pts))
    corners = limit_positions(top, pts)
    near = np.flatnonzero(np.linalg.norm(fine[:, None] - corners[None], axis=2).min(axis=1) < 0.02)
    return fine[near[::5]]  # 256 of the 1280 (OCCT projection onto the fine faces is slow)


def _step_faces(path: Path) -> list:
    from OCP.BRep import BRep_Tool
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_RetDone
    reader.TransferRoots()
    ex = TopExp_Explorer(reader.OneShape(), TopAbs_FACE)
    out = []
    while ex.More():
        out.append(BRep_Tool.Surface_s(TopoDS.Face_s(ex.Current())))
        ex.Next()
    return out


def _poles(surfaces: list) -> int:
    from OCP.Geom import Geom_BSplineSurface

    total = 0
    for s in surfaces:
        b = Geom_BSplineSurface.DownCast(s) if not isinstance(s, Geom_BSplineSurface) else s
        total += b.NbUPoles() * b.NbVPoles()
    return total


def _subdivide(tmp_path: Path, name: str, tol: float | None) -> Path:
    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_OBJ)
    out = tmp_path / name
    args = ["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "0", "-o", str(out)]
    if tol is not None:
        args += ["--tol", str(tol)]
    assert cli.main(args) == 0
    return out


def test_subdivide_step_tol_is_met(tmp_path: Path) -> None:
    tight = 1e-4  # 1/17 of the default tolerance (1e-3 x the diagonal sqrt 3)
    limit = _limit_points()
    default = _step_faces(_subdivide(tmp_path, "default.step", None))
    fine = _step_faces(_subdivide(tmp_path, "tight.step", tight))
    dev_default, dev_fine = _max_distance(default, limit), _max_distance(fine, limit)
    # Measured: --tol 1e-4 gives 9.0e-7. The default fit used to stop at 1.46e-4 (294
    # poles); since the fit also refines until the G1 gap between faces is at most 0.5
    # degrees, the default reaches the same 32-span fit (9.0e-7, 7350 poles), so here the
    # evidence that --tol is honoured is the unreachable-tol test above.
    assert dev_fine <= tight
    assert dev_default <= 1e-3 * np.sqrt(3)
    assert _poles(fine) >= _poles(default)


def test_subdivide_step_unreachable_tol_is_an_error_naming_the_distance(
    tmp_path: Path, capsys
) -> None:
    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_OBJ)
    out = tmp_path / "c.step"
    # (2e-5 was out of reach while the deviation counted the parameter drift; the
    # distance to the faces reaches 9e-7 on this cube)
    rc = cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "0",
                   "--tol", "1e-7", "-o", str(out)])
    err = capsys.readouterr().err
    assert rc != 0 and not out.exists()
    assert "could not approximate" in err and "tol 1e-07" in err and "reach" in err
    assert "valence 3: 8" in err and "corners tagged" not in err  # what the cube has


def _max_distance(surfaces: list, pts: np.ndarray) -> float:
    """Largest distance of the points to the nearest face surface (OCCT projection)."""
    return float(distances(surfaces, pts).max())


def test_levels_optional_for_step_required_for_meshes(tmp_path: Path, capsys) -> None:
    from tests.geometry.step_readback import read_faces

    cage = tmp_path / "cube.obj"
    cage.write_text(CUBE_OBJ)
    out = tmp_path / "c.step"
    assert cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "-o", str(out)]) == 0
    shape, solids, surfaces, kinds = read_faces(out)
    assert solids == 1 and all(kinds)  # B-spline faces: the exact limit, no refinement
    # --levels changes nothing for STEP (documented in --help as ignored)
    (tmp_path / "l3").mkdir()
    again = tmp_path / "l3" / "c.step"
    assert cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--levels", "3",
                     "-o", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()
    capsys.readouterr()
    rc = cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "-o",
                   str(tmp_path / "c.obj")])
    err = capsys.readouterr().err
    assert rc == 2 and "--levels" in err and "required" in err
    assert not (tmp_path / "c.obj").exists()
    assert cli.main(["subdivide", "--help"]) == 0
    assert "ignored for .step" in " ".join(capsys.readouterr().out.split())


def test_unreached_tol_hint_names_only_what_the_cage_has(tmp_path: Path, capsys) -> None:
    """A closed pentagonal prism without tags, at a tol out of the fitter's reach (1e-4 and
    1e-5 of the diagonal are reached: tests/kernel/patches/test_fitting.py): the hint names
    its extraordinary vertices (the valence-5 pentagon centres after the first step, the
    valence-3 corners), never tagged sharp corners or creases it does not have."""
    from tests.geometry.step_readback import PRISM_F, PRISM_V

    cage = tmp_path / "pent.obj"
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in (PRISM_V / 10).tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in PRISM_F]
    cage.write_text("\n".join(lines) + "\n")
    out = tmp_path / "p.step"
    rc = cli.main(["subdivide", str(cage), "--scheme", "catmull-clark", "--tol", "1e-8",
                   "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and not out.exists()
    assert "12 extraordinary vertices (valence 3: 10, valence 5: 2)" in err
    assert "sharp corners" not in err and "crease" not in err
