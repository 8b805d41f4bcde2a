"""The ``cgdsl sweep`` command (registered by :mod:`cgdsl.cli` with two lines).

``cgdsl sweep FILE.cg [--grid NAME=SPEC]... [--table FILE] [-o DIR] [-j N]
[--executor local|dask|dask-local] [--scheduler tcp://HOST:PORT] [--cache DIR |
--no-cache] [--max-steps N] [-q]``

Exit codes as for ``build``: 0 every variant was built, 1 some variant failed (the others
are written; each failure printed as ``FILE:LINE:COL: error: ...``), 2 usage (a bad grid
or table, a parameter the script does not declare, an executor that cannot be used).
A progress bar over the variants appears only when stderr is a terminal.

Imports :mod:`cgdsl.batch.runner` (and rich for the bar); not :mod:`cgdsl.cli`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from cgdsl.errors import CgdslError

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an argparse subparsers object."""
    p = sub.add_parser(
        "sweep", help="build every variant of a script over a grid or table of parameters",
        description="Build every variant of a script into DIR/<variant>/ (with its report) "
                    "and write DIR/sweep.json and DIR/sweep.csv. Unchanged variants come "
                    "from the cache.")
    p.add_argument("file", metavar="FILE.cg", help="the script")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=SPEC",
                   help="a grid axis: NAME=start:stop[:step] (stop included), "
                        "NAME=[a,b,...] or NAME=value; several --grid make a product")
    p.add_argument("--table", metavar="FILE",
                   help="variants from a .csv (header = parameter names, optional `name` "
                        "column) or .json (a list of objects, or OpenSCAD Customizer "
                        "parameter sets)")
    p.add_argument("-o", "--out", metavar="DIR",
                   help="output folder (default: <script name>_sweep)")
    p.add_argument("-j", "--jobs", type=int, metavar="N",
                   help="worker processes (default: the number of cores; 1 builds here)")
    p.add_argument("--executor", default="local", choices=("local", "dask", "dask-local"),
                   help="local processes (default), an existing Dask cluster, or a Dask "
                        "LocalCluster started for this sweep (the last two need "
                        "cgdsl[cluster])")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="the Dask scheduler for --executor dask")
    cache = p.add_mutually_exclusive_group()
    cache.add_argument("--cache", metavar="DIR", help="cache folder (default: DIR/.cache)")
    cache.add_argument("--no-cache", action="store_true", help="build every variant")
    p.add_argument("--max-steps", type=int, metavar="N",
                   help="evaluation step budget of each variant")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print only errors and the summary line")
    return p


def _err(text: str) -> None:
    print(text, file=sys.stderr)


@contextmanager
def _bar(total: int) -> Iterator[Callable[[str], None]]:
    """A rich progress bar over the variants when stderr is a terminal; else nothing."""
    if total < 1 or not sys.stderr.isatty():
        yield lambda _name: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), transient=True,
                  console=Console(stderr=True)) as progress:
        task = progress.add_task("sweep", total=total)

        def advance(name: str) -> None:
            progress.update(task, advance=1, description=f"sweep {name}")

        yield advance


def _count(args: argparse.Namespace) -> int:
    """How many variants (for the bar); 0 when the spec is wrong (sweep reports it)."""
    from cgdsl.batch.variants import VariantSpecError, make_variants, parse_grid, read_table

    try:
        table = read_table(args.table) if args.table else None
        return len(make_variants(parse_grid(args.grid), table))
    except VariantSpecError:
        return 0


def run(args: argparse.Namespace) -> int:
    """Run ``cgdsl sweep``; returns the exit code."""
    from cgdsl.batch.runner import SweepUsageError, sweep
    from cgdsl.eval.diagnostics import render_error

    out = Path(args.out) if args.out else Path(f"{Path(args.file).stem}_sweep")
    failed: list[str] = []

    with _bar(_count(args)) as advance:
        def on_result(row: dict[str, Any], report: dict[str, Any]) -> None:
            advance(row["name"])
            if row["status"] != "ok":
                failed.append(row["name"])
                _err(f"variant {row['name']}: "
                     + (report.get("error_text") or row["error"] or "failed"))
            elif not args.quiet:
                how = "cached" if row["cached"] else f"{row['seconds']:.2f} s"
                print(f"ok {row['name']} ({how})", flush=True)

        try:
            rows = sweep(args.file, grid=args.grid, table=args.table,
                         executor=args.executor, jobs=args.jobs, out_dir=out,
                         cache=False if args.no_cache else (args.cache or True),
                         scheduler=args.scheduler, max_steps=args.max_steps,
                         on_result=on_result)
        except SweepUsageError as exc:
            _err(f"cgdsl sweep: error: {exc}")
            return 2
        except CgdslError as exc:
            _err(render_error(exc, {}))
            return 1
        except OSError as exc:
            _err(f"error: cannot write the sweep into {out}: {exc.strerror or exc}")
            return 1
    cached = sum(1 for r in rows if r["cached"])
    ok = sum(1 for r in rows if r["status"] == "ok")
    print(f"{len(rows)} variant{'s' if len(rows) != 1 else ''}: {ok} ok ({cached} from the "
          f"cache), {len(rows) - ok} failed; summary in {out / 'sweep.json'} and "
          f"{out / 'sweep.csv'}", flush=True)
    return 1 if failed else 0
