"""rclpy QoS profiles of the contract, built from :data:`fftsm_msgs_py.contract.QOS`.

Publishers and subscribers of our own nodes use these; the reasons for each choice are in
``contract.QOS`` (and so in ``docs/interfaces.md``).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fftsm_msgs_py.contract import FIELDS, QOS, QosSpec
from fftsm_msgs_py.errors import InterfaceError

_RELIABILITY = {
    'reliable': ReliabilityPolicy.RELIABLE,
    'best_effort': ReliabilityPolicy.BEST_EFFORT,
}
_DURABILITY = {
    'volatile': DurabilityPolicy.VOLATILE,
    'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
}


def profile_from_spec(spec: QosSpec) -> QoSProfile:
    """The rclpy profile of one contract QoS spec (keep_last history)."""
    try:
        reliability = _RELIABILITY[spec.reliability]
        durability = _DURABILITY[spec.durability]
    except KeyError as err:
        raise InterfaceError(f'unknown QoS policy value {err.args[0]!r} in {spec!r}') from err
    if spec.depth < 1:
        raise InterfaceError(f'QoS depth must be >= 1, got {spec.depth!r}')
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=reliability,
        durability=durability,
    )


def profile(name: str) -> QoSProfile:
    """The profile named ``name`` in ``contract.QOS`` ('stream', 'clock', ...)."""
    if name not in QOS:
        raise InterfaceError(f'unknown QoS profile {name!r}; known: {sorted(QOS)}')
    return profile_from_spec(QOS[name])


def topic_qos(topic: str) -> QoSProfile:
    """The profile a contract topic (e.g. ``JOINT_STATES`` or ``E1``) is published with."""
    if topic not in FIELDS:
        raise InterfaceError(f'topic {topic!r} is not in the contract; known: {sorted(FIELDS)}')
    return profile(FIELDS[topic].qos)


#: /joint_states, /effort_controller/commands, /base/odom.
STREAM_QOS = profile('stream')
#: /clock (compatible with rclpy's best-effort TimeSource subscription).
CLOCK_QOS = profile('clock')
#: /robot_description (transient local, depth 1).
ROBOT_DESCRIPTION_QOS = profile('latched')
#: The controller's ``~/`` introspection topics.
INTROSPECTION_QOS = profile('introspection')
#: /fftsm_recorder/status (fftsm_msgs_py.recorder_link).
RECORDER_STATUS_QOS = profile('recorder_status')
#: The controller's /joint_states reader: the newest state only.
LATEST_STATE_QOS = profile('latest_state')
