"""Which files a script may read: the hard-link rule beside the folder-tree confinement.

A script reads files only in its own folder tree (``import``, ``import_mesh``, knot files):
:meth:`cgdsl.eval.evaluator.Interpreter.resolve_path` resolves symbolic links and refuses
any path that ends up outside. A hard link cannot be told apart from the file it links to:
the same inode has several names, one of them possibly outside the tree (a link made to
``~/.ssh/id_rsa`` reads as an ordinary file in the folder). So a regular file with more than
one link is refused, with a hint to copy it. (Checked when the path is resolved; a file
swapped between that check and the read is not covered.)

Part of eval; imports only :mod:`cgdsl.errors` and the standard library.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from cgdsl.errors import ImportFailed, Span

__all__ = ["refuse_hard_links"]


def refuse_hard_links(resolved: Path, path: str, span: Span | None) -> None:
    """Raise ImportFailed when ``resolved`` is a regular file with more than one hard link.

    A path that cannot be examined is left to the caller's own checks.
    """
    try:
        st = os.stat(resolved)
    except OSError:
        return
    if stat.S_ISREG(st.st_mode) and st.st_nlink > 1:
        raise ImportFailed(
            f"{path} has {st.st_nlink} hard links: scripts may not read hard-linked files "
            "(another name of the same file may be outside the script's folder tree)",
            span,
            f"copy the file instead of linking it (cp {path} {path}.copy && mv {path}.copy {path})",
        )
