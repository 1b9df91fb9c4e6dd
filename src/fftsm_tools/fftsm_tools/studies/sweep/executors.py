"""Where a study's runs are computed: one small protocol and three executors.

An :class:`Executor` takes the pending :class:`~fftsm_tools.studies.sweep.runs.RunTask` s and
yields one record per task as each completes, in any order. Each executor computes the runs
in batches of up to ``batch`` runs stepped together
(:func:`~fftsm_tools.studies.sweep.runs.batch_plan`,
:func:`~fftsm_tools.studies.sweep.runs.execute_batch`; ``batch=1``: one run at a time), as many
batches to a worker. A run that fails is an ``error`` record (the workers never raise); a
worker that dies yields a ``lost`` record for each run of its batch instead, which is not
stored, so the next invocation computes those runs again. Closing the generator cancels what
has not started.

An executor is also a context manager: inside ``with``, its workers (a local pool, a Dask
client) are started and warmed once and serve every :meth:`Executor.run` until the block
ends; outside, each :meth:`~Executor.run` starts and stops its own (docs/sweeps.md).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed, wait
from types import TracebackType
from typing import Any, ClassVar, Protocol, Self

from fftsm_tools.studies.sweep.errors import SweepError
from fftsm_tools.studies.sweep.runs import Records, RunTask, batch_plan, execute_batch, lost_record


class Executor(Protocol):
    """Computes run tasks; :meth:`run` yields their records as they complete. ``with`` keeps
    its workers up (and warm) across :meth:`run` calls."""

    name: ClassVar[str]
    batch: int

    def run(self, tasks: Sequence[RunTask]) -> Records:
        """One record per task, in completion order."""
        ...

    def __enter__(self) -> Self:
        ...

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        ...


#: Runs per batch unless told (``fftsm sweep --batch``): large enough that the per-step
#: Python work is shared out (docs/performance.md), small enough for the progress bar.
DEFAULT_BATCH = 64


class InProcess:
    """Every batch in this process, one after the other (``--workers 1``), on one thread as
    every worker of the other executors. (Pinocchio's ``abaInParallel`` on two threads was
    about 20 % faster on an idle machine, and 8 to 15 times slower on a loaded one, its threads
    waiting for each other: docs/performance.md. ``--workers 2`` uses both CPUs instead.)"""

    name: ClassVar[str] = 'process'

    def __init__(self, batch: int = DEFAULT_BATCH) -> None:
        self.batch = batch
        #: Told the fraction of the running batch's steps made (a progress bar's), if set.
        self.progress: Callable[[float], None] | None = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        return None

    def run(self, tasks: Sequence[RunTask]) -> Records:
        for batch in batch_plan(tasks, self.batch):
            yield from execute_batch(batch, 1, self.progress)


#: What the local workers' forkserver imports before it forks any: the cores, warmed
#: (:mod:`~fftsm_tools.studies.sweep.warm`), so that no worker imports or loads kernels itself.
FORKSERVER_PRELOAD = ['fftsm_tools.studies.sweep.runs', 'fftsm_tools.studies.sweep.warm']


def pool_context() -> multiprocessing.context.BaseContext:
    """forkserver where available (workers fork from a server that imported the cores and
    loaded their kernels once), else spawn; never plain fork from a process that may hold
    threads."""
    if 'forkserver' in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context('forkserver')
        context.set_forkserver_preload(FORKSERVER_PRELOAD)
        return context
    return multiprocessing.get_context('spawn')


def start_forkserver() -> None:
    """Start the local workers' forkserver now, without waiting for it: it imports and warms
    the cores on another CPU while this process goes on (``fftsm sweep`` parses its study
    meanwhile). Nothing where there is no forkserver."""
    if 'forkserver' in multiprocessing.get_all_start_methods():
        from multiprocessing import forkserver

        pool_context()
        forkserver.ensure_running()


def _worker_ready() -> int:
    """A worker's first task: it has started (warm) once this returns; its process id."""
    from fftsm_tools.studies.sweep.warm import warm

    warm()  # at once where the forkserver warmed it; the whole warm-up under spawn
    return os.getpid()


class LocalPool:
    """``workers`` local worker processes (``--workers N``), one thread each, forked warm
    from a forkserver. Inside ``with`` (or after :meth:`start`, until :meth:`close`) one pool
    serves every :meth:`run`; a pool that a dead worker broke is replaced at the next one."""

    name: ClassVar[str] = 'pool'

    def __init__(self, workers: int, batch: int = DEFAULT_BATCH) -> None:
        self.workers = workers
        self.batch = batch
        self._pool: ProcessPoolExecutor | None = None
        self._kept = False  # started by start(): kept across run() calls

    def start(self) -> Self:
        """Start the workers and wait until every one is up and warm; :meth:`run` then pays
        no start-up. Idempotent."""
        self._kept = True
        self._ensure()
        return self

    def close(self) -> None:
        """Stop the workers (a later :meth:`run` starts its own again)."""
        self._kept = False
        self._drop()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()

    def _ensure(self) -> ProcessPoolExecutor:
        if self._pool is None:
            pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=pool_context())
            try:  # one submission a worker: the pool forks them all now
                wait([pool.submit(_worker_ready) for _ in range(self.workers)])
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            self._pool = pool
        return self._pool

    def _drop(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    def run(self, tasks: Sequence[RunTask]) -> Records:
        if not tasks:
            return
        pool = self._ensure()
        futures: dict[Future[list[dict[str, Any]]], list[RunTask]] = {}
        broken = False
        try:
            for batch in batch_plan(tasks, self.batch, self.workers):
                futures[pool.submit(execute_batch, batch)] = batch
            for future in as_completed(futures):
                try:
                    records = future.result()
                except Exception as err:  # a dead worker, not a bad run
                    broken = True
                    for task in futures[future]:
                        yield lost_record(task, err)
                else:
                    yield from records
        finally:
            for future in futures:
                future.cancel()
            if broken or not self._kept:
                self._drop()


def dask_slots(client: Any) -> int:
    """The tasks a Dask cluster computes at once: its workers' threads (at least 1)."""
    workers = client.scheduler_info()['workers']
    return max(1, sum(int(info.get('nthreads', 1)) for info in workers.values()))


class DaskCluster:
    """The workers of an existing Dask distributed scheduler at ``address`` (``--dask``): as
    many batches to each of its threads. Inside ``with`` (or after :meth:`start`, until
    :meth:`close`) one client serves every :meth:`run`."""

    name: ClassVar[str] = 'dask'

    def __init__(self, address: str, batch: int = DEFAULT_BATCH) -> None:
        self.address = address
        self.batch = batch
        self._client: Any = None
        self._kept = False

    def start(self) -> Self:
        """Connect, and warm every worker of the cluster
        (:mod:`~fftsm_tools.studies.sweep.warm`)."""
        self._kept = True
        self._ensure()
        return self

    def close(self) -> None:
        self._kept = False
        client, self._client = self._client, None
        if client is not None:
            client.close()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()

    def _ensure(self) -> Any:
        if self._client is None:
            import distributed

            try:
                client = distributed.Client(  # type: ignore[no-untyped-call]
                    self.address, timeout='10s', set_as_default=False)
            except (OSError, TimeoutError, ValueError) as err:
                raise SweepError(f'--dask {self.address!r}: cannot connect to the scheduler: '
                                 f'{err}') from err
            try:
                client.run(_worker_ready)
            except Exception:  # a worker that cannot warm up says why at its first batch
                pass
            self._client = client
        return self._client

    def run(self, tasks: Sequence[RunTask]) -> Records:
        if not tasks:
            return
        import distributed

        client = self._ensure()
        try:
            batches = batch_plan(tasks, self.batch, dask_slots(client))
            futures = client.map(execute_batch, batches,
                                 key=[f'fftsm-batch-{b[0].run_id}-{len(b)}' for b in batches],
                                 pure=False)
            by_key = {future.key: batch for future, batch in zip(futures, batches, strict=True)}
            try:
                done = distributed.as_completed(  # type: ignore[no-untyped-call]
                    futures, loop=client.loop)
                for future in done:
                    try:
                        records = future.result()
                    except Exception as err:  # a lost worker, not a bad run
                        for task in by_key[future.key]:
                            yield lost_record(task, err)
                    else:
                        yield from records
            finally:
                client.cancel(futures)
        finally:
            if not self._kept:
                self.close()


def executor_for(workers: int, dask_address: str | None, pending: int,
                 batch: int = DEFAULT_BATCH) -> Executor:
    """The executor of ``fftsm sweep``'s options for ``pending`` runs: the Dask cluster when an
    address is given (and there is anything to send it), a pool of at most ``pending`` workers
    for ``workers`` > 1, else this process; each computes batches of up to ``batch`` runs.

    The one entry point for any caller with a list of tasks (a study, a tuner's trials):
    ``executor_for(...).run(tasks)`` yields their records; ``with executor_for(...) as ex:``
    keeps the workers up and warm across several ``ex.run(tasks)``."""
    if dask_address is not None and pending:
        return DaskCluster(dask_address, batch)
    if dask_address is None and workers > 1 and pending > 1:
        return LocalPool(min(workers, pending), batch)
    return InProcess(batch)
