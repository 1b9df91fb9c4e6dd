"""The lockstep hold (StateHold) over a real RecorderGate, driven at fixed times (no ROS).

The gate counts what the node published and reads what the recorder reports; the test feeds
both at fixed monotonic times and checks which state is answered when, against the sequence
of states offered.
"""

from __future__ import annotations

import subprocess
import sys

from fftsm_controller.state_hold import Released, StateHold
from fftsm_msgs_py.recorder_link import RecorderGate, TopicProgress

TOPIC = '/effort_controller/commands'


def _behind(window: int = 2, stall_timeout_s: float = 5.0) -> RecorderGate:
    """A gate whose recorder has matched and recorded nothing of ``window`` commands."""
    gate = RecorderGate([TOPIC], window, stall_timeout_s)
    gate.on_status({TOPIC: TopicProgress(recorded=0, matched=1)}, 0.0)
    for _ in range(window):
        gate.published(TOPIC)
    return gate


def test_the_newest_state_waits_until_the_recorder_catches_up() -> None:
    gate = _behind()
    hold: StateHold[str] = StateHold(gate)
    offered = ['s1', 's2', 's3']  # (a lockstep simulator re-sends the state it waits for)
    assert [hold.offer(s, 0.1 + 0.01 * k) for k, s in enumerate(offered)] == [None] * 3
    assert hold.held == offered[-1] and hold.holds == 1  # one hold, the newest state
    assert hold.release(0.2) is None  # still 2 commands behind
    gate.on_status({TOPIC: TopicProgress(recorded=1, matched=1)}, 0.3)
    assert hold.release(0.3) == Released(offered[-1], None, 0)
    assert hold.held is None and hold.release(0.31) is None  # (released once)
    assert hold.offer('s4', 0.32) == 's4' and hold.holds == 1  # open: answered at once


def test_each_hold_that_begins_is_counted_once() -> None:
    gate = _behind()
    hold: StateHold[int] = StateHold(gate)
    blocked_at = []
    for k in range(12):
        if k in (4, 9):  # the recorder falls behind again
            gate.published(TOPIC)
            gate.published(TOPIC)
        blocked_at.append(gate.blocked(0.01 * k))
        if hold.offer(k, 0.01 * k) is None:
            if k % 3 == 2:
                recorded = gate.counts[TOPIC] - 1
                gate.on_status({TOPIC: TopicProgress(recorded, 1)}, 0.01 * k)
                released = hold.release(0.01 * k)
                assert released is not None and released.state == k
    starts = sum(1 for k, b in enumerate(blocked_at) if b and (k == 0 or not blocked_at[k - 1]))
    assert hold.holds == starts == 3


def test_a_recorder_that_stalls_is_given_up_with_one_warning() -> None:
    gate = _behind(stall_timeout_s=5.0)
    hold: StateHold[str] = StateHold(gate)
    assert hold.offer('s', 0.0) is None
    assert hold.release(5.0) is None  # closed for exactly the timeout: still waiting
    released = hold.release(5.01)
    assert released is not None and released.state == 's' and released.stalls == 1
    assert released.stall_warning == ('the recorder has not caught up for 5 s: no longer '
                                      'waiting for it (the bag may miss messages from here on)')
    assert hold.offer('t', 5.02) == 't'  # (no longer gated)


def test_a_held_state_is_released_when_the_recorder_has_gone() -> None:
    gate = _behind()
    hold: StateHold[str] = StateHold(gate)
    assert hold.offer('s', 1.0) is None
    assert hold.release(1.1, recorder_gone=False) is None
    assert hold.release(1.2, recorder_gone=True) == Released('s', None, 0)
    assert not gate.engaged


def test_without_a_recorder_window_nothing_is_ever_held() -> None:
    gate = RecorderGate([TOPIC], 0)
    hold: StateHold[int] = StateHold(gate)
    for k in range(20):
        gate.published(TOPIC)
        assert hold.offer(k, 0.001 * k) == k
    assert hold.holds == 0 and hold.held is None and hold.release(1.0) is None


def test_the_state_hold_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_controller.state_hold; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
