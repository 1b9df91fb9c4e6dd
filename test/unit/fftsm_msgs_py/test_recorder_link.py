"""The recorder's lockstep flow control (fftsm_msgs_py.recorder_link) at fixed times: the status
bytes against the rosbags (de)serializer, and the gate's decisions step by step."""

from __future__ import annotations

import numpy as np
import pytest

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.recorder_link import (
    RECORDER_STATUS_TYPE,
    UNKNOWN_NODE_NAME,
    RecorderGate,
    TopicProgress,
    recorders_in_sight,
    status_bytes,
    status_from_bytes,
    unmatched_topics,
)
from fftsm_tools.recording.bag import typestore

A, B = '/joint_states', '/clock'


def test_status_bytes_are_the_diagnostic_status_rosbags_reads_and_writes() -> None:
    store = typestore()
    progress = {A: TopicProgress(1501, 1), '/controller_node/e1': TopicProgress(0, 0)}
    msg = store.deserialize_cdr(status_bytes('/fftsm_recorder', progress), RECORDER_STATUS_TYPE)
    assert (msg.level, msg.name, msg.hardware_id) == (0, '/fftsm_recorder', 'fftsm_recorder')
    assert [(kv.key, kv.value) for kv in msg.values] == [(A, '1501 1'),
                                                        ('/controller_node/e1', '0 0')]
    kv = store.types['diagnostic_msgs/msg/KeyValue']
    other = store.types[RECORDER_STATUS_TYPE](
        level=1, name='rec', message='x', hardware_id='h',
        values=[kv(key=B, value='7 2'), kv(key=A, value='3 1')])
    raw = bytes(store.serialize_cdr(other, RECORDER_STATUS_TYPE))
    assert status_from_bytes(raw) == {B: TopicProgress(7, 2), A: TopicProgress(3, 1)}


@pytest.mark.parametrize('cut', [3, 5, 12, 30])
def test_a_truncated_or_malformed_status_is_refused(cut: int) -> None:
    raw = status_bytes('rec', {A: TopicProgress(1, 1)})
    with pytest.raises(InterfaceError, match='recorder status'):
        status_from_bytes(raw[:cut])
    bad = status_bytes('rec', {A: TopicProgress(1, 1)}).replace(b'1 1', b'one')
    with pytest.raises(InterfaceError, match=r'/joint_states: expected "<recorded> <matched>"'):
        status_from_bytes(bad)


def test_unmatched_topics_are_those_with_fewer_matches_than_the_graph_shows() -> None:
    progress = {A: TopicProgress(0, 1), B: TopicProgress(0, 0), '/x': TopicProgress(0, 2)}
    graph = {A: 1, B: 1, '/x': 3}
    assert unmatched_topics(progress, graph.__getitem__) == [B, '/x']
    graph = {A: 1, B: 0, '/x': 2}
    assert unmatched_topics(progress, graph.__getitem__) == []


def test_a_recorder_is_in_sight_by_its_status_or_by_its_reader_node() -> None:
    assert recorders_in_sight(0, ['controller_node']) == 0
    # The reader of the recorder (default name) seen before its status writer.
    assert recorders_in_sight(0, ['controller_node', 'fftsm_recorder_reader']) == 1
    assert recorders_in_sight(1, ['controller_node']) == 1  # (its status, not its reader yet)
    assert recorders_in_sight(1, ['a_recorder_reader', 'fftsm_recorder_reader']) == 2
    assert recorders_in_sight(0, ['joint_reader', 'recorder']) == 0  # (not a recorder's)
    # A subscriber matched before the graph knows its node's name may be the recorder's reader.
    assert recorders_in_sight(0, ['controller_node', UNKNOWN_NODE_NAME]) == 1
    # (rclpy gives a new string each time, equal to the name, not the constant itself; a
    # name that sorts before it is not one)
    assert recorders_in_sight(0, [UNKNOWN_NODE_NAME.encode().decode()]) == 1
    assert recorders_in_sight(0, ['A_viewer', '_NODE_NAME_A', '0_probe']) == 0


def test_the_unknown_node_name_is_the_one_the_ros_graph_gives() -> None:
    """rmw_dds_common's graph cache names an endpoint of a node it does not know yet so."""
    import os
    import sys
    from pathlib import Path

    folders = [Path(sys.prefix) / 'lib',
               *(Path(d) for d in os.environ.get('LD_LIBRARY_PATH', '').split(':') if d)]
    libraries = [f / 'librmw_dds_common.so' for f in folders
                 if (f / 'librmw_dds_common.so').is_file()]
    if not libraries:
        pytest.skip('librmw_dds_common.so not found on this install')
    assert UNKNOWN_NODE_NAME.encode() + b'\0' in libraries[0].read_bytes()


def _publish(gate: RecorderGate, topic: str, n: int) -> None:
    for _ in range(n):
        gate.published(topic)


def test_the_gate_closes_at_window_messages_behind_and_opens_as_the_recorder_catches_up(
        ) -> None:
    gate = RecorderGate((A, B), window=3)
    _publish(gate, A, 5)
    assert not gate.blocked(0.0)  # no recorder status yet: nothing to wait for
    gate.on_status({A: TopicProgress(5, 1), B: TopicProgress(0, 1)}, 0.0)
    assert gate.engaged and gate.lag() == {A: 0, B: 0}
    _publish(gate, A, 2)
    assert not gate.blocked(0.1)  # 2 behind
    gate.published(A)
    assert gate.blocked(0.2)  # 3 behind: the next one would be the 4th outstanding
    gate.on_status({A: TopicProgress(6, 1)}, 0.3)
    assert gate.lag() == {A: 2, B: 0} and not gate.blocked(0.3)
    _publish(gate, B, 3)
    assert gate.blocked(0.4)  # any one gated topic closes it


def test_messages_published_before_the_writer_matched_a_reader_are_not_waited_for() -> None:
    """The CI case: the recorder's status reports the topic (its reader exists) while the
    node's writer has not matched it yet, so those first messages reach no one."""
    readers = [0]
    queried: list[int] = []

    def subscribers() -> int:
        queried.append(readers[0])
        return readers[0]

    gate = RecorderGate((A, B), window=3)
    gate.watch(A, subscribers)
    gate.on_status({A: TopicProgress(0, 1), B: TopicProgress(0, 1)}, 0.0)
    _publish(gate, A, 8)  # before the match: lost for any recorder, not owed
    assert gate.lag() == {A: 0, B: 0} and not gate.blocked(0.0)
    readers[0] = 1
    _publish(gate, A, 3)  # matched: these are owed
    assert gate.lag() == {A: 3, B: 0} and gate.blocked(0.1)
    assert len(queried) == 9  # asked until the first matched publication, never after
    readers[0] = 0  # (a reader leaving later changes nothing: reached once, counted on)
    gate.published(A)
    assert gate.lag()[A] == 4
    _publish(gate, B, 3)  # an unwatched topic counts every message
    assert gate.lag()[B] == 3


def test_only_the_topics_the_recorder_reports_are_gated() -> None:
    gate = RecorderGate((A, B), window=2)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    _publish(gate, B, 10)
    assert not gate.blocked(0.0)
    gate.published(A)
    gate.published(A)
    assert gate.blocked(0.0)


def test_a_late_recorder_is_gated_from_where_it_stands() -> None:
    gate = RecorderGate((A,), window=3)
    _publish(gate, A, 1000)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)  # joined after 1000 messages
    assert gate.lag() == {A: 0} and not gate.blocked(0.0)
    _publish(gate, A, 3)
    assert gate.blocked(0.0)
    # In time (at most window behind at its first status) it is waited for from the start.
    gate = RecorderGate((A,), window=3)
    _publish(gate, A, 3)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    assert gate.lag() == {A: 3} and gate.blocked(0.0)


def test_the_gate_tells_the_log_of_a_recorder_that_joined_behind_and_of_one_gone() -> None:
    gate = RecorderGate((A, B), window=3)
    _publish(gate, A, 10)
    _publish(gate, B, 2)
    gate.on_status({A: TopicProgress(4, 1), B: TopicProgress(0, 1)}, 0.0)
    news = gate.news()
    # A: 6 behind, past the window, forgiven; B: 2, within it, waited for (not news).
    assert len(news) == 1 and "{'/joint_states': 6}" in news[0], news
    assert gate.news() == []  # (told once)
    gate.lost()
    news = gate.news()
    assert len(news) == 1 and 'gone' in news[0]
    gate.lost()  # (not engaged any more: nothing new)
    gate.on_status({A: TopicProgress(10, 1), B: TopicProgress(2, 1)}, 1.0)
    assert gate.news() == []  # engaged again, nothing behind
    # In time, nothing is news.
    gate = RecorderGate((A,), window=3)
    _publish(gate, A, 3)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    assert gate.news() == []


def test_a_stalled_recorder_is_given_up_after_the_timeout_and_a_lost_one_at_once() -> None:
    gate = RecorderGate((A,), window=1, stall_timeout_s=5.0)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    gate.published(A)
    assert gate.blocked(1.0) and gate.blocked(6.0)  # closed since 1.0 s: not yet 5 s
    assert gate.stall_warning() is None
    assert not gate.blocked(6.01) and gate.stalls == 1 and gate.given_up
    warning = gate.stall_warning()
    assert warning is not None and 'not caught up for 5 s' in warning
    assert gate.stall_warning() is None  # once per give-up
    assert gate.news() == []  # (a give-up is the stall warning's, not "gone")
    gate.on_status({A: TopicProgress(0, 1)}, 7.0)  # a given-up recorder is not waited for
    _publish(gate, A, 5)
    assert not gate.blocked(7.0)

    gate = RecorderGate((A,), window=1)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    gate.published(A)
    assert gate.blocked(0.0)
    gate.lost()
    assert not gate.blocked(0.0) and not gate.engaged and gate.stalls == 0


def test_window_zero_never_waits_and_a_negative_window_is_refused() -> None:
    gate = RecorderGate((A,), window=0)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    _publish(gate, A, 100)
    assert not gate.engaged and not gate.blocked(0.0) and gate.quiet_for(9.0) == 0.0
    with pytest.raises(InterfaceError, match='recorder window must be >= 0'):
        RecorderGate((A,), window=-1)


def test_quiet_for_is_the_time_since_the_latest_status() -> None:
    gate = RecorderGate((A,), window=2)
    assert gate.quiet_for(3.0) == 0.0
    gate.on_status({A: TopicProgress(0, 1)}, 1.0)
    assert gate.quiet_for(1.25) == pytest.approx(0.25)


def test_status_bytes_feed_the_gate_and_malformed_ones_are_ignored_with_the_reason() -> None:
    gate = RecorderGate((A,), window=2)
    progress = gate.on_status_bytes(status_bytes('rec', {A: TopicProgress(4, 1)}), 1.0)
    assert progress == {A: TopicProgress(4, 1)} and gate.engaged
    reason = gate.on_status_bytes(b'\x00\x01\x00\x00\x00', 2.0)
    assert isinstance(reason, str) and 'recorder status' in reason
    assert gate.last_status_s == 1.0  # the malformed one changed nothing


def test_more_than_window_behind_is_still_blocked() -> None:
    gate = RecorderGate((A,), window=3)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    _publish(gate, A, 5)
    assert gate.lag() == {A: 5} and gate.blocked(0.1)


def test_a_recorder_exactly_window_behind_at_its_first_status_is_waited_for() -> None:
    """Only a recorder *more* than window behind is gated from where it stands."""
    gate = RecorderGate((A,), window=3)
    _publish(gate, A, 3)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    assert gate.lag() == {A: 3} and gate.blocked(0.1)


def test_a_topic_first_reported_later_is_counted_from_zero() -> None:
    gate = RecorderGate((A, B), window=5)
    _publish(gate, B, 2)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)  # B not recorded yet
    gate.on_status({A: TopicProgress(0, 1), B: TopicProgress(1, 1)}, 0.1)
    assert gate.lag() == {A: 0, B: 1}


def test_a_closed_gate_holds_until_the_stall_timeout_not_before() -> None:
    gate = RecorderGate((A,), window=1, stall_timeout_s=5.0)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    gate.published(A)
    assert gate.blocked(10.0)  # closes now
    assert gate.blocked(11.0) and gate.blocked(15.0)  # 5 s closed: not beyond
    assert not gate.given_up
    assert not gate.blocked(15.5) and gate.given_up and gate.stalls == 1


def test_quiet_for_counts_from_the_latest_status_and_is_zero_once_lost() -> None:
    gate = RecorderGate((A,), window=2)
    gate.on_status({A: TopicProgress(0, 1)}, 100.0)
    assert gate.quiet_for(250.0) == 150.0
    gate.lost()
    assert gate.quiet_for(300.0) == 0.0


def test_a_recorder_that_matched_more_publishers_than_seen_is_not_unmatched() -> None:
    progress = {A: TopicProgress(0, 3), B: TopicProgress(0, 1)}
    assert unmatched_topics(progress, lambda topic: 2) == [B]


def test_a_recorder_less_than_window_behind_at_its_first_status_keeps_its_lag() -> None:
    gate = RecorderGate((A,), window=3)
    _publish(gate, A, 2)
    gate.on_status({A: TopicProgress(0, 1)}, 0.0)
    assert gate.lag() == {A: 2} and not gate.blocked(0.1)
    gate.published(A)
    assert gate.blocked(0.2)


def test_the_fast_status_reader_agrees_with_the_checked_one_on_every_cut_and_flip() -> None:
    from fftsm_msgs_py.recorder_link import _status_checked

    rng = np.random.default_rng(0)
    progress = {f'/t{"x" * k}': TopicProgress(int(rng.integers(0, 10**6)), k % 3)
                for k in range(9)}
    raw = status_bytes('/fftsm_recorder', progress)
    assert status_from_bytes(raw) == _status_checked(raw) == progress
    for cut in range(len(raw)):
        variants = [raw[:cut], raw[:cut] + bytes([raw[cut] ^ (1 << int(rng.integers(8)))])
                    + raw[cut + 1:]]
        for data in variants:
            try:
                want: dict[str, TopicProgress] | str = _status_checked(data)
            except InterfaceError as err:
                want = str(err)
            try:
                got: dict[str, TopicProgress] | str = status_from_bytes(data)
            except InterfaceError as err:
                got = str(err)
            assert got == want, (cut, data)
