"""A Markdown reference of every registered builtin, generated from the registry.

``python -m cgdsl.eval.reference`` prints it; ``python -m cgdsl.eval.reference --update
docs/language.md`` rewrites the part of that file between the ``<!-- builtins -->`` and
``<!-- /builtins -->`` markers (regenerate after adding builtins).
"""

from __future__ import annotations

import sys
from pathlib import Path

from cgdsl.eval import builtins as _builtins
from cgdsl.eval.registry import BUILTINS, MEMBERS

_builtins.load_all()  # every domain registers its builtins and members

__all__ = ["reference_markdown", "update_markdown_file"]

_BEGIN = "<!-- builtins -->"
_END = "<!-- /builtins -->"

_AREA_TITLES = {
    "core": "Core (math in degrees, lists, strings, output)",
    "geometry": "Geometry (polygons, polyhedra, primitives, transforms, booleans)",
    "curves": "Curves (corner cutting)",
    "surfaces": "Surfaces (cages, subdivision)",
    "intersect": "Intersection",
    "openscad": "OpenSCAD vocabulary (2D shapes, import, projection, minkowski, ...; "
                "see docs/openscad.md)",
    "text": "Text",
}


def _first_line(doc: str | None) -> str:
    if not doc:
        return ""
    return doc.strip().split("\n\n")[0].replace("\n", " ").replace("``", "`")


def reference_markdown() -> str:
    """Markdown tables of builtins (by area) and of members (by value type)."""
    by_area: dict[str, list[str]] = {}
    seen: set[int] = set()
    for name in sorted(BUILTINS):
        fn = BUILTINS[name]
        area = fn.fn.__module__.rsplit(".", 1)[-1]
        alias = id(fn.fn) in seen
        seen.add(id(fn.fn))
        doc = "alias" if alias and name != fn.fn.__name__ else _first_line(fn.doc)
        sig = fn.signature_text().replace("|", "\\|")
        by_area.setdefault(area, []).append(f"| `{sig}` | {doc.replace('|', '/')} |")
    out: list[str] = []
    for area in sorted(by_area, key=lambda a: (a != "core", a)):
        out.append(f"### {_AREA_TITLES.get(area, area.capitalize())}\n")
        out.append("| call | what it does |\n| --- | --- |")
        out.extend(by_area[area])
        out.append("")
    out.append("### Members (`value.name`)\n")
    out.append("| value | member | what it is |\n| --- | --- | --- |")
    for cls in sorted(MEMBERS, key=lambda c: c.__name__):
        for name, entry in sorted(MEMBERS[cls].items()):
            kind = "" if entry.is_property else "(...)"
            doc = _first_line(entry.doc or entry.fn.__doc__).replace("|", "/")
            out.append(f"| {cls.__name__} | `.{name}{kind}` | {doc} |")
    return "\n".join(out) + "\n"


def update_markdown_file(path: Path) -> None:
    """Replace the text between the builtins markers of ``path`` with the reference."""
    text = path.read_text(encoding="utf-8")
    head, sep, rest = text.partition(_BEGIN)
    _, sep2, tail = rest.partition(_END)
    if not sep or not sep2:
        raise SystemExit(f"{path}: markers {_BEGIN} ... {_END} not found")
    path.write_text(f"{head}{_BEGIN}\n{reference_markdown()}{_END}{tail}", encoding="utf-8")


if __name__ == "__main__":  # pragma: no cover
    if len(sys.argv) == 3 and sys.argv[1] == "--update":
        update_markdown_file(Path(sys.argv[2]))
    else:
        print(reference_markdown(), end="")
