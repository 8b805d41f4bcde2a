"""Regenerate tests/scad/openscad_reference.json: OpenSCAD's own export of its examples.

For each of the 48 files under /usr/share/openscad/examples (Debian's openscad 2021.01, with
openscad-mcad installed: example023 uses MCAD),
``openscad -o NAME.stl`` (or ``.dxf`` for 2D results), measured by trimesh / ezdxf
(tests/scad/measure.py). The reference comes from OpenSCAD, an independent program;
the test compares cgdsl's build of each translated example with it.

    PYTHONPATH=. .venv/bin/python tests/scad/make_reference.py    # about 4 minutes
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.scad.measure import EXAMPLES, example_names, openscad_reference  # noqa: E402

OUT = Path(__file__).with_name("openscad_reference.json")
MCAD = Path("/usr/share/openscad/libraries/MCAD")


def main() -> int:
    version = subprocess.run(["openscad", "--version"], capture_output=True, text=True)
    if not MCAD.is_dir():
        print("install openscad-mcad first (Old/example023 uses MCAD/fonts.scad)")
        return 1
    refs: dict[str, object] = {"openscad": (version.stderr or version.stdout).strip(),
                               "libraries": "openscad-mcad 2019.05 (MCAD, used by "
                                            "Old/example023)",
                               "examples": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name in example_names():
            ref = openscad_reference(EXAMPLES / f"{name}.scad", Path(tmp))
            refs["examples"][name] = ref  # type: ignore[index]
            print(name, ref, flush=True)
    OUT.write_text(json.dumps(refs, indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
