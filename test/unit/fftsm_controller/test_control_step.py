"""The controller's answer to a joint state (ControlStep), driven with state bytes at fixed
times and a fixed clock (no ROS), the way ros2_controllers' tests call update(time, period).

Every command is checked against a second ControllerCore stepped by hand through the same
states; what the node would log is checked as the events ControlStep tells.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from fftsm_controller.control_step import COUNTERS, ControlStep, Reply, StepEvents
from fftsm_controller.core import ControllerCore
from fftsm_controller.lifecycle import ControllerLifecycle, StateAction
from fftsm_controller.nominal import NominalModel
from fftsm_controller.splice import spliced
from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import JointStateWriter, float64_array_from_bytes
from fftsm_msgs_py.codecs import TrajectoryArrays
from fftsm_msgs_py.divergence import DivergenceBounds
from fftsm_sim.description import load_urdf, urdf_path
from fftsm_tools.scenario import load_scenario

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINTS = contract.JOINT_NAMES
N = len(JOINTS)
MS = 1e-3  # s
_STATES = JointStateWriter(JOINTS, ('position', 'velocity'))


def command(_: float) -> StateAction:
    return StateAction.COMMAND


class Clock:
    """The execution-time clock, at fixed times (s)."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Bench:
    """A ControlStep of paper_case1 on the shipped arm, what it tells, and a twin core."""

    def __init__(self, max_dt: float = 0.01, build: bool = True) -> None:
        self.told: list[tuple[str, Any]] = []
        self.clock = Clock()

        def tell(kind: str) -> Callable[[Any], None]:
            return lambda what: self.told.append((kind, what))

        self.step = ControlStep(StepEvents(*(tell(kind) for kind in StepEvents._fields)),
                                self.clock)
        self.config = load_scenario('paper_case1').controller
        self.max_dt = max_dt
        if build:
            self.step.build(self.config, load_urdf(), JOINTS, max_dt, DivergenceBounds())

    def twin(self) -> ControllerCore:
        """A fresh core of the same configuration."""
        return ControllerCore(NominalModel.from_urdf_string(load_urdf(), JOINTS),
                              self.config.make_law(N), self.config.trajectory(N), self.max_dt)

    def state(self, t: float, q: np.ndarray, qdot: np.ndarray, now: float | None = None,
              action: Callable[[float], StateAction] = command, compute: float = 2e-4
              ) -> Reply | None:
        """The state measured at ``t`` arriving at monotonic ``now`` (default: ``t``), its
        answer ``compute`` s of the clock after it was received."""
        received = self.clock.now
        reply = self.step.on_state(_STATES.encode(round(t * 1e9), q, qdot), received,
                                   t if now is None else now, action)
        self.clock.now += compute
        return reply

    def kinds(self) -> list[str]:
        return [kind for kind, _ in self.told]


def _tau(reply: Reply | None) -> np.ndarray:
    assert reply is not None
    return float64_array_from_bytes(reply.command, N)


def _states(count: int, seed: int = 0) -> list[tuple[float, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(k * MS, 0.5 + 0.05 * rng.standard_normal(N), 0.05 * rng.standard_normal(N))
            for k in range(count)]


@pytest.fixture
def bench() -> Bench:
    return Bench()


def test_each_state_is_answered_with_the_command_a_core_stepped_by_hand_gives(
        bench: Bench) -> None:
    twin = bench.twin()
    for k, (t, q, qdot) in enumerate(_states(4)):
        reply = bench.state(t, q, qdot)
        ref, out = twin.update(t, q, qdot)
        np.testing.assert_array_equal(_tau(reply), out.tau)
        assert reply is not None and reply.answer.last == (None if k == 0 else t - MS)
        messages = dict(bench.step.sent(reply))
        assert sorted(messages) == sorted(contract.INTROSPECTION)
        reference = TYPESTORE.deserialize_cdr(messages[contract.REFERENCE],
                                              'sensor_msgs/msg/JointState')
        np.testing.assert_array_equal(reference.position, ref.q_d)
        timing = TYPESTORE.deserialize_cdr(messages[contract.TIMING],
                                           'std_msgs/msg/Float64MultiArray').data
        # compute (from the state's arrival), dt, t, overruns so far
        np.testing.assert_allclose(timing, [2e-4, 0.0 if k == 0 else MS, t, 0.0], atol=1e-12)
    assert bench.step.counters['commands'] == 4
    assert bench.told == [('info', 'first state, t = 0.0 s: the law starts from c_hat = '
                                   '(0.0, 0.0, 0.0) with dt = 0')]
    assert list(bench.step.counters) == list(COUNTERS)


def test_an_answer_slower_than_a_step_is_an_overrun_and_its_time_is_counted(
        bench: Bench) -> None:
    (t0, q0, v0), (t1, q1, v1) = _states(2)
    fast = bench.state(t0, q0, v0, compute=0.9e-3)
    assert fast is not None
    list(bench.step.sent(fast))
    slow = bench.state(t1, q1, v1, compute=1.1e-3)
    assert slow is not None
    list(bench.step.sent(slow))
    assert bench.step.counters['overruns'] == 1
    fields = bench.step.timing.fields()
    assert fields['execution_time.sample_count'] == '2'
    assert float(fields['execution_time.max_us']) == pytest.approx(1100.0)


def test_accepted_gains_take_effect_at_the_next_state(bench: Bench) -> None:
    (t0, q0, v0), (t1, q1, v1) = _states(2)
    twin = bench.twin()
    bench.state(t0, q0, v0)
    twin.update(t0, q0, v0)
    new = bench.step.next_gains.replace({'k_a': 2.0})
    bench.step.stage_gains(new)
    assert bench.step.next_gains == new and bench.step.core is not None
    assert bench.step.core.gains != new  # (not mid-step)
    twin.set_gains(new)
    np.testing.assert_array_equal(_tau(bench.state(t1, q1, v1)), twin.update(t1, q1, v1)[1].tau)
    assert bench.step.core.gains == new


def test_a_time_gone_back_to_0_or_back_after_a_silence_is_a_new_run(bench: Bench) -> None:
    bench.step.times.timeout = 0.5
    states = _states(3)
    for t, q, qdot in states:
        bench.state(t, q, qdot)
    t, q, qdot = states[0]
    np.testing.assert_array_equal(_tau(bench.state(0.0, q, qdot, now=0.003)),
                                  bench.twin().update(0.0, q, qdot)[1].tau)
    assert bench.told[-1] == ('info', 'state time went back from 0.002 s to 0.0 s (a new or '
                                      'reset simulator): resetting the adaptive state')
    bench.state(MS, *states[1][1:], now=0.004)
    # Earlier, but not 0 and without a silence: the core refuses it.
    assert bench.state(0.5 * MS, q, qdot, now=0.005) is None
    assert bench.told[-1] == ('rejected', 'joint state rejected (1 so far), no command: state '
                                          'time 0.0005 s is earlier than the previous one '
                                          '0.001 s')
    # After a silence (the watchdog tripped), the same state is a new run.
    assert bench.step.times.silent(1.0) is not None
    np.testing.assert_array_equal(_tau(bench.state(0.5 * MS, q, qdot, now=1.105)),
                                  bench.twin().update(0.5 * MS, q, qdot)[1].tau)
    assert bench.told[-2] == ('info', 'joint states resumed after 1.10 s without any')
    assert bench.step.counters['time_resets'] == 2
    # Seven states reached the law: six periods, less the one the silence would have made.
    assert bench.step.timing.fields()['periodicity.sample_count'] == str(7 - 1 - 1)
    assert bench.step.counters['rejected_states'] == 1


def test_a_trajectory_is_spliced_in_at_the_next_state_and_a_bad_one_is_refused(
        bench: Bench) -> None:
    states = _states(4)
    bench.state(*states[0])
    goal = np.full((1, N), 0.6)
    zeros = np.zeros_like(goal)
    points = TrajectoryArrays(np.array([0.5]), goal, zeros, zeros)
    bench.step.splice.offer(points)
    t, q, qdot = states[1]
    reply = bench.state(t, q, qdot)
    reference = load_scenario('paper_case1').controller.trajectory(N)
    expected = spliced(reference.sample(t), t, points).sample(t)
    assert reply is not None
    np.testing.assert_array_equal(reply.answer.ref.q_d, expected.q_d)
    assert bench.told[-1] == ('info', 'following a joint trajectory of 1 point(s) from '
                                      't = 0.001 s')
    assert bench.step.core is not None
    before = bench.step.core.reference(states[2][0])
    bench.step.splice.offer(TrajectoryArrays(np.array([0.0]), goal, zeros, zeros))
    reply = bench.state(*states[2])
    assert reply is not None
    np.testing.assert_array_equal(reply.answer.ref.q_d, before.q_d)  # (unchanged)
    assert bench.told[-1][0] == 'trajectory_rejected' and bench.told[-1][1].startswith(
        'joint trajectory rejected, the reference is unchanged: times must be >= 2 strictly '
        'increasing values')
    assert bench.step.counters['rejected_trajectories'] == 1


def test_a_divergence_stops_the_commands_until_a_new_run(bench: Bench) -> None:
    states = _states(5)
    bench.state(*states[0])
    t, q, qdot = states[1]
    far = bench.twin().reference(t).q_d + 4.0  # beyond the pi rad bound on every joint
    assert bench.state(t, far, qdot) is None
    kind, divergence = bench.told[-1]
    assert kind == 'diverged' and divergence.kind == 'position error'
    assert divergence.joint == JOINTS[0] and divergence.value == pytest.approx(4.0)
    assert bench.step.divergence is divergence
    lifecycle = ControllerLifecycle(autostart=False)
    values, warn, error = bench.step.status(lifecycle, '', 0.0)
    assert (warn, error) == (divergence.line(), True)
    assert values == {**bench.step.counters, **divergence.fields()}
    assert values['diverged_kind'] == 'position error'
    told = len(bench.told)
    assert [bench.state(*s) for s in states[2:4]] == [None, None] and len(bench.told) == told
    # A new run (time back to 0) forgets it, as ~/reset does.
    assert bench.state(0.0, *states[0][1:], now=0.01) is not None
    assert bench.step.divergence is None
    bench.step.divergence = divergence
    assert bench.step.reset() == (True, 'adaptive state and time reset')
    np.testing.assert_array_equal(_tau(bench.state(*states[4])),
                                  bench.twin().update(*states[4])[1].tau)


def test_a_long_interval_is_integrated_over_max_dt_and_told() -> None:
    bench = Bench(max_dt=0.01)
    twin = bench.twin()
    for t in (0.0, 0.05):
        q, qdot = _states(1)[0][1:]
        np.testing.assert_array_equal(_tau(bench.state(t, q, qdot)),
                                      twin.update(t, q, qdot)[1].tau)
    assert twin.long_steps == 1 and bench.step.counters['long_steps'] == 1
    assert bench.told[-1] == ('long_step', '0.050 s between the states at t = 0.000 s and '
                                           '0.050 s: the law integrated over max_dt = 0.01 s')


def test_states_before_the_model_or_while_inactive_get_no_command_and_activation_restarts(
        ) -> None:
    bench = Bench(build=False)
    states = _states(4)
    assert bench.state(*states[0]) is None
    assert bench.told == [('not_ready', 'joint state before the nominal model: no command')]
    bench.step.build(bench.config, load_urdf(), JOINTS, 0.01, DivergenceBounds())
    lifecycle = ControllerLifecycle(autostart=False)
    for name in ('configure', 'activate'):
        lifecycle.begin(name)
        lifecycle.finish(name)
    bench.state(*states[0], action=lifecycle.on_state)
    lifecycle.begin('deactivate')
    lifecycle.finish('deactivate')
    assert bench.state(*states[1], action=lifecycle.on_state) is None
    assert bench.step.counters['inactive_states'] == 1
    lifecycle.begin('activate')
    lifecycle.finish('activate')
    # Bumpless: the law restarts at the first state after the activation (dt = 0, c_hat0).
    t, q, qdot = states[2]
    np.testing.assert_array_equal(_tau(bench.state(t, q, qdot, action=lifecycle.on_state)),
                                  bench.twin().update(t, q, qdot)[1].tau)
    assert bench.step.timing.fields()['periodicity.sample_count'] == '0'  # (the pause is none)
    assert bench.step.counters['not_ready'] == 1 and bench.step.counters['rejected_states'] == 0


def test_bytes_that_are_not_a_state_of_the_controlled_joints_are_refused(bench: Bench) -> None:
    other = JointStateWriter(JOINTS[:-1], ('position', 'velocity'))
    data = other.encode(0, np.zeros(N - 1), np.zeros(N - 1))
    assert bench.step.on_state(data, 0.0, 0.0, command) is None
    assert bench.told[-1][0] == 'rejected' and bench.told[-1][1].startswith(
        'joint state rejected (1 so far), no command: ')
    assert JOINTS[-1] in bench.told[-1][1]


def test_every_nth_command_carries_the_whole_introspection_and_none_when_off(
        bench: Bench) -> None:
    bench.step.apply({'introspection_every': 3})
    topics = []
    for state in _states(6):
        reply = bench.state(*state)
        assert reply is not None
        topics.append(len(list(bench.step.sent(reply))))
    every = len(contract.INTROSPECTION)
    assert topics == [every, 1, 1, every, 1, 1]  # (the reference goes with every command)
    bench.step.apply({'publish_introspection': False, 'state_timeout': 2})
    reply = bench.state(6 * MS, *_states(1)[0][1:])
    assert reply is not None and list(bench.step.sent(reply)) == []
    assert bench.step.counters['commands'] == 7 and bench.step.times.timeout == 2.0


def test_the_status_says_why_no_command_is_sent() -> None:
    bench = Bench(build=False)
    waiting = ControllerLifecycle(autostart=True)
    assert bench.step.status(waiting, '', 0.0)[1:] == ('waiting for the nominal model', False)
    assert bench.step.status(waiting, 'robot description rejected: x', 0.0)[1] == \
        'robot description rejected: x'
    manual = ControllerLifecycle(autostart=False)
    assert bench.step.status(manual, '', 0.0)[1] == \
        'unconfigured: no command until configured and activated'
    bench.step.build(bench.config, load_urdf(), JOINTS, 0.01, DivergenceBounds())
    manual.begin('configure')
    manual.finish('configure')
    assert bench.step.status(manual, '', 0.0)[1] == 'inactive: no command until activated'
    manual.begin('activate')
    manual.finish('activate')
    bench.step.times.timeout = 0.5
    bench.state(*_states(1)[0], now=10.0)
    values, warn, error = bench.step.status(manual, '', 10.2)
    assert (warn, error) == ('', False)
    assert {**bench.step.counters, **bench.step.timing.fields()} == values
    bench.step.times.silent(11.0)
    assert bench.step.status(manual, '', 11.25)[1] == 'no joint state for 1.2 s'


def test_configure_builds_from_the_file_or_else_the_latest_description(
        tmp_path: Path) -> None:
    from fftsm_controller.errors import FftsmControllerError

    bench = Bench(build=False)
    config, bounds = bench.config, DivergenceBounds()
    joints, source = bench.step.configure(config, str(urdf_path()), None, None, 0.01, bounds)
    assert joints == JOINTS and source == f'file {urdf_path()}'
    bench.step.release()
    assert bench.step.core is None and bench.step.codecs is None
    assert bench.step.configure(config, '', load_urdf(), JOINTS, 0.01, bounds) == (
        JOINTS, contract.ROBOT_DESCRIPTION)
    with pytest.raises(FftsmControllerError, match=r'^no robot description on '
                                                   r'/robot_description yet'):
        bench.step.configure(config, '', None, None, 0.01, bounds)
    missing = tmp_path / 'none.urdf'
    with pytest.raises(FftsmControllerError, match=rf"^urdf_path '{missing}': "):
        bench.step.configure(config, str(missing), load_urdf(), None, 0.01, bounds)
    with pytest.raises(FftsmControllerError, match=rf'^{contract.DESCRIPTION_REJECTED}: .*'
                                                   r"\['thumb'\]"):
        bench.step.configure(config, '', load_urdf(), (*JOINTS[:-1], 'thumb'), 0.01, bounds)
    assert bench.step.counters['rejected_descriptions'] == 1  # (the file's is not one)


def test_a_reset_without_a_model_says_so() -> None:
    assert Bench(build=False).step.reset() == (False, 'no nominal model yet')


def test_the_control_step_module_loads_without_rclpy_or_pinocchio() -> None:
    code = ('import sys; import fftsm_controller.control_step; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
