"""A gap between two states (ControllerCore.max_dt): the law integrates over at most max_dt,
and a normal interval exactly as it came."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from fftsm_controller.core import ControllerCore
from fftsm_controller.law.control import NfsmsController
from fftsm_controller.nominal import NominalModel
from fftsm_msgs_py import contract
from fftsm_sim.description import load_urdf
from fftsm_tools.scenario import load_scenario

N = len(contract.JOINT_NAMES)


@pytest.fixture(scope='module')
def nominal() -> NominalModel:
    return NominalModel.from_urdf_string(load_urdf(), contract.JOINT_NAMES)


def _core(nominal: NominalModel, max_dt: float) -> ControllerCore:
    config = load_scenario('paper_case1').controller
    return ControllerCore(nominal, config.make_law(N), config.trajectory(N), max_dt=max_dt)


def _two_steps(core: ControllerCore, dt: float) -> tuple[Any, np.ndarray]:
    plant = load_scenario('paper_case1').plant
    core.update(0.0, plant.q0, plant.qdot0)
    _, out = core.update(dt, plant.q0, plant.qdot0)
    law = core.law
    assert isinstance(law, NfsmsController)
    return out, law.c_hat.copy()


def _law_over(nominal: NominalModel, t: float, dt: float) -> tuple[Any, np.ndarray]:
    """The law stepped by hand: its first state at 0, then the state at ``t`` over ``dt``."""
    plant = load_scenario('paper_case1').plant
    core = _core(nominal, math.inf)
    core.update(0.0, plant.q0, plant.qdot0)
    ref = core.trajectory.sample(t)
    H0, C0qdot = nominal.terms(plant.q0, plant.qdot0)
    out = core.law.step(plant.q0, plant.qdot0, ref.q_d, ref.qdot_d, ref.qddot_d, H0, C0qdot, dt)
    law = core.law
    assert isinstance(law, NfsmsController)
    return out, law.c_hat.copy()


def test_a_gap_longer_than_max_dt_is_integrated_as_max_dt(nominal: NominalModel) -> None:
    core = _core(nominal, 0.01)
    gap, clamped = _two_steps(core, 0.162)
    by_hand, expected = _law_over(nominal, 0.162, 0.01)
    np.testing.assert_array_equal(clamped, expected)
    np.testing.assert_array_equal(gap.tau, by_hand.tau)
    assert core.long_steps == 1
    unbounded, c_hat = _two_steps(_core(nominal, math.inf), 0.162)
    assert c_hat[0] > 10 * clamped[0] > 0  # what the bound keeps away
    assert np.abs(unbounded.tau).max() > 10 * np.abs(gap.tau).max()


def test_intervals_up_to_max_dt_are_integrated_as_they_came(nominal: NominalModel) -> None:
    core = _core(nominal, 0.01)
    _, c_hat = _two_steps(core, 0.004)
    _, expected = _two_steps(_core(nominal, math.inf), 0.004)
    np.testing.assert_array_equal(c_hat, expected)
    assert core.long_steps == 0
    core = _core(nominal, 0.01)
    _two_steps(core, 0.0101)
    assert core.long_steps == 1
