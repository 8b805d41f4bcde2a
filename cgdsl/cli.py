"""The ``cgdsl`` command line: build, check, subdivide, sweep (cgdsl.batch.command).

Exit codes: 0 success, 1 the model is wrong (syntax, evaluation, failed assertion,
invalid geometry, export failure), 2 usage (bad options, unknown ``-D`` parameter or
wrong ``-D`` type, unknown scheme). User errors print ``FILE:LINE:COL: error: ...``
with the source line and a caret, never a Python traceback; an unexpected exception
prints ``internal error: ...`` (with a traceback only when ``CGDSL_DEBUG=1``).
A progress display (rich) appears only when stderr is a terminal.

Signals: SIGINT stops with "interrupted" (130). SIGTERM ends the process at once while
scripts are evaluated (nothing is written then; a Python handler could not run during a
long manifold3d call, which holds the GIL); while files are written it is handled, the
staging folder removed, "terminated" printed and 143 returned. Budgets: ``--max-steps``,
``--max-elements``, ``--max-exports`` and (build) ``--max-output-bytes``
(:mod:`cgdsl.cli_budgets`).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cgdsl
from cgdsl import cli_build
from cgdsl.cli_budgets import budget_flags as _budget_flags
from cgdsl.cli_budgets import budget_values as _budget_values
from cgdsl.cli_build import UsageError as _Usage
from cgdsl.cli_signals import Terminated, sigterm_cleans_up
from cgdsl.errors import CgdslError
from cgdsl.scad import command as scad_command
from cgdsl.terminal import escape_controls, for_stream

EXIT_OK = 0
EXIT_MODEL = 1
EXIT_USAGE = 2

__all__ = ["main", "EXIT_OK", "EXIT_MODEL", "EXIT_USAGE"]


def _parse_defines(items: Sequence[str]) -> dict[str, str]:
    defines: dict[str, str] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise _Usage(f"-D needs name=value, got {item!r}")
        if not (name[0].isalpha() or name[0] == "_") or not name.replace("_", "a").isalnum():
            raise _Usage(f"-D {name}: not a valid parameter name")
        defines[name] = value
    return defines


def _scheme_listing() -> str:
    try:
        import cgdsl.eval.builtins
        from cgdsl.eval import surfaces

        cgdsl.eval.builtins.load_all()  # areas may register schemes there
    except ImportError:
        return "no schemes available"
    schemes = getattr(surfaces, "SCHEMES", {})
    if not schemes:
        return "no schemes available"
    import textwrap

    lines = ["schemes:",
             "  (the options each one takes; --levels, -o and, for .step output, --tol and",
             "  --faceted-fallback go with every scheme)"]
    for name in sorted(schemes):
        handler = schemes[name]
        doc = getattr(handler, "options_doc", None) or getattr(handler, "doc", None) or ""
        if not isinstance(doc, str):
            doc = str(doc)
        takes = _scheme_flags(handler)
        others = [f for f in _CLI_FLAGS.values() if f not in takes]
        lines.append(f"  {name}")
        text = "takes: " + (", ".join(takes) or "only --levels")
        if others:
            text += f" (not {', '.join(others)})"
        lines.append(textwrap.fill(text, 92, initial_indent="      ",
                                   subsequent_indent="        "))
        if doc.strip():
            lines.append(textwrap.fill(doc.strip().splitlines()[0], 92,
                                       initial_indent="      ", subsequent_indent="      "))
    return "\n".join(lines)


#: Scheme options that have a ``cgdsl subdivide`` flag, and the flag.
_CLI_FLAGS = {"boundary": "--boundary", "limit": "--limit", "mu": "--mu", "tol": "--tol",
              "knots": "--knots"}


def _scheme_flags(handler: Any) -> list[str]:
    """The ``subdivide`` flags a registered scheme accepts (its ``options``, or all)."""
    accepted = getattr(handler, "options", None)
    return [flag for opt, flag in _CLI_FLAGS.items() if accepted is None or opt in accepted]


class _SchemesHelp(argparse.Action):
    """``-h`` for ``subdivide``: lists the registered schemes (imported only then)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: Any = argparse.SUPPRESS, help: str | None = None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: Any, values: Any,
                 option_string: str | None = None) -> None:
        parser.epilog = _scheme_listing()
        parser.print_help()
        parser.exit()


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cgdsl",
        description="cgdsl: a declarative modelling language for freeform parts.",
    )
    parser.add_argument("--version", action="version", version=f"cgdsl {cgdsl.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    build = sub.add_parser("build", help="evaluate scripts and write what they export")
    build.add_argument("files", nargs="+", metavar="FILE")
    build.add_argument("-o", "--out", default=".", metavar="DIR|FILE|-",
                       help="output folder (default: current folder), one file (a path "
                       "with an extension), or - for stdout")
    build.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                       help="override a `param` (type-checked against its default)")
    build.add_argument("--report", metavar="REPORT.json", help="write a JSON build report")
    build.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    build.add_argument("--max-steps", type=int, metavar="N",
                       help="evaluation step budget (default 5,000,000)")
    cli_build.add_build_arguments(build)
    _budget_flags(build, output=True)

    check = sub.add_parser("check", help="parse, evaluate and run assertions; write nothing")
    check.add_argument("files", nargs="+", metavar="FILE")
    check.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE")
    check.add_argument("-q", "--quiet", action="store_true")
    check.add_argument("--max-steps", type=int, metavar="N",
                       help="evaluation step budget (default 5,000,000)")
    cli_build.add_check_arguments(check)
    _budget_flags(check, output=False)

    from cgdsl.render import command as render_command  # cgdsl render
    from cgdsl.viewer import command as view_command  # cgdsl view

    render_command.add_parser(sub)
    view_command.add_parser(sub)

    subd = sub.add_parser("subdivide", help="apply a subdivision scheme to a cage file",
                          add_help=False,
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    subd.add_argument("-h", "--help", action=_SchemesHelp,
                      help="show this help (with the available schemes) and exit")
    subd.add_argument("input", metavar="IN", help="cage file (.obj, .off, .stl)")
    subd.add_argument("--scheme", required=True, metavar="NAME")
    subd.add_argument("--levels", type=int, metavar="N",
                      help="refinement levels; required for mesh output (.obj, .off, .stl); "
                      "ignored for .step output, which writes the exact limit surface")
    subd.add_argument("--boundary", choices=["edge-only", "edge-and-corner"],
                      default="edge-only")
    subd.add_argument("--limit", action="store_true", help="push vertices to the limit surface")
    subd.add_argument("--mu", type=float, metavar="M", help="cutting parameter (affine frame)")
    subd.add_argument("--knots", metavar="KNOTS.json", help="knot intervals (non-uniform)")
    subd.add_argument("--tol", type=float, metavar="T",
                      help="for .step output: the maximum deviation from the limit surface; "
                      "otherwise: refine until vertices are within T of their limit")
    subd.add_argument("--faceted-fallback", action="store_true",
                      help="for .step output: write triangles where no exact form can be made")
    subd.add_argument("-o", "--out", required=True, metavar="OUT",
                      help="output file (.obj, .off, .stl, .step)")
    from cgdsl.batch import command as sweep_command  # cgdsl sweep (issue 16)

    sweep_command.add_parser(sub)
    scad_command.add_parser(sub)
    return parser


# ---------------------------------------------------------------------------------------
# Output helpers


def _err(text: str) -> None:
    print(for_stream(text, sys.stderr), file=sys.stderr)


def _out(text: str) -> None:
    """A line on stdout (script text in it is escaped on a terminal)."""
    print(for_stream(text, sys.stdout), flush=True)


@contextmanager
def _progress(total: int, label: str) -> Iterator[Callable[[str], None]]:
    """A rich progress bar (with a spinner) when stderr is a terminal; silent otherwise."""
    if not sys.stderr.isatty() or total < 1:
        yield lambda _desc: None
        return
    try:
        from rich.progress import Progress
    except ImportError:
        yield lambda _desc: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, SpinnerColumn, TextColumn

    columns = (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
               MofNCompleteColumn())
    # stdout is redirected above the bar only when it is that terminal too: into a pipe
    # or a file, echo lines must reach it (rich sent them to the terminal instead)
    with Progress(*columns, transient=True, console=Console(stderr=True),
                  redirect_stdout=sys.stdout.isatty()) as progress:
        task = progress.add_task(label, total=total)

        from rich.markup import escape

        def advance(desc: str) -> None:
            # a file or export name is text, not rich markup (`a[/b]/c.cg` raised MarkupError)
            progress.update(task, advance=1,
                            description=f"{label} {escape(escape_controls(desc))}")

        yield advance


# ---------------------------------------------------------------------------------------
# Commands


def _limits(args: argparse.Namespace) -> Any:
    from cgdsl.eval.evaluator import Limits

    if args.max_steps is not None and args.max_steps < 1:
        raise _Usage("--max-steps must be at least 1")
    changes = {"max_steps": args.max_steps} if args.max_steps is not None else {}
    changes.update(_budget_values(args))
    return Limits(**changes)


def _cmd_check(args: argparse.Namespace) -> int:
    return cli_build.cmd_check(args, limits=_limits(args), progress=_progress,
                               parse_defines=_parse_defines)


def _cmd_build(args: argparse.Namespace) -> int:
    return cli_build.cmd_build(args, limits=_limits(args), progress=_progress,
                               parse_defines=_parse_defines)


def _cmd_subdivide(args: argparse.Namespace) -> int:
    from cgdsl.eval.registry import did_you_mean

    try:
        import cgdsl.eval.builtins
        from cgdsl.eval import surfaces

        cgdsl.eval.builtins.load_all()  # areas may register schemes there
    except ImportError:
        raise _Usage("no schemes available (cgdsl.eval.surfaces is not installed)") from None
    schemes = getattr(surfaces, "SCHEMES", {})
    if args.scheme not in schemes:
        hint = did_you_mean(args.scheme, list(schemes))
        known = ", ".join(sorted(schemes)) or "none"
        raise _Usage(f"unknown scheme `{args.scheme}` (available: {known})"
                     + (f"; {hint}" if hint else ""))
    out = Path(args.out)
    to_step = out.suffix.lower() in (".step", ".stp")
    if args.levels is None and not to_step:
        raise _Usage("--levels N is required for mesh output (.obj, .off, .stl); "
                     "only .step output goes without it")
    if args.levels is not None and args.levels < 0:
        raise _Usage("--levels must be >= 0")
    # STEP holds the exact limit surface of the cage: refinement levels play no part.
    levels = 0 if to_step else args.levels
    from cgdsl.geometry.mesh_io import read_mesh, write_mesh

    options: dict[str, Any] = {"boundary": args.boundary}
    if args.limit:
        options["limit"] = True
    if args.mu is not None:
        options["mu"] = args.mu
    if to_step:  # before the work: without cgdsl[step] a user error naming the extra
        from cgdsl.geometry.optional_deps import require_for_export

        try:
            require_for_export(out.name)
        except CgdslError as exc:
            _err(f"{out}: error: {exc.message}" + (f"\n  = hint: {exc.hint}" if exc.hint else ""))
            return EXIT_MODEL
    if args.tol is not None and not to_step:
        options["tol"] = args.tol
    if args.knots is not None:
        # The scheme handler reads the file, so its errors name the file (exit 1).
        options["knots"] = Path(args.knots)
    handler = schemes[args.scheme]
    accepted = getattr(handler, "options", None)
    if accepted is not None:
        # `--boundary edge-only` is the default for every scheme; the registry drops it
        # where unused. Any other value is a usage error for a scheme without boundary
        # options, like any other flag the scheme does not take.
        wrong = [k for k in options if k not in accepted
                 and not (k == "boundary" and options[k] == "edge-only")]
        if wrong:
            flags = ", ".join(f"--{k}" for k in wrong)
            allowed = ", ".join(_scheme_flags(handler)) or "only --levels"
            refusal = getattr(handler, "refusal", lambda k: None)
            why = "; ".join(r for r in (refusal(k) for k in wrong) if r)
            raise _Usage(f"scheme `{args.scheme}` does not take {flags}"
                         + (f": {why}" if why else "")
                         + f" (it takes: {allowed}; see `cgdsl subdivide --help`)")
    import warnings

    from cgdsl.errors import CgdslWarning
    from cgdsl.eval.guards import numpy_fp_warning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CgdslWarning)
        warnings.simplefilter("always", RuntimeWarning)
        try:
            cage = read_mesh(Path(args.input))
            try:
                surface = surfaces.subdivide(cage, args.scheme, levels, **options)
            except CgdslError as exc:
                if args.input not in exc.message:  # name the file the error is about
                    exc.message = f"{args.input}: {exc.message}"
                    exc.args = (exc.message,)
                raise
            with sigterm_cleans_up():
                if to_step:
                    from cgdsl.geometry.export import write_export

                    # For STEP, --tol is the export tolerance (deviation from the limit).
                    step_options: dict[str, Any] = {} if args.tol is None else {"tol": args.tol}
                    if args.faceted_fallback:
                        step_options["faceted_fallback"] = True
                    write_export(surface, out, step_options)
                else:
                    write_mesh(surface, out)
        finally:
            for w in caught:
                fp = numpy_fp_warning(str(w.message)) if issubclass(
                    w.category, RuntimeWarning) else None
                if issubclass(w.category, CgdslWarning):
                    _err(f"{args.input}: warning: {w.message}")
                elif fp is not None:  # numpy's: named by the file, never raw
                    _err(f"{args.input}: warning: {fp}")
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    _out(f"wrote {out}")
    return EXIT_OK


def _cmd_sweep(args: argparse.Namespace) -> int:
    from cgdsl.batch import command as sweep_command

    return sweep_command.run(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version exit 0, usage errors exit 2
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    commands = {"build": _cmd_build, "check": _cmd_check, "subdivide": _cmd_subdivide,
                "from-scad": scad_command.cmd_from_scad}
    commands["sweep"] = _cmd_sweep
    # SIGTERM ends the process at once while nothing is being written (the default
    # action; a Python handler waited for manifold3d calls that hold the GIL: 133-200 s);
    # while files are written it is an exception, so that the staging folder and
    # temporary files are removed first (sigterm_cleans_up)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        # render/view register their own runner (set_defaults) with their parser
        return _run_command(getattr(args, "command_run", None) or commands[args.command], args)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run_command(command: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    try:
        return command(args)
    except _Usage as exc:
        _err(f"cgdsl {args.command}: error: {exc}")
        return EXIT_USAGE
    except CgdslError as exc:
        from cgdsl.eval.diagnostics import render_error

        _err(render_error(exc, {}))
        return EXIT_MODEL
    except KeyboardInterrupt as exc:
        if isinstance(exc, Terminated):
            _err("terminated")
            return 143
        _err("interrupted")
        return 130
    except BrokenPipeError:
        # output piped into e.g. `head`, which stopped reading: not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115  (avoid a second error at exit)
        except OSError:
            pass
        return EXIT_OK
    except Exception as exc:  # last resort: never a traceback for users
        if os.environ.get("CGDSL_DEBUG") == "1":
            traceback.print_exc()
        _err(f"internal error: {type(exc).__name__}: {exc}")
        if os.environ.get("CGDSL_DEBUG") != "1":
            _err("(this is a bug in cgdsl; rerun with CGDSL_DEBUG=1 for a traceback)")
        return EXIT_MODEL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
