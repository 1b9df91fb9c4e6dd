"""The ROS 2 stack with the real nodes as separate processes (lockstep unless stated)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fftsm_msgs_py import contract
from ros_helpers import Spinner, ros_context, start_controller, start_sim, wait_for

pytestmark = pytest.mark.ros


class Probe:
    """A test-side node that records /joint_states (and optionally the commands)."""

    def __init__(self, context: object) -> None:
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.states: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        self.commands: list[np.ndarray] = []
        node = Node('probe', context=context)
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(JointState, contract.JOINT_STATES, self._on_state, qos)
        node.create_subscription(Float64MultiArray, contract.COMMANDS, self._on_command, qos)
        self.node = node
        self.spinner = Spinner(node, context)

    def _on_state(self, msg: object) -> None:
        stamp = msg.header.stamp  # type: ignore[attr-defined]
        self.states.append((stamp.sec * 10**9 + stamp.nanosec,
                            np.array(msg.position), np.array(msg.velocity),  # type: ignore
                            np.array(msg.effort)))  # type: ignore[attr-defined]

    def _on_command(self, msg: object) -> None:
        self.commands.append(np.array(msg.data))  # type: ignore[attr-defined]

    def close(self) -> None:
        self.spinner.close()


def test_lockstep_ros_run_reproduces_the_headless_run_to_round_off(tmp_path: Path) -> None:
    from fftsm_tools.headless import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 2.0
    reference = run_headless(load_scenario('paper_case1').with_duration(duration)).series
    with ros_context() as context:
        probe = Probe(context)
        ctl = start_controller(tmp_path, '-p', 'scenario:=paper_case1', '-p',
                               'use_sim_time:=true', '-p', 'publish_introspection:=false')
        sim = start_sim(tmp_path, '-p', 'scenario:=paper_case1', '-p', f'duration:={duration}',
                        '-p', 'min_subscribers:=2')
        try:
            wait_for(lambda: sim.returncode is not None, 120.0, 'the simulator to finish',
                     (sim, ctl))
            assert sim.returncode == 0, sim.tail()
        finally:
            sim.stop()
            assert ctl.stop() == 0, ctl.tail()
            probe.close()
    stamps = np.array([s[0] for s in probe.states])
    q = np.array([s[1] for s in probe.states])
    steps = round(duration / 1e-3)
    np.testing.assert_array_equal(stamps, np.arange(steps + 1) * 10**6)
    err = np.abs(q - reference['q']).max()
    assert err <= 1e-9, f'max |q_ros - q_headless| = {err:.3e} rad'
    # The published effort is the torque applied over the step that led to the state.
    tau = np.array([s[3] for s in probe.states])
    np.testing.assert_allclose(tau[1:], reference['tau'][:-1], rtol=1e-9, atol=1e-6)


def _set_parameters(probe: Probe, node_name: str, **values: object) -> object:
    """Call the node's standard set_parameters service from the probe; the result list."""
    import time

    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = probe.spinner.call(lambda: AsyncParameterClient(probe.node, node_name))
    wait_for(client.services_are_ready, 20.0, f'{node_name} parameter services')
    future = probe.spinner.call(lambda: client.set_parameters(
        [Parameter(k, value=v) for k, v in values.items()]))
    deadline = time.monotonic() + 20.0
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert future.done(), 'set_parameters timed out'
    return future.result().results


def test_gain_change_mid_run_takes_effect_at_the_next_step_and_bad_values_change_nothing(
        tmp_path: Path) -> None:
    from fftsm_tools.headless import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 3.0
    scenario = load_scenario('paper_case1').with_duration(duration)
    reference = run_headless(scenario).series
    with ros_context() as context:
        probe = Probe(context)
        ctl = start_controller(tmp_path, '-p', 'scenario:=paper_case1', '-p',
                               'use_sim_time:=true', '-p', 'publish_introspection:=false')
        sim = start_sim(tmp_path, '-p', 'scenario:=paper_case1', '-p', f'duration:={duration}',
                        '-p', 'min_subscribers:=2')
        try:
            wait_for(lambda: probe.states and probe.states[-1][0] > 0.3e9, 60.0,
                     'state t > 0.3 s', (sim, ctl))
            bad = _set_parameters(probe, contract.CONTROLLER_NODE, beta1=0.7)
            assert not bad[0].successful
            assert 'beta1=0.7 violates 0.75 < beta1 < 1' in bad[0].reason
            wait_for(lambda: probe.states[-1][0] > 0.6e9, 60.0, 'state t > 0.6 s', (sim, ctl))
            good = _set_parameters(probe, contract.CONTROLLER_NODE, k_a=1.5)
            assert good[0].successful, good[0].reason
            wait_for(lambda: sim.returncode is not None, 120.0, 'the simulator to finish',
                     (sim, ctl))
        finally:
            sim.stop()
            assert ctl.stop() == 0, ctl.tail()
            probe.close()
    tau = np.array([s[3] for s in probe.states])[1:]  # tau[k] was applied over step k
    q = np.array([s[1] for s in probe.states])
    differs = np.flatnonzero(np.abs(tau - reference['tau'][:-1]).max(axis=1) > 1e-6)
    assert differs.size, 'the accepted k_a change never changed the torque'
    k_star = int(differs[0])
    assert k_star > 600  # not before the change was requested (t > 0.6 s)
    # Up to k*, the rejected beta1 left the run identical to the reference; from k* on, the
    # run is the headless run with k_a = 1.5 from step k* exactly.
    np.testing.assert_allclose(q[:k_star + 1], reference['q'][:k_star + 1], rtol=0, atol=1e-9)
    switched = run_headless(scenario, gain_schedule={k_star: {'k_a': 1.5}}).series
    np.testing.assert_allclose(q, switched['q'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tau, switched['tau'][:-1], rtol=1e-9, atol=1e-6)
