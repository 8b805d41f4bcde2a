"""Running Python code for a script operation, with the operation's span on its errors.

``guarded_call`` turns the exceptions and warnings of library code (geometry, exporters)
into the typed errors of :mod:`cgdsl.errors` at the script position. Re-exported by
:mod:`cgdsl.eval.evaluator`.

Must not import the evaluator, lark or the geometry adapters.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from cgdsl.errors import BudgetError, CgdslError, CgdslWarning, Span
from cgdsl.eval import registry
from cgdsl.eval.values import to_value


def guarded_call(
    interp: Any, name: str, span: Span | None, thunk: Callable[[], Any], convert: bool = True
) -> Any:
    """Run Python code for a script operation: attach ``span`` to its errors and warnings.

    ``interp`` only needs a ``warn(message, span)`` method. With ``convert`` the result
    is normalized into a script value.
    """
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = thunk()
            return to_value(result) if convert else result
        except CgdslError as exc:
            if exc.span is None and not exc.message.startswith(name):
                exc.message = f"{name}: {exc.message}"
                exc.args = (exc.message,)
            raise exc.at(span) from None
        except MemoryError:
            raise BudgetError(f"{name}: out of memory", span) from None
        except (RecursionError, BrokenPipeError):
            raise
        except Exception as exc:
            if os.environ.get("CGDSL_DEBUG") == "1":
                raise
            raise registry.InternalError(
                f"{name}: internal error: {type(exc).__name__}: {exc}", span,
                "this is a bug in cgdsl; rerun with CGDSL_DEBUG=1 for a traceback") from exc
        finally:
            for w in caught:
                if issubclass(w.category, CgdslWarning):
                    interp.warn(f"{name}: {w.message}", span)
