"""A tiny rosbag2 bag of known arrays (seeded), as the nodes would publish them: what the report
tests (test/unit/fftsm_tools/test_report.py) and the bad-input tests read back."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.contract import (
    BASE_ODOM,
    COMMANDS,
    DIAGNOSTICS,
    JOINT_NAMES,
    JOINT_STATES,
    PARAMETER_EVENTS,
    ROBOT_DESCRIPTION,
    expand_private,
)
from fftsm_tools.analysis.metrics import compute_metrics
from fftsm_tools.recording.bag import BagWriter, typestore

Array = NDArray[np.float64]
DT_NS = 1_000_000
REFERENCE = expand_private('~/reference')
E2 = expand_private('~/e2')
C_HAT = expand_private('~/c_hat')
EFFORT_LIMIT = 1.5  # N*m, in the tiny URDF: some random torques exceed it
URDF = '<robot name="tiny">' + ''.join(
    f'<joint name="{j}" type="revolute"><limit effort="{EFFORT_LIMIT}" velocity="1"/></joint>'
    for j in JOINT_NAMES) + '</robot>'


# --- a tiny bag with known values ---------------------------------------------------------------


class RunCdr:
    """Raw CDR of Jazzy messages from the rosbags typestore."""

    def __init__(self) -> None:
        self.store = typestore()

    def make(self, msgtype: str, **fields: Any) -> Any:
        return self.store.types[msgtype](**fields)

    def raw(self, msg: Any) -> bytes:
        return bytes(self.store.serialize_cdr(msg, msg.__msgtype__))

    def stamp(self, t_ns: int) -> Any:
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        return self.make('builtin_interfaces/msg/Time', sec=sec, nanosec=nanosec)

    def header(self, t_ns: int) -> Any:
        return self.make('std_msgs/msg/Header', stamp=self.stamp(t_ns), frame_id='')

    def joints(self, t_ns: int, position: Array | None, velocity: Array | None = None,
               effort: Array | None = None, names: list[str] | None = None) -> bytes:
        def field(x: Array | None) -> Array:
            return np.zeros(0) if x is None else np.ascontiguousarray(x, dtype=np.float64)

        return self.raw(self.make(
            'sensor_msgs/msg/JointState', header=self.header(t_ns),
            name=list(JOINT_NAMES) if names is None else names,
            position=field(position), velocity=field(velocity), effort=field(effort)))

    def array(self, data: Array, label: str = '') -> bytes:
        dims = [self.make('std_msgs/msg/MultiArrayDimension', label=label, size=data.size,
                          stride=data.size)] if label else []
        layout = self.make('std_msgs/msg/MultiArrayLayout', dim=dims, data_offset=0)
        return self.raw(self.make('std_msgs/msg/Float64MultiArray', layout=layout, data=data))

    def odometry(self, t_ns: int, p: Array, quat: Array, twist: Array) -> bytes:
        vec = 'geometry_msgs/msg/Vector3'
        pose = self.make('geometry_msgs/msg/Pose',
                         position=self.make('geometry_msgs/msg/Point', x=p[0], y=p[1], z=p[2]),
                         orientation=self.make('geometry_msgs/msg/Quaternion', x=quat[0],
                                               y=quat[1], z=quat[2], w=quat[3]))
        tw = self.make('geometry_msgs/msg/Twist',
                       linear=self.make(vec, x=twist[0], y=twist[1], z=twist[2]),
                       angular=self.make(vec, x=twist[3], y=twist[4], z=twist[5]))
        return self.raw(self.make(
            'nav_msgs/msg/Odometry', header=self.header(t_ns), child_frame_id='base_link',
            pose=self.make('geometry_msgs/msg/PoseWithCovariance', pose=pose,
                           covariance=np.zeros(36)),
            twist=self.make('geometry_msgs/msg/TwistWithCovariance', twist=tw,
                            covariance=np.zeros(36))))

    def parameter_event(self, t_ns: int, node: str, name: str, value: int) -> bytes:
        pv = self.make('rcl_interfaces/msg/ParameterValue', type=2, bool_value=False,
                       integer_value=value, double_value=0.0, string_value='',
                       byte_array_value=np.zeros(0, np.uint8),
                       bool_array_value=np.zeros(0, bool),
                       integer_array_value=np.zeros(0, np.int64),
                       double_array_value=np.zeros(0), string_array_value=[])
        changed = [self.make('rcl_interfaces/msg/Parameter', name=name, value=pv)]
        return self.raw(self.make('rcl_interfaces/msg/ParameterEvent', stamp=self.stamp(t_ns),
                                  node=node, new_parameters=[], changed_parameters=changed,
                                  deleted_parameters=[]))

    def diagnostics(self, t_ns: int, name: str, counters: dict[str, int]) -> bytes:
        values = [self.make('diagnostic_msgs/msg/KeyValue', key=k, value=str(v))
                  for k, v in counters.items()]
        status = self.make('diagnostic_msgs/msg/DiagnosticStatus', level=0, name=name,
                           message='running', hardware_id='fftsm_sim', values=values)
        return self.raw(self.make('diagnostic_msgs/msg/DiagnosticArray',
                                  header=self.header(t_ns), status=[status]))


class KnownRun:
    """Known arrays of a short run (seeded), as the nodes would publish them."""

    def __init__(self, K: int = 60, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.K = K
        self.stamps = [k * DT_NS for k in range(K)]
        self.t = np.array(self.stamps, dtype=np.int64) / 1e9
        shape = (K, 7)
        self.q, self.qdot = rng.normal(size=shape), rng.normal(size=shape)
        self.q_d, self.qdot_d, self.qddot_d = (rng.normal(size=shape) for _ in range(3))
        self.tau = rng.normal(size=shape)  # tau[k] held over [t_k, t_k+1)
        self.c_hat = rng.uniform(size=(K, 3))
        quat = rng.normal(size=(K, 4))
        self.quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        self.position, self.twist = rng.normal(size=(K, 3)), rng.normal(size=(K, 6))
        self.odom_rows = list(range(0, K, 5))

    def write(self, path: Path, event_between: int = 20, missed: int = 3,
              event_log_delay_ns: int = 0, event_stamp_ns: int | None = None,
              drop: range = range(0), sim: dict[str, int | str] | None = None,
              urdf: str = URDF, custom: dict[str, str] | None = None) -> None:
        """``event_log_delay_ns``: the parameter event is logged that much later than it was
        stamped (a recorder working through a queue); ``event_stamp_ns``: its own stamp
        (default: halfway between the states ``event_between`` and the next); ``drop``: the
        steps whose messages the bag lacks (a lossy recording); ``sim``: more counters of the
        simulator's last /diagnostics status; ``custom``: the bag's custom_data."""
        cdr = RunCdr()
        bag = BagWriter(path)
        bag.describe(custom or {})
        try:
            conns = {topic: bag.add_topic(topic, msgtype) for topic, msgtype in (
                (ROBOT_DESCRIPTION, 'std_msgs/msg/String'),
                (JOINT_STATES, 'sensor_msgs/msg/JointState'),
                (COMMANDS, 'std_msgs/msg/Float64MultiArray'),
                (REFERENCE, 'sensor_msgs/msg/JointState'),
                (E2, 'sensor_msgs/msg/JointState'),
                (C_HAT, 'std_msgs/msg/Float64MultiArray'),
                (BASE_ODOM, 'nav_msgs/msg/Odometry'),
                (PARAMETER_EVENTS, 'rcl_interfaces/msg/ParameterEvent'),
                (DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray'))}
            bag.write(conns[ROBOT_DESCRIPTION], 0,
                      cdr.raw(cdr.make('std_msgs/msg/String', data=urdf)))
            reversed_names = list(reversed(JOINT_NAMES))  # consumers reorder by name
            for k, stamp in enumerate(self.stamps):
                if k in drop:
                    continue
                effort = np.zeros(7) if k == 0 else self.tau[k - 1]
                state = cdr.joints(stamp, self.q[k][::-1], self.qdot[k][::-1], effort[::-1],
                                   names=reversed_names)
                bag.write(conns[JOINT_STATES], stamp, state)
                if k == 10:  # a lockstep re-send: the same state again
                    bag.write(conns[JOINT_STATES], stamp, state)
                bag.write(conns[COMMANDS], stamp, cdr.array(self.tau[k]))
                bag.write(conns[REFERENCE], stamp,
                          cdr.joints(stamp, self.q_d[k], self.qdot_d[k], self.qddot_d[k]))
                if k % 2 == 0:  # ~/e2 for half the rows: the rest comes from the reference
                    bag.write(conns[E2], stamp,
                              cdr.joints(stamp, None, self.qdot[k] - self.qdot_d[k]))
                bag.write(conns[C_HAT], stamp, cdr.array(self.c_hat[k], 'c_hat'))
                if k in self.odom_rows:
                    bag.write(conns[BASE_ODOM], stamp, cdr.odometry(
                        stamp, self.position[k], self.quat[k], self.twist[k]))
                if k == event_between:
                    at = stamp + DT_NS // 2 if event_stamp_ns is None else event_stamp_ns
                    bag.write(conns[PARAMETER_EVENTS], stamp + DT_NS // 2 + event_log_delay_ns,
                              cdr.parameter_event(at, '/controller_node', 'k_a', 2))
            bag.write(conns[DIAGNOSTICS], self.stamps[-1], cdr.diagnostics(
                self.stamps[-1], '/sim_node', {'steps': self.K - 1, 'missed_commands': missed,
                                               **(sim or {})}))
        finally:
            bag.close()

    def metrics(self, missed: int = 3) -> dict[str, Any]:
        return compute_metrics(self.t, self.q - self.q_d, self.qdot - self.qdot_d, self.tau,
                               base_quat_xyzw=self.quat[self.odom_rows],
                               effort_limit=np.full(7, EFFORT_LIMIT), missed_steps=missed)
