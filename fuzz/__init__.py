"""cgdsl's own fuzzing harness (``make fuzz``; a fixed-seed slice runs in ``make test``).

Three kinds of cases, each generated from ``(seed, index)`` alone so that any case can be
re-made by its number:

- ``script``: valid-syntax scripts from a small grammar-based generator that calls every
  registered builtin and member (:data:`cgdsl.eval.registry.BUILTINS`, the members of the
  robustness prelude's values) with hostile arguments (:mod:`fuzz.cases`);
- ``mutation``: byte and token mutations of ``models/*.cg``;
- ``mesh``: malformed OBJ, OFF and STL files, read and subdivided.

:mod:`fuzz.worker` evaluates a range of cases in one process (under an address-space
limit and a per-case alarm) and prints one JSON record per case; :mod:`fuzz.campaign`
runs workers one after the other (restarting after a crash), counts outcomes (``ok``,
``error`` = a located user error, ``internal``, ``unlocated``, ``nonfinite``, ``hang``,
``memory``, ``signal``) and writes minimized reproducers of everything not clean.

Imports cgdsl as a user would and the robustness sweep's public tables
(tests/robustness_cases.py); nothing in cgdsl imports this package.
"""
