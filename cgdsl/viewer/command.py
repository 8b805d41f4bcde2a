"""``cgdsl view FILE.cg [--port P] [-D name=value]...``: serve the browser preview.

Registered in cgdsl.cli with ``add_parser`` / ``run``. Listens on 127.0.0.1 only; prints
the address and runs until Ctrl-C (exit 0). Usage errors (no such file, a port in use)
exit 2.

Must not import cgdsl.kernel.
"""

from __future__ import annotations

import argparse
import sys
import webbrowser
from pathlib import Path
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("view", help="preview a script in the browser; rebuilds on save")
    p.set_defaults(command_run=run)
    p.add_argument("file", metavar="FILE")
    p.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default 8765;"
                   " 0 picks a free one)")
    p.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="initial `param` override (the page's form changes it)")
    p.add_argument("--open", action="store_true", help="open the page in a web browser")
    return p


def run(args: argparse.Namespace) -> int:
    from cgdsl.viewer.server import ViewerState, serve

    path = Path(args.file)
    if not path.is_file():
        print(f"cgdsl view: error: no such file: {path}", file=sys.stderr)
        return 2
    if not 0 <= args.port <= 65535:
        print(f"cgdsl view: error: --port {args.port}: not a port number", file=sys.stderr)
        return 2
    defines: dict[str, str] = {}
    for item in args.defines:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            print(f"cgdsl view: error: -D needs name=value, got {item!r}", file=sys.stderr)
            return 2
        defines[name.strip()] = value
    state = ViewerState(path, defines)

    def ready(server: Any) -> None:
        url = f"http://127.0.0.1:{server.server_address[1]}/"
        print(f"cgdsl view: {path} at {url} (Ctrl-C stops)", flush=True)
        if args.open:
            webbrowser.open(url)

    try:
        serve(state, args.port, ready)
    except OSError as exc:
        print(f"cgdsl view: error: cannot listen on 127.0.0.1:{args.port}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    return 0
