"""New messages spliced into a recorded MCAP file, the others left as they are
(``fftsm bag add-tf``, docs/recording.md).

A rosbags reader and writer take a message at a time through a few Python calls each (tens of
microseconds), and a 5 s lockstep bag holds 60 000 messages. The MCAP file format is simple
enough to do without them: :func:`read_mcap` reads the file once, walks the records of each
chunk with one ``struct`` read per record and keeps where every message is; :func:`write_mcap`
writes every chunk back with the new messages' records inserted after the messages they follow
(the others byte for byte, in their order), and rebuilds what indexes them: the message indexes
after each chunk, the chunk indexes, the statistics, the summary and the footer. Schemas,
channels and metadata records are copied (a metadata record the caller replaces excepted).

It reads the MCAP files that rosbag2 writers write (a header, chunks with their message
indexes, metadata, a summary); unchunked messages and attachments are refused. Chunks come
back uncompressed. CRCs of the written chunks are computed; the data and summary CRCs are 0
(not computed), as rosbags writes them.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fftsm_tools.errors import ToolsError

MAGIC = b'\x89MCAP0\r\n'
Int64 = NDArray[np.int64]

_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_MESSAGE_INDEX, _CHUNK_INDEX, _ATTACHMENT, _STATISTICS = 0x07, 0x08, 0x09, 0x0B
_METADATA, _METADATA_INDEX, _SUMMARY_OFFSET, _DATA_END = 0x0C, 0x0D, 0x0E, 0x0F
#: Records of the summary section (skipped if found among the data: they are rebuilt).
_SUMMARY_ONLY = (_CHUNK_INDEX, 0x0A, _STATISTICS, _METADATA_INDEX, _SUMMARY_OFFSET)
_RECORD = struct.Struct('<BQ')  # opcode, length
_RECORD_CHANNEL = struct.Struct('<BQH')  # and a message's (or channel's) first u16
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log, publish
_CHUNK_HEAD = struct.Struct('<QQQI')  # start, end, uncompressed size, crc
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_MESSAGE_DATA = _MESSAGE_HEAD.size  # a message record's data starts this far into it


@dataclass
class Chunk:
    """One chunk's uncompressed records and where its messages are among them."""

    records: bytes
    start_ns: int  #: the chunk's message start and end times, as written
    end_ns: int
    starts: Int64  #: byte offset of each message record in ``records``, in file order
    ends: Int64  #: and of the byte after it
    channels: Int64  #: each message's channel id
    log_ns: Int64  #: each message's log time


@dataclass
class McapFile:
    """What :func:`write_mcap` needs of an MCAP file to write it back."""

    header: bytes  #: the magic and the header record, as they are
    schemas: dict[int, bytes] = field(default_factory=dict)  #: id -> its record
    channels: dict[int, bytes] = field(default_factory=dict)  #: id -> its record
    topics: dict[str, int] = field(default_factory=dict)  #: topic -> channel id
    chunks: list[Chunk] = field(default_factory=list)
    metadata: list[tuple[str, bytes]] = field(default_factory=list)  #: (name, its record)

    def messages(self, channel: int) -> tuple[list[bytes], Int64, Int64]:
        """The data, log times and file-order positions (among all the messages) of the
        messages of ``channel``."""
        data: list[bytes] = []
        log_ns: list[Int64] = []
        index: list[Int64] = []
        base = 0
        for chunk in self.chunks:
            rows = np.flatnonzero(chunk.channels == channel)
            records = chunk.records
            data.extend(records[a + _MESSAGE_DATA:b] for a, b in
                        zip(chunk.starts[rows].tolist(), chunk.ends[rows].tolist(), strict=True))
            log_ns.append(chunk.log_ns[rows])
            index.append(rows + base)
            base += chunk.starts.size
        empty = np.zeros(0, np.int64)
        return data, np.concatenate([empty, *log_ns]), np.concatenate([empty, *index])

    @property
    def message_count(self) -> int:
        return sum(chunk.starts.size for chunk in self.chunks)


@dataclass(frozen=True)
class Insertion:
    """New messages of one channel: each goes right after the message (of any channel) at
    position ``after`` in file order; -1 puts it before the first message."""

    channel: int
    data: Sequence[bytes]
    log_ns: Int64
    after: Int64


def _string(text: str) -> bytes:
    raw = text.encode('utf-8')
    return _U32.pack(len(raw)) + raw


def _string_map(items: Mapping[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in items.items())
    return _U32.pack(len(body)) + body


def record(opcode: int, body: bytes) -> bytes:
    """One MCAP record: opcode, length, body."""
    return _RECORD.pack(opcode, len(body)) + body


def schema_record(schema_id: int, name: str, encoding: str, data: str) -> bytes:
    raw = data.encode('utf-8')
    return record(_SCHEMA, _U16.pack(schema_id) + _string(name) + _string(encoding)
                  + _U32.pack(len(raw)) + raw)


def channel_record(channel_id: int, schema_id: int, topic: str, encoding: str,
                   metadata: Mapping[str, str]) -> bytes:
    return record(_CHANNEL, _U16.pack(channel_id) + _U16.pack(schema_id) + _string(topic)
                  + _string(encoding) + _string_map(metadata))


def metadata_record(name: str, metadata: Mapping[str, str]) -> bytes:
    return record(_METADATA, _string(name) + _string_map(metadata))


def _read_string(buf: bytes, pos: int, what: str) -> tuple[str, int]:
    if pos + 4 > len(buf):
        raise ToolsError(f'{what}: a string is cut off at byte {pos}')
    (size,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + size
    if end > len(buf):
        raise ToolsError(f'{what}: a string of {size} bytes is cut off at byte {pos}')
    return buf[pos + 4:end].decode('utf-8', errors='replace'), end


def _decompress(compression: str, data: bytes, size: int, what: str) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    raise ToolsError(f'{what}: chunks compressed with {compression!r}; only uncompressed and '
                     'zstd chunks are read')


def _walk(records: bytes, out: McapFile, what: str, pos: int = 0, stop: int | None = None
          ) -> list[tuple[int, int]]:
    """The (offset, channel) of each message among the records of ``records[pos:stop]``; its
    schemas and channels go into ``out``."""
    messages: list[tuple[int, int]] = []
    stop = len(records) if stop is None else stop
    unpack = _RECORD_CHANNEL.unpack_from
    while pos < stop:
        if pos + _RECORD_CHANNEL.size <= stop:
            opcode, length, first = unpack(records, pos)
        elif pos + _RECORD.size <= stop:  # (a record of less than two bytes, at the end)
            (opcode, length), first = _RECORD.unpack_from(records, pos), -1
        else:
            raise ToolsError(f'{what}: a chunk record is cut off at byte {pos}')
        end = pos + 9 + length
        if end > stop:
            raise ToolsError(f'{what}: a chunk record of {length} bytes is cut off')
        if opcode == _MESSAGE:
            messages.append((pos, first))
        elif opcode in (_SCHEMA, _CHANNEL):
            _keep_definition(opcode, first, records[pos:end], out, what)
        pos = end
    return messages


def _u64_at(raw: NDArray[np.uint8], offsets: Int64) -> Int64:
    """The little-endian u64 at each of ``offsets`` in ``raw``."""
    values: Int64 = raw[offsets[:, None] + np.arange(8)].copy().view('<u8').ravel().astype(
        np.int64)
    return values


def _indexed(records: bytes, indexes: Sequence[bytes], out: McapFile, what: str
             ) -> tuple[Int64, Int64] | None:
    """(offset, channel) of the chunk's messages from its message index records, checked
    against the records; the records the indexes do not cover are walked (a chunk's schemas
    and channels). None when the indexes do not account for every message."""
    if not indexes:
        return None
    offsets = np.concatenate([np.frombuffer(body, dtype='<u8', offset=6)[1::2]
                              for body in indexes]).astype(np.int64)
    channels = np.concatenate([np.full((len(body) - 6) // 16, _U16.unpack_from(body)[0])
                               for body in indexes]).astype(np.int64)
    order = np.argsort(offsets, kind='stable')
    offsets, channels = offsets[order], channels[order]
    size = len(records)
    if not offsets.size or offsets[0] < 0 or offsets[-1] + _MESSAGE_DATA > size:
        return None
    raw = np.frombuffer(records, dtype=np.uint8)
    named = raw[offsets + 9].astype(np.int64) | (raw[offsets + 10].astype(np.int64) << 8)
    ends = offsets + 9 + _u64_at(raw, offsets + 1)
    if (raw[offsets] != _MESSAGE).any() or (named != channels).any() or ends[-1] > size \
            or (ends[:-1] > offsets[1:]).any():
        return None
    gaps = np.flatnonzero(ends[:-1] != offsets[1:])
    spans = [(0, int(offsets[0])), *zip(ends[gaps].tolist(), offsets[gaps + 1].tolist(),
                                        strict=True), (int(ends[-1]), size)]
    for start, stop in spans:
        if start < stop and _walk(records, out, what, start, stop):
            return None  # (a message the indexes leave out)
    return offsets, channels


def _chunk(records: bytes, start_ns: int, end_ns: int, indexes: Sequence[bytes],
           out: McapFile, what: str) -> Chunk:
    found = _indexed(records, indexes, out, what)
    if found is None:
        walked = np.array(_walk(records, out, what), dtype=np.int64).reshape(-1, 2)
        found = walked[:, 0], walked[:, 1]
    starts, channels = found
    raw = np.frombuffer(records, dtype=np.uint8)
    ends = starts + 9 + _u64_at(raw, starts + 1)
    return Chunk(records, start_ns, end_ns, starts, ends, channels, _u64_at(raw, starts + 15))


def _keep_definition(opcode: int, key: int, raw: bytes, out: McapFile, what: str) -> None:
    if opcode == _SCHEMA:
        out.schemas.setdefault(key, raw)
        return
    if key not in out.channels:
        topic, _ = _read_string(raw, 9 + 4, what)
        out.channels[key] = raw
        out.topics.setdefault(topic, key)


def read_mcap(path: Path) -> McapFile:
    """The records of the MCAP file at ``path`` that :func:`write_mcap` writes back.

    Raises:
        ToolsError: not MCAP, unfinished (no data end or footer), or records this module
            does not rewrite (unchunked messages, attachments).
    """
    what = repr(str(path))
    try:
        buf = path.read_bytes()
    except OSError as err:
        raise ToolsError(f'cannot read {what}: {err}') from err
    if buf[:len(MAGIC)] != MAGIC:
        raise ToolsError(f'{what} is not an MCAP file (it starts {buf[:8]!r})')
    pos = len(MAGIC)
    out: McapFile | None = None
    chunk: tuple[bytes, int, int] | None = None  # the last chunk, until its indexes are read
    indexes: list[bytes] = []
    while True:
        if pos + 9 > len(buf):
            raise ToolsError(f'{what} is unfinished (no footer: "fftsm bag repair" rebuilds '
                             'it)')
        opcode, length = _RECORD.unpack_from(buf, pos)
        body, end = pos + 9, pos + 9 + length
        if end > len(buf):
            raise ToolsError(f'{what} is unfinished (a record is cut off at byte {pos}: '
                             '"fftsm bag repair" rebuilds it)')
        if opcode == _MESSAGE_INDEX:
            indexes.append(buf[body:end])
            pos = end
            continue
        if chunk is not None and out is not None:
            out.chunks.append(_chunk(*chunk, indexes, out, what))
            chunk, indexes = None, []
        if opcode == _HEADER and out is None:
            out = McapFile(buf[:end])
        elif out is None:
            raise ToolsError(f'{what} has no MCAP header record')
        elif opcode in (_DATA_END, _FOOTER):
            return out
        elif opcode == _CHUNK:
            start_ns, end_ns, size, _ = _CHUNK_HEAD.unpack_from(buf, body)
            compression, at = _read_string(buf, body + _CHUNK_HEAD.size, what)
            (stored,) = _U64.unpack_from(buf, at)
            chunk = (_decompress(compression, buf[at + 8:at + 8 + stored], size, what),
                     start_ns, end_ns)
            indexes = []
        elif opcode in (_SCHEMA, _CHANNEL):
            (key,) = _U16.unpack_from(buf, body)
            _keep_definition(opcode, key, buf[pos:end], out, what)
        elif opcode == _METADATA:
            name, _ = _read_string(buf, body, what)
            out.metadata.append((name, buf[pos:end]))
        elif opcode == _MESSAGE:
            raise ToolsError(f'{what} has messages outside chunks; this rewrites chunked '
                             'MCAP files (as rosbag2 writers write them)')
        elif opcode == _ATTACHMENT:
            raise ToolsError(f'{what} has attachments; this rewrites MCAP files without '
                             'them (as rosbag2 writers write them)')
        elif opcode not in _SUMMARY_ONLY:
            raise ToolsError(f'{what} has a record of opcode {opcode:#04x} at byte {pos} '
                             'that this does not rewrite')
        pos = end


def _chunk_with(chunk: Chunk, points: Int64, pieces: Sequence[bytes], channels: Int64,
                log_ns: Int64) -> tuple[bytes, dict[int, bytes], int, int]:
    """``chunk``'s records with ``pieces`` inserted at byte offsets ``points`` (sorted);
    ``channels`` and ``log_ns`` name each piece's message (channel -1: not a message). Its
    records, message index records by channel, and start and end times."""
    sizes = np.fromiter(map(len, pieces), dtype=np.int64, count=len(pieces))
    before = np.cumsum(sizes) - sizes  # inserted bytes before each piece
    parts: list[bytes] = []
    previous = 0
    records = chunk.records
    for point, piece in zip(points.tolist(), pieces, strict=True):
        parts.append(records[previous:point])
        parts.append(piece)
        previous = point
    parts.append(records[previous:])
    shift = np.concatenate([np.zeros(1, np.int64), np.cumsum(sizes)])[
        np.searchsorted(points, chunk.starts, side='right')]
    is_message = channels >= 0
    offsets = np.concatenate([chunk.starts + shift, (points + before)[is_message]])
    owners = np.concatenate([chunk.channels, channels[is_message]])
    times = np.concatenate([chunk.log_ns, log_ns[is_message]])
    order = np.argsort(offsets, kind='stable')
    offsets, owners, times = offsets[order], owners[order], times[order]
    indexes: dict[int, bytes] = {}
    _, first = np.unique(owners, return_index=True)
    for channel in owners[np.sort(first)].tolist():
        rows = owners == channel
        entries = np.empty((int(rows.sum()), 2), dtype='<u8')
        entries[:, 0], entries[:, 1] = times[rows], offsets[rows]
        body = entries.tobytes()
        indexes[channel] = record(_MESSAGE_INDEX, _U16.pack(channel) + _U32.pack(len(body))
                                  + body)
    if times.size:
        start, end = int(times.min()), int(times.max())
    else:
        start, end = chunk.start_ns, chunk.end_ns
    return b''.join(parts), indexes, start, end


def write_mcap(path: Path, source: McapFile, definitions: Sequence[bytes],
               insertions: Sequence[Insertion], metadata: Mapping[str, Mapping[str, str]]
               ) -> None:
    """Write ``source`` to ``path`` with the messages of ``insertions`` added.

    ``definitions``: new schema and channel records (:func:`schema_record`,
    :func:`channel_record`), written at the start of the first chunk and in the summary.
    ``metadata``: metadata records (name -> entries) that replace those of the same name.
    """
    if not source.chunks:
        raise ToolsError(f'{str(path)!r}: the MCAP file to extend has no chunks')
    schemas, channels = dict(source.schemas), dict(source.channels)
    for raw in definitions:
        opcode, _, key = _RECORD_CHANNEL.unpack_from(raw, 0)
        (schemas if opcode == _SCHEMA else channels)[key] = raw
    bases = np.cumsum([0] + [c.starts.size for c in source.chunks])
    # Every insertion's chunk and byte offset in it, and its record.
    per_chunk: list[list[tuple[Int64, list[bytes], Int64, Int64]]] = [[] for _ in source.chunks]
    for ins in insertions:
        heads = [_MESSAGE_HEAD.pack(_MESSAGE, _MESSAGE_DATA - 9 + len(d), ins.channel, 0, t, t)
                 for d, t in zip(ins.data, ins.log_ns.tolist(), strict=True)]
        pieces = [h + d for h, d in zip(heads, ins.data, strict=True)]
        where = np.searchsorted(bases, ins.after, side='right') - 1
        where = np.clip(where, 0, len(source.chunks) - 1)
        for c in np.unique(where).tolist():
            rows = np.flatnonzero(where == c)
            chunk, k = source.chunks[c], ins.after[rows] - bases[c]
            first = chunk.starts[0] if chunk.starts.size else len(chunk.records)
            points = np.where(k < 0, first, chunk.ends[np.maximum(k, 0)]) if chunk.ends.size \
                else np.full(rows.size, first)
            per_chunk[c].append((points, [pieces[i] for i in rows.tolist()],
                                 np.full(rows.size, ins.channel), ins.log_ns[rows]))
    out: list[bytes] = [source.header]
    offset = len(source.header)
    chunk_indexes: list[bytes] = []
    counts: dict[int, int] = {}
    start_ns, end_ns, total = 2**63 - 1, 0, 0
    for c, chunk in enumerate(source.chunks):
        groups = per_chunk[c]
        if c == 0 and definitions:
            groups = [(np.zeros(len(definitions), np.int64), list(definitions),
                       np.full(len(definitions), -1), np.zeros(len(definitions), np.int64)),
                      *groups]
        points = np.concatenate([np.zeros(0, np.int64), *(g[0] for g in groups)])
        order = np.argsort(points, kind='stable')
        pieces = [p for g in groups for p in g[1]]
        owners = np.concatenate([np.zeros(0, np.int64), *(g[2] for g in groups)])
        times = np.concatenate([np.zeros(0, np.int64), *(g[3] for g in groups)])
        records, indexes, first_ns, last_ns = _chunk_with(
            chunk, points[order], [pieces[i] for i in order.tolist()], owners[order],
            times[order])
        body = (_CHUNK_HEAD.pack(first_ns, last_ns, len(records), zlib.crc32(records))
                + _string('') + _U64.pack(len(records)))
        chunk_record = _RECORD.pack(_CHUNK, len(body) + len(records)) + body
        chunk_start = offset
        out += [chunk_record, records]
        offset += len(chunk_record) + len(records)
        index_offsets = b''
        index_start = offset
        for channel, raw in indexes.items():
            index_offsets += _U16.pack(channel) + _U64.pack(offset)
            out.append(raw)
            offset += len(raw)
            counts[channel] = counts.get(channel, 0) + (len(raw) - 15) // 16
        chunk_indexes.append(record(_CHUNK_INDEX, struct.pack(
            '<QQQQ', first_ns, last_ns, chunk_start, index_start - chunk_start)
            + _U32.pack(len(index_offsets)) + index_offsets + _U64.pack(offset - index_start)
            + _string('') + _U64.pack(len(records)) + _U64.pack(len(records))))
        if indexes:
            start_ns, end_ns = min(start_ns, first_ns), max(end_ns, last_ns)
        total += sum((len(raw) - 15) // 16 for raw in indexes.values())
    metadata_indexes: list[bytes] = []
    replaced = dict(metadata)
    for name, raw in source.metadata:
        if name in replaced:
            raw = metadata_record(name, replaced.pop(name))
        metadata_indexes.append(record(_METADATA_INDEX, _U64.pack(offset)
                                       + _U64.pack(len(raw)) + _string(name)))
        out.append(raw)
        offset += len(raw)
    for name, entries in replaced.items():
        raw = metadata_record(name, entries)
        metadata_indexes.append(record(_METADATA_INDEX, _U64.pack(offset)
                                       + _U64.pack(len(raw)) + _string(name)))
        out.append(raw)
        offset += len(raw)
    data_end = record(_DATA_END, _U32.pack(0))
    out.append(data_end)
    offset += len(data_end)
    if not total:
        start_ns = end_ns = 0
    statistics = record(_STATISTICS, struct.pack(
        '<QHIIII', total, len(schemas), len(channels), 0, len(metadata_indexes),
        len(chunk_indexes)) + _U64.pack(start_ns) + _U64.pack(end_ns)
        + _U32.pack(10 * len(counts))
        + b''.join(_U16.pack(k) + _U64.pack(v) for k, v in sorted(counts.items())))
    summary_start = offset
    groups_out: list[bytes] = []
    for opcode, raws in ((_SCHEMA, [schemas[k] for k in sorted(schemas)]),
                         (_CHANNEL, [channels[k] for k in sorted(channels)]),
                         (_CHUNK_INDEX, chunk_indexes), (_METADATA_INDEX, metadata_indexes),
                         (_STATISTICS, [statistics])):
        if raws:
            size = sum(map(len, raws))
            groups_out.append(record(_SUMMARY_OFFSET, bytes([opcode]) + _U64.pack(offset)
                                     + _U64.pack(size)))
            out += raws
            offset += size
    summary_offset_start = offset
    out += groups_out
    out.append(record(_FOOTER, _U64.pack(summary_start) + _U64.pack(summary_offset_start)
                      + _U32.pack(0)))
    out.append(MAGIC)
    path.write_bytes(b''.join(out))
