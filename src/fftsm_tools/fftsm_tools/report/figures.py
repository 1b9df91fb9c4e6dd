"""A report's figures on two CPUs: a second process draws some of them while this one draws
the others (docs/reports.md "Time to a report").

Drawing is most of a report's time (matplotlib's text layout, a figure after another), and
each figure is independent of the others. :class:`FigureWorker` starts one worker process
(``spawn``: nothing of this process, its threads or a ROS context, is copied) as soon as the
report begins, so that its imports (numpy, matplotlib, the plotting code) overlap with the
reading of the bag here; the figures sent to it come back as what they drew. With one CPU, or
``FFTSM_REPORT_WORKERS=1``, or once the worker has died, every figure is drawn here, the same
files either way.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from types import TracebackType
from typing import Any, TypeVar

T = TypeVar('T')

#: Set to 1 to draw every figure in the report's own process.
WORKERS_VARIABLE = 'FFTSM_REPORT_WORKERS'


def _warm() -> None:
    """The worker's imports and matplotlib's fonts, before its first figure."""
    from fftsm_tools import plots, replay  # noqa: F401
    from fftsm_tools.plotting import pyplot

    plt = pyplot()
    fig = plt.figure(figsize=(1, 1))
    fig.text(0.5, 0.5, '0.1 s')
    fig.canvas.draw()
    plt.close(fig)


def _ready() -> bool:
    return True


class Job:
    """A figure drawn here or in the worker; :meth:`result` is what its function returned."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...],
                 future: Future[Any] | None) -> None:
        self._fn, self._args, self._future = fn, args, future
        self._value: Any = None
        self._done = future is None
        if future is None:
            self._value = fn(*args)

    def result(self) -> Any:
        if not self._done:
            assert self._future is not None
            try:
                self._value = self._future.result()
            except BrokenProcessPool:  # (the worker died: draw it here)
                self._value = self._fn(*self._args)
            self._done = True
        return self._value


class FigureWorker:
    """One worker process for figures (a context manager; ``enabled=False``: none)."""

    def __init__(self, enabled: bool = True) -> None:
        self._pool: ProcessPoolExecutor | None = None
        if enabled and len(os.sched_getaffinity(0)) > 1 and \
                os.environ.get(WORKERS_VARIABLE, '2') != '1':
            import multiprocessing

            self._pool = ProcessPoolExecutor(
                1, mp_context=multiprocessing.get_context('spawn'), initializer=_warm)
            self._pool.submit(_ready)  # (starts it now: its imports overlap the reading)

    @property
    def parallel(self) -> bool:
        """Whether figures sent with :meth:`away` are drawn in the worker."""
        return self._pool is not None

    def away(self, fn: Callable[..., T], *args: Any) -> Job:
        """``fn(*args)`` in the worker (``fn`` a module-level function, the arguments
        picklable), or here without one."""
        if self._pool is None:
            return Job(fn, args, None)
        try:
            return Job(fn, args, self._pool.submit(fn, *args))
        except BrokenProcessPool:
            self._pool = None
            return Job(fn, args, None)

    @staticmethod
    def here(fn: Callable[..., T], *args: Any) -> Job:
        """``fn(*args)`` in this process, now."""
        return Job(fn, args, None)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
