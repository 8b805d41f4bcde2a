"""Hints for OpenSCAD names that are spelled differently in .cg (or do not exist).

:func:`unknown_name_hint` is asked first when a script uses an unknown name, before the
"did you mean" search, so that ``intersection_for`` says how to write it here instead of
suggesting a merely similar name. Builtins that exist are found before any hint is
asked for, so an entry here never hides a real builtin. Pure data and string logic:
imports nothing of cgdsl.
"""

from __future__ import annotations

__all__ = ["OPENSCAD_NAMES", "unknown_name_hint"]

#: OpenSCAD names (modules, functions, old spellings) -> how to write them in .cg.
OPENSCAD_NAMES: dict[str, str] = {
    "intersection_for": (
        "OpenSCAD's intersection_for is `intersection([for (i = list) part(i)])` here"),
    "assign": "`assign` is obsolete in OpenSCAD too: use `let (a = 1, b = 2) expression`",
    "child": "OpenSCAD's old `child(i)` is `children(i)` (inside a module body)",
    "import_stl": "use `import(\"file.stl\")`",
    "import_off": "use `import(\"file.off\")`",
    "import_dxf": "use `import(\"file.dxf\")`",
    "dxf_linear_extrude": "use `linear_extrude(height = h) import(\"file.dxf\")`",
    "dxf_rotate_extrude": "use `rotate_extrude() import(\"file.dxf\")`",
    "parent_module": "modules have no call stack access here; pass the value as a parameter",
    "use": "there is no `use <file>`: write `import \"lib.cg\" as lib;` and call lib.name(...)",
    "include": "there is no `include <file>`: write `import \"lib.cg\" as lib;`",
    "group": "a group of parts is `union(a, b)` (or a module body with several statements)",
    "fill": "not available in this version",
    "roof": "not available in this version",
    "textmetrics": "not available in this version",
    "fontmetrics": "not available in this version",
}


def unknown_name_hint(name: str) -> str | None:
    """The hint for an unknown ``name`` that OpenSCAD knows, or None."""
    return OPENSCAD_NAMES.get(name)
