"""ControllerCore's operations (gains, reference, reset), each against a second core or the
trajectory it samples: what the node and the headless runner use instead of its law's state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fftsm_controller.core import ControllerCore
from fftsm_controller.law.errors import LawError
from fftsm_controller.nominal import NominalModel
from fftsm_controller.trajectory import PiecewiseQuintic
from fftsm_msgs_py import contract
from fftsm_sim.description import load_urdf
from fftsm_tools.scenario import load_scenario

N = len(contract.JOINT_NAMES)
MS = 1e-3  # s


@pytest.fixture(scope='module')
def nominal() -> NominalModel:
    return NominalModel.from_urdf_string(load_urdf(), contract.JOINT_NAMES)


def _core(nominal: NominalModel, **gains: float) -> ControllerCore:
    config = load_scenario('paper_case1').controller
    config = dataclasses.replace(config, gains=config.gains.replace(gains))
    return ControllerCore(nominal, config.make_law(N), config.trajectory(N))


def _state(k: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(k)
    return 0.3 + 0.1 * rng.standard_normal(N), 0.1 * rng.standard_normal(N)


def test_gains_set_at_run_time_steer_the_next_update_and_keep_the_adaptive_state(
        nominal: NominalModel) -> None:
    changed = _core(nominal)
    changed.update(0.0, *_state(0))
    new = changed.gains.replace({'k_a': 2.0})
    changed.set_gains(new)
    assert changed.gains == new
    # A core with k_a = 2 from the start: its first step (dt = 0) leaves c_hat at c_hat0 too.
    fresh = _core(nominal, k_a=2.0)
    fresh.update(0.0, *_state(0))
    _, got = changed.update(MS, *_state(1))
    _, expected = fresh.update(MS, *_state(1))
    np.testing.assert_array_equal(got.tau, expected.tau)
    np.testing.assert_array_equal(got.c_hat, expected.c_hat)
    _, unchanged = _core(nominal).update(MS, *_state(1))
    assert not np.array_equal(got.tau, unchanged.tau)


def test_a_gains_set_the_law_does_not_take_is_refused(nominal: NominalModel) -> None:
    core = _core(nominal)
    with pytest.raises(LawError, match='gains must be a Gains record, got dict'):
        core.set_gains({'k_a': 2.0})


def test_the_reference_is_the_trajectory_sampled_and_follow_replaces_it(
        nominal: NominalModel) -> None:
    core = _core(nominal)
    own = load_scenario('paper_case1').controller.trajectory(N)
    for t in (0.0, 0.25, 1.7):
        for got, expected in zip(core.reference(t), own.sample(t), strict=True):
            np.testing.assert_array_equal(got, expected)
    goal = np.full(N, 0.4)
    hold = PiecewiseQuintic.through([0.0, 1.0], [goal, goal])
    core.follow(hold)
    q, qdot = _state(3)
    ref, out = core.update(2.0, q, qdot)
    np.testing.assert_array_equal(ref.q_d, goal)
    np.testing.assert_allclose(out.e1, q - goal, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.e2, qdot, rtol=0, atol=1e-15)  # (held: qdot_d = 0)


def test_a_reset_core_answers_as_a_fresh_one(nominal: NominalModel) -> None:
    core = _core(nominal)
    for k in range(3):
        core.update(k * MS, *_state(k))
    core.reset()
    assert core.last_time is None
    _, got = core.update(3 * MS, *_state(3))
    _, expected = _core(nominal).update(3 * MS, *_state(3))
    np.testing.assert_array_equal(got.tau, expected.tau)
    np.testing.assert_array_equal(got.c_hat, expected.c_hat)
