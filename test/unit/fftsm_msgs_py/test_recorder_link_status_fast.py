"""The recorder status's one-pass reader reads every well-formed status itself.

``status_from_bytes`` tries ``_status_fast`` and falls back to the checked reader: a fast
reader that gives up on a well-formed message still answers right, only slowly (both
lockstep nodes read every status). Here the fast reader alone must give back what rosbags'
serializer wrote (an encoder independent of fftsm's), for names, topics and counts of every
length modulo 4, so that every string starts at each alignment.
config/mutation/watchdogs.toml runs these.
"""

from __future__ import annotations

import itertools

import pytest

from fftsm_msgs_py.errors import InterfaceError
from fftsm_msgs_py.recorder_link import (
    RECORDER_STATUS_TYPE,
    TopicProgress,
    _status_fast,
    status_bytes,
    status_from_bytes,
)
from fftsm_tools.recording.bag import typestore


def rosbags_status(name: str, message: str, hardware: str,
                   values: list[tuple[str, str]]) -> bytes:
    store = typestore()
    kv = store.types['diagnostic_msgs/msg/KeyValue']
    msg = store.types[RECORDER_STATUS_TYPE](
        level=0, name=name, message=message, hardware_id=hardware,
        values=[kv(key=k, value=v) for k, v in values])
    return bytes(store.serialize_cdr(msg, RECORDER_STATUS_TYPE))


@pytest.mark.parametrize('lengths', list(itertools.product(range(1, 5), range(1, 5))))
def test_the_fast_reader_reads_a_well_formed_status_at_every_alignment(
        lengths: tuple[int, int]) -> None:
    a, b = lengths
    values = {f'/{"t" * (a + k)}': TopicProgress(10 ** (b + k) + k, k) for k in range(4)}
    raw = rosbags_status('r' * a, 'm' * b, 'h' * (a + b),
                         [(k, f'{p.recorded} {p.matched}') for k, p in values.items()])
    assert _status_fast(raw) == values
    assert _status_fast(status_bytes('/' + 'r' * (a + b), values)) == values


def test_the_fast_reader_reads_a_status_without_topics_and_refuses_none_well_formed() -> None:
    assert _status_fast(rosbags_status('rec', 'recording', 'fftsm_recorder', [])) == {}
    assert _status_fast(status_bytes('/fftsm_recorder', {})) == {}
    one = {'/clock': TopicProgress(1501, 2)}
    assert _status_fast(status_bytes('/fftsm_recorder', one)) == one


def test_the_fast_reader_reads_empty_names_and_messages() -> None:
    values = {'/clock': TopicProgress(3, 1)}
    for name, message, hardware in (('', 'm', 'h'), ('r', '', 'h'), ('r', 'm', ''),
                                    ('', '', '')):
        raw = rosbags_status(name, message, hardware, [('/clock', '3 1')])
        assert _status_fast(raw) == values, (name, message, hardware)


def test_a_header_string_of_length_zero_is_refused_by_both_readers() -> None:
    # A CDR string's length counts its NUL: 0 is malformed. The name's 1 (its NUL alone) and
    # padding replaced by a 0 length: what follows stays aligned and well-formed.
    raw = rosbags_status('', 'm', 'h', [('/clock', '3 1')])
    assert raw[8:16] == b'\x01\x00\x00\x00\x00\x00\x00\x00'
    bad = raw[:8] + b'\x00\x00\x00\x00' + raw[16:]
    assert _status_fast(bad) is None
    with pytest.raises(InterfaceError, match='recorder status'):
        status_from_bytes(bad)


def test_a_key_of_length_zero_is_refused_by_both_readers() -> None:
    raw = rosbags_status('', '', '', [('', '3 1')])
    assert raw[32:44] == b'\x01\x00\x00\x00' + b'\x01\x00\x00\x00\x00\x00\x00\x00'
    bad = raw[:36] + b'\x00\x00\x00\x00' + raw[44:]
    assert _status_fast(bad) is None
    with pytest.raises(InterfaceError, match='recorder status'):
        status_from_bytes(bad)


@pytest.mark.parametrize('head', [b'\x00\x00', b'\x00\x02', b'\x01\x01'])
def test_a_status_in_another_encapsulation_is_refused_by_both_readers(head: bytes) -> None:
    raw = status_bytes('/fftsm_recorder', {'/clock': TopicProgress(3, 1)})
    bad = head + raw[2:]
    assert _status_fast(bad) is None
    with pytest.raises(InterfaceError, match='not little-endian plain CDR'):
        status_from_bytes(bad)
