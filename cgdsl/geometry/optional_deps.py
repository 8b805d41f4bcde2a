"""The optional extras of the cgdsl package, and the user error when one is missing.

``pip install cgdsl`` is the language, the kernel and the mesh/2D exporters. Two features need
an extra: STEP export (``cgdsl[step]``: the OCP binding of OpenCASCADE) and the CadQuery
hand-off (``cgdsl[cadquery]``). Without it, the feature is a located user error naming the
extra (exit 1), found by ``cgdsl check`` too, never an internal error. A module that is
installed but fails to load (a broken wheel, a missing system library) is reported the same
way, with the import error.

An adapter beside eval: imports only :mod:`cgdsl.errors` (and the optional module itself,
lazily); the kernel never imports this.
"""

from __future__ import annotations

import importlib
from functools import cache

from cgdsl.errors import ExportError

__all__ = ["EXTRAS", "MissingExtra", "missing_extra", "require_extra", "require_for_export"]

#: extra name -> (the module a feature imports first, what the feature is called)
EXTRAS: dict[str, tuple[str, str]] = {
    "step": ("OCP.STEPControl", "STEP export"),
    "cadquery": ("cadquery", "the CadQuery hand-off"),
}

#: export suffix -> the extra its writer needs
_EXPORT_EXTRAS = {".step": "step", ".stp": "step"}


class MissingExtra(ExportError, ImportError):
    """An optional extra is not installed (or does not load).

    Also an ImportError, so Python callers that guard an optional import keep working.
    """


@cache
def _import_problem(module: str) -> str | None:
    try:
        importlib.import_module(module)
    except ImportError as exc:
        return f"{type(exc).__name__}: {exc}"
    except OSError as exc:  # a shared library of the wheel that cannot be loaded
        return f"{type(exc).__name__}: {exc}"
    return None


def missing_extra(extra: str) -> str | None:
    """None when ``extra``'s module imports, else why it does not (the import error)."""
    module, _ = EXTRAS[extra]
    return _import_problem(module)


def require_extra(extra: str) -> None:
    """Raise :class:`MissingExtra` unless ``extra`` is installed and loads.

    The message names the extra and the install command, e.g.
    ``STEP export needs cgdsl[step]: pip install "cgdsl[step]"``.
    """
    problem = missing_extra(extra)
    if problem is None:
        return
    _, feature = EXTRAS[extra]
    raise MissingExtra(
        f'{feature} needs cgdsl[{extra}]: pip install "cgdsl[{extra}]"',
        hint=f"importing it failed with {problem}",
    )


def require_for_export(name: str) -> None:
    """Raise :class:`MissingExtra` when exporting to ``name`` needs an extra that is missing
    (checked when the script records the export, so ``cgdsl check`` finds it)."""
    suffix = name[name.rfind(".") :].lower() if "." in name else ""
    extra = _EXPORT_EXTRAS.get(suffix)
    if extra is not None:
        require_extra(extra)
