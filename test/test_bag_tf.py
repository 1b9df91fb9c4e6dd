"""``fftsm bag add-tf``: /tf and /tf_static from a bag's description, states and base poses.

The transforms are read back with the independent MCAP reader (mcap_ros2), chained from
``world`` to a link, and compared with the link's placement from Pinocchio's forward
kinematics of the plant model (``fftsm_sim.plant``) at the same state.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from bag_helpers import read_mcap

from fftsm_msgs_py import contract
from fftsm_msgs_py.cdr import JointStateWriter, OdometryWriter
from fftsm_sim.description import URDF_PATH
from fftsm_sim.robot import parse_robot
from fftsm_tools.bag import BagWriter, typestore
from fftsm_tools.bag_tf import TF, TF_STATIC, add_tf
from fftsm_tools.cli import main
from fftsm_tools.errors import ToolsError

DATA = Path(__file__).parent / 'data' / 'robots'
MS = 1_000_000


def _write_bag(path: Path, urdf: str, joints: tuple[str, ...], states: int, odom_every: int,
               seed: int = 0) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A bag as the simulator records it: the description, states each 1 ms and the base pose
    every ``odom_every`` states. Returns each state's (base position, xyzw, joint positions)."""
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
        state_writer = JointStateWriter(joints, ('position', 'velocity'))
        odom_writer = OdometryWriter()
        for k in range(states):
            q = rng.uniform(-1.5, 1.5, len(joints))
            position = rng.normal(0.0, 0.5, 3)
            quat = rng.normal(size=4)
            quat /= np.linalg.norm(quat)
            t = k * MS
            bag.write(state_conn, t, state_writer.encode(t, q, np.zeros(len(joints))))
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


@pytest.mark.parametrize('robot', ['shipped', 'arm7_gripper'])
def test_a_links_transform_chain_is_its_forward_kinematics(robot: str, tmp_path: Path) -> None:
    if robot == 'shipped':
        spec = parse_robot(None, None)
    else:
        import yaml

        section = yaml.safe_load((DATA / f'{robot}.yaml').read_text())['robot']
        spec = parse_robot(section, DATA)
    bag = tmp_path / 'bag'
    truth = _write_bag(bag, spec.urdf, spec.joints, states=25, odom_every=5)
    result = add_tf(bag)
    assert result.tf_messages == 25 and result.base_poses == 5
    assert (bag / 'bag.mcap.orig').is_file() and (bag / 'metadata.yaml.orig').is_file()

    messages = read_mcap(bag)
    static = [m for topic, _, _, m in messages if topic == TF_STATIC]
    tf = [(t, m) for topic, t, _, m in messages if topic == TF]
    assert len(tf) == 25
    assert [t for t, _ in tf] == [k * MS for k in range(25)]  # each at its state's log time
    # The plant's own model of the same description, for the reference placements.
    from fftsm_sim.plant import build_free_floating_model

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
