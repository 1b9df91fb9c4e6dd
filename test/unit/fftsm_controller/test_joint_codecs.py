"""The bytes of the controller's joint topics (JointCodecs), read back with rosbags' own
deserializer and compared with the arrays they carry, field by field as docs/interfaces.md
gives them (no ROS)."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from fftsm_controller.joint_codecs import JointCodecs
from fftsm_controller.law.control import LawOutput
from fftsm_controller.trajectory import Reference
from fftsm_msgs_py import contract

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINTS = ('shoulder', 'elbow', 'wrist')
N = len(JOINTS)
STAMP_NS = 1_234_000_000
#: docs/interfaces.md: which JointState field of each topic carries which vector.
MEANING = {'~/reference': {'position': 'q_d', 'velocity': 'qdot_d', 'effort': 'qddot_d'},
           '~/e1': {'position': 'e1'}, '~/e2': {'velocity': 'e2'}, '~/s': {'velocity': 's'},
           '~/u_eq': {'effort': 'u_eq'}, '~/u_sw': {'effort': 'u_sw'},
           '~/u_ad': {'effort': 'u_ad'}}


def _arrays() -> tuple[Reference, LawOutput]:
    rng = np.random.default_rng(0)
    ref = Reference(*(rng.standard_normal(N) for _ in range(3)))
    out = LawOutput(*(rng.standard_normal(N) for _ in range(9)), rng.standard_normal(3))
    return ref, out


def _read(name: str, data: bytes) -> Any:
    kind = 'std_msgs/msg/Float64MultiArray' if name in (contract.C_HAT, contract.TIMING) \
        else 'sensor_msgs/msg/JointState'
    return TYPESTORE.deserialize_cdr(data, kind)


def test_every_introspection_topic_carries_its_vectors_in_its_fields() -> None:
    codecs = JointCodecs(JOINTS)
    ref, out = _arrays()
    timing = (2.5e-4, 1e-3, 1.234, 3.0)
    messages = dict(codecs.introspection(STAMP_NS, ref, out, timing, every_topic=True))
    assert sorted(messages) == sorted(contract.INTROSPECTION)
    for name, fields in MEANING.items():
        msg = _read(name, messages[name])
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 234_000_000)
        assert tuple(msg.name) == JOINTS
        source = ref if name == '~/reference' else out
        for field in ('position', 'velocity', 'effort'):
            if field in fields:
                np.testing.assert_array_equal(getattr(msg, field), getattr(source,
                                                                         fields[field]))
            else:
                assert len(getattr(msg, field)) == 0, (name, field)
    c_hat = _read(contract.C_HAT, messages[contract.C_HAT])
    np.testing.assert_array_equal(c_hat.data, out.c_hat)
    assert [(d.label, d.size) for d in c_hat.layout.dim] == [('c_hat', 3)]
    np.testing.assert_array_equal(_read(contract.TIMING, messages[contract.TIMING]).data, timing)


def test_between_every_nth_command_only_the_reference_goes() -> None:
    codecs = JointCodecs(JOINTS)
    ref, out = _arrays()
    messages = list(codecs.introspection(STAMP_NS, ref, out, (0.0, 0.0, 0.0, 0.0), False))
    assert [name for name, _ in messages] == [contract.REFERENCE]
    np.testing.assert_array_equal(_read(contract.REFERENCE, messages[0][1]).position, ref.q_d)


def test_the_command_and_the_state_are_in_the_controlled_joints_order() -> None:
    codecs = JointCodecs(JOINTS)
    tau = np.array([1.5, -2.0, 3.25])
    command = TYPESTORE.deserialize_cdr(codecs.command.encode(tau),
                                        'std_msgs/msg/Float64MultiArray')
    np.testing.assert_array_equal(command.data, tau)
    assert len(command.layout.dim) == 0  # (the ros2_control convention)
    zero = TYPESTORE.deserialize_cdr(codecs.zero_command(), 'std_msgs/msg/Float64MultiArray')
    np.testing.assert_array_equal(zero.data, np.zeros(N))
    # A state in another joint order (consumers reorder by name).
    msg_type = TYPESTORE.types['sensor_msgs/msg/JointState']
    header = TYPESTORE.types['std_msgs/msg/Header']
    stamp = TYPESTORE.types['builtin_interfaces/msg/Time']
    q = np.array([0.3, 0.2, 0.1])
    state = msg_type(header=header(stamp=stamp(sec=2, nanosec=5), frame_id=''),
                     name=list(reversed(JOINTS)), position=q, velocity=-q, effort=np.zeros(0))
    stamp_ns, arrays = codecs.state.decode(bytes(TYPESTORE.serialize_cdr(
        state, 'sensor_msgs/msg/JointState')))
    assert stamp_ns == 2_000_000_005
    np.testing.assert_array_equal(arrays.q, q[::-1])
    np.testing.assert_array_equal(arrays.qdot, -q[::-1])


def test_a_vector_of_the_wrong_length_is_refused() -> None:
    from fftsm_msgs_py.errors import InterfaceError

    with pytest.raises(InterfaceError, match=r'^Float64MultiArray data has 4 values, expected 3$'):
        JointCodecs(JOINTS).command.encode(np.zeros(4))


def test_the_joint_codecs_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_controller.joint_codecs; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
