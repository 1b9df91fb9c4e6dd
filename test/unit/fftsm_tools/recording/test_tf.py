"""``fftsm bag add-tf``: /tf and /tf_static from a bag's description, states and base poses.

The transforms are read back with the independent MCAP reader (mcap_ros2), chained from
``world`` to a link, and compared with the link's placement from Pinocchio's forward
kinematics of the plant model (``fftsm_sim.plant_model``) at the same state. Their bytes are
rosbags' serialization of the same messages, and every other message of the bag is the same
bytes at the same log time as before.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from bag_helpers import check_bag, read_mcap, read_rosbags
from repo_paths import DATA

from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import JointStateWriter, OdometryWriter, clock_bytes
from fftsm_sim.description import URDF_PATH
from fftsm_sim.robot import parse_robot
from fftsm_tools.cli import main
from fftsm_tools.errors import ToolsError
from fftsm_tools.recording.bag import BagWriter, typestore
from fftsm_tools.recording.tf import TF, TF_HASH, TF_SCHEMA, TF_STATIC, LinkTransforms, add_tf

DATA = DATA / 'robots'
MS = 1_000_000


def _write_bag(path: Path, urdf: str, joints: tuple[str, ...], states: int, odom_every: int,
               seed: int = 0, blank: int | None = None
               ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A bag as the simulator records it: the description, states each 1 ms and the base pose
    every ``odom_every`` states, and a clock message at each state. The state ``blank`` has
    no positions (its joints keep the previous state's). Returns each state's (base
    position, xyzw, joint positions)."""
    rng = np.random.default_rng(seed)
    store = typestore()
    bag = BagWriter(path)
    truth = []
    try:
        description = bag.add_topic(contract.ROBOT_DESCRIPTION, 'std_msgs/msg/String')
        bag.write(description, 0, store.serialize_cdr(
            store.types['std_msgs/msg/String'](data=urdf), 'std_msgs/msg/String'))
        state_conn = bag.add_topic(contract.JOINT_STATES, 'sensor_msgs/msg/JointState')
        odom_conn = bag.add_topic(contract.BASE_ODOM, 'nav_msgs/msg/Odometry')
        clock_conn = bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        state_writer = JointStateWriter(joints, ('position', 'velocity'))
        no_positions = JointStateWriter(joints, ('velocity',))
        odom_writer = OdometryWriter()
        for k in range(states):
            q = rng.uniform(-1.5, 1.5, len(joints))
            position = rng.normal(0.0, 0.5, 3)
            quat = rng.normal(size=4)
            quat /= np.linalg.norm(quat)
            t = k * MS
            if k == blank:
                q = truth[-1][2]
                bag.write(state_conn, t, no_positions.encode(t, velocity=np.zeros(len(joints))))
            else:
                bag.write(state_conn, t, state_writer.encode(t, q, np.zeros(len(joints))))
            bag.write(clock_conn, t, clock_bytes(t))
            if k % odom_every == 0:
                bag.write(odom_conn, t, odom_writer.encode(t, position, quat, np.zeros(3),
                                                           np.zeros(3)))
            truth.append((position, quat, q))
    finally:
        bag.close()
    return truth


def _chain(transforms: dict[str, tuple[str, pin.SE3]], link: str) -> tuple[str, pin.SE3]:
    """Compose parent-to-child transforms up from ``link`` to the frame with no parent."""
    placement = pin.SE3.Identity()
    while link in transforms:
        parent, parent_to_link = transforms[link]
        placement = parent_to_link * placement
        link = parent
    return link, placement


@pytest.mark.parametrize('robot', ['shipped', 'arm7_gripper', 'arm7_mimic_gripper'])
def test_a_links_transform_chain_is_its_forward_kinematics(robot: str, tmp_path: Path) -> None:
    if robot == 'shipped':
        spec = parse_robot(None, None)
    else:
        import yaml

        section = yaml.safe_load((DATA / f'{robot}.yaml').read_text())['robot']
        spec = parse_robot(section, DATA)
    bag = tmp_path / 'bag'
    truth = _write_bag(bag, spec.urdf, spec.joints, states=25, odom_every=5, blank=12)
    result = add_tf(bag)
    assert result.tf_messages == 25 and result.base_poses == 5
    assert (bag / 'bag.mcap.orig').is_file() and (bag / 'metadata.yaml.orig').is_file()

    messages = read_mcap(bag)
    static = [m for topic, _, _, m in messages if topic == TF_STATIC]
    tf = [(t, m) for topic, t, _, m in messages if topic == TF]
    assert len(tf) == 25
    assert [t for t, _ in tf] == [k * MS for k in range(25)]  # each at its state's log time
    # The plant's own model of the same description, for the reference placements.
    from fftsm_sim.plant_model import build_free_floating_model

    model = build_free_floating_model(spec.urdf, spec.joints)
    data = model.createData()
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    fixed: dict[str, tuple[str, pin.SE3]] = {}
    for message in static:
        for tr in message['transforms']:
            fixed[tr['child_frame_id']] = (tr['header']['frame_id'], _se3_dict(tr['transform']))
    assert len(fixed) == result.static_transforms
    if robot == 'arm7_gripper':  # its two locked fingers are fixed joints
        assert result.static_transforms >= 2
    base = None
    last_base_edges: dict[str, tuple[str, pin.SE3]] = {}
    for k, (_, message) in enumerate(tf):
        edges = dict(fixed)
        for tr in message['transforms']:
            assert tr['header']['stamp'] == {'sec': 0, 'nanosec': k * MS}
            edges[tr['child_frame_id']] = (tr['header']['frame_id'],
                                           _se3_dict(tr['transform']))
        base_edges = {c: e for c, e in edges.items() if e[0] == contract.WORLD_FRAME}
        assert bool(base_edges) == (k % 5 == 0)
        position, quat, q = truth[k]
        if base_edges:
            base = (position, quat)
            last_base_edges = base_edges
        assert base is not None
        edges.update(last_base_edges)  # (a tf buffer would interpolate; here: the last one)
        x = pin.neutral(model)
        x[:3], x[3:7] = base  # (the base pose tf interpolates; here: the last sample)
        for name, value in zip(spec.joints, q, strict=True):
            x[model.joints[model.getJointId(name)].idx_q] = value
        pin.framesForwardKinematics(model, data, x)
        for link in links[1:]:
            root, placement = _chain(edges, link)
            assert root == contract.WORLD_FRAME, link
            expected = data.oMf[model.getFrameId(link)]
            np.testing.assert_allclose(placement.homogeneous, expected.homogeneous,
                                       atol=1e-12, err_msg=link)


def _se3_dict(transform: dict[str, Any]) -> pin.SE3:
    t, r = transform['translation'], transform['rotation']
    return pin.XYZQUATToSE3(np.array([t['x'], t['y'], t['z'], r['x'], r['y'], r['z'],
                                      r['w']]))


def test_add_tf_refuses_a_bag_without_what_it_needs_and_a_second_run(tmp_path: Path) -> None:
    spec = parse_robot(None, None)
    bag = tmp_path / 'bag'
    _write_bag(bag, spec.urdf, spec.joints, states=3, odom_every=1)
    assert main(['bag', 'add-tf', str(bag), '--quiet']) == 0
    with pytest.raises(ToolsError, match='has /tf already'):
        add_tf(bag)
    assert main(['bag', 'add-tf', str(bag)]) == 2
    empty = tmp_path / 'empty'
    store = typestore()
    writer = BagWriter(empty)
    conn = writer.add_topic(contract.ROBOT_DESCRIPTION, 'std_msgs/msg/String')
    writer.write(conn, 0, store.serialize_cdr(
        store.types['std_msgs/msg/String'](data=URDF_PATH.read_text()), 'std_msgs/msg/String'))
    writer.close()
    with pytest.raises(ToolsError, match='no /joint_states, /base/odom'):
        add_tf(empty)
    with pytest.raises(ToolsError, match='not a readable rosbag2 bag'):
        add_tf(tmp_path / 'nothing')


def test_the_bag_keeps_its_messages_and_gains_rosbags_own_tf_bytes(tmp_path: Path) -> None:
    """Every message of the bag before is in it after, the same bytes at the same log time
    and in the same order; each /tf and /tf_static message is the bytes rosbags serializes
    for the message it decodes to; both readers agree with metadata.yaml; /tf_static is
    offered transient local; the original is kept as it was."""
    spec = parse_robot(None, None)
    bag = tmp_path / 'bag'
    _write_bag(bag, spec.urdf, spec.joints, states=30, odom_every=10)
    before = read_rosbags(bag)
    original = (bag / 'bag.mcap').read_bytes()
    result = add_tf(bag)
    assert (bag / 'bag.mcap.orig').read_bytes() == original
    after = read_rosbags(bag)
    assert [m for m in after if m[0] not in (TF, TF_STATIC)] == before
    assert after[0][0] == TF_STATIC and after[0][1] == before[0][1]
    states = [t for topic, t, _, _ in before if topic == contract.JOINT_STATES]
    assert [t for topic, t, _, _ in after if topic == TF] == states
    store = typestore()
    for topic, _, raw, _ in after:
        if topic in (TF, TF_STATIC):
            message = store.deserialize_cdr(raw, 'tf2_msgs/msg/TFMessage')
            assert bytes(store.serialize_cdr(message, 'tf2_msgs/msg/TFMessage')) == raw
    by_topic = check_bag(bag, [TF, TF_STATIC])
    assert len(by_topic[TF]) == result.tf_messages == 30 and result.base_poses == 3
    from rosbags.rosbag2 import Reader

    from fftsm_tools.recording.tf import STATIC_QOS

    with Reader(bag) as reader:
        (static,) = [c for c in reader.connections if c.topic == TF_STATIC]
        (qos,) = static.ext.offered_qos_profiles  # type: ignore[union-attr]
        assert (qos.durability.name, qos.history.name, qos.depth) == (
            'TRANSIENT_LOCAL', 'KEEP_LAST', 1) == (
            STATIC_QOS['durability'].upper(), STATIC_QOS['history'].upper(),
            STATIC_QOS['depth'])
        assert static.digest == TF_HASH


def test_the_tf_schema_and_hash_are_the_typestores() -> None:
    store = typestore()
    assert store.generate_msgdef('tf2_msgs/msg/TFMessage', ros_version=2)[0] == TF_SCHEMA
    assert store.hash_rihs01('tf2_msgs/msg/TFMessage') == TF_HASH


#: Joints of every kind add-tf moves, with origins that turn (rpy) and axes off the frame's
#: axes, a fixed joint inside the chain and a branch: each transform is checked against
#: Pinocchio's forward kinematics of the same URDF.
TREE = """<robot name="tree">
  <link name="root"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <link name="e"/>
  <joint name="ja" type="revolute"><parent link="root"/><child link="a"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.7 1.9"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="jb" type="fixed"><parent link="a"/><child link="b"/>
    <origin xyz="0 0.5 0" rpy="1.0 0.2 -0.4"/></joint>
  <joint name="jc" type="prismatic"><parent link="b"/><child link="c"/>
    <origin xyz="0.2 0 0.1" rpy="-0.5 0.9 0.1"/><axis xyz="0 0.28 0.96"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="jd" type="continuous"><parent link="c"/><child link="d"/>
    <origin xyz="0 0 0.4" rpy="0 0 2.5"/><axis xyz="0 1 0"/></joint>
  <joint name="je" type="revolute"><parent link="a"/><child link="e"/>
    <origin xyz="0.3 0 0" rpy="2.9 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"""


def test_the_joint_transforms_are_pinocchios_for_turned_origins_and_any_axis() -> None:
    model = pin.buildModelFromXML(TREE)
    data = model.createData()
    links = LinkTransforms(TREE)
    assert [j.name for j in links.moving] == ['ja', 'jc', 'jd', 'je']
    assert [(j.parent, j.child) for j in links.fixed] == [('a', 'b')]
    rng = np.random.default_rng(5)
    q = rng.uniform(-3.0, 3.0, (40, len(links.moving)))
    values = links.transforms(q)
    fixed = links.fixed_values()
    for row, sample in zip(values, q, strict=True):
        x = pin.neutral(model)
        for joint, value in zip(links.moving, sample, strict=True):
            j = model.joints[model.getJointId(joint.name)]
            if j.nq == 2:  # (a continuous joint: cos, sin)
                x[j.idx_q:j.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                x[j.idx_q] = value
        pin.framesForwardKinematics(model, data, x)
        edges = [*zip(links.moving, row, strict=True), *zip(links.fixed, fixed, strict=True)]
        for joint, v in edges:
            want = data.oMf[model.getFrameId(joint.parent)].actInv(
                data.oMf[model.getFrameId(joint.child)])
            got = pin.XYZQUATToSE3(v)
            np.testing.assert_allclose(got.homogeneous, want.homogeneous, atol=1e-12,
                                       err_msg=joint.name)
            assert abs(np.linalg.norm(v[3:]) - 1.0) < 1e-12


@pytest.mark.parametrize(('urdf', 'match'), [
    ('<robot', 'cannot parse the robot description'),
    ('<robot name="r"/>', 'not a URDF with links'),
    ('<robot><link name="a"/><link name="b"/></robot>', r"one tree of links; its roots: "
     r"\['a', 'b'\]"),
    ('<robot><link name="a"/><joint name="j" type="ball"><parent link="a"/>'
     '<child link="a"/></joint></robot>', "joint 'j' has type 'ball'"),
    ('<robot><link name="a"/><joint name="j" type="fixed"><parent link="a"/>'
     '<child link="z"/></joint></robot>', "joins 'a' to 'z'"),
    ('<robot><link name="a"/><link name="b"/><joint name="j" type="revolute">'
     '<parent link="a"/><child link="b"/><axis xyz="0 0 0"/></joint></robot>', 'zero axis'),
    ('<robot><link name="a"/><link name="b"/><joint name="j" type="fixed">'
     '<parent link="a"/><child link="b"/><origin xyz="1 2"/></joint></robot>',
     "origin xyz='1 2' is not three finite numbers"),
])
def test_a_description_that_is_no_tree_of_links_is_refused(urdf: str, match: str) -> None:
    with pytest.raises(ToolsError, match=match):
        LinkTransforms(urdf)
