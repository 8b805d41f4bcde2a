"""cgdsl: a declarative modelling language for freeform parts.

Public API::

    import cgdsl
    result = cgdsl.run("models/bracket.cg", params={"width": 62})   # evaluate, write nothing
    result.exports, result.echoes, result.assertions, result.warnings, result.stats
    cgdsl.run("models/bracket.cg", out_dir="out")                    # also write the exports
    rows = cgdsl.sweep("models/bracket.cg", grid={"width": "40:80:10"}, out_dir="out")

Layers: ``cgdsl.grammar`` (parser) -> ``cgdsl.eval`` (evaluator, builtins) ->
``cgdsl.kernel`` (numerics); ``cgdsl.geometry`` (adapters, exporters) beside eval.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from cgdsl.version import __version__

if TYPE_CHECKING:
    from collections.abc import Mapping

    from cgdsl.eval.evaluator import EvalResult

__all__ = ["__version__", "run", "run_source", "parse", "sweep"]


def run(
    path: str | Path,
    params: Mapping[str, Any] | None = None,
    out_dir: str | Path | None = None,
    max_steps: int | None = None,
) -> EvalResult:
    """Evaluate a .cg script and return the evaluated model.

    Args:
        path: the script.
        params: parameter overrides, like ``-D``: values, or strings parsed as .cg
            expressions; each is type-checked against the ``param``'s default.
        out_dir: when given, the exports are written there (all or nothing) and
            listed in ``result.written``; otherwise nothing is written.
        max_steps: evaluation step budget (default 5,000,000).

    Returns:
        An :class:`cgdsl.eval.evaluator.EvalResult` with exports, echoes, assertion
        results, warnings, resolved params and statistics.

    Raises:
        cgdsl.errors.CgdslError: syntax, evaluation, assertion or export errors (render
            them with :func:`cgdsl.eval.diagnostics.render_error`).
    """
    from cgdsl.eval.evaluator import Limits, evaluate_file
    from cgdsl.render.notebook import install

    install()  # pictures of the result in notebooks
    limits = Limits() if max_steps is None else Limits(max_steps=max_steps)
    result = evaluate_file(path, params, limits)
    if out_dir is not None:
        from cgdsl.eval.build import write_exports

        write_exports(result, Path(out_dir))
    return result


def run_source(
    text: str, params: Mapping[str, Any] | None = None, file: str = "<input>"
) -> EvalResult:
    """Evaluate .cg source text (imports resolve against the current folder)."""
    from cgdsl.eval.evaluator import evaluate_source
    from cgdsl.render.notebook import install

    install()  # pictures of the result in notebooks
    return evaluate_source(text, file, params)


def parse(text: str, file: str = "<input>") -> Any:
    """Parse .cg source into its AST (:class:`cgdsl.grammar.ast.Program`)."""
    from cgdsl.grammar.parser import parse as _parse

    return _parse(text, file)


def sweep(
    path: str | Path,
    grid: Any = None,
    table: Any = None,
    executor: str = "local",
    jobs: int | None = None,
    out_dir: str | Path = "sweep",
    cache: bool | str | Path = True,
    **options: Any,
) -> list[dict[str, Any]]:
    """Build every variant of a script over a grid/table; returns the summary rows.

    ``grid`` maps names to values or ``"start:stop:step"`` texts, ``table`` is a
    .csv/.json file or a list of dicts, ``executor`` is ``"local"`` (``jobs``
    processes), ``"dask"`` (with ``scheduler="tcp://HOST:PORT"``) or ``"dask-local"``;
    each variant goes to ``out_dir/<name>/``, with ``out_dir/sweep.json`` and
    ``sweep.csv``; ``cache`` is True (``out_dir/.cache``), a folder, or False. See
    :func:`cgdsl.batch.runner.sweep` for every option and the row fields.
    """
    from cgdsl.batch.runner import sweep as _sweep

    return _sweep(path, grid=grid, table=table, executor=executor, jobs=jobs,
                  out_dir=out_dir, cache=cache, **options)
