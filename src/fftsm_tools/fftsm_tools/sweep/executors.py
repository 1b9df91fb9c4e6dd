"""Where a study's runs are computed: one small protocol and three executors.

An :class:`Executor` takes the pending :class:`~fftsm_tools.sweep.runs.RunTask` s and yields
one record per task as each completes, in any order. A run that fails is an ``error`` record
(:func:`~fftsm_tools.sweep.runs.execute_run` never raises); a worker that dies yields a
``lost`` record instead, which is not stored, so the next invocation computes the run again.
Closing the generator cancels what has not started.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, ClassVar, Protocol

from fftsm_tools.sweep.runs import Records, RunTask, execute_run, lost_record
from fftsm_tools.sweep.spec import SweepError


class Executor(Protocol):
    """Computes run tasks; :meth:`run` yields their records as they complete."""

    name: ClassVar[str]

    def run(self, tasks: Sequence[RunTask]) -> Records:
        """One record per task, in completion order."""
        ...


class InProcess:
    """Every run in this process, one after the other (``--workers 1``)."""

    name: ClassVar[str] = 'process'

    def run(self, tasks: Sequence[RunTask]) -> Records:
        for task in tasks:
            yield execute_run(task)


def _pool_context() -> multiprocessing.context.BaseContext:
    """forkserver where available (workers fork from a server that imported the heavy modules
    once), else spawn; never plain fork from a process that may hold threads."""
    if 'forkserver' in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context('forkserver')
        context.set_forkserver_preload(['fftsm_tools.sweep.runs', 'fftsm_tools.headless',
                                        'fftsm_sim.core', 'fftsm_controller.nominal'])
        return context
    return multiprocessing.get_context('spawn')


class LocalPool:
    """``workers`` local worker processes (``--workers N``)."""

    name: ClassVar[str] = 'pool'

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def run(self, tasks: Sequence[RunTask]) -> Records:
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=_pool_context()) as pool:
            futures: dict[Future[dict[str, Any]], RunTask] = {
                pool.submit(execute_run, task): task for task in tasks}
            try:
                for future in as_completed(futures):
                    try:
                        yield future.result()
                    except Exception as err:  # a dead worker, not a bad run
                        yield lost_record(futures[future], err)
            finally:
                for future in futures:
                    future.cancel()


class DaskCluster:
    """The workers of an existing Dask distributed scheduler at ``address`` (``--dask``)."""

    name: ClassVar[str] = 'dask'

    def __init__(self, address: str) -> None:
        self.address = address

    def run(self, tasks: Sequence[RunTask]) -> Records:
        import distributed

        try:
            client = distributed.Client(  # type: ignore[no-untyped-call]
                self.address, timeout='10s', set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise SweepError(f'--dask {self.address!r}: cannot connect to the scheduler: {err}'
                             ) from err
        try:
            futures = client.map(execute_run, list(tasks), key=[f'fftsm-run-{t.run_id}'
                                                                   for t in tasks], pure=False)
            by_key = {future.key: task for future, task in zip(futures, tasks, strict=True)}
            try:
                done = distributed.as_completed(  # type: ignore[no-untyped-call]
                    futures, loop=client.loop)
                for future in done:
                    try:
                        yield future.result()
                    except Exception as err:  # a lost worker, not a bad run
                        yield lost_record(by_key[future.key], err)
            finally:
                client.cancel(futures)  # type: ignore[no-untyped-call]
        finally:
            client.close()  # type: ignore[no-untyped-call]


def executor_for(workers: int, dask_address: str | None, pending: int) -> Executor:
    """The executor of ``fftsm sweep``'s options for ``pending`` runs: the Dask cluster when an
    address is given (and there is anything to send it), a pool of at most ``pending`` workers
    for ``workers`` > 1, else this process."""
    if dask_address is not None and pending:
        return DaskCluster(dask_address)
    if dask_address is None and workers > 1 and pending > 1:
        return LocalPool(min(workers, pending))
    return InProcess()
