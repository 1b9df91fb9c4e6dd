"""Your own arm (docs/robots.md): a scenario's robot section, n joints everywhere, the loader's
checks, and the two test arms of test/data/robots headless and through the nodes."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from repo_paths import DATA

from fftsm_sim.errors import SimError
from fftsm_sim.robot import BASE_LINK, compose, parse_base, parse_robot
from fftsm_tools.headless.loop import run_headless
from fftsm_tools.launch.procenv import fftsm_argv, ros_env
from fftsm_tools.scenario import ScenarioError, load_scenario, parse_scenario

ROBOTS = DATA / 'robots'
ARMS = {'arm6': 6, 'arm7_gripper': 7}


def scenario_doc(name: str) -> dict:
    return yaml.safe_load((ROBOTS / f'{name}.yaml').read_text())


def free_flyer(urdf: str) -> pin.Model:
    model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    model.gravity = pin.Motion.Zero()
    return model


# --- the scenario names its robot: n from it ---------------------------------------------------

@pytest.mark.parametrize('name', ARMS)
def test_each_test_arm_settles_a_0_1_rad_error_in_under_2_s_with_the_paper_gains(
        name: str) -> None:
    scenario = load_scenario(ROBOTS / f'{name}.yaml')
    assert scenario.robot.n == ARMS[name]
    result = run_headless(scenario)
    e1 = result.series['e1']
    assert e1.shape == (scenario.steps + 1, ARMS[name])
    assert np.abs(e1[0]).max() == pytest.approx(0.1, abs=1e-12)
    settled = result.metrics['settling_time_s']['position']
    assert settled is not None and settled < 2.0, result.metrics['settling_time_s']
    assert np.abs(e1[-1]).max() < 1e-3


def test_a_vector_of_the_wrong_length_names_n_and_the_robot() -> None:
    doc = scenario_doc('arm6')
    doc['plant']['initial_state']['q'] = [0.0] * 7
    with pytest.raises(ScenarioError, match=r'plant.initial_state.q: expected a list of 6 .* '
                                            r'\(the robot has n = 6 joints: arm6_joint_1, '):
        parse_scenario(doc, ROBOTS / 'arm6.yaml')
    doc = scenario_doc('arm7_gripper')
    doc['controller']['trajectory']['center'] = [0.0] * 9  # the fingers are locked: n = 7
    with pytest.raises(ScenarioError, match=r'controller.trajectory.center.*7.*n = 7 joints'):
        parse_scenario(doc, ROBOTS / 'arm7_gripper.yaml')


def test_without_a_robot_section_the_shipped_arm_is_unchanged() -> None:
    from fftsm_sim.description import load_urdf

    scenario = load_scenario('paper_case1')
    assert scenario.robot.urdf == load_urdf()  # the file's text, not a rewritten one
    assert scenario.robot.joints == tuple(f'joint_{i}' for i in range(1, 8))


# --- the description the loader composes -------------------------------------------------------

def test_locked_fingers_are_fixed_at_their_value_and_carried_by_the_hand() -> None:
    raw = (ROBOTS / 'arm7_gripper.urdf').read_text()
    robot = parse_robot(scenario_doc('arm7_gripper')['robot'], ROBOTS)
    composed, full = free_flyer(robot.urdf), free_flyer(raw)
    assert composed.nv == 6 + 7 and full.nv == 6 + 9
    # The same configuration: the arm at q, the fingers at their locked 0.02 m.
    q_arm = np.linspace(-0.5, 0.7, 7)
    x_full = pin.neutral(full)
    for i in range(7):
        x_full[full.joints[full.getJointId(f'arm7_joint_{i + 1}')].idx_q] = q_arm[i]
    for finger in ('finger_left_joint', 'finger_right_joint'):
        x_full[full.joints[full.getJointId(finger)].idx_q] = 0.02
    x = pin.neutral(composed)
    x[7:] = q_arm
    seen = []  # each model's placements of the hand and fingers in the arm's root frame
    for model, config in ((composed, x), (full, x_full)):
        data = model.createData()
        pin.framesForwardKinematics(model, data, config)
        root = data.oMf[model.getFrameId('mount')].inverse()
        seen.append({f: root * data.oMf[model.getFrameId(f)]
                     for f in ('finger_left', 'finger_right', 'hand')})
    for frame in ('finger_left', 'finger_right', 'hand'):
        np.testing.assert_allclose(seen[0][frame].homogeneous, seen[1][frame].homogeneous,
                                   atol=1e-14, err_msg=frame)
    # The hand's body carries the fingers' mass.
    hand = composed.inertias[composed.getJointId('arm7_joint_7')]
    assert hand.mass == pytest.approx(1.2 + 0.2 + 0.2, rel=1e-14)


# --- mimic joints: fixed with a locked leader ------------------------------------------------

MIMIC = (ROBOTS / 'arm7_mimic_gripper.urdf').read_text()


def _finger_placements(urdf: str) -> dict[str, pin.SE3]:
    """Each finger's placement in the hand's frame, in the plant built from ``urdf``."""
    model = free_flyer(urdf)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    hand = data.oMf[model.getFrameId('hand')].inverse()
    return {f: hand * data.oMf[model.getFrameId(f)] for f in ('finger_left', 'finger_right')}


def _fixed_origin(urdf: str, joint: str) -> tuple[list[float], list[float]]:
    """The (xyz, rpy) of a fixed joint of a composed description."""
    import xml.etree.ElementTree as ET

    el = next(j for j in ET.fromstring(urdf).findall('joint') if j.get('name') == joint)
    assert el.get('type') == 'fixed' and el.find('mimic') is None
    origin = el.find('origin')
    assert origin is not None
    return ([float(v) for v in origin.get('xyz', '').split()],
            [float(v) for v in origin.get('rpy', '').split()])


@pytest.mark.parametrize(('multiplier', 'offset'), [(None, None), ('1', '0'), ('-0.5', '0.01')])
def test_a_locked_leader_fixes_its_mimic_at_multiplier_times_leader_plus_offset(
        multiplier: str | None, offset: str | None) -> None:
    attrs = ''.join(f' {k}="{v}"' for k, v in (('multiplier', multiplier), ('offset', offset))
                    if v is not None)
    text = MIMIC.replace('<mimic joint="finger_left_joint" multiplier="1" offset="0"/>',
                         f'<mimic joint="finger_left_joint"{attrs}/>')
    assert text != MIMIC or multiplier == '1'
    leader = 0.015  # m
    follower = float(multiplier or 1) * leader + float(offset or 0)  # the URDF's rule, m
    urdf, joints = compose(text, {'finger_left_joint': leader}, None, None, 'mimic.urdf')
    assert joints == tuple(f'arm7_joint_{i}' for i in range(1, 8))
    # By hand: each finger slides along its axis from its origin in the hand's frame, the
    # left along +y from (0.12, 0.02, 0), the right along -y from (0.12, -0.02, 0).
    left, right = [0.12, 0.02 + leader, 0.0], [0.12, -0.02 - follower, 0.0]
    for joint, xyz in (('finger_left_joint', left), ('finger_right_joint', right)):
        origin, rpy = _fixed_origin(urdf, joint)
        np.testing.assert_allclose(origin, xyz, rtol=0, atol=1e-15, err_msg=joint)
        np.testing.assert_array_equal(rpy, [0.0, 0.0, 0.0])
    placed = _finger_placements(urdf)
    for frame, xyz in (('finger_left', left), ('finger_right', right)):
        np.testing.assert_allclose(placed[frame].translation, xyz, rtol=0, atol=1e-15)
        np.testing.assert_allclose(placed[frame].rotation, np.eye(3), rtol=0, atol=1e-15)


def test_the_mimic_gripper_locked_by_its_first_finger_is_the_gripper_with_both_locked() -> None:
    mimic = parse_robot(scenario_doc('arm7_mimic_gripper')['robot'], ROBOTS)
    both = parse_robot(scenario_doc('arm7_gripper')['robot'], ROBOTS)
    assert mimic.joints == both.joints
    a, b = free_flyer(mimic.urdf), free_flyer(both.urdf)
    x = pin.randomConfiguration(a, -np.ones(a.nq), np.ones(a.nq))
    x[3:7] /= np.linalg.norm(x[3:7])
    np.testing.assert_array_equal(pin.crba(a, a.createData(), x), pin.crba(b, b.createData(), x))
    for frame, placement in _finger_placements(mimic.urdf).items():
        np.testing.assert_array_equal(placement.homogeneous,
                                      _finger_placements(both.urdf)[frame].homogeneous)


def test_a_locked_mimic_joint_leaves_its_leader_controlled() -> None:
    urdf, joints = compose(MIMIC, {'finger_right_joint': 0.01}, None, None, 'mimic.urdf')
    assert joints[-1] == 'finger_left_joint' and len(joints) == 8
    origin, _ = _fixed_origin(urdf, 'finger_right_joint')
    np.testing.assert_allclose(origin, [0.12, -0.03, 0.0], rtol=0, atol=1e-15)
    model = free_flyer(urdf)
    assert model.joints[model.getJointId('finger_left_joint')].nv == 1


def test_a_mimic_joint_locked_against_its_locked_leader_is_refused_with_both_values() -> None:
    compose(MIMIC, {'finger_left_joint': 0.02, 'finger_right_joint': 0.02}, None, None, 'm')
    with pytest.raises(SimError, match=r"locked joint 'finger_right_joint' = 0\.03 contradicts "
                                       r"its mimic of 'finger_left_joint' = 0\.02 "):
        compose(MIMIC, {'finger_left_joint': 0.02, 'finger_right_joint': 0.03}, None, None, 'm')


def test_an_unlocked_mimic_pair_and_a_missing_leader_are_refused_by_name() -> None:
    with pytest.raises(SimError, match=r"arm7_mimic_gripper.urdf: joint 'finger_right_joint' "
                                       r"mimics 'finger_left_joint' and neither is locked; the "
                                       r"plant has no mimic joints: lock 'finger_right_joint' or "
                                       r"its leader 'finger_left_joint'"):
        compose(MIMIC, {}, None, None, 'arm7_mimic_gripper.urdf')
    missing = MIMIC.replace('<mimic joint="finger_left_joint"', '<mimic joint="thumb_joint"')
    with pytest.raises(SimError, match=r"joint 'finger_right_joint' mimics 'thumb_joint', which "
                                       r"is not another movable joint of the URDF"):
        compose(missing, {'finger_left_joint': 0.02}, None, None, 'm')


def test_the_spacecraft_base_is_the_floating_body_with_the_arm_at_its_mount() -> None:
    section = scenario_doc('arm7_gripper')['robot']
    robot = parse_robot(section, ROBOTS)
    model = free_flyer(robot.urdf)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    mount = section['base']['mount']
    expected = pin.SE3(pin.rpy.rpyToMatrix(np.array(mount['rpy'])), np.array(mount['xyz']))
    placed = data.oMf[model.getFrameId('mount')]  # the arm's root link, in the base frame
    np.testing.assert_allclose(placed.homogeneous, expected.homogeneous, atol=1e-14)
    # The floating body: the 500 kg spacecraft and the 2 kg mount flange fixed to it.
    assert model.inertias[1].mass == pytest.approx(502.0, rel=1e-14)
    np.testing.assert_allclose(
        free_flyer(robot.urdf).inertias[1].mass, 502.0)
    assert model.frames[model.getFrameId(BASE_LINK)].parentJoint == 1


def test_the_base_inertia_takes_three_principal_values_or_a_matrix() -> None:
    principal = parse_base({'mass': 500.0, 'inertia': [80, 90, 70]}, 'b')
    np.testing.assert_array_equal(principal.inertia, np.diag([80.0, 90.0, 70.0]))
    matrix = parse_base({'mass': 500.0, 'inertia': [[80, 2, 0], [2, 90, 0], [0, 0, 70]]}, 'b')
    assert matrix.inertia[0, 1] == 2.0
    for bad, match in (({'mass': 0.0, 'inertia': [1, 1, 1]},
                        r'mass: expected a number > 0, got 0\.0'),
                       ({'mass': 5.0, 'inertia': [1, -1, 1]}, 'positive'),
                       ({'mass': 5.0, 'inertia': [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, 'symmetric'),
                       ({'mass': 5.0}, 'inertia: required'),
                       ({'mass': 5.0, 'inertia': [1, 1, 1], 'mount': {'xyz': [1, 2]}}, 'xyz'),
                       ({'mass': 5.0, 'inertia': [1, 1, 1], 'spin': 1}, 'unknown key')):
        with pytest.raises(SimError, match=match):
            parse_base(bad, 'robot.base')


def test_the_base_uncertainty_makes_the_plant_differ_from_the_model_there() -> None:
    scenario = load_scenario(ROBOTS / 'arm6.yaml')
    from fftsm_tools.headless.loop import build_cores

    controller, sim = build_cores(scenario)
    plant_base = sim.plant.model.inertias[1].mass
    model_base = controller.nominal.model.inertias[1].mass
    assert plant_base == pytest.approx(1.05 * model_base, rel=1e-14)
    assert model_base == pytest.approx(502.0, rel=1e-14)  # spacecraft + flange


def test_a_continuous_joint_is_an_unbounded_revolute_one() -> None:
    doc = scenario_doc('arm6')
    text = (ROBOTS / 'arm6.urdf').read_text()
    continuous = text.replace('name="arm6_joint_1" type="revolute"',
                              'name="arm6_joint_1" type="continuous"', 1)
    assert continuous != text
    results = []
    for urdf_text in (text, continuous):
        urdf, joints = compose(urdf_text, {}, parse_base(doc['robot']['base'], 'b'), None, 'x')
        results.append((urdf, joints))
    model = free_flyer(results[1][0])
    assert model.joints[model.getJointId('arm6_joint_1')].nq == 1  # revolute, not RUBX
    assert results[0][1] == results[1][1]
    a, b = free_flyer(results[0][0]), free_flyer(results[1][0])
    x = pin.randomConfiguration(a, -np.ones(a.nq), np.ones(a.nq))
    x[3:7] /= np.linalg.norm(x[3:7])
    np.testing.assert_array_equal(pin.crba(a, a.createData(), x), pin.crba(b, b.createData(), x))


def test_prismatic_joints_can_be_controlled_too() -> None:
    robot = parse_robot({'urdf': 'arm7_gripper.urdf', 'base': {'mass': 500, 'inertia': [80] * 3}},
                        ROBOTS)
    assert robot.n == 9 and robot.joints[-2:] == ('finger_left_joint', 'finger_right_joint')
    from fftsm_controller.nominal import NominalModel

    H0, _ = NominalModel.from_urdf_string(robot.urdf, robot.joints).terms(
        np.full(9, 0.01), np.zeros(9))
    assert np.linalg.eigvalsh(H0).min() > 0.0


def _arm6(**change: str) -> str:
    text = (ROBOTS / 'arm6.urdf').read_text()
    for old, new in change.items():
        assert old in text
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize(('text', 'locked', 'joints', 'match'), [
    (_arm6(**{'type="revolute"': 'type="floating"'}), {}, None,
     r"joint 'arm6_joint_1' is 'floating'"),
    (_arm6(**{'type="revolute"': 'type="planar"'}), {}, None, r"joint 'arm6_joint_1' is 'planar'"),
    (_arm6(**{'<axis xyz="0 0 1"/>': '<axis xyz="0 0 1"/><mimic joint="arm6_joint_2"/>'}), {},
     None, r"joint 'arm6_joint_1' mimics 'arm6_joint_2' and neither is locked; .* lock "
           r"'arm6_joint_1' or its leader 'arm6_joint_2'"),
    (_arm6(**{'<axis xyz="0 0 1"/>': '<axis xyz="0 0 1"/><mimic joint="arm6_joint_9"/>'}),
     {'arm6_joint_1': 0.1}, None,
     r"joint 'arm6_joint_1' mimics 'arm6_joint_9', which is not another movable joint"),
    (_arm6(**{'<axis xyz="0 0 1"/>': '<axis xyz="0 0 1"/>'
                                     '<mimic joint="arm6_joint_2" multiplier="two"/>'}),
     {'arm6_joint_2': 0.1}, None, r"<mimic> multiplier and offset must be finite numbers, got "
                                  r"'two' and '0'"),
    (_arm6(**{'<mass value="4.0"/>': ''}), {}, None,
     r"link 'shoulder', moved by joint 'arm6_joint_1', has no <inertial>"),
    (_arm6(**{'<mass value="2.0"/>': '<mass value="0"/>'}), {}, None,
     r"the root link 'flange' has no <inertial> with a mass > 0"),
    (_arm6(), {'arm6_joint_9': 0.1}, None,
     r"locked joint 'arm6_joint_9' is not a movable joint of the URDF \(those are \['arm6_"),
    (_arm6(), {}, ('arm6_joint_1', 'arm6_joint_2'),
     r'joints must name each movable joint once, got .* for the 6 movable'),
    (_arm6(**{'<robot name="test_arm6">': '<robot name="x"><link name="stray"/>'}), {}, None,
     r"expected one root link .*\['stray', 'flange'\]"),
    ('<robot><link name="a"', {}, None, 'the URDF is not XML'),
])
def test_what_the_plant_cannot_hold_is_refused_by_name(text: str, locked: dict, joints: tuple,
                                                        match: str) -> None:
    with pytest.raises(SimError, match=match):
        compose(text, locked, None, joints, 'arm6.urdf')


def test_a_missing_urdf_and_an_unknown_key_are_refused_with_the_key() -> None:
    with pytest.raises(SimError, match=r'robot.urdf: no URDF file at .*nowhere.urdf'):
        parse_robot({'urdf': 'nowhere.urdf'}, ROBOTS)
    with pytest.raises(SimError, match=r"robot.arms: unknown key 'arms'; expected one of \["):
        parse_robot({'urdf': 'arm6.urdf', 'arms': 2}, ROBOTS)
    with pytest.raises(SimError, match='robot.urdf: required key missing'):
        parse_robot({}, ROBOTS)
    shipped = parse_robot({'urdf': 'package://fftsm_sim/description/fftsm_arm.urdf'}, None)
    assert shipped.n == 7


# --- through the nodes ------------------------------------------------------------------------

@pytest.mark.ros  # (it was not: the ROS loops never ran it)
@pytest.mark.parametrize('name', [*ARMS, 'arm7_mimic_gripper'])
def test_a_lockstep_run_of_each_arm_equals_its_headless_run(name: str, tmp_path: Path) -> None:
    from bag_helpers import joint_states_of, once_per_stamp, read_rosbags

    duration = 1.0
    out = tmp_path / 'run'
    proc = subprocess.run(
        fftsm_argv('run', '--quiet', '--out', str(out), '--scenario', str(ROBOTS / f'{name}.yaml'),
                   '--duration', str(duration)),
        env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        timeout=180)
    assert proc.returncode == 0, proc.stdout.decode(errors='replace')
    states = [m for topic, _, _, m in read_rosbags(out / 'bag') if topic == '/joint_states']
    headless = run_headless(load_scenario(ROBOTS / f'{name}.yaml', duration))
    assert list(states[0]['name']) == list(headless.scenario.robot.joints)
    stamps, q, _ = once_per_stamp(joint_states_of(out / 'bag'))
    # One state a step, none lost (a lockstep re-send counted once); a loss is told with the
    # steps missing and what the nodes warned of (the recorder gate's news among them).
    want = np.round(headless.series['t'] * 1e9).astype(np.int64)
    missing = np.setdiff1d(want, stamps) // 1_000_000
    warned = [line for name in ('sim', 'controller', 'recorder')
              for line in (out / 'logs' / f'{name}.log').read_text(errors='replace').splitlines()
              if 'WARN' in line or 'ERROR' in line]
    assert missing.size == 0 and stamps.size == want.size, \
        (f'{missing.size} steps missing (ms): {missing.tolist()[:40]}', warned[:20])
    np.testing.assert_array_equal(stamps, want)
    assert q.shape == headless.series['q'].shape
    report = json.loads((out / 'report' / 'metrics.json').read_text())
    # (a step the simulator gave up on, its answer later than lockstep_retries re-sends, is a
    # missed step: said with the difference, so a failure tells the load from the law)
    assert np.abs(q - headless.series['q']).max() <= 1e-9, \
        f"missed steps: {report.get('missed_steps')}"
    assert report['settling_time_s'] == headless.metrics['settling_time_s']


def test_a_study_of_another_arm_varies_each_of_its_joints(tmp_path: Path) -> None:
    from fftsm_tools.studies.sweep import parse_study

    spec = {'study': 'arm6_joints', 'base': str(ROBOTS / 'arm6.yaml'), 'duration': 0.01,
            'vary': {'initial_error': {'magnitude': [0.05], 'direction': 'each_joint'}}}
    study = parse_study(spec, tmp_path / 'study.yaml')
    assert len(study.runs) == 6  # one run a joint of the 6-DOF arm
    q0 = np.array(scenario_doc('arm6')['plant']['initial_state']['q'])
    first = np.array(study.runs[0].document['plant']['initial_state']['q'])
    np.testing.assert_allclose(first - q0, [0.05, 0, 0, 0, 0, 0], atol=1e-15)


def test_a_state_of_other_joints_is_refused_with_the_names() -> None:
    """The controller's reader is built for the robot's joints: the shipped arm's state names
    the joints it does not know and those it expected."""
    from fftsm_msgs_py.cdr import JointStateReader, JointStateWriter
    from fftsm_msgs_py.contract import JOINT_NAMES
    from fftsm_msgs_py.errors import InterfaceError

    robot = load_scenario(ROBOTS / 'arm6.yaml').robot
    state = JointStateWriter(JOINT_NAMES).encode(0, np.zeros(7), np.zeros(7), np.zeros(7))
    with pytest.raises(InterfaceError, match=r"unknown joints \['joint_1', .*expected "
                                             r"\('arm6_joint_1', "):
        JointStateReader(robot.joints).decode(state)
