"""The CDR codecs of the 1 kHz topics, checked against three other implementations: rclpy's
(de)serializer, rosbags' and the message codecs, and against bytes taken off the wire."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from fftsm_msgs_py import codecs
from fftsm_msgs_py.cdr import (
    Float64ArrayWriter,
    JointStateReader,
    JointStateWriter,
    OdometryWriter,
    TFMessageWriter,
    clock_bytes,
    clock_from_bytes,
    float64_array_from_bytes,
    string_from_bytes,
)
from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_msgs_py.errors import InterfaceError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
FIELD_SETS = [(), ('position',), ('velocity',), ('effort',), ('position', 'velocity'),
              ('position', 'velocity', 'effort')]
# Names of every length modulo 4 (string padding), one non-ASCII.
ODD_NAMES = ('a', 'bc', 'def', 'ghij', 'klmno', 'gelenk_ä', 'j7')


def _arrays(rng: np.random.Generator, n: int, fields: tuple[str, ...]) -> dict[str, Any]:
    return {f: rng.normal(size=n) * 10.0 ** rng.integers(-3, 4) for f in fields}


@pytest.mark.parametrize('fields', FIELD_SETS)
@pytest.mark.parametrize('names', [JOINT_NAMES, ODD_NAMES])
def test_joint_state_bytes_deserialize_in_rclpy_and_rosbags_to_the_same_message(
        fields: tuple[str, ...], names: tuple[str, ...]) -> None:
    rng = np.random.default_rng(len(fields) + len(names[0]))
    for frame_id in ('', 'base', 'abc'):
        writer = JointStateWriter(names, fields, frame_id)
        for _ in range(5):
            t_ns = int(rng.integers(0, 2**31 - 1)) * 10**9 + int(rng.integers(0, 10**9))
            arrays = _arrays(rng, len(names), fields)
            data = writer.encode(t_ns, **arrays)
            msg = deserialize_message(data, JointState)
            bag = TYPESTORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
            for m in (msg, bag):
                assert (m.header.stamp.sec, m.header.stamp.nanosec) == divmod(t_ns, 10**9)
                assert m.header.frame_id == frame_id
                assert list(m.name) == list(names)
                for f in ('position', 'velocity', 'effort'):
                    expected = arrays.get(f, np.empty(0))
                    np.testing.assert_array_equal(np.asarray(getattr(m, f)), expected)


def test_joint_state_bytes_decode_like_the_message_codec_in_any_name_order() -> None:
    rng = np.random.default_rng(1)
    reader = JointStateReader(JOINT_NAMES)
    for k in range(40):
        order = list(rng.permutation(7)) if k % 3 else list(range(7))
        names = [JOINT_NAMES[i] for i in order]
        efforts = [] if k % 4 == 0 else rng.normal(size=7).tolist()
        msg = JointState(name=names, position=rng.normal(size=7).tolist(),
                         velocity=rng.normal(size=7).tolist(), effort=efforts)
        msg.header.stamp = codecs.ns_to_stamp(k * 1_000_000)
        msg.header.frame_id = 'x' * (k % 5)
        t_ns, got = reader.decode(serialize_message(msg))
        want = codecs.joint_state_to_arrays(msg, JOINT_NAMES)
        assert t_ns == k * 1_000_000 and got.stamp_s == want.stamp_s
        np.testing.assert_array_equal(got.q, want.q)
        np.testing.assert_array_equal(got.qdot, want.qdot)
        if want.effort is None:
            assert got.effort is None
        else:
            assert got.effort is not None
            np.testing.assert_array_equal(got.effort, want.effort)


def test_the_reader_round_trips_the_writer_and_returns_arrays_it_may_keep() -> None:
    writer = JointStateWriter(JOINT_NAMES)
    reader = JointStateReader(JOINT_NAMES)
    q = np.arange(7.0)
    t_ns, first = reader.decode(writer.encode(5, q, -q, 2 * q))
    assert t_ns == 5 and first.stamp_s == 5e-9
    reader.decode(writer.encode(6, q + 1, q, q))  # the writer's buffer and the cache change
    np.testing.assert_array_equal(first.q, q)
    np.testing.assert_array_equal(first.qdot, -q)
    first.q[0] = 99.0  # writable copies, not views of the received bytes


def _state(**overrides: Any) -> JointState:
    fields: dict[str, Any] = {'name': list(JOINT_NAMES), 'position': [0.0] * 7,
                              'velocity': [0.0] * 7, 'effort': []}
    fields.update(overrides)
    return JointState(**fields)


@pytest.mark.parametrize('overrides', [
    {'name': [*JOINT_NAMES[:6], 'elbow']},
    {'name': list(JOINT_NAMES[:6]), 'position': [0.0] * 6, 'velocity': [0.0] * 6},
    {'name': [*JOINT_NAMES[:6], JOINT_NAMES[0]]},
    {'position': [0.0] * 6},
    {'velocity': []},
    {'effort': [1.0] * 3},
    {'position': [0.0] * 8},
    {'velocity': [0.0] * 8},
    {'effort': [1.0] * 8},
    {'position': [0.0, 0.0, float('nan'), 0.0, 0.0, 0.0, 0.0]},
    {'velocity': [0.0, 0.0, 0.0, 0.0, float('inf'), 0.0, 0.0]},
    {'effort': [0.0] * 6 + [float('-inf')]},
])
def test_a_bad_joint_state_is_refused_with_the_message_codecs_reason(
        overrides: dict[str, Any]) -> None:
    msg = _state(**overrides)
    with pytest.raises(InterfaceError) as want:
        codecs.joint_state_to_arrays(msg, JOINT_NAMES)
    with pytest.raises(InterfaceError) as got:
        JointStateReader(JOINT_NAMES).decode(serialize_message(msg))
    assert str(got.value) == str(want.value)


def test_a_name_list_that_changes_is_decoded_again() -> None:
    reader = JointStateReader(JOINT_NAMES)
    q = np.arange(7.0)
    reader.decode(JointStateWriter(JOINT_NAMES).encode(0, q, q, q))
    backwards = JointStateWriter(JOINT_NAMES[::-1])
    _, state = reader.decode(backwards.encode(1, q, q, q))
    np.testing.assert_array_equal(state.q, q[::-1])
    with pytest.raises(InterfaceError, match='unknown joints'):
        reader.decode(JointStateWriter([f'x{i}' for i in range(7)], ('position',)).encode(
            2, np.zeros(7)))


def test_every_truncation_and_a_foreign_encapsulation_raise_interface_errors() -> None:
    q = np.arange(7.0)
    samples = [JointStateWriter(JOINT_NAMES).encode(3, q, q, q),
               Float64ArrayWriter(7).encode(q), Float64ArrayWriter(3, 'c_hat').encode(q[:3])]
    for k, data in enumerate(samples):
        for cut in range(len(data)):
            with pytest.raises(InterfaceError):
                if k == 0:
                    JointStateReader(JOINT_NAMES).decode(data[:cut])
                else:
                    float64_array_from_bytes(data[:cut], 7 if k == 1 else 3)
    with pytest.raises(InterfaceError, match='not little-endian plain CDR'):
        float64_array_from_bytes(b'\x00\x00\x00\x00' + samples[1][4:], 7)
    for data in (b'\x00\x00\x00\x00' + samples[0][4:], b'\x00\x00'):
        with pytest.raises(InterfaceError, match='not little-endian plain CDR'):
            JointStateReader(JOINT_NAMES).decode(data)


def test_a_huge_count_is_a_truncation_not_an_allocation() -> None:
    data = bytearray(Float64ArrayWriter(1).encode([1.0]))
    data[12:16] = (2**32 - 1).to_bytes(4, 'little')  # data count
    with pytest.raises(InterfaceError, match='truncated'):
        float64_array_from_bytes(bytes(data), 1)


def test_the_writers_refuse_what_the_message_codecs_refuse() -> None:
    writer = JointStateWriter(JOINT_NAMES, ('position',))
    with pytest.raises(InterfaceError, match='velocity given, but this writer sends it empty'):
        writer.encode(0, np.zeros(7), np.zeros(7))
    with pytest.raises(InterfaceError, match='position is missing'):
        writer.encode(0)
    with pytest.raises(InterfaceError, match='has 6 values, expected 7'):
        writer.encode(0, np.zeros(6))
    with pytest.raises(InterfaceError, match='must be a vector'):
        writer.encode(0, np.zeros((7, 1)))
    with pytest.raises(InterfaceError, match=r'not finite at index 3: nan'):
        writer.encode(0, [0, 0, 0, float('nan'), 0, 0, 0])
    with pytest.raises(InterfaceError, match='integer nanoseconds'):
        writer.encode(0.5, np.zeros(7))  # type: ignore[arg-type]
    with pytest.raises(InterfaceError, match=r'outside \[0, 2\^31\) s'):
        writer.encode(-1, np.zeros(7))
    with pytest.raises(InterfaceError, match='unknown JointState fields'):
        JointStateWriter(JOINT_NAMES, ('positions',))
    with pytest.raises(InterfaceError, match='cannot contain NUL'):
        JointStateWriter(('a\x00b',))
    with pytest.raises(InterfaceError, match=r'not finite at index 0: inf'):
        Float64ArrayWriter(2).encode([float('inf'), 0.0])


def test_huge_finite_values_are_not_refused() -> None:
    big = [1e200, -1e200, 1e308]
    np.testing.assert_array_equal(
        float64_array_from_bytes(Float64ArrayWriter(3).encode(big), 3), big)
    _, state = JointStateReader(JOINT_NAMES).decode(
        JointStateWriter(JOINT_NAMES, ('position', 'velocity')).encode(
            0, np.full(7, 1e300), np.full(7, -1e300)))
    np.testing.assert_array_equal(state.q, np.full(7, 1e300))


@pytest.mark.parametrize('label', [None, 'c_hat', 'timing'])
def test_float64_array_bytes_match_the_message_codec(label: str | None) -> None:
    x = np.random.default_rng(2).normal(size=4)
    data = Float64ArrayWriter(4, label).encode(x)
    msg = deserialize_message(data, Float64MultiArray)
    want = codecs.numpy_to_float64_array(x, label=label)
    assert msg.layout == want.layout
    np.testing.assert_array_equal(msg.data, x)
    bag = TYPESTORE.deserialize_cdr(data, 'std_msgs/msg/Float64MultiArray')
    np.testing.assert_array_equal(bag.data, x)
    np.testing.assert_array_equal(float64_array_from_bytes(serialize_message(want), 4),
                                  codecs.float64_array_to_numpy(want, 4))


def test_float64_array_decoding_refuses_what_the_message_codec_refuses() -> None:
    cases = [Float64MultiArray(data=[1.0] * 6), Float64MultiArray(data=[1.0, float('nan')] * 3
                                                                  + [0.0])]
    offset = Float64MultiArray(data=[1.0] * 7)
    offset.layout.data_offset = 2
    offset.layout.dim = [MultiArrayDimension(label='x', size=7, stride=7)]
    for msg in [*cases, offset]:
        with pytest.raises(InterfaceError) as want:
            codecs.float64_array_to_numpy(msg, 7)
        with pytest.raises(InterfaceError) as got:
            float64_array_from_bytes(serialize_message(msg), 7)
        assert str(got.value) == str(want.value)


def test_clock_bytes_are_a_clock_message() -> None:
    for t_ns in (0, 1, 999_999_999, 1_000_000_000, 12_345_678_901_234):
        msg = deserialize_message(clock_bytes(t_ns), Clock)
        assert (msg.clock.sec, msg.clock.nanosec) == divmod(t_ns, 10**9)


def test_clock_from_bytes_reads_rclpys_clock_messages_and_refuses_cut_ones() -> None:
    from builtin_interfaces.msg import Time

    for sec, nanosec in ((0, 0), (0, 1), (1, 999_999_999), (2_000_000, 5)):
        data = serialize_message(Clock(clock=Time(sec=sec, nanosec=nanosec)))
        assert clock_from_bytes(data) == sec * 10**9 + nanosec
    with pytest.raises(InterfaceError, match='clock'):
        clock_from_bytes(clock_bytes(5)[:8])


@pytest.mark.ros  # (DDS in this process: the ROS loops run it)
def test_bytes_off_the_wire_decode_and_our_bytes_arrive_as_messages() -> None:
    """Through DDS (loopback, the test domain): an ordinary publisher to a raw reader, and our
    bytes to an ordinary subscriber."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from fftsm_msgs_py.qos import STREAM_QOS

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('cdr_wire_test', context=context)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        raw: list[bytes] = []
        typed: list[JointState] = []
        node.create_subscription(JointState, '/cdr_test_raw', raw.append, STREAM_QOS, raw=True)
        node.create_subscription(JointState, '/cdr_test_typed', typed.append, STREAM_QOS)
        pub_msg = node.create_publisher(JointState, '/cdr_test_raw', STREAM_QOS)
        pub_raw = node.create_publisher(JointState, '/cdr_test_typed', STREAM_QOS)
        deadline = time.monotonic() + 20.0
        while (pub_msg.get_subscription_count() < 1 or pub_raw.get_subscription_count() < 1) \
                and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        sent = [_state(effort=[]), _state(velocity=[0.5] * 7, effort=[1.5] * 7),
                _state(name=list(JOINT_NAMES[::-1]), position=list(range(7)))]
        writer = JointStateWriter(JOINT_NAMES, ('position', 'velocity'))
        for k, msg in enumerate(sent):
            pub_msg.publish(msg)
            pub_raw.publish(writer.encode(k, np.full(7, k), np.full(7, -k)))
        while (len(raw) < 3 or len(typed) < 3) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert len(raw) == 3 and len(typed) == 3
    reader = JointStateReader(JOINT_NAMES)
    for data, msg in zip(raw, sent, strict=True):
        _, got = reader.decode(data)
        want = codecs.joint_state_to_arrays(msg, JOINT_NAMES)
        np.testing.assert_array_equal(got.q, want.q)
        np.testing.assert_array_equal(got.qdot, want.qdot)
        assert (got.effort is None) == (want.effort is None)
    for k, msg in enumerate(typed):
        assert msg.header.stamp.nanosec == k and list(msg.name) == list(JOINT_NAMES)
        np.testing.assert_array_equal(msg.position, np.full(7, k))
        np.testing.assert_array_equal(msg.velocity, np.full(7, -k))
        assert len(msg.effort) == 0


def test_odometry_bytes_are_the_message_codecs_odometry() -> None:
    rng = np.random.default_rng(3)
    writer = OdometryWriter()
    for k in range(10):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        p, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        data = writer.encode(k * 10_000_000, p, quat, v, w)
        want = codecs.arrays_to_odometry(k * 10_000_000, p, quat, v, w)
        assert deserialize_message(data, Odometry) == want
        bag = TYPESTORE.deserialize_cdr(data, 'nav_msgs/msg/Odometry')
        assert (bag.header.frame_id, bag.child_frame_id) == (want.header.frame_id,
                                                             want.child_frame_id)
        np.testing.assert_array_equal(
            [bag.pose.pose.orientation.w, bag.twist.twist.angular.z], [quat[3], w[2]])


def test_odometry_bytes_refuse_what_the_message_codec_refuses() -> None:
    good = (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3))
    for i, bad in ((1, np.array([0.0, 0.0, 0.0, 2.0])), (0, np.array([0.0, np.nan, 0.0])),
                   (2, np.zeros(2)), (3, np.array([np.inf, 0.0, 0.0]))):
        args = list(good)
        args[i] = bad
        with pytest.raises(InterfaceError) as want:
            codecs.arrays_to_odometry(0, *args)
        with pytest.raises(InterfaceError) as got:
            OdometryWriter().encode(0, *args)
        assert str(got.value) == str(want.value)


def test_all_finite_agrees_with_numpy_on_every_kind_of_entry() -> None:
    from fftsm_msgs_py.finite import all_finite

    rng = np.random.default_rng(4)
    specials = [0.0, -0.0, 1e-320, 1e308, -1e308, np.inf, -np.inf, np.nan]
    for size in (1, 3, 7, 13):
        for _ in range(200):
            v = rng.normal(size=size) * 10.0 ** rng.integers(-300, 300, size=size)
            if rng.random() < 0.5:
                v[rng.integers(size)] = specials[rng.integers(len(specials))]
            assert all_finite(v) == bool(np.isfinite(v).all()), v
            assert all_finite(v[::2]) == bool(np.isfinite(v[::2]).all()), v  # a strided view
            matrix = np.outer(v, np.ones(2))
            assert all_finite(matrix) == bool(np.isfinite(matrix).all()), v
    assert all_finite(np.zeros(0))


def test_a_joint_state_with_an_invalid_stamp_is_refused() -> None:
    data = bytearray(JointStateWriter(JOINT_NAMES).encode(0, *(np.zeros(7),) * 3))
    data[8:12] = (10**9).to_bytes(4, 'little')  # nanosec out of range
    with pytest.raises(InterfaceError, match='invalid joint state stamp'):
        JointStateReader(JOINT_NAMES).decode(bytes(data))


def _tf_message(t_ns: int, frames: list[tuple[str, str]], values: np.ndarray) -> Any:
    types = TYPESTORE.types
    stamp = types['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return types['tf2_msgs/msg/TFMessage'](transforms=[
        types['geometry_msgs/msg/TransformStamped'](
            header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=parent),
            child_frame_id=child,
            transform=types['geometry_msgs/msg/Transform'](
                translation=types['geometry_msgs/msg/Vector3'](x=v[0], y=v[1], z=v[2]),
                rotation=types['geometry_msgs/msg/Quaternion'](x=v[3], y=v[4], z=v[5],
                                                               w=v[6])))
        for (parent, child), v in zip(frames, values, strict=True)])


@pytest.mark.parametrize('count', [0, 1, 5])
def test_tf_message_bytes_are_rosbags_serialization_byte_for_byte(count: int) -> None:
    rng = np.random.default_rng(count)
    names = [(ODD_NAMES[k % 7], ODD_NAMES[(3 * k + 1) % 7] + str(k)) for k in range(count)]
    writer = TFMessageWriter(names)
    stamps = np.array([0, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789])
    values = rng.normal(size=(stamps.size, count, 7))
    rows = writer.encode_many(stamps, values)
    assert rows.shape == (stamps.size, writer.size)
    for t_ns, row, v in zip(stamps.tolist(), rows, values, strict=True):
        want = TYPESTORE.serialize_cdr(_tf_message(t_ns, names, v), 'tf2_msgs/msg/TFMessage')
        assert row.tobytes() == bytes(want)
        assert writer.encode(t_ns, v) == bytes(want)


def test_tf_message_writing_refuses_what_no_message_can_carry() -> None:
    writer = TFMessageWriter([('world', 'base_link')])
    good = np.array([[[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]])
    with pytest.raises(InterfaceError, match=r'transforms of shape \(1, 1, 6\)'):
        writer.encode_many([0], good[..., :6])
    with pytest.raises(InterfaceError, match='at stamp 5 ns is not finite'):
        writer.encode_many([5], np.where(np.arange(7) == 2, np.nan, good))
    with pytest.raises(InterfaceError, match='do not fit builtin_interfaces/Time'):
        writer.encode_many([-1], good)
    with pytest.raises(InterfaceError, match='cannot contain NUL'):
        TFMessageWriter([('a\x00', 'b')])


def test_string_bytes_decode_to_rosbags_text() -> None:
    text = 'a robot <description> ä'
    data = bytes(TYPESTORE.serialize_cdr(TYPESTORE.types['std_msgs/msg/String'](data=text),
                                         'std_msgs/msg/String'))
    assert string_from_bytes(data) == text
    with pytest.raises(InterfaceError, match='truncated'):
        string_from_bytes(data[:-3])


# --- from the survivors of config/mutation/cdr.toml (docs/testing.md) -------------------------

def test_a_joint_state_of_the_layout_just_read_is_not_parsed_again(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The class's promise: every message of one publisher after the first is read at the
    offsets kept (one parse), and a message whose layout differs is parsed again."""
    parses = []
    real = JointStateReader._parse

    def counted(self: JointStateReader, data: bytes) -> Any:
        parses.append(len(data))
        return real(self, data)

    monkeypatch.setattr(JointStateReader, '_parse', counted)
    reader = JointStateReader(JOINT_NAMES)
    writer = JointStateWriter(JOINT_NAMES)
    for k in range(3):
        _, state = reader.decode(writer.encode(k, np.full(7, k), np.full(7, -k), np.ones(7)))
        np.testing.assert_array_equal(state.q, np.full(7, k))
    assert len(parses) == 1
    # Trailing bytes (allowed) do not change the layout either.
    _, state = reader.decode(writer.encode(5, np.full(7, 5.0), np.zeros(7), np.ones(7))
                             + bytes(8))
    assert len(parses) == 1
    np.testing.assert_array_equal(state.q, np.full(7, 5.0))
    # The same names with the efforts sent empty: the counts differ, so it is parsed again.
    _, state = reader.decode(JointStateWriter(JOINT_NAMES, ('position', 'velocity')).encode(
        3, np.full(7, 3.0), np.zeros(7)))
    assert len(parses) == 2 and state.effort is None
    np.testing.assert_array_equal(state.q, np.full(7, 3.0))


def test_a_layout_kept_is_not_used_for_a_message_whose_counts_differ() -> None:
    """Each of the three counts is compared where it is: a message with the kept frame_id and
    names but another count is read by its own layout."""
    reader = JointStateReader(JOINT_NAMES)
    full = JointStateWriter(JOINT_NAMES).encode(0, np.arange(7.0), -np.arange(7.0),
                                                np.full(7, 9.0))
    reader.decode(full)
    for fields in (('position', 'velocity'), ('position',), ('velocity', 'effort')):
        data = JointStateWriter(JOINT_NAMES, fields).encode(
            1, **{f: np.full(7, 1.0 + i) for i, f in enumerate(fields)})
        try:
            _, state = reader.decode(data)
        except InterfaceError as err:  # (a missing position or velocity)
            assert 'has 0 values for 7 names' in str(err), fields
            reader.decode(full)  # (the kept layout is the full one again)
            continue
        assert fields == ('position', 'velocity')
        assert state.effort is None
        np.testing.assert_array_equal(state.qdot, np.full(7, 2.0))
        reader.decode(full)


def test_a_foreign_encapsulation_is_refused_by_every_reader() -> None:
    """Big-endian CDR (00 00) with a stamp long enough to read: refused by the clock reader,
    which reads the stamp only, and by a joint-state reader that has a layout kept."""
    good = clock_bytes(5)
    # CDR_BE, PL_CDR_LE, XCDR2's PLAIN_CDR2_LE, and two that are none.
    for head in (b'\x00\x00', b'\x00\x03', b'\x00\x07', b'\x01\x00', b'\x01\x01'):
        with pytest.raises(InterfaceError, match='not little-endian plain CDR'):
            clock_from_bytes(head + good[2:])
    reader = JointStateReader(JOINT_NAMES)
    data = JointStateWriter(JOINT_NAMES).encode(0, *(np.zeros(7),) * 3)
    reader.decode(data)
    with pytest.raises(InterfaceError, match='not little-endian plain CDR'):
        reader.decode(b'\x00\x00' + data[2:])


def test_the_encapsulation_refused_is_named_by_its_four_bytes() -> None:
    data = b'\x00\x00\x00\x00\x07\x08' + bytes(10)
    with pytest.raises(InterfaceError) as info:
        float64_array_from_bytes(data, 1)
    assert str(info.value) == ("Float64MultiArray: not little-endian plain CDR (encapsulation "
                               "'00000000', expected '00010000')")


def test_a_string_without_its_nul_is_refused() -> None:
    good = bytes(TYPESTORE.serialize_cdr(TYPESTORE.types['std_msgs/msg/String'](data='abc'),
                                         'std_msgs/msg/String'))
    assert good[-1:] == b'\x00'
    for last in (b'x', b'\x01', b'\xff'):
        with pytest.raises(InterfaceError, match='lacks its NUL'):
            string_from_bytes(good[:-1] + last)


def test_tf_stamps_must_be_one_dimensional() -> None:
    writer = TFMessageWriter([('world', 'base_link')])
    one = np.array([[[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]])
    for stamps in (np.int64(5), np.array([[5]])):
        with pytest.raises(InterfaceError, match='transforms of shape'):
            writer.encode_many(stamps, one)


def test_tf_stamps_up_to_the_last_second_of_int32_are_written() -> None:
    """builtin_interfaces/Time holds int32 seconds: 2^31 - 1 s and 999 999 999 ns is the last
    stamp it can carry, 2^31 s the first it cannot."""
    writer = TFMessageWriter([('world', 'base_link')])
    one = np.array([[[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]])
    last = (2**31 - 1) * 10**9 + 999_999_999
    row = writer.encode_many([last], one)[0].tobytes()
    want = TYPESTORE.serialize_cdr(_tf_message(last, [('world', 'base_link')], one[0]),
                                   'tf2_msgs/msg/TFMessage')
    assert row == bytes(want)
    for too_late in (last + 1, 2**32 * 10**9):
        with pytest.raises(InterfaceError, match='do not fit builtin_interfaces/Time'):
            writer.encode_many([too_late], one)


def test_a_non_finite_transform_is_named_by_the_first_stamp_that_has_one() -> None:
    writer = TFMessageWriter([('world', 'base_link')])
    values = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (3, 1, 1))
    values[1, 0, 0] = values[2, 0, 1] = np.nan
    with pytest.raises(InterfaceError) as info:
        writer.encode_many([10, 20, 30], values)
    assert str(info.value) == ('a transform at stamp 20 ns is not finite: '
                               '[[nan, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]')


def _decoded(reader: JointStateReader, data: bytes) -> Any:
    """What ``reader`` makes of ``data``: the stamp and arrays, or the error's text."""
    try:
        t_ns, state = reader.decode(data)
    except InterfaceError as err:
        return str(err)
    return t_ns, [None if v is None else v.tolist() for v in (state.q, state.qdot, state.effort)]


@pytest.mark.parametrize('names', [JOINT_NAMES, ODD_NAMES, ('a', 'b', 'c', 'd', 'e', 'f', 'gh')])
def test_a_reader_with_a_layout_kept_decodes_every_message_as_a_fresh_reader(
        names: tuple[str, ...]) -> None:
    """After any message (its layout kept, even one it refused), the next one reads as it would
    in a reader of its own: every pair of field sets, for name lists that put the counts at
    each alignment, and every cut of a message after the same message whole."""
    rng = np.random.default_rng(len(''.join(names)))
    # Random values and zeros (whose bytes, like the padding, are all 0), each also with
    # trailing zero bytes (allowed): a count compared at the wrong place sees only zeros.
    messages = [JointStateWriter(names, fields).encode(
        k, **{f: v * scale for f, v in _arrays(rng, 7, fields).items()}) + tail
        for k, fields in enumerate(FIELD_SETS) for scale in (1.0, 0.0)
        for tail in (b'', bytes(64))]
    for kept in messages:
        for data in messages:
            reader = JointStateReader(names)
            _decoded(reader, kept)
            assert _decoded(reader, data) == _decoded(JointStateReader(names), data)
    whole = messages[-4]  # (all three fields)
    reader = JointStateReader(names)
    for cut in range(len(whole)):
        reader.decode(whole)
        with pytest.raises(InterfaceError):
            reader.decode(whole[:cut])


def test_a_string_that_is_not_utf8_is_refused() -> None:
    data = clock_bytes(0)[:4] + (4).to_bytes(4, 'little') + b'a\xff\xfe\x00'
    assert string_from_bytes(data[:8] + b'abc\x00') == 'abc'
    with pytest.raises(InterfaceError, match='a string at byte 4 is not UTF-8'):
        string_from_bytes(data)


def test_a_joint_state_of_hundreds_of_joints_round_trips() -> None:
    """Past the few hundred small integers CPython keeps one object of: the counts are compared
    by value."""
    names = [f'joint_{i}' for i in range(300)]
    q, qdot = np.arange(300.0), -np.arange(300.0)
    _, state = JointStateReader(names).decode(
        JointStateWriter(names, ('position', 'velocity')).encode(7, q, qdot))
    np.testing.assert_array_equal(state.q, q)
    np.testing.assert_array_equal(state.qdot, qdot)
    assert state.effort is None


def test_a_message_cut_after_its_encapsulation_is_a_truncation() -> None:
    """Four bytes are a header and nothing else; fewer are no CDR at all."""
    with pytest.raises(InterfaceError, match='truncated at byte 4 of 4'):
        float64_array_from_bytes(b'\x00\x01\x00\x00', 1)
    for short in (b'', b'\x00', b'\x00\x01', b'\x00\x01\x00'):
        with pytest.raises(InterfaceError, match='not little-endian plain CDR'):
            float64_array_from_bytes(short, 1)


def test_tf_transforms_of_any_other_shape_are_refused() -> None:
    writer = TFMessageWriter([('world', 'base_link')])
    for shape in ((1, 1, 8), (1, 2, 7), (2, 1, 7), (1, 1, 6), (1, 0, 7), (1, 7)):
        with pytest.raises(InterfaceError, match='transforms of shape'):
            writer.encode_many([5], np.zeros(shape))


def test_a_stamp_past_its_nanoseconds_range_or_before_zero_is_refused() -> None:
    for sec, nanosec in ((0, 10**9), (0, 10**9 + 1), (0, 2**32 - 1), (-1, 0), (-2, 5),
                         (-2**31, 0)):
        data = bytearray(clock_bytes(0))
        data[4:12] = sec.to_bytes(4, 'little', signed=True) + nanosec.to_bytes(4, 'little')
        with pytest.raises(InterfaceError, match=f'invalid clock stamp sec={sec} '):
            clock_from_bytes(bytes(data))


def test_a_frame_id_of_length_zero_is_refused() -> None:
    """A CDR string's length counts its NUL, so it is at least 1: a joint state whose frame_id
    says 0, the rest of it well formed, is not read."""
    from fftsm_msgs_py.cdr import _Template

    def message(frame_id_length: int) -> bytes:
        t = _Template()
        t.buf += bytes(8)  # the stamp
        t.u32(frame_id_length)
        t.buf += b'\x00' * frame_id_length  # ('' and its NUL when 1)
        t.u32(7)
        for name in JOINT_NAMES:
            t.string(name)
        for _ in range(3):
            a, b = t.doubles(7)
            t.buf[a:b] = np.arange(7.0).tobytes()
        return bytes(t.buf)

    _, state = JointStateReader(JOINT_NAMES).decode(message(1))
    np.testing.assert_array_equal(state.q, np.arange(7.0))
    with pytest.raises(InterfaceError, match='truncated at byte 16 of'):
        JointStateReader(JOINT_NAMES).decode(message(0))
