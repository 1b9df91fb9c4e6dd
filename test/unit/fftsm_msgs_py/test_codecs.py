"""The interface contract: names, QoS, field docs, and the message <-> numpy codecs."""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.qos import QoSCompatibility, QoSProfile, ReliabilityPolicy, qos_check_compatible
from rclpy.time import Time as RclpyTime
from repo_paths import ROOT
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from fftsm_msgs_py import codecs, contract, interfaces_doc, qos
from fftsm_msgs_py.contract import JOINT_NAMES, N_JOINTS
from fftsm_msgs_py.errors import InterfaceError
from fftsm_tools.launch.procenv import ros_env

RNG_SEED = 0


def _message_class(msgtype: str) -> type:
    pkg, _, name = msgtype.split('/')
    module = __import__(f'{pkg}.msg', fromlist=[name])
    return getattr(module, name)  # type: ignore[no-any-return]


def _has_path(cls: type, path: str) -> bool:
    """Whether a dotted field path (``[i]`` and ``[0]`` suffixes allowed) exists on ``cls``."""
    obj = cls()
    for part in path.split('.'):
        attr = part.split('[')[0]
        if attr not in obj.get_fields_and_field_types():
            return False
        obj = getattr(obj, attr)
        if '[' in part:
            return True  # an array: the element type is not a message in our docs
    return True


# --- contract ---------------------------------------------------------------------------------


def test_contract_imports_without_rclpy() -> None:
    code = 'import sys, fftsm_msgs_py.contract; sys.exit(int("rclpy" in sys.modules))'
    subprocess.run([sys.executable, '-c', code], env=ros_env(), check=True, timeout=60)


def test_docs_interfaces_md_equals_the_rendered_contract() -> None:
    text = (ROOT / 'docs' / 'interfaces.md').read_text(encoding='utf8')
    assert text == interfaces_doc.fields_markdown(), \
        'run: python -m fftsm_msgs_py.interfaces_doc > docs/interfaces.md'


def test_every_documented_field_exists_and_every_top_level_field_is_documented() -> None:
    for topic, spec in contract.FIELDS.items():
        cls = _message_class(spec.msgtype)
        paths = [p.strip() for f in spec.fields for p in f.path.split(',')]
        for path in paths:
            assert _has_path(cls, path), f'{topic}: {spec.msgtype} has no field {path!r}'
        covered = {p.split('.')[0].split('[')[0] for p in paths}
        assert covered == set(cls.get_fields_and_field_types()), topic


def test_every_topic_constant_is_in_the_table_with_a_known_qos() -> None:
    names = [contract.JOINT_STATES, contract.TRUE_JOINT_STATES, contract.COMMANDS,
             contract.CLOCK, contract.ROBOT_DESCRIPTION, contract.BASE_ODOM,
             *contract.INTROSPECTION]
    assert list(contract.FIELDS) == names
    for spec in contract.FIELDS.values():
        assert spec.qos in contract.QOS
        assert isinstance(qos.topic_qos(spec.name), QoSProfile)


def test_each_nodes_topics_and_those_its_recorder_gate_counts_come_from_the_table() -> None:
    # Written out here, not derived: what each node publishes, and of it what goes out with
    # the steps (the recorder gate's topics) against what goes out once (latched).
    assert contract.published_by(contract.SIM_NODE) == (
        '/joint_states', '/sim/true_joint_states', '/clock', '/robot_description', '/base/odom')
    assert contract.published_by(contract.SIM_NODE, per_step=True) == (
        '/joint_states', '/sim/true_joint_states', '/clock', '/base/odom')
    assert contract.published_by(contract.CONTROLLER_NODE, per_step=True) == (
        '/effort_controller/commands', '~/reference', '~/e1', '~/e2', '~/s', '~/c_hat',
        '~/u_eq', '~/u_sw', '~/u_ad', '~/timing')
    assert contract.published_by('nobody') == ()


def test_label_tuples_match_the_documented_data_fields() -> None:
    for topic, labels in ((contract.C_HAT, contract.C_HAT_LABELS),
                          (contract.TIMING, contract.TIMING_LABELS)):
        data = [f for f in contract.FIELDS[topic].fields if f.path.startswith('data[')]
        assert [f.path for f in data] == [f'data[{i}]' for i in range(len(labels))]
    assert all(label in f.meaning for label, f in zip(
        contract.TIMING_LABELS,
        [f for f in contract.FIELDS[contract.TIMING].fields if f.path.startswith('data[')],
        strict=True,
    ))


def test_private_names_expand_against_the_node_and_namespace() -> None:
    assert contract.expand_private(contract.E1) == '/controller_node/e1'
    assert contract.expand_private('~/timing', 'ctl', '/robot1/') == '/robot1/ctl/timing'
    assert contract.expand_private(contract.JOINT_STATES) == '/joint_states'
    with pytest.raises(InterfaceError, match="'e1'"):
        contract.expand_private('e1')


# --- QoS --------------------------------------------------------------------------------------


def test_clock_qos_serves_rclpys_best_effort_time_source_and_reliable_subscribers() -> None:
    time_source_sub = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    reliable_sub = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for sub in (time_source_sub, reliable_sub):
        compatibility, reason = qos_check_compatible(qos.CLOCK_QOS, sub)
        assert compatibility != QoSCompatibility.ERROR, reason  # WARNING: system defaults
    # The check can fail: a best-effort /clock would starve reliable subscribers.
    best_effort_pub = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert qos_check_compatible(best_effort_pub, reliable_sub)[0] == QoSCompatibility.ERROR


def test_robot_description_qos_is_latched_and_streams_are_volatile() -> None:
    assert qos.ROBOT_DESCRIPTION_QOS.durability.name == 'TRANSIENT_LOCAL'
    assert qos.ROBOT_DESCRIPTION_QOS.depth == 1
    for profile in (qos.STREAM_QOS, qos.INTROSPECTION_QOS):
        assert profile.durability.name == 'VOLATILE'
        assert profile.reliability.name == 'RELIABLE'


def test_unknown_qos_names_and_values_are_rejected() -> None:
    with pytest.raises(InterfaceError, match="'nope'"):
        qos.profile('nope')
    with pytest.raises(InterfaceError, match="'/nope'"):
        qos.topic_qos('/nope')
    with pytest.raises(InterfaceError, match="'sometimes'"):
        qos.profile_from_spec(contract.QosSpec('sometimes', 'volatile', 1, ''))
    with pytest.raises(InterfaceError, match='depth must be >= 1, got 0'):
        qos.profile_from_spec(contract.QosSpec('reliable', 'volatile', 0, ''))


# --- time -------------------------------------------------------------------------------------


def test_sim_times_k_ms_map_to_exact_integer_nanoseconds_and_back() -> None:
    for k in [0, 1, 3, 7, 999, 1000, 1001, 123_457, 3_600_000, 86_400_000]:
        t = k * 1e-3
        stamp = codecs.time_to_stamp(t)
        assert codecs.stamp_to_ns(stamp) == k * 1_000_000
        back = codecs.stamp_to_time(stamp)
        assert back == k / 1000
        assert abs(back - t) <= math.ulp(t)
        assert codecs.stamp_to_ns(codecs.time_to_stamp(back)) == k * 1_000_000


def test_stamps_split_into_seconds_and_nanoseconds() -> None:
    stamp = codecs.ns_to_stamp(12_345_000_001)
    assert (stamp.sec, stamp.nanosec) == (12, 345_000_001)
    reused = Time()
    assert codecs.time_to_stamp(1.5, reused) is reused
    assert (reused.sec, reused.nanosec) == (1, 500_000_000)


@pytest.mark.parametrize(
    ('value', 'match'),
    [(-1e-3, r'>= 0 s, got -0\.001'), (math.nan, 'got nan'), (math.inf, 'got inf'),
     (True, 'got True'), ('1.0', "got '1.0'")],
)
def test_invalid_times_are_rejected(value: object, match: str) -> None:
    with pytest.raises(InterfaceError, match=match):
        codecs.time_to_ns(value)  # type: ignore[arg-type]


def test_stamps_outside_int32_seconds_and_bad_stamp_messages_are_rejected() -> None:
    with pytest.raises(InterfaceError, match=r'stamp 2147483648000000000 ns is outside'):
        codecs.ns_to_stamp(2**31 * 1_000_000_000)
    with pytest.raises(InterfaceError, match='stamp -1 ns is outside'):
        codecs.ns_to_stamp(-1)
    with pytest.raises(InterfaceError, match='integer nanoseconds, got 1.5'):
        codecs.ns_to_stamp(1.5)  # type: ignore[arg-type]
    with pytest.raises(InterfaceError, match='sec=-1'):
        codecs.stamp_to_ns(Time(sec=-1, nanosec=0))


# --- JointState -------------------------------------------------------------------------------


def _random_state() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(RNG_SEED)
    return rng.normal(size=N_JOINTS), rng.normal(size=N_JOINTS), rng.normal(size=N_JOINTS)


def test_joint_state_round_trips_and_reorders_by_name() -> None:
    q, qdot, tau = _random_state()
    perm = np.random.default_rng(RNG_SEED).permutation(N_JOINTS)
    shuffled = [JOINT_NAMES[i] for i in perm]
    msg = codecs.arrays_to_joint_state(1_234_000_000, shuffled, q[perm], qdot[perm], tau[perm])
    stamp_s, q2, qdot2, tau2 = codecs.joint_state_to_arrays(msg, JOINT_NAMES)
    assert stamp_s == 1.234
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(qdot2, qdot)
    assert tau2 is not None
    np.testing.assert_array_equal(tau2, tau)


def test_joint_state_without_efforts_decodes_effort_as_none() -> None:
    q, qdot, _ = _random_state()
    msg = codecs.arrays_to_joint_state(0, JOINT_NAMES, q, qdot)
    assert len(msg.effort) == 0
    assert codecs.joint_state_to_arrays(msg, JOINT_NAMES).effort is None


def test_joint_state_encoder_reuses_the_message_and_accepts_time_stamps() -> None:
    q, qdot, tau = _random_state()
    msg = JointState()
    out = codecs.arrays_to_joint_state(Time(sec=2, nanosec=5), JOINT_NAMES, q, qdot, tau, msg)
    assert out is msg and msg.header.stamp.nanosec == 5
    codecs.arrays_to_joint_state(RclpyTime(nanoseconds=7_000_000), JOINT_NAMES, q, None, None, msg)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 7_000_000)
    assert len(msg.velocity) == 0 and len(msg.effort) == 0


def _state(**overrides: object) -> JointState:
    q, qdot, tau = _random_state()
    msg = codecs.arrays_to_joint_state(0, JOINT_NAMES, q, qdot, tau)
    for key, value in overrides.items():
        setattr(msg, key, value)
    return msg


def test_joint_state_with_unknown_missing_or_repeated_names_is_rejected() -> None:
    names = list(JOINT_NAMES)
    with pytest.raises(InterfaceError, match=r"unknown joints \['gripper'\]"):
        codecs.joint_state_to_arrays(_state(name=[*names[:6], 'gripper']), JOINT_NAMES)
    with pytest.raises(InterfaceError, match=r"lacks joints \['joint_7'\]"):
        codecs.joint_state_to_arrays(
            _state(name=names[:6], position=[0.0] * 6, velocity=[0.0] * 6, effort=[]),
            JOINT_NAMES,
        )
    with pytest.raises(InterfaceError, match=r"repeat: \['joint_1'\]"):
        codecs.joint_state_to_arrays(_state(name=[*names[:6], 'joint_1']), JOINT_NAMES)


@pytest.mark.parametrize('field', ['position', 'velocity', 'effort'])
def test_joint_state_with_a_wrong_length_is_rejected(field: str) -> None:
    with pytest.raises(InterfaceError, match=f'{field} has 6 values for 7 names'):
        codecs.joint_state_to_arrays(_state(**{field: [0.0] * 6}), JOINT_NAMES)


@pytest.mark.parametrize('field', ['position', 'velocity', 'effort'])
def test_joint_state_with_a_non_finite_value_names_the_joint(field: str) -> None:
    values = [0.0] * N_JOINTS
    values[2] = math.nan
    with pytest.raises(InterfaceError, match=f"{field} is not finite at 'joint_3': nan"):
        codecs.joint_state_to_arrays(_state(**{field: values}), JOINT_NAMES)


def test_joint_state_encoder_rejects_bad_arrays_and_float_stamps() -> None:
    q, qdot, _ = _random_state()
    with pytest.raises(InterfaceError, match='position has 6 values, expected 7'):
        codecs.arrays_to_joint_state(0, JOINT_NAMES, q[:6])
    bad = qdot.copy()
    bad[4] = math.inf
    with pytest.raises(InterfaceError, match='velocity is not finite at index 4: inf'):
        codecs.arrays_to_joint_state(0, JOINT_NAMES, q, bad)
    with pytest.raises(InterfaceError, match=r'got 0\.001 \(convert seconds with time_to_ns\)'):
        codecs.arrays_to_joint_state(0.001, JOINT_NAMES, q)  # type: ignore[arg-type]
    with pytest.raises(InterfaceError, match='got None'):
        codecs.arrays_to_joint_state(None, JOINT_NAMES, q)  # type: ignore[arg-type]


# --- Float64MultiArray ------------------------------------------------------------------------


def test_float64_array_round_trips_with_an_empty_layout() -> None:
    tau, _, _ = _random_state()
    msg = codecs.numpy_to_float64_array(tau)
    assert list(msg.layout.dim) == [] and msg.layout.data_offset == 0
    np.testing.assert_array_equal(codecs.float64_array_to_numpy(msg, N_JOINTS), tau)


def test_float64_array_may_be_empty() -> None:
    msg = codecs.numpy_to_float64_array(np.empty(0))
    assert len(msg.data) == 0
    assert codecs.float64_array_to_numpy(msg, 0).shape == (0,)


def test_float64_array_label_sets_one_dimension_and_reuse_keeps_it() -> None:
    msg = codecs.numpy_to_float64_array([1.0, 2.0, 3.0], label='c_hat')
    (dim,) = msg.layout.dim
    assert (dim.label, dim.size, dim.stride) == ('c_hat', 3, 3)
    again = codecs.numpy_to_float64_array([4.0, 5.0, 6.0], msg)
    assert again is msg and msg.layout.dim[0].label == 'c_hat'
    assert list(msg.data) == [4.0, 5.0, 6.0]


def test_float64_array_errors_name_the_offending_value() -> None:
    with pytest.raises(InterfaceError, match='has 3 values, expected 7'):
        codecs.float64_array_to_numpy(Float64MultiArray(data=[1.0, 2.0, 3.0]), N_JOINTS)
    with pytest.raises(InterfaceError, match='not finite at index 1: nan'):
        codecs.float64_array_to_numpy(Float64MultiArray(data=[1.0, math.nan]), 2)
    offset = Float64MultiArray(data=[1.0])
    offset.layout.data_offset = 1
    with pytest.raises(InterfaceError, match='data_offset must be 0, got 1'):
        codecs.float64_array_to_numpy(offset, 1)
    with pytest.raises(InterfaceError, match=r'must be a vector, got shape \(2, 2\)'):
        codecs.numpy_to_float64_array(np.eye(2))
    with pytest.raises(InterfaceError, match="not a numeric vector: 'abc'"):
        codecs.numpy_to_float64_array('abc')  # type: ignore[arg-type]


# --- Odometry ---------------------------------------------------------------------------------


def test_odometry_round_trips_with_the_contract_frames() -> None:
    rng = np.random.default_rng(RNG_SEED)
    p, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    msg = codecs.arrays_to_odometry(42_000_000, p, quat, v, w)
    assert (msg.header.frame_id, msg.child_frame_id) == (contract.WORLD_FRAME,
                                                          contract.BASE_FRAME)
    back = codecs.odometry_to_arrays(msg)
    assert back.stamp_s == 0.042
    for got, want in zip(back[1:], (p, quat, v, w), strict=True):
        np.testing.assert_array_equal(got, want)
    reused = Odometry()
    assert codecs.arrays_to_odometry(0, p, quat, v, w, reused) is reused


def test_odometry_rejects_non_unit_quaternions_and_bad_vectors() -> None:
    zeros = np.zeros(3)
    with pytest.raises(InterfaceError, match=r'unit quaternion \(x, y, z, w\), norm is 2\.0'):
        codecs.arrays_to_odometry(0, zeros, [0.0, 0.0, 0.0, 2.0], zeros, zeros)
    with pytest.raises(InterfaceError, match='base position has 2 values, expected 3'):
        codecs.arrays_to_odometry(0, [0.0, 0.0], [0.0, 0.0, 0.0, 1.0], zeros, zeros)
    msg = codecs.arrays_to_odometry(0, zeros, [0.0, 0.0, 0.0, 1.0], zeros, zeros)
    msg.twist.twist.angular.y = math.nan
    with pytest.raises(InterfaceError, match='angular velocity is not finite at index 1'):
        codecs.odometry_to_arrays(msg)


def _trajectory(names: list[str] | None = None, **point: Any) -> Any:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    fields: dict[str, Any] = {'positions': [0.1] * 7, 'time_from_start': Duration(sec=1)}
    fields.update(point)
    return JointTrajectory(joint_names=list(contract.JOINT_NAMES) if names is None else names,
                           points=[JointTrajectoryPoint(**fields)])


def test_a_joint_trajectory_decodes_in_the_callers_joint_order_with_zero_defaults() -> None:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    names = list(reversed(contract.JOINT_NAMES))
    msg = _trajectory(names, positions=list(range(7)), velocities=[1.0] * 7)
    msg.points.append(JointTrajectoryPoint(positions=[2.0] * 7, accelerations=[3.0] * 7,
                                           time_from_start=Duration(sec=2, nanosec=500)))
    got = codecs.joint_trajectory_to_arrays(msg, contract.JOINT_NAMES)
    np.testing.assert_array_equal(got.times, [1.0, 2.0000005])
    np.testing.assert_array_equal(got.positions[0], np.arange(7.0)[::-1])
    np.testing.assert_array_equal(got.velocities, [[1.0] * 7, [0.0] * 7])
    np.testing.assert_array_equal(got.accelerations, [[0.0] * 7, [3.0] * 7])


@pytest.mark.parametrize(('names', 'point', 'match'), [
    ([*contract.JOINT_NAMES[:6], 'x'], {}, 'must name each of'),
    ([*contract.JOINT_NAMES[:6], contract.JOINT_NAMES[0]], {}, 'must name each of'),
    (None, {'positions': [0.1] * 6}, 'point 0 has 6 positions for 7 joints'),
    (None, {'positions': [0.1] * 8}, 'point 0 has 8 positions for 7 joints'),
    (None, {'velocities': [0.1] * 8}, 'point 0 has 8 velocities for 7 joints'),
    (None, {'positions': []}, 'point 0 has 0 positions for 7 joints'),
    (None, {'velocities': [0.0] * 3}, 'point 0 has 3 velocities for 7 joints'),
    (None, {'accelerations': [float('nan')] * 7}, 'point 0 accelerations are not finite'),
    (None, {'positions': [float('inf')] + [0.0] * 6}, 'point 0 positions are not finite'),
])
def test_a_bad_joint_trajectory_is_refused_naming_the_field(
        names: list[str] | None, point: dict[str, Any], match: str) -> None:
    with pytest.raises(InterfaceError, match=match):
        codecs.joint_trajectory_to_arrays(_trajectory(names, **point), contract.JOINT_NAMES)


def test_trajectory_times_must_be_positive_and_increasing_and_points_present() -> None:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    with pytest.raises(InterfaceError, match='it has no points'):
        codecs.joint_trajectory_to_arrays(_trajectory().__class__(
            joint_names=list(contract.JOINT_NAMES)), contract.JOINT_NAMES)
    with pytest.raises(InterfaceError, match=r'> 0 s and strictly increasing, got \[0.0\]'):
        codecs.joint_trajectory_to_arrays(_trajectory(time_from_start=Duration()),
                                          contract.JOINT_NAMES)
    msg = _trajectory()
    msg.points.append(JointTrajectoryPoint(positions=[0.0] * 7,
                                           time_from_start=Duration(sec=1)))
    with pytest.raises(InterfaceError, match=r'strictly increasing, got \[1.0, 1.0\]'):
        codecs.joint_trajectory_to_arrays(msg, contract.JOINT_NAMES)


# --- from the survivors of config/mutation/message_codecs.toml (docs/testing.md) --------------

def test_arrays_longer_than_their_joints_are_refused() -> None:
    q, qdot, _ = _random_state()
    with pytest.raises(InterfaceError, match='position has 8 values, expected 7'):
        codecs.arrays_to_joint_state(0, JOINT_NAMES, np.append(q, 0.0))
    with pytest.raises(InterfaceError, match='base position has 4 values, expected 3'):
        codecs.arrays_to_odometry(0, np.zeros(4), [0, 0, 0, 1], np.zeros(3), np.zeros(3))
    for field in ('position', 'velocity', 'effort'):
        with pytest.raises(InterfaceError, match=f'{field} has 8 values for 7 names'):
            codecs.joint_state_to_arrays(_state(**{field: [0.0] * 8}), JOINT_NAMES)


def test_a_joint_state_of_hundreds_of_joints_round_trips() -> None:
    """Past the few hundred small integers CPython keeps one object of: lengths are compared
    by value."""
    names = [f'joint_{i}' for i in range(300)]
    q, qdot = np.arange(300.0), -np.arange(300.0)
    got = codecs.joint_state_to_arrays(codecs.arrays_to_joint_state(3, names, q, qdot), names)
    np.testing.assert_array_equal(got.q, q)
    np.testing.assert_array_equal(got.qdot, qdot)


def test_a_reused_joint_state_takes_the_new_names_in_any_order() -> None:
    q, qdot, _ = _random_state()
    msg = codecs.arrays_to_joint_state(0, JOINT_NAMES, q, qdot)
    for names in (JOINT_NAMES[::-1], JOINT_NAMES[1:] + JOINT_NAMES[:1], JOINT_NAMES):
        out = codecs.arrays_to_joint_state(1, names, q, qdot, msg=msg)
        assert out is msg and list(msg.name) == list(names)


def test_trajectory_times_that_go_back_are_refused() -> None:
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    msg = _trajectory(time_from_start=Duration(sec=2))
    msg.points.append(JointTrajectoryPoint(positions=[0.0] * 7,
                                           time_from_start=Duration(sec=1)))
    with pytest.raises(InterfaceError, match=r'strictly increasing, got \[2.0, 1.0\]'):
        codecs.joint_trajectory_to_arrays(msg, contract.JOINT_NAMES)
    with pytest.raises(InterfaceError, match=r'> 0 s and strictly increasing, got \[-1.0\]'):
        codecs.joint_trajectory_to_arrays(_trajectory(time_from_start=Duration(sec=-1)),
                                          contract.JOINT_NAMES)


def test_negative_nanoseconds_and_offsets_set_in_python_are_refused() -> None:
    """The wire's uint32 cannot hold them, but a message object built in Python can."""
    stamp = Time()
    stamp.nanosec = -1
    with pytest.raises(InterfaceError, match='invalid stamp sec=0 nanosec=-1'):
        codecs.stamp_to_ns(stamp)
    msg = codecs.numpy_to_float64_array(np.zeros(3))
    msg.layout.data_offset = -1
    with pytest.raises(InterfaceError, match='data_offset must be 0, got -1'):
        codecs.float64_array_to_numpy(msg, 3)


def test_a_name_list_is_validated_once_per_layout() -> None:
    """index_map keeps its answer per (message names, joint names): the 1 kHz readers look it up
    instead of validating the names of every message again."""
    from fftsm_msgs_py.checks import index_map

    names = tuple(f'cached_{i}' for i in range(4))
    before = index_map.cache_info()
    first = index_map(names[::-1], names)
    again = index_map(names[::-1], names)
    after = index_map.cache_info()
    assert again is first
    assert (after.misses - before.misses, after.hits - before.hits) == (1, 1)
    np.testing.assert_array_equal(first, [3, 2, 1, 0])


def test_a_scalar_is_not_a_vector() -> None:
    with pytest.raises(InterfaceError, match=r'must be a vector, got shape \(\)'):
        codecs.numpy_to_float64_array(5.0)  # (any length)
    with pytest.raises(InterfaceError, match=r'must be a vector, got shape \(\)'):
        codecs.arrays_to_joint_state(0, ['j'], 5.0)  # (one value)


def test_a_non_finite_vector_is_named_by_its_first_non_finite_entry() -> None:
    with pytest.raises(InterfaceError, match='is not finite at index 1: nan'):
        codecs.numpy_to_float64_array([0.0, math.nan, math.inf])
    names = ['a', 'b', 'c']
    msg = codecs.arrays_to_joint_state(0, names, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    msg.position = [0.0, math.inf, math.nan]
    with pytest.raises(InterfaceError, match="position is not finite at 'b': inf"):
        codecs.joint_state_to_arrays(msg, names)


def test_stamps_up_to_the_last_nanosecond_of_int32_seconds_are_kept() -> None:
    last = (2**31 - 1) * 10**9 + 999_999_999
    assert codecs.split_ns(last) == (2**31 - 1, 999_999_999)
    assert codecs.stamp_to_ns(codecs.ns_to_stamp(last)) == last
    with pytest.raises(InterfaceError, match='is outside'):
        codecs.split_ns(last + 1)
    for nanosec in (10**9, 10**9 + 1, 2**32 - 1):
        with pytest.raises(InterfaceError, match=f'invalid stamp sec=0 nanosec={nanosec}'):
            codecs.stamp_to_ns(Time(sec=0, nanosec=nanosec))
