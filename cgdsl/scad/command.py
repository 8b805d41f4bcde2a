"""``cgdsl from-scad IN.scad [-o OUT.cg]``: translate an OpenSCAD file to a .cg script.

Writes OUT.cg (default: IN with the extension .cg; ``-o -`` prints it); a construct the
translator cannot bring over is an error at ``FILE:LINE:COL`` naming it (exit 1), and then
nothing is written. Role: command-line adapter of :mod:`cgdsl.scad`; must not import
``cgdsl.cli`` (which registers it).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from cgdsl.errors import CgdslError

__all__ = ["add_parser", "cmd_from_scad"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``from-scad`` on the ``cgdsl`` subcommand parsers."""
    p = sub.add_parser("from-scad", help="translate an OpenSCAD file into a .cg script")
    p.add_argument("input", metavar="IN.scad")
    p.add_argument("-o", "--out", metavar="OUT.cg",
                   help="the .cg file to write (default: IN.cg beside IN; - for stdout)")
    p.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    return p


def cmd_from_scad(args: argparse.Namespace) -> int:
    """Translate; returns the exit code (0, or 1 for a refused construct)."""
    from cgdsl.eval.diagnostics import render_error
    from cgdsl.scad.emit import translate_file

    src = Path(args.input)
    to_stdout = args.out == "-"
    out = None if args.out is None or to_stdout else Path(args.out)
    if out is not None and out.is_dir():
        out = out / (src.stem + ".cg")
    try:
        result = translate_file(src, out if not to_stdout else Path.cwd() / "stdout.cg")
    except CgdslError as exc:
        sources: dict[str, str] = {}
        span = exc.span
        if span is not None:
            try:
                sources[span.file] = Path(span.file).read_text(encoding="utf-8-sig",
                                                               errors="replace")
            except OSError:
                pass
        print(render_error(exc, sources), file=sys.stderr)
        print("nothing written", file=sys.stderr)
        return 1
    if to_stdout:
        sys.stdout.write(result.text)
        return 0
    target = out if out is not None else src.with_suffix(".cg")
    tmp = target.with_name(target.name + ".tmp")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(result.text, encoding="utf-8")
        os.replace(tmp, target)
    except OSError as exc:
        print(f"error: cannot write {target}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"wrote {target}")
    return 0
