"""Names shared by every node of the stack (no rclpy import here).

This module is the single source of truth for the interface: topic and service names, the QoS
each topic is published with (as plain data; :mod:`fftsm_msgs_py.qos` turns it into rclpy
profiles), and the meaning and units of every published field. ``docs/interfaces.md`` is
rendered from it, with the prose that explains it, by :mod:`fftsm_msgs_py.interfaces_doc`
(``python -m fftsm_msgs_py.interfaces_doc``), and a test keeps the two equal.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

from fftsm_msgs_py.errors import InterfaceError

#: The 7 arm joints, in the order of every vector the stack exchanges.
JOINT_NAMES: tuple[str, ...] = tuple(f'joint_{i}' for i in range(1, 8))
N_JOINTS: int = len(JOINT_NAMES)



# Node names (the keys of config/*.yaml).
SIM_NODE = 'sim_node'
CONTROLLER_NODE = 'controller_node'
#: What the simulator logs (INFO) as it starts stepping: the launcher's start check reads it.
SIM_STEPPING_LOG = 'consumers matched: stepping'
#: How the controller's /diagnostics message begins while it has no model because it refused
#: the robot description (the reason follows): the launcher ends a run that cannot start.
DESCRIPTION_REJECTED = 'robot description rejected'

# Frames of the base odometry.
WORLD_FRAME = 'world'  # inertial frame; the base starts at its origin unless a scenario says
BASE_FRAME = 'base_link'  # the free-floating base body of the URDF

# Topics (absolute: remappable, never namespaced by the nodes).
JOINT_STATES = '/joint_states'
COMMANDS = '/effort_controller/commands'
CLOCK = '/clock'
ROBOT_DESCRIPTION = '/robot_description'
BASE_ODOM = '/base/odom'
#: The true joint state, published only for a plant with sensors, actuators or pushes
#: (/joint_states then carries what the controller sees).
TRUE_JOINT_STATES = '/sim/true_joint_states'
#: Node counters (diagnostic_msgs/DiagnosticArray, one status per node; not a FIELDS topic).
DIAGNOSTICS = '/diagnostics'
#: rcl_interfaces/ParameterEvent, published by every rcl node on each parameter change.
PARAMETER_EVENTS = '/parameter_events'

# Controller introspection, in the controller node's private namespace.
REFERENCE = '~/reference'
E1 = '~/e1'
E2 = '~/e2'
S = '~/s'
C_HAT = '~/c_hat'
U_EQ = '~/u_eq'
U_SW = '~/u_sw'
U_AD = '~/u_ad'
TIMING = '~/timing'
INTROSPECTION: tuple[str, ...] = (REFERENCE, E1, E2, S, C_HAT, U_EQ, U_SW, U_AD, TIMING)

# Services.
RESET = '~/reset'
RESET_TYPE = 'std_srvs/srv/Trigger'

#: Order and labels of ``~/c_hat`` data (the estimates of c_m = [c1^2, c2^2, c3^2], eq. 24).
C_HAT_LABELS: tuple[str, ...] = ('c1_sq', 'c2_sq', 'c3_sq')
#: Order and labels of ``~/timing`` data.
TIMING_LABELS: tuple[str, ...] = ('compute_time_s', 'dt_s', 'stamp_s', 'overrun_count')


def expand_private(name: str, node_name: str = CONTROLLER_NODE, namespace: str = '/') -> str:
    """Resolve a ``~/`` name against a node, as rcl does: ``~/e1`` -> ``/controller_node/e1``.

    Absolute names are returned unchanged.
    """
    if name.startswith('/'):
        return name
    if not name.startswith('~/'):
        raise InterfaceError(f'expected an absolute or a "~/" name, got {name!r}')
    ns = namespace.rstrip('/')
    return f'{ns}/{node_name}/{name[2:]}'


class QosSpec(NamedTuple):
    """How a topic is published, as data (rclpy profiles are built from it in ``qos.py``)."""

    reliability: str  # 'reliable' | 'best_effort'
    durability: str  # 'volatile' | 'transient_local'
    depth: int  # keep_last depth
    why: str


QOS: Mapping[str, QosSpec] = {
    'stream': QosSpec(
        'reliable', 'volatile', 10,
        'State and command streams. The rclpy/rclcpp default profile (qos_profile_default), so '
        'standard subscribers match without configuration. Reliable: in lockstep a lost state '
        'or command is a stalled step, and a reliable publisher also serves best-effort '
        'subscribers. Volatile: a late joiner must not act on a stale state or command. '
        'Depth 10 absorbs scheduling jitter at 1 kHz with bounded memory.',
    ),
    'clock': QosSpec(
        'reliable', 'volatile', 10,
        "rclpy's TimeSource subscribes /clock best effort, depth 1 (rclpy/time_source.py), as "
        "does rclcpp's ClockQoS; a reliable publisher matches those and reliable subscribers "
        '(recorders, echo) alike. Depth 10 on the writer, as the streams: a recorder that is a '
        'few steps behind still gets every /clock (the lockstep recorder window is 8). No node '
        'may rely on /clock delivery for lockstep: the state stamp carries the time of each '
        'step.',
    ),
    'recorder_status': QosSpec(
        'reliable', 'volatile', 10,
        "The recorder's progress (/fftsm_recorder/status), which lockstep nodes wait on: "
        'reliable, so that a node waiting for it is never left without the latest count.',
    ),
    'latched': QosSpec(
        'reliable', 'transient_local', 1,
        'The robot_state_publisher convention: subscribers that join later still get the one '
        'URDF.',
    ),
    'introspection': QosSpec(
        'reliable', 'volatile', 10,
        'As the streams: a recording of a lockstep run then holds every step for the analysis; '
        'the cost on loopback is small and best-effort subscribers (plotters) still match.',
    ),
    'latest_state': QosSpec(
        'reliable', 'volatile', 1,
        "The controller's /joint_states subscription (a reader profile): a control law must act "
        'on the newest state only. With a deeper queue a controller that falls behind (a '
        'loaded machine, real-time mode) answers stale states one after another and its '
        'commands arrive later and later; with depth 1 it skips to the newest. Lockstep has '
        'one state in flight at a time, so nothing is skipped there.',
    ),
}


class Field(NamedTuple):
    """One documented field of a message: path (``[i]`` indexes the joint), meaning, unit."""

    path: str
    meaning: str
    unit: str


class TopicSpec(NamedTuple):
    """One topic of the contract."""

    name: str
    msgtype: str
    publisher: str
    qos: str  # a key of QOS
    summary: str
    fields: tuple[Field, ...]
    #: A per-joint JointState of the controller: (series name, JointState field) of each
    #: vector it carries (the series are those of fftsm_tools.headless.loop and the reports).
    series: tuple[tuple[str, str], ...] = ()


def _joint_vector(symbol: str, slot: str, meaning: str, unit: str) -> tuple[Field, ...]:
    """The fields of a per-joint JointState that carries one vector in ``slot``."""
    empty = [s for s in ('position', 'velocity', 'effort') if s != slot]
    return (
        Field('header.stamp', 'simulation time of the state this value was computed from', 's'),
        Field('header.frame_id', 'unused (empty)', '-'),
        Field('name[i]', 'joint names, JOINT_NAMES order', '-'),
        Field(f'{slot}[i]', f'{symbol}_i = {meaning}', unit),
        Field(f'{empty[0]}, {empty[1]}', 'empty arrays', '-'),
    )


_STATE_STAMP = Field(
    'header.stamp', 'simulation time t_k of the state (integer nanoseconds in the message)', 's'
)

FIELDS: Mapping[str, TopicSpec] = {
    t.name: t
    for t in (
        TopicSpec(
            JOINT_STATES, 'sensor_msgs/msg/JointState', SIM_NODE, 'stream',
            'The state of the 7 arm joints at t_k, published once per simulation step.',
            (
                _STATE_STAMP,
                Field('header.frame_id', 'unused (empty)', '-'),
                Field('name[i]', 'joint names; consumers reorder by name', '-'),
                Field('position[i]', 'q_i, joint angle (as the sensors measure it, when the '
                      'scenario has plant.sensor)', 'rad'),
                Field('velocity[i]', 'qdot_i, joint rate (measured, likewise)', 'rad/s'),
                Field(
                    'effort[i]',
                    'tau_i, actuator torque held over the step [t_k-1, t_k) that led to this '
                    'state (after saturation and, with plant.actuator, what the joints got: '
                    'delay, lag, limit, friction; without the disturbance d or pushes); 0 at '
                    'the first state',
                    'N*m',
                ),
            ),
        ),
        TopicSpec(
            TRUE_JOINT_STATES, 'sensor_msgs/msg/JointState', SIM_NODE, 'stream',
            'The true state of the arm joints at t_k, beside /joint_states and with its stamp, '
            'published only when the scenario has plant.sensor, plant.actuator or pushes '
            '(/joint_states is then what the controller sees).',
            (
                _STATE_STAMP,
                Field('header.frame_id', 'unused (empty)', '-'),
                Field('name[i]', 'joint names; consumers reorder by name', '-'),
                Field('position[i]', 'q_i, the true joint angle', 'rad'),
                Field('velocity[i]', 'qdot_i, the true joint rate', 'rad/s'),
                Field('effort[i]', 'what the joints got over [t_k-1, t_k), as in /joint_states',
                      'N*m'),
            ),
        ),
        TopicSpec(
            COMMANDS, 'std_msgs/msg/Float64MultiArray', CONTROLLER_NODE, 'stream',
            'Joint torque command, the ros2_control effort-controller convention: the simulator '
            'holds it over [t_k, t_k+1). In lockstep the command answering the state at t_k is '
            'the first one received after that state was published.',
            (
                Field('layout', 'empty (dim = [], data_offset = 0), as ros2_control expects', '-'),
                Field('data[i]', 'tau_i, in the order of the `joints` parameter (JOINT_NAMES)',
                      'N*m'),
            ),
        ),
        TopicSpec(
            CLOCK, 'rosgraph_msgs/msg/Clock', SIM_NODE, 'clock',
            'Simulation time, in lockstep mode (nodes run with use_sim_time = true).',
            (Field('clock', 'simulation time t_k of the state just published', 's'),),
        ),
        TopicSpec(
            ROBOT_DESCRIPTION, 'std_msgs/msg/String', SIM_NODE, 'latched',
            'The NOMINAL URDF (the controller model), never the perturbed plant.',
            (Field('data', 'URDF XML text', '-'),),
        ),
        TopicSpec(
            BASE_ODOM, 'nav_msgs/msg/Odometry', SIM_NODE, 'stream',
            'Pose and twist of the free-floating base (ground truth from the plant), one per '
            'simulation step.',
            (
                _STATE_STAMP,
                Field('header.frame_id', f'inertial frame, {WORLD_FRAME!r}', '-'),
                Field('child_frame_id', f'base body frame, {BASE_FRAME!r}', '-'),
                Field('pose.pose.position', 'base frame origin in the inertial frame', 'm'),
                Field('pose.pose.orientation', 'unit quaternion (x, y, z, w), base to inertial',
                      '-'),
                Field('pose.covariance', 'all zero: ground truth, not an estimate', '-'),
                Field('twist.twist.linear', 'base linear velocity, in the base frame '
                      '(nav_msgs convention, = Pinocchio LOCAL)', 'm/s'),
                Field('twist.twist.angular', 'base angular velocity, in the base frame', 'rad/s'),
                Field('twist.covariance', 'all zero', '-'),
            ),
        ),
        TopicSpec(
            REFERENCE, 'sensor_msgs/msg/JointState', CONTROLLER_NODE, 'introspection',
            'The desired trajectory at the state time.',
            (
                Field('header.stamp', 'simulation time t at which the reference is evaluated',
                      's'),
                Field('header.frame_id', 'unused (empty)', '-'),
                Field('name[i]', 'joint names, JOINT_NAMES order', '-'),
                Field('position[i]', 'q_d_i, desired angle', 'rad'),
                Field('velocity[i]', 'qdot_d_i, desired rate', 'rad/s'),
                Field('effort[i]', 'qddot_d_i, desired acceleration (not an effort)', 'rad/s^2'),
            ),
            series=(('q_d', 'position'), ('qdot_d', 'velocity'), ('qddot_d', 'effort')),
        ),
        TopicSpec(
            E1, 'sensor_msgs/msg/JointState', CONTROLLER_NODE, 'introspection',
            'Position tracking error.',
            _joint_vector('e1', 'position', 'q_i - q_d_i', 'rad'),
            series=(('e1', 'position'),),
        ),
        TopicSpec(
            E2, 'sensor_msgs/msg/JointState', CONTROLLER_NODE, 'introspection',
            'Velocity tracking error.',
            _joint_vector('e2', 'velocity', 'qdot_i - qdot_d_i', 'rad/s'),
            series=(('e2', 'velocity'),),
        ),
        TopicSpec(
            S, 'sensor_msgs/msg/JointState', CONTROLLER_NODE, 'introspection',
            'The NFSMS sliding variable.',
            _joint_vector('s', 'velocity', 'e2_i + N(e1) (ka Sc_i + kb Sz_i), eq. 7', 'rad/s'),
            series=(('s', 'velocity'),),
        ),
        TopicSpec(
            C_HAT, 'std_msgs/msg/Float64MultiArray', CONTROLLER_NODE, 'introspection',
            'Adaptive estimates chat_m of c_m = [c1^2, c2^2, c3^2] (Assumption 1, eq. 24), '
            "after this step's update.",
            (
                Field('layout.dim[0]', "label 'c_hat', size 3, stride 3", '-'),
                # f_dis = H0^-1 (d - dC qdot - dH qddot) is an acceleration (Assumption 1).
                Field('data[0]', 'estimate of c1^2 (bound term c1 of ||f_dis||)', '(rad/s^2)^2'),
                Field('data[1]', 'estimate of c2^2 (term c2 ||q||)', '(1/s^2)^2'),
                Field('data[2]', 'estimate of c3^2 (term c3 ||qdot||^2)', '(1/rad)^2'),
            ),
        ),
        TopicSpec(
            U_EQ, 'sensor_msgs/msg/JointState', CONTROLLER_NODE, 'introspection',
            'Equivalent-control part of the torque.',
            _joint_vector('u_eq', 'effort', 'equivalent control, eq. 21', 'N*m'),
            series=(('u_eq', 'effort'),),
        ),
        TopicSpec(
            U_SW, 'sensor_msgs/msg/JointState', CONTROLLER_NODE, 'introspection',
            'Switching (reaching-law) part of the torque.',
            _joint_vector('u_sw', 'effort', 'switching control, eq. 22', 'N*m'),
            series=(('u_sw', 'effort'),),
        ),
        TopicSpec(
            U_AD, 'sensor_msgs/msg/JointState', CONTROLLER_NODE, 'introspection',
            'Adaptive part of the torque; tau = u_eq + u_sw + u_ad (eq. 20), before saturation.',
            _joint_vector('u_ad', 'effort', 'adaptive control, eq. 23', 'N*m'),
            series=(('u_ad', 'effort'),),
        ),
        TopicSpec(
            TIMING, 'std_msgs/msg/Float64MultiArray', CONTROLLER_NODE, 'introspection',
            'Timing of the control step that produced the last command.',
            (
                Field('layout.dim[0]', "label 'timing', size 4, stride 4", '-'),
                Field('data[0]', 'compute_time_s: wall time from state receipt to command '
                      'publication', 's'),
                Field('data[1]', 'dt_s: control step used by the update', 's'),
                Field('data[2]', 'stamp_s: simulation time of the state answered', 's'),
                Field('data[3]', 'overrun_count: updates so far whose compute_time_s exceeded '
                      'the 1 ms step budget', '-'),
            ),
        ),
    )
}


#: The controller's per-joint JointState topics: ``~/`` name -> (series, field) pairs.
#: The QoS of the topics a node publishes once a step (or every few steps), which a lockstep
#: recorder gate counts; the latched ones go out once.
PER_STEP_QOS = frozenset({'stream', 'clock', 'introspection'})


def published_by(node: str, per_step: bool = False) -> tuple[str, ...]:
    """The contract's topics that ``node`` publishes, in contract order; ``per_step``: only
    those it publishes with the steps (:data:`PER_STEP_QOS`), which its recorder gate counts."""
    return tuple(t.name for t in FIELDS.values() if t.publisher == node
                 and (not per_step or t.qos in PER_STEP_QOS))


JOINT_VECTOR_TOPICS: Mapping[str, tuple[tuple[str, str], ...]] = {
    name: spec.series for name, spec in FIELDS.items() if spec.series}


class ServiceSpec(NamedTuple):
    """One service of the contract."""

    name: str
    srvtype: str
    server: str
    meaning: str


SERVICES: Mapping[str, ServiceSpec] = {
    RESET: ServiceSpec(
        RESET, RESET_TYPE, CONTROLLER_NODE,
        'Restart the adaptive law: c_hat back to its configured initial value and the timing '
        'counters to zero, applied at the next control step. success = false with a message '
        'when refused.',
    ),
}
