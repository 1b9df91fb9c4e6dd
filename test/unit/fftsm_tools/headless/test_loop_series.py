"""Every recorded series of a headless run, and of a batch, against a quantity computed
another way: the sample times from dt, the reference from the trajectory, the disturbance
from its formula, the law's series from a fresh law replayed on the recorded states, and the
base's pose and twist from the conservation of the system's momentum (no external force or
torque acts on a free-floating robot whose joints are driven: the paper's plant starts at
rest, so its momentum stays zero). A batch's series equal these runs' bit for bit
(test_batch.py), so the same checks hold for them."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from fftsm_controller.nominal import NominalModel
from fftsm_tools.headless.loop import SERIES, build_cores, run_headless, sample_shape
from fftsm_tools.scenario import load_scenario

DURATION = 0.05  # s: 51 samples, past the start's largest torques


@pytest.fixture(scope='module')
def run() -> tuple[Any, dict[str, np.ndarray]]:
    scenario = load_scenario('paper_case1').with_duration(DURATION)
    return scenario, dict(run_headless(scenario).series)


def test_every_series_has_one_row_per_sample(run: tuple[Any, dict[str, np.ndarray]]) -> None:
    scenario, series = run
    samples = round(DURATION / scenario.dt) + 1
    assert set(series) == set(SERIES)
    for name, values in series.items():
        assert values.shape == (samples, *sample_shape(name, scenario.robot.n)), name
        assert np.isfinite(values).all(), name


def test_times_reference_and_errors(run: tuple[Any, dict[str, np.ndarray]]) -> None:
    scenario, series = run
    t = series['t']
    dt_ns = round(scenario.dt * 1e9)  # (the clock counts integer ns, as the stamps do)
    np.testing.assert_array_equal(t, [k * dt_ns / 1e9 for k in range(t.size)])
    trajectory = scenario.controller.trajectory(scenario.robot.n)
    for k, tk in enumerate(t):
        ref = trajectory.sample(float(tk))
        np.testing.assert_array_equal(series['q_d'][k], ref.q_d)
        np.testing.assert_array_equal(series['qdot_d'][k], ref.qdot_d)
        np.testing.assert_array_equal(series['qddot_d'][k], ref.qddot_d)
    np.testing.assert_array_equal(series['e1'], series['q'] - series['q_d'])
    np.testing.assert_array_equal(series['e2'], series['qdot'] - series['qdot_d'])
    np.testing.assert_array_equal(series['q'][0], scenario.plant.q0)
    np.testing.assert_array_equal(series['qdot'][0], scenario.plant.qdot0)


def test_the_disturbance_is_the_scenarios_sinusoid_at_each_sample(
        run: tuple[Any, dict[str, np.ndarray]]) -> None:
    scenario, series = run
    spec = scenario.document['plant']['disturbance']
    assert spec['type'] == 'sinusoid'
    a, w, phase = spec['amplitude'], spec['omega'], spec['phase_step']
    for k, tk in enumerate(series['t']):
        expected = [a * math.sin(w * tk + phase * i) for i in range(scenario.robot.n)]
        np.testing.assert_allclose(series['disturbance'][k], expected, rtol=0, atol=1e-15)


def test_the_law_series_are_a_fresh_law_replayed_on_the_recorded_states(
        run: tuple[Any, dict[str, np.ndarray]]) -> None:
    scenario, series = run
    n = scenario.robot.n
    law = scenario.controller.make_law(n)
    nominal = NominalModel.from_urdf_string(scenario.robot.urdf, scenario.robot.joints)
    t = series['t']
    for k in range(t.size):
        q, qdot = series['q'][k], series['qdot'][k]
        H0, C0qdot = nominal.terms(q, qdot)
        dt = 0.0 if k == 0 else float(t[k] - t[k - 1])
        out = law.step(q, qdot, series['q_d'][k], series['qdot_d'][k], series['qddot_d'][k],
                       H0, C0qdot, dt)
        for name in ('tau', 'u_eq', 'u_sw', 'u_ad', 's'):
            np.testing.assert_allclose(series[name][k], getattr(out, name), rtol=1e-12,
                                       atol=1e-9, err_msg=f'{name} at sample {k}')
        np.testing.assert_allclose(series['c_hat'][k], law.c_hat, rtol=1e-12, atol=1e-15,
                                   err_msg=f'c_hat at sample {k}')


def test_the_base_moves_so_that_the_momentum_stays_zero(
        run: tuple[Any, dict[str, np.ndarray]]) -> None:
    scenario, series = run
    _, sim = build_cores(scenario)
    model = sim.plant.model
    data = model.createData()
    arm_only = []
    for k in range(series['t'].size):
        q = np.concatenate([series['base_position'][k], series['base_quaternion'][k],
                            series['q'][k]])
        v = np.concatenate([series['base_twist'][k], series['qdot'][k]])
        h = pin.computeCentroidalMomentum(model, data, q, v)
        still = pin.computeCentroidalMomentum(model, data, q,
                                              np.concatenate([np.zeros(6), series['qdot'][k]]))
        arm_only.append(np.linalg.norm(still.np))
        # Zero against what the arm alone would carry if the base were held.
        assert np.linalg.norm(h.np) <= 1e-8 * max(1.0, arm_only[-1]), k
    assert max(arm_only) > 1.0  # (the arm does move: the check is not vacuous)
    np.testing.assert_allclose(np.linalg.norm(series['base_quaternion'], axis=1), 1.0,
                               atol=1e-12)


def test_a_state_the_law_refuses_is_recorded_with_its_errors_and_no_command() -> None:
    """4 rad off, with a k_a of 1e308: the law refuses the first state (its torque overflows)
    and the divergence check ends the run there. That sample has the state, the reference, the
    errors ``q - q_d`` and ``qdot - qdot_d``, the base's pose and twist, and NaN for what the
    law would have given."""
    scenario = load_scenario('paper_case1').with_duration(DURATION)
    doc = dict(scenario.document)
    doc['plant'] = {**doc['plant'], 'initial_state': {
        **doc['plant']['initial_state'],
        'q': [float(x) + 4.0 for x in doc['plant']['initial_state']['q']]}}
    doc['controller'] = {**doc['controller'],
                         'gains': {**doc['controller'].get('gains', {}), 'k_a': 1e308}}
    from fftsm_tools.scenario import parse_scenario

    far = parse_scenario(doc, scenario.source)
    result = run_headless(far)
    assert result.divergence is not None and result.divergence.kind == 'position error'
    series = result.series
    assert series['t'].tolist() == [0.0]
    q_d = far.controller.trajectory(far.robot.n).sample(0.0)
    np.testing.assert_array_equal(series['q'][0], far.plant.q0)
    np.testing.assert_array_equal(series['e1'][0], far.plant.q0 - q_d.q_d)
    np.testing.assert_array_equal(series['e2'][0], far.plant.qdot0 - q_d.qdot_d)
    np.testing.assert_array_equal(series['q_d'][0], q_d.q_d)
    _, sim = build_cores(far)
    pose, twist = sim.plant.state_views()
    np.testing.assert_array_equal(series['base_position'][0], pose[:3])
    np.testing.assert_array_equal(series['base_quaternion'][0], pose[3:7])
    np.testing.assert_array_equal(series['base_twist'][0], twist[:6])
    for name in ('tau', 'u_eq', 'u_sw', 'u_ad', 's', 'c_hat'):
        assert np.isnan(series[name][0]).all(), name
