"""The true plant (fftsm_sim): description, free-floating dynamics, uncertainty, disturbance."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from numpy.typing import NDArray

from fftsm_msgs_py.contract import JOINT_NAMES
from fftsm_sim.description import URDF_PATH, load_urdf, urdf_path
from fftsm_sim.disturbance import (
    BandLimitedNoise,
    Constant,
    Sinusoid,
    Sum,
    Zero,
    parse_disturbance,
)
from fftsm_sim.errors import SimError
from fftsm_sim.integrators import DEFAULT_INTEGRATOR, INTEGRATORS
from fftsm_sim.plant import FreeFloatingPlant
from fftsm_sim.plant_model import build_free_floating_model
from fftsm_sim.uncertainty import Payload, Uncertainty, parse_uncertainty

DT = 1e-3  # s
# The paper's case 3 initial state (rad, rad/s).
Q0 = np.array([0.0, np.pi / 3, 0.0, np.pi / 4, np.pi / 4, 0.0, np.pi / 6])
QDOT0 = np.array([0.1, 0.2, -0.1, 0.05, 0.0, 0.05, -0.1])

# docs/design.md "The reference robot": mass kg, (Ixx, Iyy, Izz) kg*m^2 about the CoM, a_i
# (joint -> CoM) m, b_i (CoM -> next joint) m, Pinocchio joint type of the axis.
TABLE = {
    'root_joint': (1000.0, (72.0, 72.0, 72.0), (0.0, 0.0, 0.0), (0.6, 0.0, 0.0), None),
    'joint_1': (4.25, (0.05, 1.28, 1.28), (0.6, 0.0, 0.0), (0.6, 0.0, 0.0), 'JointModelRZ'),
    'joint_2': (7.0, (0.09, 1.46, 1.46), (1.5, 0.0, 0.6), (1.5, 0.0, 0.6), 'JointModelRY'),
    'joint_3': (7.0, (0.09, 1.46, 1.46), (1.5, 0.0, 0.6), (1.5, 0.0, 0.6), 'JointModelRY'),
    'joint_4': (4.25, (0.05, 0.89, 0.89), (0.0, -0.5, 0.0), (0.0, -0.5, 0.0), 'JointModelRX'),
    'joint_5': (4.25, (0.05, 0.89, 0.89), (0.0, 0.0, 0.5), (0.0, 0.0, 0.5), 'JointModelRY'),
    'joint_6': (4.25, (0.05, 0.89, 0.89), (0.0, 0.0, 0.5), (0.0, 0.0, 0.5), 'JointModelRX'),
    'joint_7': (4.25, (0.021, 0.53, 0.53), (0.3, 0.0, 0.0), (0.3, 0.0, 0.0), 'JointModelRZ'),
}


@pytest.fixture(scope='module')
def urdf() -> str:
    return load_urdf()


@pytest.fixture(scope='module')
def nominal_model(urdf: str) -> pin.Model:
    return build_free_floating_model(urdf)


def random_configuration(rng: np.random.Generator, model: pin.Model) -> NDArray[np.float64]:
    """A base pose anywhere (unit quaternion) and joint angles in [-pi, pi]."""
    x = np.empty(model.nq)
    x[:3] = rng.uniform(-2.0, 2.0, 3)
    quat = rng.normal(size=4)
    x[3:7] = quat / np.linalg.norm(quat)
    x[7:] = rng.uniform(-np.pi, np.pi, model.nq - 7)
    return x


def reduced_inertia_ratio_bounds(H: NDArray[np.float64], H0: NDArray[np.float64]
                                 ) -> tuple[float, float]:
    """Smallest and largest eigenvalue of H0^-1/2 H H0^-1/2 (H0 <= H <= s H0 iff in [1, s])."""
    L = np.linalg.cholesky(H0)
    Linv = np.linalg.inv(L)
    eig = np.linalg.eigvalsh(Linv @ H @ Linv.T)
    return float(eig[0]), float(eig[-1])


# -- the robot description -------------------------------------------------------------------

def test_the_urdf_ships_with_the_package_and_loads_as_text() -> None:
    assert urdf_path() == URDF_PATH
    assert URDF_PATH.is_file()
    assert load_urdf() == URDF_PATH.read_text(encoding='utf-8')


def test_the_urdf_masses_inertias_offsets_and_axes_match_the_design_table(
        nominal_model: pin.Model) -> None:
    model = nominal_model
    assert list(model.names)[2:] == list(JOINT_NAMES)
    assert pin.computeTotalMass(model) == pytest.approx(1035.25, rel=0, abs=1e-12)
    previous_b = None
    for name, (mass, moments, a, b, axis) in TABLE.items():
        joint_id = model.getJointId(name)
        inertia = model.inertias[joint_id]
        assert inertia.mass == pytest.approx(mass, rel=0, abs=1e-12), name
        np.testing.assert_allclose(inertia.lever, a, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(inertia.inertia, np.diag(moments), rtol=0, atol=1e-12,
                                   err_msg=name)
        placement = model.jointPlacements[joint_id]
        # Every frame is parallel to the base frame at q = 0.
        np.testing.assert_allclose(placement.rotation, np.eye(3), rtol=0, atol=1e-12)
        if axis is not None:
            assert model.joints[joint_id].shortname() == axis, name
            # Joint i sits at the parent's a_(i-1) + b_(i-1) (the base CoM is its origin).
            np.testing.assert_allclose(placement.translation, previous_b, rtol=0, atol=1e-12,
                                       err_msg=name)
        previous_a = np.zeros(3) if axis is None else np.asarray(a)
        previous_b = previous_a + np.asarray(b)
    tool = model.frames[model.getFrameId('tool_link')]
    np.testing.assert_allclose(tool.placement.translation, previous_b, rtol=0, atol=1e-12)


def test_the_urdf_limits_do_not_bind_in_the_paper_scenario(nominal_model: pin.Model) -> None:
    arm = slice(6, 13)
    assert np.all(nominal_model.effortLimit[arm] >= 1e4)  # N*m; peaks are 2.5-3.4 kN*m
    assert np.all(nominal_model.upperPositionLimit[7:] >= 2 * np.pi - 1e-12)
    assert np.all(nominal_model.lowerPositionLimit[7:] <= -2 * np.pi + 1e-12)


def test_the_plant_model_has_a_free_flyer_root_and_no_gravity(urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)
    assert plant.model.joints[1].shortname() == 'JointModelFreeFlyer'
    np.testing.assert_array_equal(plant.model.gravity.vector, np.zeros(6))
    assert plant.joint_names == JOINT_NAMES


def test_mass_matrix_times_acceleration_plus_bias_equals_rnea_with_fresh_data(
        nominal_model: pin.Model) -> None:
    rng = np.random.default_rng(0)
    model = nominal_model
    for _ in range(20):
        x = random_configuration(rng, model)
        v = rng.uniform(-1.0, 1.0, model.nv)
        a = rng.uniform(-1.0, 1.0, model.nv)
        M = pin.crba(model, model.createData(), x)
        M = np.triu(M) + np.triu(M, 1).T  # CRBA's contract is the upper triangle
        b = pin.nonLinearEffects(model, model.createData(), x, v)
        tau = pin.rnea(model, model.createData(), x, v, a)
        np.testing.assert_allclose(M @ a + b, tau, rtol=1e-10, atol=1e-9)


# -- the plant's state and dynamics ----------------------------------------------------------

def test_reset_puts_the_base_at_identity_with_zero_total_momentum(urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)
    plant.reset(Q0, QDOT0)
    assert plant.time == 0.0
    np.testing.assert_array_equal(plant.q, Q0)
    np.testing.assert_array_equal(plant.qdot, QDOT0)
    np.testing.assert_array_equal(plant.configuration[:7], [0, 0, 0, 0, 0, 0, 1])
    assert plant.base_pose.isIdentity()
    assert np.linalg.norm(plant.base_twist) > 1e-4  # the base moves to cancel the arm's momentum
    np.testing.assert_allclose(plant.momentum(), np.zeros(6), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(plant.velocity[6:], QDOT0)


def test_reset_with_a_base_twist_uses_it(urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)
    twist = np.array([0.1, -0.2, 0.3, 0.01, 0.02, -0.03])
    plant.reset(Q0, np.zeros(7), base_twist=twist)
    np.testing.assert_array_equal(plant.base_twist, twist)
    # At the base origin, the base's own momentum is its spatial inertia times its twist.
    assert np.linalg.norm(plant.momentum()[:3]) > 1.0


def test_state_properties_are_copies(urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)
    plant.reset(Q0, QDOT0)
    for value in (plant.q, plant.qdot, plant.base_twist, plant.configuration, plant.velocity):
        value[:] = 123.0
    np.testing.assert_array_equal(plant.q, Q0)
    np.testing.assert_array_equal(plant.qdot, QDOT0)


@pytest.fixture(scope='module')
def ten_second_run(urdf: str) -> dict[str, NDArray[np.float64]]:
    """10 s at 1 ms (rk4) of smooth seeded random torques from a random zero-momentum state."""
    plant = FreeFloatingPlant(urdf, integrator='rk4')
    rng = np.random.default_rng(0)
    plant.reset(rng.uniform(-np.pi, np.pi, 7), rng.uniform(-0.5, 0.5, 7))
    torque = BandLimitedNoise(std=2.0, cutoff_hz=0.5, seed=1)  # N*m; the distal joints spin
    d = Sinusoid(amplitude=0.5)
    tau = np.zeros(7)
    d_t = np.zeros(7)
    momentum = [plant.momentum()]
    energy0 = plant.kinetic_energy()
    work = 0.0
    q = plant.q
    quat_norm_error = 0.0
    for k in range(10_000):
        t = k * DT
        torque(t, tau)
        d(t, d_t)
        plant.step(tau, d_t, DT)
        q_next = plant.q
        # tau + d is held over the step, so its work is exactly (tau + d) . (q_next - q).
        work += (tau + d_t) @ (q_next - q)
        q = q_next
        if k % 100 == 99:
            momentum.append(plant.momentum())
            quat_norm_error = max(quat_norm_error,
                                  abs(np.linalg.norm(plant.configuration[3:7]) - 1.0))
    return {
        'momentum': np.array(momentum),
        'energy_change': np.array(plant.kinetic_energy() - energy0),
        'work': np.array(work),
        'quat_norm_error': np.array(quat_norm_error),
        'time': np.array(plant.time),
    }


def test_linear_and_angular_momentum_stay_at_their_initial_value_over_10_s(
        ten_second_run: dict[str, NDArray[np.float64]]) -> None:
    h = ten_second_run['momentum']
    assert ten_second_run['time'] == pytest.approx(10.0, rel=0, abs=1e-9)
    # Zero initially (reset). rk4's O(dt^4) error at 1 ms gives |p| 1e-8 and |L| 6e-8 over this
    # run (docs/plant.md; 16x less at half the step), so 1e-6 is a margin of about 20.
    np.testing.assert_allclose(h[0], np.zeros(6), rtol=0, atol=1e-12)
    np.testing.assert_allclose(h[:, :3], 0.0, rtol=0, atol=1e-6)  # kg*m/s
    np.testing.assert_allclose(h[:, 3:], 0.0, rtol=0, atol=1e-6)  # kg*m^2/s


def test_kinetic_energy_changes_by_the_work_of_the_joint_torques(
        ten_second_run: dict[str, NDArray[np.float64]]) -> None:
    change = float(ten_second_run['energy_change'])
    work = float(ten_second_run['work'])
    assert abs(work) > 1.0  # J: the torques do real work
    # The work sum is exact for held torques, so the residual is rk4's error alone: O(dt^4)
    # globally, measured 1e-8 J of 88 J at 1 ms (16x less at half the step); 1e-6 J is 100x that.
    assert change == pytest.approx(work, rel=0, abs=1e-6)


def test_integration_keeps_the_base_quaternion_unit(
        ten_second_run: dict[str, NDArray[np.float64]]) -> None:
    assert float(ten_second_run['quat_norm_error']) < 1e-12


def test_moving_the_arm_rotates_the_base(urdf: str) -> None:
    plant = FreeFloatingPlant(urdf)
    plant.reset(Q0, np.zeros(7))
    data = plant.model.createData()
    com0 = pin.centerOfMass(plant.model, data, plant.configuration).copy()
    tau = np.array([50.0, 0, 0, 0, 0, 0, 0])  # N*m on joint 1 (z axis)
    for _ in range(500):
        plant.step(tau, np.zeros(7), DT)
    assert plant.qdot[0] > 0.1  # rad/s: joint 1 spins up
    assert plant.base_twist[5] < -1e-4  # rad/s: the base counter-rotates about z
    angle = pin.log3(plant.base_pose.rotation)
    assert angle[2] < -1e-5  # rad
    assert np.linalg.norm(plant.base_pose.translation) > 1e-6  # m: the base translates too
    # ... while the system's centre of mass stays where it was and the momentum stays zero.
    com = pin.centerOfMass(plant.model, data, plant.configuration)
    np.testing.assert_allclose(com, com0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(plant.momentum(), np.zeros(6), rtol=0, atol=1e-8)


def test_joint_acceleration_matches_the_acceleration_of_one_tiny_step(urdf: str) -> None:
    plant = FreeFloatingPlant(urdf, integrator='semi_implicit_euler')
    plant.reset(Q0, QDOT0)
    tau = np.linspace(-30.0, 30.0, 7)
    d = Sinusoid()(0.0)
    qddot = plant.joint_acceleration(tau, d)
    h = 1e-9  # s: semi-implicit Euler's velocity update is exactly h * ABA
    plant.step(tau, d, h)
    np.testing.assert_allclose((plant.qdot - QDOT0) / h, qddot, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize(('integrator', 'order'), [('semi_implicit_euler', 1), ('rk4', 4)])
def test_each_integrator_converges_at_its_order(urdf: str, integrator: str, order: int) -> None:
    def final_state(substeps: int) -> NDArray[np.float64]:
        plant = FreeFloatingPlant(urdf, Uncertainty.paper(), integrator=integrator,
                                  substeps=substeps)
        plant.reset(Q0, 5.0 * QDOT0)
        tau = np.array([40.0, -30.0, 20.0, 10.0, -5.0, 3.0, 1.0])
        for _ in range(100):
            plant.step(tau, np.zeros(7), 5 * DT)
        pose = plant.base_pose
        return np.concatenate([plant.q, plant.qdot, pose.translation, pin.log3(pose.rotation)])

    reference = final_state(64)
    coarse = np.abs(final_state(1) - reference).max()
    fine = np.abs(final_state(2) - reference).max()
    # Halving the step divides the error by about 2^order (base pose included).
    assert coarse / fine == pytest.approx(2.0**order, rel=0.25)


# -- uncertainty -------------------------------------------------------------------------------

def test_uniform_scaling_of_every_body_scales_the_reduced_inertia_exactly(urdf: str) -> None:
    everything = Uncertainty(mass_scale=1.1, inertia_scale=1.1, base_mass_scale=1.1,
                             base_inertia_scale=1.1)
    nominal = FreeFloatingPlant(urdf)
    heavier = FreeFloatingPlant(urdf, everything)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 7)
        nominal.reset(q, np.zeros(7))
        heavier.reset(q, np.zeros(7))
        np.testing.assert_allclose(heavier.reduced_inertia(), 1.1 * nominal.reduced_inertia(),
                                   rtol=1e-12, atol=1e-12)


def test_heavier_links_give_a_reduced_inertia_between_nominal_and_scaled(urdf: str) -> None:
    # M' = M + 0.1 * (the links' share of M) >= M, and M' <= 1.1 M; the Schur complement is
    # monotone, so H0 <= H' <= 1.1 H0 (Loewner order), strictly inside for a finite base.
    nominal = FreeFloatingPlant(urdf)
    heavier = FreeFloatingPlant(urdf, Uncertainty.paper())
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 7)
        nominal.reset(q, np.zeros(7))
        heavier.reset(q, np.zeros(7))
        low, high = reduced_inertia_ratio_bounds(heavier.reduced_inertia(),
                                                 nominal.reduced_inertia())
        assert 1.0 < low <= high < 1.1 + 1e-12


def test_the_paper_uncertainty_makes_every_link_ten_percent_heavier_and_keeps_the_base(
        nominal_model: pin.Model) -> None:
    heavier = Uncertainty.paper().apply(nominal_model)
    for name in JOINT_NAMES:
        joint_id = nominal_model.getJointId(name)
        np.testing.assert_allclose(heavier.inertias[joint_id].matrix(),
                                   1.1 * nominal_model.inertias[joint_id].matrix(),
                                   rtol=1e-14, atol=1e-14)
    np.testing.assert_array_equal(heavier.inertias[1].matrix(),
                                  nominal_model.inertias[1].matrix())
    assert pin.computeTotalMass(heavier) == pytest.approx(1000.0 + 1.1 * 35.25, rel=1e-14)
    # The input model is left untouched.
    assert pin.computeTotalMass(nominal_model) == pytest.approx(1035.25, rel=1e-14)


def test_per_link_scales_apply_to_their_own_link(nominal_model: pin.Model) -> None:
    scales = (1.0, 2.0, 1.0, 1.0, 1.0, 1.0, 3.0)
    model = Uncertainty(mass_scale=scales).apply(nominal_model)
    for name, scale in zip(JOINT_NAMES, scales, strict=True):
        joint_id = nominal_model.getJointId(name)
        original = nominal_model.inertias[joint_id]
        assert model.inertias[joint_id].mass == pytest.approx(scale * original.mass, rel=1e-14)
        np.testing.assert_array_equal(model.inertias[joint_id].lever, original.lever)
        np.testing.assert_array_equal(model.inertias[joint_id].inertia, original.inertia)


def test_a_payload_adds_its_spatial_inertia_to_the_last_link(nominal_model: pin.Model) -> None:
    payload = Payload(mass=5.0, inertia=(0.1, 0.2, 0.25), offset=(0.6, 0.0, 0.1))
    model = Uncertainty(payload=payload).apply(nominal_model)
    joint_id = nominal_model.getJointId('joint_7')
    expected = nominal_model.inertias[joint_id].matrix() + pin.Inertia(
        5.0, np.array([0.6, 0.0, 0.1]), np.diag([0.1, 0.2, 0.25])).matrix()
    np.testing.assert_allclose(model.inertias[joint_id].matrix(), expected, rtol=1e-14,
                               atol=1e-13)
    assert pin.computeTotalMass(model) == pytest.approx(1040.25, rel=1e-14)


def test_parse_uncertainty_reads_a_mapping_and_none_means_nominal() -> None:
    assert parse_uncertainty(None, 'plant.uncertainty') == Uncertainty()
    assert parse_uncertainty({}, 'plant.uncertainty') == Uncertainty()
    parsed = parse_uncertainty({
        'mass_scale': 1.1,
        'inertia_scale': [1.1, 1.1, 1.1, 1.1, 1.1, 1.1, 1.2],
        'base_mass_scale': 1.0,
        'payload': {'mass': 2, 'inertia': [0.1, 0.1, 0.1], 'offset': [0.6, 0, 0]},
    }, 'plant.uncertainty')
    assert parsed == Uncertainty(
        mass_scale=1.1, inertia_scale=(1.1, 1.1, 1.1, 1.1, 1.1, 1.1, 1.2),
        payload=Payload(mass=2.0, inertia=(0.1, 0.1, 0.1), offset=(0.6, 0.0, 0.0)),
    )
    assert parse_uncertainty({'mass_scale': 1.1, 'inertia_scale': 1.1}) == Uncertainty.paper()


@pytest.mark.parametrize(('mapping', 'message'), [
    ({'mass_scal': 1.1}, "plant.uncertainty.mass_scal: unknown key 'mass_scal'"),
    ({'mass_scale': -1.0}, 'plant.uncertainty.mass_scale: expected a number > 0, got -1.0'),
    ({'mass_scale': 0}, 'plant.uncertainty.mass_scale: expected a number > 0, got 0'),
    ({'mass_scale': 'big'}, "plant.uncertainty.mass_scale: expected a scale factor > 0 or a "
                            "list of 7 of them, got 'big'"),
    ({'mass_scale': True}, 'plant.uncertainty.mass_scale: expected a scale factor > 0'),
    ({'inertia_scale': [1.1, 1.1]}, 'plant.uncertainty.inertia_scale: expected a list of 7 '
                                    'finite numbers, got 2'),
    ({'inertia_scale': [1.0] * 6 + [0.0]}, r'plant.uncertainty.inertia_scale\[6\]: expected '
                                           'a scale factor > 0, got 0.0'),
    ({'inertia_scale': [1.0] * 6 + [float('nan')]}, r'plant.uncertainty.inertia_scale\[6\]: '
                                                    'expected a finite number, got nan'),
    ({'base_mass_scale': float('inf')}, 'plant.uncertainty.base_mass_scale: expected a finite'),
    ({'payload': 3.0}, 'plant.uncertainty.payload: expected a mapping, got 3.0'),
    ({'payload': {'inertia': [0, 0, 0]}}, 'plant.uncertainty.payload.mass: required key missing'),
    ({'payload': {'mass': 1, 'colour': 'red'}}, 'plant.uncertainty.payload.colour: unknown key'),
    ({'payload': {'mass': -1}}, r'plant.uncertainty.payload.mass: expected a number >= 0.0, '
                                r'got -1'),
    ({'payload': {'mass': 1, 'offset': [0, 0]}}, 'plant.uncertainty.payload.offset: expected a '
                                                 'list of 3'),
    ({'payload': {'mass': 1, 'inertia': [1, 0.1, 0.1]}},
     r'plant.uncertainty.payload.inertia: principal moments must satisfy the triangle '
     r'inequality, got \[1, 0.1, 0.1\]'),
])
def test_parse_uncertainty_rejects_bad_configuration_with_its_key_path(
        mapping: dict[str, object], message: str) -> None:
    with pytest.raises(SimError, match=message):
        parse_uncertainty(mapping, 'plant.uncertainty')


def test_parse_uncertainty_rejects_a_non_mapping() -> None:
    with pytest.raises(SimError, match=r'plant.uncertainty: expected a mapping, got \[1.1\]'):
        parse_uncertainty([1.1], 'plant.uncertainty')  # type: ignore[arg-type]


def test_uncertainty_rejects_bad_values_at_construction(nominal_model: pin.Model) -> None:
    with pytest.raises(SimError, match='Uncertainty.base_inertia_scale: expected a number > 0'):
        Uncertainty(base_inertia_scale=0.0)
    with pytest.raises(SimError, match=r"Uncertainty.payload: expected a Payload or None, "
                                       r"got \{'mass': 1\}"):
        Uncertainty(payload={'mass': 1})  # type: ignore[arg-type]
    with pytest.raises(SimError, match='Payload.inertia: expected a list of 3'):
        Payload(mass=1.0, inertia=(1.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(SimError, match=r"Uncertainty.apply: joints \['joint_8'\] are not in"):
        Uncertainty().apply(nominal_model, [*JOINT_NAMES[:6], 'joint_8'])
    with pytest.raises(SimError, match='Uncertainty.mass_scale: 7 scales for the 6 joints'):
        Uncertainty(mass_scale=(1.1,) * 7).apply(nominal_model, JOINT_NAMES[:6])


# -- disturbance -------------------------------------------------------------------------------

def test_the_default_sinusoid_is_the_paper_disturbance() -> None:
    disturbance = Sinusoid()
    for t in (0.0, 0.3, 1.0, 7.25):
        expected = 0.5 * np.sin(t + np.arange(7))
        np.testing.assert_allclose(disturbance(t), expected, rtol=0, atol=1e-15)


def test_a_disturbance_writes_into_a_given_buffer() -> None:
    out = np.full(7, np.nan)
    result = Sinusoid(amplitude=2.0, omega=3.0, phase_step=0.5)(0.2, out)
    assert result is out
    np.testing.assert_allclose(out, 2.0 * np.sin(0.6 + 0.5 * np.arange(7)), rtol=0, atol=1e-15)


def test_constant_zero_and_sum_disturbances_add_up() -> None:
    values = (1.0, -2.0, 3.0, 0.0, 0.5, 0.25, -1.0)
    np.testing.assert_array_equal(Constant(values)(5.0), values)
    np.testing.assert_array_equal(Zero()(5.0), np.zeros(7))
    total = Sum((Constant(values), Sinusoid(), Zero()))
    np.testing.assert_allclose(total(2.0), np.asarray(values) + Sinusoid()(2.0), rtol=0,
                               atol=1e-15)


def test_band_limited_noise_is_a_seeded_deterministic_function_of_time() -> None:
    noise = BandLimitedNoise(std=0.5, cutoff_hz=2.0, seed=3)
    again = BandLimitedNoise(std=0.5, cutoff_hz=2.0, seed=3)
    other = BandLimitedNoise(std=0.5, cutoff_hz=2.0, seed=4)
    for t in (0.0, 1.5, 100.0):
        np.testing.assert_array_equal(noise(t), again(t))
        np.testing.assert_array_equal(noise(t), noise(t))
        assert np.abs(noise(t) - other(t)).max() > 1e-6


def test_band_limited_noise_has_its_rms_and_no_power_above_the_cutoff() -> None:
    noise = BandLimitedNoise(std=2.0, cutoff_hz=1.0, seed=0)
    dt = 0.05  # s
    samples = np.array([noise(k * dt) for k in range(8000)])  # 400 s
    np.testing.assert_allclose(np.sqrt(np.mean(samples**2, axis=0)), 2.0, rtol=0.15)
    window = np.hanning(len(samples))[:, None]
    power = np.abs(np.fft.rfft(samples * window, axis=0)) ** 2
    freqs = np.fft.rfftfreq(len(samples), dt)
    above = power[freqs > 1.1].sum() / power.sum()
    assert above < 1e-4


def test_parse_disturbance_builds_each_form() -> None:
    assert parse_disturbance(None, 'sim.disturbance') == Zero()
    assert parse_disturbance({'type': 'none'}, 'sim.disturbance') == Zero()
    assert parse_disturbance({'type': 'sinusoid'}, 'sim.disturbance') == Sinusoid()
    assert parse_disturbance(
        {'type': 'sinusoid', 'amplitude': 1, 'omega': 2.0, 'phase_step': 0.0}, 'sim.disturbance'
    ) == Sinusoid(amplitude=1.0, omega=2.0, phase_step=0.0)
    assert parse_disturbance({'type': 'constant', 'values': [1, 2, 3, 4, 5, 6, 7]}, 'd') == (
        Constant((1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)))
    assert parse_disturbance({'type': 'noise', 'std': 0.5, 'cutoff_hz': 3.0, 'seed': 2}, 'd') == (
        BandLimitedNoise(std=0.5, cutoff_hz=3.0, seed=2))
    summed = parse_disturbance(
        {'type': 'sum', 'terms': [{'type': 'sinusoid'}, {'type': 'constant', 'values': [1] * 7}]},
        'd')
    np.testing.assert_allclose(summed(1.0), Sinusoid()(1.0) + 1.0, rtol=0, atol=1e-15)


@pytest.mark.parametrize(('mapping', 'message'), [
    ({}, r"sim.disturbance.type: expected one of \['constant', 'noise', 'none', 'sinusoid', "
         r"'sum'\], got None"),
    ({'type': 'gaussian'}, "sim.disturbance.type: expected one of .*, got 'gaussian'"),
    ({'type': 'sinusoid', 'amplitud': 1.0}, "sim.disturbance.amplitud: unknown key 'amplitud'"),
    ({'type': 'sinusoid', 'amplitude': -0.5}, 'sim.disturbance.amplitude: expected a number '
                                              '>= 0.0, got -0.5'),
    ({'type': 'sinusoid', 'omega': 'fast'}, "sim.disturbance.omega: expected a finite number, "
                                            "got 'fast'"),
    ({'type': 'constant'}, 'sim.disturbance.values: required key missing'),
    ({'type': 'constant', 'values': [1, 2]}, 'sim.disturbance.values: expected a list of 7 '
                                             'finite numbers, got 2'),
    ({'type': 'constant', 'values': [1, 2, 3, 4, 5, 6, 'x']},
     r"sim.disturbance.values\[6\]: expected a finite number, got 'x'"),
    ({'type': 'noise', 'cutoff_hz': 1.0}, 'sim.disturbance.std: required key missing'),
    ({'type': 'noise', 'std': 1.0, 'cutoff_hz': 0.0}, 'sim.disturbance.cutoff_hz: expected a '
                                                      'number > 0, got 0.0'),
    ({'type': 'noise', 'std': 1.0, 'cutoff_hz': 1.0, 'seed': 1.5},
     'sim.disturbance.seed: expected an integer, got 1.5'),
    ({'type': 'noise', 'std': 1.0, 'cutoff_hz': 1.0, 'seed': -1},
     'sim.disturbance.seed: expected an integer >= 0, got -1'),
    ({'type': 'sum', 'terms': 'sinusoid'}, "sim.disturbance.terms: expected a list of "
                                           "disturbance mappings, got 'sinusoid'"),
    ({'type': 'sum', 'terms': [{'type': 'none'}, {'type': 'sinusoid', 'omega': None}]},
     r'sim.disturbance.terms\[1\].omega: expected a finite number, got None'),
    ({'type': 'sum', 'terms': [3]}, r'sim.disturbance.terms\[0\]: expected a mapping, got 3'),
])
def test_parse_disturbance_rejects_bad_configuration_with_its_key_path(
        mapping: dict[str, object], message: str) -> None:
    with pytest.raises(SimError, match=message):
        parse_disturbance(mapping, 'sim.disturbance')


def test_a_disturbance_rejects_a_non_finite_time_and_a_wrong_buffer() -> None:
    with pytest.raises(SimError, match='disturbance time t must be finite, got nan'):
        Sinusoid()(float('nan'))
    with pytest.raises(SimError, match=r'disturbance out must be a float64 array of shape '
                                       r'\(7,\), got float64 \(6,\)'):
        Sinusoid()(0.0, np.zeros(6))
    with pytest.raises(SimError, match=r'Constant.values: expected a list of 7'):
        Constant((1.0, 2.0), n=7)
    assert Constant((1.0, 2.0)).n == 2  # its own length by default
    with pytest.raises(SimError, match=r'Sum.terms\[1\]: 6 joints, the sum has 7'):
        Sum((Sinusoid(), Sinusoid(n=6)))
    with pytest.raises(SimError, match=r'Sum.terms\[0\]: expected a Disturbance, got 1.0'):
        Sum((1.0,))  # type: ignore[arg-type]


# -- plant error paths -------------------------------------------------------------------------

@pytest.fixture
def plant(urdf: str) -> FreeFloatingPlant:
    plant = FreeFloatingPlant(urdf)
    plant.reset(Q0, QDOT0)
    return plant


@pytest.mark.parametrize(('tau', 'd', 'message'), [
    (np.zeros(6), np.zeros(7), r'tau must have shape \(7,\), got shape \(6,\)'),
    (np.zeros(7), np.zeros((7, 1)), r'd must have shape \(7,\), got shape \(7, 1\)'),
    (np.array([0, 0, np.nan, 0, 0, 0, 0]), np.zeros(7), r'tau must be finite, got array\('),
    (np.zeros(7), [0, 0, 0, 0, 0, 0, np.inf], r'd must be finite, got \[0, 0, 0, 0, 0, 0, inf\]'),
    (np.zeros(7), ['a'] * 7, r"d must be 7 finite numbers, got \['a'"),
])
def test_step_rejects_bad_torques(plant: FreeFloatingPlant, tau: object, d: object,
                                  message: str) -> None:
    with pytest.raises(SimError, match=message):
        plant.step(tau, d, DT)  # type: ignore[arg-type]
    np.testing.assert_array_equal(plant.q, Q0)  # nothing was applied


def test_a_step_takes_any_kind_of_vector_and_the_checked_fast_path_gives_the_same(
        urdf: str) -> None:
    """float64 vectors take one compiled call; lists, other dtypes and views take the
    conversions: the same state after either (float32 torques: those of their float64
    values)."""
    rng = np.random.default_rng(5)
    tau, d = rng.normal(size=7) * 20.0, rng.normal(size=7)
    tau32 = tau.astype(np.float32)

    def state_after(tau: object, d: object) -> tuple[NDArray[np.float64], ...]:
        plant = FreeFloatingPlant(urdf)
        plant.reset(Q0, QDOT0)
        for _ in range(3):
            plant.step(tau, d, DT)  # type: ignore[arg-type]
        return plant.configuration, plant.velocity

    for kind, same_as in (((tau.tolist(), d.tolist()), (tau, d)),
                          ((np.repeat(tau, 2)[::2], d), (tau, d)),  # a strided view
                          ((tau, tuple(d)), (tau, d)),
                          ((tau32, d), (tau32.astype(np.float64), d))):
        for got, want in zip(state_after(*kind), state_after(*same_as), strict=True):
            np.testing.assert_array_equal(got, want, err_msg=repr(kind))


@pytest.mark.parametrize('dt', [0.0, -1e-3, float('nan'), float('inf'), '1e-3', True])
def test_step_rejects_a_step_that_is_not_a_positive_finite_time(plant: FreeFloatingPlant,
                                                                dt: object) -> None:
    with pytest.raises(SimError, match=re.escape(f'dt must be a finite number of seconds > 0, '
                                                 f'got {dt!r}')):
        plant.step(np.zeros(7), np.zeros(7), dt)  # type: ignore[arg-type]
    assert plant.time == 0.0


def test_reset_and_joint_acceleration_reject_bad_vectors(plant: FreeFloatingPlant) -> None:
    with pytest.raises(SimError, match=r'q must have shape \(7,\), got shape \(8,\)'):
        plant.reset(np.zeros(8), np.zeros(7))
    with pytest.raises(SimError, match='qdot must be finite'):
        plant.reset(np.zeros(7), np.full(7, np.nan))
    with pytest.raises(SimError, match=r'base_twist must have shape \(6,\), got shape \(7,\)'):
        plant.reset(np.zeros(7), np.zeros(7), base_twist=np.zeros(7))
    with pytest.raises(SimError, match=r'tau must have shape \(7,\), got shape \(3,\)'):
        plant.joint_acceleration(np.zeros(3), np.zeros(7))


def test_the_plant_rejects_a_bad_integrator_substeps_or_uncertainty(urdf: str) -> None:
    with pytest.raises(SimError, match=r"integrator must be one of \('semi_implicit_euler', "
                                       r"'rk4'\), got 'euler'"):
        FreeFloatingPlant(urdf, integrator='euler')
    assert INTEGRATORS == ('semi_implicit_euler', 'rk4')
    assert DEFAULT_INTEGRATOR == 'rk4' == FreeFloatingPlant(urdf).integrator
    with pytest.raises(SimError, match='substeps must be an integer >= 1, got 0'):
        FreeFloatingPlant(urdf, substeps=0)
    with pytest.raises(SimError, match='substeps must be an integer >= 1, got 2.0'):
        FreeFloatingPlant(urdf, substeps=2.0)  # type: ignore[arg-type]
    with pytest.raises(SimError, match=r'uncertainty must be an Uncertainty or None, got \{'):
        FreeFloatingPlant(urdf, {'mass_scale': 1.1})  # type: ignore[arg-type]


def test_the_plant_rejects_a_urdf_that_does_not_parse_or_lacks_a_joint(urdf: str) -> None:
    with pytest.raises(SimError, match="cannot parse the URDF .*; it starts '<robot name"):
        FreeFloatingPlant('<robot name="broken"><link')
    with pytest.raises(SimError, match='urdf must be the XML text of a URDF, got bytes'):
        FreeFloatingPlant(urdf.encode())  # type: ignore[arg-type]
    renamed = urdf.replace('"joint_7"', '"wrist_roll"')
    with pytest.raises(SimError, match=r"missing \['joint_7'\], unexpected \['wrist_roll'\]"):
        FreeFloatingPlant(renamed)
