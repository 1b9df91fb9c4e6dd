"""The actuators, sensors, random model error and pushes of a scenario's plant section
(fftsm_sim.actuation), each checked against a computation made another way: the noise's
statistics, the delay's shift, the lag's closed-form step response, the saturation and
friction laws on the recorded series, Pinocchio's dynamics with the rotor inertia written in
by hand, and the momentum a push gives the whole free-floating system."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from fftsm_sim.actuation import NOISE_BLOCK, Actuator, ActuatorConfig, Sensor, SensorConfig
from fftsm_sim.errors import SimError
from fftsm_tools.headless.batch import run_batch
from fftsm_tools.headless.loop import run_headless
from fftsm_tools.scenario import Scenario, ScenarioError, load_scenario, parse_scenario

DT = 1e-3


@pytest.fixture(scope='module')
def base() -> Scenario:
    return load_scenario('paper_case1', duration=0.4)


def _with(base: Scenario, plant: dict[str, Any] | None = None,
          disturbance: dict[str, Any] | None = None) -> Scenario:
    doc = copy.deepcopy(dict(base.document))
    doc['plant'].update(plant or {})
    if disturbance:
        doc['plant']['disturbance'] = {**doc['plant']['disturbance'], **disturbance}
    return parse_scenario(doc, base.source)


def test_without_actuator_or_sensor_the_joints_get_the_command_and_the_law_sees_the_state(
        base: Scenario) -> None:
    s = run_headless(base).series
    np.testing.assert_array_equal(s['tau_applied'], s['tau'])
    np.testing.assert_array_equal(s['q_measured'], s['q'])
    np.testing.assert_array_equal(s['qdot_measured'], s['qdot'])
    assert base.plant.ideal_io


def test_sensor_noise_has_the_stated_deviation_and_the_true_state_still_integrates(
        base: Scenario) -> None:
    sigma_q, sigma_v = 2e-4, 3e-3
    noisy = run_headless(_with(base, {'sensor': {'position_noise': sigma_q,
                                                 'velocity_noise': sigma_v, 'seed': 4}}))
    s = noisy.series
    dq = s['q_measured'] - s['q']
    dv = s['qdot_measured'] - s['qdot']
    samples = dq.size  # 401 x 7: the standard deviation's estimate is within ~3.5 % (1 sigma)
    assert samples > 2000
    assert abs(dq.std() / sigma_q - 1.0) < 0.15
    assert abs(dv.std() / sigma_v - 1.0) < 0.15
    assert abs(dq.mean()) < 4 * sigma_q / math.sqrt(samples)
    # The errors the metrics read are the true ones, not the measured ones.
    ref = base.controller.trajectory(7)
    q_d = np.array([ref.sample(float(t)).q_d for t in s['t']])
    np.testing.assert_allclose(s['e1'], s['q'] - q_d, rtol=0, atol=1e-15)
    # The law saw the measurement: its torque differs from the noise-free run's.
    assert not np.array_equal(s['tau'][1:], run_headless(base).series['tau'][1:])


def test_sensor_noise_depends_on_the_seed_and_the_step_only() -> None:
    sensor = Sensor(SensorConfig(position_noise=1.0, velocity_noise=1.0, seed=7), 3)
    late = sensor.noise(NOISE_BLOCK + 5).copy()  # (a later block first, then back)
    early = sensor.noise(5).copy()
    again = Sensor(SensorConfig(position_noise=1.0, velocity_noise=1.0, seed=7), 3)
    np.testing.assert_array_equal(again.noise(5), early)
    np.testing.assert_array_equal(again.noise(NOISE_BLOCK + 5), late)
    other = Sensor(SensorConfig(position_noise=1.0, seed=8), 3)
    assert not np.array_equal(other.noise(5), early)
    assert not np.array_equal(early, late)


def test_an_encoder_step_quantizes_the_measured_position() -> None:
    step = 1e-3
    sensor = Sensor(SensorConfig(quantization=step), 4)
    q = np.array([0.01234, -0.5, 1.00049, 1.00051])
    q_m, qdot_m = sensor.measure(3, q, np.ones(4))
    np.testing.assert_allclose(q_m, [0.012, -0.5, 1.0, 1.001], atol=1e-12)
    np.testing.assert_array_equal(qdot_m, np.ones(4))  # (no velocity noise configured)


def test_with_delay_k_the_torque_applied_at_step_k_is_the_command_of_step_k_minus_k(
        base: Scenario) -> None:
    K = 4
    s = run_headless(_with(base, {'actuator': {'delay_steps': K}})).series
    np.testing.assert_array_equal(s['tau_applied'][K:], s['tau'][:-K])
    np.testing.assert_array_equal(s['tau_applied'][:K], np.zeros((K, 7)))


def test_the_lag_follows_the_closed_form_step_response() -> None:
    T = 0.02
    actuator = Actuator(ActuatorConfig(lag_s=T), 2, DT)
    u = np.array([1.0, -3.0])
    out = np.array([actuator.apply(u, np.zeros(2)) for _ in range(100)])
    k = np.arange(1, 101)[:, None]
    np.testing.assert_allclose(out, u * (1.0 - np.exp(-k * DT / T)), rtol=1e-12)
    actuator.reset()
    np.testing.assert_allclose(actuator.apply(u, np.zeros(2)), u * (1.0 - math.exp(-DT / T)))


def test_saturation_then_friction_at_the_step_start_velocity(base: Scenario) -> None:
    limit, B, F = 900.0, 2.0, 0.7
    s = run_headless(_with(base, {'actuator': {
        'torque_limit': limit, 'friction': {'viscous': B, 'coulomb': F}}})).series
    assert (np.abs(s['tau']) > limit).any()  # (the limit acts in this run)
    want = np.clip(s['tau'], -limit, limit) - B * s['qdot'] - F * np.sign(s['qdot'])
    np.testing.assert_allclose(s['tau_applied'], want, rtol=1e-14, atol=1e-12)


def test_torque_limit_urdf_takes_the_effort_limits() -> None:
    config = ActuatorConfig(torque_limit='urdf')
    actuator = Actuator(config, 2, DT, [5.0, 8.0])
    np.testing.assert_array_equal(actuator.apply(np.array([-10.0, 10.0]), np.zeros(2)),
                                  [-5.0, 8.0])
    with pytest.raises(SimError, match='no finite effort limit'):
        Actuator(config, 2, DT, [5.0, math.inf])


def test_armature_adds_the_rotor_inertia_to_the_joint_diagonal(base: Scenario) -> None:
    from fftsm_sim.plant import FreeFloatingPlant
    from fftsm_sim.plant_model import build_free_floating_model

    armature = [0.3, 0.2, 0.1, 0.05, 0.02, 0.01, 5e-3]
    plant = FreeFloatingPlant(base.robot.urdf, joint_names=base.robot.joints, armature=armature)
    q = base.plant.q0
    qdot = np.linspace(-0.3, 0.4, 7)
    plant.reset(q, qdot)
    tau = np.linspace(5.0, -5.0, 7)
    got = plant.joint_acceleration(tau, np.zeros(7))
    # By hand: the URDF model's mass matrix with the armature added on the joints' diagonal.
    model = build_free_floating_model(base.robot.urdf, base.robot.joints)
    data = model.createData()
    x, v = plant.configuration, plant.velocity
    M = pin.crba(model, data, x)
    M = np.triu(M) + np.triu(M, 1).T
    M[np.arange(6, 13), np.arange(6, 13)] += armature
    b = pin.nonLinearEffects(model, data, x, v)
    force = np.concatenate([np.zeros(6), tau])
    np.testing.assert_allclose(got, np.linalg.solve(M, force - b)[6:], rtol=1e-9, atol=1e-9)


def test_random_link_scales_lie_in_the_spread_and_follow_the_seed(base: Scenario) -> None:
    from fftsm_sim.plant import FreeFloatingPlant
    from fftsm_sim.plant_model import build_free_floating_model

    nominal = build_free_floating_model(base.robot.urdf, base.robot.joints)

    def masses(seed: int) -> np.ndarray:
        s = _with(base, {'uncertainty': {'mass_scale': 1.1, 'random': {
            'mass_spread': 0.3, 'inertia_spread': 0.1, 'seed': seed}}})
        model = FreeFloatingPlant(base.robot.urdf, s.plant.uncertainty,
                                  joint_names=base.robot.joints).model
        ids = [model.getJointId(j) for j in base.robot.joints]
        return np.array([model.inertias[i].mass / nominal.inertias[i].mass for i in ids])

    a, again, other = masses(1), masses(1), masses(2)
    np.testing.assert_array_equal(a, again)
    assert not np.allclose(a, other)
    factors = np.concatenate([masses(seed) for seed in range(30)]) / 1.1
    assert factors.min() >= 0.7 - 1e-12 and factors.max() <= 1.3 + 1e-12
    assert abs(factors.mean() - 1.0) < 0.05  # (uniform on [0.7, 1.3]: mean 1, sd 0.017 here)


@pytest.mark.parametrize('link', ['base', 'link_7', 'tip'])
def test_a_push_gives_the_whole_system_its_impulse_as_momentum(base: Scenario,
                                                               link: str) -> None:
    """Joint torques are internal: only the push changes the total momentum, by its impulse
    (linear; and angular about the world origin, with the moment of the force)."""
    from fftsm_sim.core import SimCore

    impulse = [3.0, -2.0, 1.0, 0.2, 0.1, -0.3]
    s = _with(base, {'disturbance': {'type': 'sinusoid', 'amplitude': 0.5}},
              {'pushes': [{'time': 0.0105, 'link': link, 'impulse': impulse}]})
    sim = SimCore(s.robot.urdf, s.plant, s.dt, s.robot.joints)
    tau = np.full(7, 2.0)
    for _ in range(10):
        sim.step(tau)
    model = sim.plant.model
    data = model.createData()
    frame = model.getFrameId({'base': 'base_link', 'tip': 'link_7'}.get(link, link))
    pin.framesForwardKinematics(model, data, sim.plant.configuration)
    point = data.oMf[frame].translation.copy()
    before = sim.plant.momentum()
    sim.step(tau)  # step 10 holds t = 0.0105
    after = sim.plant.momentum()
    linear = np.array(impulse[:3])
    np.testing.assert_allclose(after[:3] - before[:3], linear, rtol=2e-3, atol=1e-6)
    angular = np.array(impulse[3:]) + np.cross(point, linear)
    np.testing.assert_allclose(after[3:] - before[3:], angular, rtol=2e-2, atol=2e-3)
    sim.step(tau)  # no push after its step: momentum conserved again
    np.testing.assert_allclose(sim.plant.momentum(), after, rtol=1e-9, atol=1e-9)


def test_the_batch_honours_actuators_sensors_and_pushes_run_by_run(base: Scenario) -> None:
    variants = [
        _with(base),
        _with(base, {'sensor': {'position_noise': 1e-4, 'velocity_noise': 1e-3, 'seed': 3}}),
        _with(base, {'actuator': {'delay_steps': 2, 'lag_s': 0.004, 'torque_limit': 2000.0,
                                  'friction': {'viscous': 0.5, 'coulomb': 0.2}}}),
        _with(base, None, {'pushes': [{'time': 0.1, 'link': 'link_4', 'impulse': [2, 0, 1]}]}),
    ]
    batch = run_batch(variants)
    for scenario, run in zip(variants, batch, strict=True):
        single = run_headless(scenario).series
        for name, values in run.series.items():
            np.testing.assert_array_equal(values, single[name], err_msg=name)


@pytest.mark.parametrize(('section', 'value', 'match'), [
    ('actuator', {'lag': 0.1}, r'plant\.actuator\.lag: unknown key'),
    ('actuator', {'delay_steps': 1.5}, r'plant\.actuator\.delay_steps: expected an integer'),
    ('actuator', {'torque_limit': -1.0}, r'plant\.actuator\.torque_limit: expected'),
    ('actuator', {'torque_limit': [1.0, 2.0]}, r'plant\.actuator\.torque_limit: expected a list'),
    ('actuator', {'friction': {'static': 1.0}}, r'plant\.actuator\.friction\.static'),
    ('actuator', {'armature': -0.1}, r'plant\.actuator\.armature: expected'),
    ('sensor', {'position_noise': -1e-3}, r'plant\.sensor\.position_noise: expected'),
    ('sensor', {'seed': 'a'}, r'plant\.sensor\.seed: expected an integer'),
    ('uncertainty', {'random': {'mass_spread': 1.0}}, r'uncertainty\.random\.mass_spread'),
])
def test_bad_actuator_and_sensor_keys_are_named(base: Scenario, section: str, value: Any,
                                                match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        _with(base, {section: value})


@pytest.mark.parametrize(('push', 'match'), [
    ({'time': 0.1, 'link': 'link_9', 'impulse': [1, 0, 0]}, "no link 'link_9'"),
    ({'time': 0.1, 'link': 'base', 'impulse': [1, 0]}, r'pushes\[0\]\.impulse: expected'),
    ({'time': -1.0, 'link': 'base', 'impulse': [1, 0, 0]}, r'pushes\[0\]\.time: expected'),
    ({'link': 'base', 'impulse': [1, 0, 0]}, r'pushes\[0\]\.time: required key missing'),
])
def test_bad_pushes_are_named(base: Scenario, push: dict[str, Any], match: str) -> None:
    from fftsm_sim.core import SimCore

    with pytest.raises((ScenarioError, SimError), match=match):
        s = _with(base, None, {'pushes': [push]})
        SimCore(s.robot.urdf, s.plant, s.dt, s.robot.joints)
