"""cgdsl: a declarative modelling language for freeform parts.

Public API::

    import cgdsl
    result = cgdsl.run("models/bracket.cg", params={"width": 62})   # evaluate, write nothing
    result.exports, result.echoes, result.assertions, result.warnings, result.stats
    cgdsl.run("models/bracket.cg", out_dir="out")                    # also write the exports

Layers: ``cgdsl.grammar`` (parser) -> ``cgdsl.eval`` (evaluator, builtins) ->
``cgdsl.kernel`` (numerics); ``cgdsl.geometry`` (adapters, exporters) beside eval.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from collections.abc import Mapping

    from cgdsl.eval.evaluator import EvalResult

__all__ = ["__version__", "run", "run_source", "parse"]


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
