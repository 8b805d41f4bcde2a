"""A small parametric model for the sweep tests: a script, an imported library, a mesh.

``write_model(folder)`` writes ``part.cg`` (imports ``lib/parts.cg`` and reads
``cage.obj``) and returns its path. Its facts, known without running cgdsl: with
``holes=false`` the part is the box ``[0, width] x [0, 10] x [0, thick]`` (volume
``10 * width * thick``); ``width >= 100`` fails the assertion on line ASSERT_LINE, column
1; ``thick=0`` fails inside the library, at ``cube(`` on line 2 of ``lib/parts.cg``.
"""

from __future__ import annotations

from pathlib import Path

from cgdsl import cli
from tests.test_cli import CUBE_OBJ

LIB = """\
// a plate; h <= 0 is refused by cube() here, in the library
function plate(w, d, h) = cube([w, d, h]);
"""

CAGE = CUBE_OBJ  # the unit cube cage of the CLI tests

SCRIPT = """\
import "lib/parts.cg" as parts;
param width = 20;
param thick = 3;
param holes = true;
cage = import_mesh("cage.obj");
body = parts.plate(width, 10, thick);
hole = translate([width / 2, 5, -1]) cylinder(r = 2, h = thick + 2);
part = holes ? body - hole : body;
shell = catmull_clark(cage, levels = 2);
assert(width < 100, "width must stay below 100");
export(part, "part.stl");
export(part, "part.3mf");
export(shell, "shell.obj");
"""

ASSERT_LINE = SCRIPT.splitlines().index(
    'assert(width < 100, "width must stay below 100");') + 1
LIB_CUBE = (2, LIB.splitlines()[1].index("cube(") + 1)
EXPORTS = ("part.stl", "part.3mf", "shell.obj")


def write_model(folder: Path, cage: str = CAGE) -> Path:
    (folder / "lib").mkdir(parents=True, exist_ok=True)
    (folder / "lib" / "parts.cg").write_text(LIB)
    (folder / "cage.obj").write_text(cage)
    path = folder / "part.cg"
    path.write_text(SCRIPT)
    return path


def plain_build(script: Path, params: dict[str, str], out: Path) -> dict[str, bytes]:
    """The files of ``cgdsl build script -D k=v ... -o out`` (must succeed)."""
    argv = ["build", str(script), "-o", str(out), "-q"]
    for k, v in params.items():
        argv += ["-D", f"{k}={v}"]
    assert cli.main(argv) == 0
    return {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
