"""What a run of a script records: its limits, exports, echoes, assertions, warnings.

The plain data of :mod:`cgdsl.eval.evaluator` (``Limits``, ``EvalResult`` and the records
it holds, ``ParamError``); re-exported there, so ``from cgdsl.eval.evaluator import Limits``
keeps working.

Must not import lark, the grammar, the evaluator or the geometry adapters (plain data).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cgdsl.display import ResultDisplay
from cgdsl.errors import EvalError, Span
from cgdsl.eval import guards


class ParamError(EvalError):
    """A ``-D name=value`` override is wrong (unknown name, wrong type): a usage error."""


@dataclass(frozen=True)
class Limits:
    """Bounds that keep evaluation finite.

    Attributes:
        max_steps: expression evaluations per run (a budget against endless loops).
        max_depth: nested script function calls (recursion depth).
        max_list: elements in one list, range or comprehension.
        max_string: characters in one string.
        max_elements: list items one operation may walk in one value, shared sublists
            counted each time they appear (see :mod:`cgdsl.eval.guards`).
        max_exports: ``export(...)`` requests per script.
        max_output_bytes: bytes a build may write in all (checked while writing).
    """

    max_steps: int = 5_000_000
    max_depth: int = 1000
    max_list: int = 2_000_000
    max_string: int = 10_000_000
    max_elements: int = guards.MAX_ELEMENTS
    max_exports: int = 1000
    max_output_bytes: int = 256 * 1024**2


@dataclass(frozen=True)
class Export:
    """One ``export(value, "name.ext", options...)`` request."""

    value: Any
    name: str
    options: Mapping[str, Any]
    span: Span | None


@dataclass(frozen=True)
class Echo:
    text: str
    span: Span | None


@dataclass(frozen=True)
class AssertionResult:
    passed: bool
    message: str
    span: Span | None


@dataclass(frozen=True)
class WarningRecord:
    message: str
    span: Span | None
    count: int = 1


@dataclass(repr=False)
class EvalResult(ResultDisplay):
    """What running a script produced (nothing is written until asked).

    Attributes:
        path: the script file (None for source text).
        file: the label used in spans and messages.
        exports: the export requests, in script order.
        echoes: echo output, in order.
        assertions: every assertion evaluated, passed or not.
        warnings: warnings with their spans (duplicates counted, not repeated).
        params: the resolved value of each ``param``.
        names: the top-level names of the script.
        stats: evaluation statistics (steps, calls, max_depth, seconds...).
        sources: the source text of every file involved, by label (for rendering).
        written: report data of the files written (filled by the build step).
    """

    path: Path | None
    file: str
    exports: list[Export]
    echoes: list[Echo]
    assertions: list[AssertionResult]
    warnings: list[WarningRecord]
    params: dict[str, Any]
    names: dict[str, Any]
    stats: dict[str, Any]
    sources: dict[str, str]
    written: list[dict[str, Any]] = field(default_factory=list)
