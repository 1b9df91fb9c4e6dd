"""The controller node's managed lifecycle: driven by a plain rclpy client of the standard
services and by ``fftsm lifecycle``, in process and in a recorded lockstep run."""

from __future__ import annotations

import re
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from ros_helpers import Spinner, logs, record_lockstep_run, ros_context, wait_for

from fftsm_msgs_py import contract
from fftsm_tools.launch.procenv import fftsm_argv, ros_env

pytestmark = pytest.mark.ros

N = len(contract.JOINT_NAMES)


class Bench:
    """A controller node (autostart off) and a driver node on one executor in a thread; the
    driver publishes states and records commands, transition events and the log."""

    def __init__(self, context: Any, *overrides: Parameter, urdf: bool = True) -> None:
        from lifecycle_msgs.msg import TransitionEvent
        from lifecycle_msgs.srv import ChangeState, GetState
        from rcl_interfaces.msg import Log
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from fftsm_controller.controller_node import ControllerNode
        from fftsm_sim.description import urdf_path

        self.node = ControllerNode(context=context, parameter_overrides=[
            *([Parameter('urdf_path', value=str(urdf_path()))] if urdf else []),
            Parameter('scenario', value='paper_case1'), *overrides])
        driver = Node('lifecycle_driver', context=context)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.states = driver.create_publisher(JointState, contract.JOINT_STATES, qos)
        self.commands: list[np.ndarray] = []
        driver.create_subscription(Float64MultiArray, contract.COMMANDS,
                                   lambda m: self.commands.append(np.array(m.data)), qos)
        self.events: list[str] = []
        driver.create_subscription(TransitionEvent, '/controller_node/transition_event',
                                   lambda m: self.events.append(m.goal_state.label), qos)
        self.logs: list[str] = []
        driver.create_subscription(Log, '/rosout', lambda m: self.logs.append(m.msg),
                                   QoSProfile(depth=1000))
        self._change = driver.create_client(ChangeState, '/controller_node/change_state')
        self._get = driver.create_client(GetState, '/controller_node/get_state')
        self.driver = driver
        self.spinner = Spinner(self.node, context)
        self.spinner.call(lambda: self.spinner.executor.add_node(driver))
        wait_for(lambda: self._change.service_is_ready() and self._get.service_is_ready(),
                 20.0, 'the lifecycle services')

    def _answer(self, make: Callable[[], Any]) -> Any:
        future = self.spinner.call(make)
        wait_for(future.done, 20.0, 'a lifecycle service answer')
        return future.result()

    def change(self, label: str) -> bool:
        """``change_state`` by the transition's label, as any rclpy client calls it."""
        from lifecycle_msgs.srv import ChangeState

        request = ChangeState.Request()
        request.transition.label = label
        return bool(self._answer(lambda: self._change.call_async(request)).success)

    def state(self) -> str:
        from lifecycle_msgs.srv import GetState

        return str(self._answer(lambda: self._get.call_async(GetState.Request()))
                   .current_state.label)

    def logged(self, pattern: str) -> bool:
        return any(re.search(pattern, m) for m in list(self.logs))

    def publish(self, t: float, q: np.ndarray, qdot: np.ndarray) -> None:
        from fftsm_msgs_py.codecs import arrays_to_joint_state, time_to_ns

        self.spinner.call(lambda: self.states.publish(arrays_to_joint_state(
            time_to_ns(t), contract.JOINT_NAMES, q, qdot)))

    def answered(self, t: float, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Publish a state; the command that answers it."""
        n = len(self.commands)
        self.publish(t, q, qdot)
        wait_for(lambda: len(self.commands) > n, 20.0, f'the answer to the state at {t} s')
        assert len(self.commands) == n + 1
        return self.commands[-1]

    def unanswered(self, t: float, q: np.ndarray, qdot: np.ndarray, counter: str) -> None:
        """Publish a state that the node counts in ``counter`` and does not answer."""
        n, before = len(self.commands), self.node.counters[counter]
        self.publish(t, q, qdot)
        wait_for(lambda: self.node.counters[counter] > before, 20.0, f'{counter} to count')
        assert len(self.commands) == n

    def close(self) -> None:
        self.spinner.close()
        self.driver.destroy_node()


@pytest.fixture
def bench() -> Iterator[Bench]:
    with ros_context() as context:
        b = Bench(context, Parameter('autostart', value=False))
        try:
            yield b
        finally:
            b.close()


def _lifecycle_cli(*args: str) -> subprocess.CompletedProcess[str]:
    # (--timeout counts once the CLI's node exists: its discovery of the controller's
    # services and the answers took over 20 s once, at a load average of 15 on 2 CPUs)
    return subprocess.run(fftsm_argv('lifecycle', *args, '--timeout', '60'), env=ros_env(),
                          capture_output=True, text=True, timeout=120)


def _core() -> Any:
    """A fresh ControllerCore of the node's configuration (paper_case1, the shipped arm)."""
    from fftsm_controller.core import ControllerCore
    from fftsm_controller.nominal import NominalModel
    from fftsm_sim.description import load_urdf
    from fftsm_tools.scenario import load_scenario

    config = load_scenario('paper_case1').controller
    nominal = NominalModel.from_urdf_string(load_urdf(), contract.JOINT_NAMES)
    return ControllerCore(nominal, config.make_law(N), config.trajectory(N))


def test_the_standard_services_and_fftsm_lifecycle_drive_a_bumpless_restart(
        bench: Bench) -> None:
    rng = np.random.default_rng(0)
    states = [(k * 1e-3, 0.3 + 0.1 * rng.standard_normal(N), 0.1 * rng.standard_normal(N))
              for k in range(1, 9)]
    # Unconfigured: no model, no command, no command publisher; activate is not available.
    assert bench.state() == 'unconfigured'
    bench.unanswered(*states[0], counter='not_ready')
    assert bench.driver.count_publishers(contract.COMMANDS) == 0
    refused = _lifecycle_cli('controller_node', 'set', 'activate')
    assert refused.returncode == 2
    assert "it has no transition 'activate' (it has configure, shutdown)" in refused.stderr
    # fftsm lifecycle configures it; inactive, it still does not answer.
    done = _lifecycle_cli('controller_node', 'set', 'configure')
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == 'Transitioning successful: inactive [2]'
    bench.unanswered(*states[1], counter='inactive_states')
    # Activated by a plain client: the law starts at the next state, with dt = 0.
    assert bench.change('activate')
    core = _core()
    for state in states[2:4]:
        np.testing.assert_array_equal(bench.answered(*state), core.update(*state)[1].tau)
    # Deactivated: one zero-torque command, then none.
    n = len(bench.commands)
    assert bench.change('deactivate')
    wait_for(lambda: len(bench.commands) == n + 1, 20.0, 'the zero-torque command')
    np.testing.assert_array_equal(bench.commands[-1], np.zeros(N))
    bench.unanswered(*states[4], counter='inactive_states')
    # Activated again: the law restarts from the state it measures (ControllerCore.reset at
    # that time), not from where it stopped.
    assert bench.change('activate')
    continued = _core()
    for state in states[2:4]:
        continued.update(*state)
    core.reset()
    for state in states[5:7]:
        tau = bench.answered(*state)
        np.testing.assert_array_equal(tau, core.update(*state)[1].tau)
        assert not np.array_equal(tau, continued.update(*state)[1].tau)
    got = _lifecycle_cli('controller_node', 'get')
    assert got.returncode == 0 and got.stdout.splitlines() == [
        'active [3]', 'transitions: deactivate, shutdown'], got
    # Cleanup (from inactive) releases the model and the command publisher; shutdown ends it.
    assert bench.change('deactivate') and bench.change('cleanup')
    wait_for(lambda: bench.driver.count_publishers(contract.COMMANDS) == 0, 20.0,
             'the command publisher to go')
    bench.unanswered(*states[7], counter='not_ready')
    assert bench.change('shutdown') and bench.state() == 'finalized'
    wait_for(lambda: 'finalized' in bench.events, 20.0, 'every transition event')
    assert [e for e in bench.events if e in ('unconfigured', 'inactive', 'active',
                                             'finalized')] == [
        'inactive', 'active', 'inactive', 'active', 'inactive', 'unconfigured', 'finalized']


def test_a_configure_it_refuses_leaves_it_unconfigured_with_the_reason() -> None:
    from std_msgs.msg import String

    from fftsm_msgs_py.qos import ROBOT_DESCRIPTION_QOS
    from fftsm_sim.description import load_urdf

    with ros_context() as context:
        bench = Bench(context, Parameter('autostart', value=False), urdf=False)
        try:
            assert not bench.change('configure')  # nothing to build the model from yet
            assert bench.state() == 'unconfigured'
            wait_for(lambda: bench.logged(r'configure refused, still unconfigured: no robot '
                                          r'description on /robot_description yet'),
                     20.0, 'the reason in the log')
            description = bench.spinner.call(lambda: bench.driver.create_publisher(
                String, contract.ROBOT_DESCRIPTION, ROBOT_DESCRIPTION_QOS))
            bad = load_urdf().replace('joint_7', 'joint_seven')
            bench.spinner.call(lambda: description.publish(String(data=bad)))
            # (configure builds from the latest description the node has: wait for it)
            wait_for(lambda: not bench.change('configure') and
                     bench.node.counters['rejected_descriptions'] == 1, 20.0,
                     'the refusal of the bad description')
            assert bench.state() == 'unconfigured'
            assert bench.logged(r"configure refused, still unconfigured: robot description "
                                r"rejected: .*lacks the joints \['joint_7'\]")
            bench.spinner.call(lambda: description.publish(String(data=load_urdf())))
            wait_for(lambda: bench.change('configure'), 20.0, 'a configure that succeeds')
            assert bench.state() == 'inactive'
        finally:
            bench.close()


def test_an_error_in_a_callback_goes_to_error_processing_with_the_reason_logged(
        bench: Bench, monkeypatch: pytest.MonkeyPatch) -> None:
    from fftsm_controller.core import ControllerCore

    assert bench.change('configure') and bench.change('activate')
    zero = np.zeros(N)
    bench.answered(0.001, zero + 0.3, zero)

    def broken(self: Any, t: float, q: Any, qdot: Any) -> Any:
        raise RuntimeError(f'a defect at t = {t!r} s')

    monkeypatch.setattr(ControllerCore, 'update', broken)
    n = len(bench.commands)
    bench.publish(0.002, zero + 0.3, zero)
    wait_for(lambda: 'unconfigured' in bench.events[4:], 20.0, 'error processing to end')
    assert bench.events[4:] == ['deactivating', 'errorprocessing', 'unconfigured']
    assert bench.state() == 'unconfigured'
    # It was commanding: one zero-torque command, then none.
    wait_for(lambda: len(bench.commands) == n + 1, 20.0, 'the zero-torque command')
    np.testing.assert_array_equal(bench.commands[-1], zero)
    wait_for(lambda: bench.logged(r'an error in _on_joint_state \(RuntimeError: a defect at '
                                  r't = 0\.002 s\): to error processing'), 20.0, 'the reason')
    monkeypatch.undo()
    assert bench.change('configure') and bench.change('activate')  # and it starts again
    np.testing.assert_array_equal(bench.answered(0.003, zero + 0.3, zero),
                                  _core().update(0.003, zero + 0.3, zero)[1].tau)


def _read(bag: Path, topic: str) -> list[Any]:
    from rosbags.rosbag2 import Reader

    from fftsm_tools.recording.bag import typestore

    store = typestore()
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [store.deserialize_cdr(raw, conn.msgtype)
                for conn, _, raw in reader.messages(connections=conns)]


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def test_a_recorded_lockstep_run_stays_exact_across_a_deactivate_activate_cycle(
        tmp_path: Path) -> None:
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    # Long enough that the run is still going when the CLI, a new process, has reached the
    # controller (its start-up takes seconds; a recorded lockstep run goes at 0.5-3x real
    # time): with 0.8 s a quiet machine finished the run first.
    duration = 20.0
    seen: dict[str, int] = {}

    def cycle(_recorder: Any, procs: tuple[Any, ...]) -> None:
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        latest = [-1]
        with ros_context() as context:
            node = Node('cycle_probe', context=context)
            node.create_subscription(JointState, contract.JOINT_STATES,
                                     lambda m: latest.__setitem__(0, _stamp(m)),
                                     QoSProfile(depth=10,
                                                reliability=ReliabilityPolicy.RELIABLE))
            spinner = Spinner(node, context)
            try:
                wait_for(lambda: latest[0] >= 300_000_000, 60.0, 't = 0.3 s', procs)
                done = _lifecycle_cli('controller_node', 'set', 'deactivate')
                assert done.returncode == 0, done.stderr + logs(procs)
                seen['deactivated'] = latest[0]
                wait_for(lambda: latest[0] >= seen['deactivated'] + 5_000_000, 60.0,
                         'five steps while inactive', procs)
                done = _lifecycle_cli('controller_node', 'set', 'activate')
                assert done.returncode == 0, done.stderr + logs(procs)
            finally:
                spinner.close()

    bag, _ = record_lockstep_run(tmp_path, duration, mid_run=cycle, timeout=120.0)
    states: dict[int, Any] = {}
    for msg in _read(bag, contract.JOINT_STATES):
        states[_stamp(msg)] = msg  # (a re-sent state repeats its stamp and its values)
    steps = round(duration / 1e-3)
    assert sorted(states) == [k * 10**6 for k in range(steps + 1)]  # every step recorded
    ordered = [states[k * 10**6] for k in range(steps + 1)]
    q = np.array([m.position for m in ordered])
    qdot = np.array([m.velocity for m in ordered])
    tau = np.array([m.effort for m in ordered])[1:]  # tau[k]: applied over step k
    commands = np.array([m.data for m in _read(bag, contract.COMMANDS)])
    # Up to the deactivation the run is the headless run; from it, zero torque.
    reference = run_headless(load_scenario('paper_case1').with_duration(duration)).series
    k_off = int(np.flatnonzero(np.abs(tau - reference['tau'][:-1]).max(axis=1) > 1e-6)[0])
    assert k_off >= 300  # (not before the deactivation was asked for)
    np.testing.assert_allclose(q[:k_off + 1], reference['q'][:k_off + 1], rtol=0, atol=1e-9)
    k_on = k_off + int(np.flatnonzero(np.abs(tau[k_off:]).max(axis=1) > 0)[0])
    assert k_on > k_off
    np.testing.assert_array_equal(tau[k_off:k_on], 0.0)
    assert int((np.abs(commands).max(axis=1) == 0).sum()) == 1  # the deactivation's one
    # From the reactivation on, the law restarted from the state it measured at k_on:
    # ControllerCore.reset at that time, fed the recorded states.
    core = _core()
    for k in range(k_on, steps):
        np.testing.assert_allclose(tau[k], core.update(k * 1e-3, q[k], qdot[k])[1].tau,
                                   rtol=1e-9, atol=1e-6)


def test_fftsm_run_deactivates_the_controller_before_it_stops_on_ctrl_c(
        tmp_path: Path) -> None:
    proc = subprocess.Popen(fftsm_argv('run', '--quiet', '--out', str(tmp_path / 'run'),
                                       '--scenario', 'paper_case1', '--duration', '30',
                                       '--no-report', '--no-tf'),
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)
    log = tmp_path / 'run' / 'logs' / 'controller.log'
    deadline = time.monotonic() + 90.0
    while 'first state' not in (log.read_text(errors='replace') if log.exists() else ''):
        assert proc.poll() is None and time.monotonic() < deadline, 'the run did not start'
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=90.0)
    text = out.decode(errors='replace')
    assert proc.returncode == 130, text
    assert 'fftsm run: the controller is deactivated (one zero-torque command)' in text
    assert 'deactivate: inactive' in log.read_text(errors='replace')
    commands = _read(tmp_path / 'run' / 'bag', contract.COMMANDS)
    assert commands and not np.asarray(commands[-1].data).any()  # the last one is zero


#: A reader of the commands in a process of its own: "ready" once it sees the controller's
#: command publisher, then one line a command.
_COMMAND_READER = """
import rclpy
from std_msgs.msg import Float64MultiArray
from fftsm_msgs_py import contract, qos
rclpy.init()
node = rclpy.create_node('command_reader')
node.create_subscription(Float64MultiArray, contract.COMMANDS,
                         lambda m: print(' '.join(map(repr, m.data)), flush=True), qos.STREAM_QOS)
while node.count_publishers(contract.COMMANDS) == 0:
    rclpy.spin_once(node, timeout_sec=0.05)
print('ready', flush=True)
rclpy.spin(node)
"""


def test_the_deactivation_ends_only_once_its_zero_command_is_acknowledged(bench: Bench) -> None:
    """fftsm run stops the nodes once the deactivation is answered: a reader that could not
    take the zero command yet (here a stopped process; in a loop of ROS tests, a starved
    recorder) still gets it, because the transition waits (at most ZERO_COMMAND_WAIT_S) for
    every reliable reader to acknowledge it."""
    import sys
    import threading

    from fftsm_controller.controller_node import ZERO_COMMAND_WAIT_S

    reader = subprocess.Popen([sys.executable, '-u', '-c', _COMMAND_READER], env=ros_env(),
                              stdout=subprocess.PIPE, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(line.strip() for line in reader.stdout or ()),
                     daemon=True).start()
    try:
        assert bench.change('configure') and bench.change('activate')
        bench.answered(0.001, np.full(N, 0.3), np.zeros(N))
        wait_for(lambda: 'ready' in lines, 60.0, 'the reader to see the command publisher')
        pub = bench.node._command_pub
        assert pub is not None
        wait_for(lambda: pub.get_subscription_count() == 2, 60.0, 'the reader to be matched')
        reader.send_signal(signal.SIGSTOP)  # it can acknowledge nothing now
        resumed: list[float] = []

        def resume() -> None:
            resumed.append(time.monotonic())
            reader.send_signal(signal.SIGCONT)

        timer = threading.Timer(0.5 * ZERO_COMMAND_WAIT_S, resume)
        timer.start()
        assert bench.change('deactivate')
        answered = time.monotonic()
        timer.join()
        assert resumed and answered > resumed[0], (
            'the deactivation was answered while its zero command was unacknowledged')
        zero = ' '.join(['0.0'] * N)
        wait_for(lambda: zero in lines, 20.0, 'the stopped reader to get the zero command')
    finally:
        reader.send_signal(signal.SIGCONT)
        reader.terminate()
        reader.wait(timeout=30)
