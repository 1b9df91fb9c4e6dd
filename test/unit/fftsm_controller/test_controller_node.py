"""The controller node in-process, driven through its real topics and parameter interface."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter

from fftsm_msgs_py import contract

pytestmark = pytest.mark.ros


class Harness:
    """A controller node plus a driver node on a private context, spun by one executor."""

    def __init__(self, context: Any, *overrides: Parameter) -> None:
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import JointTrajectory

        from fftsm_controller.controller_node import ControllerNode
        from fftsm_msgs_py.qos import INTROSPECTION_QOS, STREAM_QOS
        from fftsm_sim.description import urdf_path

        self.node = ControllerNode(context=context, parameter_overrides=[
            Parameter('urdf_path', value=str(urdf_path())), *overrides])
        self.driver = Node('driver', context=context)
        self.states = self.driver.create_publisher(JointState, contract.JOINT_STATES, STREAM_QOS)
        self.trajectory = self.driver.create_publisher(
            JointTrajectory, '/controller_node/joint_trajectory', STREAM_QOS)
        self.commands: list[np.ndarray] = []
        self.references: list[Any] = []
        self.driver.create_subscription(Float64MultiArray, contract.COMMANDS,
                                        lambda m: self.commands.append(np.array(m.data)),
                                        STREAM_QOS)
        self.driver.create_subscription(JointState, '/controller_node/reference',
                                        self.references.append, INTROSPECTION_QOS)
        self.sliding: list[Any] = []
        self.driver.create_subscription(JointState, '/controller_node/s',
                                        self.sliding.append, INTROSPECTION_QOS)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.driver)
        self.spin_until(lambda: self.states.get_subscription_count() >= 1
                        and self.driver.count_publishers(contract.COMMANDS) >= 1, 10.0)
        self.spin(0.3)

    def spin(self, seconds: float) -> None:
        from rclpy.task import Future

        self.executor.spin_until_future_complete(Future(), timeout_sec=seconds)

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, 'timed out'
            self.spin(0.02)

    def state(self, t: float, q: np.ndarray, qdot: np.ndarray | None = None) -> np.ndarray:
        """Publish one state and return the command that answers it."""
        from fftsm_msgs_py.codecs import arrays_to_joint_state, time_to_ns

        n = len(self.commands)
        self.states.publish(arrays_to_joint_state(time_to_ns(t), contract.JOINT_NAMES, q,
                                                  np.zeros(7) if qdot is None else qdot))
        self.spin_until(lambda: len(self.commands) > n, 10.0)
        return self.commands[-1]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.driver.destroy_node()


@pytest.fixture
def harness() -> Iterator[Harness]:
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    h = Harness(context)
    try:
        yield h
    finally:
        h.close()
        rclpy.try_shutdown(context=context)


Q = np.array([0.0, 1.0472, 0.0, 0.7854, 0.7854, 0.0, 0.5236])


def expected_command(t: float, q: np.ndarray, **gains: float) -> np.ndarray:
    """The first command of a fresh controller (dt = 0) with the default reference."""
    from fftsm_controller.core import ControllerCore
    from fftsm_controller.law.control import NfsmsController
    from fftsm_controller.law.gains import Gains
    from fftsm_controller.nominal import NominalModel
    from fftsm_controller.params import TRAJECTORY_PARAMS, trajectory_spec
    from fftsm_controller.trajectory import parse_trajectory
    from fftsm_sim.description import load_urdf

    spec = trajectory_spec({p.name: p.default for p in TRAJECTORY_PARAMS})
    core = ControllerCore(NominalModel.from_urdf_string(load_urdf()),
                          NfsmsController(Gains.paper().replace(gains)),
                          parse_trajectory(spec, 7))
    return core.update(t, q, np.zeros(7))[1].tau


def test_an_atomic_set_with_one_bad_value_is_rejected_whole(harness: Harness) -> None:
    result = harness.node.set_parameters_atomically(
        [Parameter('k_a', value=2.0), Parameter('beta2', value=0.6)])
    assert not result.successful
    assert 'beta2=0.6 violates 0.75 < beta2 < 1' in result.reason
    assert harness.node.get_parameter('k_a').value == 0.8
    command = harness.state(1.0, Q)  # by behaviour: the paper gains are the ones in use
    np.testing.assert_allclose(command, expected_command(1.0, Q), rtol=1e-12)
    assert not np.allclose(command, expected_command(1.0, Q, k_a=2.0))


def test_an_integer_is_accepted_for_a_real_gain_and_used_from_the_next_step(
        harness: Harness) -> None:
    (result,) = harness.node.set_parameters([Parameter('k_a', value=2)])
    assert result.successful, result.reason
    command = harness.state(1.0, Q)
    np.testing.assert_allclose(command, expected_command(1.0, Q, k_a=2.0), rtol=1e-12)
    again = harness.state(1.0, Q)  # the same stamp: dt = 0, the same command
    np.testing.assert_array_equal(command, again)


def test_structural_parameters_are_read_only(harness: Harness) -> None:
    (result,) = harness.node.set_parameters([Parameter('joints', value=['a'] * 7)])
    assert not result.successful
    assert list(harness.node.get_parameter('joints').value) == []  # (the default: from the robot)
    assert harness.node.joints == contract.JOINT_NAMES


def test_a_joint_trajectory_is_followed_from_the_current_reference(harness: Harness) -> None:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    harness.state(1.0, Q)
    goal = Q + 0.05
    names = list(reversed(contract.JOINT_NAMES))  # any joint order, as in ros2_control
    msg = JointTrajectory(joint_names=names, points=[JointTrajectoryPoint(
        positions=list(goal[::-1]), time_from_start=Duration(sec=1, nanosec=0))])
    harness.trajectory.publish(msg)
    harness.spin(0.3)
    # Taken up at the first state after it arrived (t = 1.001 s), so it ends at 2.001 s.
    for t in (1.001, 1.5, 2.001, 3.0):
        harness.state(t, Q)
    harness.spin_until(lambda: len(harness.references) >= 5, 5.0)
    by_time = {r.header.stamp.sec + r.header.stamp.nanosec * 1e-9: r
               for r in harness.references}
    start, middle = by_time[1.001], by_time[1.5]
    np.testing.assert_allclose(by_time[2.001].position, goal, rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_time[2.001].velocity, 0.0, atol=1e-12)
    np.testing.assert_allclose(by_time[3.0].position, goal, rtol=0, atol=1e-12)
    assert np.all(np.abs(np.array(middle.position) - goal) < np.abs(np.array(start.position)
                                                                    - goal))


def test_introspection_every_publishes_for_every_nth_command(harness: Harness) -> None:
    (result,) = harness.node.set_parameters([Parameter('introspection_every', value=3)])
    assert result.successful, result.reason
    (bad,) = harness.node.set_parameters([Parameter('introspection_every', value=0)])
    assert not bad.successful and 'introspection_every=0' in bad.reason
    before, before_s = len(harness.references), len(harness.sliding)
    for k in range(6):
        harness.state(1.0 + k * 1e-3, Q)
    harness.spin(0.3)
    assert len(harness.sliding) - before_s == 2  # commands 1 and 4 of the six
    assert [m.header.stamp.nanosec for m in harness.sliding[before_s:]] == [0, 3_000_000]
    # The reference goes with every command: reports know e1 and e2 at every state.
    assert len(harness.references) - before == 6


def test_the_state_timeout_is_a_dynamic_parameter_the_watchdog_uses(harness: Harness) -> None:
    (bad,) = harness.node.set_parameters([Parameter('state_timeout', value=0.0)])
    assert not bad.successful and 'state_timeout=0.0' in bad.reason
    (ok,) = harness.node.set_parameters([Parameter('state_timeout', value=2)])  # int: s
    assert ok.successful, ok.reason
    harness.state(1.0, Q)
    harness.spin(0.8)  # beyond the default 0.5 s, within the 2 s set
    assert harness.node.counters['state_timeouts'] == 0
    (short,) = harness.node.set_parameters([Parameter('state_timeout', value=0.2)])
    assert short.successful, short.reason
    harness.spin_until(lambda: harness.node.counters['state_timeouts'] == 1, 5.0)


def test_the_state_watchdog_trips_within_one_check_period_of_the_timeout(
        harness: Harness) -> None:
    """The default 0.5 s: a trip is seen after 0.5 s of silence and before 0.5 s plus one
    watchdog period (0.1 s), with a little slack for this test's own polling."""
    from fftsm_controller.controller_node import _WATCHDOG_PERIOD_S

    timeout = float(harness.node.get_parameter('state_timeout').value)
    assert timeout == 0.5
    harness.state(1.0, Q)
    sent = harness.node._state_watchdog.last_feed
    assert sent is not None
    while harness.node.counters['state_timeouts'] == 0:
        assert time.monotonic() - sent < 5.0, 'the watchdog never tripped'
        harness.spin(0.005)
    silent = time.monotonic() - sent
    assert timeout <= silent <= timeout + _WATCHDOG_PERIOD_S + 0.05, silent


def test_diagnostics_carry_the_state_period_and_the_update_time_of_every_answered_state(
        harness: Harness) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    from fftsm_msgs_py.diagnostics import counters_from_message

    seen: list[dict[str, str]] = []
    harness.driver.create_subscription(
        DiagnosticArray, contract.DIAGNOSTICS,
        lambda m: seen.extend(filter(None, [counters_from_message(m, '/controller_node')])), 10)
    for k in range(5):
        harness.state(1.0 + k * 1e-3, Q)
    harness.spin_until(lambda: bool(seen) and seen[-1]['commands'] == '5', 5.0)
    values = seen[-1]
    assert (values['periodicity.sample_count'], values['execution_time.sample_count']) == \
        ('4', '5')
    assert float(values['execution_time.min_us']) <= float(values['execution_time.max_us'])
    assert sum(int(b.split(':')[1]) for b in values['periodicity.histogram_us'].split()) == 4
