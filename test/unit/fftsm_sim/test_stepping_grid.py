"""The real-time timer's skipped periods counted on its grid from any start
(fftsm_sim.stepping.StepProtocol), checked against periods counted one by one.

The monotonic clock starts at boot, so a run may start at a small wall time and last longer
than the time before it. config/mutation/watchdogs.toml runs it.
"""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_sim.stepping import Action, StepProtocol

MS = 1_000_000


@pytest.mark.parametrize('first', [0.05, 0.5, 1.0, 7.3])
def test_a_stall_longer_than_the_time_since_boot_counts_every_skipped_period(first: float
                                                                             ) -> None:
    dt = 0.01
    protocol = StepProtocol(2, lockstep=False, command_timeout_ns=10 * MS,
                            lockstep_timeout=0.05, lockstep_retries=3)
    protocol.realtime_tick(first, dt)
    stall = 3 * max(first, 1.0)  # the timer stops for longer than the clock had run
    protocol.realtime_tick(first + dt, dt)
    protocol.realtime_tick(first + dt + stall, dt)
    # Periods of the grid since the first tick, less the two ticks that came.
    grid = round((dt + stall) / dt)
    assert protocol.counters['skipped_periods'] == grid - 2


def test_lockstep_patience_is_a_closed_interval() -> None:
    # Binary fractions: the wall times and their differences are exact.
    protocol = StepProtocol(3, lockstep=True, command_timeout_ns=10 * MS,
                            lockstep_timeout=0.0625, lockstep_retries=0)
    protocol.start(0)
    protocol.published(0.0, resend=False)
    protocol.on_command(np.array([1.0, 2.0, 3.0]), 1 * MS, 0.001)
    protocol.lockstep_patience = 1.0
    protocol.published(1.0, resend=False)
    assert protocol.lockstep_tick(2.0, False, False) is Action.RESEND  # exactly the patience
    protocol.published(2.0, resend=True)
    assert protocol.lockstep_tick(2.125, False, False) is Action.ADVANCE
