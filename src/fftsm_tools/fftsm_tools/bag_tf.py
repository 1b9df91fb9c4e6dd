"""/tf and /tf_static for a recorded bag, from its robot description and states
(``fftsm bag add-tf``, docs/recording.md).

The ROS wheels of this project ship no tf2_msgs type support, so no node publishes transforms;
the bag holds everything needed to compute them instead: ``/robot_description`` (the URDF),
``/joint_states`` (the joints) and ``/base/odom`` (the floating base's pose in ``world``).
:func:`add_tf` rewrites a bag with, for every state, one ``tf2_msgs/TFMessage`` on ``/tf``:
each link moved by a joint from its parent link (Pinocchio forward kinematics), and ``world``
to the URDF's root link from the base pose at every state that has one (``/base/odom`` may come
at a lower rate; tf interpolates between its samples). The links behind fixed joints go once onto
``/tf_static`` (transient local, as robot_state_publisher offers it). A 3D view (Foxglove,
RViz) then places every link of the URDF over the run.
"""

from __future__ import annotations

import math
import shutil
import sys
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

Transform = tuple[str, str, NDArray[np.float64], NDArray[np.float64]]  # parent, child, xyz, xyzw


@dataclass(frozen=True)
class _Edge:
    parent_frame: int  #: Pinocchio frame id of the parent link
    child_frame: int  #: Pinocchio frame id of the child link
    parent: str
    child: str


class LinkTransforms:
    """The transforms between the links of a URDF under a free-flyer base.

    Args:
        urdf: the robot description (XML text).
        world: the inertial frame the base pose is given in.
    """

    def __init__(self, urdf: str, world: str = contract.WORLD_FRAME) -> None:
        import pinocchio as pin

        from fftsm_msgs_py.errors import InterfaceError
        from fftsm_msgs_py.free_flyer import free_flyer_model

        try:
            self.model = free_flyer_model(urdf)
        except InterfaceError as err:
            raise ToolsError(str(err)) from err
        self.data = self.model.createData()
        self.world = world
        frames = self.model.frames
        bodies = [i for i, f in enumerate(frames) if f.type == pin.FrameType.BODY]
        self.root = next(i for i in bodies if frames[i].parentJoint == 1)
        moving: list[_Edge] = []
        fixed: list[_Edge] = []
        for child in bodies:
            if child == self.root:
                continue
            joint = frames[frames[child].parentFrame]  # the URDF joint that carries the link
            parent = joint.parentFrame  # the link the joint hangs from
            edge = _Edge(parent, child, frames[parent].name, frames[child].name)
            (fixed if joint.type == pin.FrameType.FIXED_JOINT else moving).append(edge)
        self.moving, self.fixed = tuple(moving), tuple(fixed)
        #: Each moving joint's configuration index, by name.
        self.q_index = {name: self.model.joints[self.model.getJointId(name)].idx_q
                        for name in self.model.names[2:]
                        if self.model.joints[self.model.getJointId(name)].nq == 1}
        self._q = pin.neutral(self.model)

    @property
    def root_link(self) -> str:
        return str(self.model.frames[self.root].name)

    def _placements(self, joints: dict[str, float]) -> Any:
        import pinocchio as pin

        q = self._q  # the base at the origin: the links' relative placements do not depend on it
        for name, value in joints.items():
            index = self.q_index.get(name)
            if index is not None:
                q[index] = value
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf

    def base_transform(self, position: NDArray[np.float64],
                       orientation_xyzw: NDArray[np.float64]) -> Transform:
        """``world`` to the root link, from the base pose (the free-flyer configuration)."""
        import pinocchio as pin

        pose = pin.XYZQUATToSE3(np.concatenate([position, orientation_xyzw]))
        root = self.model.frames[self.root].placement  # the root link on the free-flyer joint
        return _transform(self.world, self.root_link, pose * root)

    def joint_transforms(self, joints: dict[str, float]) -> list[Transform]:
        """Each link behind a moving joint from its parent link, at the joint positions."""
        oMf = self._placements(joints)
        return [_transform(edge.parent, edge.child,
                           oMf[edge.parent_frame].actInv(oMf[edge.child_frame]))
                for edge in self.moving]

    def fixed_transforms(self) -> list[Transform]:
        """Each link behind a fixed joint from its parent (constant)."""
        oMf = self._placements({})
        return [_transform(edge.parent, edge.child,
                           oMf[edge.parent_frame].actInv(oMf[edge.child_frame]))
                for edge in self.fixed]


def _transform(parent: str, child: str, placement: Any) -> Transform:
    import pinocchio as pin

    xyzw = pin.Quaternion(placement.rotation).coeffs()  # x y z w
    return parent, child, np.array(placement.translation, dtype=np.float64), \
        np.array(xyzw, dtype=np.float64)


@dataclass(frozen=True)
class AddTfResult:
    """What :func:`add_tf` wrote."""

    path: Path
    tf_messages: int
    static_transforms: int
    base_poses: int  #: /tf messages with world -> root link (a /base/odom at that stamp)
    original: Path | None  #: where the original was kept (None: not kept)


def tf_message(store: Any, stamp: Any, transforms: list[Transform]) -> Any:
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


def _static_qos() -> Any:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    never = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               never, never, QosLiveliness.AUTOMATIC, never, False)


def add_tf(path: Path | str, progress: bool = False, keep_original: bool = True
           ) -> AddTfResult:
    """Rewrite the bag directory ``path`` with /tf (one message per /joint_states) and
    /tf_static, computed from its /robot_description, /joint_states and /base/odom; the
    original MCAP file and metadata are kept as ``<name>.mcap.orig`` and
    ``metadata.yaml.orig``.

    Raises:
        ToolsError: not a bag, a bag without a robot description, states or base poses, a bag
            that has /tf already, or a previous run's original in the way.

    ``progress``: a progress bar on stderr (the messages copied). ``keep_original`` False
    (``fftsm run``, on the bag it has just recorded) deletes the original instead.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    from fftsm_tools.bag import BagWriter, custom_data, typestore

    path = Path(path)
    store = typestore()
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError) as err:
        raise ToolsError(f'{str(path)!r} is not a readable rosbag2 bag: {err}') from err
    try:
        topics = reader.topics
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
        wanted = [c for c in reader.connections
                  if c.topic in (contract.ROBOT_DESCRIPTION, contract.BASE_ODOM)]
        urdf = None
        poses: dict[tuple[int, int], tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        for conn, _, raw in reader.messages(connections=wanted):
            msg: Any = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == contract.ROBOT_DESCRIPTION:
                urdf = urdf or msg.data
                continue
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            poses[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = (
                np.array([p.x, p.y, p.z]), np.array([o.x, o.y, o.z, o.w]))
        if not urdf:
            raise ToolsError(f'{str(path)!r}: /robot_description holds no URDF')
        links = LinkTransforms(urdf)
        scratch = path / _SCRATCH
        if scratch.exists():
            shutil.rmtree(scratch)  # left by an interrupted add-tf: ours to remove
        new_dir = scratch / mcap_path.stem
        bag = BagWriter(new_dir)
        bag.describe(custom_data(reader))  # (what the bag says of its run, kept)
        counts = {'tf': 0, 'no_pose': 0}
        bar = None
        try:
            connections = {}
            for c in reader.connections:  # (one connection per topic, as in fftsm bags)
                ext: Any = c.ext  # (rosbag2's: serialization format and offered QoS)
                connections[c.id] = bag.connection(c.topic) or bag.add_topic(
                    c.topic, c.msgtype, list(ext.offered_qos_profiles))
            tf_conn = bag.add_topic(TF, TF_TYPE)
            static = links.fixed_transforms()
            static_conn = bag.add_topic(TF_STATIC, TF_TYPE, [_static_qos()]) if static \
                else None
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=reader.message_count, desc='add-tf', unit='msg',
                           file=sys.stderr, mininterval=0.5)
            for conn, log_time, raw in reader.messages():
                if bar is not None:
                    bar.update(1)
                if static_conn is not None:
                    stamp = store.types['builtin_interfaces/msg/Time'](
                        sec=log_time // 1_000_000_000, nanosec=log_time % 1_000_000_000)
                    bag.write(static_conn, log_time,
                              store.serialize_cdr(tf_message(store, stamp, static), TF_TYPE))
                    static_conn = None
                bag.write(connections[conn.id], log_time, raw)
                if conn.topic != contract.JOINT_STATES:
                    continue
                state: Any = store.deserialize_cdr(raw, conn.msgtype)
                joints = {name: float(x) for name, x in zip(state.name, state.position,
                                                            strict=False) if math.isfinite(x)}
                transforms = links.joint_transforms(joints)
                pose = poses.get((state.header.stamp.sec, state.header.stamp.nanosec))
                if pose is None:  # (the base pose comes at its own rate: tf interpolates)
                    counts['no_pose'] += 1
                else:
                    transforms.insert(0, links.base_transform(*pose))
                message = tf_message(store, state.header.stamp, transforms)
                bag.write(tf_conn, log_time, store.serialize_cdr(message, TF_TYPE))
                counts['tf'] += 1
        finally:
            if bar is not None:
                bar.close()
            bag.close()
    finally:
        reader.close()
    metadata = path / 'metadata.yaml'
    if keep_original:
        mcap_path.rename(original)
        metadata.rename(metadata.with_name(metadata.name + ORIGINAL_SUFFIX))
    (new_dir / mcap_path.name).replace(mcap_path)
    (new_dir / 'metadata.yaml').replace(metadata)
    shutil.rmtree(scratch)
    return AddTfResult(path, counts['tf'], len(links.fixed), counts['tf'] - counts['no_pose'],
                       original if keep_original else None)
