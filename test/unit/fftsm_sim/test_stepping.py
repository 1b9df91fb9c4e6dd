"""The simulator's stepping protocol and both nodes' watchdog, driven at fixed times (no ROS).

The way ros2_controllers' controller tests drive ``update(time, period)``: every call gets the
time it would have read, and the test checks what it decides.
"""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_msgs_py.watchdog import Watchdog
from fftsm_sim.stepping import Action, RingBuffer, StepProtocol

MS = 1_000_000  # ns


# --- the watchdog ---------------------------------------------------------------------------

@pytest.mark.parametrize('expired_unfed', [True, False])
def test_an_unfed_watchdog_is_expired_as_its_flag_says(expired_unfed: bool) -> None:
    dog = Watchdog(10, expired_unfed)
    assert dog.last_feed is None and dog.silence(5) is None
    assert dog.expired(0) is expired_unfed
    assert dog.check(0) is expired_unfed
    assert dog.trips == int(expired_unfed) and dog.tripped is expired_unfed
    dog.feed(3)
    assert not dog.expired(3) and dog.last_feed == 3
    dog.unfeed()
    assert dog.last_feed is None and dog.expired(1000) is expired_unfed


def test_the_watchdog_expires_exactly_timeout_after_the_latest_feed() -> None:
    dog = Watchdog(10, expired_unfed=False)
    dog.feed(100)
    assert [dog.expired(t) for t in (100, 109, 110, 111)] == [False, False, True, True]
    assert dog.silence(107) == 7 and dog.silence(250) == 150
    dog.feed(105)  # a later feed moves the deadline
    assert not dog.expired(114) and dog.expired(115)
    assert dog.trips == 0 and not dog.tripped  # expired() has no side effect


def test_each_silence_counts_one_trip_and_a_feed_ends_it_with_its_length() -> None:
    dog = Watchdog(10, expired_unfed=False)
    assert dog.feed(0) is None  # nothing had tripped
    assert dog.feed(4) is None
    assert not dog.check(13)
    assert [dog.check(t) for t in (14, 15, 40)] == [True, True, True]
    assert dog.trips == 1 and dog.tripped
    assert dog.feed(42) == 38  # the silence it ended: since the feed at 4
    assert not dog.tripped and dog.trips == 1
    assert not dog.check(51) and dog.check(52) and dog.check(60)
    assert dog.trips == 2


def test_a_check_that_finds_it_alive_again_clears_the_trip() -> None:
    dog = Watchdog(10, expired_unfed=False)
    dog.feed(0)
    assert dog.check(10)
    dog.timeout = 100  # raised at run time (a parameter change)
    assert not dog.check(20) and not dog.tripped
    assert dog.feed(21) is None  # no trip to end
    assert dog.check(121) and dog.trips == 2


# --- the stepping protocol --------------------------------------------------------------------

def lockstep(retries: int = 2, timeout_ns: int = 10 * MS) -> StepProtocol:
    return StepProtocol(3, lockstep=True, command_timeout_ns=timeout_ns,
                        lockstep_timeout=0.05, lockstep_retries=retries)


def started(protocol: StepProtocol, tau: tuple[float, ...] = (1.0, 2.0, 3.0)) -> StepProtocol:
    """Started at t = 0, the first state published at wall 0 and answered with ``tau``."""
    protocol.start(0)
    protocol.published(0.0, resend=False)
    assert protocol.on_command(np.array(tau), 0, 0.001) is Action.ADVANCE
    return protocol


def test_a_lockstep_command_advances_only_a_state_that_awaits_it() -> None:
    protocol = lockstep()
    protocol.start(0)
    assert not protocol.awaiting
    assert protocol.on_command(np.array([1.0, 2.0, 3.0]), 0, 0.0) is Action.WAIT  # nothing sent
    protocol.published(1.0, resend=False)
    assert protocol.awaiting
    assert protocol.on_command(np.array([4.0, 5.0, 6.0]), 0, 1.0003) is Action.ADVANCE
    np.testing.assert_array_equal(protocol.tau, [4.0, 5.0, 6.0])
    protocol.hold()  # held for the recorder: a command does not step
    assert protocol.on_command(np.array([7.0, 8.0, 9.0]), 0, 1.1) is Action.WAIT


def test_the_latency_is_the_first_answer_after_each_state() -> None:
    protocol = lockstep()
    protocol.start(0)
    protocol.published(2.0, resend=False)
    protocol.on_command(np.array([1.0, 1.0, 1.0]), 0, 2.0004)
    protocol.on_command(np.array([2.0, 2.0, 2.0]), 0, 2.5)  # a second one: not a latency
    protocol.published(3.0, resend=False)
    protocol.on_command(np.array([3.0, 3.0, 3.0]), MS, 3.0002)
    assert protocol.latency.percentile(0) == pytest.approx(0.0002)
    assert protocol.latency.percentile(100) == pytest.approx(0.0004)
    assert protocol.latency.percentile(50) == pytest.approx(0.0003)


def test_the_step_applies_the_latest_command_until_the_watchdog_expires() -> None:
    protocol = started(lockstep())
    for k in range(10):  # the command came at t = 0: held for exactly 10 steps of 1 ms
        np.testing.assert_array_equal(protocol.torque_for_step(k * MS), [1.0, 2.0, 3.0])
        assert not protocol.zero_torque
    assert protocol.counters['watchdog_trips'] == 0
    for k in range(10, 13):
        np.testing.assert_array_equal(protocol.torque_for_step(k * MS), 0.0)
        assert protocol.zero_torque
    assert protocol.counters['watchdog_trips'] == 1
    np.testing.assert_array_equal(protocol.tau, [1.0, 2.0, 3.0])  # the command is kept
    protocol.on_command(np.array([5.0, 5.0, 5.0]), 13 * MS, 0.1)
    np.testing.assert_array_equal(protocol.torque_for_step(13 * MS), 5.0)
    assert protocol.applied is protocol.torque_for_step(14 * MS)  # the one buffer
    np.testing.assert_array_equal(protocol.torque_for_step(23 * MS), 0.0)
    assert protocol.counters['watchdog_trips'] == 2


def test_before_start_and_after_a_reset_the_plant_gets_zero_torque() -> None:
    protocol = lockstep()
    np.testing.assert_array_equal(protocol.torque_for_step(0), 0.0)  # no command yet
    started(protocol)
    np.testing.assert_array_equal(protocol.torque_for_step(MS), [1.0, 2.0, 3.0])
    protocol.reset()
    np.testing.assert_array_equal(protocol.tau, 0.0)
    np.testing.assert_array_equal(protocol.applied, 0.0)
    np.testing.assert_array_equal(protocol.torque_for_step(MS), 0.0)


def test_a_changed_command_timeout_takes_effect_at_the_next_step() -> None:
    protocol = started(lockstep())
    protocol.command_timeout_ns = 3 * MS
    assert protocol.command_timeout_ns == 3 * MS
    np.testing.assert_array_equal(protocol.torque_for_step(2 * MS), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(protocol.torque_for_step(3 * MS), 0.0)


def test_a_state_is_resent_after_the_lockstep_timeout_then_its_step_is_given_up() -> None:
    protocol = started(lockstep(retries=2))
    protocol.lockstep_timeout = 0.0625  # (binary-exact times below)
    protocol.published(1.0, resend=False)  # state 1
    assert protocol.lockstep_tick(1.03, False, False) is Action.WAIT
    assert protocol.lockstep_tick(1.0625, False, False) is Action.WAIT  # at, not beyond
    assert protocol.lockstep_tick(1.0626, False, False) is Action.RESEND
    protocol.published(1.0626, resend=True)
    assert protocol.lockstep_tick(1.1, False, False) is Action.WAIT  # counted from the re-send
    assert protocol.lockstep_tick(1.13, False, False) is Action.RESEND
    protocol.published(1.13, resend=True)
    assert protocol.lockstep_tick(1.2, False, False) is Action.ADVANCE  # retries used up
    assert protocol.counters == {'missed_commands': 1, 'watchdog_trips': 0,
                                 'state_resends': 2, 'stale_commands': 0,
                                 'skipped_periods': 0}
    protocol.published(1.2, resend=False)  # the next state: its own retries
    assert protocol.lockstep_tick(1.27, False, False) is Action.RESEND


def test_an_answering_controller_is_waited_for_lockstep_patience_then_only_the_retries() -> None:
    protocol = started(lockstep(retries=1))
    protocol.lockstep_patience = 1.0
    protocol.published(1.0, resend=False)
    wall = 1.0
    while wall < 1.95:  # a stalled controller: re-sent beyond the retries, never given up
        wall += 0.06
        assert protocol.lockstep_tick(wall, False, False) is Action.RESEND, wall
        protocol.published(wall, resend=True)
    assert protocol.lockstep_tick(2.06, False, False) is Action.ADVANCE  # patience over
    assert protocol.counters['missed_commands'] == 1
    protocol.published(2.06, resend=False)  # given up once: the next state has the retries only
    assert protocol.lockstep_tick(2.12, False, False) is Action.RESEND
    protocol.published(2.12, resend=True)
    assert protocol.lockstep_tick(2.18, False, False) is Action.ADVANCE
    protocol.published(2.18, resend=False)
    assert protocol.on_command(np.array([4.0, 5.0, 6.0]), 2 * MS, 2.2) is Action.ADVANCE
    protocol.published(2.2, resend=False)  # answered again: patient again
    assert protocol.lockstep_tick(2.26, False, False) is Action.RESEND
    protocol.published(2.26, resend=True)
    assert protocol.lockstep_tick(2.32, False, False) is Action.RESEND
    assert protocol.counters['missed_commands'] == 2


def test_the_first_state_is_resent_until_it_is_answered() -> None:
    protocol = lockstep(retries=1)
    protocol.start(0)
    protocol.published(0.0, resend=False)
    for k in range(1, 6):  # beyond the retries: discovery may take seconds
        assert protocol.lockstep_tick(0.06 * k, False, False) is Action.RESEND
        protocol.published(0.06 * k, resend=True)
    assert protocol.counters['missed_commands'] == 0
    protocol.on_command(np.array([1.0, 1.0, 1.0]), 0, 0.31)
    protocol.published(0.4, resend=False)
    assert protocol.lockstep_tick(0.46, False, False) is Action.RESEND
    protocol.published(0.46, resend=True)
    assert protocol.lockstep_tick(0.52, False, False) is Action.ADVANCE
    protocol.reset()  # back at t = 0: waits for a first answer again
    protocol.published(0.6, resend=False)
    for k in range(1, 4):
        assert protocol.lockstep_tick(0.6 + 0.06 * k, False, False) is Action.RESEND
        protocol.published(0.6 + 0.06 * k, resend=True)


def test_a_quiet_recorder_stops_the_clock_and_a_busy_one_extends_the_wait() -> None:
    protocol = started(lockstep(retries=0))
    protocol.published(1.0, resend=False)
    assert protocol.lockstep_tick(5.0, True, False) is Action.WAIT  # descheduled recorder
    assert protocol.lockstep_tick(5.0, True, True) is Action.WAIT
    assert protocol.counters['missed_commands'] == 0
    assert protocol.lockstep_tick(5.0, False, True) is Action.WAIT  # writing: wait anew
    assert protocol.lockstep_tick(5.04, False, False) is Action.WAIT  # from 5.0
    assert protocol.lockstep_tick(5.06, False, False) is Action.ADVANCE
    assert protocol.counters['missed_commands'] == 1


def test_realtime_never_steps_on_a_command_and_counts_steps_without_one() -> None:
    protocol = StepProtocol(2, lockstep=False, command_timeout_ns=10 * MS,
                            lockstep_timeout=0.05, lockstep_retries=3)
    protocol.start(0)
    protocol.published(0.0, resend=False)
    assert protocol.lockstep_tick(9.0, False, False) is Action.WAIT  # no lockstep checks
    assert protocol.on_command(np.array([1.0, 1.0]), 0, 0.0002) is Action.WAIT
    protocol.realtime_tick(0.001, 0.001)  # answered: not a miss
    protocol.published(0.001, resend=False)
    protocol.realtime_tick(0.0022, 0.001)  # no answer to that state: a miss
    protocol.published(0.0022, resend=False)
    protocol.realtime_tick(0.0030, 0.001)
    assert protocol.counters['missed_commands'] == 2
    assert protocol.jitter.percentile(100, absolute=True) == pytest.approx(0.0002)
    assert protocol.jitter.percentile(0) == pytest.approx(-0.0002)


def test_one_late_repeat_per_resent_state_is_dropped_and_others_answer() -> None:
    protocol = started(lockstep(retries=3))
    protocol.published(1.0, resend=False)
    for wall in (1.06, 1.12):  # two re-sends: two repeats to expect
        assert protocol.lockstep_tick(wall, False, False) is Action.RESEND
        protocol.published(wall, resend=True)
    assert protocol.on_command(np.array([2.0, 2.0, 2.0]), MS, 1.13) is Action.ADVANCE
    protocol.published(1.14, resend=False)
    same = np.array([2.0, 2.0, 2.0])
    assert protocol.on_command(same.copy(), MS, 1.15) is Action.WAIT  # repeats of the answer
    assert protocol.on_command(same.copy(), MS, 1.15) is Action.WAIT
    assert protocol.counters['stale_commands'] == 2
    assert protocol.on_command(same.copy(), MS, 1.16) is Action.ADVANCE  # none expected now
    protocol.published(1.2, resend=False)
    assert protocol.lockstep_tick(1.26, False, False) is Action.RESEND
    protocol.published(1.26, resend=True)
    assert protocol.on_command(np.array([3.0, 3.0, 3.0]), MS, 1.27) is Action.ADVANCE  # new
    assert protocol.counters['stale_commands'] == 2


def test_no_repeat_is_expected_while_the_watchdog_holds_zero_torque() -> None:
    protocol = started(lockstep(retries=3))
    protocol.torque_for_step(20 * MS)  # the controller is gone
    assert protocol.zero_torque
    protocol.published(1.0, resend=False)
    assert protocol.lockstep_tick(1.06, False, False) is Action.RESEND
    protocol.published(1.06, resend=True)
    assert protocol.on_command(np.array([1.0, 2.0, 3.0]), 20 * MS, 1.07) is Action.ADVANCE


def test_a_watchdog_trip_forgets_the_repeats_it_expected() -> None:
    protocol = started(lockstep(retries=3))
    protocol.published(1.0, resend=False)
    assert protocol.lockstep_tick(1.06, False, False) is Action.RESEND
    protocol.published(1.06, resend=True)
    protocol.torque_for_step(20 * MS)  # (the step was given up long after)
    protocol.published(1.2, resend=False)
    assert protocol.on_command(np.array([1.0, 2.0, 3.0]), 20 * MS, 1.21) is Action.ADVANCE
    assert protocol.counters['stale_commands'] == 0


def test_the_ring_buffer_keeps_the_last_samples() -> None:
    ring = RingBuffer(3)
    assert ring.percentile(50) is None
    for x in (100.0, -1.0, 2.0, -3.0):
        ring.append(x)
    assert ring.percentile(100) == 2.0 and ring.percentile(0) == -3.0
    assert ring.percentile(100, absolute=True) == 3.0
    assert ring.percentile(50) == -1.0
    for x in (7.0, 8.0, 9.0, 10.0):  # round again, and again
        ring.append(x)
    assert (ring.percentile(0), ring.percentile(100)) == (8.0, 10.0)



@pytest.mark.parametrize('size, samples', [(10000, 25000), (10000, 37), (5, 5), (4, 3), (1, 6)])
@pytest.mark.parametrize('absolute', [False, True])
def test_the_ring_buffer_percentiles_are_numpys(size: int, samples: int, absolute: bool) -> None:
    """The sort-and-interpolate percentiles equal np.percentile's default (linear) method
    over the window, and leave the window itself as it was."""
    values = np.random.default_rng(samples).standard_normal(samples)
    ring = RingBuffer(size)
    for x in values:
        ring.append(float(x))
    window = values[-size:]
    window = np.abs(window) if absolute else window
    pcts = (0.0, 0.1, 1.0, 25.0, 50.0, 99.0, 99.9, 100.0)
    got = ring.percentiles(pcts, absolute=absolute)
    assert got is not None
    np.testing.assert_allclose(got, np.percentile(window, pcts), rtol=1e-12, atol=0.0)
    assert ring.percentiles(pcts, absolute=absolute) == got  # (the data were not sorted)
    assert ring.percentile(99.0, absolute=absolute) == got[pcts.index(99.0)]

def test_before_start_the_watchdog_holds_zero_torque_and_says_so() -> None:
    protocol = lockstep()
    np.testing.assert_array_equal(protocol.torque_for_step(0), 0.0)
    assert protocol.zero_torque and protocol.counters['watchdog_trips'] == 1


def test_a_realtime_step_before_any_command_is_a_miss() -> None:
    protocol = StepProtocol(2, lockstep=False, command_timeout_ns=10 * MS,
                            lockstep_timeout=0.05, lockstep_retries=3)
    protocol.start(0)
    protocol.published(0.0, resend=False)
    protocol.realtime_tick(0.001, 0.001)
    assert protocol.counters['missed_commands'] == 1


def test_a_command_before_any_state_is_not_a_latency() -> None:
    protocol = lockstep()
    protocol.on_command(np.array([1.0, 1.0, 1.0]), 0, 5.0)
    assert protocol.latency.percentile(50) is None
    assert protocol.lockstep_tick(100.0, False, False) is Action.WAIT  # nothing was sent


def test_fewer_retries_set_while_a_state_waits_take_effect_at_once() -> None:
    protocol = started(lockstep(retries=3))
    protocol.published(1.0, resend=False)
    for wall in (1.06, 1.12):
        assert protocol.lockstep_tick(wall, False, False) is Action.RESEND
        protocol.published(wall, resend=True)
    protocol.lockstep_retries = 1  # a parameter change: two re-sends already made
    assert protocol.lockstep_tick(1.18, False, False) is Action.ADVANCE


def test_after_a_trip_the_next_resent_state_expects_exactly_one_repeat() -> None:
    protocol = started(lockstep(retries=3))
    protocol.torque_for_step(20 * MS)  # a trip: nothing expected any more
    protocol.on_command(np.array([4.0, 4.0, 4.0]), 20 * MS, 1.0)  # the controller is back
    protocol.torque_for_step(20 * MS)
    protocol.published(1.0, resend=False)
    assert protocol.lockstep_tick(1.06, False, False) is Action.RESEND
    protocol.published(1.06, resend=True)
    assert protocol.on_command(np.array([5.0, 5.0, 5.0]), 21 * MS, 1.07) is Action.ADVANCE
    protocol.published(1.08, resend=False)
    assert protocol.on_command(np.array([5.0, 5.0, 5.0]), 21 * MS, 1.09) is Action.WAIT
    assert protocol.counters['stale_commands'] == 1


def test_a_late_real_time_tick_counts_the_periods_the_timer_skipped() -> None:
    protocol = StepProtocol(2, lockstep=False, command_timeout_ns=10 * MS,
                            lockstep_timeout=0.05, lockstep_retries=3)
    protocol.realtime_tick(1.000, 0.001)
    protocol.realtime_tick(1.0014, 0.001)  # late, but no period skipped
    protocol.realtime_tick(1.0041, 0.001)  # 2.7 periods: the timer skipped two
    protocol.realtime_tick(1.0050, 0.001)
    assert protocol.counters['skipped_periods'] == 2
    protocol.realtime_tick(1.0053, 0.001)  # early after a late one: nothing skipped, no less
    assert protocol.counters['skipped_periods'] == 2


def test_steps_longer_than_the_period_count_the_periods_the_timer_skips() -> None:
    # Each step takes 1.16 ms: the timer fires as soon as the last one ends, 1.16 ms apart,
    # and its grid of 1 ms periods runs ahead; over 100 ticks it has skipped 16 periods
    # (116 ms of wall time, 100 steps), though no interval is as long as two periods.
    protocol = StepProtocol(2, lockstep=False, command_timeout_ns=10 * MS,
                            lockstep_timeout=0.05, lockstep_retries=3)
    for k in range(101):
        protocol.realtime_tick(1.0 + 0.00116 * k, 0.001)
    assert protocol.counters['skipped_periods'] == 16
    # What the simulator reports as its timer's rate: steps and skips over the wall time.
    assert (100 + protocol.counters['skipped_periods']) / 0.116 == pytest.approx(1000.0)


def test_a_late_first_tick_and_a_stall_before_the_end_count_as_skipped_periods() -> None:
    # The grid starts when stepping does (start with wall): a first tick 261 ms late skipped
    # 260 periods, and a stall before the tick that ends the run (step=False: no step, no
    # miss) counts too, so steps and skips over the wall time stay the timer's 1 kHz.
    protocol = StepProtocol(2, lockstep=False, command_timeout_ns=10 * MS,
                            lockstep_timeout=0.05, lockstep_retries=3)
    protocol.start(0, wall=1.0)
    protocol.realtime_tick(1.261, 0.001)
    assert protocol.counters['skipped_periods'] == 260
    for k in range(1, 100):
        protocol.on_command(np.zeros(2), k * MS, 1.261 + 0.001 * k - 0.0005)
        protocol.realtime_tick(1.261 + 0.001 * k, 0.001)
    misses = protocol.counters['missed_commands']
    protocol.realtime_tick(1.261 + 0.099 + 0.151, 0.001, step=False)  # 150 ms stall, then end
    assert protocol.counters['skipped_periods'] == 410
    assert protocol.counters['missed_commands'] == misses
    steps, wall = 100, 0.511
    assert (steps + protocol.counters['skipped_periods']) / wall == pytest.approx(1000.0, rel=2e-3)
