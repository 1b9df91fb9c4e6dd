"""The simulator's start gate (StartGate), driven at fixed times (no ROS).

As test_stepping drives StepProtocol: each check gets the monotonic time and the graph counts the
node would have read, and the test checks when the gate answers start against the rule written
out another way (every condition held without a break for start_delay).
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from fftsm_msgs_py.recorder_link import TopicProgress
from fftsm_sim.start_gate import RECORDER_START_TIMEOUT_S, StartCheck, StartGate

STATES = '/joint_states'


def _nobody(topic: str) -> int:
    raise AssertionError(f'the graph was asked for {topic}')


def test_it_starts_once_the_consumers_have_been_matched_for_the_start_delay() -> None:
    gate = StartGate(min_subscribers=2, start_delay=0.5, recorder_window=0)
    # (now, /joint_states subscribers, command publishers): matched from 0.2, broken at 0.4,
    # matched again from 0.5 on.
    checks = [(0.0, 0, 0), (0.1, 2, 0), (0.2, 2, 1), (0.3, 3, 1), (0.4, 1, 1), (0.5, 2, 1),
              (0.9, 2, 1), (1.0, 2, 1), (1.1, 2, 1)]
    answers = [gate.check(now, subs, pubs, 0, None, _nobody).start for now, subs, pubs in checks]
    matched_since = None
    expected = []
    for now, subs, pubs in checks:  # the rule, written out
        if subs >= 2 and pubs >= 1:
            matched_since = now if matched_since is None else matched_since
        else:
            matched_since = None
        expected.append(matched_since is not None and now - matched_since >= 0.5
                        and True not in expected)
    assert answers == expected == [False] * 7 + [True, False]
    assert gate.started


def test_without_a_delay_it_starts_at_the_first_check_that_finds_the_consumers() -> None:
    gate = StartGate(min_subscribers=0, start_delay=0.0, recorder_window=8)
    assert gate.check(5.0, 0, 0, 0, None, _nobody) == StartCheck(False)  # no command publisher
    assert gate.check(5.01, 0, 1, 0, None, _nobody) == StartCheck(True)  # (no recorder)
    assert gate.check(5.02, 0, 1, 0, None, _nobody) == StartCheck(False)  # (once)


def test_a_recorder_is_waited_for_until_it_has_matched_every_publisher_it_records() -> None:
    publishers = {STATES: 1, '/clock': 1, '/effort_controller/commands': 1}
    gate = StartGate(min_subscribers=1, start_delay=0.0, recorder_window=8)
    assert not gate.check(1.0, 1, 1, 1, None, publishers.__getitem__).start  # no status yet
    behind = {STATES: TopicProgress(0, 1), '/clock': TopicProgress(0, 0)}
    assert not gate.check(1.1, 1, 1, 1, behind, publishers.__getitem__).start
    # The graph's view: a topic nobody publishes on is matched by a recorder with none.
    publishers['/clock'] = 0
    assert gate.check(1.2, 1, 1, 1, behind, publishers.__getitem__) == StartCheck(True)


def test_a_recorder_that_is_not_publishing_its_status_or_no_window_is_not_waited_for() -> None:
    behind = {STATES: TopicProgress(0, 0)}
    for window, recorders in ((0, 1), (8, 0)):
        gate = StartGate(min_subscribers=1, start_delay=0.0, recorder_window=window)
        assert gate.recorder_ready(0.0, recorders, behind, lambda topic: 1) == StartCheck(True)


def test_the_recorder_is_waited_for_the_timeout_from_the_first_check_that_asks_it() -> None:
    gate = StartGate(min_subscribers=1, start_delay=0.0, recorder_window=8)
    behind = {STATES: TopicProgress(0, 0)}
    assert not gate.check(0.0, 0, 1, 1, behind, lambda topic: 1).start  # (not asked yet)
    t0 = 3.0
    for now in (t0, t0 + 5.0, t0 + RECORDER_START_TIMEOUT_S):  # (the timeout is closed)
        assert gate.check(now, 1, 1, 1, behind, lambda topic: 1) == StartCheck(False)
    check = gate.check(t0 + RECORDER_START_TIMEOUT_S + 0.01, 1, 1, 1, behind, lambda topic: 1)
    assert check == StartCheck(True, "the recorder has not matched every publisher of "
                                     "['/joint_states'] after 10 s; starting anyway (the bag "
                                     'may miss their first messages)')


def test_the_recorder_timeout_is_told_once_and_the_start_delay_still_applies() -> None:
    gate = StartGate(min_subscribers=1, start_delay=0.5, recorder_window=8,
                     recorder_timeout_s=1.0)
    checks = [gate.check(now, 1, 1, 1, None, _nobody) for now in (0.0, 1.5, 1.8, 2.0, 2.1)]
    assert [c.start for c in checks] == [False, False, False, True, False]
    assert [c.warning is not None for c in checks] == [False, True, False, False, False]
    assert checks[1].warning is not None and "['(no status yet)'] after 1 s" in checks[1].warning


@pytest.mark.parametrize('delay', [0.0, 0.02, 0.5])
def test_a_break_in_the_consumers_restarts_the_start_delay(delay: float) -> None:
    gate = StartGate(min_subscribers=1, start_delay=delay, recorder_window=0)
    assert not gate.check(0.0, 0, 1, 0, None, _nobody).start
    first = gate.check(1.0, 1, 1, 0, None, _nobody).start
    assert first is (delay == 0.0)
    if not first:
        assert not gate.check(1.0 + delay / 2, 0, 1, 0, None, _nobody).start  # a break
        assert not gate.check(1.0 + delay, 1, 1, 0, None, _nobody).start  # counted afresh
        assert gate.check(1.0 + 2 * delay, 1, 1, 0, None, _nobody).start


def test_the_start_gate_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_sim.start_gate; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'


def test_a_run_that_asks_for_its_recorder_waits_until_one_is_in_sight() -> None:
    """min_recorders (fftsm run's 1 when it records): both subscribers matched, one of them a
    subscriber left in the graph by a killed process or the recorder's reader not yet named,
    and no recorder in sight: no start until one is, and its status matches."""
    publishers = {STATES: 1}
    matched = {STATES: TopicProgress(0, 1)}
    gate = StartGate(min_subscribers=2, start_delay=0.0, recorder_window=8, min_recorders=1)
    assert [gate.check(t, 2, 1, 0, None, _nobody).start for t in (1.0, 1.1, 30.0)] == \
        [False] * 3  # (no recorder in sight: not even the recorder timeout starts it)
    assert not gate.check(30.1, 2, 1, 1, None, publishers.__getitem__).start  # no status yet
    assert gate.check(30.2, 2, 1, 1, matched, publishers.__getitem__) == StartCheck(True)
    # Without a window nothing is waited for: min_recorders does not apply.
    gate = StartGate(min_subscribers=2, start_delay=0.0, recorder_window=0, min_recorders=1)
    assert gate.check(1.0, 2, 1, 0, None, _nobody) == StartCheck(True)


def test_more_subscribers_than_asked_for_or_a_second_command_publisher_still_start() -> None:
    """The counts are lower bounds: a second viewer of the states, or a second command
    publisher (another controller, a `ros2 topic pub`), does not hold the start back."""
    for subscribers, command_publishers in ((3, 1), (2, 2), (5, 3)):
        gate = StartGate(min_subscribers=2, start_delay=0.0, recorder_window=0)
        assert gate.check(1.0, subscribers, command_publishers, 0, None, _nobody) == \
            StartCheck(True), (subscribers, command_publishers)
