"""The rosbag2 recorder: bag helpers, QoS adaptation, and ``fftsm record`` in a child process.

The ROS tests run a publisher (``support_talker.py``) and the recorder as child processes on the
test's domain, stop the recorder with a signal (or a fault), and read the bag back with rosbags
and with the independent ``mcap`` reader, which must agree with each other, with
``metadata.yaml`` and with the talker's formulas.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bag_helpers import bag_metadata, check_bag, read_rosbags
from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from repo_paths import ROOT, TESTS
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2 import Reader

from fftsm_msgs_py import qos
from fftsm_msgs_py.contract import (
    BASE_ODOM,
    COMMANDS,
    JOINT_NAMES,
    JOINT_STATES,
    ROBOT_DESCRIPTION,
)
from fftsm_tools.errors import ToolsError
from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.recording.bag import BagWriter, rosbags_qos, typestore
from fftsm_tools.recording.recorder import (
    RECORD_DEPTH,
    TopicRequest,
    adapted_qos,
    default_topics,
    parse_topic,
    serves,
)

TALKER = TESTS / 'support_talker.py'
EXTRA = '/test/extra'
URDF = '<robot name="talker"/>'
EXPLICIT = (JOINT_STATES, COMMANDS, ROBOT_DESCRIPTION, EXTRA)
TIMEOUT_S = 15.0


# --- pure parts -------------------------------------------------------------------------------


def test_topic_arguments_parse_with_and_without_types() -> None:
    assert parse_topic('/joint_states') == TopicRequest('/joint_states', None)
    assert parse_topic('/x:std_msgs/msg/String') == TopicRequest('/x', 'std_msgs/msg/String')
    for bad in ('joint_states', '~/e1', '/a//b', '/a/'):
        with pytest.raises(ToolsError, match=re.escape(repr(bad))):
            parse_topic(bad)
    with pytest.raises(ToolsError, match="'String'"):
        parse_topic('/x:String')


def test_default_topics_cover_the_contract_introspection_and_rcl_topics() -> None:
    names = {t.name for t in default_topics()}
    assert {JOINT_STATES, COMMANDS, '/clock', ROBOT_DESCRIPTION, '/base/odom',
            '/controller_node/reference', '/controller_node/e1', '/controller_node/c_hat',
            '/controller_node/timing', '/parameter_events', '/rosout'} <= names
    assert all(t.msgtype for t in default_topics())
    assert '/ctl/u_sw' in {t.name for t in default_topics('ctl')}


def test_docs_recording_md_lists_every_default_topic() -> None:
    text = (ROOT / 'docs' / 'recording.md').read_text('utf8')
    missing = [t.name for t in default_topics() if f'`{t.name}`' not in text]
    assert not missing, missing


def test_adapted_qos_follows_the_weakest_publisher() -> None:
    reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = qos.ROBOT_DESCRIPTION_QOS
    assert adapted_qos([reliable]).reliability == ReliabilityPolicy.RELIABLE
    assert adapted_qos([reliable, best_effort]).reliability == ReliabilityPolicy.BEST_EFFORT
    assert adapted_qos([latched]).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert adapted_qos([latched, reliable]).durability == DurabilityPolicy.VOLATILE
    assert adapted_qos([latched]).depth == RECORD_DEPTH
    for pubs in ([reliable], [reliable, best_effort], [latched, best_effort]):
        assert all(serves(p, adapted_qos(pubs)) for p in pubs)
    assert not serves(best_effort, adapted_qos([reliable]))
    assert not serves(reliable, adapted_qos([latched]))


def test_rclpy_qos_is_written_as_rosbag2_writes_it() -> None:
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL, lifespan=Duration(seconds=10),
        liveliness=LivelinessPolicy.AUTOMATIC,
    )
    got = rosbags_qos(profile)
    assert (got.history, got.depth) == (QosHistory.KEEP_LAST, 7)
    assert got.reliability == QosReliability.BEST_EFFORT
    assert got.durability == QosDurability.TRANSIENT_LOCAL
    assert (got.lifespan.sec, got.lifespan.nsec) == (10, 0)
    infinite = QoSProfile(depth=1, deadline=Duration(nanoseconds=2**63 - 1))
    assert tuple(rosbags_qos(infinite).deadline) == (9223372036, 854775807)


def test_ros_env_keeps_the_bootstrap_guard_only_for_this_interpreter_after_its_bootstrap(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A child of this interpreter inherits the library path the bootstrap set up here, and
    keeps the guard (no second exec); any other child, or a parent that was not through the
    bootstrap, or a base with another library path, gets no guard."""
    guard = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
    monkeypatch.setenv(guard, '1')
    monkeypatch.setenv('LD_LIBRARY_PATH', '/ros/libs')
    base = {'ROS_DOMAIN_ID': '12', guard: '1', 'LD_LIBRARY_PATH': '/ros/libs'}
    assert ros_env(base=base, same_interpreter=True)[guard] == '1'
    assert guard not in ros_env(base=base)
    assert guard not in ros_env(base={**base, 'LD_LIBRARY_PATH': '/other'},
                                same_interpreter=True)
    assert guard not in ros_env(base={k: v for k, v in base.items() if k != guard},
                                same_interpreter=True)
    monkeypatch.delenv(guard)
    assert guard not in ros_env(base=base, same_interpreter=True)


def test_ros_env_keeps_dds_on_loopback_and_drops_the_bootstrap_guard() -> None:
    base = {'ROS_DOMAIN_ID': '12', '_ROS_WHEELS_BOOTSTRAP_COMPLETE': '1',
            'ROS_LOCALHOST_ONLY': '1', 'PATH': '/bin'}
    env = ros_env(base=base)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['ROS_DOMAIN_ID'] == '12' and env['PATH'] == '/bin'
    assert '_ROS_WHEELS_BOOTSTRAP_COMPLETE' not in env and 'ROS_LOCALHOST_ONLY' not in env
    assert ros_env(40, base)['ROS_DOMAIN_ID'] == '40'
    with pytest.raises(ToolsError, match="got ''"):
        ros_env(base={})
    with pytest.raises(ToolsError, match='got 233'):
        ros_env(233, base)


def _cdr(msgtype: str, **fields: Any) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[msgtype](**fields), msgtype))


def test_bag_writer_flush_puts_complete_chunks_on_disk_before_close(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / 'bag')
    conn = bag.add_topic(EXTRA, 'std_msgs/msg/String')
    for k in range(5):
        bag.write(conn, k, _cdr('std_msgs/msg/String', data=f'm{k}'))
    bag.flush()
    mcap_path = tmp_path / 'bag' / 'bag.mcap'
    assert [m.log_time for m in _stream_messages(mcap_path)] == list(range(5))
    bag.write(conn, 5, _cdr('std_msgs/msg/String', data='m5'))
    bag.close()
    bag.close()  # idempotent
    with Reader(tmp_path / 'bag') as reader:
        assert [t for _, t, _ in reader.messages()] == list(range(6))
    with pytest.raises(ToolsError, match='is closed'):
        bag.write(conn, 6, b'')


def test_the_bag_writer_writes_the_bytes_rosbags_own_writer_writes(tmp_path: Path) -> None:
    """Its own write path against ``rosbags.rosbag2.Writer.write``: the same messages (times in
    any order, sizes across the 1 MiB chunk limit, a flush in between) give the same files."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    rng = np.random.default_rng(0)
    topics = list(default_topics())[:6]
    messages = [(int(rng.integers(len(topics))), int(rng.integers(0, 10**12)),
                 rng.bytes(int(rng.integers(0, 4000)))) for _ in range(1500)]
    ours = BagWriter(tmp_path / 'a' / 'bag')
    theirs = Writer(tmp_path / 'b' / 'bag', version=9, storage_plugin=StoragePlugin.MCAP)
    theirs.open()
    conns = [(ours.add_topic(t.name, t.msgtype or ''),
              theirs.add_connection(t.name, t.msgtype or '', typestore=typestore(),
                                    serialization_format='cdr', offered_qos_profiles=[]))
             for t in topics]
    for k, (i, log_time, data) in enumerate(messages):
        ours.write(conns[i][0], log_time, memoryview(data) if k % 2 else data)
        theirs.write(conns[i][1], log_time, data)
        if k == 700:
            ours.flush()
            theirs.storage.close_chunk()  # (what BagWriter.flush does)
    ours.close()
    theirs.close()
    for name in ('bag.mcap', 'metadata.yaml'):
        assert (tmp_path / 'a' / 'bag' / name).read_bytes() == \
            (tmp_path / 'b' / 'bag' / name).read_bytes(), name


def test_an_empty_bag_is_finalised_with_a_zero_start_time(tmp_path: Path) -> None:
    BagWriter(tmp_path / 'bag').close()
    info = bag_metadata(tmp_path / 'bag')
    assert info['message_count'] == 0
    assert info['starting_time']['nanoseconds_since_epoch'] == 0


def test_bag_writer_refuses_existing_paths_and_unknown_types(tmp_path: Path) -> None:
    with pytest.raises(ToolsError, match='exists already'):
        BagWriter(tmp_path)
    bag = BagWriter(tmp_path / 'bag')
    with pytest.raises(ToolsError, match="'my_msgs/msg/Thing'"):
        bag.add_topic('/x', 'my_msgs/msg/Thing')
    bag.add_topic('/x', 'std_msgs/msg/String')
    with pytest.raises(ToolsError, match="'/x' is already"):
        bag.add_topic('/x', 'std_msgs/msg/String')
    bag.close()


# --- child processes --------------------------------------------------------------------------


class _Child:
    """A child process whose stderr (and stdout) lines are collected by a thread."""

    def __init__(self, argv: Sequence[str]) -> None:
        self.lines: list[tuple[float, str]] = []
        self.proc = subprocess.Popen(
            list(argv), env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, start_new_session=True,
        )
        self._thread = threading.Thread(target=self._collect, daemon=True)
        self._thread.start()

    def _collect(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip('\n')))

    def output(self) -> str:
        return '\n'.join(line for _, line in self.lines)

    def wait_for(self, pattern: str, timeout: float = TIMEOUT_S) -> re.Match[str]:
        regex = re.compile(pattern)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for _, line in list(self.lines):
                if match := regex.search(line):
                    return match
            if self.proc.poll() is not None and not self._thread.is_alive():
                break
            time.sleep(0.05)
        raise AssertionError(f'no line matching {pattern!r}; output:\n{self.output()}')

    def stop(self, sig: int = signal.SIGKILL) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait()

    def wait(self) -> int:
        try:
            return self.proc.wait(timeout=TIMEOUT_S)
        finally:
            self._thread.join(timeout=5)


@contextmanager
def _child(argv: Sequence[str]) -> Iterator[_Child]:
    child = _Child(argv)
    try:
        yield child
    finally:
        if child.proc.poll() is None:
            child.proc.kill()
            child.proc.wait(timeout=TIMEOUT_S)


def _talker(*wait_for: str, flags: Sequence[str] = ()) -> list[str]:
    return [sys.executable, str(TALKER), '--duration', '30', *flags, '--wait-for', *wait_for]


def _record(bag: Path, *args: str) -> list[str]:
    return fftsm_argv('record', '--out', str(bag), '--progress-period', '0.3', *args)


def _run_and_signal(bag: Path, sig: int, topics: Sequence[str], wait_for: Sequence[str],
                    flags: Sequence[str] = ()) -> str:
    """Record ``topics`` while the talker publishes; stop with ``sig`` after >= 100 states."""
    with _child(_record(bag, *topics)) as rec:
        rec.wait_for('fftsm record: recording')
        with _child(_talker(*wait_for, flags=flags)):
            rec.wait_for(r'/joint_states=[1-9]\d\d')
            assert rec.stop(sig) == 0, rec.output()
    return rec.output()


# --- reading bags back ------------------------------------------------------------------------


def _stream_messages(path: Path) -> list[Message]:
    """Messages of a possibly unfinished MCAP file, read front to back until it ends."""
    out: list[Message] = []
    with path.open('rb') as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Message):
                    out.append(record)
        except (McapError, EOFError, ValueError):
            pass
    return out


def _check_talker_values(by_topic: dict[str, list[Any]]) -> None:
    states = by_topic[JOINT_STATES]
    commands = by_topic[COMMANDS]
    assert len(states) >= 100
    for k, msg in enumerate(states):  # k from 0, no gaps: reliable and matched before start
        assert (msg['header']['stamp']['sec'], msg['header']['stamp']['nanosec']) == divmod(
            k * 1_000_000, 1_000_000_000)
        assert msg['name'] == JOINT_NAMES
        np.testing.assert_allclose(msg['position'], [k + 0.1 * i for i in range(7)], rtol=0)
        assert msg['velocity'] == (-float(k),) * 7
    assert len(commands) >= len(states) - 1
    for k, msg in enumerate(commands):
        want = () if k % 3 == 0 else tuple(k + 0.25 * i for i in range(7))
        assert msg['data'] == want, k
        assert msg['layout']['dim'] == ()
    assert [m['data'] for m in by_topic[ROBOT_DESCRIPTION]] == [URDF]


@pytest.mark.ros
def test_sigint_finalises_a_bag_that_both_readers_read_identically(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    out = _run_and_signal(bag, signal.SIGINT, EXPLICIT, EXPLICIT)
    assert 'stopped (SIGINT)' in out
    by_topic = check_bag(bag, EXPLICIT)
    _check_talker_values(by_topic)
    extra = [m['data'][0] for m in by_topic[EXTRA]]
    assert extra == [float(k) for k in range(len(extra))]
    offered = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
               for t in bag_metadata(bag)['topics_with_message_count']}
    assert offered[EXTRA][0]['reliability'] == 'best_effort'
    assert offered[JOINT_STATES][0]['reliability'] == 'reliable'
    assert offered[ROBOT_DESCRIPTION][0]['durability'] == 'transient_local'


@pytest.mark.ros
def test_sigterm_finalises_a_bag_of_the_default_topics(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    # /base/odom comes best effort: the recorder's reliable subscription must be re-made, and
    # the talker starts only once it has (so every odometry message is recorded).
    wait_for = (JOINT_STATES, COMMANDS, BASE_ODOM)
    out = _run_and_signal(bag, signal.SIGTERM, (), wait_for, flags=['--odom-best-effort'])
    assert 'stopped (SIGTERM)' in out
    assert '/base/odom: a publisher cannot serve the recording QoS' in out
    by_topic = check_bag(bag, (*wait_for, ROBOT_DESCRIPTION, '/rosout'))
    _check_talker_values(by_topic)
    assert EXTRA not in by_topic
    assert 'talker: publishing' in [m['msg'] for m in by_topic['/rosout']]
    xs = [m['pose']['pose']['position']['x'] for m in by_topic[BASE_ODOM]]
    assert xs == [float(k) for k in range(len(xs))] and len(xs) >= 100


@pytest.mark.ros
def test_a_re_subscribed_topic_is_recorded_by_subscriptions_without_event_handlers(
    tmp_path: Path,
) -> None:
    """The recorder destroys a subscription while its EventsExecutor spins (re-subscribing for
    a best-effort publisher): none of its subscriptions may have middleware event handlers,
    whose queued events crash an executor then (docs/recording.md "Re-subscribing"); they
    are all on the reader node, which no executor spins."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from fftsm_tools.recording.recorder import Recorder

    context = Context()
    rclpy.init(context=context)
    bag = BagWriter(tmp_path / 'bag')
    try:
        recorder = Recorder(bag, (TopicRequest(BASE_ODOM, None),), discovery_period_s=0.05,
                            context=context)
        talker = rclpy.create_node('odom_talker', context=context)
        pub = talker.create_publisher(
            Odometry, BASE_ODOM, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        executor = EventsExecutor(context=context)
        executor.add_node(recorder)
        deadline = time.monotonic() + TIMEOUT_S
        while recorder.counts.get(BASE_ODOM, 0) < 5 and time.monotonic() < deadline:
            pub.publish(Odometry())
            executor.spin_once(timeout_sec=0.01)
            recorder.take_pending()
        assert recorder.counts.get(BASE_ODOM, 0) >= 5, recorder.counts
        subscriptions = list(recorder.reader.subscriptions)
        assert [s.qos_profile.reliability for s in subscriptions
                if s.topic_name == BASE_ODOM] == [ReliabilityPolicy.BEST_EFFORT]
        assert subscriptions and not list(recorder.subscriptions)  # (all on the unspun reader)
        assert {s.topic_name: len(s.event_handlers) for s in subscriptions} == {
            s.topic_name: 0 for s in subscriptions}
        executor.shutdown()
        recorder.destroy_node()
        talker.destroy_node()
    finally:
        bag.close()
        rclpy.try_shutdown(context=context)


@contextmanager
def _recorder_of_clock_and_states(path: Path, steps: int, **recorder_args: Any
                                  ) -> Iterator[Any]:
    """A Recorder of /clock and /joint_states (``use_sim_time``, on a context of its own, its
    bag at ``path``) with ``steps`` pairs already published to it: /clock k ms, then a state
    stamped k ms with positions (k, -k). Within one process Fast DDS delivers at once, so all
    of them wait in its subscriptions. Destroyed, with its bag closed, on exit."""
    import rclpy
    from rclpy.context import Context
    from rosgraph_msgs.msg import Clock as ClockMessage
    from sensor_msgs.msg import JointState

    from fftsm_msgs_py.cdr import JointStateWriter, clock_bytes
    from fftsm_tools.recording.recorder import Recorder

    context = Context()
    rclpy.init(context=context)
    bag = BagWriter(path)
    try:
        recorder = Recorder(bag, (TopicRequest(JOINT_STATES, None), TopicRequest('/clock', None)),
                            use_sim_time=True, context=context, **recorder_args)
        talker = rclpy.create_node('clock_and_states', context=context)
        clock_pub = talker.create_publisher(ClockMessage, '/clock', 10)
        state_pub = talker.create_publisher(JointState, JOINT_STATES, 10)
        deadline = time.monotonic() + TIMEOUT_S
        while (clock_pub.get_subscription_count() < 1 or state_pub.get_subscription_count() < 1
               ) and time.monotonic() < deadline:
            time.sleep(0.01)
        writer = JointStateWriter(JOINT_NAMES[:2], ('position',))
        for k in range(1, steps + 1):
            clock_pub.publish(clock_bytes(k * 1_000_000))
            state_pub.publish(writer.encode(k * 1_000_000, np.array([k, -k], float)))
        yield recorder
        talker.destroy_node()
        recorder.destroy_node()
    finally:
        bag.close()
        rclpy.try_shutdown(context=context)


def _recorded_pairs(path: Path, steps: int) -> list[tuple[int, Any]]:
    """The bag of :func:`_recorder_of_clock_and_states` holds its pairs in the order they were
    published, each state logged at its own clock: its states (log time, message)."""
    rows = [(topic, t, m) for topic, t, _, m in read_rosbags(path)]
    assert [topic for topic, _, _ in rows] == ['/clock', JOINT_STATES] * steps
    states = [(t, m) for topic, t, m in rows if topic == JOINT_STATES]
    assert [t for t, _ in states] == [k * 1_000_000 for k in range(1, steps + 1)]
    return states


@pytest.mark.ros
def test_one_take_writes_every_topic_in_arrival_order_with_the_clock_of_each(
        tmp_path: Path) -> None:
    """take_pending takes what every subscription holds at once; the messages are written in
    the order they arrived, so each joint state published after /clock k is logged at k, as a
    callback per message logged it (the states are stamped with their clock here), and the
    bag keeps the order they were published in. (A budget that cannot run out: the default
    20 ms of writing ran out at the 200th message in a ROS test loop, the test's process
    preempted by normal-priority work; the budget has the test below.)"""
    steps = 100
    with _recorder_of_clock_and_states(tmp_path / 'bag', steps) as recorder:
        deadline = time.monotonic() + TIMEOUT_S
        taken = recorder.take_pending(budget_s=TIMEOUT_S)
        while sum(recorder.counts.values()) < 2 * steps and time.monotonic() < deadline:
            taken = max(taken, recorder.take_pending(budget_s=TIMEOUT_S))
        assert taken == 2 * steps, f'not one batch: the largest take was {taken}'
    states = _recorded_pairs(tmp_path / 'bag', steps)
    assert [m['position'][0] for _, m in states] == [float(k) for k in range(1, steps + 1)]


@pytest.mark.ros
def test_a_take_keeps_to_its_budget_and_the_next_ones_write_the_rest_in_order(
        tmp_path: Path) -> None:
    """A recorder that writes slowly (2 ms a message, the test hook) takes all 60 waiting
    messages at once but writes only what fits in the budget; the following takes write the
    rest, in the order they were published, with the log time of their clock."""
    steps = 30
    with _recorder_of_clock_and_states(tmp_path / 'bag', steps, delay_us=2000) as recorder:
        deadline = time.monotonic() + TIMEOUT_S
        takes = [recorder.take_pending(budget_s=0.01)]
        assert 1 <= takes[0] <= 8, takes  # (10 ms at 2 ms a message, and the one past it)
        while sum(takes) < 2 * steps and time.monotonic() < deadline:
            takes.append(recorder.take_pending(budget_s=0.01))
        assert sum(takes) == 2 * steps and len(takes) >= 2 * steps // 8, takes
    _recorded_pairs(tmp_path / 'bag', steps)


@pytest.mark.ros
def test_the_periodic_status_is_skipped_while_statuses_go_out_more_often(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The status timer's callback publishes (with the publishers counted) only when no status
    has gone out for STATUS_PERIOD_S: on a fake clock, right after a status it publishes
    nothing, a period later it publishes one (the status publisher's calls are counted)."""
    import types

    import rclpy
    from rclpy.context import Context

    from fftsm_tools.recording import recorder as recorder_module

    clock = types.SimpleNamespace(now=100.0)
    monkeypatch.setattr(recorder_module, 'time', types.SimpleNamespace(
        monotonic=lambda: clock.now, time_ns=time.time_ns, sleep=time.sleep))
    context = Context()
    rclpy.init(context=context)
    bag = BagWriter(tmp_path / 'bag')
    try:
        recorder = recorder_module.Recorder(bag, (TopicRequest(JOINT_STATES, None),),
                                            use_sim_time=True, context=context)
        sent: list[bytes] = []
        monkeypatch.setattr(recorder, '_status_pub', types.SimpleNamespace(publish=sent.append))
        recorder.publish_status(count_publishers=False)
        assert len(sent) == 1
        clock.now += recorder_module.STATUS_PERIOD_S / 2
        recorder._publish_counted_status()
        assert len(sent) == 1
        clock.now += recorder_module.STATUS_PERIOD_S
        recorder._publish_counted_status()
        assert len(sent) == 2
        recorder.destroy_node()
    finally:
        bag.close()
        rclpy.try_shutdown(context=context)


@pytest.mark.ros
def test_with_sim_time_the_log_time_follows_clock(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    topics = (JOINT_STATES, '/clock')
    with _child(_record(bag, '--use-sim-time', *topics)) as rec:
        rec.wait_for('fftsm record: recording')
        with _child(_talker(*topics, flags=['--clock'])):
            rec.wait_for(r'/joint_states=[1-9]\d\d')
            assert rec.stop(signal.SIGINT) == 0, rec.output()
    check_bag(bag, topics)
    states = [(t, m) for topic, t, _, m in read_rosbags(bag) if topic == JOINT_STATES]
    # Log time = the latest /clock seen (0 before the first): within a few steps of the stamp.
    late_s = [t * 1e-9 - (m['header']['stamp']['sec'] + m['header']['stamp']['nanosec'] * 1e-9)
              for t, m in states]
    assert max(abs(d) for d in late_s) < 0.5, late_s


@pytest.mark.ros
def test_a_fault_inside_the_recorder_still_leaves_a_finalised_bag(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    topics = (JOINT_STATES, COMMANDS)
    with _child(_record(bag, '--inject-fault-after', '25', *topics)) as rec:
        rec.wait_for('fftsm record: recording')
        with _child(_talker(*topics)):
            code = rec.wait()
    assert code != 0, rec.output()
    assert 'injected recorder fault after 25 messages' in rec.output()
    assert 'bag finalised' in rec.output()
    by_topic = check_bag(bag, topics)
    assert bag_metadata(bag)['message_count'] == 25
    assert sum(len(m) for m in by_topic.values()) == 25


@pytest.mark.ros
def test_kill_9_leaves_the_flushed_chunks_readable(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    with _child(_record(bag, JOINT_STATES)) as rec:
        rec.wait_for('fftsm record: recording')
        with _child(_talker(JOINT_STATES)):
            counted = int(rec.wait_for(r'/joint_states=([1-9]\d\d+)').group(1))
            # The recorder flushes its chunk every second: what it counted is on disk, while
            # it runs, within a few flushes (a loaded machine only makes that later).
            end = time.monotonic() + TIMEOUT_S
            while len(_stream_messages(bag / 'bag.mcap')) < counted:
                assert time.monotonic() < end, f'{counted} counted, not flushed'
                time.sleep(0.2)
            rec.stop(signal.SIGKILL)
    assert not (bag / 'metadata.yaml').exists()
    on_disk = _stream_messages(bag / 'bag.mcap')
    assert len(on_disk) >= counted  # nothing flushed was lost with the kill
    assert all(m.channel_id == on_disk[0].channel_id for m in on_disk)
    stamps = [m.log_time for m in on_disk]
    assert stamps == sorted(stamps)
    first = _read_first_channel(bag / 'bag.mcap')
    assert first is not None and first.topic == JOINT_STATES


def _read_first_channel(path: Path) -> Channel | None:
    with path.open('rb') as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    return record
        except (McapError, EOFError, ValueError):
            pass
    return None


class _Backlog:
    """A recorder's executor and node on a fake clock: ``spin_once`` waits out its timeout
    (the recorder's own events are not modelled), ``take_pending`` takes every message that
    has arrived by then (each take costs ``cost`` s, and the clock runs on meanwhile)."""

    def __init__(self, arrivals: list[float], cost: float = 0.0) -> None:
        self.now = 0.0
        self.arrivals = list(arrivals)
        self.cost = cost
        self.counts = {'/joint_states': 0}

    def monotonic(self) -> float:
        return self.now

    def spin_once(self, timeout_sec: float) -> None:
        self.now += timeout_sec

    def take_pending(self) -> int:
        taken = 0
        while self.arrivals and self.arrivals[0] <= self.now:
            self.now = max(self.now, self.arrivals.pop(0)) + self.cost
            taken += 1
        self.counts['/joint_states'] += taken
        return taken


def _drain(backlog: _Backlog, monkeypatch: pytest.MonkeyPatch) -> None:
    import types

    from fftsm_tools.commands import record as record_cmd

    monkeypatch.setattr(record_cmd, 'time', types.SimpleNamespace(monotonic=backlog.monotonic))
    record_cmd._drain(backlog, backlog)


def test_the_drain_on_stop_takes_a_backlog_that_keeps_arriving(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from fftsm_tools.commands.record import DRAIN_QUIET_S

    # A lagging recorder: 1000 queued messages at 1 ms each, then stragglers 0.2 s apart.
    backlog = _Backlog([0.0] * 1000 + [1.2, 1.4, 1.6], cost=1e-3)
    _drain(backlog, monkeypatch)
    assert backlog.counts['/joint_states'] == 1003
    assert 1.6 + DRAIN_QUIET_S <= backlog.now <= 1.6 + DRAIN_QUIET_S + 0.11


def test_the_drain_stops_after_a_quiet_spell_and_at_its_limit(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from fftsm_tools.commands.record import DRAIN_MAX_S, DRAIN_QUIET_S

    late = _Backlog([0.1, 0.2, 0.2 + DRAIN_QUIET_S + 0.2])  # the last comes after the quiet
    _drain(late, monkeypatch)
    assert late.counts['/joint_states'] == 2 and late.arrivals
    endless = _Backlog([0.05 * k for k in range(1000)])  # a publisher that never stops
    _drain(endless, monkeypatch)
    assert DRAIN_MAX_S <= endless.now <= DRAIN_MAX_S + 0.11
    assert endless.counts['/joint_states'] == pytest.approx(DRAIN_MAX_S / 0.05, abs=2)
