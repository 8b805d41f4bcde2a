"""Rendering errors and warnings as ``FILE:LINE:COL: error: message`` with a caret.

Format (the same for warnings with ``warning:``)::

    box.cg:3:5: error: unknown name `widht`
        3 | x = widht * 2;
          |     ^^^^^
          = hint: did you mean `width`?

The source line is shown with tabs kept so the caret lines up; a span that runs past
its first line is underlined to the end of that line.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from cgdsl.errors import CgdslError, Span

__all__ = ["Diagnostic", "render", "render_error", "render_warning"]

_MAX_LINE = 160  # longer source lines are shown as a window around the span
_WINDOW_BEFORE = 60


@dataclass(frozen=True)
class Diagnostic:
    """A message at a place: an error or a warning, ready to render."""

    kind: str  # "error" or "warning"
    message: str
    span: Span | None
    hint: str | None = None


def render(diag: Diagnostic, sources: Mapping[str, str]) -> str:
    """Render one diagnostic with its source excerpt (no trailing newline)."""
    span = diag.span
    if span is None:
        head = f"{diag.kind}: {diag.message}"
        return head + (f"\n  = hint: {diag.hint}" if diag.hint else "")
    lines = [f"{span.file}:{span.line}:{span.column}: {diag.kind}: {diag.message}"]
    text = sources.get(span.file)
    if text is not None:
        src_lines = text.split("\n")
        if 1 <= span.line <= len(src_lines):
            src = src_lines[span.line - 1].rstrip("\r")
            number = str(span.line)
            gutter = " " * len(number)
            start = max(span.column - 1, 0)
            if span.end_line == span.line:
                end = max(span.end_column - 1, start + 1)
            else:
                end = max(len(src), start + 1)
            if len(src) > _MAX_LINE:
                # show a window around the span so a huge generated line stays readable
                lo = max(0, start - _WINDOW_BEFORE)
                hi = min(len(src), lo + _MAX_LINE)
                end = min(end, hi)
                src = ("..." if lo else "") + src[lo:hi] + ("..." if hi < len(src) else "")
                shift = lo - (3 if lo else 0)
                start, end = start - shift, end - shift
            # keep tabs so the caret lines up under tab-indented code
            pad = "".join("\t" if ch == "\t" else " " for ch in src[:start])
            lines.append(f"    {number} | {src}")
            lines.append(f"    {gutter} | {pad}{'^' * (end - start)}")
            if diag.hint:
                lines.append(f"    {gutter} = hint: {diag.hint}")
            return "\n".join(lines)
    if diag.hint:
        lines.append(f"  = hint: {diag.hint}")
    return "\n".join(lines)


def render_error(err: CgdslError, sources: Mapping[str, str]) -> str:
    """Render a :class:`CgdslError` as an ``error:`` diagnostic."""
    return render(Diagnostic("error", err.message, err.span, err.hint), sources)


def render_warning(message: str, span: Span | None, sources: Mapping[str, str]) -> str:
    """Render a warning."""
    return render(Diagnostic("warning", message, span), sources)
