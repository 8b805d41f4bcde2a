"""Batch builds of one script over many parameter sets: sweeps, executors, a cache.

A sweep is a list of variants (a name and ``-D``-style parameter texts) built from a grid
(:mod:`cgdsl.batch.variants`). Each variant becomes a :class:`cgdsl.batch.jobs.Job`:
plain data holding the script's text, the bytes of every file it imports or reads, and
the parameters. One job function, :func:`cgdsl.batch.jobs.run_job`, evaluates a job and
returns the exported files as bytes; every executor (:mod:`cgdsl.batch.executors`: this
process, a local process pool, a Dask cluster) runs that same function. A
content-addressed cache (:mod:`cgdsl.batch.cache`) skips variants whose inputs and
versions did not change. :mod:`cgdsl.batch.runner` ties them together and writes the
output folder; :mod:`cgdsl.batch.command` is the ``cgdsl sweep`` command.

This package is an adapter beside :mod:`cgdsl.eval`: it uses the evaluator's public
entry points and the build step, and nothing in ``cgdsl.eval``, ``cgdsl.kernel`` or
``cgdsl.grammar`` imports it. It must not import ``cgdsl.cli`` or any module's
``_private`` names. Dask is optional (the ``cgdsl[cluster]`` extra) and imported only
when a Dask executor is asked for.
"""

from __future__ import annotations

from typing import Any

__all__ = ["sweep", "SweepUsageError"]


def __getattr__(name: str) -> Any:
    # lazy: `cgdsl --help` registers the sweep command without importing the evaluator
    if name in __all__:
        from cgdsl.batch import runner

        return getattr(runner, name)
    raise AttributeError(f"module 'cgdsl.batch' has no attribute {name!r}")
