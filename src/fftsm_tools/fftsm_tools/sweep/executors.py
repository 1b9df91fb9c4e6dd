"""Where a study's runs are computed: one small protocol and three executors.

An :class:`Executor` takes the pending :class:`~fftsm_tools.sweep.runs.RunTask` s and yields
one record per task as each completes, in any order. Each executor computes the runs in
batches of up to ``batch`` runs stepped together (:func:`~fftsm_tools.sweep.runs.batch_plan`,
:func:`~fftsm_tools.sweep.runs.execute_batch`; ``batch=1``: one run at a time). A run that
fails is an ``error`` record (the workers never raise); a worker that dies yields a ``lost``
record for each run of its batch instead, which is not stored, so the next invocation
computes those runs again. Closing the generator cancels what has not started.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, ClassVar, Protocol

from fftsm_tools.sweep.runs import Records, RunTask, batch_plan, execute_batch, lost_record
from fftsm_tools.sweep.spec import SweepError


class Executor(Protocol):
    """Computes run tasks; :meth:`run` yields their records as they complete."""

    name: ClassVar[str]

    def run(self, tasks: Sequence[RunTask]) -> Records:
        """One record per task, in completion order."""
        ...


#: Runs per batch unless told (``fftsm sweep --batch``): large enough that the per-step
#: Python work is shared out (docs/performance.md), small enough for the progress bar.
DEFAULT_BATCH = 64


class InProcess:
    """Every batch in this process, one after the other (``--workers 1``). The plants'
    accelerations use every CPU (Pinocchio's ``abaInParallel``: about 20 % faster on two,
    docs/performance.md); the workers of the other executors use one thread each."""

    name: ClassVar[str] = 'process'

    def __init__(self, batch: int = DEFAULT_BATCH) -> None:
        self.batch = batch
        #: Told the fraction of the running batch's steps made (a progress bar's), if set.
        self.progress: Callable[[float], None] | None = None

    def run(self, tasks: Sequence[RunTask]) -> Records:
        threads = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else 1
        for batch in batch_plan(tasks, self.batch):
            yield from execute_batch(batch, threads, self.progress)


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

    def __init__(self, workers: int, batch: int = DEFAULT_BATCH) -> None:
        self.workers = workers
        self.batch = batch

    def run(self, tasks: Sequence[RunTask]) -> Records:
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=_pool_context()) as pool:
            futures: dict[Future[list[dict[str, Any]]], list[RunTask]] = {
                pool.submit(execute_batch, batch): batch
                for batch in batch_plan(tasks, self.batch, self.workers)}
            try:
                for future in as_completed(futures):
                    try:
                        yield from future.result()
                    except Exception as err:  # a dead worker, not a bad run
                        for task in futures[future]:
                            yield lost_record(task, err)
            finally:
                for future in futures:
                    future.cancel()


class DaskCluster:
    """The workers of an existing Dask distributed scheduler at ``address`` (``--dask``)."""

    name: ClassVar[str] = 'dask'

    def __init__(self, address: str, batch: int = DEFAULT_BATCH) -> None:
        self.address = address
        self.batch = batch

    def run(self, tasks: Sequence[RunTask]) -> Records:
        import distributed

        try:
            client = distributed.Client(  # type: ignore[no-untyped-call]
                self.address, timeout='10s', set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise SweepError(f'--dask {self.address!r}: cannot connect to the scheduler: {err}'
                             ) from err
        try:
            workers = max(1, len(client.scheduler_info()['workers']))
            batches = batch_plan(tasks, self.batch, workers)
            futures = client.map(execute_batch, batches,
                                 key=[f'fftsm-batch-{b[0].run_id}-{len(b)}' for b in batches],
                                 pure=False)
            by_key = {future.key: batch for future, batch in zip(futures, batches, strict=True)}
            try:
                done = distributed.as_completed(  # type: ignore[no-untyped-call]
                    futures, loop=client.loop)
                for future in done:
                    try:
                        yield from future.result()
                    except Exception as err:  # a lost worker, not a bad run
                        for task in by_key[future.key]:
                            yield lost_record(task, err)
            finally:
                client.cancel(futures)  # type: ignore[no-untyped-call]
        finally:
            client.close()  # type: ignore[no-untyped-call]


def executor_for(workers: int, dask_address: str | None, pending: int,
                 batch: int = DEFAULT_BATCH) -> Executor:
    """The executor of ``fftsm sweep``'s options for ``pending`` runs: the Dask cluster when an
    address is given (and there is anything to send it), a pool of at most ``pending`` workers
    for ``workers`` > 1, else this process; each computes batches of up to ``batch`` runs."""
    if dask_address is not None and pending:
        return DaskCluster(dask_address, batch)
    if dask_address is None and workers > 1 and pending > 1:
        return LocalPool(min(workers, pending), batch)
    return InProcess(batch)
