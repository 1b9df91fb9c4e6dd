"""Lockstep flow control between a recorder and the nodes whose messages it records.

The recorder (``fftsm record``) publishes its progress on :data:`RECORDER_STATUS`: for every topic
it records, how many messages it has written and how many publishers its subscription has
matched. Each node of a lockstep run keeps a :class:`RecorderGate` over its own 1 kHz topics and
publishes nothing new while the recorder is ``window`` or more messages behind on one of them.
With ``window`` smaller than every writer's and reader's history depth, no history can overflow,
so a recorded lockstep run loses nothing whatever the load (docs/recording.md). Before the first
step the simulator also waits until the recorder has matched every publisher it can see of the
topics the recorder records (:func:`unmatched_topics`).

The status travels as ``diagnostic_msgs/msg/DiagnosticStatus`` CDR bytes: one KeyValue per topic,
key the topic name, value ``"<recorded> <matched>"``. This module is ROS-free: the gate is told
the time and the status, and answers.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable, Mapping
from functools import lru_cache
from typing import NamedTuple

from fftsm_msgs_py.cdr import ENCAPSULATION, _Cursor, _Template
from fftsm_msgs_py.errors import InterfaceError

#: The recorder's progress topic (diagnostic_msgs/msg/DiagnosticStatus).
RECORDER_STATUS = '/fftsm_recorder/status'
RECORDER_STATUS_TYPE = 'diagnostic_msgs/msg/DiagnosticStatus'
#: A recorder node ``<name>`` records through a second node ``<name>_reader``: a
#: subscriber whose node name ends so is an fftsm recorder, whether or not its status has
#: been seen yet (:func:`recorders_in_sight`).
READER_NODE_SUFFIX = '_reader'
RECORDER_READER_ENDING = 'recorder' + READER_NODE_SUFFIX
#: The node name the ROS graph gives an endpoint whose node it does not know yet: the node
#: names come in a discovery message of their own (``ros_discovery_info``), after the match.
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'
#: Default gate window (messages per topic): below the depth 10 of every gated writer.
DEFAULT_WINDOW = 8
#: A gate that has been closed this long (s of wall time) gives its recorder up, with a warning.
STALL_TIMEOUT_S = 5.0


class TopicProgress(NamedTuple):
    """What the recorder has of one topic."""

    recorded: int
    matched: int


_U32 = struct.Struct('<I')
_PADS = (b'', b'\x00', b'\x00\x00', b'\x00\x00\x00')


@lru_cache(maxsize=256)
def _cdr_string(text: str) -> bytes:
    """A CDR string without its alignment: length (with the NUL), UTF-8 bytes, NUL."""
    raw = text.encode('utf-8') + b'\x00'
    return _U32.pack(len(raw)) + raw


def status_bytes(name: str, progress: Mapping[str, TopicProgress]) -> bytes:
    """DiagnosticStatus CDR of the recorder ``name`` with ``progress`` per topic (the recorder
    sends one every few messages: the strings are joined, not written field by field)."""
    t = _Template()
    t.buf += b'\x00'  # level OK
    t.string(name)
    t.string('recording')
    t.string('fftsm_recorder')
    t.u32(len(progress))
    parts = [bytes(t.buf)]
    size = len(parts[0])  # (every string starts 4-aligned after the header: pad to it)
    for topic, p in progress.items():
        for text in (topic, f'{int(p.recorded)} {int(p.matched)}'):
            pad = _PADS[-size % 4]
            encoded = _cdr_string(text)
            parts += (pad, encoded)
            size += len(pad) + len(encoded)
    return b''.join(parts)


def status_from_bytes(data: bytes) -> dict[str, TopicProgress]:
    """The progress per topic of a status message (InterfaceError if malformed).

    Both lockstep nodes read every status: a well-formed one is read in one pass of slices
    here; anything unusual goes to the checked reader, which names what is wrong."""
    fast = _status_fast(data)
    return fast if fast is not None else _status_checked(data)


def _status_fast(data: bytes) -> dict[str, TopicProgress] | None:
    """The progress of a well-formed status, None where the checked reader must look."""
    size = len(data)
    if size < 5 or data[:2] != ENCAPSULATION[:2]:
        return None
    unpack = _U32.unpack_from
    pos = 5  # after the level
    strings: list[bytes] = []
    try:
        for _ in range(3):  # name, message, hardware_id
            pos += -(pos - 4) % 4
            (n,) = unpack(data, pos)
            pos += 4 + n
            if n < 1 or pos > size:
                return None
        pos += -(pos - 4) % 4
        (count,) = unpack(data, pos)
        pos += 4
        for _ in range(2 * count):
            pos += -(pos - 4) % 4
            (n,) = unpack(data, pos)
            start = pos + 4
            pos = start + n
            if n < 1 or pos > size or data[pos - 1] != 0:
                return None
            strings.append(data[start:pos - 1])
        out: dict[str, TopicProgress] = {}
        for key, value in zip(strings[::2], strings[1::2], strict=True):
            recorded, matched = value.split(b' ')
            out[key.decode('utf-8')] = TopicProgress(int(recorded), int(matched))
    except (struct.error, ValueError):  # (UnicodeDecodeError is a ValueError)
        return None
    return out


def _status_checked(data: bytes) -> dict[str, TopicProgress]:
    c = _Cursor(data, 'recorder status')
    c.pos += 1  # level (a message that ends here fails the next read's bounds check)
    for _ in range(3):  # name, message, hardware_id
        c.skip_string()
    out: dict[str, TopicProgress] = {}
    for _ in range(c.u32()):
        topic = c.string()
        value = c.string()
        try:
            recorded, matched = (int(x) for x in value.split())
        except ValueError as err:
            raise InterfaceError(f'recorder status: {topic}: expected "<recorded> <matched>", '
                                 f'got {value!r}') from err
        out[topic] = TopicProgress(recorded, matched)
    return out


def recorders_in_sight(status_publishers: int, subscriber_nodes: Iterable[str]) -> int:
    """The fftsm recorders a node can see: the publishers of their status, or, when more, the
    subscriptions of one of its topics held by a recorder's reader node (a name ending in
    :data:`RECORDER_READER_ENDING`) or by a node whose name the graph does not know yet
    (:data:`UNKNOWN_NODE_NAME`: it may be a recorder's, until its name comes).

    Discovery matches endpoints one by one: under load a simulator had matched the recorder's
    /joint_states reader but not yet its status writer, started without it, and ran ungated
    until the first status (a slow recorder then lost states, and the lag it had by then was
    forgiven). The reader's node name comes later still, in a discovery message of its own, so
    a reader matched and not yet named counts too. (A ROS test loop lost the first 11 states
    of a run with no recorder in sight; that an unnamed reader was the cause is one of two
    explanations that fit, the other a subscriber left by a killed process, which fftsm run's
    ``min_recorders`` closes: docs/testing.md.)"""
    readers = sum(1 for name in subscriber_nodes
                  if name.endswith(RECORDER_READER_ENDING) or name == UNKNOWN_NODE_NAME)
    return max(status_publishers, readers)


def unmatched_topics(progress: Mapping[str, TopicProgress],
                     publishers: Callable[[str], int]) -> list[str]:
    """The recorded topics on which the recorder has matched fewer publishers than
    ``publishers(topic)`` (the caller's view of the graph) shows."""
    return [t for t, p in progress.items() if p.matched < publishers(t)]


class RecorderGate:
    """Whether a node may publish the next message of its gated ``topics``.

    The node calls :meth:`published` after each message, :meth:`on_status` on each recorder
    status and :meth:`lost` when the recorder's status publisher is gone; :meth:`blocked` says
    whether to hold the next message. Only the topics the recorder reports are gated. A recorder
    that joined late (already more than ``window`` behind at its first status) is gated from
    where it stands, not waited for to fetch what it can no longer get. A gate closed for
    ``stall_timeout_s`` gives the recorder up (``stalls`` counts it): a recorder that no longer
    reads must not stop the run.

    A message published before the node's writer has matched any reader reaches no recorder
    and is never owed: with :meth:`watch`, a topic counts its messages only from the first
    one published with a subscription matched (CI: a lockstep run's first 8 messages on six
    introspection topics went out before their writers had matched the recorder's readers,
    and the gate waited the 5 s of ``stall_timeout_s`` for them).
    """

    def __init__(self, topics: Iterable[str], window: int = DEFAULT_WINDOW,
                 stall_timeout_s: float = STALL_TIMEOUT_S) -> None:
        if window < 0:
            raise InterfaceError(f'recorder window must be >= 0 messages, got {window!r}')
        self.window = window
        self.stall_timeout_s = stall_timeout_s
        self.counts = dict.fromkeys(topics, 0)
        self._behind = dict.fromkeys(self.counts, 0)
        self._recorded: dict[str, int] = {}
        self.engaged = False
        self.given_up = False
        self.stalls = 0
        self._stalls_told = 0
        self.last_status_s: float | None = None
        self._closed_since: float | None = None
        #: Watched topics not yet published to a matched reader, with their reader count.
        self._unreached: dict[str, Callable[[], int]] = {}
        self._news: list[str] = []  # what changed in the gate, for the node's log (news)

    def watch(self, topic: str, subscribers: Callable[[], int]) -> None:
        """Count ``topic``'s messages only once ``subscribers()`` (its writer's matched
        subscriptions, e.g. ``Publisher.get_subscription_count``) has been > 0 at a
        publication; asked at each publication until then, never after."""
        self._unreached[topic] = subscribers

    def published(self, topic: str) -> None:
        if self._unreached and topic in self._unreached:
            if self._unreached[topic]() == 0:
                return  # (no reader matched: the message reaches no recorder)
            del self._unreached[topic]
        self.counts[topic] += 1

    def on_status(self, progress: Mapping[str, TopicProgress], now_s: float) -> None:
        if self.window == 0 or self.given_up:
            return
        recorded = {t: progress[t].recorded for t in self.counts if t in progress}
        if not self.engaged:
            for topic, n in recorded.items():
                lag = self.counts[topic] - n
                self._behind[topic] = lag if lag > self.window else 0
            behind = {t: n for t, n in self._behind.items() if n}
            if behind:
                self._news.append(f'the recorder joined behind (messages per topic: {behind}): '
                                  'waiting for it from where it stands (the bag misses those)')
            self.engaged = True
        self._recorded.update(recorded)
        self.last_status_s = now_s

    def on_status_bytes(self, data: bytes, now_s: float) -> dict[str, TopicProgress] | str:
        """:meth:`on_status` of a status message's CDR bytes: the progress, or why the
        message was ignored (malformed)."""
        try:
            progress = status_from_bytes(data)
        except InterfaceError as err:
            return str(err)
        self.on_status(progress, now_s)
        return progress

    def lost(self) -> None:
        """The recorder is gone: nothing to wait for (a new one engages afresh)."""
        if self.engaged:
            self._news.append('the recorder is gone (its status no longer matched): not '
                              'waiting for it')
        self._disengage()

    def _disengage(self) -> None:
        self.engaged = False
        self._recorded.clear()
        self._closed_since = None

    def lag(self) -> dict[str, int]:
        """Messages published and not yet recorded, per gated topic the recorder reports."""
        return {t: self.counts[t] - self._behind[t] - n for t, n in self._recorded.items()}

    def blocked(self, now_s: float) -> bool:
        if not self.engaged:
            return False
        counts, behind, window = self.counts, self._behind, self.window
        if not any(counts[t] - behind[t] - n >= window for t, n in self._recorded.items()):
            self._closed_since = None
            return False
        if self._closed_since is None:
            self._closed_since = now_s
        elif now_s - self._closed_since > self.stall_timeout_s:
            self.given_up = True
            self.stalls += 1
            self._disengage()  # (not lost: stall_warning tells of a give-up)
            return False
        return True

    def news(self) -> list[str]:
        """What changed since the last call, for the node's log: a recorder that engaged
        behind (the messages it missed are forgiven), one that has gone. Without them a gate
        that stopped holding the run back left no trace in the logs."""
        news, self._news = self._news, []
        return news

    def stall_warning(self) -> str | None:
        """Once after each give-up (:meth:`blocked`), the warning for the node's log."""
        if self.stalls == self._stalls_told:
            return None
        self._stalls_told = self.stalls
        return (f'the recorder has not caught up for {self.stall_timeout_s:.0f} s: no longer '
                'waiting for it (the bag may miss messages from here on)')

    def quiet_for(self, now_s: float) -> float:
        """Seconds since the latest status of an engaged recorder (0 when not engaged)."""
        if not self.engaged or self.last_status_s is None:
            return 0.0
        return now_s - self.last_status_s


