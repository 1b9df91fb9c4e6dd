"""/tf and /tf_static for a recorded bag, from its robot description and states
(``fftsm bag add-tf``, docs/recording.md).

The ROS wheels of this project ship no tf2_msgs type support, so no node publishes transforms;
the bag holds everything needed to compute them instead: ``/robot_description`` (the URDF),
``/joint_states`` (the joints) and ``/base/odom`` (the floating base's pose in ``world``).
:func:`add_tf` rewrites a bag with, for every state, one ``tf2_msgs/TFMessage`` on ``/tf``:
each link moved by a joint from its parent link, and ``world`` to the URDF's root link from the
base pose at every state that has one (``/base/odom`` may come at a lower rate; tf interpolates
between its samples). The links behind fixed joints go once onto ``/tf_static`` (transient
local, as robot_state_publisher offers it). A 3D view (Foxglove, RViz) then places every link
of the URDF over the run.

The transforms come from the URDF's kinematic tree (:class:`LinkTransforms`): a joint moves its
child link from its parent by its origin, then by its motion at q (a rotation about its axis for
a revolute or continuous joint, a translation along it for a prismatic one), for all states at
once. The states and base poses are read a topic at a time (:mod:`fftsm_msgs_py.cdr_batch`), the
messages written from one template per layout (:class:`fftsm_msgs_py.cdr.TFMessageWriter`) and
spliced into the MCAP file after their states, the other messages as they were
(:mod:`fftsm_tools.recording.mcap_splice`).
"""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py import contract
from fftsm_tools.errors import ToolsError

TF = '/tf'
TF_STATIC = '/tf_static'
TF_TYPE = 'tf2_msgs/msg/TFMessage'
ORIGINAL_SUFFIX = '.orig'  # the bag's MCAP file before the transforms were added
_SCRATCH = '.add_tf'
_RULE = '=' * 80
#: The ros2msg schema of tf2_msgs/TFMessage, as rosbag2 writes it (the definition, then each
#: nested type's), and its type description hash (``test_tf.py`` checks both against the
#: rosbags typestore's).
TF_SCHEMA = '\n'.join([
    'geometry_msgs/TransformStamped[] transforms', _RULE,
    'MSG: geometry_msgs/TransformStamped', 'std_msgs/Header header', 'string child_frame_id',
    'geometry_msgs/Transform transform', _RULE,
    'MSG: std_msgs/Header', 'builtin_interfaces/Time stamp', 'string frame_id', _RULE,
    'MSG: builtin_interfaces/Time', 'int32 sec', 'uint32 nanosec', _RULE,
    'MSG: geometry_msgs/Transform', 'geometry_msgs/Vector3 translation',
    'geometry_msgs/Quaternion rotation', _RULE,
    'MSG: geometry_msgs/Vector3', 'float64 x', 'float64 y', 'float64 z', _RULE,
    'MSG: geometry_msgs/Quaternion', 'float64 x', 'float64 y', 'float64 z', 'float64 w', ''])
TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
#: /tf_static's offered QoS (rosbag2 v9 metadata): transient local, keep last 1.
_NEVER = {'sec': 0, 'nsec': 0}
STATIC_QOS = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
              'durability': 'transient_local', 'deadline': _NEVER, 'lifespan': _NEVER,
              'liveliness': 'automatic', 'liveliness_lease_duration': _NEVER,
              'avoid_ros_namespace_conventions': False}
#: Joints that move with their position in /joint_states; the others of the URDF's moving kinds
#: (floating, planar) stay at their origin, as the state carries no pose for them.
_ROTATING, _SLIDING = ('revolute', 'continuous'), ('prismatic',)
_KINDS = (*_ROTATING, *_SLIDING, 'fixed', 'floating', 'planar')

Array = NDArray[np.float64]
Transform = tuple[str, str, Array, Array]  # parent, child, xyz (m), xyzw


@dataclass(frozen=True)
class Joint:
    """A URDF joint: its child link's frame in its parent link's at q = 0, and its motion."""

    name: str
    kind: str  #: URDF joint type
    parent: str
    child: str
    xyz: Array  #: origin translation (m)
    xyzw: Array  #: origin rotation (unit quaternion of its rpy)
    axis: Array  #: unit axis, in the child link's frame


def _floats(element: ET.Element | None, key: str, default: str, what: str) -> Array:
    text = default if element is None else element.get(key, default)
    try:
        values = np.array([float(x) for x in text.split()], dtype=np.float64)
    except ValueError as err:
        raise ToolsError(f'the robot description: {what} {key}={text!r} is not three '
                         'numbers') from err
    if values.shape != (3,) or not np.isfinite(values).all():
        raise ToolsError(f'the robot description: {what} {key}={text!r} is not three finite '
                         'numbers')
    return values


def _link(joint: ET.Element, end: str) -> str:
    found = joint.find(end)
    return '' if found is None else found.get('link', '')


def rpy_quaternion(rpy: Array) -> Array:
    """The unit quaternion (x y z w) of URDF roll, pitch, yaw (rad): R = Rz(yaw) Ry(pitch)
    Rx(roll)."""
    cr, cp, cy = np.cos(rpy / 2)
    sr, sp, sy = np.sin(rpy / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def quaternion_product(a: Array, b: Array) -> Array:
    """Hamilton product ``a b`` of quaternions (x y z w, last axis; broadcast)."""
    ax, ay, az, aw = (a[..., i] for i in range(4))
    bx, by, bz, bw = (b[..., i] for i in range(4))
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def _cross(a: Array, b: Array) -> Array:
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def rotate(xyzw: Array, v: Array) -> Array:
    """The vectors ``v`` rotated by the unit quaternions ``xyzw`` (last axis; broadcast)."""
    u, w = xyzw[..., :3], xyzw[..., 3:]
    t = 2 * _cross(u, v)
    return v + w * t + _cross(u, t)


def parse_tree(urdf: Any) -> tuple[str, tuple[Joint, ...]]:
    """The root link and the joints of ``urdf`` (XML text) from the root down (depth first,
    each link's joints in the file's order).

    Raises:
        ToolsError: not a URDF: unparsable, no links, a joint of an unknown type or naming
            unknown links, a link with two parents, or not one tree.
    """
    if not isinstance(urdf, str):
        raise ToolsError(f'the robot description must be URDF text, got {type(urdf).__name__}')
    try:
        robot = ET.fromstring(urdf)
    except ET.ParseError as err:
        raise ToolsError(f'cannot parse the robot description ({err}); it starts '
                         f'{urdf[:80]!r}') from err
    links = [link.get('name', '') for link in robot.findall('link')]
    if robot.tag != 'robot' or not links:
        raise ToolsError(f'the robot description is not a URDF with links; it starts '
                         f'{urdf[:80]!r}')
    joints: list[Joint] = []
    for element in robot.findall('joint'):
        name, kind = element.get('name', ''), element.get('type', '')
        parent, child = (_link(element, end) for end in ('parent', 'child'))
        if kind not in _KINDS:
            raise ToolsError(f'the robot description: joint {name!r} has type {kind!r}; known: '
                             f'{", ".join(_KINDS)}')
        if parent not in links or child not in links:
            raise ToolsError(f'the robot description: joint {name!r} joins {parent!r} to '
                             f'{child!r}, which are not both links of it')
        origin = element.find('origin')
        what = f'joint {name!r} origin'
        axis = _floats(element.find('axis'), 'xyz', '1 0 0', f'joint {name!r} axis')
        norm = float(np.linalg.norm(axis))
        if kind in (*_ROTATING, *_SLIDING) and norm == 0.0:
            raise ToolsError(f'the robot description: joint {name!r} has a zero axis')
        joints.append(Joint(name, kind, parent, child, _floats(origin, 'xyz', '0 0 0', what),
                            rpy_quaternion(_floats(origin, 'rpy', '0 0 0', what)),
                            axis / (norm or 1.0)))
    children: dict[str, list[Joint]] = {}
    parents: dict[str, str] = {}
    for joint in joints:
        if joint.child in parents:
            raise ToolsError(f'the robot description: link {joint.child!r} has two parents, '
                             f'{parents[joint.child]!r} and {joint.parent!r}')
        parents[joint.child] = joint.parent
        children.setdefault(joint.parent, []).append(joint)
    roots = [link for link in links if link not in parents]
    if len(roots) != 1:
        raise ToolsError(f'the robot description must be one tree of links; its roots: '
                         f'{roots!r}')
    ordered: list[Joint] = []
    pending = list(reversed(children.get(roots[0], [])))
    while pending:
        joint = pending.pop()
        ordered.append(joint)
        pending.extend(reversed(children.get(joint.child, [])))
    if len(ordered) != len(joints):
        raise ToolsError('the robot description must be one tree of links; some joints are '
                         'not under its root link')
    return roots[0], tuple(ordered)


class LinkTransforms:
    """The transforms between the links of a URDF under a free-flyer base.

    Args:
        urdf: the robot description (XML text).
        world: the inertial frame the base pose is given in.
    """

    def __init__(self, urdf: str, world: str = contract.WORLD_FRAME) -> None:
        self.root_link, joints = parse_tree(urdf)
        self.world = world
        self.fixed = tuple(j for j in joints if j.kind == 'fixed')
        self.moving = tuple(j for j in joints if j.kind != 'fixed')
        #: Each moving joint's position in the last :meth:`joint_transforms` (rad or m).
        self._q = np.zeros(len(self.moving))

    def moving_frames(self) -> list[tuple[str, str]]:
        return [(j.parent, j.child) for j in self.moving]

    def fixed_frames(self) -> list[tuple[str, str]]:
        return [(j.parent, j.child) for j in self.fixed]

    def transforms(self, q: Array) -> Array:
        """Each moving joint's child link from its parent at the positions ``q`` (rad or m;
        one row per sample, one column per joint of :attr:`moving`): rows of translation
        x y z (m) and rotation x y z w, shape (samples, joints, 7)."""
        q = np.asarray(q, dtype=np.float64)
        out = np.empty((q.shape[0], len(self.moving), 7))
        for k, joint in enumerate(self.moving):
            out[:, k, :3] = joint.xyz
            out[:, k, 3:] = joint.xyzw
            if joint.kind in _ROTATING:  # the origin, then a rotation by q about the axis
                half = q[:, k:k + 1] / 2
                motion = np.concatenate([joint.axis * np.sin(half), np.cos(half)], axis=1)
                out[:, k, 3:] = quaternion_product(joint.xyzw, motion)
            elif joint.kind in _SLIDING:  # the origin, then a translation by q along it
                out[:, k, :3] += rotate(joint.xyzw, joint.axis * q[:, k:k + 1])
        return out

    def fixed_values(self) -> Array:
        """Each fixed joint's child link from its parent: rows of translation and rotation."""
        return np.array([[*j.xyz, *j.xyzw] for j in self.fixed]).reshape(len(self.fixed), 7)

    def joint_transforms(self, joints: Mapping[str, float]) -> list[Transform]:
        """Each link behind a moving joint from its parent link, at the joint positions
        (``joints`` by name; a joint not given, or not finite, keeps its last value)."""
        for k, joint in enumerate(self.moving):
            value = joints.get(joint.name)
            if value is not None and np.isfinite(value):
                self._q[k] = float(value)
        rows = self.transforms(self._q[None])[0]
        return [(j.parent, j.child, row[:3], row[3:]) for j, row in zip(self.moving, rows,
                                                                        strict=True)]

    def base_transform(self, position: Array, orientation_xyzw: Array) -> Transform:
        """``world`` to the root link, from the base pose (the free-flyer configuration)."""
        return (self.world, self.root_link, np.array(position, dtype=np.float64),
                np.array(orientation_xyzw, dtype=np.float64))

    def fixed_transforms(self) -> list[Transform]:
        """Each link behind a fixed joint from its parent (constant)."""
        return [(j.parent, j.child, row[:3], row[3:]) for j, row in zip(self.fixed,
                                                                        self.fixed_values(),
                                                                        strict=True)]


@dataclass(frozen=True)
class AddTfResult:
    """What :func:`add_tf` wrote."""

    path: Path
    tf_messages: int
    static_transforms: int
    base_poses: int  #: /tf messages with world -> root link (a /base/odom at that stamp)
    original: Path | None  #: where the original was kept (None: not kept)


def tf_message(store: Any, stamp: Any, transforms: list[Transform]) -> Any:
    """A rosbags TFMessage object of ``transforms`` (the live view's)."""
    types = store.types
    msgs = []
    for parent, child, xyz, xyzw in transforms:
        header = types['std_msgs/msg/Header'](stamp=stamp, frame_id=parent)
        transform = types['geometry_msgs/msg/Transform'](
            translation=types['geometry_msgs/msg/Vector3'](x=xyz[0], y=xyz[1], z=xyz[2]),
            rotation=types['geometry_msgs/msg/Quaternion'](x=xyzw[0], y=xyzw[1], z=xyzw[2],
                                                           w=xyzw[3]))
        msgs.append(types['geometry_msgs/msg/TransformStamped'](
            header=header, child_frame_id=child, transform=transform))
    return types[TF_TYPE](transforms=msgs)


def _yaml_text(value: Any) -> str:
    import yaml

    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
    return str(yaml.dump(value, Dumper=dumper, default_flow_style=False))


def bag_info(path: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of the bag directory ``path``."""
    import yaml

    metadata = path / 'metadata.yaml'
    try:
        text = metadata.read_text(encoding='utf-8')
        loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
        info = yaml.load(text, Loader=loader)['rosbag2_bagfile_information']
    except (OSError, yaml.YAMLError, TypeError, KeyError) as err:
        raise ToolsError(f'{str(path)!r} is not a readable rosbag2 bag: {metadata} '
                         f'({type(err).__name__}: {err})') from err
    if not isinstance(info, dict) or not isinstance(info.get('topics_with_message_count'),
                                                    list):
        raise ToolsError(f'{str(path)!r} is not a readable rosbag2 bag: {metadata} lists no '
                         'topics')
    return info


def _topic_entry(topic: str, count: int, qos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    return {'message_count': count, 'topic_metadata': {
        'name': topic, 'type': TF_TYPE, 'serialization_format': 'cdr',
        'offered_qos_profiles': [dict(q) for q in qos], 'type_description_hash': TF_HASH}}


def _forward_filled(q: Array) -> Array:
    """Each column's last finite value at every row (0 before the first)."""
    rows = np.arange(q.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(np.isfinite(q), rows, -1), axis=0)
    filled = np.take_along_axis(q, np.maximum(last, 0), axis=0)
    return np.where(last >= 0, filled, 0.0)


def add_tf(path: Path | str, keep_original: bool = True) -> AddTfResult:
    """Rewrite the bag directory ``path`` with /tf (one message per /joint_states) and
    /tf_static, computed from its /robot_description, /joint_states and /base/odom; the
    original MCAP file and metadata are kept as ``<name>.mcap.orig`` and
    ``metadata.yaml.orig``.

    Raises:
        ToolsError: not a bag, a bag without a robot description, states or base poses, a bag
            that has /tf already, or a previous run's original in the way.

    ``keep_original`` False (``fftsm run``, on the bag it has just recorded) deletes the
    original instead.
    """
    from fftsm_msgs_py import cdr_batch
    from fftsm_msgs_py.cdr import TFMessageWriter, string_from_bytes
    from fftsm_msgs_py.errors import InterfaceError
    from fftsm_tools.recording import mcap_splice as mcap

    path = Path(path)
    if not path.is_dir():
        raise ToolsError(f'{str(path)!r} is not a readable rosbag2 bag: not a directory')
    info = bag_info(path)
    topics = {t['topic_metadata']['name'] for t in info['topics_with_message_count']}
    if TF in topics or TF_STATIC in topics:
        raise ToolsError(f'{str(path)!r} has {TF} already')
    missing = [t for t in (contract.ROBOT_DESCRIPTION, contract.JOINT_STATES,
                           contract.BASE_ODOM) if t not in topics]
    if missing:
        raise ToolsError(f'{str(path)!r} has no {", ".join(missing)}: the transforms need '
                         'the robot description, the joint states and the base pose')
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise ToolsError(f'{str(path)!r} holds {len(files)} MCAP files; add-tf rewrites '
                         'single-file MCAP bags (as fftsm record writes them)')
    mcap_path = files[0]
    original = mcap_path.with_name(mcap_path.name + ORIGINAL_SUFFIX)
    if original.exists() or (path / f'metadata.yaml{ORIGINAL_SUFFIX}').exists():
        raise ToolsError(f'{str(original)!r} exists (a previous add-tf or repair?); move it '
                         'away first')
    source = mcap.read_mcap(mcap_path)
    channel = {t: source.topics.get(t) for t in (contract.ROBOT_DESCRIPTION,
                                                 contract.JOINT_STATES, contract.BASE_ODOM)}
    absent = [t for t, c in channel.items() if c is None]
    if absent:
        raise ToolsError(f'{str(mcap_path)!r} has no channel for {", ".join(absent)}')
    descriptions, _, _ = source.messages(channel[contract.ROBOT_DESCRIPTION] or 0)
    states, state_log_ns, state_at = source.messages(channel[contract.JOINT_STATES] or 0)
    odoms, _, _ = source.messages(channel[contract.BASE_ODOM] or 0)
    try:
        urdf = string_from_bytes(descriptions[0], 'robot description') if descriptions else ''
        if not urdf:
            raise ToolsError(f'{str(path)!r}: /robot_description holds no URDF')
        links = LinkTransforms(urdf)
        names = cdr_batch.joint_state_names(states[0]) if states else ()
        read = cdr_batch.joint_states(states, names)
        odom_ns, odom = cdr_batch.odometry(odoms)
        columns = {name: k for k, name in enumerate(names)}
        q = np.zeros((len(states), len(links.moving)))
        for k, joint in enumerate(links.moving):
            if joint.name in columns:
                q[:, k] = read.position[:, columns[joint.name]]
        values = links.transforms(_forward_filled(q))
        # The base pose of each state's stamp (the last /base/odom of that stamp).
        order = np.argsort(odom_ns, kind='stable')
        last = np.r_[odom_ns[order][1:] != odom_ns[order][:-1], True] if order.size \
            else np.zeros(0, bool)
        keys, rows = odom_ns[order][last], order[last]
        at = np.minimum(np.searchsorted(keys, read.stamp_ns), max(keys.size - 1, 0))
        posed = (keys[at] == read.stamp_ns) if keys.size else np.zeros(len(states), bool)
        base = odom[rows[at[posed]], :7]
        plain = TFMessageWriter(links.moving_frames())
        with_base = TFMessageWriter([(links.world, links.root_link), *links.moving_frames()])
        messages: list[bytes] = [b''] * len(states)
        for writer, which, rows_values in (
                (plain, np.flatnonzero(~posed), values[~posed]),
                (with_base, np.flatnonzero(posed),
                 np.concatenate([base[:, None], values[posed]], axis=1))):
            block = writer.encode_many(read.stamp_ns[which], rows_values).tobytes()
            for i, k in enumerate(which.tolist()):
                messages[k] = block[i * writer.size:(i + 1) * writer.size]
        static = links.fixed_frames()
        first_ns = min((int(c.log_ns.min()) for c in source.chunks if c.log_ns.size),
                       default=0)
        static_bytes = TFMessageWriter(static).encode(first_ns, links.fixed_values()) \
            if static else b''
    except InterfaceError as err:
        raise ToolsError(f'{str(path)!r}: {err}') from err
    schema_id = max(source.schemas, default=0) + 1
    tf_id = max(source.channels, default=0) + 1
    definitions = [mcap.schema_record(schema_id, TF_TYPE, 'ros2msg', TF_SCHEMA),
                   mcap.channel_record(tf_id, schema_id, TF, 'cdr',
                                       {'offered_qos_profiles': '[]'})]
    insertions = [mcap.Insertion(tf_id, messages, state_log_ns, state_at)]
    entries = [_topic_entry(TF, len(messages), [])]
    if static:
        definitions.append(mcap.channel_record(
            tf_id + 1, schema_id, TF_STATIC, 'cdr',
            {'offered_qos_profiles': _yaml_text([STATIC_QOS]).strip()}))
        insertions.insert(0, mcap.Insertion(tf_id + 1, [static_bytes],
                                            np.array([first_ns]), np.array([-1])))
        entries.append(_topic_entry(TF_STATIC, 1, [STATIC_QOS]))
    added = len(messages) + (1 if static else 0)
    info = dict(info)
    info['topics_with_message_count'] = [*info['topics_with_message_count'], *entries]
    info['message_count'] = int(info.get('message_count') or 0) + added
    if isinstance(info.get('files'), list) and len(info['files']) == 1:
        info['files'] = [{**info['files'][0],
                          'message_count': int(info['files'][0]['message_count']) + added}]
    scratch = path / _SCRATCH
    if scratch.exists():
        shutil.rmtree(scratch)  # left by an interrupted add-tf: ours to remove
    scratch.mkdir()
    new_mcap, new_metadata = scratch / mcap_path.name, scratch / 'metadata.yaml'
    text = _yaml_text(info)  # (dumped once: the file's is the same text, one level in)
    mcap.write_mcap(new_mcap, source, definitions, insertions,
                    {'rosbag2': {'serialized_metadata': text.strip()}})
    new_metadata.write_text('rosbag2_bagfile_information:\n' + ''.join(
        f'  {line}' for line in text.splitlines(keepends=True)), encoding='utf-8')
    metadata = path / 'metadata.yaml'
    if keep_original:
        mcap_path.rename(original)
        metadata.rename(metadata.with_name(metadata.name + ORIGINAL_SUFFIX))
    new_mcap.replace(mcap_path)
    new_metadata.replace(metadata)
    shutil.rmtree(scratch)
    return AddTfResult(path, len(messages), len(links.fixed), int(posed.sum()),
                       original if keep_original else None)
