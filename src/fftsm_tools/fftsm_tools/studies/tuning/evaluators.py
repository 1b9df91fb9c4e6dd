"""Where ``fftsm tune`` runs its trials: this process, local worker processes, or a Dask
cluster, behind one small protocol.

The study asks its sampler for a round of trials, an evaluator computes them (each worker a
share of the round, stepped together) and returns their outcomes in the round's order, and
the study tells the sampler. So a study gives the same trials whatever the evaluator and the
number of workers (docs/tuning.md).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, ClassVar, Protocol

from fftsm_tools.errors import ToolsError
from fftsm_tools.studies.tuning.trials import TrialTask, evaluate_trials


class Evaluator(Protocol):
    """Computes a round of trials; the outcomes come back in the order of the tasks."""

    name: ClassVar[str]

    def evaluate(self, tasks: Sequence[TrialTask]) -> list[dict[str, Any]]: ...

    def close(self) -> None: ...


def _shares(tasks: Sequence[TrialTask], parts: int) -> list[list[TrialTask]]:
    """``tasks`` in at most ``parts`` consecutive shares of (nearly) equal size."""
    size = max(1, math.ceil(len(tasks) / max(1, parts)))
    return [list(tasks[i:i + size]) for i in range(0, len(tasks), size)]


class InProcessEvaluator:
    """Every trial in this process, on one thread. (``abaInParallel`` on two threads was 15
    times slower than on one while the machine had more runnable processes than CPUs: its
    threads wait for each other; ``--workers 2`` uses both CPUs instead, docs/tuning.md.)"""

    name: ClassVar[str] = 'process'

    def __init__(self) -> None:
        self.threads = 1

    def evaluate(self, tasks: Sequence[TrialTask]) -> list[dict[str, Any]]:
        return evaluate_trials(tasks, self.threads)

    def close(self) -> None:
        return None


def _warm() -> int:
    """Import the run's modules in a fresh worker (so the first round does not pay for it)."""
    import fftsm_tools.headless.batch  # noqa: F401

    return os.getpid()


class PoolEvaluator:
    """``workers`` local worker processes, kept for the whole study: a round is split into a
    share a worker."""

    name: ClassVar[str] = 'pool'

    def __init__(self, workers: int) -> None:
        self.workers = workers
        from fftsm_tools.studies.sweep.executors import pool_context

        # (the studies' forkserver: it imports and warms the cores once, for every worker)
        self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=pool_context())
        for future in [self._pool.submit(_warm) for _ in range(workers)]:
            future.result()

    def evaluate(self, tasks: Sequence[TrialTask]) -> list[dict[str, Any]]:
        futures = [self._pool.submit(evaluate_trials, share)
                   for share in _shares(tasks, self.workers)]
        return [outcome for future in futures for outcome in future.result()]

    def close(self) -> None:
        self._pool.shutdown(cancel_futures=True)


class DaskEvaluator:
    """The workers of a Dask distributed scheduler at ``address``: a share of each round a
    worker."""

    name: ClassVar[str] = 'dask'

    def __init__(self, address: str) -> None:
        import distributed

        try:
            self._client = distributed.Client(  # type: ignore[no-untyped-call]
                address, timeout='10s', set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise ToolsError(f'--dask {address!r}: cannot connect to the scheduler: {err}'
                             ) from err
        self.address = address

    def evaluate(self, tasks: Sequence[TrialTask]) -> list[dict[str, Any]]:
        workers = max(1, len(self._client.scheduler_info()['workers']))
        shares = _shares(tasks, workers)
        futures = self._client.map(evaluate_trials, shares, pure=False)
        results: list[list[dict[str, Any]]] = self._client.gather(  # type: ignore[no-untyped-call]
            futures)
        return [outcome for share in results for outcome in share]

    def close(self) -> None:
        self._client.close()  # type: ignore[no-untyped-call]


def evaluator_for(workers: int, dask_address: str | None) -> Evaluator:
    """The evaluator of ``fftsm tune``'s options."""
    if dask_address is not None:
        return DaskEvaluator(dask_address)
    if workers > 1:
        return PoolEvaluator(workers)
    return InProcessEvaluator()
