"""Text for a terminal: control characters from scripts are shown escaped, not obeyed.

A script's strings reach the terminal through ``echo``, assertion messages and source lines
in diagnostics; an ESC in them (``\\x1b[2J`` clears the screen) or a carriage return would act
on the user's terminal. When the stream is a terminal, C0/C1 control characters (except
newline and tab) and the Unicode bidirectional overrides are written as Python-style escapes
(``\\x1b``, ``\\u202e``); into a pipe or a file the text goes unchanged.

Used by the command line only; imports nothing of cgdsl.
"""

from __future__ import annotations

import re
from typing import TextIO

__all__ = ["escape_controls", "for_stream"]

_CONTROLS = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def escape_controls(text: str) -> str:
    """``text`` with every control character (but newline and tab) escaped."""
    return _CONTROLS.sub(_escape, text)


def for_stream(text: str, stream: TextIO) -> str:
    """``text`` escaped when ``stream`` is a terminal, unchanged otherwise.

    A stream that rich's progress display redirected is judged by the file behind it
    (rich 13.0 answered ``isatty()`` False for it).
    """
    stream = getattr(stream, "rich_proxied_file", stream)
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError, OSError):
        tty = False
    return escape_controls(text) if tty else text
