"""The controller's lifecycle decisions, driven at fixed state times (no ROS).

As test_stepping drives the simulator's StepProtocol: every call gets the time the node would
have read, and the test checks what the lifecycle decides.
"""

from __future__ import annotations

import subprocess
import sys
from functools import partial

import pytest

from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.lifecycle import (
    TRANSITIONS,
    ControllerLifecycle,
    Outcome,
    Phase,
    StateAction,
)

MS = 1e-3  # s


def _through(lifecycle: ControllerLifecycle, *transitions: str) -> list[bool]:
    """Take ``transitions`` in order; for each, whether a zero-torque command was due."""
    due = []
    for name in transitions:
        due.append(lifecycle.begin(name))
        lifecycle.finish(name)
    return due


def test_states_are_answered_only_while_active_and_each_activation_restarts_the_law() -> None:
    lc = ControllerLifecycle(autostart=False)
    assert lc.on_state(0.0) is StateAction.NOT_READY
    _through(lc, 'configure')
    assert [lc.on_state(k * MS) for k in (1, 2)] == [StateAction.INACTIVE] * 2
    _through(lc, 'activate')
    assert lc.restart_time is None  # (no state measured since the activation yet)
    actions = [lc.on_state(k * MS) for k in (3, 4, 5)]
    assert actions == [StateAction.RESTART, StateAction.COMMAND, StateAction.COMMAND]
    assert lc.restart_time == 3 * MS
    _through(lc, 'deactivate')
    assert [lc.on_state(k * MS) for k in (6, 7)] == [StateAction.INACTIVE] * 2
    _through(lc, 'activate')
    assert [lc.on_state(k * MS) for k in (8, 9)] == [StateAction.RESTART, StateAction.COMMAND]
    assert lc.restart_time == 8 * MS and lc.activations == 2


def test_a_repeat_of_the_state_seen_while_inactive_waits_for_a_new_one_to_restart() -> None:
    lc = ControllerLifecycle(autostart=False)
    _through(lc, 'configure')
    assert lc.on_state(5 * MS) is StateAction.INACTIVE
    _through(lc, 'activate')
    # A lockstep simulator re-sends the state it waits for (same time): measured before the
    # activation, it gets no command; the next state restarts the law.
    assert [lc.on_state(t) for t in (5 * MS, 5 * MS, 6 * MS, 7 * MS)] == [
        StateAction.STALE, StateAction.STALE, StateAction.RESTART, StateAction.COMMAND]
    assert lc.restart_time == 6 * MS
    _through(lc, 'deactivate')
    assert lc.on_state(9 * MS) is StateAction.INACTIVE
    _through(lc, 'activate')
    assert lc.on_state(0.0) is StateAction.RESTART  # (a new run: its time went back)


def test_a_zero_torque_command_is_due_exactly_when_a_transition_leaves_the_active_state(
        ) -> None:
    lc = ControllerLifecycle(autostart=False)
    assert _through(lc, 'configure', 'activate', 'deactivate', 'cleanup') == \
        [False, False, True, False]
    assert lc.phase is Phase.UNCONFIGURED
    assert _through(lc, 'configure', 'activate', 'shutdown') == [False, False, True]
    assert lc.phase is Phase.FINALIZED
    lc = ControllerLifecycle(autostart=False)
    assert _through(lc, 'configure', 'shutdown') == [False, False]  # it never commanded


@pytest.mark.parametrize(('transitions', 'refused', 'match'), [
    ((), 'activate', r"no transition 'activate' from 'unconfigured'"),
    (('configure',), 'configure', r"no transition 'configure' from 'inactive'"),
    (('configure', 'activate'), 'cleanup', r"no transition 'cleanup' from 'active'"),
    (('shutdown',), 'shutdown', r"no transition 'shutdown' from 'finalized'"),
    ((), 'reset', r"unknown transition 'reset'; expected one of \['activate'"),
])
def test_a_transition_the_state_has_not_is_refused_by_name_and_changes_nothing(
        transitions: tuple[str, ...], refused: str, match: str) -> None:
    lc = ControllerLifecycle(autostart=False)
    _through(lc, *transitions)
    phase = lc.phase
    with pytest.raises(FftsmControllerError, match=match):
        lc.begin(refused)
    with pytest.raises(FftsmControllerError, match=match):
        lc.finish(refused)
    assert lc.phase is phase


def test_the_table_reaches_every_state_as_the_standard_state_machine_does() -> None:
    # The standard graph (lifecycle_msgs/Transition): from unconfigured, configure and
    # shutdown; inactive: activate, cleanup, shutdown; active: deactivate, shutdown.
    leaving = {phase: sorted(name for name, (sources, _) in TRANSITIONS.items()
                             if phase in sources) for phase in Phase}
    assert leaving == {Phase.UNCONFIGURED: ['configure', 'shutdown'],
                       Phase.INACTIVE: ['activate', 'cleanup', 'shutdown'],
                       Phase.ACTIVE: ['deactivate', 'shutdown'], Phase.FINALIZED: []}


def test_autostart_waits_for_a_model_source_and_stays_pending_until_a_configure_succeeds(
        ) -> None:
    lc = ControllerLifecycle(autostart=True)
    assert not lc.autostart(model_source=False)  # (no description yet)
    assert lc.autostart(model_source=True)
    lc.begin('configure')  # ... and refused: no finish; the next description tries again
    assert lc.autostart(model_source=True)
    _through(lc, 'configure')
    assert not lc.autostart_pending and not lc.autostart(model_source=True)
    _through(lc, 'cleanup')
    assert not lc.autostart(model_source=True)  # once configured, transitions are the user's
    assert not ControllerLifecycle(autostart=False).autostart(model_source=True)


@pytest.mark.parametrize(('transitions', 'reporting', 'commanding'), [
    ((), 'configure', False),
    (('configure',), 'cleanup', False),
    (('configure', 'activate'), 'deactivate', True),
])
def test_an_error_leaves_each_state_through_the_transition_that_reports_it(
        transitions: tuple[str, ...], reporting: str, commanding: bool) -> None:
    lc = ControllerLifecycle(autostart=False)
    _through(lc, *transitions)
    assert lc.fail('an error in _on_joint_state (RuntimeError: boom)') == reporting
    assert lc.error == 'an error in _on_joint_state (RuntimeError: boom)'
    assert lc.fail('a second one') is None  # (one error processing at a time)
    assert lc.error_processed() is commanding  # a zero command if it was commanding
    assert lc.phase is Phase.UNCONFIGURED and lc.error == ''
    assert lc.on_state(1.0) is StateAction.NOT_READY
    _through(lc, 'configure', 'activate')  # and it can start again
    assert lc.on_state(2.0) is StateAction.RESTART


def test_a_finalized_lifecycle_has_no_error_transition() -> None:
    lc = ControllerLifecycle(autostart=False)
    _through(lc, 'shutdown')
    assert lc.fail('late') is None and lc.error == ''


def test_a_transition_run_whole_sends_the_zero_command_before_the_work_exactly_when_due(
        ) -> None:
    lc, twin = ControllerLifecycle(autostart=False), ControllerLifecycle(autostart=False)
    for name in ('configure', 'activate', 'deactivate', 'activate', 'shutdown'):
        calls: list[str] = []
        outcome = lc.run(name, partial(calls.append, 'work'), partial(calls.append, 'zero'))
        due = twin.begin(name)  # (the same steps by hand)
        twin.finish(name)
        assert outcome == (Outcome.SUCCESS, '')
        assert calls == (['zero', 'work'] if due else ['work']) and lc.phase is twin.phase
    assert lc.phase is Phase.FINALIZED and lc.activations == 2


def test_a_refused_transition_leaves_the_state_as_it_was_with_the_reason() -> None:
    from fftsm_controller.errors import FftsmControllerError

    lc = ControllerLifecycle(autostart=True)
    calls: list[str] = []

    def refuse() -> None:
        calls.append('work')
        raise FftsmControllerError('no robot description yet')

    assert lc.run('configure', refuse, lambda: calls.append('zero')) == (
        Outcome.REFUSED, 'no robot description yet')
    assert lc.phase is Phase.UNCONFIGURED and lc.error == '' and lc.autostart_pending
    # A transition the state has not: refused by the checks, before any work.
    assert lc.run('activate', lambda: calls.append('work'), lambda: None) == (
        Outcome.REFUSED, "no transition 'activate' from 'unconfigured'")
    assert calls == ['work']


def test_a_defect_in_a_transition_goes_to_error_processing_once() -> None:
    lc = ControllerLifecycle(autostart=False)
    lc.run('configure', lambda: None, lambda: None)

    def broken() -> None:
        raise RuntimeError('a defect')

    assert lc.run('activate', broken, lambda: None) == (
        Outcome.ERROR, 'activate failed (RuntimeError: a defect)')
    assert lc.error == 'activate failed (RuntimeError: a defect)' and lc.phase is Phase.INACTIVE
    calls: list[str] = []
    # While it is processed, any transition reports it and does nothing.
    assert lc.run('cleanup', lambda: calls.append('work'), lambda: None) == (Outcome.ERROR, '')
    assert calls == [] and not lc.error_processed() and lc.phase is Phase.UNCONFIGURED


def test_the_lifecycle_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_controller.lifecycle; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
