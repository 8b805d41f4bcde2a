"""``cgdsl render FILE.cg -o OUT.png``: a picture of what a script exports, headless.

Registered in cgdsl.cli with ``add_parser`` / ``run``. Exit codes as the other commands:
0 written, 1 the model is wrong (nothing written), 2 usage (bad --view/--size/--show/
--camera or -D). Several views (``--view iso,front,top``, or ``--view sheet``) make a
contact sheet.

Must not import cgdsl.kernel.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run"]

_EPILOG = """views: iso, iso-back, iso-below, front, back, left, right, top, bottom, or
sheet (iso, front, top, right in one image); several comma-separated views make a contact
sheet. layers (--show): cage, creases, knots, sections, edges, all, none
(default: creases,sections,edges)."""


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("render", help="draw what a script exports into a PNG (headless)",
                       epilog=_EPILOG)
    p.set_defaults(command_run=run)
    p.add_argument("file", metavar="FILE")
    p.add_argument("-o", "--out", required=True, metavar="OUT.png", help="the picture")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="override a `param` (type-checked against its default)")
    p.add_argument("--view", default="iso", help="named view(s), comma-separated")
    p.add_argument("--camera", metavar="EX,EY,EZ,CX,CY,CZ[,UX,UY,UZ]",
                   help="perspective camera: eye, center, up (default up +Z)")
    p.add_argument("--size", default="1024x768", metavar="WxH", help="pixels (of each view)")
    p.add_argument("--show", default=None, metavar="LAYERS",
                   help="comma-separated layers to draw")
    p.add_argument("--antialias", type=int, default=1, metavar="N",
                   help="supersample N x N per pixel (1..4, default 1: off)")
    p.add_argument("--max-steps", type=int, metavar="N",
                   help="evaluation step budget (default 5,000,000)")
    p.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    return p


def _err(text: str) -> None:
    print(text, file=sys.stderr)


def _parse_defines(items: list[str]) -> dict[str, str] | str:
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            return f"-D needs name=value, got {item!r}"
        out[name] = value
    return out


def run(args: argparse.Namespace) -> int:
    """The ``render`` command; returns the exit code."""
    from cgdsl.geometry.files import atomic_write_bytes
    from cgdsl.render import (
        SHEET_VIEWS,
        VIEWS,
        RenderOptions,
        check_pixels,
        parse_show,
        parse_size,
        render_png,
    )
    from cgdsl.render.camera import parse_camera
    from cgdsl.render.evaluate import evaluate_for_display

    def usage(msg: str) -> int:
        _err(f"cgdsl render: error: {msg}")
        return 2

    out = Path(args.out)
    if out.suffix.lower() != ".png":
        return usage(f"-o {args.out}: the picture must be a .png file")
    try:
        width, height = parse_size(args.size)
        show = parse_show(args.show)
        camera = None
        if args.camera:
            eye, center, up = parse_camera(args.camera)
            camera = (tuple(eye), tuple(center), tuple(up))
    except ValueError as exc:
        return usage(str(exc))
    views = [v.strip() for v in args.view.split(",") if v.strip()]
    if views == ["sheet"]:
        views = list(SHEET_VIEWS)
    bad = [v for v in views if v not in VIEWS]
    if bad or not views:
        return usage(f"--view: unknown view '{bad[0] if bad else ''}' "
                     f"(use {', '.join(VIEWS)}, sheet)")
    if camera is not None and len(views) > 1:
        return usage("--camera draws one picture: it cannot go with several views")
    if not 1 <= args.antialias <= 4:
        return usage(f"--antialias {args.antialias}: must be 1..4")
    if args.max_steps is not None and args.max_steps < 1:
        return usage("--max-steps must be at least 1")
    try:
        check_pixels(width, height * len(views), args.antialias)
    except ValueError as exc:
        return usage(f"--size/--antialias: {exc}")
    defines = _parse_defines(args.defines)
    if isinstance(defines, str):
        return usage(defines)
    outcome = evaluate_for_display(args.file, defines, args.max_steps)
    if not args.quiet:
        for line in outcome.echoes:
            print(line)
    for w in outcome.warnings:
        _err(w)
    if outcome.error is not None:
        _err(outcome.error)
        _err("nothing written: fix the errors above")
        return 2 if outcome.usage_error else 1
    if not outcome.values:
        _err(f"{args.file}: error: nothing to render: the script exports no geometry")
        return 1
    opts = RenderOptions(width, height, views[0], camera, show, supersample=args.antialias)
    data = render_png(outcome.values, opts, views)
    try:
        atomic_write_bytes(out, data)
    except OSError as exc:
        _err(f"error: cannot write {out}: {exc.strerror or exc}")
        return 1
    if not args.quiet:
        print(f"wrote {out}")
    return 0
