"""Bad input, each refused with a reason and nothing changed (docs/faults.md).

- Random parameter changes against a controller node (hypothesis): the gains in use are always
  a valid set, equal to the node's parameter values after the next step; a refused change
  changes no parameter; the node never fails.
- The law core fed random finite states (hypothesis): a finite torque or a LawError that says
  why, never NaN/inf silently, never another exception.
- Malformed messages on the subscribed topics of both nodes: counted in /diagnostics, logged
  with the reason (read back from /rosout), nothing applied, the node keeps running.

The nodes run in this process on a private rclpy Context (loopback DDS, the test domain) and
are spun here with finite timeouts, so each check is deterministic and fast.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fftsm_controller.law.control import NfsmsController
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import GAIN_NAMES, GAIN_SPECS, Gains, GainsError, make_gains
from fftsm_msgs_py.contract import (
    COMMANDS,
    CONTROLLER_NODE,
    JOINT_NAMES,
    JOINT_STATES,
    REFERENCE,
    ROBOT_DESCRIPTION,
    SIM_NODE,
    expand_private,
)

N = len(JOINT_NAMES)

# --- the law core on random states ------------------------------------------------------------

_WIDE = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False)
_SMALL = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False)
_VECTOR = arrays(np.float64, N, elements=st.one_of(_SMALL, _WIDE))


@st.composite
def _spd(draw: Any) -> np.ndarray:
    """A symmetric positive definite H0 (kg*m^2): A A^T + eps I."""
    a = draw(arrays(np.float64, (N, N), elements=st.floats(-100.0, 100.0)))
    eps = draw(st.floats(min_value=1e-6, max_value=1e6))
    return a @ a.T + eps * np.eye(N)


@st.composite
def _envelope_gains(draw: Any) -> Gains:
    """Every gain drawn inside its admissible range, unbounded ones up to 5, eps_n >= 1e-3."""
    values: dict[str, Any] = {}
    for spec in GAIN_SPECS:
        lo = 1e-3 if spec.name == 'eps_n' else spec.lower if spec.lower is not None else -5.0
        hi = spec.upper if spec.upper is not None else 5.0
        element = st.floats(lo, hi, exclude_min=not spec.lower_closed and lo == spec.lower,
                            exclude_max=not spec.upper_closed and hi == spec.upper)
        if spec.per_joint:  # one entry for every joint, or one a joint
            values[spec.name] = tuple(draw(element) for _ in range(draw(st.sampled_from((1, N)))))
        else:
            values[spec.name] = draw(element) if spec.length is None else tuple(
                draw(element) for _ in range(spec.length))
    try:
        return make_gains(values)
    except GainsError:
        assume(False)
        raise


def _law_answers(law: NfsmsController, states: list[tuple[Any, ...]]) -> None:
    """Each step: a finite torque and adaptive state, or a LawError saying why (nothing
    changed); any other exception fails the test."""
    for q, qdot, q_d, qdot_d, qddot_d, C0qdot, H0, dt in states:
        c_hat = law.c_hat
        try:
            out = law.step(q, qdot, q_d, qdot_d, qddot_d, H0, C0qdot, dt)
        except LawError as err:
            # Finite inputs of the right shapes leave the law two reasons, each checked:
            message = str(err)
            if message.startswith('the law produced a non-finite torque'):
                assert f'e1={q - q_d!r}' in message, message  # the errors it came from
            else:  # an overflow or a division on the way, named with its error
                assert re.match(r'the law cannot be evaluated with these gains '
                                r'\((OverflowError|ZeroDivisionError|FloatingPointError)'
                                r': .*\); got e1=', message), message
            np.testing.assert_array_equal(law.c_hat, c_hat)  # the state is untouched
            continue
        assert np.isfinite(out.tau).all(), out.tau
        assert np.isfinite(law.c_hat).all(), law.c_hat


def _states(vector: Any) -> Any:
    return st.lists(st.tuples(*[vector] * 6, _spd(), st.floats(0.0, 10.0)), min_size=1,
                    max_size=3)


@pytest.mark.filterwarnings('ignore::RuntimeWarning')  # numpy overflow on the way to LawError
@settings(max_examples=300, deadline=None)
@given(states=_states(_VECTOR))
def test_the_law_gives_a_finite_torque_or_says_why_for_any_finite_state(
        states: list[tuple[Any, ...]]) -> None:
    _law_answers(NfsmsController(Gains.paper(), N), states)


@pytest.mark.filterwarnings('ignore::RuntimeWarning')
@settings(max_examples=200, deadline=None)
@given(gains=_envelope_gains(), states=_states(arrays(np.float64, N,
                                                      elements=st.floats(-1e3, 1e3))))
def test_the_law_gives_a_finite_torque_or_says_why_for_any_gains_in_the_envelope(
        gains: Gains, states: list[tuple[Any, ...]]) -> None:
    _law_answers(NfsmsController(gains, N), states)


# Admissible gains (GAIN_SPECS) outside that envelope still break the law core. Pinned here
# for its owners (fftsm_controller/law); strict, so a fix shows up as XPASS.
@pytest.mark.parametrize(('change', 'q', 'qdot'), [
    ({'eps_n': 1e-200}, 0.0, 1.0),  # 2 eps_n^2 == 0: ZeroDivisionError in u_ad, eq. (23)
    ({'ss_r': 40.0}, 0.0, 1e10),  # ||s||^ss_r: OverflowError in n_factor, eq. (22)
    ({'s_r': 40.0}, 1e10, 0.0),  # ||e1||^(2 s_r): OverflowError in N_dot, eq. (21)
])
def test_admissible_extreme_gains_give_a_law_error_not_another_exception(
        change: dict[str, float], q: float, qdot: float) -> None:
    """Not a finite but absurd torque either (once -8.4e114 N*m came back): a LawError that
    says why, and the adaptive state untouched."""
    law = NfsmsController(Gains.paper().replace(change), N)
    z = np.zeros(N)
    before = law.c_hat
    with np.errstate(all='ignore'), pytest.raises(LawError,
                                                  match='cannot be evaluated with these gains'):
        law.step(np.full(N, q), np.full(N, qdot), z, z, z, np.eye(N), z, 1e-3)
    np.testing.assert_array_equal(law.c_hat, before)


# --- nodes in this process --------------------------------------------------------------------


@contextmanager
def _context() -> Iterator[Any]:
    from ros_helpers import ros_context

    with ros_context() as context:
        yield context


class Bench:
    """The node under test, a probe node (publishers of our choosing, /rosout and /diagnostics
    readers), one executor spun here."""

    def __init__(self, context: Any, node: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.msg import Log
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        self.node = node
        self.probe = Node('bad_input_probe', context=context)
        self.logs: list[tuple[str, int, str]] = []
        self.status: dict[str, dict[str, str]] = {}
        self.probe.create_subscription(
            Log, '/rosout', lambda m: self.logs.append((m.name, m.level, m.msg)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.probe.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                       10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self.executor.add_node(self.probe)

    def _on_diagnostics(self, msg: Any) -> None:
        for s in msg.status:
            self.status[s.name] = {kv.key: kv.value for kv in s.values}

    def spin_until(self, predicate: Callable[[], bool], what: str, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def warned(self, node: str, pattern: str) -> bool:
        """Whether ``node`` logged a warning or error matching ``pattern`` on /rosout."""
        return any(name == node and level >= 30 and re.search(pattern, msg)
                   for name, level, msg in list(self.logs))

    def diagnostic(self, node: str, key: str) -> int:
        return int(self.status.get(f'/{node}', {}).get(key, -1))

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.probe.destroy_node()


def _controller(context: Any, **overrides: Any) -> Any:
    from rclpy.parameter import Parameter

    from fftsm_controller.controller_node import ControllerNode

    return ControllerNode(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


def _joint_state(stamp_ns: int, q: Any = None) -> Any:
    from fftsm_msgs_py.codecs import arrays_to_joint_state

    return arrays_to_joint_state(stamp_ns, JOINT_NAMES, np.full(N, 0.3) if q is None else q,
                                 np.zeros(N))


# --- parameter changes ------------------------------------------------------------------------


class _ParameterBench:
    """A controller node with its nominal model, and a way to make it take one control step."""

    def __init__(self, context: Any) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from fftsm_sim.description import urdf_path

        self.bench = Bench(context, _controller(context, urdf_path=str(urdf_path()),
                                                publish_introspection=False))
        self.states = self.bench.probe.create_publisher(JointState, JOINT_STATES, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.stamp_ns = 0
        self.bench.spin_until(lambda: self.states.get_subscription_count() >= 1,
                              'the controller to subscribe')

    def paper_gains(self) -> None:
        """Back to the paper's gains, in a new run from t = 0: the random examples before may
        have left any valid set, and a run they made diverge (extreme admissible gains) would
        leave the node commanding nothing until a new run (its state at t = 0, as from a new
        simulator)."""
        from rclpy.parameter import Parameter

        paper = [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
                 for k, v in Gains.paper().as_dict().items()]
        node = self.bench.node
        assert node.set_parameters_atomically(paper).successful
        commands = node.counters['commands']
        self.stamp_ns = -1_000_000
        self.step()
        assert node.counters['commands'] == commands + 1, (
            'the new run was not commanded', dict(node.counters), node._step.divergence,
            node._step.core.last_time if node._step.core is not None else None,
            {p.name: p.value for p in node.get_parameters(
                ['use_sim_time', 'state_timeout', 'publish_introspection'])})

    def step(self) -> None:
        """Publish the next joint state and spin until the controller has taken it."""
        node = self.bench.node
        seen = node.counters['states']
        self.stamp_ns += 1_000_000
        self.states.publish(_joint_state(self.stamp_ns))
        self.bench.spin_until(lambda: node.counters['states'] > seen, 'the controller step')


@pytest.fixture(scope='module')
def parameter_bench() -> Iterator[_ParameterBench]:
    with _context() as context:
        bench = _ParameterBench(context)
        try:
            yield bench
        finally:
            bench.bench.close()


_NODE_PARAMETERS = ('joints', 'urdf_path', 'scenario', 'law', 'c_hat0', 'publish_introspection',
                    'trajectory_center', 'trajectory_amplitude', 'use_sim_time')
_NAMES = st.one_of(st.sampled_from(GAIN_NAMES), st.sampled_from(_NODE_PARAMETERS),
                   st.sampled_from(('K_a', 'eta ', 'gamma', 'no_such_parameter')),
                   st.from_regex(r'\A[a-z][a-z_]{0,9}\Z'))
_SCALARS = st.one_of(st.floats(-2.0, 3.0), st.floats(allow_nan=True, allow_infinity=True),
                     st.integers(-5, 5), st.booleans(), st.text(max_size=4), st.none())
_VECTORS = st.one_of(st.lists(st.floats(-1.0, 3.0), min_size=3, max_size=3),
                     st.lists(st.floats(allow_nan=True), max_size=5),
                     st.lists(st.integers(-3, 3), max_size=4),
                     st.lists(st.text(max_size=3), max_size=3),
                     st.lists(st.booleans(), min_size=1, max_size=3))


def _admissible(spec: Any) -> Any:
    """A value of gain ``spec`` inside its own range (cross-field rules may still refuse)."""
    lo = spec.lower if spec.lower is not None else -3.0
    hi = spec.upper if spec.upper is not None else 3.0
    element = st.floats(lo, hi, exclude_min=True, exclude_max=True)
    if spec.per_joint:  # one entry for every joint, or one a joint of the node's 7
        return st.one_of(st.lists(element, min_size=1, max_size=1),
                         st.lists(element, min_size=7, max_size=7))
    return element if spec.length is None else st.lists(element, min_size=spec.length,
                                                        max_size=spec.length)


_GAIN_CHANGES = st.sampled_from(GAIN_SPECS).flatmap(
    lambda spec: st.tuples(st.just(spec.name), _admissible(spec)))
_ANY_CHANGES = st.tuples(_NAMES, st.one_of(_SCALARS, _VECTORS))
_CHANGES = st.lists(st.one_of(_GAIN_CHANGES, _ANY_CHANGES), min_size=1, max_size=4)


def _stored(p: Any) -> str:
    """The repr of the value the node keeps for an accepted ``p``: an integer given for a
    real parameter (a gain, state_timeout) is kept as the double it means."""
    from fftsm_controller.law.gains import SPECS_BY_NAME

    spec = SPECS_BY_NAME.get(p.name)
    real = (spec is not None and not spec.is_vector) or p.name == 'state_timeout'
    if real and isinstance(p.value, int) and not isinstance(p.value, bool):
        return repr(float(p.value))
    if spec is not None and spec.is_vector and isinstance(p.value, list | tuple) \
            and all(isinstance(x, int) and not isinstance(x, bool) for x in p.value):
        return repr([float(x) for x in p.value])
    return repr(p.value)


def _values(node: Any) -> dict[str, str]:
    """Every declared parameter's value (as repr, so NaN compares equal to itself)."""
    names = node.list_parameters([], 0).names
    return {p.name: repr(p.value) for p in node.get_parameters(names)}


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
@pytest.mark.filterwarnings('ignore::RuntimeWarning')  # the law under extreme admissible gains
@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(changes=_CHANGES, atomically=st.booleans())
def test_random_parameter_changes_keep_a_valid_gains_set_in_use_and_refusals_change_nothing(
        parameter_bench: _ParameterBench, changes: list[tuple[str, Any]],
        atomically: bool) -> None:
    from rclpy.exceptions import ParameterNotDeclaredException
    from rclpy.parameter import Parameter

    node = parameter_bench.bench.node
    params = [Parameter(name, value=value) for name, value in changes]
    expected = _values(node)
    declared = all(node.has_parameter(p.name) for p in params)
    if atomically:
        if declared:
            result = node.set_parameters_atomically(params)
            event(f'atomic set {"accepted" if result.successful else "refused"}')
            if result.successful:
                expected.update({p.name: _stored(p) for p in params})
            else:
                assert result.reason
        else:
            with pytest.raises(ParameterNotDeclaredException):
                node.set_parameters_atomically(params)
    else:
        for p in params:  # what set_parameters does: one at a time, stop at an undeclared one
            if not node.has_parameter(p.name):
                with pytest.raises(ParameterNotDeclaredException):
                    node.set_parameters([p])
                break
            (result,) = node.set_parameters([p])
            event(f'one parameter {"accepted" if result.successful else "refused"}')
            if result.successful:
                expected[p.name] = _stored(p)
            else:
                assert result.reason
    assert _values(node) == expected  # accepted values in place, refused ones unchanged
    gains = make_gains({name: node.get_parameter(name).value for name in GAIN_NAMES})
    not_ready = node.counters['not_ready']
    parameter_bench.step()
    assert node.active_gains == gains
    # ... and the node keeps its model: a ROS loop once found it without one after this test
    # (every later state not_ready), the change that did it unknown
    assert node.counters['not_ready'] == not_ready, ('the node lost its model', changes)


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
def test_a_refused_parameter_change_names_the_value_and_the_rule(
        parameter_bench: _ParameterBench) -> None:
    from rclpy.parameter import Parameter

    node = parameter_bench.bench.node
    parameter_bench.paper_gains()
    before = _values(node)
    refused = node.set_parameters_atomically([Parameter('k_a', value=1.5),
                                              Parameter('beta2', value=0.7)])
    assert not refused.successful
    assert 'beta2=0.7 violates 0.75 < beta2 < 1' in refused.reason
    assert _values(node) == before
    (typed,) = node.set_parameters([Parameter('publish_introspection', value='yes')])
    assert not typed.successful and 'Wrong parameter type' in typed.reason  # rclpy's check
    parameter_bench.step()
    assert node.active_gains == make_gains(
        {name: node.get_parameter(name).value for name in GAIN_NAMES})


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
def test_a_per_joint_gain_that_does_not_fit_the_arm_is_refused_and_the_node_commands_on(
        parameter_bench: _ParameterBench) -> None:
    # A ROS loop found the node unconfigured after the random changes above: a gamma_joint of
    # 3 entries for the 7 joints passed the review, and the step that applied it raised in
    # the law and sent the node to error processing (docs/testing.md).
    from rclpy.parameter import Parameter

    node = parameter_bench.bench.node
    parameter_bench.paper_gains()
    before = _values(node)
    (refused,) = node.set_parameters([Parameter('gamma_joint', value=[0.5, 1.0, 1.5])])
    assert not refused.successful
    assert 'gamma_joint=[0.5, 1.0, 1.5]: expected one entry (every joint) or n = 7' in \
        refused.reason
    assert _values(node) == before
    commands = node.counters['commands']
    parameter_bench.step()
    assert node.counters['commands'] == commands + 1 and node._step.core is not None


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
@pytest.mark.filterwarnings('ignore::RuntimeWarning')
def test_gains_that_break_the_law_core_cost_the_commands_not_the_node(
        parameter_bench: _ParameterBench) -> None:
    from rclpy.parameter import Parameter

    node = parameter_bench.bench.node
    parameter_bench.paper_gains()
    commands = node.counters['commands']
    # eps_n = 1e-200 passes the schema (eps_n > 0) but 2 eps_n^2 == 0 in eq. (23).
    assert node.set_parameters([Parameter('eps_n', value=1e-200)])[0].successful
    rejected = node.counters['rejected_states']
    parameter_bench.bench.spin_for(1.1)  # past the 1 s throttle of earlier state warnings
    parameter_bench.step()
    assert node.counters['commands'] == commands  # no command for that state
    assert node.counters['rejected_states'] == rejected + 1
    parameter_bench.bench.spin_until(lambda: parameter_bench.bench.warned(
        CONTROLLER_NODE, r'the law cannot be evaluated with these gains \(ZeroDivisionError'),
        'the reason')
    assert node.set_parameters([Parameter('eps_n', value=0.1)])[0].successful
    parameter_bench.step()
    assert node.counters['commands'] == commands + 1  # and the node goes on


# --- malformed messages: controller -----------------------------------------------------------


def _trajectory(names: list[str], points: list[tuple[float, list[float]]]) -> Any:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=names)
    for t, positions in points:
        sec = math.floor(t)
        msg.points.append(JointTrajectoryPoint(
            positions=positions, time_from_start=Duration(sec=sec,
                                                          nanosec=round((t - sec) * 1e9))))
    return msg


def _next(bench: Bench, got: list[Any]) -> None:
    """Spin until one more message is in ``got``."""
    n = len(got)
    bench.spin_until(lambda: len(got) > n, 'the next message')


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
def test_malformed_joint_trajectories_are_refused_with_a_reason_and_change_nothing() -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from fftsm_controller.trajectory import parse_trajectory
    from fftsm_sim.description import urdf_path
    from fftsm_tools.scenario import load_scenario

    names = list(JOINT_NAMES)
    goal = [0.5] * N
    bad = [
        (_trajectory(names[:6] + ['elbow'], [(1.0, goal)]), r"joint_names .*'elbow'"),
        (_trajectory(names[:6], [(1.0, goal[:6])]), r'must name each of'),
        (_trajectory(names + ['joint_1'], [(1.0, goal + [0.5])]), r'must name each of'),
        (_trajectory(names, []), r'it has no points'),
        (_trajectory(names, [(1.0, [math.nan] + goal[1:])]), r'positions are not finite'),
        (_trajectory(names, [(1.0, goal[:5])]), r'point 0 has 5 positions for 7 joints'),
        (_trajectory(names, [(1.0, goal), (1.0, goal)]), r'strictly increasing'),
        (_trajectory(names, [(2.0, goal), (1.0, goal)]), r'strictly increasing'),
        (_trajectory(names, [(0.0, goal)]), r'must be > 0 s'),
    ]
    reference = parse_trajectory(load_scenario('paper_case1').controller.trajectory_spec, N)
    with _context() as context:
        bench = Bench(context, _controller(context, scenario='paper_case1',
                                           urdf_path=str(urdf_path())))
        try:
            qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
            topic = expand_private('~/joint_trajectory', CONTROLLER_NODE)
            trajectories = bench.probe.create_publisher(JointTrajectory, topic, qos)
            states = bench.probe.create_publisher(JointState, JOINT_STATES, qos)
            got: list[Any] = []
            bench.probe.create_subscription(JointState, expand_private(REFERENCE), got.append,
                                            qos)
            bench.spin_until(lambda: trajectories.get_subscription_count() >= 1
                             and states.get_subscription_count() >= 1, 'the controller')
            stamp = 0
            for k, (msg, reason) in enumerate(bad, start=1):
                trajectories.publish(msg)
                bench.spin_until(lambda k=k: bench.node.counters['rejected_trajectories'] == k,
                                 f'refusal {k}')
                bench.spin_until(lambda r=reason: bench.warned(
                    CONTROLLER_NODE, 'joint trajectory rejected, the reference is unchanged: .*'
                    + r), f'the reason {reason!r} in the log')
                stamp += 10_000_000
                states.publish(_joint_state(stamp))
                _next(bench, got)
                np.testing.assert_array_equal(got[-1].position, reference.sample(
                    stamp / 1e9).q_d)  # the scenario reference: nothing applied
            trajectories.publish(_trajectory(names, [(1.0, goal)]))  # a good one is followed
            stamp += 10_000_000
            bench.spin_for(0.2)
            states.publish(_joint_state(stamp))
            _next(bench, got)
            stamp += 2_000_000_000
            states.publish(_joint_state(stamp))
            _next(bench, got)
            np.testing.assert_allclose(got[-1].position, goal, rtol=0, atol=1e-12)
            bench.spin_until(lambda: bench.diagnostic(CONTROLLER_NODE, 'rejected_trajectories')
                             == len(bad), 'the count in /diagnostics')
        finally:
            bench.close()


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
def test_a_bad_robot_description_is_refused_and_the_controller_waits_for_a_usable_one() -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, String

    from fftsm_msgs_py.qos import ROBOT_DESCRIPTION_QOS
    from fftsm_sim.description import load_urdf

    urdf = load_urdf()
    bad = [('<robot name="x"><link name="a">', r'cannot parse the robot description'),
           ('', r'cannot parse the robot description'),
           (urdf.replace('joint_7', 'joint_seven'), r"lacks the joints \['joint_7'\]")]
    with _context() as context:
        bench = Bench(context, _controller(context, scenario='paper_case1'))
        try:
            description = bench.probe.create_publisher(String, ROBOT_DESCRIPTION,
                                                       ROBOT_DESCRIPTION_QOS)
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            states = bench.probe.create_publisher(JointState, JOINT_STATES, qos)
            commands: list[Any] = []
            bench.probe.create_subscription(Float64MultiArray, COMMANDS, commands.append, qos)
            bench.spin_until(lambda: description.get_subscription_count() >= 1
                             and states.get_subscription_count() >= 1, 'the controller')
            for k, (text, reason) in enumerate(bad, start=1):
                description.publish(String(data=text))
                bench.spin_until(lambda k=k: bench.node.counters['rejected_descriptions'] == k,
                                 f'refusal {k}')
                bench.spin_until(lambda r=reason: bench.warned(
                    CONTROLLER_NODE, 'robot description rejected, still waiting for a usable '
                    'one: .*' + r), f'the reason {reason!r} in the log')
                states.publish(_joint_state(k * 1_000_000))
                bench.spin_until(lambda k=k: bench.node.counters['not_ready'] == k, 'not ready')
            assert not commands and bench.node.counters['commands'] == 0
            description.publish(String(data=urdf))  # now a usable one: the model is built
            stamp = 10_000_000
            while not commands:  # a state every 50 ms until the new command publisher matched
                assert stamp < 200_000_000, 'no command after the usable description'
                states.publish(_joint_state(stamp))
                bench.spin_for(0.05)
                stamp += 1_000_000
            assert bench.node.counters['rejected_descriptions'] == len(bad)
            assert np.isfinite(commands[0].data).all()
            bench.spin_until(lambda: bench.diagnostic(CONTROLLER_NODE, 'rejected_descriptions')
                             == len(bad), 'the count in /diagnostics')
        finally:
            bench.close()


# --- malformed messages: simulator ------------------------------------------------------------


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
def test_an_empty_command_and_one_with_a_data_offset_are_refused_and_never_applied() -> None:
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayLayout

    from fftsm_msgs_py.qos import STREAM_QOS
    from fftsm_sim.sim_node import SimNode

    valid = [float(i) for i in range(1, N + 1)]
    bad = [(Float64MultiArray(data=[]), r'has 0 values, expected 7'),
           (Float64MultiArray(layout=MultiArrayLayout(data_offset=3), data=valid),
            r'data_offset must be 0, got 3')]
    with _context() as context:
        sim = SimNode(context=context, parameter_overrides=[
            Parameter('mode', value='lockstep'), Parameter('duration', value=0.0),
            Parameter('start_delay', value=0.1), Parameter('lockstep_timeout', value=5.0)])
        bench = Bench(context, sim)
        try:
            states: list[Any] = []
            bench.probe.create_subscription(JointState, JOINT_STATES, states.append,
                                            QoSProfile(depth=100,
                                                       reliability=ReliabilityPolicy.RELIABLE))
            commands = bench.probe.create_publisher(Float64MultiArray, COMMANDS, STREAM_QOS)
            bench.spin_until(lambda: len(states) == 1, 'the first state')
            for k, (msg, reason) in enumerate(bad, start=1):
                commands.publish(msg)
                bench.spin_until(lambda k=k: sim.counters['rejected_commands'] == k,
                                 f'refusal {k}')
                bench.spin_for(0.1)
                assert len(states) == k, 'a refused command answered the lockstep state'
                bench.spin_until(lambda r=reason: bench.warned(
                    SIM_NODE, 'command rejected, not applied .*' + r), f'the reason {reason!r}')
                commands.publish(Float64MultiArray(data=valid))
                bench.spin_until(lambda k=k: len(states) == k + 1, 'the next state')
                assert list(states[-1].effort) == valid  # only the valid command was applied
                bench.spin_for(1.05)  # the warning is throttled to one a second
            bench.spin_until(lambda: bench.diagnostic(SIM_NODE, 'rejected_commands') == 2,
                             'the count in /diagnostics')
        finally:
            bench.close()
