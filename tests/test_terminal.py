"""Script text on a terminal (cgdsl.terminal): control characters are escaped on a tty
(a real pseudo-terminal here) and passed unchanged into pipes and files."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
from pathlib import Path

from cgdsl.terminal import escape_controls

# an ESC clear-screen, an OSC window-title sequence, a carriage return, a bidi override
SCRIPT = (
    'echo("A\x1b[2J B\x1b]0;pwned\x07 C\\rD \u202eE é\tF");\n'
    'assert(false, "G\x1b[2J H");\n'
)


def test_escape_controls_shows_what_it_replaced():
    assert escape_controls("a\x1b[2Jb") == "a\\x1b[2Jb"
    assert escape_controls("\x00\x07\r\x7f\x9b") == "\\x00\\x07\\x0d\\x7f\\x9b"
    assert escape_controls("\u202eabc\u2066") == "\\u202eabc\\u2066"
    assert escape_controls("line\n\ttab é ü 漢") == "line\n\ttab é ü 漢"


def _run_on_pty(script: Path, tty_stream: str) -> tuple[bytes, bytes]:
    """Run `cgdsl check script` with stdout or stderr on a pseudo-terminal; returns
    (what the terminal received, what the other stream's pipe received)."""
    master, slave = pty.openpty()
    env = dict(os.environ, COLUMNS="200")
    env.pop("CGDSL_DEBUG", None)
    kwargs = {
        "stdout": {"stdout": slave, "stderr": subprocess.PIPE},
        "stderr": {"stdout": subprocess.PIPE, "stderr": slave},
        "both": {"stdout": slave, "stderr": slave},
    }[tty_stream]
    proc = subprocess.Popen([sys.executable, "-m", "cgdsl", "check", str(script)],
                            stdin=subprocess.DEVNULL, env=env, **kwargs)
    os.close(slave)
    received = b""
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            break
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        received += chunk
    os.close(master)
    pipe = {"stdout": proc.stderr, "stderr": proc.stdout}.get(tty_stream)
    other = pipe.read() if pipe is not None else b""
    proc.wait(timeout=60)
    assert proc.returncode == 1  # the failed assertion
    return received, other


def test_echo_on_a_terminal_is_escaped(tmp_path: Path):
    script = tmp_path / "esc.cg"
    script.write_bytes(SCRIPT.encode("utf-8"))
    shown, piped_err = _run_on_pty(script, "stdout")
    assert b"\x1b" not in shown and b"\x07" not in shown and b"\r" not in shown.replace(
        b"\r\n", b"\n")  # the terminal itself turns \n into \r\n
    text = shown.decode("utf-8")
    assert "echo: A\\x1b[2J B\\x1b]0;pwned\\x07 C\\x0dD \\u202eE é\tF" in text
    # stderr is a pipe here: the assertion message goes there unchanged
    assert b"G\x1b[2J H" in piped_err


def test_diagnostics_on_a_terminal_are_escaped(tmp_path: Path):
    script = tmp_path / "esc.cg"
    script.write_bytes(SCRIPT.encode("utf-8"))
    shown, piped_out = _run_on_pty(script, "stderr")
    # (rich's progress display on the terminal has escapes of its own; script text has none)
    assert b"\x1b[2J" not in shown and b"\x1b]0;pwned" not in shown
    assert "assertion failed: G\\x1b[2J H" in shown.decode("utf-8")
    # stdout is a pipe here: the echo reaches it unchanged
    assert "A\x1b[2J B\x1b]0;pwned\x07 C\rD \u202eE é\tF".encode() in piped_out


def test_an_interactive_session_sees_no_script_escapes(tmp_path: Path):
    # both streams on one terminal: the echo goes above rich's progress bar, escaped
    script = tmp_path / "esc.cg"
    script.write_bytes(SCRIPT.encode("utf-8"))
    shown, _ = _run_on_pty(script, "both")
    assert b"\x1b[2J" not in shown and b"\x1b]0;pwned" not in shown and b"\x07" not in shown
    text = shown.decode("utf-8")
    assert "echo: A\\x1b[2J B\\x1b]0;pwned\\x07 C\\x0dD \\u202eE" in text
    assert "assertion failed: G\\x1b[2J H" in text


def test_names_that_look_like_rich_markup_are_shown_as_text(tmp_path: Path):
    # a folder `a[` holding a folder `b]`: the path reads `a[/b]/c.cg`, a closing markup tag
    folder = tmp_path / "a[" / "b]"
    folder.mkdir(parents=True)
    script = folder / "c.cg"
    script.write_text('export(cube(1), "x[/y].stl");\n')
    out = tmp_path / "out"
    master, slave = pty.openpty()
    env = dict(os.environ, COLUMNS="200")
    env.pop("CGDSL_DEBUG", None)
    proc = subprocess.Popen([sys.executable, "-m", "cgdsl", "build", str(script), "-o", str(out)],
                            stdin=subprocess.DEVNULL, stdout=slave, stderr=slave, env=env)
    os.close(slave)
    shown = b""
    while select.select([master], [], [], 60)[0]:
        try:
            chunk = os.read(master, 65536)
        except OSError:
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    assert proc.wait(timeout=60) == 0, shown.decode("utf-8", "replace")
    assert (out / "x[" / "y].stl").stat().st_size > 84  # a binary STL with triangles
    assert b"internal error" not in shown
