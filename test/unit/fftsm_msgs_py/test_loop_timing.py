"""The loop-timing statistics of /diagnostics (fftsm_msgs_py.loop_timing) against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.loop_timing import (
    EDGES_US,
    LoopTiming,
    TimingStatistics,
    histograms_from_fields,
    parse_histogram,
)


def _numpy_counts(samples_s: np.ndarray) -> np.ndarray:
    counts, _ = np.histogram(samples_s * 1e6, bins=[0.0, *EDGES_US, np.inf])
    return counts


def test_the_statistics_are_numpys_over_the_last_window_of_samples() -> None:
    rng = np.random.default_rng(0)
    samples = rng.lognormal(np.log(1e-3), 0.3, size=250)
    stats = TimingStatistics(window=100)
    for x in samples:
        stats.add(float(x))
    window = samples[-100:]
    s = stats.summary()
    assert s.samples == 100 and stats.total == 250
    np.testing.assert_allclose([s.mean, s.min, s.max, s.std],
                               [window.mean(), window.min(), window.max(), window.std()],
                               rtol=1e-12)


def test_a_window_not_yet_full_is_the_samples_so_far_and_an_empty_one_nan() -> None:
    stats = TimingStatistics(window=10)
    assert stats.summary().samples == 0 and np.isnan(stats.summary().mean)
    for x in (1e-3, 2e-3, 4e-3):
        stats.add(x)
    s = stats.summary()
    np.testing.assert_allclose([s.mean, s.std], [np.mean([1e-3, 2e-3, 4e-3]),
                                                 np.std([1e-3, 2e-3, 4e-3])], rtol=1e-12)


def test_the_histogram_counts_every_sample_in_numpys_bins_edges_included() -> None:
    rng = np.random.default_rng(1)
    edges_s = np.array(EDGES_US) / 1e6
    samples = np.concatenate([rng.uniform(0.0, 2.0, size=2000) ** 4, edges_s, [0.0, 5.0]])
    stats = TimingStatistics(window=16)
    for x in samples:
        stats.add(float(x))
    np.testing.assert_array_equal(stats.counts, _numpy_counts(samples))


def test_a_sample_that_is_not_a_time_is_ignored() -> None:
    stats = TimingStatistics(window=4)
    for x in (float('nan'), -1e-3, float('inf'), 1e-3):
        stats.add(x)
    assert stats.total == 1 and sum(stats.counts) == 1


def test_the_window_must_hold_a_sample() -> None:
    with pytest.raises(InterfaceError, match='window must hold >= 1 sample, got 0'):
        TimingStatistics(window=0)


def test_the_periodicity_is_the_time_between_ticks_and_a_restart_drops_the_gap() -> None:
    timing = LoopTiming(window=8)
    for t in (10.000, 10.001, 10.003):
        timing.tick(t)
    timing.restart()
    timing.tick(20.0)
    timing.tick(20.002)
    s = timing.periodicity.summary()
    np.testing.assert_allclose([s.samples, s.min, s.max], [3, 0.001, 0.002], rtol=1e-9)


def test_the_diagnostics_values_give_back_the_histogram_and_the_statistics_in_us() -> None:
    rng = np.random.default_rng(2)
    periods = rng.uniform(0.8e-3, 1.3e-3, size=500)
    timing = LoopTiming(window=100)
    ticks = np.cumsum(np.r_[5.0, periods])
    for t in ticks:
        timing.tick(float(t))
        timing.execution_time.add(float(t) * 1e-5)
    fields = timing.fields()
    assert (fields['periodicity.window_size'], fields['periodicity.sample_count']) == \
        ('100', '100')
    np.testing.assert_allclose(float(fields['periodicity.average_us']),
                               np.diff(ticks)[-100:].mean() * 1e6, rtol=0, atol=1e-3)
    np.testing.assert_allclose(float(fields['execution_time.max_us']),
                               ticks[-100:].max() * 10, rtol=0, atol=1e-3)
    edges = np.array([0.0, *EDGES_US, np.inf])
    for name, samples in (('periodicity', np.diff(ticks)), ('execution_time', ticks * 1e-5)):
        h = histograms_from_fields(fields)[name]
        counts = _numpy_counts(samples)
        (used,) = np.nonzero(counts)
        np.testing.assert_array_equal(h.counts, counts[used])
        np.testing.assert_allclose(h.low_us, edges[used], rtol=1e-3)
        np.testing.assert_allclose(h.high_us, edges[used + 1], rtol=1e-3)


def test_a_histogram_text_that_is_not_bins_is_refused() -> None:
    with pytest.raises(InterfaceError, match="low-high:count, got '12'"):
        parse_histogram('1-2:3 12')
