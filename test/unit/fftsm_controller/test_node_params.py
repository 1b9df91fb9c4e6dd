"""The controller node's parameters at work (NodeScenario, review), with the values a node
would hold (no ROS): the scenario's defaults against the headless scenario parser, a proposed
change against the schema's own checks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from fftsm_controller.errors import FftsmControllerError
from fftsm_controller.law.errors import LawError
from fftsm_controller.law.gains import Gains, make_gains
from fftsm_controller.node_params import NodeScenario, review, robot_joints
from fftsm_controller.params import (
    CONTROLLER_PARAMS,
    TRAJECTORY_PARAMS,
    check_node_value,
    propose_gains,
    trajectory_spec,
)
from fftsm_msgs_py import contract
from fftsm_tools.scenario import load_scenario

TRAJECTORY = {p.name for p in TRAJECTORY_PARAMS}


def _declared(scenario: NodeScenario) -> dict[str, Any]:
    """What a node declares: the values its parameters then hold (no overrides)."""
    return {'scenario': scenario.name, **{p.name: v for p, v in scenario.declarations()}}


def test_a_scenario_gives_the_defaults_of_the_gains_the_law_and_c_hat0() -> None:
    scenario = NodeScenario('paper_case1')
    headless = load_scenario('paper_case1')
    declared = _declared(scenario)
    assert set(declared) == set(CONTROLLER_PARAMS) - TRAJECTORY  # (each once)
    assert len(scenario.declarations()) == len(declared) - 1  # (all but scenario)
    for name, value in headless.controller.gains.as_dict().items():
        assert declared[name] == (list(value) if isinstance(value, tuple) else value), name
    assert declared['law'] == headless.controller.law
    assert declared['c_hat0'] == list(headless.controller.c_hat0)
    assert scenario.path is not None and scenario.path == headless.source
    assert (scenario.joints, scenario.dt, scenario.bounds) == (
        headless.robot.joints, headless.dt, headless.divergence)


def test_without_a_scenario_the_schema_defaults_and_the_trajectory_are_declared() -> None:
    scenario = NodeScenario('')
    declared = _declared(scenario)
    assert set(declared) == set(CONTROLLER_PARAMS)
    assert all(declared[name] == spec.default for name, spec in CONTROLLER_PARAMS.items())
    assert (scenario.path, scenario.joints, scenario.dt) == (None, None, 0.0)
    config = scenario.read_config(declared.__getitem__)
    assert config.trajectory_spec == trajectory_spec(declared)
    assert config.gains == Gains.paper() and config.c_hat0 == (0.0, 0.0, 0.0)


def test_configure_reads_the_declared_values_as_the_scenario_parser_does() -> None:
    scenario = NodeScenario('paper_case2')
    declared = _declared(scenario)
    assert scenario.read_config(declared.__getitem__) == load_scenario('paper_case2').controller
    changed = scenario.read_config({**declared, 'k_a': 1.25, 'c_hat0': [1, 2, 3]}.__getitem__)
    assert changed.gains.k_a == 1.25 and changed.c_hat0 == (1.0, 2.0, 3.0)
    with pytest.raises(FftsmControllerError, match=r'^invalid start-up gains: .*delta=1e-110 '
                                                   r'with beta1=0\.76'):
        scenario.read_config({**declared, 'delta': 1e-110, 'beta1': 0.76}.__getitem__)


def test_scenario_is_declared_first_and_the_file_said_before_the_others() -> None:
    calls: list[tuple[str, Any]] = []
    values: dict[str, Any] = {'scenario': 'paper_case1'}

    def declare(name: str, default: Any, descriptor: Any) -> None:
        calls.append(('declare', name))
        values.setdefault(name, default)
        assert descriptor.name == name

    scenario = NodeScenario.declare(declare, values.__getitem__,
                                    lambda line: calls.append(('say', line)))
    assert calls[:2] == [('declare', 'scenario'), ('say', f'scenario {scenario.path}')]
    assert [name for _, name in calls[2:]] == [p.name for p, _ in scenario.declarations()]


def test_an_unreadable_or_invalid_scenario_is_refused_with_its_name(tmp_path: Path) -> None:
    with pytest.raises(FftsmControllerError, match=r"^scenario 'nosuch': "):
        NodeScenario('nosuch')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('robot: {joints: shoulder}\ncontroller: {}\n')
    with pytest.raises(FftsmControllerError, match=r"robot\.joints: expected a list of joint "
                                                   r"names, got 'shoulder'$"):
        NodeScenario(str(bad))


@pytest.mark.parametrize(('doc', 'joints'), [
    ({}, contract.JOINT_NAMES), ({'robot': {'urdf': 'arm.urdf'}}, None),
    ({'robot': {'joints': ['a', 'b']}}, ('a', 'b')), (None, contract.JOINT_NAMES)])
def test_the_scenario_names_the_joints_or_leaves_them_to_the_description(
        doc: Any, joints: tuple[str, ...] | None) -> None:
    assert robot_joints(doc) == joints


@pytest.mark.parametrize('params', [
    [('k_a', -1.0)], [('k_a', 2.0), ('introspection_every', 0)], [('law', 'nosuch')],
    [('c_hat0', [1.0, 2.0])], [('state_timeout', 0.0), ('k_a', -1.0)]])
def test_a_value_refused_on_its_own_is_refused_with_the_schemas_reason(
        params: list[tuple[str, Any]]) -> None:
    first = next(r for name, value in params if (r := check_node_value(name, value)))
    for declaring in (False, True):
        result = review(params, Gains.paper(), {}.__getitem__, declaring)
        assert result.reason == first and result.gains is None


def test_the_gains_of_a_change_are_one_set_over_those_in_use_or_those_declared() -> None:
    change = [('delta', 1e-110), ('beta1', 0.76)]  # each admissible, not together
    assert all(check_node_value(name, value) is None for name, value in change)
    gains, reason = propose_gains(Gains.paper(), dict(change))
    assert gains is None and 'delta=1e-110 with beta1=0.76' in reason
    assert review(change, Gains.paper(), {}.__getitem__).reason == reason
    assert review(change, Gains.paper(), {}.__getitem__, declaring=True).reason == ''
    declared = _declared(NodeScenario('paper_case1'))
    unconfigured = review([('k_a', 1.5)], None, declared.__getitem__)
    assert unconfigured.reason == '' and unconfigured.gains == make_gains(
        {**{k: v for k, v in declared.items() if k in Gains.paper().as_dict()}, 'k_a': 1.5})
    in_use = Gains.paper().replace({'k_b': 0.4})
    accepted = review([('k_a', 1.5), ('publish_introspection', False)], in_use,
                      {}.__getitem__)
    assert accepted.gains == in_use.replace({'k_a': 1.5})  # over the set in use, not the paper's
    assert accepted.changes == {'k_a': 1.5}
    assert accepted.settings == {'publish_introspection': False}
    assert accepted.line() == 'accepted gains k_a=1.5 (from the next control step)'


def test_a_per_joint_gain_must_fit_the_joints_the_law_controls() -> None:
    # Refused here, with the law's own words: left to the law, the step that applied it
    # raised and sent the node to error processing (a ROS test loop, docs/testing.md).
    from fftsm_controller.law.surface import per_joint

    three = [0.5, 1.0, 1.5]
    for name in ('k_joint', 'gamma_joint'):
        refused = review([('k_a', 1.5), (name, three)], Gains.paper(), {}.__getitem__,
                         n_joints=7)
        with pytest.raises(LawError) as law:
            per_joint(tuple(three), 7, name)
        assert refused.reason == str(law.value) and refused.gains is None
        for fits in ([2.0], [0.5] * 7):
            accepted = review([(name, fits)], Gains.paper(), {}.__getitem__, n_joints=7)
            assert accepted.reason == '' and getattr(accepted.gains, name) == tuple(fits)
        assert review([(name, three)], Gains.paper(), {}.__getitem__, n_joints=3).reason == ''
        # (no law yet: the count is configure's to check)
        assert review([(name, three)], Gains.paper(), {}.__getitem__).reason == ''


def test_a_change_without_gains_or_of_rcl_parameters_changes_no_gains() -> None:
    for current in (Gains.paper(), None):
        result = review([('use_sim_time', True), ('state_timeout', 2.0)], current,
                        {}.__getitem__)
        assert result.reason == '' and result.changes == {}
        assert result.settings == {'state_timeout': 2.0}
        assert result.gains is current  # (unchanged in use; unconfigured: no set to make)


def test_the_node_params_module_loads_without_rclpy() -> None:
    code = ('import sys; import fftsm_controller.node_params; '
            "print(sorted(m for m in ('rclpy', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == '[]'
