"""``fftsm_tools.recording.mcap_splice``: messages inserted into an MCAP file, read back with the
independent ``mcap`` reader, in file order and through the summary it rebuilds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from fftsm_tools.errors import ToolsError
from fftsm_tools.recording.mcap_splice import (
    Insertion,
    channel_record,
    read_mcap,
    schema_record,
    write_mcap,
)


def _write(path: Path, rng: np.random.Generator, messages: int, indexed: bool
           ) -> list[tuple[int, int, bytes]]:
    """An MCAP file of two channels (zstd chunks of about 1 kB: several of them), with or
    without message indexes; its (channel, log time, data) in file order."""
    written = []
    with path.open('wb') as f:
        writer = Writer(f, chunk_size=1024, compression=CompressionType.ZSTD,
                        index_types=IndexType.ALL if indexed else IndexType.NONE)
        writer.start('ros2', 'test')
        schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data')
        channels = [writer.register_channel(topic, 'cdr', schema) for topic in ('/a', '/b')]
        for k in range(messages):
            channel = channels[int(rng.integers(2))]
            data = rng.bytes(int(rng.integers(1, 200)))
            writer.add_message(channel, log_time=1000 * k, data=data, publish_time=1000 * k)
            written.append((channel, 1000 * k, data))
        writer.add_metadata('rosbag2', {'serialized_metadata': 'old'})
        writer.finish()
    return written


def _file_order(path: Path) -> list[tuple[int, int, bytes]]:
    with path.open('rb') as f:
        return [(m.channel_id, m.log_time, bytes(m.data))
                for _, _, m in make_reader(f).iter_messages(log_time_order=False)]


@pytest.mark.parametrize('indexed', [True, False])
def test_inserted_messages_follow_theirs_in_file_order_and_in_the_summary(
        tmp_path: Path, indexed: bool) -> None:
    rng = np.random.default_rng(3)
    source_path = tmp_path / 'in.mcap'
    written = _write(source_path, rng, 120, indexed)
    source = read_mcap(source_path)
    assert len(source.chunks) > 3 and source.message_count == len(written)
    assert source.topics == {'/a': 1, '/b': 2}
    data, log_ns, at = source.messages(2)
    assert [(2, int(t), d) for d, t in zip(data, log_ns, strict=True)] == \
        [m for m in written if m[0] == 2]
    assert all(written[i][0] == 2 for i in at)
    after = np.sort(rng.choice(len(written), 30, replace=False))
    new = [rng.bytes(int(rng.integers(1, 50))) for _ in after]
    times = np.array([written[i][1] for i in after])
    definitions = [schema_record(7, 'x/msg/Y', 'ros2msg', 'int32 y'),
                   channel_record(9, 7, '/new', 'cdr', {'offered_qos_profiles': '[]'})]
    out = tmp_path / 'out.mcap'
    write_mcap(out, source, definitions, [Insertion(9, [b'first'], np.array([0]),
                                                    np.array([-1])),
                                          Insertion(9, new, times, after)],
               {'rosbag2': {'serialized_metadata': 'new'}})

    expected: list[tuple[int, int, bytes]] = [(9, 0, b'first')]
    extra = dict(zip(after.tolist(), zip(times.tolist(), new, strict=True), strict=True))
    for i, message in enumerate(written):
        expected.append(message)
        if i in extra:
            expected.append((9, *extra[i]))
    assert _file_order(out) == expected
    with out.open('rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.channel_message_counts == {1: sum(m[0] == 1 for m in written),
                                                             2: sum(m[0] == 2 for m in written),
                                                             9: 31}
        assert summary.channels[9].topic == '/new' and summary.schemas[7].name == 'x/msg/Y'
        in_time_order = [(m.channel_id, m.log_time, bytes(m.data))
                         for _, _, m in reader.iter_messages(log_time_order=True)]
        assert sorted(in_time_order, key=lambda m: m[1]) == in_time_order
        assert sorted(in_time_order) == sorted(expected)
        assert [dict(m.metadata) for m in reader.iter_metadata()] == [
            {'serialized_metadata': 'new'}]


def test_files_it_cannot_rewrite_are_refused_with_the_reason(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    path = tmp_path / 'in.mcap'
    _write(path, rng, 20, True)
    whole = path.read_bytes()
    path.write_bytes(whole[:len(whole) // 2])
    with pytest.raises(ToolsError, match='unfinished'):
        read_mcap(path)
    path.write_bytes(b'not mcap at all')
    with pytest.raises(ToolsError, match='is not an MCAP file'):
        read_mcap(path)
    with path.open('wb') as f:
        writer = Writer(f)
        writer.start('ros2', 'test')
        writer.add_attachment(0, 0, 'a', 'text/plain', b'x')
        writer.finish()
    with pytest.raises(ToolsError, match='has attachments'):
        read_mcap(path)
