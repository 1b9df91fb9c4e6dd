"""Serialized (CDR) codecs for the 1 kHz topics: wire bytes <-> numpy arrays, no message objects.

rclpy turns every message object into its C structure field by field on publish, and builds a
new object on receive: 30-120 us per JointState on this machine, several times per step.
A node that publishes ``bytes`` (``Publisher.publish(data)``) and subscribes with ``raw=True``
skips both, and these codecs do the (de)serialization with one ``struct`` call per scalar and one
numpy view per array.

The bytes are the standard OMG CDR encoding (XCDR1, little endian, the 4-byte encapsulation
header ``00 01 00 00``) that Fast DDS and every ROS 2 Jazzy RMW put on the wire for these types,
so ordinary subscribers, rosbag2, rosbags and the recorder see ordinary messages. Alignment
follows CDR: every primitive is aligned to its size, counted from the end of the encapsulation
header; a sequence is a uint32 count then its elements (no alignment when it is empty); a string
is a uint32 length that counts a terminating NUL, then the bytes and the NUL.

Decoders take any conforming writer's bytes (padding contents are ignored, trailing bytes are
allowed) and raise :class:`~fftsm_msgs_py.errors.InterfaceError` for truncated, malformed or
non-finite data, with the same rules as the message codecs in :mod:`fftsm_msgs_py.codecs`
(``test/unit/fftsm_msgs_py/test_cdr.py`` checks one against the other and against rclpy's
and rosbags' own (de)serializers).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fftsm_msgs_py.checks import check_finite, index_map, unit_quaternion, vector
from fftsm_msgs_py.codecs import JointArrays, Vector, split_ns
from fftsm_msgs_py.contract import BASE_FRAME, WORLD_FRAME
from fftsm_msgs_py.errors import InterfaceError

#: The encapsulation header of little-endian plain CDR (XCDR1), the ROS 2 Jazzy default.
ENCAPSULATION = b'\x00\x01\x00\x00'
_HEAD = 4  # alignment is counted from here (the end of the encapsulation header)
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_NS_PER_S = 1_000_000_000
JOINT_STATE_FIELDS = ('position', 'velocity', 'effort')


def _align(offset: int, size: int) -> int:
    """``offset`` (into the buffer) moved up to the next multiple of ``size`` past the header."""
    return offset + (-(offset - _HEAD) % size)


def _stamp_bytes(t_ns: int) -> bytes:
    return _STAMP.pack(*split_ns(t_ns))


class _Template:
    """A buffer with fixed layout: constant parts written once, float64 slots as numpy views."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def pad(self, size: int) -> None:
        self.buf += bytes(_align(len(self.buf), size) - len(self.buf))

    def u32(self, value: int) -> None:
        self.pad(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        data = text.encode('utf-8')
        if b'\x00' in data:
            raise InterfaceError(f'a CDR string cannot contain NUL: {text!r}')
        self.u32(len(data) + 1)
        self.buf += data + b'\x00'

    def doubles(self, n: int) -> tuple[int, int]:
        """A float64[] of ``n`` slots; (start, stop) byte range of the values."""
        self.u32(n)
        if n:
            self.pad(8)
        start = len(self.buf)
        self.buf += bytes(8 * n)
        return start, len(self.buf)


# --- writers ----------------------------------------------------------------------------------


class JointStateWriter:
    """sensor_msgs/JointState bytes for fixed joint names and a fixed set of filled fields.

    ``fields`` names the float64[] fields that carry one value per joint; the others are sent
    empty. :meth:`encode` then takes exactly those arrays (validated: length, finiteness).
    """

    def __init__(self, names: Sequence[str], fields: Sequence[str] = JOINT_STATE_FIELDS,
                 frame_id: str = '') -> None:
        unknown = [f for f in fields if f not in JOINT_STATE_FIELDS]
        if unknown:
            raise InterfaceError(f'unknown JointState fields {unknown!r}; known: '
                                 f'{JOINT_STATE_FIELDS!r}')
        self.names = tuple(str(x) for x in names)
        self.fields = tuple(f for f in JOINT_STATE_FIELDS if f in fields)
        n = len(self.names)
        t = _Template()
        t.buf += bytes(_STAMP.size)  # header.stamp, written per message
        t.string(frame_id)
        t.u32(n)
        for name in self.names:
            t.string(name)
        slots = {f: t.doubles(n if f in self.fields else 0) for f in JOINT_STATE_FIELDS}
        self._buf = t.buf
        self._views = {f: np.frombuffer(memoryview(t.buf)[a:b], dtype=np.float64)
                       for f, (a, b) in slots.items() if f in self.fields}

    def encode(self, t_ns: int, position: ArrayLike | None = None,
               velocity: ArrayLike | None = None, effort: ArrayLike | None = None) -> bytes:
        """The message stamped ``t_ns`` (integer ns) with the given arrays, as CDR bytes."""
        n = len(self.names)
        for field, x in zip(JOINT_STATE_FIELDS, (position, velocity, effort), strict=True):
            if field in self._views:
                if x is None:
                    raise InterfaceError(f'joint state {field} is missing: this writer fills '
                                         f'{self.fields!r}')
                self._views[field][:] = vector(x, n, f'joint state {field}')
            elif x is not None:
                raise InterfaceError(f'joint state {field} given, but this writer sends it '
                                     f'empty (fills {self.fields!r})')
        self._buf[_HEAD:_HEAD + _STAMP.size] = _stamp_bytes(t_ns)
        return bytes(self._buf)


class Float64ArrayWriter:
    """std_msgs/Float64MultiArray bytes of ``n`` values.

    Without ``label`` the layout is empty (the ros2_control command convention); with one, the
    layout has one dimension ``label`` of size and stride ``n`` (as
    :func:`fftsm_msgs_py.codecs.numpy_to_float64_array`).
    """

    def __init__(self, n: int, label: str | None = None) -> None:
        t = _Template()
        if label is None:
            t.u32(0)
        else:
            t.u32(1)
            t.string(label)
            t.u32(n)  # size
            t.u32(n)  # stride
        t.u32(0)  # data_offset
        a, b = t.doubles(n)
        self.n = n
        self._buf = t.buf
        self._data = np.frombuffer(memoryview(t.buf)[a:b], dtype=np.float64)

    def encode(self, x: ArrayLike) -> bytes:
        self._data[:] = vector(x, self.n, 'Float64MultiArray data')
        return bytes(self._buf)


class OdometryWriter:
    """nav_msgs/Odometry bytes for fixed frames, with the conventions and checks of
    :func:`fftsm_msgs_py.codecs.arrays_to_odometry` (covariances zero)."""

    def __init__(self, frame_id: str = WORLD_FRAME, child_frame_id: str = BASE_FRAME) -> None:
        t = _Template()
        t.buf += bytes(_STAMP.size)
        t.string(frame_id)
        t.string(child_frame_id)
        t.pad(8)
        start = len(t.buf)
        # pose.pose (position 3, orientation 4), pose.covariance 36, twist.twist (linear 3,
        # angular 3), twist.covariance 36: 85 float64 in a row (fixed arrays carry no count).
        t.buf += bytes(8 * 85)
        self._buf = t.buf
        values = np.frombuffer(memoryview(t.buf)[start:], dtype=np.float64)
        self._position, self._orientation = values[0:3], values[3:7]
        self._linear, self._angular = values[43:46], values[46:49]

    def encode(self, t_ns: int, position: ArrayLike, orientation_xyzw: ArrayLike,
               linear: ArrayLike, angular: ArrayLike) -> bytes:
        """Base pose (m, unit quaternion x y z w) and twist (m/s, rad/s, base frame)."""
        self._position[:] = vector(position, 3, 'base position')
        self._orientation[:] = unit_quaternion(orientation_xyzw, 'base orientation')
        self._linear[:] = vector(linear, 3, 'base linear velocity')
        self._angular[:] = vector(angular, 3, 'base angular velocity')
        self._buf[_HEAD:_HEAD + _STAMP.size] = _stamp_bytes(t_ns)
        return bytes(self._buf)


class TFMessageWriter:
    """tf2_msgs/TFMessage bytes for a fixed list of (parent, child) frame pairs: one
    geometry_msgs/TransformStamped each, all with the message's stamp.

    A transform's seven values are its translation x y z (m) and rotation x y z w (a unit
    quaternion), as in geometry_msgs/Transform. :meth:`encode_many` writes the messages of many
    stamps at once, as the rows of one array (``fftsm bag add-tf``).
    """

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        t = _Template()
        t.u32(len(frames))
        stamps: list[int] = []
        values: list[int] = []
        for parent, child in frames:
            t.pad(4)
            stamps.append(len(t.buf))
            t.buf += bytes(_STAMP.size)  # header.stamp, written per message
            t.string(parent)  # header.frame_id
            t.string(child)  # child_frame_id
            t.pad(8)
            values.append(len(t.buf))
            t.buf += bytes(8 * 7)  # transform: translation (3), rotation (4)
        self.frames = tuple((str(p), str(c)) for p, c in frames)
        self._buf = bytes(t.buf)
        self._stamps = stamps
        self._values = values

    @property
    def size(self) -> int:
        """Bytes of every message of this writer."""
        return len(self._buf)

    def encode(self, t_ns: int, transforms: ArrayLike) -> bytes:
        """The message stamped ``t_ns`` (integer ns); ``transforms``: one row of seven values
        per frame pair."""
        return bytes(self.encode_many(np.array([t_ns], dtype=np.int64),
                                      np.asarray(transforms, dtype=np.float64)[None])[0])

    def encode_many(self, t_ns: ArrayLike, transforms: ArrayLike) -> NDArray[np.uint8]:
        """The messages stamped ``t_ns`` (integer ns, one per row), each with its rows of
        ``transforms`` (shape (stamps, frame pairs, 7)): one message's bytes per row."""
        stamps = np.asarray(t_ns, dtype=np.int64)
        values = np.asarray(transforms, dtype=np.float64)
        k = len(self.frames)
        if stamps.ndim != 1 or values.shape != (stamps.size, k, 7):
            raise InterfaceError(f'transforms of shape {values.shape!r} for {stamps.shape!r} '
                                 f'stamps; expected ({stamps.size}, {k}, 7)')
        bad = np.flatnonzero(~np.isfinite(values).all(axis=(1, 2)))
        if bad.size:
            raise InterfaceError(f'a transform at stamp {int(stamps[bad[0]])!r} ns is not '
                                 f'finite: {values[bad[0]].tolist()!r}')
        if stamps.size and (stamps.min() < 0 or stamps.max() // _NS_PER_S > 2**31 - 1):
            raise InterfaceError(f'stamps {int(stamps.min())!r}..{int(stamps.max())!r} ns do '
                                 'not fit builtin_interfaces/Time')
        rows = np.empty((stamps.size, len(self._buf)), dtype=np.uint8)
        rows[:] = np.frombuffer(self._buf, dtype=np.uint8)
        time = np.empty((stamps.size, 2), dtype='<u4')
        time[:, 0], time[:, 1] = stamps // _NS_PER_S, stamps % _NS_PER_S
        time_bytes = time.view(np.uint8)
        as_bytes = np.ascontiguousarray(values, dtype='<f8').view(np.uint8)  # (stamps, k, 56)
        for j, (stamp_at, values_at) in enumerate(zip(self._stamps, self._values,
                                                      strict=True)):
            rows[:, stamp_at:stamp_at + _STAMP.size] = time_bytes
            rows[:, values_at:values_at + 56] = as_bytes[:, j]
        return rows


def clock_bytes(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock bytes for the time ``t_ns`` (integer ns)."""
    return ENCAPSULATION + _stamp_bytes(t_ns)


# --- readers ----------------------------------------------------------------------------------


def _leading_stamp_ns(data: bytes, what: str) -> int:
    """The builtin_interfaces/Time that opens ``data`` (every message with a header), in
    integer nanoseconds, checked."""
    if len(data) < _HEAD + _STAMP.size or data[:2] != ENCAPSULATION[:2]:
        # The cursor refuses a foreign encapsulation itself; else the stamp is cut off.
        raise _Cursor(data, what).truncated()
    sec, nanosec = _STAMP.unpack_from(data, _HEAD)
    if sec < 0 or nanosec >= _NS_PER_S:
        raise InterfaceError(f'invalid {what} stamp sec={sec!r} nanosec={nanosec!r}')
    return int(sec) * _NS_PER_S + int(nanosec)


def clock_from_bytes(data: bytes) -> int:
    """The time (integer ns) of rosgraph_msgs/Clock bytes, checked (InterfaceError)."""
    return _leading_stamp_ns(data, 'clock')


class _Cursor:
    """Sequential CDR reads with bounds checks (InterfaceError on truncation)."""

    def __init__(self, data: bytes, what: str) -> None:
        if len(data) < _HEAD or data[:2] != ENCAPSULATION[:2]:
            raise InterfaceError(f'{what}: not little-endian plain CDR (encapsulation '
                                 f'{bytes(data[:4]).hex()!r}, expected {ENCAPSULATION.hex()!r})')
        self.data = data
        self.pos = _HEAD
        self.what = what

    def truncated(self) -> InterfaceError:
        return InterfaceError(f'{self.what}: truncated at byte {self.pos} of {len(self.data)}')

    def u32(self) -> int:
        self.pos = _align(self.pos, 4)
        if self.pos + 4 > len(self.data):
            raise self.truncated()
        (value,) = _U32.unpack_from(self.data, self.pos)
        self.pos += 4
        return int(value)

    def skip_string(self) -> None:
        size = self.u32()
        if size < 1 or self.pos + size > len(self.data):
            raise self.truncated()
        self.pos += size

    def string(self) -> str:
        start = self.pos
        self.skip_string()
        raw = self.data[_align(start, 4) + 4:self.pos]
        if raw[-1:] != b'\x00':
            raise InterfaceError(f'{self.what}: a string at byte {start} lacks its NUL')
        try:
            return bytes(raw[:-1]).decode('utf-8')
        except UnicodeDecodeError as err:
            raise InterfaceError(f'{self.what}: a string at byte {start} is not UTF-8') from err

    def doubles(self) -> Vector:
        n = self.u32()
        if n == 0:
            return np.empty(0)
        self.pos = _align(self.pos, 8)
        end = self.pos + 8 * n
        if end > len(self.data):
            raise self.truncated()
        v = np.frombuffer(self.data, dtype=np.float64, count=n, offset=self.pos)
        self.pos = end
        return v


class JointStateReader:
    """sensor_msgs/JointState bytes -> :class:`~fftsm_msgs_py.codecs.JointArrays` in the order of
    ``joint_names``, with the rules of :func:`fftsm_msgs_py.codecs.joint_state_to_arrays` (exactly
    these joints in any order, one finite position and velocity each, efforts full or empty).

    The layout of the latest message is kept: a message with the same frame_id, names and
    array lengths (every message of one publisher, in practice) is read at the same offsets
    without being parsed again.
    """

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = tuple(joint_names)
        self._idx = np.arange(0)
        self._identity = False
        # The latest layout: (end of frame_id + names, their bytes, the three (count position,
        # count bytes), the three (offset, count) of the arrays, end of the last array).
        self._layout: tuple[int, bytes, tuple[tuple[int, bytes], ...],
                            tuple[tuple[int, int], ...], int] | None = None

    def _parse(self, data: bytes) -> tuple[tuple[int, int], ...]:
        """Parse the layout after the stamp (bounds-checked) and keep it; the arrays' offsets
        and counts."""
        c = _Cursor(data, 'joint state')
        c.pos = _HEAD + _STAMP.size
        c.skip_string()  # header.frame_id
        names = tuple(c.string() for _ in range(c.u32()))
        idx = index_map(names, self.joint_names)
        names_end = c.pos
        counts: list[tuple[int, bytes]] = []
        arrays: list[tuple[int, int]] = []
        for _ in JOINT_STATE_FIELDS:
            count_pos = _align(c.pos, 4)
            raw = c.doubles()
            counts.append((count_pos, bytes(data[count_pos:count_pos + 4])))
            arrays.append((c.pos - 8 * raw.size, raw.size))
        self._idx = idx
        self._identity = bool((idx == np.arange(len(names))).all())
        prefix = bytes(data[_HEAD + _STAMP.size:names_end])
        self._layout = (names_end, prefix, tuple(counts), tuple(arrays), c.pos)
        return tuple(arrays)

    def decode(self, data: bytes) -> tuple[int, JointArrays]:
        """``(stamp_ns, JointArrays)`` of one serialized JointState."""
        t_ns = _leading_stamp_ns(data, 'joint state')
        layout = self._layout
        if layout is not None and len(data) >= layout[4] \
                and data[_HEAD + _STAMP.size:layout[0]] == layout[1] \
                and all(data[p:p + 4] == b for p, b in layout[2]):
            arrays = layout[3]
        else:
            arrays = self._parse(data)
        n = len(self.joint_names)
        # Every float64 of XCDR1 sits at a multiple of 8 past the header: one view holds them.
        words = np.frombuffer(data, dtype=np.float64, count=(len(data) - _HEAD) // 8,
                              offset=_HEAD)
        out: list[Vector | None] = []
        for field, (offset, count) in zip(JOINT_STATE_FIELDS, arrays, strict=True):
            if field == 'effort' and count == 0:
                out.append(None)
                continue
            if count != n:
                raise InterfaceError(f'joint state {field} has {count} values for {n} names')
            first = (offset - _HEAD) // 8
            raw = words[first:first + n]
            v = raw.copy() if self._identity else raw[self._idx]
            check_finite(v, f'joint state {field}', self.joint_names)
            out.append(v)
        q, qdot, effort = out
        assert q is not None and qdot is not None
        return t_ns, JointArrays(t_ns / _NS_PER_S, q, qdot, effort)


def float64_array_from_bytes(data: bytes, n: int) -> Vector:
    """Float64MultiArray bytes -> a finite vector of exactly ``n`` values (``data_offset`` 0),
    the rules of :func:`fftsm_msgs_py.codecs.float64_array_to_numpy`."""
    c = _Cursor(data, 'Float64MultiArray')
    for _ in range(c.u32()):  # layout.dim: label, size, stride (not used)
        c.skip_string()
        c.u32()
        c.u32()
    offset = c.u32()
    if offset != 0:
        raise InterfaceError(f'Float64MultiArray data_offset must be 0, got {offset!r}')
    return vector(c.doubles(), n, 'Float64MultiArray data').copy()


def string_from_bytes(data: bytes, what: str = 'String') -> str:
    """std_msgs/String bytes -> the text."""
    return _Cursor(data, what).string()
