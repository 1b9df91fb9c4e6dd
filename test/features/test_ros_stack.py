"""The ROS 2 stack with the real nodes as separate processes (lockstep unless stated)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ros_helpers import (
    Spinner,
    record_lockstep_run,
    ros_context,
    start_controller,
    start_sim,
    wait_for,
)

from fftsm_msgs_py import contract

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


def _bag_states(bag: Path) -> list[tuple[Any, ...]]:
    """``(stamp_ns, position, velocity, effort)`` of a bag's /joint_states, in bag order."""
    from bag_helpers import joint_states_of

    return joint_states_of(bag, ('position', 'velocity', 'effort'))


def _recorded_lockstep_run(tmp_path: Path, scenario: str, duration: float) -> list[Any]:
    """A lockstep run of ``scenario`` (name or path) for ``duration`` s by a recorder, a
    controller and a simulator, to the simulator's clean end; every joint state, from the bag
    (the simulator waits for the recorder: a subscriber of the test's own lost 770 states of
    a 5 s run in a loaded ROS test loop, past the writer's depth)."""
    bag, _ = record_lockstep_run(tmp_path, duration, scenario=scenario, timeout=120.0,
                                 controller_args=('-p', 'publish_introspection:=false'))
    return _bag_states(bag)


def test_lockstep_ros_run_reproduces_the_headless_run_to_round_off(tmp_path: Path) -> None:
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 2.0
    reference = run_headless(load_scenario('paper_case1').with_duration(duration)).series
    states = _recorded_lockstep_run(tmp_path, 'paper_case1', duration)
    from bag_helpers import once_per_stamp

    # (a lockstep re-send repeats a state, bit for bit, efforts too: counted once)
    stamps, q, _ = once_per_stamp([(s[0], s[1], s[2]) for s in states])
    _, tau, _ = once_per_stamp([(s[0], s[3], s[3]) for s in states])
    steps = round(duration / 1e-3)
    np.testing.assert_array_equal(stamps, np.arange(steps + 1) * 10**6)
    err = np.abs(q - reference['q']).max()
    assert err <= 1e-9, f'max |q_ros - q_headless| = {err:.3e} rad'
    # The published effort is the torque applied over the step that led to the state.
    np.testing.assert_allclose(tau[1:], reference['tau'][:-1], rtol=1e-9, atol=1e-6)


def test_lockstep_nodes_apply_the_actuators_sensors_and_pushes_as_the_headless_run(
        tmp_path: Path) -> None:
    """The simulator node publishes what the sensors give and what the joints got, from the
    same SimCore as the headless run: equal to its q_measured, qdot_measured, tau_applied."""
    import copy

    import yaml

    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario, parse_scenario

    duration = 0.6
    base = load_scenario('paper_case1').with_duration(duration)
    doc = copy.deepcopy(dict(base.document))
    doc['name'] = 'realism'
    doc['plant']['sensor'] = {'position_noise': 1e-4, 'velocity_noise': 1e-3, 'seed': 5}
    doc['plant']['actuator'] = {'delay_steps': 2, 'lag_s': 0.003, 'torque_limit': 3000.0,
                                'friction': {'viscous': 0.2}}
    doc['plant']['disturbance']['pushes'] = [{'time': 0.3, 'link': 'link_5',
                                              'impulse': [1.0, 0.0, 0.5]}]
    path = tmp_path / 'realism.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    reference = run_headless(parse_scenario(doc, path)).series
    states = _recorded_lockstep_run(tmp_path, str(path), duration)
    from bag_helpers import once_per_stamp

    stamps, q, _ = once_per_stamp([(s[0], s[1], s[2]) for s in states])
    _, qdot, _ = once_per_stamp([(s[0], s[2], s[2]) for s in states])
    _, effort, _ = once_per_stamp([(s[0], s[3], s[3]) for s in states])
    np.testing.assert_array_equal(stamps, np.arange(round(duration / 1e-3) + 1) * 10**6)
    np.testing.assert_allclose(q, reference['q_measured'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdot, reference['qdot_measured'], rtol=0, atol=1e-7)
    assert np.abs(q - reference['q']).max() > 1e-5  # (the noise is there)
    np.testing.assert_allclose(effort[1:], reference['tau_applied'][:-1], rtol=1e-9, atol=1e-6)
    assert np.abs(reference['tau_applied'] - reference['tau']).max() > 1.0  # (and the actuator)


def _parameter_client(probe: Probe, node_name: str) -> Any:
    """A parameter client of the probe for ``node_name``, matched both ways: one call made and
    answered. Make it before a lockstep loop begins: from then on the nodes' Fast DDS event
    threads, which run discovery, are at nice 19 (``runtime.demote_event_threads``), and on a
    loaded machine a client made mid-run was matched, and its change applied, only after the
    run had ended (docs/testing.md)."""
    from rclpy.parameter_client import AsyncParameterClient

    client = probe.spinner.call(lambda: AsyncParameterClient(probe.node, node_name))
    wait_for(client.services_are_ready, 20.0, f'{node_name} parameter services')
    _answered(probe.spinner.call(lambda: client.list_parameters([], 1)))
    return client


def _answered(future: Any, timeout: float = 20.0) -> Any:
    import time

    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert future.done(), 'the parameter call timed out'
    return future.result()


def _set_parameters(probe: Probe, client: Any, **values: object) -> object:
    """Call the node's standard set_parameters service through ``client``; the result list."""
    from rclpy.parameter import Parameter

    return _answered(probe.spinner.call(lambda: client.set_parameters(
        [Parameter(k, value=v) for k, v in values.items()]))).results


def test_gain_change_mid_run_takes_effect_at_the_next_step_and_bad_values_change_nothing(
        tmp_path: Path) -> None:
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    # 4.4 simulated s after the change is asked for at 0.6 s: the margin for the call's
    # latency (with three CPU hogs beside the test, the run went on 0.5 s during one call).
    duration = 5.0
    scenario = load_scenario('paper_case1').with_duration(duration)
    reference = run_headless(scenario).series
    client: list[Any] = []
    accepted_at: list[tuple[int, int | None]] = []

    def before_sim(procs: tuple[Any, ...]) -> None:
        client.append(_parameter_client(probe, contract.CONTROLLER_NODE))

    def mid_run(_recorder: Any, procs: tuple[Any, ...]) -> None:
        # The probe paces the calls; the states compared are the bag's, which holds them all.
        sim = procs[-1]
        wait_for(lambda: probe.states and probe.states[-1][0] > 0.3e9, 60.0, 'state t > 0.3 s',
                 procs)
        bad = _set_parameters(probe, client[0], beta1=0.7)
        assert not bad[0].successful
        assert 'beta1=0.7 violates 0.75 < beta1 < 1' in bad[0].reason
        wait_for(lambda: probe.states[-1][0] > 0.6e9, 60.0, 'state t > 0.6 s', procs)
        good = _set_parameters(probe, client[0], k_a=1.5)
        assert good[0].successful, good[0].reason
        accepted_at.append((probe.states[-1][0], sim.returncode))  # (what the probe had seen)

    with ros_context() as context:
        probe = Probe(context)
        try:
            bag, _ = record_lockstep_run(
                tmp_path, duration, controller_args=('-p', 'publish_introspection:=false'),
                before_sim=before_sim, mid_run=mid_run, timeout=120.0)
        finally:
            probe.close()
    states = _bag_states(bag)
    from bag_helpers import once_per_stamp

    # (a lockstep re-send, as a parameter call can delay an answer, counted once)
    stamps, q, _ = once_per_stamp([(s[0], s[1], s[2]) for s in states])
    _, applied, _ = once_per_stamp([(s[0], s[3], s[3]) for s in states])
    np.testing.assert_array_equal(stamps, np.arange(round(duration / 1e-3) + 1) * 10**6)
    tau = applied[1:]  # tau[k] was applied over step k
    differs = np.flatnonzero(np.abs(tau - reference['tau'][:-1]).max(axis=1) > 1e-6)
    assert differs.size, ('the accepted k_a change never changed the torque (accepted with '
                          f"the last state seen at {accepted_at[0][0] / 1e9} s, the simulator's "
                          f'exit status then {accepted_at[0][1]!r}, of a {duration} s run)')
    k_star = int(differs[0])
    assert k_star > 600  # not before the change was requested (t > 0.6 s)
    # Up to k*, the rejected beta1 left the run identical to the reference; from k* on, the
    # run is the headless run with k_a = 1.5 from step k* exactly.
    np.testing.assert_allclose(q[:k_star + 1], reference['q'][:k_star + 1], rtol=0, atol=1e-9)
    switched = run_headless(scenario, gain_schedule={k_star: {'k_a': 1.5}}).series
    np.testing.assert_allclose(q, switched['q'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tau, switched['tau'][:-1], rtol=1e-9, atol=1e-6)


class Publisher:
    """Test-side publishers of raw commands and joint states (bad input on purpose)."""

    def __init__(self, probe: Probe) -> None:
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from fftsm_msgs_py.qos import STREAM_QOS

        self.probe = probe
        self.commands = probe.spinner.call(lambda: probe.node.create_publisher(
            Float64MultiArray, contract.COMMANDS, STREAM_QOS))
        self.states = probe.spinner.call(lambda: probe.node.create_publisher(
            JointState, contract.JOINT_STATES, STREAM_QOS))

    def command(self, values: list[float]) -> None:
        from std_msgs.msg import Float64MultiArray

        self.commands.publish(Float64MultiArray(data=values))  # rcl_publish is thread-safe

    def state(self, stamp_ns: int, names: list[str], q: list[float], qdot: list[float]) -> None:
        from sensor_msgs.msg import JointState

        msg = JointState(name=names, position=q, velocity=qdot)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        self.states.publish(msg)


class DiagnosticsProbe:
    """The latest counters of each node on /diagnostics."""

    def __init__(self, probe: Probe) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.latest: dict[str, dict[str, str]] = {}
        probe.spinner.call(lambda: probe.node.create_subscription(
            DiagnosticArray, '/diagnostics', self._on_message, 10))

        self.on_report: Callable[[], None] = lambda: None  # called after each message

    def _on_message(self, msg: object) -> None:
        for status in msg.status:  # type: ignore[attr-defined]
            self.latest[status.name] = {kv.key: kv.value for kv in status.values}
        self.on_report()

    def counter(self, node: str, key: str) -> int:
        return int(self.latest.get(f'/{node}', {}).get(key, -1))


def test_killing_the_controller_zeroes_the_torque_within_command_timeout(
        tmp_path: Path) -> None:
    command_timeout = 0.01
    with ros_context() as context:
        probe = Probe(context)
        ctl = start_controller(tmp_path, '-p', 'scenario:=paper_case1', '-p',
                               'use_sim_time:=true', '-p', 'publish_introspection:=false')
        sim = start_sim(tmp_path, '-p', 'scenario:=paper_case1', '-p', 'duration:=0',
                        '-p', 'min_subscribers:=2', '-p', 'lockstep_retries:=1',
                        '-p', f'command_timeout:={command_timeout}')
        try:
            wait_for(lambda: probe.states and probe.states[-1][0] > 0.3e9, 60.0,
                     'state t > 0.3 s', (sim, ctl))
            ctl.kill()
            # 25 more steps (the re-sends of lockstep_patience repeat a stamp: not steps)
            t_dead = probe.states[-1][0]
            wait_for(lambda: probe.states[-1][0] > t_dead + 25_000_000, 60.0, '25 more steps',
                     (sim,))
        finally:
            assert sim.stop() == 0, sim.tail()
            probe.close()
    effort = np.array([s[3] for s in probe.states])
    stamps = np.array([s[0] for s in probe.states]) / 1e9
    zero = np.flatnonzero(np.all(effort == 0.0, axis=1) & (stamps > 0.0))
    assert zero.size, 'the simulator never zeroed the torque'
    first_zero = int(zero[0])
    assert np.all(effort[first_zero:] == 0.0), 'torque came back without a controller'
    held = effort[first_zero - 1]
    first_held = first_zero - 1
    while np.array_equal(effort[first_held - 1], held):
        first_held -= 1
    # The last command answered the state before first_held; it was held at most
    # command_timeout (plus the step that detects it), then zero.
    held_for = stamps[first_zero] - stamps[first_held - 1]
    assert 0.0 < held_for <= command_timeout + 1e-3 + 1e-9, held_for


def test_malformed_commands_are_counted_and_never_applied(tmp_path: Path) -> None:
    import time

    valid = [float(i) for i in range(1, 8)]
    with ros_context() as context:
        probe = Probe(context)
        pub = Publisher(probe)
        diag = DiagnosticsProbe(probe)
        sim = start_sim(tmp_path, '-p', 'mode:=realtime', '-p', 'duration:=2',
                        '-p', 'min_subscribers:=1', '-p', 'command_timeout:=0.5')
        try:
            wait_for(lambda: probe.states, 60.0, 'the first state', (sim,))
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                pub.command(valid)
                pub.command(valid[:6])  # wrong length
                pub.command([float('nan')] * 7)  # non-finite
                time.sleep(0.01)
            # /diagnostics comes every 0.5 s: one arrives after the last bad command.
            wait_for(lambda: diag.counter('sim_node', 'rejected_commands') >= 100, 10.0,
                     '>= 100 rejected commands in the diagnostics', (sim,))
            wait_for(lambda: sim.returncode is not None, 60.0, 'the end of the run', (sim,))
        finally:
            assert sim.stop() == 0, sim.tail()
            probe.close()
    effort = np.array([s[3] for s in probe.states])
    applied = np.all(effort == np.array(valid), axis=1)
    assert applied.any()
    assert np.all(applied | np.all(effort == 0.0, axis=1)), 'a malformed command was applied'


def test_bad_joint_states_produce_no_command_and_are_counted(tmp_path: Path) -> None:
    from fftsm_sim.description import urdf_path

    names = list(contract.JOINT_NAMES)
    q, qdot = [0.1] * 7, [0.0] * 7
    with ros_context() as context:
        probe = Probe(context)
        pub = Publisher(probe)
        diag = DiagnosticsProbe(probe)
        ctl = start_controller(tmp_path, '-p', f'urdf_path:={urdf_path()}')
        try:
            wait_for(lambda: probe.spinner.call(
                lambda: pub.states.get_subscription_count() >= 2
                and pub.commands.get_subscription_count() >= 1), 60.0, 'the controller', (ctl,))
            import time

            time.sleep(0.5)
            pub.state(1_000_000_000, names, q, qdot)
            wait_for(lambda: len(probe.commands) == 1, 20.0, 'a command', (ctl,))
            bad = [(1_001_000_000, names[:6] + ['elbow'], q, qdot),  # unknown joint name
                   (1_002_000_000, names, q[:6], qdot),  # wrong length
                   (1_003_000_000, names, q, [float('nan')] * 7)]  # non-finite
            # The controller reads the newest state only (depth 1), so each bad state is sent
            # on its own and its refusal awaited before the next.
            for count, args in enumerate(bad, 1):
                pub.state(*args)
                wait_for(lambda c=count: diag.counter('controller_node', 'rejected_states') == c,
                         10.0, f'{count} rejected states', (ctl,))
            # A state earlier than the last one is refused, unless it follows a gap of more
            # than 0.5 s in the stream (a restarted simulator: the controller resets). The
            # waits above (diagnostics come at 2 Hz) can leave such a gap, so a valid state
            # goes first and the earlier one follows it at once.
            pub.state(1_003_500_000, names, q, qdot)
            wait_for(lambda: len(probe.commands) == 2, 20.0, 'the second command', (ctl,))
            pub.state(500_000_000, names, q, qdot)
            wait_for(lambda: diag.counter('controller_node', 'rejected_states') == 4, 10.0,
                     '4 rejected states', (ctl,))
            assert diag.counter('controller_node', 'time_resets') == 0
            pub.state(1_004_000_000, names, q, qdot)
            wait_for(lambda: len(probe.commands) == 3, 20.0, 'the third command', (ctl,))
        finally:
            assert ctl.stop() == 0, ctl.tail()
            probe.close()
    assert len(probe.commands) == 3 and np.isfinite(probe.commands[2]).all()


def test_a_realtime_run_publishes_at_about_1_khz_and_closes_the_loop(tmp_path: Path) -> None:

    import yaml

    from fftsm_controller.trajectory import parse_trajectory
    from fftsm_tools.scenario import load_scenario

    # Real time on a loaded 2-core machine misses steps, and the paper start (0.1 rad errors,
    # 3 kN*m at t = 0) is not robust to held commands; a 0.02 rad start is, so this test
    # shows the loop closing without depending on the machine's load.
    base = load_scenario('paper_case1')
    doc = dict(base.document)
    center = np.array(doc['controller']['trajectory']['center'])
    doc['plant'] = {**doc['plant'], 'initial_state': {'q': (center + 0.02).tolist(),
                                                      'qdot': [0.0] * 7}}
    scenario_file = tmp_path / 'near_start.yaml'
    scenario_file.write_text(yaml.safe_dump(doc))
    rates: list[float] = []  # the simulator's own steps per wall second, at each report

    with ros_context() as context:
        probe = Probe(context)
        diagnostics = DiagnosticsProbe(probe)

        def on_report() -> None:
            sim_report = diagnostics.latest.get(f'/{contract.SIM_NODE}', {})
            if 'wall_time_s' in sim_report and float(sim_report['wall_time_s']) > 0.5:
                # The timer's own rate: the steps it made and the periods it skipped (a late
                # tick fires once; under a loaded machine that is the load, and it is counted).
                rates.append((int(sim_report['steps']) + int(sim_report['skipped_periods']))
                             / float(sim_report['wall_time_s']))

        diagnostics.on_report = on_report
        ctl = start_controller(tmp_path, '-p', f'scenario:={scenario_file}',
                               '-p', 'publish_introspection:=false')
        sim = start_sim(tmp_path, '-p', 'mode:=realtime', '-p', 'duration:=3',
                        '-p', f'scenario:={scenario_file}', '-p', 'min_subscribers:=2')
        try:
            wait_for(lambda: sim.returncode is not None, 90.0, 'the end of the run', (sim, ctl))
            assert sim.returncode == 0, sim.tail()
            # Every step of the run made and published, by the simulator's own count in its
            # last status (which it has this subscriber acknowledge before it exits).
            wait_for(lambda: diagnostics.counter(contract.SIM_NODE, 'steps') == 3000, 30.0,
                     "the simulator's last status: 3000 steps", (ctl,))
        finally:
            sim.stop()
            assert ctl.stop() == 0, ctl.tail()
            probe.close()
    # The states this test's subscriber got: on the 1 ms grid, over the 3 s. (It may lag the
    # 1 kHz stack on a loaded machine and lose some: 2637 of 3000 once, at a load average of
    # 9; the benchmarks count real time's losses.)
    stamps_ns = np.array([s[0] for s in probe.states])
    stamps = stamps_ns / 1e9
    assert stamps.size >= 500, sim.tail()
    np.testing.assert_array_equal(stamps_ns % 10**6, 0)
    assert stamps[-1] - stamps[0] == pytest.approx(3.0, abs=0.01)
    # The simulator's own count over its own wall time (this test's subscriber may lag).
    assert rates, 'no /diagnostics report from the simulator during the run'
    assert abs(rates[-1] - 1000.0) <= 50.0, f'{rates[-1]:.0f} Hz timer over the run, not 1 kHz'
    trajectory = parse_trajectory(base.controller.trajectory_spec, 7)
    q = np.array([s[1] for s in probe.states])
    q_d = np.array([trajectory.sample(t).q_d for t in stamps])
    assert np.abs(q_d[-1] - q_d[0]).max() > 0.1  # the reference moved
    assert np.abs(q - q_d)[-500:].max() < 1e-2, 'the loop did not close'


@pytest.mark.parametrize('signal_name', ['SIGINT', 'SIGTERM'])
def test_both_nodes_exit_0_on_sigint_and_sigterm(tmp_path: Path, signal_name: str) -> None:
    import signal

    from fftsm_sim.description import urdf_path

    sig = getattr(signal, signal_name)
    ctl = start_controller(tmp_path, '-p', f'urdf_path:={urdf_path()}')
    sim = start_sim(tmp_path, '-p', 'duration:=0', '-p', 'min_subscribers:=1')
    try:
        wait_for(lambda: 'consumers matched' in sim.tail(), 60.0, 'the nodes to run', (sim, ctl))
        for proc in (sim, ctl):
            proc.proc.send_signal(sig)
            assert proc.wait(20.0) == 0, proc.tail()
    finally:
        sim.stop()
        ctl.stop()
