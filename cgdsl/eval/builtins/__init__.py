"""The builtin library: importing this package registers every builtin.

``core`` (this area) is always imported. Domain modules are imported by name; a module
that does not exist yet is skipped, but an ImportError raised *inside* an existing
module (a broken import of its own) propagates, so mistakes are not hidden.
Add one name per domain to ``_DOMAINS`` (additive edits only).
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Sequence

from cgdsl.eval import members  # noqa: F401  (member access on model values)
from cgdsl.eval.builtins import core  # noqa: F401  (registers the core builtins)

_DOMAINS = (
    "geometry",
    "curves",
    "surfaces",
    "intersect",
    "nets",
    "nonuniform",
    "color",
)


def load_domains(package: str, domains: Sequence[str]) -> list[str]:
    """Import ``package.<domain>`` for each domain that exists; returns those loaded."""
    done: list[str] = []
    for domain in domains:
        name = f"{package}.{domain}"
        if importlib.util.find_spec(name) is None:
            continue  # that area has not written its builtins yet
        importlib.import_module(name)  # errors inside an existing module propagate
        done.append(domain)
    return done


loaded: list[str] = ["core", *load_domains(__name__, _DOMAINS)]
