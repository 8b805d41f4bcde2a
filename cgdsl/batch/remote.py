"""The task a Dask cluster runs: plain data in, plain data out (cgdsl.batch.remote).

A Dask scheduler unpickles every task it is given. To spare it from needing cgdsl
installed, the task is a copy of :func:`run_job_data` shipped *by value* (see
``cgdsl.batch.executors``), taking and returning dicts of str/bytes/numbers only; it
imports cgdsl when it runs, on the worker.

Imports nothing at module level but the standard library: keep it that way (a global
reference to a cgdsl name would be pickled by reference and need cgdsl to unpickle).
"""

from __future__ import annotations

from typing import Any

__all__ = ["run_job_data"]


def run_job_data(data: dict[str, Any]) -> dict[str, Any]:
    """Run one job given as :meth:`cgdsl.batch.jobs.Job.to_data`; returns the result's data."""
    import importlib

    jobs = importlib.import_module("cgdsl.batch.jobs")
    return jobs.run_job(jobs.Job.from_data(data)).to_data()
