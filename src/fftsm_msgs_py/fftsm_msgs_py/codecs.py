"""Messages <-> numpy arrays: the one place where ROS message types meet the math.

Every decoder validates at the boundary (names, lengths, finiteness) and raises
:class:`~fftsm_msgs_py.errors.InterfaceError` naming the offending value, so the code behind it
can read like the equations. Every encoder validates what it is given the same way and can fill a
message object it is handed (``msg=``) instead of allocating one per step.

Times: a stamp is integer nanoseconds (``builtin_interfaces/Time``); a time in seconds is
converted with ``t_ns = round(t_s * 1e9)``, so a simulation time ``k * 1e-3`` gives exactly
``k * 1_000_000`` ns and comes back as the double nearest to ``k / 1000``.
"""

from __future__ import annotations

import array
import math
from collections.abc import Sequence
from typing import NamedTuple, Protocol, TypeAlias

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from numpy.typing import ArrayLike, NDArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory

from fftsm_msgs_py.checks import (
    check_finite,
    index_map,
    unit_quaternion,
    vector,
)
from fftsm_msgs_py.contract import BASE_FRAME, WORLD_FRAME
from fftsm_msgs_py.errors import InterfaceError

Vector = NDArray[np.float64]

_NS_PER_S = 1_000_000_000
_SEC_MAX = 2**31 - 1  # builtin_interfaces/Time.sec is int32


class _HasNanoseconds(Protocol):
    """rclpy.time.Time and anything else that exposes integer ``nanoseconds``."""

    @property
    def nanoseconds(self) -> int: ...


StampLike: TypeAlias = 'int | Time | _HasNanoseconds'


class JointArrays(NamedTuple):
    """A decoded JointState, in the caller's joint order."""

    stamp_s: float  # s
    q: Vector  # rad
    qdot: Vector  # rad/s
    effort: Vector | None  # N*m; None when the message carries no efforts


class TrajectoryArrays(NamedTuple):
    """A decoded JointTrajectory, in the caller's joint order."""

    times: Vector  # time_from_start of each point, > 0, strictly increasing (s)
    positions: NDArray[np.float64]  # (points, joints) (rad)
    velocities: NDArray[np.float64]  # (points, joints), zero where not given (rad/s)
    accelerations: NDArray[np.float64]  # (points, joints), zero where not given (rad/s^2)


class BaseArrays(NamedTuple):
    """A decoded base Odometry."""

    stamp_s: float  # s
    position: Vector  # m, in the inertial frame
    orientation_xyzw: Vector  # unit quaternion, base to inertial
    linear: Vector  # m/s, in the base frame
    angular: Vector  # rad/s, in the base frame


# --- time -------------------------------------------------------------------------------------


def time_to_ns(t_s: float) -> int:
    """Seconds -> integer nanoseconds, ``round(t_s * 1e9)``; non-negative and finite only."""
    if isinstance(t_s, bool) or not isinstance(t_s, (int, float, np.floating, np.integer)):
        raise InterfaceError(f'time must be a number of seconds, got {t_s!r}')
    if not math.isfinite(t_s) or t_s < 0.0:
        raise InterfaceError(f'time must be finite and >= 0 s, got {t_s!r}')
    return round(float(t_s) * 1e9)


def split_ns(t_ns: int) -> tuple[int, int]:
    """Integer nanoseconds -> ``(sec, nanosec)`` of a ``builtin_interfaces/Time``, checked."""
    if isinstance(t_ns, bool) or not isinstance(t_ns, (int, np.integer)):
        raise InterfaceError(f'stamp must be integer nanoseconds, got {t_ns!r}')
    sec, nanosec = divmod(int(t_ns), _NS_PER_S)
    if not 0 <= sec <= _SEC_MAX:
        raise InterfaceError(f'stamp {t_ns!r} ns is outside [0, 2^31) s')
    return sec, nanosec


def ns_to_stamp(t_ns: int, msg: Time | None = None) -> Time:
    """Integer nanoseconds -> ``builtin_interfaces/Time`` (filled into ``msg`` if given)."""
    sec, nanosec = split_ns(t_ns)
    out = Time() if msg is None else msg
    out.sec = sec
    out.nanosec = nanosec
    return out


def time_to_stamp(t_s: float, msg: Time | None = None) -> Time:
    """Seconds -> ``builtin_interfaces/Time`` through integer nanoseconds."""
    return ns_to_stamp(time_to_ns(t_s), msg)


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds (exact)."""
    if stamp.sec < 0 or not 0 <= stamp.nanosec < _NS_PER_S:
        raise InterfaceError(f'invalid stamp sec={stamp.sec!r} nanosec={stamp.nanosec!r}')
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def stamp_to_time(stamp: Time) -> float:
    """``builtin_interfaces/Time`` -> seconds, the double nearest to the exact value."""
    return stamp_to_ns(stamp) / _NS_PER_S


def _stamp_ns(stamp: StampLike) -> int:
    if isinstance(stamp, Time):
        return stamp_to_ns(stamp)
    if isinstance(stamp, bool) or isinstance(stamp, (float, np.floating)):
        raise InterfaceError(
            f'stamp must be integer nanoseconds or a Time, got {stamp!r} '
            '(convert seconds with time_to_ns)'
        )
    if isinstance(stamp, (int, np.integer)):
        return int(stamp)
    ns = getattr(stamp, 'nanoseconds', None)
    if isinstance(ns, int):
        return ns
    raise InterfaceError(f'stamp must be integer nanoseconds or a Time, got {stamp!r}')


# --- vectors ----------------------------------------------------------------------------------


_EMPTY: array.array[float] = array.array('d')


def _to_array(v: Vector) -> array.array[float]:
    """The rclpy fast path for float64[] fields: an ``array.array('d')``."""
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(v, dtype=np.float64).tobytes())
    return out


# --- JointState -------------------------------------------------------------------------------





def joint_state_to_arrays(msg: JointState, joint_names: Sequence[str]) -> JointArrays:
    """A JointState -> ``(stamp_s, q, qdot, effort)`` in the order of ``joint_names``.

    The message must name exactly ``joint_names`` (any order, no extra, none missing), carry one
    finite position and velocity per name, and either no efforts (``effort`` is then None) or one
    finite effort per name.
    """
    names = tuple(joint_names)
    idx = index_map(tuple(msg.name), names)
    n = len(names)
    arrays: list[Vector | None] = []
    for field in ('position', 'velocity', 'effort'):
        raw = getattr(msg, field)
        if field == 'effort' and len(raw) == 0:
            arrays.append(None)
            continue
        if len(raw) != n:
            raise InterfaceError(f'joint state {field} has {len(raw)} values for {n} names')
        v = np.asarray(raw, dtype=np.float64)[idx]
        check_finite(v, f'joint state {field}', names)
        arrays.append(v)
    q, qdot, effort = arrays
    assert q is not None and qdot is not None
    return JointArrays(stamp_to_time(msg.header.stamp), q, qdot, effort)


def arrays_to_joint_state(
    stamp: StampLike,
    names: Sequence[str],
    q: ArrayLike | None,
    qdot: ArrayLike | None = None,
    effort: ArrayLike | None = None,
    msg: JointState | None = None,
) -> JointState:
    """Arrays -> JointState; a None array becomes an empty field.

    ``stamp`` is integer nanoseconds, a ``builtin_interfaces/Time`` or an ``rclpy.time.Time``
    (never float seconds: use :func:`time_to_ns`). ``msg`` is filled in place when given.
    """
    n = len(names)
    out = JointState() if msg is None else msg
    ns_to_stamp(_stamp_ns(stamp), out.header.stamp)
    if list(out.name) != list(names):
        out.name = [str(x) for x in names]
    for field, x in (('position', q), ('velocity', qdot), ('effort', effort)):
        if x is None:
            if len(getattr(out, field)):  # a reused message keeps its empty fields as they are
                setattr(out, field, _EMPTY)
            continue
        setattr(out, field, _to_array(vector(x, n, f'joint state {field}')))
    return out


# --- JointTrajectory -------------------------------------------------------------------------


def joint_trajectory_to_arrays(msg: JointTrajectory,
                               joint_names: Sequence[str]) -> TrajectoryArrays:
    """A JointTrajectory -> its points in the order of ``joint_names``, checked as
    ros2_control's joint_trajectory_controller checks a goal: the joints named once each, at
    least one point, full finite positions, velocities and accelerations full or empty (then
    zero), ``time_from_start`` > 0 and strictly increasing.

    Raises:
        InterfaceError: naming the first offending field and its value.
    """
    joints = tuple(joint_names)
    names = list(msg.joint_names)
    if sorted(names) != sorted(joints):
        raise InterfaceError(f'joint_names {names!r} must name each of {list(joints)!r} once')
    if not msg.points:
        raise InterfaceError('it has no points')
    idx = [names.index(j) for j in joints]
    n = len(joints)
    times = np.empty(len(msg.points))
    fields: dict[str, NDArray[np.float64]] = {
        f: np.zeros((len(msg.points), n)) for f in ('positions', 'velocities', 'accelerations')}
    for k, point in enumerate(msg.points):
        tfs = point.time_from_start
        times[k] = tfs.sec + tfs.nanosec * 1e-9
        for field, out in fields.items():
            raw = np.asarray(getattr(point, field), dtype=np.float64)
            if raw.size == 0 and field != 'positions':
                continue
            if raw.shape != (n,):
                raise InterfaceError(f'point {k} has {raw.size} {field} for {n} joints')
            if not np.isfinite(raw).all():
                raise InterfaceError(f'point {k} {field} are not finite: {raw.tolist()!r}')
            out[k] = raw[idx]
    steps = np.diff(np.concatenate(([0.0], times)))
    if not (steps > 0.0).all():
        raise InterfaceError(f'time_from_start must be > 0 s and strictly increasing, got '
                             f'{times.tolist()!r} s')
    return TrajectoryArrays(times, fields['positions'], fields['velocities'],
                            fields['accelerations'])


# --- Float64MultiArray ------------------------------------------------------------------------


def float64_array_to_numpy(msg: Float64MultiArray, n: int) -> Vector:
    """Float64MultiArray -> a finite vector of exactly ``n`` values (``data_offset`` must be 0)."""
    offset = msg.layout.data_offset
    if offset != 0:
        raise InterfaceError(f'Float64MultiArray data_offset must be 0, got {offset!r}')
    return vector(np.asarray(msg.data, dtype=np.float64), n, 'Float64MultiArray data').copy()


def numpy_to_float64_array(
    x: ArrayLike, msg: Float64MultiArray | None = None, label: str | None = None
) -> Float64MultiArray:
    """A finite vector -> Float64MultiArray.

    Without ``label`` the layout is left empty (the ros2_control command convention); with one,
    the layout gets a single dimension ``label`` of size and stride ``len(x)``. ``msg`` is filled
    in place when given (its layout is kept unless ``label`` is given).
    """
    v = vector(x, None, 'Float64MultiArray data')
    out = Float64MultiArray() if msg is None else msg
    if label is not None:
        dim = MultiArrayDimension(label=label, size=v.shape[0], stride=v.shape[0])
        out.layout.dim = [dim]
        out.layout.data_offset = 0
    out.data = _to_array(v)
    return out


# --- Odometry ---------------------------------------------------------------------------------


def arrays_to_odometry(
    stamp: StampLike,
    position: ArrayLike,
    orientation_xyzw: ArrayLike,
    linear: ArrayLike,
    angular: ArrayLike,
    msg: Odometry | None = None,
    frame_id: str = WORLD_FRAME,
    child_frame_id: str = BASE_FRAME,
) -> Odometry:
    """Base pose and twist -> Odometry.

    ``position`` (m) is in the inertial frame; ``orientation_xyzw`` rotates base to inertial
    (Pinocchio's free-flyer ``q[3:7]`` order); ``linear`` (m/s) and ``angular`` (rad/s) are in the
    base frame (Pinocchio's LOCAL free-flyer velocity ``v[0:3]``, ``v[3:6]``), which is the
    nav_msgs convention for ``twist`` (child frame). Covariances are left zero.
    """
    p = vector(position, 3, 'base position')
    quat = unit_quaternion(orientation_xyzw, 'base orientation')
    v = vector(linear, 3, 'base linear velocity')
    w = vector(angular, 3, 'base angular velocity')
    out = Odometry() if msg is None else msg
    ns_to_stamp(_stamp_ns(stamp), out.header.stamp)
    out.header.frame_id = frame_id
    out.child_frame_id = child_frame_id
    pos = out.pose.pose.position
    pos.x, pos.y, pos.z = (float(c) for c in p)
    ori = out.pose.pose.orientation
    ori.x, ori.y, ori.z, ori.w = (float(c) for c in quat)
    lin = out.twist.twist.linear
    lin.x, lin.y, lin.z = (float(c) for c in v)
    ang = out.twist.twist.angular
    ang.x, ang.y, ang.z = (float(c) for c in w)
    return out


def odometry_to_arrays(msg: Odometry) -> BaseArrays:
    """Odometry -> ``(stamp_s, position, orientation_xyzw, linear, angular)``, validated."""
    pos = msg.pose.pose.position
    ori = msg.pose.pose.orientation
    lin = msg.twist.twist.linear
    ang = msg.twist.twist.angular
    return BaseArrays(
        stamp_to_time(msg.header.stamp),
        vector([pos.x, pos.y, pos.z], 3, 'base position'),
        unit_quaternion([ori.x, ori.y, ori.z, ori.w], 'base orientation'),
        vector([lin.x, lin.y, lin.z], 3, 'base linear velocity'),
        vector([ang.x, ang.y, ang.z], 3, 'base angular velocity'),
    )
