"""Reading bags back in tests: rosbags and the independent MCAP reader must agree."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from fftsm_tools.bag import typestore

#: One message as read back: (topic, log time ns, raw CDR bytes, normalised decoded message).
BagMessage = tuple[str, int, bytes, Any]


def bag_metadata(bag: Path) -> dict[str, Any]:
    text = (bag / 'metadata.yaml').read_text(encoding='utf8')
    return yaml.safe_load(text)['rosbag2_bagfile_information']  # type: ignore[no-any-return]


def normal(value: Any) -> Any:
    """A reader-independent form of a decoded message (rosbags and mcap_ros2 objects)."""
    if isinstance(value, (str, bytes, bool, int, float)):
        return value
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


def check_bag(bag: Path, topics: Sequence[str]) -> dict[str, list[Any]]:
    """Both readers agree with each other and with metadata.yaml; returns messages by topic."""
    info = bag_metadata(bag)
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    ours = read_rosbags(bag)
    theirs = read_mcap(bag)
    assert sorted(ours, key=lambda m: (m[1], m[0], m[2])) == sorted(
        theirs, key=lambda m: (m[1], m[0], m[2]))
    by_topic: dict[str, list[Any]] = {}
    for topic, _, _, msg in ours:
        by_topic.setdefault(topic, []).append(msg)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {t: len(m) for t, m in by_topic.items()}
    assert info['message_count'] == len(ours)
    assert set(topics) <= set(counts), counts
    return by_topic
