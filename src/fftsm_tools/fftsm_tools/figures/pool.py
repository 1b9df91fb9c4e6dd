"""A report's figures drawn on more than one core.

A report's figures do not depend on each other, and drawing them is most of a report's time
(matplotlib, one CPU). :class:`FigurePool` draws some of them in worker processes while the
caller draws the others: :meth:`FigurePool.submit` hands a figure to a worker, or draws it at
once when there is none (``workers=1``), so the caller's code is the same either way.

The workers are started with ``spawn`` (never ``fork``: the caller may be a process with DDS
threads, whose locks a forked child would inherit held), as soon as the pool is made, and
each imports matplotlib and the figure modules while the caller reads the bag: a worker is
ready by the time the first figure is handed to it. A figure drawn in a worker is the same
file, pixel for pixel, as one drawn in the caller (a test compares them).
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from types import TracebackType
from typing import Any, TypeVar

__all__ = ['FigurePool', 'default_workers']

T = TypeVar('T')

#: Figures a report hands away; more workers than this only cost their start.
MAX_WORKERS = 4


def default_workers() -> int:
    """Processes that draw a report's figures: two when this process may use two CPUs.

    More help little (three figures are handed away, and each worker's start costs about a
    second of CPU); one CPU draws them all in the caller."""
    return min(2, len(os.sched_getaffinity(0)))


#: What the figures handed away import (pinocchio: the replay's forward kinematics).
_FIGURE_MODULES = ('fftsm_tools.figures.runs', 'fftsm_tools.figures.replay',
                   'fftsm_tools.report.timing', 'fftsm_tools.report.writing', 'pinocchio')


def _warm() -> None:
    """A worker's first work: the imports every figure needs, before the first figure."""
    from fftsm_tools.figures.backend import pyplot

    pyplot()
    for module in _FIGURE_MODULES:
        importlib.import_module(module)


class FigurePool:
    """``workers - 1`` worker processes beside the caller (none for ``workers=1``).

    Use it as a context manager: leaving it waits for the figures handed away, and shuts the
    workers down (an exception inside it cancels the figures not yet begun)."""

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f'workers must be >= 1, got {workers}')
        self.workers = min(workers, MAX_WORKERS)
        self._pool: ProcessPoolExecutor | None = None
        if self.workers > 1:
            self._pool = ProcessPoolExecutor(self.workers - 1,
                                              mp_context=multiprocessing.get_context('spawn'),
                                              initializer=_warm)
            for _ in range(self.workers - 1):  # start them now: the pool starts lazily
                self._pool.submit(int)

    def submit(self, fn: Callable[..., T], /, *args: Any) -> Future[T]:
        """``fn(*args)`` in a worker (``fn`` and ``args`` picklable: a module's function and
        data), or at once in this process when the pool has no worker."""
        if self._pool is not None:
            return self._pool.submit(fn, *args)
        done: Future[T] = Future()
        try:
            done.set_result(fn(*args))
        except Exception as err:  # as a worker's would be: raised by result()
            done.set_exception(err)
        return done

    def close(self, cancel: bool = False) -> None:
        """Wait for the figures handed away (or cancel those not begun) and stop the workers."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close(cancel=kind is not None)
