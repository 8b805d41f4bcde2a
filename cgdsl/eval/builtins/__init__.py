"""The builtin library: importing this package registers the core builtins.

``core`` (this area) and the member access of model values are always imported. The
domain modules (``_DOMAINS``) register the rest; they pull in the kernel, scipy,
manifold3d and trimesh, which a script that uses none of them should not pay for at
start-up, so they are imported on demand:

* :func:`load_for` imports the domain that defines a script name, looked up in the
  generated :mod:`cgdsl.eval.builtins.index` (``python -m cgdsl.eval.builtins`` rewrites
  it); the evaluator calls it when a name is not yet bound;
* :func:`load_all` imports every domain: the evaluator calls it before it reports an
  unknown name or member (so a stale index costs time, never a wrong answer), and code
  that enumerates ``BUILTINS``, ``MEMBERS`` or the schemes must call it first. Reading
  ``loaded`` calls it too.

A domain module that does not exist yet is skipped, but an ImportError raised *inside*
an existing module (a broken import of its own) propagates, so mistakes are not hidden.
Add one name per domain to ``_DOMAINS`` (additive edits only) and regenerate the index.
Must not import the domain modules, the kernel or the geometry adapters at import time.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Sequence

from cgdsl.eval import members  # noqa: F401  (member access on model values)
from cgdsl.eval.builtins import core  # noqa: F401  (registers the core builtins)
from cgdsl.eval.builtins.index import NAMES

__all__ = ["load_domains", "load_for", "load_all", "all_loaded", "domains_loaded",
           "build_index"]

_DOMAINS = (
    "geometry",
    "curves",
    "surfaces",
    "intersect",
    "nets",
    "nonuniform",
    "openscad",
    "text",
    "color",
)

#: The domains imported so far ("core" first), in import order.
_loaded: list[str] = ["core"]
_missing: set[str] = set()  # domains without a module (not written yet)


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


def _load(domain: str) -> bool:
    """Import one domain of this package; True when it was newly imported."""
    if domain in _loaded or domain in _missing:
        return False
    if load_domains(__name__, [domain]):
        _loaded.append(domain)
        return True
    _missing.add(domain)
    return False


def domains_loaded() -> list[str]:
    """The domains imported so far, "core" first (loads nothing)."""
    return list(_loaded)


def all_loaded() -> bool:
    """True once every domain has been imported (or found missing)."""
    return len(_loaded) - 1 + len(_missing) == len(_DOMAINS)


def load_for(name: str) -> bool:
    """Import the domain that defines the script name ``name``, if the index knows one.

    Returns True when a domain was newly imported.
    """
    domain = NAMES.get(name)
    return domain is not None and _load(domain)


def load_all() -> list[str]:
    """Import every domain (idempotent); returns the loaded ones, "core" first."""
    for domain in _DOMAINS:
        _load(domain)
    return list(_loaded)


def build_index() -> dict[str, str]:
    """Script name -> domain, by importing the domains one by one and noting what each adds.

    Run it in a fresh process (``python -m cgdsl.eval.builtins``): names registered
    before it runs are attributed to no domain.
    """
    from cgdsl.eval.registry import BUILTINS, CONSTANTS

    index: dict[str, str] = {}
    for domain in _DOMAINS:
        before = set(BUILTINS) | set(CONSTANTS)
        _load(domain)
        for name in sorted((set(BUILTINS) | set(CONSTANTS)) - before):
            index[name] = domain
    return index


def __getattr__(name: str) -> list[str]:
    if name == "loaded":  # the loaded domains: asking for them loads every domain
        return load_all()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
