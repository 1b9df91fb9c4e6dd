"""Reading bags back in tests: rosbags and the independent MCAP reader must agree."""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from fftsm_msgs_py.contract import CLOCK
from fftsm_tools.recording.bag import typestore

#: One message as read back: (topic, log time ns, raw CDR bytes, normalised decoded message).
BagMessage = tuple[str, int, bytes, Any]


def bag_metadata(bag: Path) -> dict[str, Any]:
    text = (bag / 'metadata.yaml').read_text(encoding='utf8')
    return yaml.safe_load(text)['rosbag2_bagfile_information']  # type: ignore[no-any-return]


def normal(value: Any) -> Any:
    """A reader-independent form of a decoded message (rosbags and mcap_ros2 objects)."""
    if isinstance(value, (str, bool, int, float)):
        return value
    if isinstance(value, bytes):  # (mcap_ros2's uint8[]: rosbags gives an array of them)
        return tuple(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(normal(v) for v in value)
    if dataclasses.is_dataclass(value):  # rosbags: fields, then constants (upper case)
        fields = [f.name for f in dataclasses.fields(value)
                  if f.name != '__msgtype__' and not f.name.isupper()]
    else:  # mcap_ros2
        fields = list(value.__slots__)
    return {f: normal(getattr(value, f)) for f in fields}


def read_rosbags(bag: Path) -> list[BagMessage]:
    store = typestore()
    with Reader(bag) as reader:
        return [(c.topic, t, bytes(raw), normal(store.deserialize_cdr(raw, c.msgtype)))
                for c, t, raw in reader.messages()]


def read_mcap(bag: Path) -> list[BagMessage]:
    (path,) = bag.glob('*.mcap')
    with path.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(ch.topic, m.log_time, bytes(m.data), normal(d))
                for _, ch, m, d in reader.iter_decoded_messages(log_time_order=True)]


def _readers_differ(ours: list[BagMessage], theirs: list[BagMessage]) -> str:
    """Where rosbags' reading and the mcap reader's differ: the messages only one of them has
    (topic, log time, size), or the first message both have but decode differently."""
    def keys(messages: list[BagMessage]) -> Counter[tuple[str, int, bytes]]:
        return Counter((topic, t, raw) for topic, t, raw, _ in messages)
    only_ours, only_theirs = keys(ours) - keys(theirs), keys(theirs) - keys(ours)
    if only_ours or only_theirs:
        def show(extra: Counter[tuple[str, int, bytes]]) -> list[tuple[str, int, int]]:
            return [(topic, t, len(raw)) for topic, t, raw in sorted(extra)[:5]]
        return (f'{len(ours)} messages read by rosbags, {len(theirs)} by mcap; only rosbags: '
                f'{show(only_ours)}; only mcap: {show(only_theirs)}')
    for mine, other in zip(ours, theirs, strict=True):
        if mine != other:
            return f'decoded differently: {mine[0]} at {mine[1]}: {mine[3]!r} != {other[3]!r}'
    return 'the same messages'


def check_bag(bag: Path, topics: Sequence[str]) -> dict[str, list[Any]]:
    """Both readers agree with each other and with metadata.yaml; returns messages by topic."""
    info = bag_metadata(bag)
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    ours = read_rosbags(bag)
    theirs = read_mcap(bag)
    mine = sorted(ours, key=lambda m: (m[1], m[0], m[2]))
    other = sorted(theirs, key=lambda m: (m[1], m[0], m[2]))
    assert mine == other, _readers_differ(mine, other)
    by_topic: dict[str, list[Any]] = {}
    for topic, _, _, msg in ours:
        by_topic.setdefault(topic, []).append(msg)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {t: len(m) for t, m in by_topic.items()}
    assert info['message_count'] == len(ours)
    assert set(topics) <= set(counts), counts
    return by_topic


def once_per_stamp(states: Sequence[tuple[Any, ...]]
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """``(stamp_ns, position, velocity)`` of joint states in bag order -> the stamps, the
    positions in stamp order with one row a stamp, and how many repeats were dropped.

    In lockstep the simulator re-sends a state that goes unanswered for `lockstep_timeout`
    (the controller was slow, or had not matched yet: docs/faults.md), and a recorder writes
    what was on the wire, so a bag may hold a state twice. A repeat must be the same state bit
    for bit; anything else fails here."""
    first: dict[int, tuple[Any, Any]] = {}
    for stamp, position, velocity in states:
        if stamp in first:
            np.testing.assert_array_equal(position, first[stamp][0], err_msg=f'at {stamp} ns')
            np.testing.assert_array_equal(velocity, first[stamp][1], err_msg=f'at {stamp} ns')
        else:
            first[int(stamp)] = (position, velocity)
    stamps = np.array(sorted(first), dtype=np.int64)
    positions = np.array([first[s][0] for s in stamps.tolist()])
    return stamps, positions, len(states) - len(first)


def joint_states_of(bag: Path, fields: tuple[str, ...] = ('position', 'velocity')
                    ) -> list[tuple[Any, ...]]:
    """``(stamp_ns, *fields)`` of a bag's /joint_states, in bag order (by default
    ``(stamp_ns, position, velocity)``)."""
    return [(m['header']['stamp']['sec'] * 10**9 + m['header']['stamp']['nanosec'],
             *(m[f] for f in fields))
            for topic, _, _, m in read_rosbags(bag) if topic == '/joint_states']


def distinct_stamps(bag: Path, topic: str) -> int:
    """Distinct stamps of a stamped topic or of /clock (a lockstep re-send repeats a state and
    its /clock)."""
    store = typestore()
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        stamps = set()
        for conn, _, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.clock if topic == CLOCK else msg.header.stamp
            stamps.add((stamp.sec, stamp.nanosec))
    return len(stamps)
