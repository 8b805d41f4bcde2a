"""Command-line flags for the evaluation and output budgets of ``cgdsl build``/``check``.

``--max-exports N`` (export requests per script), ``--max-output-bytes SIZE`` (bytes a
build writes in all; ``SIZE`` may end in K, M or G) and ``--max-elements N`` (list items
one operation may walk; see :mod:`cgdsl.eval.guards`). Defaults are those of
:class:`cgdsl.eval.evaluator.Limits`. A malformed value is an argparse usage error
(exit 2).

Imports nothing from the evaluator at import time (the CLI starts fast).
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["budget_flags", "budget_values", "parse_size"]

_UNITS = {"": 1, "K": 1024, "M": 1024**2, "G": 1024**3}


def parse_size(text: str) -> int:
    """``"300M"`` -> 314572800; plain digits are bytes. Raises ArgumentTypeError."""
    raw = text.strip().upper().removesuffix("B")
    unit = raw[-1:] if raw[-1:] in ("K", "M", "G") else ""
    digits = raw[: len(raw) - len(unit)]
    if not digits.isdigit() or int(digits) < 1:
        raise argparse.ArgumentTypeError(f"expected a size like 500M or 2G, got {text!r}")
    return int(digits) * _UNITS[unit]


def _count(text: str) -> int:
    if not text.strip().isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return int(text)


def budget_flags(parser: argparse.ArgumentParser, output: bool) -> None:
    """Add the budget flags to a subcommand (``output``: also the bytes written)."""
    parser.add_argument("--max-exports", type=_count, metavar="N",
                        help="export requests per script (default 1,000)")
    parser.add_argument("--max-elements", type=_count, metavar="N",
                        help="list items one operation may walk, shared sublists counted "
                        "each time (default 20,000,000)")
    if output:
        parser.add_argument("--max-output-bytes", type=parse_size, metavar="SIZE",
                            help="bytes the build may write in all, e.g. 2G (default 256M)")


def budget_values(args: argparse.Namespace) -> dict[str, Any]:
    """The Limits fields the flags set (only those given)."""
    values: dict[str, Any] = {}
    for flag, field in (("max_exports", "max_exports"), ("max_elements", "max_elements"),
                        ("max_output_bytes", "max_output_bytes")):
        value = getattr(args, flag, None)
        if value is not None:
            values[field] = value
    return values
