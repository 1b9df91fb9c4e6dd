"""``fftsm_msgs_py.cdr_batch``: many messages decoded at once give, row for row, what rosbags'
own deserializer gives message by message, whatever mix of layouts the messages have."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from fftsm_msgs_py import cdr_batch
from fftsm_msgs_py.errors import InterfaceError
from fftsm_tools.recording.bag import typestore

NAMES = [f'j{i}' for i in range(4)]


def _raw(msgtype: str, **fields: Any) -> bytes:
    store = typestore()
    return bytes(store.serialize_cdr(store.types[msgtype](**fields), msgtype))


def _header(t_ns: int, frame: str = '') -> Any:
    types = typestore().types
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame)


def _joint_state(t_ns: int, names: list[str], position: Any, velocity: Any, effort: Any,
                 frame: str = '') -> bytes:
    return _raw('sensor_msgs/msg/JointState', header=_header(t_ns, frame), name=names,
                position=np.asarray(position, float), velocity=np.asarray(velocity, float),
                effort=np.asarray(effort, float))


def test_joint_states_of_several_layouts_are_read_as_rosbags_reads_each() -> None:
    rng = np.random.default_rng(0)
    messages, want = [], []
    for k in range(40):
        q, qdot, effort = rng.normal(size=(3, 4))
        names = NAMES if k % 3 else NAMES[::-1]  # another order: another layout
        order = [names.index(n) for n in NAMES]
        inv = np.argsort(order)
        empty = k % 5 == 0  # no effort: another length
        frame = 'base' if k == 7 else ''  # another frame id: the same length, other bytes
        messages.append(_joint_state(k * 1_000_003, names, q[inv], qdot[inv],
                                     [] if empty else effort[inv], frame))
        want.append((k * 1_000_003, q, qdot, None if empty else effort))
    got = cdr_batch.joint_states(messages, NAMES)
    for row, (t_ns, q, qdot, effort) in enumerate(want):
        assert got.stamp_ns[row] == t_ns
        np.testing.assert_array_equal(got.position[row], q)
        np.testing.assert_array_equal(got.velocity[row], qdot)
        assert got.present['effort'][row] == (effort is not None)
        if effort is not None:
            np.testing.assert_array_equal(got.effort[row], effort)
        else:
            assert np.isnan(got.effort[row]).all()
    assert cdr_batch.joint_state_names(messages[0]) == tuple(NAMES[::-1])


def test_joint_states_of_other_joints_or_lengths_are_refused() -> None:
    other = _joint_state(0, ['a', 'b', 'c', 'd'], np.zeros(4), np.zeros(4), [])
    with pytest.raises(InterfaceError, match='unknown joints'):
        cdr_batch.joint_states([other], NAMES)
    short = _joint_state(0, NAMES, np.zeros(3), np.zeros(4), [])
    with pytest.raises(InterfaceError, match='position has 3 values for 4 names'):
        cdr_batch.joint_states([short], NAMES)
    with pytest.raises(InterfaceError, match='truncated'):
        cdr_batch.joint_states([_joint_state(0, NAMES, np.zeros(4), np.zeros(4), [])[:30]],
                               NAMES)


def test_float64_arrays_keep_rows_of_the_size_asked_for_and_say_the_others() -> None:
    types = typestore().types

    def array(data: Any, label: str = '', offset: int = 0) -> bytes:
        data = np.asarray(data, float)
        dims = [types['std_msgs/msg/MultiArrayDimension'](label=label, size=data.size,
                                                          stride=data.size)] if label else []
        layout = types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=offset)
        return _raw('std_msgs/msg/Float64MultiArray', layout=layout, data=data)

    rng = np.random.default_rng(1)
    rows = rng.normal(size=(6, 3))
    messages = [array(rows[0]), array(rows[1], 'c_hat'), array(rows[2]), array([1.0, 2.0]),
                array(rows[4], offset=2), array(rows[5])]
    got = cdr_batch.float64_arrays(messages, 3)
    assert got.sizes.tolist() == [3, 3, 3, 2, 3, 3]
    assert got.data_offset.tolist() == [0, 0, 0, 0, 2, 0]
    keep = [0, 1, 2, 4, 5]
    np.testing.assert_array_equal(got.data[keep], rows[keep])
    assert np.isnan(got.data[3]).all()


def test_odometry_rows_are_the_pose_and_twist_of_each_message() -> None:
    rng = np.random.default_rng(2)
    values = rng.normal(size=(5, 13))
    messages = [_odometry_message(k * 10, v, 'base_link' if k != 3 else 'other_base',
                                  pose_covariance=rng.normal(size=36))
                for k, v in enumerate(values)]
    stamps, got = cdr_batch.odometry(messages)
    assert stamps.tolist() == [0, 10, 20, 30, 40]
    np.testing.assert_array_equal(got, values)


# --- from the survivors of config/mutation/cdr_batch.toml (docs/testing.md) -------------------
# Every expected value below is the input the message was serialized from (by rosbags), or
# a stamp's integer ns computed here as sec * 10**9 + nanosec.


def _stamped_joint_state(sec: int, nanosec: int, q: Any = (0.0,) * 4) -> bytes:
    types = typestore().types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id='')
    return _raw('sensor_msgs/msg/JointState', header=header, name=NAMES,
                position=np.asarray(q, float), velocity=np.zeros(4), effort=np.zeros(0))


def _odometry_message(t_ns: int, v: Any, child: str = 'base_link',
                      pose_covariance: Any = None) -> bytes:
    """Odometry stamped ``t_ns`` with pose and twist ``v`` (13 values), the pose's covariance
    ``pose_covariance`` (default zeros), the twist's zeros."""
    types = typestore().types
    vec = types['geometry_msgs/msg/Vector3']
    pose = types['geometry_msgs/msg/Pose'](
        position=types['geometry_msgs/msg/Point'](x=v[0], y=v[1], z=v[2]),
        orientation=types['geometry_msgs/msg/Quaternion'](x=v[3], y=v[4], z=v[5], w=v[6]))
    twist = types['geometry_msgs/msg/Twist'](linear=vec(x=v[7], y=v[8], z=v[9]),
                                             angular=vec(x=v[10], y=v[11], z=v[12]))
    return _raw('nav_msgs/msg/Odometry', header=_header(t_ns, 'world'), child_frame_id=child,
                pose=types['geometry_msgs/msg/PoseWithCovariance'](
                    pose=pose,
                    covariance=np.zeros(36) if pose_covariance is None else pose_covariance),
                twist=types['geometry_msgs/msg/TwistWithCovariance'](twist=twist,
                                                                     covariance=np.zeros(36)))


def _float64_array(data: Any, label: str = '', offset: int = 0) -> bytes:
    types = typestore().types
    data = np.asarray(data, float)
    dims = [types['std_msgs/msg/MultiArrayDimension'](label=label, size=data.size,
                                                      stride=data.size)] if label else []
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=offset)
    return _raw('std_msgs/msg/Float64MultiArray', layout=layout, data=data)


def test_stamps_past_the_first_second_are_whole_seconds_and_nanoseconds() -> None:
    # Every earlier test's stamps were under a second: sec * 10**9 went unchecked.
    stamps = [(1, 0), (1, 999_999_999), (2, 5), (2**31 - 1, 999_999_999), (0, 999_999_999)]
    got = cdr_batch.joint_states([_stamped_joint_state(s, ns) for s, ns in stamps], NAMES)
    assert got.stamp_ns.tolist() == [s * 10**9 + ns for s, ns in stamps]
    assert got.stamp_ns.dtype == np.int64
    odom_ns, _ = cdr_batch.odometry([_odometry_message(s * 10**9 + ns, np.arange(13.0))
                                     for s, ns in stamps])
    assert odom_ns.tolist() == [s * 10**9 + ns for s, ns in stamps]


@pytest.mark.parametrize(('sec', 'nanosec'), [(-1, 0), (-1, 999_999_999), (0, 1_000_000_000),
                                              (3, 2**32 - 1), (-(2**31), 0)])
def test_a_stamp_out_of_range_is_refused(sec: int, nanosec: int) -> None:
    good = _stamped_joint_state(1, 0)
    for messages in ([_stamped_joint_state(sec, nanosec)],
                     [good, _stamped_joint_state(sec, nanosec), good]):
        with pytest.raises(InterfaceError,
                           match=f'invalid joint state stamp sec={sec} nanosec={nanosec}$'):
            cdr_batch.joint_states(messages, NAMES)


def test_the_error_names_the_first_invalid_stamp_as_reading_one_by_one_would() -> None:
    messages = [_stamped_joint_state(1, 0), _stamped_joint_state(-1, 7),
                _stamped_joint_state(0, 10**9), _stamped_joint_state(-5, 3)]
    with pytest.raises(InterfaceError, match='sec=-1 nanosec=7$'):
        cdr_batch.joint_states(messages, NAMES)


def _foreign(data: bytes, byte: int, value: int) -> bytes:
    out = bytearray(data)
    out[byte] = value
    return bytes(out)


@pytest.mark.parametrize(('byte', 'value'), [(0, 1), (1, 0), (0, 0x80)])
def test_a_message_of_another_encapsulation_among_good_ones_is_refused(byte: int,
                                                                       value: int) -> None:
    # (1, 0): big-endian CDR with a little-endian body; byte 0 is 0 in every CDR id. Both bytes
    # are compared with the first message's, or the cursor's refusal is never reached.
    states = [_stamped_joint_state(1, k) for k in range(3)]
    odoms = [_odometry_message(k, np.arange(13.0)) for k in range(3)]
    arrays = [_float64_array([1.0, 2.0, 3.0]) for _ in range(3)]
    match = 'not little-endian plain CDR'
    with pytest.raises(InterfaceError, match=match):
        cdr_batch.joint_states([*states[:2], _foreign(states[2], byte, value)], NAMES)
    with pytest.raises(InterfaceError, match=match):
        cdr_batch.odometry([*odoms[:2], _foreign(odoms[2], byte, value)])
    with pytest.raises(InterfaceError, match=match):
        cdr_batch.float64_arrays([*arrays[:2], _foreign(arrays[2], byte, value)], 3)


def test_float64_arrays_of_one_length_and_two_layouts_are_read_each_by_its_own() -> None:
    # 5 values without a dimension and 3 values with one are both 56 bytes. The first's
    # layout bytes are all <= the second's and, with two leading zeros, the second's are all
    # >= the first's where the first has values: a comparison that is not equality groups them.
    five = [0.0, 0.0, 1.5, -2.5, 3.5]
    a, b = _float64_array(five), _float64_array([7.0, 8.0, 9.0], 'x')
    assert len(a) == len(b)
    for messages, sizes in (([a, b], [5, 3]), ([b, a], [3, 5])):
        got5 = cdr_batch.float64_arrays(messages, 5)
        got3 = cdr_batch.float64_arrays(messages, 3)
        assert got5.sizes.tolist() == sizes and got3.sizes.tolist() == sizes
        assert got5.data_offset.tolist() == [0, 0]
        i5, i3 = sizes.index(5), sizes.index(3)
        assert got5.data[i5].tolist() == five and np.isnan(got5.data[i3]).all()
        assert got3.data[i3].tolist() == [7.0, 8.0, 9.0] and np.isnan(got3.data[i5]).all()


def test_float64_arrays_longer_than_asked_are_rows_of_nan_with_their_size() -> None:
    got = cdr_batch.float64_arrays([_float64_array([1.0, 2.0, 3.0, 4.0]),
                                    _float64_array([5.0, 6.0, 7.0])], 3)
    assert got.sizes.tolist() == [4, 3]
    assert np.isnan(got.data[0]).all() and got.data[1].tolist() == [5.0, 6.0, 7.0]


def test_many_joints_past_cpythons_small_integers() -> None:
    # Sizes are compared by value: 300 is not one object in CPython as 4 is.
    names = [f'joint_{i}' for i in range(300)]
    q, qdot = np.arange(300.0), -np.arange(300.0)
    msg = _raw('sensor_msgs/msg/JointState', header=_header(5), name=names, position=q,
               velocity=qdot, effort=np.zeros(0))
    got = cdr_batch.joint_states([msg, msg], names)
    assert got.position.tolist() == [q.tolist()] * 2
    assert got.velocity.tolist() == [qdot.tolist()] * 2
    rows = cdr_batch.float64_arrays([_float64_array(q)], 300)
    assert rows.sizes.tolist() == [300] and rows.data[0].tolist() == q.tolist()


def test_an_empty_field_before_a_full_one_leaves_the_full_one_read() -> None:
    q, qdot, effort = np.arange(4.0), np.arange(4.0) + 10, np.arange(4.0) + 20
    messages = [_joint_state(1, NAMES, [], qdot, effort), _joint_state(2, NAMES, q, [], effort),
                _joint_state(3, NAMES, [], [], effort)]
    got = cdr_batch.joint_states(messages, NAMES)
    assert got.present['position'].tolist() == [False, True, False]
    assert got.present['velocity'].tolist() == [True, False, False]
    assert got.present['effort'].tolist() == [True, True, True]
    assert got.effort.tolist() == [effort.tolist()] * 3
    assert got.velocity[0].tolist() == qdot.tolist() and got.position[1].tolist() == q.tolist()
    assert np.isnan(got.position[[0, 2]]).all() and np.isnan(got.velocity[1:]).all()


def test_a_field_longer_than_the_names_is_refused() -> None:
    long = _joint_state(0, NAMES, np.zeros(4), np.zeros(5), [])
    with pytest.raises(InterfaceError, match='velocity has 5 values for 4 names'):
        cdr_batch.joint_states([long], NAMES)


def _counting(parse: Any) -> tuple[list[int], Any]:
    calls: list[int] = []

    def counted(data: Any) -> Any:
        calls.append(len(data))
        return parse(data)
    return calls, counted


def test_the_messages_of_one_layout_are_one_group_parsed_once() -> None:
    # The module's reason: one parse and one byte comparison for a publisher's messages,
    # whatever their stamps and values (a group per message still decodes right, slowly).
    rng = np.random.default_rng(3)
    values = rng.normal(size=(30, 3, 4))
    stamps = [k * 333_333_337 for k in range(30)]  # seconds and nanoseconds both change
    messages = [_joint_state(t, NAMES, *v) for t, v in zip(stamps, values, strict=True)]
    calls, parse = _counting(cdr_batch._joint_state_layout)
    groups = cdr_batch._groups(messages, parse)
    assert len(calls) == 1 and len(groups) == 1
    assert groups[0][0].tolist() == list(range(30))
    got = cdr_batch.joint_states(messages, NAMES)
    assert got.stamp_ns.tolist() == stamps
    np.testing.assert_array_equal(got.position, values[:, 0])
    np.testing.assert_array_equal(got.velocity, values[:, 1])
    np.testing.assert_array_equal(got.effort, values[:, 2])
    arrays = [_float64_array(v[0]) for v in values]
    calls, parse = _counting(cdr_batch._float64_array_layout)
    assert len(cdr_batch._groups(arrays, parse)) == 1 and len(calls) == 1
    odoms = [_odometry_message(t, rng.normal(size=13)) for t in stamps]
    calls, parse = _counting(cdr_batch._odometry_layout)
    assert len(cdr_batch._groups(odoms, parse)) == 1 and len(calls) == 1


def test_past_max_groups_layouts_the_rest_are_parsed_one_by_one_and_read_the_same() -> None:
    # Layouts by frame id (each 4 bytes longer: another length); every layout twice, the
    # second round after the first. The first _MAX_GROUPS layouts are a group of two each;
    # the others' messages are a group each, in order.
    layouts = cdr_batch._MAX_GROUPS + 4
    rng = np.random.default_rng(4)
    values = rng.normal(size=(2 * layouts, 3, 4))
    messages = [_joint_state(k * 10**8, NAMES, *values[k], 'f' * (4 * (k % layouts)))
                for k in range(2 * layouts)]
    calls, parse = _counting(cdr_batch._joint_state_layout)
    groups = [rows.tolist() for rows, _, _ in cdr_batch._groups(messages, parse)]
    first = [[k, k + layouts] for k in range(cdr_batch._MAX_GROUPS)]
    rest = [[k] for k in range(cdr_batch._MAX_GROUPS, layouts)]
    rest += [[k + layouts] for k in range(cdr_batch._MAX_GROUPS, layouts)]
    assert groups == first + rest
    assert len(calls) == len(groups)
    got = cdr_batch.joint_states(messages, NAMES)
    assert got.stamp_ns.tolist() == [k * 10**8 for k in range(2 * layouts)]
    np.testing.assert_array_equal(got.position, values[:, 0])
    np.testing.assert_array_equal(got.velocity, values[:, 1])
    np.testing.assert_array_equal(got.effort, values[:, 2])


@pytest.mark.parametrize('n', [4, 8])
def test_a_message_of_the_same_length_with_other_counts_after_the_first_is_its_own(
        n: int) -> None:
    # n, n and n values, or n, none and 2n + 1: the same length, the same bytes up to the
    # velocity count. Every count is compared, not only the first (with 8 joints a range that
    # starts a word late misses the count and its padding both); the second is refused.
    names = [f'j{i}' for i in range(n)]
    full = _joint_state(1, names, np.ones(n), np.ones(n), np.ones(n))
    other = _joint_state(2, names, np.ones(n), [], np.ones(2 * n + 1))
    assert len(full) == len(other)
    calls, parse = _counting(cdr_batch._joint_state_layout)
    assert [rows.tolist() for rows, _, _ in cdr_batch._groups([full, other], parse)] == [[0], [1]]
    with pytest.raises(InterfaceError, match=f'effort has {2 * n + 1} values for {n} names'):
        cdr_batch.joint_states([full, other], names)


@pytest.mark.parametrize('length', range(1, 10))
def test_odometry_of_every_child_frame_alignment(length: int) -> None:
    # The pose starts at the next multiple of 8 past the header, whatever the child frame's
    # length (the earlier test's two frames both ended 2 or 3 bytes short of a word).
    rng = np.random.default_rng(length)
    values = rng.normal(size=(3, 13))
    messages = [_odometry_message(k, v, 'c' * length) for k, v in enumerate(values)]
    stamps, got = cdr_batch.odometry(messages)
    assert stamps.tolist() == [0, 1, 2]
    np.testing.assert_array_equal(got, values)


@pytest.mark.parametrize('cut', [1, 4, 8, 100])
def test_a_truncated_odometry_is_refused(cut: int) -> None:
    good = _odometry_message(0, np.arange(13.0))
    for messages in ([good[:-cut]], [good, good[:-cut]]):
        with pytest.raises(InterfaceError, match=f'odometry: truncated at byte .* of '
                                                 f'{len(good) - cut}$'):
            cdr_batch.odometry(messages)


def test_the_records_are_frozen() -> None:
    layout = cdr_batch._joint_state_layout(_stamped_joint_state(0, 0))
    states = cdr_batch.joint_states([_stamped_joint_state(0, 0)], NAMES)
    arrays = cdr_batch.float64_arrays([_float64_array([1.0])], 1)
    for record, field in ((layout, 'size'), (states, 'position'), (arrays, 'data')):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(record, field, None)
