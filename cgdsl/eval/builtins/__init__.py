"""The builtin library: importing this package registers every builtin.

``core`` (this area) is always imported. Domain modules are imported by name; a module
that does not exist yet is skipped, but an ImportError raised *inside* an existing
module (a broken import of its own) propagates, so mistakes are not hidden.
Add one name per domain to ``_DOMAINS`` (additive edits only).
"""

from __future__ import annotations

import importlib
import importlib.util

from cgdsl.eval.builtins import core  # noqa: F401  (registers the core builtins)

_DOMAINS = (
    "geometry",
    "curves",
    "surfaces",
    "intersect",
)

loaded: list[str] = ["core"]

for _domain in _DOMAINS:
    _name = f"{__name__}.{_domain}"
    if importlib.util.find_spec(_name) is None:
        continue  # that area has not written its builtins yet
    importlib.import_module(_name)
    loaded.append(_domain)
