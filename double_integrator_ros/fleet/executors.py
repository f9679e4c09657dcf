"""Where the tasks of ``tune-bags`` run: local processes (default) or a Dask cluster.

Both executors take a list of :class:`.tasks.Task` and call ``on_result(records)`` in the
calling thread as each finishes, in completion order (the caller keys results, so the order
does not change the outcome).

* :class:`LocalExecutor`: :class:`concurrent.futures.ProcessPoolExecutor` (forkserver
  processes) with all cores by default, one pool for every :meth:`~LocalExecutor.run` of
  the executor (so the workers' numba code and decoded bags serve the probes, the scores
  and every halving round).  When a worker process dies the pool breaks: the tasks that
  had not finished are resubmitted to a fresh pool, at most ``retries`` times each (then
  recorded as failed).
* :class:`DaskExecutor`: a ``distributed.Client`` on ``tcp://HOST:PORT``; the scheduler
  retries a task whose worker died.  An unreachable scheduler is a :class:`ConfigError`
  after ``timeout_s``.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ..core.errors import ConfigError
from .tasks import CRASH_MARKER_ENV, Task, failed_records, one_thread, run_task

OnResult = Callable[[list[dict[str, Any]]], None]


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _context() -> multiprocessing.context.BaseContext:
    """The forkserver context (workers fork from a clean server that imported the tasks).

    A plain fork of a process that ran OpenMP code (numba, BLAS) may abort.
    """
    ctx = multiprocessing.get_context('forkserver')
    ctx.set_forkserver_preload(['double_integrator_ros.fleet.tasks'])
    return ctx


def _inherited_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k == CRASH_MARKER_ENV}


def _worker_env(env: dict[str, str]) -> None:
    """Pool initializer: the parent's test hook, whatever the forkserver's own environment."""
    os.environ.pop(CRASH_MARKER_ENV, None)
    os.environ.update(env)
    one_thread()


class LocalExecutor:
    """Tasks in local worker processes; ``workers=0`` runs them in this process."""

    def __init__(self, workers: int | None = None, retries: int = 2) -> None:
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 0:
            msg = f'--workers must be >= 0, got {workers!r}'
            raise ConfigError(msg)
        self.retries = retries
        self.restarts = 0
        self._pool: ProcessPoolExecutor | None = None

    @property
    def slots(self) -> int:
        """Tasks that run at once."""
        return max(1, self.workers)

    def describe(self) -> str:
        """One line for logs and the report."""
        return f'local processes x {self.workers}' if self.workers else 'in-process'

    def run(self, tasks: Sequence[Task], on_result: OnResult) -> None:
        """Run every task; resubmit the unfinished ones when a worker dies."""
        if self.workers == 0:
            for t in tasks:
                on_result(run_task(t))
            return
        pending = list(tasks)
        attempts: dict[str, int] = {}
        while pending:
            again: list[Task] = []
            if self._pool is None:
                # processes start on demand, up to the workers: no more than tasks
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers, mp_context=_context(),
                    initializer=_worker_env, initargs=(_inherited_env(),))
            futures = {self._pool.submit(run_task, t): t for t in pending}
            for fut in as_completed(futures):
                task = futures[fut]
                try:
                    rec = fut.result()
                except BrokenProcessPool:
                    attempts[task.key] = attempts.get(task.key, 0) + 1
                    if attempts[task.key] > self.retries:
                        on_result(failed_records(
                            task, f'worker process died {attempts[task.key]} times'))
                    else:
                        again.append(task)
                    continue
                on_result(rec)
            if again:
                self.restarts += 1
                self.close()                 # a broken pool takes no more tasks
            pending = again

    def close(self) -> None:
        """Stop the worker processes (a later :meth:`run` starts new ones)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """Tasks on a Dask distributed cluster (``tcp://HOST:PORT``)."""

    def __init__(self, address: str, timeout_s: float = 10.0, retries: int = 2) -> None:
        try:
            from distributed import Client
        except ImportError as err:  # pragma: no cover - dask is pinned in requirements
            msg = (f'--scheduler {address!r} needs dask distributed: '
                   f'pip install "dask[distributed]"')
            raise ConfigError(msg) from err
        self.address = address
        self.retries = retries
        try:
            self.client = Client(address, timeout=f'{float(timeout_s)}s',
                                 set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            msg = (f'--scheduler {address!r} unreachable within {timeout_s:g} s: '
                   f'{type(err).__name__}: {err}')
            raise ConfigError(msg) from None

    @property
    def slots(self) -> int:
        """Worker threads of the cluster (tasks that run at once)."""
        workers = self.client.scheduler_info().get('workers', {})
        return max(1, sum(int(w.get('nthreads', 1)) for w in workers.values()))

    def describe(self) -> str:
        """One line for logs and the report."""
        n = len(self.client.scheduler_info().get('workers', {}))
        return f'dask {self.address} ({n} workers)'

    def run(self, tasks: Sequence[Task], on_result: OnResult) -> None:
        """Submit every task; results as they complete (the scheduler retries lost ones)."""
        from distributed import as_completed as dask_completed

        self.client.run(one_thread)
        futures = {}
        for t in tasks:
            fut = self.client.submit(run_task, t, key=f'tune-bags-{t.key}', pure=False,
                                     retries=self.retries)
            futures[fut.key] = (fut, t)
        for fut in dask_completed([f for f, _ in futures.values()], loop=self.client.loop):
            task = futures[fut.key][1]
            try:
                rec = fut.result()
            except Exception as err:  # noqa: BLE001 - e.g. KilledWorker: the task failed
                rec = failed_records(task, f'{type(err).__name__}: {err}')
            on_result(rec)
            fut.release()

    def close(self) -> None:
        """Disconnect from the scheduler (the cluster keeps running)."""
        self.client.close()


def make_executor(scheduler: str | None, workers: int | None,
                  timeout_s: float = 10.0) -> LocalExecutor | DaskExecutor:
    """The executor of the options: Dask with ``scheduler``, else local processes."""
    if scheduler:
        return DaskExecutor(scheduler, timeout_s)
    return LocalExecutor(workers)
