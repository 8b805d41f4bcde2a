"""Executors: where the jobs of a sweep run (cgdsl.batch.executors).

Every executor runs the same function, :func:`cgdsl.batch.jobs.run_job`, on
:class:`cgdsl.batch.jobs.Job` values (plain data) and yields ``(index, JobResult)`` pairs
as jobs finish, in any order:

* ``InProcess``: in this process, one after the other (``-j 1``).
* ``LocalPool``: ``N`` worker processes (``spawn``) that live for the whole sweep, so the
  kernel's refinement-matrix cache is shared by the variants each worker builds.
* ``DaskExecutor``: a Dask ``distributed`` client, on an existing scheduler
  (``tcp://HOST:PORT``) or on a ``LocalCluster`` it starts and stops. Jobs are shipped
  with the task as plain dicts to :func:`cgdsl.batch.remote.run_job_data`, shipped by
  value: workers need cgdsl (and the same library versions) installed, the scheduler
  only Dask.

Dask is imported only here and only when asked for; without it
:class:`ExecutorUnavailable` names the extra to install. Imports nothing of cgdsl but
:mod:`cgdsl.batch.jobs`.
"""

from __future__ import annotations

import builtins
import multiprocessing
import os
import types
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from cgdsl.batch.jobs import Job, JobResult, run_job

__all__ = [
    "Executor",
    "ExecutorUnavailable",
    "InProcess",
    "LocalPool",
    "DaskExecutor",
    "make_executor",
    "default_jobs",
    "EXECUTORS",
    "TRIM_CONFIG",
]

#: The ``--executor`` names.
EXECUTORS = ("local", "dask", "dask-local")

#: Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``, which makes glibc
#: give memory back (and fault it in again) so eagerly that a cgdsl job costs ~1.65x the
#: CPU (models/section_query.cg: 4.4 s instead of 2.7 s per variant, measured with the
#: variable set and unset in one process). Setting this config key to None unsets it.
TRIM_CONFIG = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"


class ExecutorUnavailable(Exception):
    """The executor cannot be used here (a missing extra, an unreachable scheduler)."""


class Executor(Protocol):
    """Runs jobs and yields ``(index, result)`` as they finish."""

    description: str

    def run(self, jobs: Sequence[Job]) -> Iterator[tuple[int, JobResult]]: ...

    def close(self) -> None: ...


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover (not Linux)
        return max(1, os.cpu_count() or 1)


class InProcess:
    """Runs the jobs here, in order."""

    description = "this process"

    def run(self, jobs: Sequence[Job]) -> Iterator[tuple[int, JobResult]]:
        for i, job in enumerate(jobs):
            yield i, run_job(job)

    def close(self) -> None:
        pass


def _crashed(job: Job) -> JobResult:
    text = ("internal error: the worker process died while building this variant "
            "(a crash or the out-of-memory killer)")
    return JobResult(job.name, False, text, text,
                     report={"variant": job.name, "params": dict(job.params),
                             "status": "failed", "error": text, "cache_key": job.key})


def _import_all(names: Sequence[str]) -> None:
    """Pool initializer: import the modules every job needs (errors left to the job)."""
    import importlib

    for name in names:
        try:
            importlib.import_module(name)
        except Exception:  # the job reports what it cannot import
            pass


#: Environment variables that size the numeric libraries' thread pools.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class LocalPool:
    """``workers`` processes on this machine (started once, reused by every job).

    Not ``fork``: the parent may hold threads (the progress bar) and libraries' thread
    pools. Where it exists, ``forkserver`` with ``preload``: one clean server process
    imports the evaluator, the exporters (and OCP for STEP output) once and the workers
    are forked from it ready to run, instead of each importing them again (``spawn``).
    """

    def __init__(self, workers: int, preload: Sequence[str] = ()):
        self.workers = workers
        self.preload = list(preload)
        self.description = f"{workers} local processes"
        self._pool: ProcessPoolExecutor | None = None

    def _context(self) -> Any:
        # One BLAS/OpenMP thread per worker, as Dask's nanny sets: with the default (one
        # thread per core in every worker) two workers on 2 cores spun on each other's
        # threads; measured with bench/bench_sweep.py on an idle machine: -j 2 0.98x -j 1
        # with the default, 1.64x with one thread. The workers (forkserver or spawn) take
        # the environment when they start; a value the user set is kept.
        for var in _THREAD_VARS:
            os.environ.setdefault(var, "1")
        if "forkserver" in multiprocessing.get_all_start_methods():
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(self.preload)  # ignored if the server already runs
            return ctx
        return multiprocessing.get_context("spawn")  # pragma: no cover (not POSIX)

    def _new_pool(self, workers: int | None = None) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(workers or self.workers, mp_context=self._context(),
                                   initializer=_import_all, initargs=(self.preload,))

    def run(self, jobs: Sequence[Job]) -> Iterator[tuple[int, JobResult]]:
        self._pool = self._pool or self._new_pool()
        futures: dict[Future[JobResult], int] = {
            self._pool.submit(run_job, job): i for i, job in enumerate(jobs)}
        suspects: list[int] = []
        not_done = set(futures)
        while not_done:
            done, not_done = wait(not_done, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=futures.__getitem__):
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    # a worker died: every unfinished job of the pool fails with it
                    suspects.append(futures[fut])
                    continue
                yield futures[fut], result
        if not suspects:
            return
        self.close()
        # run each of them alone, so a crash is put on the variant that caused it
        for i in sorted(suspects):
            with self._new_pool(1) as one:
                try:
                    result = one.submit(run_job, jobs[i]).result()
                except BrokenProcessPool:
                    result = _crashed(jobs[i])
            yield i, result

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ExecutorUnavailable(
            "the Dask executors need the optional extra: pip install 'cgdsl[cluster]' "
            "(dask and distributed)") from None
    return distributed


def _probe(address: str) -> None:
    """Fail at once (OSError) if nothing listens at a ``tcp://HOST:PORT`` address.

    (Dask's client retries a refused connection until its timeout.)
    """
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in ("tcp", "") or parts.hostname is None or parts.port is None:
        return  # tls://, inproc://...: left to Dask
    with socket.create_connection((parts.hostname, parts.port), timeout=10):
        pass


def _by_value_task() -> Callable[[dict[str, Any]], dict[str, Any]]:
    """:func:`cgdsl.batch.remote.run_job_data` as a function pickle cannot find by name.

    Dask pickles a task graph with pickle first (a function by reference: whoever
    unpickles it, the scheduler included, must import its module) and falls back to
    cloudpickle, which ships a function it cannot find by name by value. A copy of the
    function with no module of its own takes that second path, so the scheduler needs no
    cgdsl; the function imports cgdsl when it runs, on the worker.
    """
    from cgdsl.batch import remote

    fn = remote.run_job_data
    task = types.FunctionType(fn.__code__, {"__builtins__": builtins}, fn.__name__)
    task.__module__ = "__main__"
    task.__qualname__ = "cgdsl_batch_run_job_data"
    task.__doc__ = fn.__doc__
    return task


class DaskExecutor:
    """A Dask ``distributed`` client: on ``scheduler``, or on a new LocalCluster."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        distributed = _import_distributed()
        self._cluster: Any = None
        try:
            if scheduler is None:
                import logging

                # one thread per worker: the evaluator sets process-wide state (the
                # recursion limit), so two jobs must not share a process at once
                import dask

                with dask.config.set({TRIM_CONFIG: None}):
                    self._cluster = distributed.LocalCluster(
                        n_workers=workers or default_jobs(), threads_per_worker=1,
                        processes=True, dashboard_address=None, silence_logs=logging.ERROR)
                self._client = distributed.Client(self._cluster)
                self.description = f"a Dask LocalCluster of {workers or default_jobs()} workers"
            else:
                _probe(scheduler)
                self._client = distributed.Client(scheduler, timeout="10s")
                self.description = f"the Dask scheduler at {scheduler}"
        except (OSError, TimeoutError) as exc:
            self.close()
            raise ExecutorUnavailable(f"cannot reach the Dask scheduler "
                                      f"{scheduler or '(local)'}: {exc}") from None
        self._distributed = distributed

    @property
    def client(self) -> Any:
        """The ``distributed.Client`` (e.g. to inspect the workers)."""
        return self._client

    def run(self, jobs: Sequence[Job]) -> Iterator[tuple[int, JobResult]]:
        task = _by_value_task()
        futures = [self._client.submit(task, job.to_data(),
                                       key=f"cgdsl-{job.name}-{job.key[:16]}", pure=False)
                   for job in jobs]
        index = {fut.key: i for i, fut in enumerate(futures)}
        for fut in self._distributed.as_completed(futures):
            i = index[fut.key]
            try:
                result = JobResult.from_data(fut.result())
            except Exception as exc:  # the worker died, or the task was lost
                text = f"internal error: the Dask task failed: {type(exc).__name__}: {exc}"
                result = JobResult(jobs[i].name, False, text, text,
                                   report={"variant": jobs[i].name, "status": "failed",
                                           "params": dict(jobs[i].params), "error": text,
                                           "cache_key": jobs[i].key})
            yield i, result

    def close(self) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


def make_executor(name: str, jobs: int | None = None, scheduler: str | None = None,
                  preload: Sequence[str] = ()) -> Executor:
    """The executor ``name`` (one of :data:`EXECUTORS`).

    Raises:
        ExecutorUnavailable: Dask is not installed, or the scheduler cannot be reached.
        ValueError: an unknown name or a bad combination of options.

    ``preload``: modules the local pool's workers import before their first job.
    """
    if name == "local":
        if scheduler is not None:
            raise ValueError("--scheduler goes with --executor dask")
        n = jobs or default_jobs()
        return InProcess() if n == 1 else LocalPool(n, preload)
    if name == "dask":
        if not scheduler:
            raise ValueError("--executor dask needs --scheduler tcp://HOST:PORT")
        return DaskExecutor(scheduler)
    if name == "dask-local":
        if scheduler is not None:
            raise ValueError("--scheduler goes with --executor dask, not dask-local")
        return DaskExecutor(None, jobs)
    raise ValueError(f"unknown executor `{name}` (one of: {', '.join(EXECUTORS)})")
