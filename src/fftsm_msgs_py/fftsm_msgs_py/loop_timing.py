"""Loop timing as ros2_control's controller_manager reports it, ROS-free: the periodicity of a
node's loop and the execution time of its update (docs/performance.md "Loop timing on
/diagnostics").

:class:`TimingStatistics` keeps the last ``window`` samples of one quantity (wall s) in a ring
allocated once, for the statistics (mean, min, max, standard deviation over the window), and a
histogram of every sample since the start in fixed logarithmic bins (:data:`EDGES_US`), which
a report of the bag draws. :class:`LoopTiming` holds the two of one node and writes them as
/diagnostics values (:meth:`LoopTiming.fields`); :func:`histograms_from_fields` reads the
histograms back from those values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.errors import InterfaceError

#: Samples the statistics are taken over: the last 10 s of a 1 kHz loop.
WINDOW = 10000
#: Histogram bins a decade (bins of a factor 10 ** 0.1, about 26 %).
BINS_PER_DECADE = 10
#: The histogram's edges (us), from 0.89 us to 1.12 s, so that 1, 10, 100 us ... 1 s are the
#: middles of bins (a 1 kHz loop's 1000 us period is not split by an edge); below and above
#: them, one open bin each.
EDGES_US: tuple[float, ...] = tuple(10.0 ** ((k - 0.5) / BINS_PER_DECADE)
                                    for k in range(6 * BINS_PER_DECADE + 2))
#: The two quantities of a loop, as the /diagnostics keys begin.
PERIODICITY = 'periodicity'
EXECUTION_TIME = 'execution_time'
QUANTITIES = (PERIODICITY, EXECUTION_TIME)
#: The key suffix of a histogram.
HISTOGRAM = 'histogram_us'


class Summary(NamedTuple):
    """The statistics of a window of samples (s); NaN when it is empty."""

    samples: int
    mean: float
    min: float
    max: float
    std: float  #: the population standard deviation (ddof = 0)


class TimingStatistics:
    """The last ``window`` samples of one time (s) and a histogram of every sample.

    ``add`` costs a ring store and a bin increment (no allocation); ``summary`` a few numpy
    reductions over the window, once a diagnostics period.
    """

    def __init__(self, window: int = WINDOW) -> None:
        if window < 1:
            raise InterfaceError(f'the timing window must hold >= 1 sample, got {window!r}')
        self._ring = np.zeros(window)
        self._scratch = np.empty(window)  # (the deviations, for the standard deviation)
        self._count = 0
        self.counts = [0] * (len(EDGES_US) + 1)  #: per bin: below EDGES_US[0], ..., above

    @property
    def window(self) -> int:
        return int(self._ring.size)

    @property
    def total(self) -> int:
        """Samples since the start."""
        return self._count

    def add(self, seconds: float) -> None:
        """One sample (s); a non-finite or negative one is not a time and is ignored."""
        if not seconds >= 0.0 or seconds == math.inf:
            return
        self._ring[self._count % self._ring.size] = seconds
        self._count += 1
        us = seconds * 1e6
        if us < EDGES_US[0]:
            self.counts[0] += 1
        elif us >= EDGES_US[-1]:
            self.counts[-1] += 1
        else:  # (the log of an edge can round below its integer: bisect the neighbours)
            k = min(max(int(math.log10(us) * BINS_PER_DECADE + 0.5), 0), len(EDGES_US) - 2)
            k -= us < EDGES_US[k]
            k += us >= EDGES_US[k + 1]
            self.counts[k + 1] += 1

    def summary(self) -> Summary:
        """Mean, min, max and standard deviation of the window's samples (s)."""
        n = min(self._count, self._ring.size)
        if n == 0:
            return Summary(0, math.nan, math.nan, math.nan, math.nan)
        w, d = self._ring[:n], self._scratch[:n]
        mean = float(w.mean())
        np.subtract(w, mean, out=d)  # (two passes, as np.std, without its temporaries)
        std = math.sqrt(float(np.dot(d, d)) / n)
        return Summary(n, mean, float(w.min()), float(w.max()), std)


class LoopTiming:
    """The periodicity of a node's loop (the wall time between the states it takes) and the
    execution time of its update, as /diagnostics values."""

    def __init__(self, window: int = WINDOW) -> None:
        self.periodicity = TimingStatistics(window)
        self.execution_time = TimingStatistics(window)
        self._last: float | None = None

    def tick(self, now: float) -> None:
        """A state is taken at ``now`` (monotonic s): one period since the previous one."""
        if self._last is not None:
            self.periodicity.add(now - self._last)
        self._last = now

    def restart(self) -> None:
        """The loop stopped (a gap, a pause): the next tick begins a new period."""
        self._last = None

    def fields(self) -> dict[str, str]:
        """The /diagnostics values: per quantity ``window_size``, ``sample_count`` and the
        statistics over that window in us (``average_us``, ``min_us``, ``max_us``,
        ``standard_deviation_us``), and the histogram since the start (``histogram_us``)."""
        out: dict[str, str] = {}
        for name, stats in ((PERIODICITY, self.periodicity),
                            (EXECUTION_TIME, self.execution_time)):
            s = stats.summary()
            out[f'{name}.window_size'] = str(stats.window)
            out[f'{name}.sample_count'] = str(s.samples)
            for key, value in (('average', s.mean), ('min', s.min), ('max', s.max),
                               ('standard_deviation', s.std)):
                out[f'{name}.{key}_us'] = f'{value * 1e6:.3f}'
            out[f'{name}.{HISTOGRAM}'] = histogram_text(stats.counts)
        return out


def _edge(k: int) -> str:
    """Bin boundary ``k`` of a histogram (0: 0 us, last: inf) as the text writes it."""
    if k <= 0:
        return '0'
    if k > len(EDGES_US):
        return 'inf'
    return f'{EDGES_US[k - 1]:.4g}'


def histogram_text(counts: list[int]) -> str:
    """The bins that hold samples, ``low-high:count`` in us, space-separated
    (``794.3-1000:12 1000-1259:9950``); empty without samples."""
    return ' '.join(f'{_edge(k)}-{_edge(k + 1)}:{c}' for k, c in enumerate(counts) if c)


class Histogram(NamedTuple):
    """A histogram read back: bin edges (us; the first may be 0, the last inf) and counts."""

    low_us: NDArray[np.float64]
    high_us: NDArray[np.float64]
    counts: NDArray[np.int64]


def parse_histogram(text: str) -> Histogram:
    """The bins of :func:`histogram_text`'s ``text``."""
    low, high, counts = [], [], []
    for item in text.split():
        try:
            bounds, count = item.split(':')
            lo, hi = bounds.split('-')
            low.append(float(lo))
            high.append(float(hi))
            counts.append(int(count))
        except ValueError as err:
            raise InterfaceError(f'a histogram bin must read low-high:count, got '
                                 f'{item!r}') from err
    return Histogram(np.array(low), np.array(high), np.array(counts, dtype=np.int64))


def histograms_from_fields(fields: Mapping[str, str]) -> dict[str, Histogram]:
    """The histograms in a node's /diagnostics values, by quantity (those it has)."""
    return {name: parse_histogram(fields[f'{name}.{HISTOGRAM}']) for name in QUANTITIES
            if f'{name}.{HISTOGRAM}' in fields}
