"""Fault injection: processes killed mid-run (``kill -9``) and bags cut off; what is kept.

The ROS tests run the real nodes and the recorder as separate processes on loopback DDS and
kill one of them with SIGKILL; docs/faults.md lists each fault with the test that shows it. The
bag-repair tests without ROS cut a bag written by the recorder's writer at chosen bytes.
"""

from __future__ import annotations

import collections
import functools
import re
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bag_helpers import bag_metadata, check_bag, read_rosbags
from ros_helpers import Spinner, ros_context, start_controller, start_sim, wait_for

from fftsm_msgs_py.contract import (
    COMMANDS,
    CONTROLLER_NODE,
    DIAGNOSTICS,
    JOINT_NAMES,
    JOINT_STATES,
    N_JOINTS,
    ROBOT_DESCRIPTION,
    TIMING,
    expand_private,
)
from fftsm_tools.errors import ToolsError
from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.launch.processes import ChildProcess
from fftsm_tools.recording.bag import BagWriter, typestore
from fftsm_tools.recording.repair import ORIGINAL_SUFFIX, repair_bag

TIMING_TOPIC = expand_private(TIMING, CONTROLLER_NODE)
URDF_TEXT = '<robot name="fault_test"/>'


# --- bag repair without ROS -------------------------------------------------------------------


def _cdr(msgtype: str, **fields: Any) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[msgtype](**fields), msgtype))


def _write_flushed_bag(path: Path) -> tuple[list[tuple[str, int, bytes]], list[tuple[int, int]]]:
    """A bag of two topics flushed every 20 messages and left unfinished, like a recorder
    killed before closing it. Returns the messages written and, per flush, (file size, number
    of messages flushed)."""
    bag = BagWriter(path)
    conns = {'/a': bag.add_topic('/a', 'std_msgs/msg/String'),
             '/b': bag.add_topic('/b', 'std_msgs/msg/Float64MultiArray')}
    written: list[tuple[str, int, bytes]] = []
    flushes: list[tuple[int, int]] = []
    for k in range(100):
        topic = '/a' if k % 3 else '/b'
        data = (_cdr('std_msgs/msg/String', data=f'message {k}') if topic == '/a' else
                _cdr('std_msgs/msg/Float64MultiArray', layout=typestore().types[
                    'std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                    data=np.arange(k, dtype=np.float64)))
        bag.write(conns[topic], 1_000_000 * (k + 1), data)
        written.append((topic, 1_000_000 * (k + 1), data))
        if k % 20 == 19:
            bag.flush()
            flushes.append(((path / f'{path.name}.mcap').stat().st_size, k + 1))
    # Never closed: the file ends after the last flushed chunk (5 chunks, no summary/footer).
    return written, flushes


def test_repair_keeps_every_whole_chunk_of_a_cut_bag_and_both_readers_agree(
        tmp_path: Path) -> None:
    source = tmp_path / 'source'
    written, flushes = _write_flushed_bag(source)
    data = (source / 'source.mcap').read_bytes()
    assert flushes[-1][0] == len(data)
    rng = np.random.default_rng(0)
    cuts = sorted({8, 9, *(min(size + d, len(data)) for size, _ in flushes for d in (-1, 0, 1)),
                   *rng.integers(8, len(data), 12).tolist()})
    for cut in cuts:
        bag = tmp_path / f'cut{cut}'
        bag.mkdir()
        (bag / f'cut{cut}.mcap').write_bytes(data[:cut])
        result = repair_bag(bag)
        assert result.repaired and result.kept_bytes <= cut == result.total_bytes
        assert (bag / f'cut{cut}.mcap{ORIGINAL_SUFFIX}').read_bytes() == data[:cut]
        got = read_rosbags(bag)
        # What was flushed before the cut is all there, in order, bytes unchanged; nothing else.
        flushed = max((n for size, n in flushes if size <= cut), default=0)
        assert len(got) >= flushed, (cut, len(got), flushed)
        assert [(t, ts, raw) for t, ts, raw, _ in got] == written[:len(got)]
        if got:
            check_bag(bag, ())
            info = bag_metadata(bag)
            assert info['starting_time']['nanoseconds_since_epoch'] == got[0][1]
            assert info['duration']['nanoseconds'] == got[-1][1] - got[0][1]
        assert sum(result.counts.values()) == len(got)


def test_repair_refuses_what_is_not_a_bag_and_leaves_a_complete_bag_alone(
        tmp_path: Path) -> None:
    with pytest.raises(ToolsError, match='is not a bag directory'):
        repair_bag(tmp_path / 'missing')
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(ToolsError, match='is not an MCAP bag: no .mcap file'):
        repair_bag(empty)
    (empty / 'empty.mcap').write_bytes(b'SQLite format 3\x00')
    with pytest.raises(ToolsError, match=r"is not an MCAP file: it starts b'SQLite f'"):
        repair_bag(empty)
    bag = tmp_path / 'bag'
    written, _ = _write_flushed_bag(bag)
    original = (bag / 'bag.mcap').read_bytes()
    assert repair_bag(bag).repaired
    again = repair_bag(bag)  # complete now: nothing to do, nothing changed
    assert not again.repaired and sum(again.counts.values()) == len(written)
    (bag / 'bag.mcap.orig').write_bytes(original)
    (bag / 'bag.mcap').write_bytes(original[:-10])  # cut again: the kept original is in the way
    with pytest.raises(ToolsError, match=r"bag.mcap.orig' exists \(a previous repair\?\)"):
        repair_bag(bag)


def test_fftsm_bag_repair_reports_what_it_recovered(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    written, _ = _write_flushed_bag(bag)
    argv = fftsm_argv('bag', 'repair', str(bag))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=ros_env())
    assert done.returncode == 0, done.stderr
    assert f'{len(written)} messages recovered' in done.stdout
    again = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=ros_env())
    assert again.returncode == 0 and 'nothing to repair' in again.stdout
    bad = subprocess.run(fftsm_argv('bag', 'repair', str(tmp_path)), capture_output=True,
                         text=True, timeout=60, env=ros_env())
    assert bad.returncode == 2 and 'is not an MCAP bag' in bad.stderr


# --- the recorder killed ----------------------------------------------------------------------


def _state(k: int) -> Any:
    from fftsm_msgs_py.codecs import arrays_to_joint_state

    return arrays_to_joint_state(k * 5_000_000, JOINT_NAMES, [k + 0.1 * i for i in range(7)],
                                 [-float(k)] * 7)


@pytest.mark.ros
def test_a_killed_recorder_loses_about_a_second_and_bag_repair_rebuilds_a_valid_bag(
        tmp_path: Path) -> None:
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from fftsm_msgs_py.qos import ROBOT_DESCRIPTION_QOS

    bag = tmp_path / 'bag'
    mcap_path = bag / 'bag.mcap'
    rate_hz, duration_s = 200.0, 3.5  # the kill falls between two flushes
    growth: list[tuple[float, int]] = []  # (monotonic s, file size) at each change
    with ros_context() as context:
        node = Node('fault_talker', context=context)
        states = node.create_publisher(JointState, JOINT_STATES, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        description = node.create_publisher(String, ROBOT_DESCRIPTION, ROBOT_DESCRIPTION_QOS)
        rec = ChildProcess('recorder', fftsm_argv('record', '--out', str(bag), JOINT_STATES,
                                                  ROBOT_DESCRIPTION), tmp_path / 'recorder.log')
        try:
            wait_for(lambda: states.get_subscription_count() >= 1
                     and description.get_subscription_count() >= 1, 30.0, 'the recorder', (rec,))
            description.publish(String(data=URDF_TEXT))
            published = 0
            start = next_t = time.monotonic()
            while (now := time.monotonic()) - start < duration_s:
                states.publish(_state(published))
                published += 1
                size = mcap_path.stat().st_size if mcap_path.exists() else 0
                if not growth or size != growth[-1][1]:
                    growth.append((now, size))
                next_t += 1.0 / rate_hz
                time.sleep(max(0.0, next_t - time.monotonic()))
            assert rec.returncode is None, rec.tail()
            rec.kill()
            killed = time.monotonic()
        finally:
            rec.stop()
            node.destroy_node()
    assert not (bag / 'metadata.yaml').exists()
    # The recorder flushes once a second: the file grew at least every ~1 s up to the kill.
    times = [t for t, _ in growth[1:]] + [killed]
    assert len(growth) >= 3, growth
    assert max(np.diff(times)) < 1.6, growth

    done = subprocess.run(fftsm_argv('bag', 'repair', str(bag)), capture_output=True,
                          text=True, timeout=60, env=ros_env())
    assert done.returncode == 0, done.stdout + done.stderr
    assert (bag / f'bag.mcap{ORIGINAL_SUFFIX}').is_file()
    by_topic = check_bag(bag, (JOINT_STATES, ROBOT_DESCRIPTION))  # both readers agree
    recovered = by_topic[JOINT_STATES]
    assert len(recovered) >= published - 1.5 * rate_hz, (len(recovered), published)
    for k, msg in enumerate(recovered):  # 0, 1, ... without a gap, values as published
        assert (msg['header']['stamp']['sec'], msg['header']['stamp']['nanosec']) == divmod(
            k * 5_000_000, 1_000_000_000)
        assert msg['position'] == tuple(k + 0.1 * i for i in range(7))
        assert msg['velocity'] == (-float(k),) * 7
    assert [m['data'] for m in by_topic[ROBOT_DESCRIPTION]] == [URDF_TEXT]
    info = bag_metadata(bag)
    log_times = [t for _, t, _, _ in read_rosbags(bag)]
    assert info['starting_time']['nanoseconds_since_epoch'] == min(log_times)
    assert info['duration']['nanoseconds'] == max(log_times) - min(log_times)
    offered = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
               for t in info['topics_with_message_count']}
    assert offered[JOINT_STATES][0]['reliability'] == 'reliable'
    assert offered[ROBOT_DESCRIPTION][0]['durability'] == 'transient_local'


# --- the controller and the simulator killed --------------------------------------------------


class StackProbe:
    """A test-side node: joint states, commands, the controller's ~/timing and /diagnostics,
    each with its wall arrival time (monotonic s)."""

    def __init__(self, context: object) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.states: list[tuple[float, int, np.ndarray, np.ndarray]] = []
        self.commands: list[float] = []
        self.timing: list[tuple[float, np.ndarray]] = []
        self.status: dict[str, tuple[int, str, dict[str, str]]] = {}
        self.statuses: collections.Counter[str] = collections.Counter()  # received, by name
        node = Node('fault_probe', context=context)
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(JointState, JOINT_STATES, self._on_state, qos)
        node.create_subscription(Float64MultiArray, COMMANDS,
                                 lambda _: self.commands.append(time.monotonic()), qos)
        node.create_subscription(Float64MultiArray, TIMING_TOPIC, lambda msg: self.timing.append(
            (time.monotonic(), np.array(msg.data))), qos)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, 10)
        self.spinner = Spinner(node, context)

    def _on_state(self, msg: Any) -> None:
        stamp = msg.header.stamp
        self.states.append((time.monotonic(), stamp.sec * 10**9 + stamp.nanosec,
                            np.array(msg.position), np.array(msg.effort)))

    def _on_diagnostics(self, msg: Any) -> None:
        for s in msg.status:
            level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
            self.status[s.name] = (level, s.message, {kv.key: kv.value for kv in s.values})
            self.statuses[s.name] += 1

    def counter(self, node: str, key: str) -> int:
        return int(self.status.get(f'/{node}', (0, '', {}))[2].get(key, -1))

    def states_since(self, wall: float) -> list[tuple[float, int, np.ndarray, np.ndarray]]:
        return [s for s in list(self.states) if s[0] >= wall]

    def close(self) -> None:
        self.spinner.close()


@functools.lru_cache(maxsize=8)
def _reference(scenario: str) -> Any:
    from fftsm_controller.trajectory import parse_trajectory
    from fftsm_tools.scenario import load_scenario

    return parse_trajectory(load_scenario(scenario).controller.trajectory_spec, N_JOINTS)


def _position_error(states: list[tuple[float, int, np.ndarray, np.ndarray]], window_s: float,
                    scenario: str) -> float:
    """max |q - q_d| (rad) over the states of the last ``window_s`` of simulation time."""
    trajectory = _reference(scenario)
    last = states[-1][1]
    errors = [np.abs(q - trajectory.sample(stamp / 1e9).q_d).max()
              for _, stamp, q, _ in states if stamp >= last - window_s * 1e9]
    return float(max(errors))


def _tracking(probe: StackProbe, since: float, scenario: str) -> bool:
    """Whether a controller has answered since ``since`` for > 0.5 s of simulation time and
    the states end within 1e-2 rad of q_d."""
    answered = next((t for t, _ in list(probe.timing) if t >= since), None)
    states = [] if answered is None else probe.states_since(answered)
    return bool(states) and states[-1][1] - states[0][1] > 0.5e9 and \
        _position_error(states, 0.3, scenario) < 1e-2


def _recorded(rec: ChildProcess, topic: str) -> int:
    """The recorder's latest progress count of ``topic`` (0 before any)."""
    counts = re.findall(rf'{re.escape(topic)}=(\d+)', rec.tail(5))
    return int(counts[-1]) if counts else 0


def _quiet_scenario(tmp_path: Path) -> str:
    """paper_case1 at rest on a constant reference with a 0.002 N*m disturbance: the arm hardly
    drifts while no controller runs, and no start transient (see docs/faults.md)."""
    import yaml

    from fftsm_msgs_py.scenario_files import read_scenario

    _, doc = read_scenario('paper_case1')
    center = doc['controller']['trajectory']['center']
    doc['name'] = 'quiet_case1'
    doc['controller']['trajectory']['amplitude'] = 0.0
    doc['plant']['initial_state'].update(q=list(center), qdot=[0.0] * 7)
    doc['plant']['disturbance']['amplitude'] = 0.002
    path = tmp_path / 'quiet_case1.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    return str(path)


def _kill_and_replace_the_controller(tmp_path: Path, scenario: str, mode: str,
                                     sim_args: tuple[str, ...]) -> None:
    """Run recorder, controller and simulator; once tracking, kill -9 the controller, check
    the outage, start a new controller, check that it starts fresh and tracks again."""
    command_timeout = 0.02
    bag = tmp_path / 'bag'
    mcap_path = bag / 'bag.mcap'
    controller_args = ['-p', f'scenario:={scenario}']
    if mode == 'lockstep':
        controller_args += ['-p', 'use_sim_time:=true']
    with ros_context() as context:
        probe = StackProbe(context)
        rec = ChildProcess('recorder', fftsm_argv(
            'record', '--out', str(bag), '--progress-period', '0.25', JOINT_STATES, COMMANDS,
            DIAGNOSTICS), tmp_path / 'recorder.log')
        ctl = start_controller(tmp_path, *controller_args)
        sim = start_sim(tmp_path, '-p', f'scenario:={scenario}', '-p', f'mode:={mode}',
                        '-p', 'duration:=0', '-p', 'min_subscribers:=3',
                        '-p', f'command_timeout:={command_timeout}', *sim_args)
        ctl2: ChildProcess | None = None
        try:
            start = time.monotonic()
            wait_for(lambda: _tracking(probe, start, scenario), 60.0, 'tracking',
                     (sim, ctl, rec))
            killed_ns = time.time_ns()  # (the bag's states while no controller ran)
            ctl.kill()
            seen_ns = probe.states[-1][1]
            size_early = mcap_path.stat().st_size
            # The simulator steps on without a controller (0.3 s of simulation time), and the
            # recorder keeps writing (it flushes once a second).
            wait_for(lambda: probe.states[-1][1] > seen_ns + 0.3e9, 30.0,
                     'states without a controller', (sim, rec))
            wait_for(lambda: mcap_path.stat().st_size > size_early, 10.0, 'the bag to grow',
                     (rec,))
            assert rec.returncode is None and sim.returncode is None, rec.tail() + sim.tail()
            restarted, restarted_ns = time.monotonic(), time.time_ns()
            commands_before = _recorded(rec, COMMANDS)
            ctl2 = start_controller(tmp_path, *controller_args, name='controller2')
            wait_for(lambda: _tracking(probe, restarted, scenario), 60.0, 'tracking again',
                     (sim, ctl2, rec))
            # The recorder discovers the new command publisher on its own (up to ~1 s).
            wait_for(lambda: _recorded(rec, COMMANDS) > commands_before, 10.0,
                     'the new commands in the bag', (rec,))
        finally:
            sim.stop()
            ctl.stop()
            if ctl2 is not None:
                assert ctl2.stop() == 0, ctl2.tail()
            assert rec.stop() == 0, rec.tail()
            probe.close()
    # The new controller started fresh from a state with t > 0: dt = 0 and c_hat = c_hat0 = 0
    # at its first step (and its ~/timing says dt = 0 if the probe had matched it by then),
    # after every state seen before it was started.
    first = re.search(r'first state, t = ([0-9.]+) s: the law starts from c_hat = '
                      r'\(0\.0, 0\.0, 0\.0\) with dt = 0', ctl2.log_path.read_text())
    assert first is not None, ctl2.tail()
    first_t = float(first.group(1))
    assert first_t * 1e9 > max(s[1] for s in probe.states if s[0] < restarted)
    for _, m in probe.timing:
        if m[2] == first_t:
            assert m[1] == 0.0, m
    # The outage: the states after the last one the first controller answered (its last
    # ~/timing, read now that the probe has had all of them: right after the kill it may lag
    # the stack by as long as its process waits for a CPU), up to the new controller's first.
    # Not the states since the kill: in real time a controller stalled for more than
    # command_timeout before the kill (a loaded machine) leaves none of those with its last
    # command held.
    last_answered = max(m[2] for _, m in probe.timing if m[2] < first_t)
    outage = [s for s in list(probe.states) if last_answered * 1e9 < s[1] < first_t * 1e9]
    # Without a controller the simulator stepped on: the last command held for at most
    # command_timeout of the node clock, then zero torque until the new controller.
    effort = np.array([e for _, _, _, e in outage])
    stamps = np.array([s for _, s, _, _ in outage]) / 1e9
    assert stamps.size > 50, stamps.size
    held = np.flatnonzero(np.any(effort != 0.0, axis=1))
    first_zero = held[-1] + 1 if held.size else 0
    assert np.all(effort[first_zero:] == 0.0) and stamps.size - first_zero > 50
    assert first_zero > 0, 'no state with the last command held'
    held_for = stamps[first_zero - 1] - last_answered
    # Lockstep: exactly command_timeout of simulation time after the last answered state.
    # Realtime: command_timeout of wall time (at most as much simulation time) after the last
    # command arrived, which answered a state up to its queue (10 states) old, more under load.
    slack = 1e-3 if mode == 'lockstep' else 0.05
    assert 0.0 < held_for <= command_timeout + slack + 1e-9, held_for
    # The bag holds the whole run: states while no controller ran, commands of both.
    messages = [(topic, t) for topic, t, _, _ in read_rosbags(bag)]
    during = [t for topic, t in messages if topic == JOINT_STATES
              and killed_ns < t < restarted_ns]
    assert len(during) > 50, len(during)
    assert any(topic == COMMANDS and t > restarted_ns for topic, t in messages)


@pytest.mark.ros
def test_a_killed_lockstep_controller_is_replaced_and_tracking_recovers(tmp_path: Path) -> None:
    # Short lockstep timeouts: each step without a controller takes ~20 ms of wall time, so the
    # arm drifts (zero torque, the paper disturbance) for ~0.1 s of simulation time.
    _kill_and_replace_the_controller(tmp_path, 'paper_case1', 'lockstep', (
        '-p', 'lockstep_timeout:=0.005', '-p', 'lockstep_retries:=1'))


@pytest.mark.ros
def test_a_killed_realtime_controller_is_replaced_while_simulator_and_recorder_run_on(
        tmp_path: Path) -> None:
    _kill_and_replace_the_controller(tmp_path, _quiet_scenario(tmp_path), 'realtime', ())


@pytest.mark.ros
def test_a_killed_simulator_stops_the_commands_and_a_new_one_is_controlled_from_t_0(
        tmp_path: Path) -> None:
    from fftsm_tools.headless.loop import run_headless
    from fftsm_tools.scenario import load_scenario

    duration = 1.0
    reference = run_headless(load_scenario('paper_case1').with_duration(duration)).series['q']
    sim_args = ('-p', 'scenario:=paper_case1', '-p', 'duration:=0', '-p', 'min_subscribers:=2')
    with ros_context() as context:
        probe = StackProbe(context)
        ctl = start_controller(tmp_path, '-p', 'scenario:=paper_case1', '-p',
                               'use_sim_time:=true', '-p', 'publish_introspection:=false')
        sim = start_sim(tmp_path, *sim_args)
        sim2: ChildProcess | None = None
        try:
            wait_for(lambda: probe.states and probe.states[-1][1] > 0.5e9, 60.0,
                     'state t > 0.5 s', (sim, ctl))
            sim.kill()
            wait_for(lambda: probe.counter(CONTROLLER_NODE, 'state_timeouts') == 1, 10.0,
                     'the state watchdog in the diagnostics', (ctl,))
            level, message, _ = probe.status[f'/{CONTROLLER_NODE}']
            assert level == 1 and message.startswith('no joint state for'), message
            # No command without a state, by the controller's own counts over its next two
            # statuses. (The probe's count of commands received is no measure: it lags the
            # 2 kHz stack by as long as its process waits for a CPU; a wait for it to stand
            # still 0.5 s once saw one more arrive after it.)
            counts = {k: probe.counter(CONTROLLER_NODE, k) for k in ('states', 'commands')}
            assert min(counts.values()) > 0, counts  # (the half second it ran)
            seen = probe.statuses[f'/{CONTROLLER_NODE}']
            wait_for(lambda: probe.statuses[f'/{CONTROLLER_NODE}'] >= seen + 2, 10.0,
                     'two more controller statuses', (ctl,))
            grown = {k: probe.counter(CONTROLLER_NODE, k) - n for k, n in counts.items()}
            assert grown['commands'] <= grown['states'], f'commands without states: {grown}'
            assert len(probe.commands) <= probe.counter(CONTROLLER_NODE, 'commands')
            restarted = time.monotonic()
            sim2 = start_sim(tmp_path, *sim_args, name='sim2')
            wait_for(lambda: (s := probe.states_since(restarted)) and s[-1][1] >= duration * 1e9,
                     60.0, f'the new simulation at t = {duration} s', (sim2, ctl))
            wait_for(lambda: probe.counter(CONTROLLER_NODE, 'time_resets') == 1, 10.0,
                     'the time reset in the diagnostics', (ctl,))
        finally:
            sim.stop()
            if sim2 is not None:
                sim2.stop()
            assert ctl.stop() == 0, ctl.tail()
            probe.close()
    log = ctl.log_path.read_text()
    assert 'no joint state for' in log and 'state time went back from' in log
    # The new run is a fresh run: the headless run of the scenario, to round-off.
    after = {}
    for _, stamp, q, _ in probe.states_since(restarted):
        after.setdefault(stamp, q)  # a re-sent state is the same state
    steps = round(duration / 1e-3)
    assert sorted(after)[:steps + 1] == [k * 10**6 for k in range(steps + 1)]
    q = np.array([after[k * 10**6] for k in range(steps + 1)])
    err = np.abs(q - reference).max()
    assert err <= 1e-9, f'max |q_ros - q_headless| = {err:.3e} rad after the restart'


# --- the plant diverged -----------------------------------------------------------------------


@pytest.mark.ros  # (a node in this process: the ROS loops run it)
def test_a_diverged_plant_stops_the_simulator_with_the_reason_instead_of_a_crash(
        capfd: pytest.CaptureFixture[str]) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from fftsm_msgs_py.qos import STREAM_QOS
    from fftsm_sim.sim_node import SimNode

    with ros_context() as context:
        sim = SimNode(context=context, parameter_overrides=[
            Parameter('mode', value='lockstep'), Parameter('duration', value=0.0),
            Parameter('start_delay', value=0.1)])
        probe = Node('divergence_probe', context=context)
        states: list[Any] = []
        probe.create_subscription(JointState, JOINT_STATES, states.append, QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))
        commands = probe.create_publisher(Float64MultiArray, COMMANDS, STREAM_QOS)
        executor = SingleThreadedExecutor(context=context)
        for node in (sim, probe):
            executor.add_node(node)
        try:
            answered = 0
            deadline = time.monotonic() + 20.0
            while not sim.done.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
                if len(states) > answered:  # answer each state with a finite, absurd torque
                    answered = len(states)
                    commands.publish(Float64MultiArray(data=[1e308] * N_JOINTS))
            assert sim.done.done() and sim.done.result() == 1, 'the simulator went on'
            received = len(states)
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.01)
            assert len(states) == received, 'states after the divergence'
        finally:
            executor.shutdown(timeout_sec=1.0)
            sim.destroy_node()
            probe.destroy_node()
    assert all(np.isfinite(s.position).all() for s in states)  # no NaN was ever published
    assert re.search(r'the simulation diverged: the plant state at t = 0\.\d+ s is not finite '
                     r'\(.*\) after the torque \[1e\+308', capfd.readouterr().err)
