"""Many serialized (CDR) messages of one topic at once: their stamps and float64 fields as the
rows of numpy arrays, for reading recorded bags (``fftsm report``, ``fftsm bag add-tf``).

Deserializing a bag message by message costs tens of microseconds each (100 000 messages in a
5 s lockstep bag). But the messages of one publisher share one layout (frame ids, joint names,
array lengths) and differ only in their stamp and values. These readers parse the layout of one
message with the bounds checks of :mod:`fftsm_msgs_py.cdr`, find by one vectorised byte
comparison every message of the same length whose layout bytes are the same, and view their
values as the rows of one array; a message of another layout is parsed on its own, by the same
code. They decode only: whether a NaN is an error is the caller's rule.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.cdr import ENCAPSULATION, JOINT_STATE_FIELDS, _Cursor
from fftsm_msgs_py.checks import index_map
from fftsm_msgs_py.errors import InterfaceError

Array = NDArray[np.float64]
Message = bytes | memoryview
_HEAD = len(ENCAPSULATION)
_STAMP_END = _HEAD + 8  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_NS_PER_S = 1_000_000_000
#: Distinct layouts looked for among the messages before the rest are parsed one by one.
_MAX_GROUPS = 16
#: nav_msgs/Odometry: pose (3 + 4), its covariance (36), twist (3 + 3), its covariance (36).
_ODOM_DOUBLES = 85
#: Where the values :func:`odometry` returns sit among those 85.
ODOM_COLUMNS = (*range(0, 7), *range(43, 49))


@dataclass(frozen=True)
class _Layout:
    """One message's layout: the byte ranges that make it (all but the stamp and the values)
    and where its float64 fields are."""

    size: int  #: bytes of the message
    same: tuple[tuple[int, int], ...]  #: (start, stop) byte ranges every message of it shares
    fields: tuple[tuple[int, int], ...]  #: (byte offset, count) of each float64 field
    names: tuple[str, ...] = ()  #: the joint names of a JointState


def _groups(messages: Sequence[Message], parse: Callable[[Message], _Layout]
            ) -> list[tuple[NDArray[np.intp], _Layout, NDArray[np.uint8]]]:
    """(message indices, their layout, their bytes as rows) for each layout among ``messages``."""
    count = len(messages)
    sizes = np.fromiter(map(len, messages), dtype=np.int64, count=count)
    pending = np.arange(count, dtype=np.intp)
    out: list[tuple[NDArray[np.intp], _Layout, NDArray[np.uint8]]] = []
    while pending.size:
        layout = parse(messages[int(pending[0])])
        if len(out) < _MAX_GROUPS:
            candidates = pending[sizes[pending] == layout.size]
        else:  # (a bag of many layouts: the rest one by one, each parsed)
            candidates = pending[:1]
        block = np.frombuffer(b''.join([messages[int(i)] for i in candidates]),
                              dtype=np.uint8).reshape(candidates.size, layout.size)
        match = np.ones(candidates.size, dtype=bool)
        for start, stop in layout.same:
            match &= (block[:, start:stop] == block[0, start:stop]).all(axis=1)
        out.append((candidates[match], layout, block[match]))
        pending = np.setdiff1d(pending, candidates[match], assume_unique=True)
    return out


def _doubles(block: NDArray[np.uint8], offset: int, count: int) -> Array:
    """The float64 values at ``offset`` of every row of ``block``: a (rows, count) array."""
    raw = np.ascontiguousarray(block[:, offset:offset + 8 * count])
    return raw.view('<f8').astype(np.float64, copy=False).reshape(block.shape[0], count)


def _stamps(block: NDArray[np.uint8], what: str) -> NDArray[np.int64]:
    """The stamps that open every row (a header), in integer ns, checked."""
    raw = np.ascontiguousarray(block[:, _HEAD:_STAMP_END])
    sec = raw[:, :4].copy().view('<i4').astype(np.int64).ravel()
    nanosec = raw[:, 4:].copy().view('<u4').astype(np.int64).ravel()
    bad = np.flatnonzero((sec < 0) | (nanosec >= _NS_PER_S))
    if bad.size:
        i = int(bad[0])
        raise InterfaceError(f'invalid {what} stamp sec={int(sec[i])!r} '
                             f'nanosec={int(nanosec[i])!r}')
    return sec * _NS_PER_S + nanosec


def _cursor(data: Message, what: str, header: bool) -> _Cursor:
    c = _Cursor(bytes(data), what)
    if header:
        c.pos = _STAMP_END
        if c.pos > len(c.data):
            raise c.truncated()
        c.skip_string()  # header.frame_id
    return c


def _array_field(c: _Cursor) -> tuple[int, int]:
    """Read a float64[] at the cursor: (byte offset of its values, count)."""
    values = c.doubles()
    return c.pos - 8 * values.size, int(values.size)


# --- sensor_msgs/JointState -------------------------------------------------------------------


def _joint_state_layout(data: Message) -> _Layout:
    c = _cursor(data, 'joint state', header=True)
    names = tuple(c.string() for _ in range(c.u32()))
    fields = tuple(_array_field(c) for _ in JOINT_STATE_FIELDS)
    same = [(0, 2), (_STAMP_END, fields[0][0])]
    for (offset, count), (next_offset, _) in zip(fields, (*fields[1:], (c.pos, 0)),
                                                 strict=True):
        same.append((offset + 8 * count, next_offset))  # the next count (and padding)
    return _Layout(len(data), tuple(same), fields, names)


def joint_state_names(data: Message) -> tuple[str, ...]:
    """The joint names of one serialized JointState, in the message's order."""
    return _joint_state_layout(data).names


@dataclass(frozen=True)
class JointStates:
    """The JointState messages of one topic, one row each, in the order they were given.

    A field a message sends empty is a row of NaN, and False in :attr:`present`.
    """

    stamp_ns: NDArray[np.int64]  #: header stamps, integer ns
    position: Array  #: rad (rows: messages, columns: the joints asked for)
    velocity: Array  #: rad/s
    effort: Array  #: N*m
    present: dict[str, NDArray[np.bool_]]  #: field -> the rows whose message carries it


def joint_states(messages: Sequence[Message], joint_names: Sequence[str]) -> JointStates:
    """Decode ``messages`` (serialized JointStates) with their joints put in ``joint_names``
    order by name; InterfaceError for malformed bytes, other joints, or a field whose length is
    neither 0 nor the number of joints."""
    target = tuple(joint_names)
    n, count = len(target), len(messages)
    stamps = np.zeros(count, dtype=np.int64)
    arrays = {f: np.full((count, n), np.nan) for f in JOINT_STATE_FIELDS}
    present = {f: np.zeros(count, dtype=bool) for f in JOINT_STATE_FIELDS}
    for rows, layout, block in _groups(messages, _joint_state_layout):
        idx = index_map(layout.names, target)
        stamps[rows] = _stamps(block, 'joint state')
        for field, (offset, size) in zip(JOINT_STATE_FIELDS, layout.fields, strict=True):
            if size == 0:
                continue
            if size != n:
                raise InterfaceError(f'joint state {field} has {size} values for {n} names')
            arrays[field][rows] = _doubles(block, offset, size)[:, idx]
            present[field][rows] = True
    return JointStates(stamps, arrays['position'], arrays['velocity'], arrays['effort'],
                       present)


# --- std_msgs/Float64MultiArray ---------------------------------------------------------------


def _float64_array_layout(data: Message) -> _Layout:
    c = _cursor(data, 'Float64MultiArray', header=False)
    for _ in range(c.u32()):  # layout.dim: label, size, stride
        c.skip_string()
        c.u32()
        c.u32()
    offset_at = c.pos
    c.u32()  # data_offset (returned, not judged)
    field = _array_field(c)
    return _Layout(len(data), ((0, 2), (_HEAD, field[0])), (field, (offset_at, 0)))


@dataclass(frozen=True)
class Float64Arrays:
    """The Float64MultiArray messages of one topic, one row each, in the order given."""

    data: Array  #: rows of the messages with exactly ``n`` values; NaN for the others
    sizes: NDArray[np.int64]  #: how many values each message has
    data_offset: NDArray[np.int64]  #: each message's ``layout.data_offset``


def float64_arrays(messages: Sequence[Message], n: int) -> Float64Arrays:
    """Decode ``messages`` (serialized Float64MultiArrays) as rows of ``n`` values."""
    count = len(messages)
    data = np.full((count, n), np.nan)
    sizes = np.zeros(count, dtype=np.int64)
    offsets = np.zeros(count, dtype=np.int64)
    for rows, layout, block in _groups(messages, _float64_array_layout):
        (offset, size), (offset_at, _) = layout.fields
        sizes[rows] = size
        offsets[rows] = np.ascontiguousarray(block[:, offset_at:offset_at + 4]).view('<u4')[:, 0]
        if size == n:
            data[rows] = _doubles(block, offset, size)
    return Float64Arrays(data, sizes, offsets)


# --- nav_msgs/Odometry ------------------------------------------------------------------------


def _odometry_layout(data: Message) -> _Layout:
    c = _cursor(data, 'odometry', header=True)
    c.skip_string()  # child_frame_id
    start = c.pos + (-(c.pos - _HEAD) % 8)
    if start + 8 * _ODOM_DOUBLES > len(c.data):
        c.pos = start
        raise c.truncated()
    return _Layout(len(data), ((0, 2), (_STAMP_END, start)), ((start, _ODOM_DOUBLES),))


def odometry(messages: Sequence[Message]) -> tuple[NDArray[np.int64], Array]:
    """(stamps in ns, rows of position (m), orientation x y z w, linear (m/s) and angular
    (rad/s) velocity: 13 values) of serialized Odometry messages."""
    count = len(messages)
    stamps = np.zeros(count, dtype=np.int64)
    values = np.empty((count, len(ODOM_COLUMNS)))
    for rows, layout, block in _groups(messages, _odometry_layout):
        ((offset, size),) = layout.fields
        stamps[rows] = _stamps(block, 'odometry')
        values[rows] = _doubles(block, offset, size)[:, ODOM_COLUMNS]
    return stamps, values
