"""The one error hierarchy of cgdsl.

Every error a user can cause is a :class:`CgdslError`. Kernel code raises the
subclasses without a span (it knows nothing of scripts); the evaluator attaches
the span of the call that caused it with :meth:`CgdslError.at` before the error
reaches the user. This module imports nothing from the rest of the package, so
every layer (kernel included) may import it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Span:
    """A region of a source file: 1-based line/column, end exclusive."""

    file: str
    line: int
    column: int
    end_line: int
    end_column: int


class CgdslError(Exception):
    """Base of every user-facing error.

    Attributes:
        message: one-line description, without the location prefix.
        span: where in a script the error arose, or None until attached.
        hint: optional extra line ("did you mean `width`?").
    """

    kind = "error"

    def __init__(self, message: str, span: Span | None = None, hint: str | None = None):
        super().__init__(message)
        self.message = message
        self.span = span
        self.hint = hint

    def at(self, span: Span | None) -> CgdslError:
        """Attach ``span`` if none is set yet; returns self for ``raise err.at(s)``."""
        if self.span is None:
            self.span = span
        return self


class SyntaxError_(CgdslError):
    """The script does not parse."""


class EvalError(CgdslError):
    """Evaluation failed: unknown name, wrong type, bad arguments, division by zero..."""


class AssertionFailed(CgdslError):
    """A script's ``assert`` did not hold."""


class ImportFailed(CgdslError):
    """A file to import or read is missing, unreadable or outside the allowed tree."""


class KernelError(CgdslError):
    """Base of errors raised by the numerical kernel."""


class ParameterError(KernelError):
    """A parameter lies outside the region a scheme or theorem needs."""


class TopologyError(KernelError):
    """A mesh is invalid: index out of range, degenerate face, non-manifold edge..."""


class GeometryError(KernelError):
    """Geometry is invalid for an operation (NaN coordinates, open mesh in a boolean...)."""


class BudgetError(KernelError):
    """An operation would exceed the memory/size budget (absurd level counts...)."""


class ExportError(CgdslError):
    """Writing an output file failed or was refused."""


class CgdslWarning(UserWarning):
    """Category for kernel warnings (e.g. parameters outside a G1 region).

    The kernel emits them with :func:`warnings.warn`; the evaluator records them and
    reports them at the script position of the call, in the same format as errors.
    """
