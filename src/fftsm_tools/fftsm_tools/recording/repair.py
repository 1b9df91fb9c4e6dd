"""Repair a rosbag2 MCAP bag whose recorder died (``kill -9``, power loss): ``fftsm bag repair``.

A recorder killed mid-run leaves an MCAP file without summary and footer, possibly ending in a
half-written record, and no ``metadata.yaml``. The recorder flushes a complete chunk at least
once a second (:meth:`fftsm_tools.recording.bag.BagWriter.flush`), so everything but the last
second or so is on disk in whole records. Repair:

1. walks the file's top-level record framing (opcode, u64 length) and keeps the prefix made of
   whole records; the first record cut off (or unreadable) ends the scan, and everything from
   there on is the loss;
2. reads the schemas, channels and messages of that prefix (records inside chunks included) with
   the ``mcap`` library's record parsers;
3. writes a new, complete bag with the same writer as the recorder (:class:`BagWriter`: MCAP
   summary and footer, ``metadata.yaml`` version 9 with per-topic counts, start time, duration
   and the offered QoS profiles stored in each channel's metadata), in a scratch directory;
4. keeps the original as ``<name>.mcap.orig`` (and ``metadata.yaml.orig`` if there was one) and
   moves the new files into place.

A bag that is already complete (footer and ``metadata.yaml``) is left as it is.
"""

from __future__ import annotations

import io
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from rosbags.interfaces import Connection, Qos

from fftsm_tools.errors import ToolsError
from fftsm_tools.recording.bag import SERIALIZATION_FORMAT, BagWriter, known_type

MAGIC = b'\x89MCAP0\r\n'
METADATA = 'metadata.yaml'
ORIGINAL_SUFFIX = '.orig'
_SCRATCH = '.fftsm-repair'
_OPCODE_FOOTER = 0x02
_RECORD_HEADER = 9  # opcode (1 byte) + length (8 bytes)


class RecoveredMessage(NamedTuple):
    channel_id: int
    log_time_ns: int
    data: bytes


@dataclass
class Recovered:
    """What the whole records of an MCAP file hold."""

    schemas: dict[int, tuple[str, str]] = field(default_factory=dict)  # id -> (name, encoding)
    channels: dict[int, tuple[str, int, str, dict[str, str]]] = field(default_factory=dict)
    messages: list[RecoveredMessage] = field(default_factory=list)
    kept_bytes: int = 0  # length of the prefix made of whole, readable records
    total_bytes: int = 0
    complete: bool = False  # the file ends with a footer and the closing magic
    stop: str = ''  # why the scan ended


class RepairResult(NamedTuple):
    path: Path  # the bag directory
    repaired: bool  # False: the bag was complete, nothing was changed
    counts: Mapping[str, int]  # messages per topic in the bag now
    kept_bytes: int  # bytes of the original in whole records
    total_bytes: int  # bytes of the original
    stop: str  # why the scan of the original ended
    original: Path | None  # where the original MCAP file was kept
    skipped: tuple[str, ...]  # topics left out, with the reason


def _parse_record(opcode: int, body: bytes, out: Recovered) -> None:
    """Add the schemas, channels and messages of one whole top-level record to ``out``."""
    from mcap.data_stream import ReadDataStream
    from mcap.opcode import Opcode
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import breakup_chunk

    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.CHUNK:
        records = breakup_chunk(Chunk.read(stream), validate_crc=True)
    elif opcode == Opcode.SCHEMA:
        records = [Schema.read(stream)]
    elif opcode == Opcode.CHANNEL:
        records = [Channel.read(stream)]
    elif opcode == Opcode.MESSAGE:
        records = [Message.read(stream, len(body))]
    else:
        return  # indexes, statistics, metadata: rebuilt by the writer
    for record in records:  # parsed in full before any is taken
        if isinstance(record, Schema) and record.id not in out.schemas:
            out.schemas[record.id] = (record.name, record.encoding)
        elif isinstance(record, Channel) and record.id not in out.channels:
            out.channels[record.id] = (record.topic, record.schema_id, record.message_encoding,
                                       dict(record.metadata))
        elif isinstance(record, Message):
            out.messages.append(RecoveredMessage(record.channel_id, record.log_time,
                                                 bytes(record.data)))


def scan_mcap(path: Path) -> Recovered:
    """The records of an MCAP file up to the first one that is cut off or unreadable.

    Raises:
        ToolsError: the file cannot be read or does not start with the MCAP magic.
    """
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ToolsError(f'cannot read {str(path)!r}: {err}') from err
    if not data.startswith(MAGIC):
        raise ToolsError(f'{str(path)!r} is not an MCAP file: it starts {data[:8]!r}')
    out = Recovered(total_bytes=len(data))
    pos = len(MAGIC)
    while True:
        out.kept_bytes = pos
        if pos == len(data):
            out.stop = f'end of file at byte {pos} (no footer)'
            return out
        if len(data) - pos < _RECORD_HEADER:
            out.stop = f'a record header cut off at byte {pos} of {len(data)}'
            return out
        opcode = data[pos]
        length = int.from_bytes(data[pos + 1:pos + _RECORD_HEADER], 'little')
        end = pos + _RECORD_HEADER + length
        if end > len(data):
            out.stop = (f'a record (opcode 0x{opcode:02x}, {length} bytes) cut off at byte '
                        f'{pos} of {len(data)}')
            return out
        try:
            _parse_record(opcode, data[pos + _RECORD_HEADER:end], out)
        except Exception as err:  # any parser failure means: this record is damaged
            out.stop = (f'an unreadable record (opcode 0x{opcode:02x}) at byte {pos}: '
                        f'{type(err).__name__}: {err}')
            return out
        pos = end
        if opcode == _OPCODE_FOOTER:
            out.kept_bytes = pos
            out.complete = data[pos:] == MAGIC
            out.stop = 'footer' if out.complete else f'footer, then {len(data) - pos} bytes'
            return out


def _offered_qos(metadata: Mapping[str, str]) -> tuple[list[Qos], str]:
    """The offered QoS profiles stored in a channel's metadata, and a note if unreadable."""
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.metadata import parse_qos

    text = metadata.get('offered_qos_profiles', '')
    try:
        return list(parse_qos(text)), ''
    except (ReaderError, KeyError, TypeError, ValueError) as err:
        return [], f'offered QoS not recoverable ({err})'


def _mcap_file(path: Path) -> Path:
    if not path.is_dir():
        raise ToolsError(f'{str(path)!r} is not a bag directory')
    files = sorted(path.glob('*.mcap'))
    if not files:
        kept = sorted(path.glob(f'*.mcap{ORIGINAL_SUFFIX}'))
        hint = (f'; it holds {kept[0].name}: repaired already?' if kept else
                ' (fftsm bag repair handles rosbag2 MCAP bags)')
        raise ToolsError(f'{str(path)!r} is not an MCAP bag: no .mcap file in it{hint}')
    if len(files) > 1:
        raise ToolsError(f'{str(path)!r} holds several MCAP files {[f.name for f in files]!r}; '
                         'repair handles single-file bags')
    return files[0]


def repair_bag(path: Path | str) -> RepairResult:
    """Rebuild the bag directory ``path`` from the whole records of its MCAP file.

    Raises:
        ToolsError: ``path`` is not a single-file MCAP bag, its file is not MCAP, a previous
            repair's original is in the way, or the new bag cannot be written.
    """
    path = Path(path)
    mcap_path = _mcap_file(path)
    recovered = scan_mcap(mcap_path)
    metadata = path / METADATA
    if recovered.complete and metadata.is_file():
        return RepairResult(path, False, _metadata_counts(metadata), recovered.kept_bytes,
                            recovered.total_bytes, recovered.stop, None, ())
    original = mcap_path.with_name(mcap_path.name + ORIGINAL_SUFFIX)
    kept_metadata = metadata.with_name(METADATA + ORIGINAL_SUFFIX)
    for target in (original, kept_metadata):
        if target.exists():
            raise ToolsError(f'{str(target)!r} exists (a previous repair?); move it away first')
    scratch = path / _SCRATCH
    if scratch.exists():
        shutil.rmtree(scratch)  # left by an interrupted repair: ours to remove
    # BagWriter names the file after its directory: give it the original's name.
    new_dir = scratch / mcap_path.stem
    skipped = _write_bag(new_dir, recovered)
    counts = _metadata_counts(new_dir / METADATA)
    mcap_path.rename(original)
    if metadata.exists():
        metadata.rename(kept_metadata)
    (new_dir / mcap_path.name).rename(mcap_path)
    (new_dir / METADATA).rename(metadata)
    shutil.rmtree(scratch)
    return RepairResult(path, True, counts, recovered.kept_bytes, recovered.total_bytes,
                        recovered.stop, original, skipped)


def _write_bag(new_dir: Path, recovered: Recovered) -> tuple[str, ...]:
    """Write ``recovered`` as a complete bag in ``new_dir``; the topics left out, with why."""
    bag = BagWriter(new_dir)
    skipped: list[str] = []
    connections: dict[int, Connection] = {}
    try:
        for channel_id, (topic, schema_id, encoding, meta) in recovered.channels.items():
            msgtype, _ = recovered.schemas.get(schema_id, ('', ''))
            if encoding != SERIALIZATION_FORMAT or not known_type(msgtype):
                skipped.append(f'{topic}: message encoding {encoding!r}, type {msgtype!r} '
                               '(only cdr messages of ROS 2 Jazzy types are rewritten)')
                continue
            existing = bag.connection(topic)
            if existing is not None:
                if existing.msgtype != msgtype:
                    skipped.append(f'{topic}: channel {channel_id} has type {msgtype!r}, '
                                   f'another {existing.msgtype!r}; kept the first')
                    continue
                connections[channel_id] = existing
                continue
            offered, note = _offered_qos(meta)
            if note:
                skipped.append(f'{topic}: {note}; written without offered QoS')
            connections[channel_id] = bag.add_topic(topic, msgtype, offered)
        for message in recovered.messages:
            conn = connections.get(message.channel_id)
            if conn is not None:
                bag.write(conn, message.log_time_ns, message.data)
    finally:
        bag.close()
    return tuple(skipped)


def _metadata_counts(metadata: Path) -> dict[str, int]:
    import yaml

    try:
        info = yaml.safe_load(metadata.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
        return {t['topic_metadata']['name']: int(t['message_count'])
                for t in info['topics_with_message_count']}
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as err:
        raise ToolsError(f'cannot read {str(metadata)!r}: {err}') from err
