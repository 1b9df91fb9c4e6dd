"""The simulator's lockstep hold (RecorderHold) over a real RecorderGate and StepProtocol, driven
at fixed times (no ROS).

The gate counts what the node published and reads the recorder's status bytes; the test feeds
both at fixed monotonic times and checks when the next state goes out, what the protocol is
told, and what the lockstep check hears of the recorder.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from fftsm_msgs_py import contract
from fftsm_msgs_py.recorder_link import RecorderGate, TopicProgress, status_bytes
from fftsm_sim.recorder_hold import (
    OWN_TOPICS,
    RECORDER_QUIET_S,
    RecorderHold,
    Released,
    gated_topics,
)
from fftsm_sim.stepping import Action, StepProtocol

MS = 1_000_000  # ns
STATES = contract.JOINT_STATES
COMMANDS = contract.COMMANDS


def _status(recorded: int, commands: int = 0) -> bytes:
    """The recorder's status: ``recorded`` states and ``commands`` of the controller's."""
    return status_bytes('fftsm_recorder', {STATES: TopicProgress(recorded, 1),
                                           COMMANDS: TopicProgress(commands, 1)})


def _hold(window: int = 2, stall_timeout_s: float = 5.0) -> tuple[RecorderHold, StepProtocol]:
    """A hold whose recorder has recorded nothing of ``window`` states published, its
    protocol awaiting the answer to the last one."""
    protocol = StepProtocol(7, True, 10 * MS, 0.05, 3, 2.0)
    gate = RecorderGate(gated_topics(truth=False), window, stall_timeout_s)
    hold = RecorderHold(gate, protocol)
    assert hold.on_status(_status(0), 0.0) is None
    for _ in range(window):
        gate.published(STATES)
    protocol.published(0.0, resend=False)
    return hold, protocol


def test_the_next_state_waits_until_the_recorder_catches_up() -> None:
    hold, protocol = _hold()
    assert protocol.awaiting
    assert hold.offer(0.01) is None  # two states behind: held
    assert hold.held and hold.holds == 1 and not protocol.awaiting  # (no answer awaited)
    assert hold.offer(0.02) is None and hold.holds == 1  # (the same hold)
    assert hold.on_status(_status(1), 0.03) is None
    assert hold.progress == {STATES: TopicProgress(1, 1), COMMANDS: TopicProgress(0, 1)}
    assert hold.offer(0.03) == Released(None)
    assert not hold.held and hold.counters == {'recorder_holds': 1, 'recorder_stalls': 0}
    hold.gate.published(STATES)  # behind again: a second hold
    assert hold.offer(0.04) is None and hold.holds == 2


def test_a_recorder_that_stalls_is_given_up_with_one_warning_and_counted() -> None:
    hold, _ = _hold(stall_timeout_s=5.0)
    assert hold.offer(1.0) is None
    assert hold.offer(6.0) is None  # closed for exactly the timeout: still waiting
    released = hold.offer(6.01)
    assert released == Released('the recorder has not caught up for 5 s: no longer waiting '
                                'for it (the bag may miss messages from here on)')
    assert hold.counters == {'recorder_holds': 1, 'recorder_stalls': 1}
    hold.gate.published(STATES)
    hold.gate.published(STATES)
    assert hold.offer(6.02) == Released(None)  # (no longer gated, no second warning)


def test_a_held_state_goes_out_when_the_recorder_has_gone() -> None:
    hold, _ = _hold()
    assert hold.offer(1.0) is None
    assert hold.offer(1.1, recorder_gone=False) is None
    assert hold.offer(1.2, recorder_gone=True) == Released(None)
    assert not hold.gate.engaged and hold.stalls == 0


def test_without_a_recorder_window_no_state_is_ever_held() -> None:
    protocol = StepProtocol(7, True, 10 * MS, 0.05, 3)
    hold = RecorderHold(RecorderGate(gated_topics(truth=True), 0), protocol)
    assert hold.on_status(_status(0), 0.0) is None
    for k in range(20):
        hold.gate.published(STATES)
        assert hold.offer(0.001 * k) == Released(None)
    assert hold.holds == 0 and not hold.held and not hold.writing(1.0, 1.0)


def test_a_malformed_status_is_ignored_with_the_reason() -> None:
    hold, _ = _hold()
    before = hold.progress
    reason = hold.on_status(_status(0)[:7], 0.5)
    assert isinstance(reason, str) and reason
    assert hold.progress == before and hold.gate.last_status_s == 0.0


def test_the_recorder_is_writing_while_its_count_of_the_controllers_topics_changes() -> None:
    hold, _ = _hold()
    assert not hold.writing(0.0, 1.0)  # nothing of the controller's recorded yet
    hold.on_status(_status(0, commands=3), 2.0)
    assert [hold.writing(now, 0.05) for now in (2.0, 2.04, 2.06)] == [True, True, False]
    assert hold.writing(2.25, 0.5) and not hold.writing(2.5, 0.5)  # (within: strictly less)
    hold.on_status(_status(2, commands=3), 2.1)  # only the simulator's own topics moved
    assert not hold.writing(2.1, 0.05)
    hold.on_status(_status(2, commands=4), 2.2)
    assert hold.writing(2.2, 0.05)
    hold.offer(2.2, recorder_gone=True)  # (a recorder that is not engaged writes nothing)
    assert not hold.writing(2.2, 0.05)


def test_a_count_that_stands_still_is_not_writing_and_one_that_falls_is() -> None:
    hold, _ = _hold()
    hold.on_status(_status(0, commands=1000), 1.0)
    hold.on_status(_status(0, commands=1000), 2.0)  # (equal counts, above the cached ints)
    assert not hold.writing(2.0, 0.5)
    # A new recorder (the old one gone) starts its count afresh: lower, and it is writing.
    hold.offer(2.0, recorder_gone=True)
    hold.on_status(_status(0, commands=3), 3.0)
    assert hold.writing(3.0, 0.5)


def test_own_topics_are_the_simulators_and_rcls() -> None:
    assert set(contract.published_by(contract.SIM_NODE)) < OWN_TOPICS
    assert {contract.DIAGNOSTICS, contract.PARAMETER_EVENTS, '/rosout'} < OWN_TOPICS
    assert COMMANDS not in OWN_TOPICS and not OWN_TOPICS & set(contract.INTROSPECTION)


def test_the_lockstep_check_waits_for_a_quiet_or_writing_recorder_else_re_sends() -> None:
    hold, protocol = _hold(window=8)
    assert not hold.quiet(0.0) and not hold.quiet(RECORDER_QUIET_S)
    assert hold.quiet(RECORDER_QUIET_S + 0.001)
    # 0.06 s after the state went out (past lockstep_timeout), the recorder heard 0.1 s ago.
    hold.on_status(_status(0), 0.06 - RECORDER_QUIET_S - 0.001)
    assert hold.lockstep_tick(0.06) is Action.WAIT  # quiet: descheduled, not given up
    assert protocol.counters['state_resends'] == 0
    hold.on_status(_status(0, commands=1), 0.05)  # writing the controller's topics
    assert hold.lockstep_tick(0.06) is Action.WAIT and protocol.counters['state_resends'] == 0
    hold.on_status(_status(0, commands=1), 0.1)
    # Neither, but the recorder is the window behind on the states: a re-send would be one
    # message more than the histories were sized for, so the wait is extended.
    assert hold.lockstep_tick(0.2) is Action.WAIT and protocol.counters['state_resends'] == 0
    hold.on_status(_status(1, commands=1), 0.21)  # one state written: the gate opens
    assert hold.lockstep_tick(0.24) is Action.WAIT  # (the wait counts from 0.2 again)
    assert hold.lockstep_tick(0.26) is Action.RESEND  # neither: the state is re-sent
    assert protocol.counters['state_resends'] == 1


def test_no_re_send_goes_out_while_the_gate_is_closed_until_the_recorder_is_given_up() -> None:
    hold, protocol = _hold(window=8, stall_timeout_s=5.0)
    for k in range(1, 50):  # statuses keep coming (not quiet), the count stays behind
        now = 0.1 * k
        hold.on_status(_status(0), now - 0.01)
        assert hold.lockstep_tick(now) is Action.WAIT, now
    assert protocol.counters['state_resends'] == 0 and hold.gate.stalls == 0
    hold.on_status(_status(0), 5.19)
    assert hold.lockstep_tick(5.2) is Action.RESEND  # closed over 5 s: given up
    assert hold.gate.stalls == 1 and protocol.counters['state_resends'] == 1


def test_the_gate_counts_the_true_states_only_when_they_are_published() -> None:
    per_step = contract.published_by(contract.SIM_NODE, per_step=True)
    assert gated_topics(truth=True) == per_step
    assert gated_topics(truth=False) == tuple(t for t in per_step
                                              if t != contract.TRUE_JOINT_STATES)
    assert contract.ROBOT_DESCRIPTION not in per_step and STATES in gated_topics(False)


def test_the_protocol_told_of_a_hold_drops_no_command() -> None:
    hold, protocol = _hold()
    hold.offer(0.01)
    assert protocol.on_command(np.ones(7), 0, 0.02) is Action.WAIT  # nothing awaits
    assert np.array_equal(protocol.tau, np.ones(7))  # kept for the next step


def test_the_recorder_hold_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_sim.recorder_hold; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
