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

from cgdsl.errors import BudgetError, ExportError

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


_IMPORT_PROBLEMS: dict[str, str | None] = {}


def _import_problem(module: str) -> str | None:
    if module in _IMPORT_PROBLEMS:
        return _IMPORT_PROBLEMS[module]
    try:
        importlib.import_module(module)
        problem = None
    except ImportError as exc:
        problem = f"{type(exc).__name__}: {exc}"
    except OSError as exc:  # a shared library of the wheel that cannot be loaded
        problem = f"{type(exc).__name__}: {exc}"
    except MemoryError as exc:
        problem = f"MemoryError: {exc}"
    if problem is None or not _is_out_of_memory(problem):
        _IMPORT_PROBLEMS[module] = problem  # a lack of memory may pass: ask again next time
    return problem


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
    if _is_out_of_memory(problem):
        # Installed, but the process had no room to map its libraries (RLIMIT_AS, a
        # full machine): telling the user to install it would send them the wrong way.
        raise BudgetError(
            f"{feature}: out of memory while loading its libraries",
            hint=f"importing {EXTRAS[extra][0]} failed with {problem}; free memory or raise "
            "the process's memory limit",
        )
    raise MissingExtra(
        f'{feature} needs cgdsl[{extra}]: pip install "cgdsl[{extra}]"',
        hint=f"importing it failed with {problem}",
    )


def _is_out_of_memory(problem: str) -> bool:
    text = problem.lower()
    return any(
        sign in text
        for sign in ("memoryerror", "failed to map segment", "cannot allocate memory")
    )


def require_for_export(name: str) -> None:
    """Raise :class:`MissingExtra` when exporting to ``name`` needs an extra that is missing
    (checked when the script records the export, so ``cgdsl check`` finds it)."""
    suffix = name[name.rfind(".") :].lower() if "." in name else ""
    extra = _EXPORT_EXTRAS.get(suffix)
    if extra is not None:
        require_extra(extra)
