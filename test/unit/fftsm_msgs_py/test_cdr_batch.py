"""``fftsm_msgs_py.cdr_batch``: many messages decoded at once give, row for row, what rosbags'
own deserializer gives message by message, whatever mix of layouts the messages have."""

from __future__ import annotations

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
    types = typestore().types
    rng = np.random.default_rng(2)
    values = rng.normal(size=(5, 13))
    messages = []
    for k, v in enumerate(values):
        vec = types['geometry_msgs/msg/Vector3']
        pose = types['geometry_msgs/msg/Pose'](
            position=types['geometry_msgs/msg/Point'](x=v[0], y=v[1], z=v[2]),
            orientation=types['geometry_msgs/msg/Quaternion'](x=v[3], y=v[4], z=v[5], w=v[6]))
        twist = types['geometry_msgs/msg/Twist'](linear=vec(x=v[7], y=v[8], z=v[9]),
                                                 angular=vec(x=v[10], y=v[11], z=v[12]))
        messages.append(_raw(
            'nav_msgs/msg/Odometry', header=_header(k * 10, 'world'),
            child_frame_id='base_link' if k != 3 else 'other_base',
            pose=types['geometry_msgs/msg/PoseWithCovariance'](pose=pose,
                                                               covariance=rng.normal(size=36)),
            twist=types['geometry_msgs/msg/TwistWithCovariance'](twist=twist,
                                                                 covariance=np.zeros(36))))
    stamps, got = cdr_batch.odometry(messages)
    assert stamps.tolist() == [0, 10, 20, 30, 40]
    np.testing.assert_array_equal(got, values)
