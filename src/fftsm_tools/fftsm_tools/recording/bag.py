"""rosbag2 bags (MCAP storage, format version 9) written from raw CDR bytes with rosbags.

:class:`BagWriter` wraps ``rosbags.rosbag2.Writer`` for a recorder that must survive being
stopped at any moment:

- ``flush()`` closes the pending MCAP chunk and hands it to the OS. rosbags keeps every message
  in an in-memory chunk until it reaches 1 MiB and offers no flush of its own, so this calls the
  MCAP storage writer's ``close_chunk()``; after ``kill -9`` the file holds every flushed chunk
  (no summary or footer: ``fftsm bag repair`` rebuilds them).
- ``describe()`` sets entries of ``metadata.yaml``'s ``custom_data`` (what the bag says of its
  run: :mod:`fftsm_tools.recording.description`), written when the bag is closed.
- ``write()`` appends a message record to the pending MCAP chunk itself, as
  ``McapWriter.write`` does byte for byte, without rosbags' per-message checks and buffers (a
  search of the connection list, a ``BytesIO`` a message): a recorder of a 2x lockstep run
  writes about 26 000 messages a second, and that path took 12.5 us of each (1.8 us now).
- ``close()`` finalises the bag (MCAP summary and footer, ``metadata.yaml`` with the message
  counts) and is idempotent. rosbags' context manager *aborts* on an exception (no footer, no
  metadata), so callers use ``try/finally: close()`` instead.

Types and message definitions come from the rosbags Jazzy typestore.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, Protocol

from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.errors import WriterError
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from fftsm_tools.errors import ToolsError

BAG_VERSION: Literal[9] = 9
SERIALIZATION_FORMAT = 'cdr'
_NS_PER_S = 1_000_000_000
#: An MCAP Message record's head: opcode 0x05, record length, channel id, sequence (0, as
#: rosbags writes it), log time and publish time (both the log time).
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = _MESSAGE_HEAD.size - 9  # the record length counts what follows it
#: rosbags closes a chunk once it holds more than this (bytes).
_CHUNK_BYTES = 1 << 20

_TYPESTORE: Typestore | None = None


def typestore() -> Typestore:
    """The rosbags typestore of ROS 2 Jazzy (built once)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def known_type(msgtype: str) -> bool:
    """Whether the typestore has a definition for ``msgtype`` (e.g. 'std_msgs/msg/String')."""
    return msgtype in typestore().fielddefs


def custom_data(reader: Any) -> dict[str, str]:
    """The ``custom_data`` of an open ``rosbags.rosbag2.Reader`` (empty when the bag has none,
    or is an MCAP file read without its ``metadata.yaml``)."""
    custom = getattr(reader.storage.metadata, 'custom', None)
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


class _Duration(Protocol):
    @property
    def nanoseconds(self) -> int: ...


class _Enum(Protocol):
    @property
    def value(self) -> int: ...


class QosLike(Protocol):
    """What ``rclpy.qos.QoSProfile`` offers (so this module needs no rclpy import)."""

    @property
    def history(self) -> _Enum: ...
    @property
    def depth(self) -> int: ...
    @property
    def reliability(self) -> _Enum: ...
    @property
    def durability(self) -> _Enum: ...
    @property
    def deadline(self) -> _Duration: ...
    @property
    def lifespan(self) -> _Duration: ...
    @property
    def liveliness(self) -> _Enum: ...
    @property
    def liveliness_lease_duration(self) -> _Duration: ...
    @property
    def avoid_ros_namespace_conventions(self) -> bool: ...


def _qos_time(duration: _Duration) -> QosTime:
    sec, nsec = divmod(int(duration.nanoseconds), _NS_PER_S)
    return QosTime(sec, nsec)


def rosbags_qos(profile: QosLike) -> Qos:
    """An rclpy QoS profile as the rosbags record written to ``offered_qos_profiles``.

    The rmw enum values and the rosbag2 ones are the same numbers; an infinite duration
    (2^63 - 1 ns) is written as rosbag2 Jazzy writes it, sec 9223372036, nsec 854775807.
    """
    return Qos(
        QosHistory(int(profile.history.value)),
        int(profile.depth),
        QosReliability(int(profile.reliability.value)),
        QosDurability(int(profile.durability.value)),
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        QosLiveliness(int(profile.liveliness.value)),
        _qos_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


class BagWriter:
    """A rosbag2 v9 MCAP bag being written; one connection per topic.

    Opening creates the bag directory ``path`` (which must not exist).
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        try:
            self._writer = Writer(
                self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP
            )
            self._writer.open()
        except WriterError as err:
            raise ToolsError(f'cannot create bag {str(self.path)!r}: {err}') from err
        self._connections: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._closed = False
        storage = self._writer.storage
        assert isinstance(storage, McapWriter)  # (StoragePlugin.MCAP)
        self._storage = storage

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def counts(self) -> Mapping[str, int]:
        """Messages written so far, per topic."""
        return dict(self._counts)

    def connection(self, topic: str) -> Connection | None:
        """The connection of ``topic``, if it has one."""
        return self._connections.get(topic)

    def add_topic(
        self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = ()
    ) -> Connection:
        """Register ``topic`` (message definition and hash from the typestore)."""
        if self._closed:
            raise ToolsError(f'bag {str(self.path)!r} is closed; cannot add {topic!r}')
        if topic in self._connections:
            raise ToolsError(f'topic {topic!r} is already in bag {str(self.path)!r}')
        if not known_type(msgtype):
            raise ToolsError(f'message type {msgtype!r} of {topic!r} is not in the typestore')
        conn = self._writer.add_connection(
            topic,
            msgtype,
            typestore=typestore(),
            serialization_format=SERIALIZATION_FORMAT,
            offered_qos_profiles=list(offered_qos),
        )
        self._connections[topic] = conn
        self._counts[topic] = 0
        return conn

    def write(self, conn: Connection, log_time_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message with its log time in nanoseconds: the bytes,
        chunk index and statistics ``rosbags``' ``Writer.write`` would produce."""
        if self._closed:
            raise ToolsError(f'bag {str(self.path)!r} is closed; cannot write {conn.topic!r}')
        self._counts[conn.topic] += 1
        writer, storage = self._writer, self._storage
        chunk = storage.chunk
        bio = chunk.bio
        cid = conn.id
        size = len(data)
        chunk.msgs[cid].append((log_time_ns, bio.tell()))
        bio.write(_MESSAGE_HEAD.pack(0x05, _MESSAGE_FIELDS + size, cid, 0, log_time_ns,
                                     log_time_ns))
        bio.write(data)
        writer.counts[cid] += 1
        storage.channel_stats[cid] += 1
        if log_time_ns < chunk.message_start_time:
            chunk.message_start_time = log_time_ns
            if log_time_ns < storage.message_start_time:
                storage.message_start_time = writer.min_timestamp = log_time_ns
        if log_time_ns > chunk.message_end_time:
            chunk.message_end_time = log_time_ns
            if log_time_ns > storage.message_end_time:
                storage.message_end_time = writer.max_timestamp = log_time_ns
        if bio.tell() > _CHUNK_BYTES:
            storage.close_chunk()

    def describe(self, entries: Mapping[str, str]) -> None:
        """Set ``custom_data`` entries (string keys and values, as rosbag2 keeps them); they
        are written by :meth:`close`."""
        if self._closed:
            raise ToolsError(f'bag {str(self.path)!r} is closed; cannot describe it')
        for key, value in entries.items():
            try:
                self._writer.set_custom_data(key, value)
            except WriterError as err:
                raise ToolsError(f'custom data {key!r}: {err}') from err

    def flush(self) -> None:
        """Close the pending chunk (if it holds messages) and push the file to the OS."""
        storage = self._writer.storage
        if self._closed or storage is None:
            return
        if isinstance(storage, McapWriter):
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()

    def close(self) -> None:
        """Finalise the bag: MCAP summary and footer, ``metadata.yaml``. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        if not self._counts or not any(self._counts.values()):
            # rosbags would write starting_time 2^63 - 1 for a bag without messages.
            self._writer.min_timestamp = self._writer.max_timestamp = 0
        try:
            self._writer.close()
        except BaseException:
            self._writer.abort()
            raise
